"""The state and the force vectors of the grain–wall contacts of one wall, read from the
engine's state (kernels).

A diagnostic, not part of the step: for every grain touching wall ``w`` it evaluates the
normal force from the current overlap and overlap rate (paper eq. 3, the wall's parameters)
and the tangential force from the stored spring, ``F_t = -k_t zeta - gamma_t v_t`` (paper eq.
4; for a sliding contact the stored spring was rescaled at the last step so that this is
``mu_d f_n``, paper eq. 5). Conventions as in :mod:`sim.kernels.forces`; the contact point's
velocity is the force pass's own (:mod:`sim.kernels.wallkin`).
"""
from __future__ import annotations

import math

from numba import njit

from .contact import normal_force, MP_E_WALL, MP_W_A, MP_W_KT, MP_W_GT, SLIDING
from .wallgeom import wall_contact_distance
from .wallkin import grain_motion, wall_contact_velocity, wall_sliding


@njit(cache=True, inline="always")
def _wall_contact(pos, vel, omega, vscale, gp, wkind, wpar, whist, mp, p, w):
    """Grain slot ``p``'s contact with wall ``w``: ``(touch, fn, nx, ny, nz, ftx, fty, ftz,
    dist)``: whether the grain overlaps the wall, f_n (N) from the overlap and its rate
    (paper eq. 3), the unit normal from the wall to the grain centre, the tangential force
    (N) from the stored spring ``F_t = -k_t zeta - gamma_t v_t`` (paper eq. 4) and the
    centre's distance from the wall (m); forces 0 without overlap."""
    ri = gp[p, 0]
    dist, nx, ny, nz = wall_contact_distance(wkind, wpar, w, pos[p, 0], pos[p, 1], pos[p, 2])
    ov = ri - dist
    if ov <= 0.0:
        return False, 0.0, nx, ny, nz, 0.0, 0.0, 0.0, dist
    vx, vy, vz, wx, wy, wz = grain_motion(vel, omega, vscale, p)
    vn, vtx, vty, vtz = wall_contact_velocity(vx, vy, vz, wx, wy, wz, nx, ny, nz, dist)
    vtz = wall_sliding(vtz, wpar[w, 7])
    fn = normal_force(mp[MP_E_WALL], ri, ov, -vn, mp[MP_W_A])
    kt_w = mp[MP_W_KT]
    gt_w = mp[MP_W_GT]
    ftx = -kt_w * whist[p, w, 0] - gt_w * vtx
    fty = -kt_w * whist[p, w, 1] - gt_w * vty
    ftz = -kt_w * whist[p, w, 2] - gt_w * vtz
    return True, fn, nx, ny, nz, ftx, fty, ftz, dist


@njit(cache=True)
def wall_contact_state(grains, walls, w, vscale, mp, out):
    """Fill ``out`` with the state of each grain's contact with wall ``w``.

    Parameters
    ----------
    grains, walls : Grains, Walls
        The engine's containers (:mod:`sim.state`), in slot order (``grains.ids[slot]`` is the
        original index).
    w : int
        The wall's index.
    vscale : float
        The scale of ``grains.tq[1]`` and ``grains.rq[1]``: times ``vscale`` they are m s-1
        and rad s-1 (1/dt in s-1 for Gear, 1 otherwise).
    mp : (MP_SIZE,) float64
        The contact parameters (:meth:`sim.ContactModel.as_array`).
    out : (N, 3) float64
        Filled, in original grain order, with ``[f_n (N), |F_t| (N), sliding (1 or 0)]``;
        zeros for grains not touching the wall.
    """
    pos, vel, omega = grains.tq[0], grains.tq[1], grains.rq[1]
    gp, ids = grains.gp, grains.ids
    wkind, wpar, whist, wst = walls.wkind, walls.wpar, walls.whist, walls.wst
    n = pos.shape[0]
    for p in range(n):
        q = ids[p]
        out[q, 0] = 0.0
        out[q, 1] = 0.0
        out[q, 2] = 0.0
        if wst[p, w] == 0:
            continue
        touch, fn, _, _, _, ftx, fty, ftz, _ = _wall_contact(pos, vel, omega, vscale, gp, wkind,
                                                             wpar, whist, mp, p, w)
        if not touch:
            continue
        out[q, 0] = fn
        out[q, 1] = math.sqrt(ftx * ftx + fty * fty + ftz * ftz)
        out[q, 2] = 1.0 if wst[p, w] == SLIDING else 0.0


@njit(cache=True)
def wall_contact_forces(grains, walls, w, vscale, mp, out):
    """Fill ``out`` with the force vector and contact point of each grain's contact with
    wall ``w`` (the data of a contact stress, :mod:`sim.stress`).

    Parameters are those of :func:`wall_contact_state`, except

    out : (N, 10) float64
        Filled, in original grain order, with ``[f_n, n_x, n_y, n_z, F_tx, F_ty, F_tz, c_x,
        c_y, c_z]``: the normal force (N), the unit normal from the wall to the grain centre,
        the tangential force (N) on the grain, and the contact point on the wall (m, the
        centre moved by its distance along -n); all zeros for grains not touching the wall.
    """
    pos, vel, omega = grains.tq[0], grains.tq[1], grains.rq[1]
    gp, ids = grains.gp, grains.ids
    wkind, wpar, whist, wst = walls.wkind, walls.wpar, walls.whist, walls.wst
    n = pos.shape[0]
    for p in range(n):
        q = ids[p]
        for a in range(10):
            out[q, a] = 0.0
        if wst[p, w] == 0:
            continue
        touch, fn, nx, ny, nz, ftx, fty, ftz, dist = _wall_contact(pos, vel, omega, vscale, gp,
                                                                   wkind, wpar, whist, mp, p, w)
        if not touch:
            continue
        out[q, 0] = fn
        out[q, 1] = nx
        out[q, 2] = ny
        out[q, 3] = nz
        out[q, 4] = ftx
        out[q, 5] = fty
        out[q, 6] = ftz
        out[q, 7] = pos[p, 0] - dist * nx
        out[q, 8] = pos[p, 1] - dist * ny
        out[q, 9] = pos[p, 2] - dist * nz
