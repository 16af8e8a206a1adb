"""The dashpots of the "implicit" integrator: every contact's normal damping impulse over one
step, taken at the end-of-step velocities (backward Euler), solved by projected Gauss–Seidel.

Why: with the paper's A = 0.01 s the normal dashpot ``c = E_eff sqrt(R_eff) A sqrt(xi)`` is
strongly over-critical (``c/m_eff ~ 1e5 s-1`` in a bed), so every explicit scheme needs
``c dt/m_eff`` of order one, although the contact's elastic frequency is only ~4e3 s-1.

The step (symplectic Euler / leapfrog for the elastic and tangential forces F, the dashpots
implicit)::

    x <- x + dt v
    F(x) from the elastic normal and the tangential forces (sim.kernels.forces, split mode)
    v* = v + dt (F/m + g)                      the free velocities
    M v = M v* + sum_k lam_k B_k               the dashpot impulses lam_k of the contacts k,
    lam_k = max(-dt c_k u_k(v), -dt f_el,k)    with u_k(v) the contact's separation speed

``B_k`` puts ``+n`` on grain i and ``-n`` on grain j (a wall has infinite mass). Without the
clamp this is the linear system ``(M + dt C) v = M v*`` with ``C = sum_k c_k B_k B_k^T``,
symmetric positive definite; the clamp makes it a bound-constrained convex problem (minimise
``1/2 |v - v*|_M^2 + sum_k dt c_k u_k^2 / 2`` with each impulse bounded below). Projected
Gauss–Seidel solves it: visit the contacts one by one and set each ``lam_k`` to its exact value
given the others (:func:`sim.kernels.contact.dashpot_impulse`), sweep until no velocity moves
by more than :data:`TOL_V`. Each visit lowers that convex function, so the sweeps converge, and
each lowers the kinetic energy of the contact's relative motion: any dt is stable as far as the
dashpots go; the elastic forces keep the usual leapfrog limit ``omega dt < 2``
(``omega = sqrt(k_lin/m_eff)``, ``k_lin = 3/2 E_eff sqrt(R_eff xi)``: ~4e3 s-1 in a bed).

Threads: with C chunks of rows (``chunk[c] = [lo, hi, spill]``, from
:func:`sim.kernels.forces.partition`), each sweep first visits, on chunk c's thread, the pairs
with both grains in ``lo:hi`` and the wall contacts of those rows (no two threads touch the same
grain or slot), then, serially, the pairs that cross into a later chunk (few: the grains are
sorted by cell). The result does not depend on thread timing; it differs from the serial
sweep's only by the visiting order, within the tolerance.

Array arguments: positions ``pos`` (N, 3) m and velocities ``vel`` (N, 3) m s-1 in slot order
(``vel`` holds v* on entry and v on return); ``gp`` (N, 3) = [R (m), 1/m (kg-1), 1/I]; the half
list ``nb``, ``nbc`` and slot states ``hst`` (N, K) int8 (non-zero: in contact at the last force
evaluation); the walls ``wkind``, ``wpar``, ``wnear``, ``wst`` as in :mod:`sim.kernels.forces`;
``mp`` the model parameters (:mod:`sim.kernels.contact`); ``lam`` (N, K) and ``wlam`` (N, W),
N s, work space for the impulses of the pair and wall slots; ``track[1]`` (m2 s-2), the largest
squared speed, raised where a grain speeds up, and ``track[3]``, the most sweeps a solve needed
since Python last reset it.
"""
from __future__ import annotations

import math

from numba import njit, prange

from .contact import dashpot_impulse, MP_A, MP_E_PAIR, MP_E_WALL, MP_W_A, NO_CONTACT
from .forces import FASTMATH
from .wallgeom import wall_distance

