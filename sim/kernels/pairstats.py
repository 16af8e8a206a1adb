"""The force vectors of the grain–grain contacts, read from the engine's state (kernel).

A diagnostic, not part of the step (the grain–grain counterpart of
:func:`sim.kernels.wallstats.wall_contact_forces`): for every live contact of the half list
it evaluates the normal force from the current overlap and overlap rate (paper eq. 3) and the
tangential force from the stored spring, ``F_t = -k_t zeta - gamma_t v_t`` (paper eq. 4; a
sliding contact's spring was rescaled at the last step so that this is ``mu_d f_n``, paper
eq. 5). Geometry and conventions as in :mod:`sim.kernels.forces`: ``n = (x_i - x_j)/|x_i -
x_j|``, the force returned acts on grain i, grain j gets its opposite, and the contact point
is the middle of the overlap, ``x_i - a_i n`` with ``a_i = R_i - xi/2``.
"""
from __future__ import annotations

import math

from numba import njit

from .contact import normal_force, MP_E_PAIR, MP_A, MP_KT, MP_GT, NO_CONTACT
from .wallkin import grain_motion


@njit(cache=True)
def pair_contact_forces(grains, contacts, vscale, mp, out_ij, out_f):
    """Fill the first P rows of ``out_ij``, ``out_f`` with the live grain–grain contacts.

    Parameters
    ----------
    grains, contacts : Grains, Contacts
        The engine's containers (:mod:`sim.state`), in slot order.
    vscale : float
        The scale of ``grains.tq[1]`` and ``grains.rq[1]`` (see
        :func:`sim.kernels.wallstats.wall_contact_state`).
    mp : (MP_SIZE,) float64
        The contact parameters (:meth:`sim.ContactModel.as_array`).
    out_ij : (E, 2) int64
        Filled with the original indices ``(i, j)`` of each contact's grains; E at least the
        list's used entries ``contacts.nbs[-1]``.
    out_f : (E, 6) float64
        Filled with ``[F_x, F_y, F_z, c_x, c_y, c_z]``: the contact force on grain i (N, normal
        plus tangential) and the contact point (m).

    Returns
    -------
    int
        P, the number of rows filled: the entries with a contact state and an overlap.
    """
    pos, vel, omega = grains.tq[0], grains.tq[1], grains.rq[1]
    gp, ids = grains.gp, grains.ids
    nbs, nb, hist, hst = contacts.nbs, contacts.nb, contacts.hist, contacts.hst
    E_pair = mp[MP_E_PAIR]
    A = mp[MP_A]
    kt = mp[MP_KT]
    gt = mp[MP_GT]
    n = pos.shape[0]
    m = 0
    for i in range(n):
        ri = gp[i, 0]
        vix, viy, viz, wix, wiy, wiz = grain_motion(vel, omega, vscale, i)
        for k in range(nbs[i], nbs[i + 1]):
            if hst[k] == NO_CONTACT:
                continue
            j = nb[k]
            dx = pos[i, 0] - pos[j, 0]
            dy = pos[i, 1] - pos[j, 1]
            dz = pos[i, 2] - pos[j, 2]
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            rj = gp[j, 0]
            ov = ri + rj - d
            if ov <= 0.0:
                continue
            nx = dx / d
            ny = dy / d
            nz = dz / d
            reff = ri * rj / (ri + rj)
            ai = ri - 0.5 * ov
            aj = rj - 0.5 * ov
            wx = ai * wix + aj * omega[j, 0] * vscale
            wy = ai * wiy + aj * omega[j, 1] * vscale
            wz = ai * wiz + aj * omega[j, 2] * vscale
            vrx = vix - vel[j, 0] * vscale
            vry = viy - vel[j, 1] * vscale
            vrz = viz - vel[j, 2] * vscale
            vn = vrx * nx + vry * ny + vrz * nz
            vtx = vrx - vn * nx - (wy * nz - wz * ny)
            vty = vry - vn * ny - (wz * nx - wx * nz)
            vtz = vrz - vn * nz - (wx * ny - wy * nx)
            fn = normal_force(E_pair, reff, ov, -vn, A)
            out_ij[m, 0] = ids[i]
            out_ij[m, 1] = ids[j]
            out_f[m, 0] = fn * nx - kt * hist[k, 0] - gt * vtx
            out_f[m, 1] = fn * ny - kt * hist[k, 1] - gt * vty
            out_f[m, 2] = fn * nz - kt * hist[k, 2] - gt * vtz
            out_f[m, 3] = pos[i, 0] - ai * nx
            out_f[m, 4] = pos[i, 1] - ai * ny
            out_f[m, 5] = pos[i, 2] - ai * nz
            m += 1
    return m
