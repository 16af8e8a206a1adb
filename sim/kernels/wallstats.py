"""The state of the grain–wall contacts of one wall, read from the engine's state (kernel).

A diagnostic, not part of the step: for every grain touching wall ``w`` it evaluates the
normal force from the current overlap and overlap rate (paper eq. 3, the wall's parameters)
and the tangential force from the stored spring, ``F_t = -k_t zeta - gamma_t v_t`` (paper eq.
4; for a sliding contact the stored spring was rescaled at the last step so that this is
``mu_d f_n``, paper eq. 5). Conventions as in :mod:`sim.kernels.forces`.
"""
from __future__ import annotations

import math

from numba import njit

from .contact import normal_force, MP_E_WALL, MP_W_A, MP_W_KT, MP_W_GT, SLIDING
from .wallgeom import wall_distance


@njit(cache=True)
def wall_contact_state(grains, walls, w, vscale, mp, out):
    """Fill ``out`` (N, 3), in original grain order, with ``[f_n (N), |F_t| (N), sliding]``
    of each grain's contact with wall ``w``; zeros for grains not touching it.

    ``grains``, ``walls``: the engine's containers (:mod:`sim.state`), in slot order
    (``grains.ids[slot]`` is the original index); ``tq[1] * vscale`` and ``rq[1] * vscale``
    are m s-1 and rad s-1; ``mp`` the contact parameters.
    """
    pos, vel, omega = grains.tq[0], grains.tq[1], grains.rq[1]
    gp, ids = grains.gp, grains.ids
    wkind, wpar, whist, wst = walls.wkind, walls.wpar, walls.whist, walls.wst
    E_wall = mp[MP_E_WALL]
    A_w = mp[MP_W_A]
    kt_w = mp[MP_W_KT]
    gt_w = mp[MP_W_GT]
    n = pos.shape[0]
    for p in range(n):
        q = ids[p]
        out[q, 0] = 0.0
        out[q, 1] = 0.0
        out[q, 2] = 0.0
        if wst[p, w] == 0:
            continue
        ri = gp[p, 0]
        dist, nx, ny, nz = wall_distance(wkind, wpar, w, pos[p, 0], pos[p, 1], pos[p, 2])
        ov = ri - dist
        if ov <= 0.0:
            continue
        vx = vel[p, 0] * vscale
        vy = vel[p, 1] * vscale
        vz = vel[p, 2] * vscale
        wx = omega[p, 0] * vscale
        wy = omega[p, 1] * vscale
        wz = omega[p, 2] * vscale
        # contact-point velocity, lever arm a = R - xi = dist
        vcx = vx - dist * (wy * nz - wz * ny)
        vcy = vy - dist * (wz * nx - wx * nz)
        vcz = vz - dist * (wx * ny - wy * nx)
        xi_dot = -(vx * nx + vy * ny + vz * nz)
        fn = normal_force(E_wall, ri, ov, xi_dot, A_w)
        vn = vcx * nx + vcy * ny + vcz * nz
        ftx = -kt_w * whist[p, w, 0] - gt_w * (vcx - vn * nx)
        fty = -kt_w * whist[p, w, 1] - gt_w * (vcy - vn * ny)
        ftz = -kt_w * whist[p, w, 2] - gt_w * (vcz - vn * nz)
        out[q, 0] = fn
        out[q, 1] = math.sqrt(ftx * ftx + fty * fty + ftz * ftz)
        out[q, 2] = 1.0 if wst[p, w] == SLIDING else 0.0