#: default convergence: a sweep that moves no velocity by more than this ends the solve, m s-1
TOL_V = 1e-7
#: default: a solve stops after this many sweeps even if not converged (see track[3])
MAX_SWEEPS = 200


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _raise_vmax(vel, i, track):
    v2 = vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1] + vel[i, 2] * vel[i, 2]
    if v2 > track[1]:
        track[1] = v2


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _visit_pair(i, k, j, pos, vel, gp, lam, E_pair, A, dt):
    """Set the impulse of the pair slot (i, k) with partner j to its exact value given the
    others; returns the change of the pair's separation speed, m s-1."""
    dx = pos[i, 0] - pos[j, 0]
    dy = pos[i, 1] - pos[j, 1]
    dz = pos[i, 2] - pos[j, 2]
    d2 = dx * dx + dy * dy + dz * dz
    rs = gp[i, 0] + gp[j, 0]
    if d2 >= rs * rs or d2 == 0.0:
        return 0.0
    d = math.sqrt(d2)
    nx = dx / d
    ny = dy / d
    nz = dz / d
    ov = rs - d
    k_h = E_pair * math.sqrt(gp[i, 0] * gp[j, 0] / rs)
    sx = math.sqrt(ov)
    im_i = gp[i, 1]
    im_j = gp[j, 1]
    m_eff = 1.0 / (im_i + im_j)
    u = ((vel[i, 0] - vel[j, 0]) * nx + (vel[i, 1] - vel[j, 1]) * ny
         + (vel[i, 2] - vel[j, 2]) * nz)
    old = lam[i, k]
    new = dashpot_impulse(u - old / m_eff, k_h * A * sx, k_h * sx * ov, m_eff, dt)
    step = new - old
    lam[i, k] = new
    vel[i, 0] += step * im_i * nx
    vel[i, 1] += step * im_i * ny
    vel[i, 2] += step * im_i * nz
    vel[j, 0] -= step * im_j * nx
    vel[j, 1] -= step * im_j * ny
    vel[j, 2] -= step * im_j * nz
    return abs(step) / m_eff


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _visit_wall(i, w, pos, vel, gp, wkind, wpar, wlam, E_wall, A_w, dt):
    """As :func:`_visit_pair` for grain i's contact with wall w (m_eff = m_i)."""
    dist, nx, ny, nz = wall_distance(wkind, wpar, w, pos[i, 0], pos[i, 1], pos[i, 2])
    ri = gp[i, 0]
    ov = ri - dist
    if ov <= 0.0:
        return 0.0
    k_h = E_wall * math.sqrt(ri)
    sx = math.sqrt(ov)
    im = gp[i, 1]
    m = 1.0 / im
    u = vel[i, 0] * nx + vel[i, 1] * ny + vel[i, 2] * nz
    old = wlam[i, w]
    new = dashpot_impulse(u - old * im, k_h * A_w * sx, k_h * sx * ov, m, dt)
    step = new - old
    wlam[i, w] = new
    vel[i, 0] += step * im * nx
    vel[i, 1] += step * im * ny
    vel[i, 2] += step * im * nz
    return abs(step) * im


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _sweep_rows(lo, hi, j_lo, j_hi, walls, pos, vel, gp, nb, nbc, hst, wkind, wpar, wnear,
                wst, mp, dt, lam, wlam):
    """One sweep over the pairs of rows lo:hi whose partner lies in j_lo:j_hi, then
    (``walls``) over these rows' wall contacts. Returns the largest speed change, m s-1."""
    E_pair = mp[MP_E_PAIR]
    A = mp[MP_A]
    E_wall = mp[MP_E_WALL]
    A_w = mp[MP_W_A]
    nw = wkind.shape[0]
    most = 0.0
    for i in range(lo, hi):
        for k in range(nbc[i]):
            if hst[i, k] == NO_CONTACT:
                continue
            j = nb[i, k]
            if j_lo <= j < j_hi:
                ch = _visit_pair(i, k, j, pos, vel, gp, lam, E_pair, A, dt)
                if ch > most:
                    most = ch
        if walls:
            for w in range(nw):
                if wnear[i, w] != 0 and wst[i, w] != NO_CONTACT:
                    ch = _visit_wall(i, w, pos, vel, gp, wkind, wpar, wlam, E_wall, A_w, dt)
                    if ch > most:
                        most = ch
    return most


@njit(cache=True, inline="always")
def _clear(lo, hi, lam, wlam):
    for i in range(lo, hi):
        for k in range(lam.shape[1]):
            lam[i, k] = 0.0
        for w in range(wlam.shape[1]):
            wlam[i, w] = 0.0


@njit(cache=True, inline="always")
def _finish(pos, vel, track, sweeps):
    for i in range(pos.shape[0]):
        _raise_vmax(vel, i, track)
    if sweeps > track[3]:
        track[3] = sweeps


@njit(cache=True, fastmath=FASTMATH)
def solve_dashpots(pos, vel, gp, nb, nbc, hst, wkind, wpar, wnear, wst, mp, dt, lam, wlam,
                   track, tol, max_sweeps):
    """Apply every contact's dashpot impulse over ``dt`` (s) to ``vel``, serially in slot
    order: projected Gauss–Seidel until a sweep moves no velocity by more than ``tol``
    (m s-1), at most ``max_sweeps`` sweeps. Returns the number of sweeps."""
    n = pos.shape[0]
    _clear(0, n, lam, wlam)
    sweeps = 0
    while sweeps < max_sweeps:
        sweeps += 1
        if _sweep_rows(0, n, 0, n, True, pos, vel, gp, nb, nbc, hst, wkind, wpar, wnear, wst,
                       mp, dt, lam, wlam) <= tol:
            break
    _finish(pos, vel, track, sweeps)
    return sweeps


@njit(cache=True, fastmath=FASTMATH, parallel=True)
def solve_dashpots_parallel(pos, vel, gp, nb, nbc, hst, wkind, wpar, wnear, wst, mp, dt, lam,
                            wlam, track, tol, max_sweeps, chunk, cw_f):
    """:func:`solve_dashpots` on the chunks' threads: in each sweep the chunk-internal pairs
    and the wall contacts in parallel, then the pairs across chunk boundaries serially.
    ``cw_f`` (C, 8) is the chunks' work space (:mod:`sim.kernels.forces`); column 6 holds
    each chunk's largest speed change of the sweep."""
    n = pos.shape[0]
    nchunk = chunk.shape[0]
    for c in prange(nchunk):
        _clear(chunk[c, 0], chunk[c, 1], lam, wlam)
    sweeps = 0
    while sweeps < max_sweeps:
        sweeps += 1
        for c in prange(nchunk):
            lo = chunk[c, 0]
            hi = chunk[c, 1]
            cw_f[c, 6] = _sweep_rows(lo, hi, lo, hi, True, pos, vel, gp, nb, nbc, hst,
                                     wkind, wpar, wnear, wst, mp, dt, lam, wlam)
        most = 0.0
        for c in range(nchunk):
            most = max(most, cw_f[c, 6])
            ch = _sweep_rows(chunk[c, 0], chunk[c, 1], chunk[c, 1], n, False, pos, vel, gp,
                             nb, nbc, hst, wkind, wpar, wnear, wst, mp, dt, lam, wlam)
            most = max(most, ch)
        if most <= tol:
            break
    _finish(pos, vel, track, sweeps)
    return sweeps


@njit(cache=True)
def dashpots_of(grains, contacts, walls, work, stat, mp, dt, parallel):
    """:func:`solve_dashpots` (or, with ``parallel``, :func:`solve_dashpots_parallel`) on the
    engine's containers (:mod:`sim.state`), to :data:`TOL_V` in at most :data:`MAX_SWEEPS`
    sweeps. Returns the number of sweeps."""
    pos, vel = grains.tq[0], grains.tq[1]
    if parallel:
        return solve_dashpots_parallel(pos, vel, grains.gp, contacts.nb, contacts.nbc,
                                       contacts.hst, walls.wkind, walls.wpar, walls.wnear,
                                       walls.wst, mp, dt, contacts.lam, walls.wlam, stat.track,
                                       TOL_V, MAX_SWEEPS, work.chunk, work.cw_f)
    return solve_dashpots(pos, vel, grains.gp, contacts.nb, contacts.nbc, contacts.hst,
                          walls.wkind, walls.wpar, walls.wnear, walls.wst, mp, dt, contacts.lam,
                          walls.wlam, stat.track, TOL_V, MAX_SWEEPS)
