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
by more than a tolerance (:data:`TOL_V` by default). Each visit lowers that convex function, so
the sweeps converge, and each lowers the kinetic energy of the contact's relative motion: any
dt is stable as far as the dashpots go; the elastic forces keep the usual leapfrog limit
``omega dt < 2``
(``omega = sqrt(k_lin/m_eff)``, ``k_lin = 3/2 E_eff sqrt(R_eff xi)``: ~4e3 s-1 in a bed).

Threads: with C chunks of rows (``chunk[c] = [lo, hi, spill]``, from
:func:`sim.kernels.forces.partition`), each sweep first visits, on chunk c's thread, the pairs
with both grains in ``lo:hi`` and the wall contacts of those rows (no two threads touch the same
grain or slot), then, serially, the pairs that cross into a later chunk (few: the grains are
sorted by cell). The result does not depend on thread timing, nor on the number of threads:
:func:`solve_list_chunked` makes the same visits in the same order on one thread. It differs
from the one-chunk sweep only by the visiting order, within the tolerance.

Two implementations of that solve: :func:`solve_list` / :func:`solve_list_chunked`, which
the stepper uses (:func:`dashpots_of`: on the compact list of the step's contacts that the force
pass writes, :mod:`sim.kernels.dashlist`, warm started from the last step's impulses), and the
slot-order :func:`solve_dashpots` / :func:`solve_dashpots_parallel`, the slow reference the
tests compare it with. :func:`solve_compact` / :func:`solve_compact_parallel` write the list
themselves (:func:`gather_compact`) and then solve on it: the stepper's solve from positions
alone, for the tests and the benchmarks.

Array arguments: positions ``pos`` (N, 3) m and velocities ``vel`` (N, 3) m s-1 in slot order
(``vel`` holds v* on entry and v on return); ``gp`` (N, 3) = [R (m), 1/m (kg-1), 1/I]; the half
list in compressed rows ``nbs`` (N + 1,), ``nb`` (E,) and the entries' states ``hst`` (E,) int8
(non-zero: in contact at the last force evaluation; :class:`sim.state.Contacts`); the walls
``wkind``, ``wpar``, ``wnear``, ``wst`` as in :mod:`sim.kernels.forces`; ``mp`` the model
parameters (:mod:`sim.kernels.contact`); ``lam`` (E,) and ``wlam`` (N, W), N s, the impulses
of the pair entries and wall slots (the compact solve reads them as its warm start;
the reference solve starts from zero); ``track[1]`` (m2 s-2), the largest
squared speed, raised where a grain speeds up, and ``track[3]``, the most sweeps a solve needed
since Python last reset it.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .contact import dashpot_impulse, FASTMATH, MP_A, MP_E_PAIR, MP_E_WALL, MP_W_A, NO_CONTACT
from .forces import CW_ACTIVE_CROSS, CW_ACTIVE_INT
from .dashlist import (place, put_entry, section_end, section_start, DP_G, DP_LAM,
                       DP_LOW, DP_NX, DP_NY, DP_NZ, SEC_BASE, SEC_CAP, SEC_CROSS, SEC_INT)
from .wallgeom import wall_contact_distance

#: default convergence: a sweep that moves no velocity by more than this ends the solve, m s-1
#: (``Simulation(dashpot_tolerance=...)``, the study's ``protocol.dashpot_tolerance``)
TOL_V = 1e-7
#: the tolerances a user may set, m s-1 (below ~1e-12 round-off may keep a sweep from
#: reaching it; above 1e-3 it is coarser than a step's gravity kick)
TOL_V_RANGE = (1e-12, 1e-3)
#: default: a solve stops after this many passes even if not converged (see track[3])
MAX_SWEEPS = 200
#: a pass after the first visits only the entries with a grain whose speed changed by more
#: than this fraction of the tolerance in the pass before (at most 1/2: a change of a
#: separation speed above the tolerance then always marks one of its grains). 1/2 took the
#: least time on recorded 20000-grain solves (1/4: 1.10 times as long, 1: more checking
#: sweeps)
ACTIVE_FRACTION = 0.5


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _raise_vmax(vel, i, track):
    v2 = vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1] + vel[i, 2] * vel[i, 2]
    if v2 > track[1]:
        track[1] = v2


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _pair_geometry(i, j, pos, gp, E_pair):
    """The dashpot's view of the pair (i, j): ``(touching, nx, ny, nz, k_h, sx, ov, m_eff)``
    with n the unit normal from j to i, ``k_h = E_eff sqrt(R_eff)`` (N m-3/2), ``sx = sqrt(ov)``
    (m^1/2), the overlap ``ov`` (m) and ``m_eff`` (kg); so ``c = k_h A sx`` and
    ``f_el = k_h sx ov``. ``touching`` is False (and the rest zero) without overlap."""
    dx = pos[i, 0] - pos[j, 0]
    dy = pos[i, 1] - pos[j, 1]
    dz = pos[i, 2] - pos[j, 2]
    d2 = dx * dx + dy * dy + dz * dz
    rs = gp[i, 0] + gp[j, 0]
    if d2 >= rs * rs or d2 == 0.0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    d = math.sqrt(d2)
    ov = rs - d
    k_h = E_pair * math.sqrt(gp[i, 0] * gp[j, 0] / rs)
    return (True, dx / d, dy / d, dz / d, k_h, math.sqrt(ov), ov,
            1.0 / (gp[i, 1] + gp[j, 1]))


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _wall_geometry(i, w, pos, gp, wkind, wpar, E_wall):
    """As :func:`_pair_geometry` for grain i and wall w: ``(touching, nx, ny, nz, k_h, sx,
    ov)`` (the wall has infinite mass: m_eff = m_i)."""
    dist, nx, ny, nz = wall_contact_distance(wkind, wpar, w, pos[i, 0], pos[i, 1], pos[i, 2])
    ri = gp[i, 0]
    ov = ri - dist
    if ov <= 0.0:
        return False, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return True, nx, ny, nz, E_wall * math.sqrt(ri), math.sqrt(ov), ov


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _visit_pair(i, k, j, pos, vel, gp, lam, E_pair, A, dt):
    """Set the impulse of grain i's list entry k (partner j) to its exact value given the
    others; returns the change of the pair's separation speed, m s-1."""
    touching, nx, ny, nz, k_h, sx, ov, m_eff = _pair_geometry(i, j, pos, gp, E_pair)
    if not touching:
        return 0.0
    im_i = gp[i, 1]
    im_j = gp[j, 1]
    u = ((vel[i, 0] - vel[j, 0]) * nx + (vel[i, 1] - vel[j, 1]) * ny
         + (vel[i, 2] - vel[j, 2]) * nz)
    old = lam[k]
    new = dashpot_impulse(u - old / m_eff, k_h * A * sx, k_h * sx * ov, m_eff, dt)
    step = new - old
    lam[k] = new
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
    touching, nx, ny, nz, k_h, sx, ov = _wall_geometry(i, w, pos, gp, wkind, wpar, E_wall)
    if not touching:
        return 0.0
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
def _sweep_rows(lo, hi, j_lo, j_hi, walls, pos, vel, gp, nbs, nb, hst, wkind, wpar, wnear,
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
        for k in range(nbs[i], nbs[i + 1]):
            if hst[k] == NO_CONTACT:
                continue
            j = nb[k]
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
def _clear(lo, hi, nbs, lam, wlam):
    for k in range(nbs[lo], nbs[hi]):
        lam[k] = 0.0
    for i in range(lo, hi):
        for w in range(wlam.shape[1]):
            wlam[i, w] = 0.0


@njit(cache=True, inline="always")
def _finish(vel, track, sweeps):
    for i in range(vel.shape[0]):
        _raise_vmax(vel, i, track)
    if sweeps > track[3]:
        track[3] = sweeps


@njit(cache=True, fastmath=FASTMATH)
def solve_dashpots(pos, vel, gp, nbs, nb, hst, wkind, wpar, wnear, wst, mp, dt, lam, wlam,
                   track, tol, max_sweeps):
    """Apply every contact's dashpot impulse over ``dt`` (s) to ``vel``, serially in slot
    order: projected Gauss–Seidel until a sweep moves no velocity by more than ``tol``
    (m s-1), at most ``max_sweeps`` sweeps. Returns the number of sweeps."""
    n = pos.shape[0]
    _clear(0, n, nbs, lam, wlam)
    sweeps = 0
    while sweeps < max_sweeps:
        sweeps += 1
        if _sweep_rows(0, n, 0, n, True, pos, vel, gp, nbs, nb, hst, wkind, wpar, wnear, wst,
                       mp, dt, lam, wlam) <= tol:
            break
    _finish(vel, track, sweeps)
    return sweeps


@njit(cache=True, fastmath=FASTMATH, parallel=True)
def solve_dashpots_parallel(pos, vel, gp, nbs, nb, hst, wkind, wpar, wnear, wst, mp, dt, lam,
                            wlam, track, tol, max_sweeps, chunk, cw_f):
    """:func:`solve_dashpots` on the chunks' threads: in each sweep the chunk-internal pairs
    and the wall contacts in parallel, then the pairs across chunk boundaries serially.
    ``cw_f`` (C, 8) is the chunks' work space (:mod:`sim.kernels.forces`); column 6 holds
    each chunk's largest speed change of the sweep."""
    n = pos.shape[0]
    nchunk = chunk.shape[0]
    for c in prange(nchunk):
        _clear(chunk[c, 0], chunk[c, 1], nbs, lam, wlam)
    sweeps = 0
    while sweeps < max_sweeps:
        sweeps += 1
        for c in prange(nchunk):
            lo = chunk[c, 0]
            hi = chunk[c, 1]
            cw_f[c, 6] = _sweep_rows(lo, hi, lo, hi, True, pos, vel, gp, nbs, nb, hst,
                                     wkind, wpar, wnear, wst, mp, dt, lam, wlam)
        most = 0.0
        for c in range(nchunk):
            most = max(most, cw_f[c, 6])
            ch = _sweep_rows(chunk[c, 0], chunk[c, 1], chunk[c, 1], n, False, pos, vel, gp,
                             nbs, nb, hst, wkind, wpar, wnear, wst, mp, dt, lam, wlam)
            most = max(most, ch)
        if most <= tol:
            break
    _finish(vel, track, sweeps)
    return sweeps


# ------------------------------------------------------------------ the compact solve
# The solve the stepper uses. Once per step every live contact's geometry is written into a
# compact list (``dp_ij``, ``dp_f``; :mod:`sim.kernels.dashlist`), so that a sweep touches only
# those rows: no square roots, no inactive slots, no wall geometry. Its impulses start from
# the last step's (``lam``, ``wlam``, carried through rebuilds like the springs): a warm
# start. The solution is the same as :func:`solve_dashpots`' (the problem is strictly convex:
# one minimiser), to the tolerance; :func:`solve_dashpots` stays as the slow reference the
# tests compare with.

@njit(cache=True, fastmath=FASTMATH, inline="always")
def _gather_rows(c, lo, hi, pos, gp, nbs, nb, hst, wkind, wpar, wnear, wst, mp, dt, lam,
                 wlam, dp_ij, dp_f, dp_sec):
    """Write the live contacts of rows lo:hi into chunk c's part of the compact list, with
    their warm-start impulses; zero the impulse of every slot without contact. (The stepper's
    force pass writes the same list as it goes: :func:`sim.kernels.forces._force_rows`.)"""
    E_pair = mp[MP_E_PAIR]
    A = mp[MP_A]
    E_wall = mp[MP_E_WALL]
    A_w = mp[MP_W_A]
    nw = wkind.shape[0]
    e, x = section_start(c, dp_sec)
    for i in range(lo, hi):
        for k in range(nbs[i], nbs[i + 1]):
            if hst[k] == NO_CONTACT:
                lam[k] = 0.0
                continue
            j = nb[k]
            touching, nx, ny, nz, k_h, sx, ov, m_eff = _pair_geometry(i, j, pos, gp, E_pair)
            if not touching:
                lam[k] = 0.0
                continue
            q, e, x = place(j >= hi, e, x)
            put_entry(q, i, j, k, nx, ny, nz, dt * k_h * A * sx, -dt * k_h * sx * ov, m_eff,
                      lam[k], dp_ij, dp_f)
        for w in range(nw):
            if wnear[i, w] == 0:
                continue
            if wst[i, w] == NO_CONTACT:
                wlam[i, w] = 0.0
                continue
            touching, nx, ny, nz, k_h, sx, ov = _wall_geometry(i, w, pos, gp, wkind, wpar,
                                                                E_wall)
            if not touching:
                wlam[i, w] = 0.0
                continue
            q, e, x = place(False, e, x)
            put_entry(q, i, -1 - w, w, nx, ny, nz, dt * k_h * A_w * sx, -dt * k_h * sx * ov,
                      1.0 / gp[i, 1], wlam[i, w], dp_ij, dp_f)
    section_end(c, e, x, dp_sec)


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _warm(start, stop, vel, gp, dp_ij, dp_f):
    """Add the impulses of entries start:stop (column DP_LAM, N s) to their grains'
    velocities: the warm start. (Written out: the same loop through an inlined helper taking
    the arrays, ``_apply(q, lam_q, vel, gp, dp_ij, dp_f)``, took 4-7 times as long, 2 ms of a
    20000-grain step, measured on recorded solves.)"""
    for q in range(start, stop):
        i = dp_ij[q, 0]
        j = dp_ij[q, 1]
        nx = dp_f[q, DP_NX]
        ny = dp_f[q, DP_NY]
        nz = dp_f[q, DP_NZ]
        lam_q = dp_f[q, DP_LAM]
        a = lam_q * gp[i, 1]
        vel[i, 0] += a * nx
        vel[i, 1] += a * ny
        vel[i, 2] += a * nz
        if j >= 0:
            b = lam_q * gp[j, 1]
            vel[j, 0] -= b * nx
            vel[j, 1] -= b * ny
            vel[j, 2] -= b * nz


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _sweep_list(start, count, rows, full, vel, gp, dp_ij, dp_f, chg):
    """One Gauss–Seidel pass over ``count`` entries of the compact list: entries
    ``start:start + count`` (``full``), or the entries ``rows[start:start + count]`` (a
    worklist, :func:`_active_rows`). Each impulse is set to its exact value given the others,
    ``lam = max(-G u_free, -dt f_el)`` with ``u_free = u - lam_old/m_eff``
    (:func:`sim.kernels.contact.dashpot_impulse`); every grain's speed change is added to
    ``chg`` (N,), m s-1. Returns the largest change of a separation speed, m s-1.

    Written for the chain of dependent operations, not for the operation count: consecutive
    entries of a row share grain i, so each visit waits for the last one's ``v_i``. The visit
    computes the change directly, ``step = max(-G u + (G/m_eff - 1) lam_old, -dt f_el -
    lam_old)`` with ``u = v_i.n - v_j.n`` and ``1/m_eff = 1/m_i + 1/m_j``, and every term
    without ``v_i`` (``v_j.n``, ``lam_old``, the clamp) is formed before ``v_i`` is read: only
    ``v_i.n``, one fused multiply-add, the clamp and the update of ``v_i`` stay on the chain.
    The same solve as the textbook form to round-off; 1.13 times faster on recorded
    20000-grain solves (``benchmarks/dashpot_solve.py``'s problems, the two forms
    alternating)."""
    most = 0.0
    for t in range(count):
        q = start + t if full else rows[start + t]
        i = np.uint32(dp_ij[q, 0])      # unsigned: no negative-index wrap (j < 0: a wall)
        j = dp_ij[q, 1]
        ju = np.uint32(j if j >= 0 else 0)
        nx = dp_f[q, DP_NX]
        ny = dp_f[q, DP_NY]
        nz = dp_f[q, DP_NZ]
        g = dp_f[q, DP_G]
        old = dp_f[q, DP_LAM]
        low = dp_f[q, DP_LOW] - old                 # the clamp lam >= -dt f_el, as a change
        im_i = gp[i, 1]
        im_j = gp[ju, 1] if j >= 0 else 0.0
        free = (g * (im_i + im_j) - 1.0) * old      # -G u + free: the unclamped change
        if j >= 0:
            free += g * (vel[ju, 0] * nx + vel[ju, 1] * ny + vel[ju, 2] * nz)
        step = free - g * (vel[i, 0] * nx + vel[i, 1] * ny + vel[i, 2] * nz)
        if step < low:
            step = low
        dp_f[q, DP_LAM] = old + step
        a = step * im_i
        vel[i, 0] += a * nx
        vel[i, 1] += a * ny
        vel[i, 2] += a * nz
        chg[i] += abs(a)
        if j >= 0:
            b = step * im_j
            vel[ju, 0] -= b * nx
            vel[ju, 1] -= b * ny
            vel[ju, 2] -= b * nz
            chg[ju] += abs(b)
        ch = abs(step) * (im_i + im_j)
        if ch > most:
            most = ch
    return most


@njit(cache=True, inline="always")
def _active_rows(start, stop, dp_ij, chg, eps, rows):
    """The worklist of the next pass: the entries of ``start:stop`` with a grain whose speed
    changed by more than ``eps`` (m s-1) in the last pass (``chg``), written to
    ``rows[start:]`` in list order, branch-free. Returns their number."""
    m = 0
    for q in range(start, stop):
        i = np.uint32(dp_ij[q, 0])
        j = dp_ij[q, 1]
        ju = np.uint32(j if j >= 0 else dp_ij[q, 0])
        rows[start + m] = q
        m += (chg[i] > eps) | (chg[ju] > eps)
    return m


@njit(cache=True, inline="always")
def _zero(a, lo, hi):
    for k in range(lo, hi):
        a[k] = 0.0


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _store(start, stop, lam, wlam, dp_ij, dp_f):
    """Keep each entry's impulse in its slot: the next step's warm start."""
    for q in range(start, stop):
        if dp_ij[q, 1] >= 0:
            lam[dp_ij[q, 2]] = dp_f[q, DP_LAM]
        else:
            wlam[dp_ij[q, 0], dp_ij[q, 2]] = dp_f[q, DP_LAM]


@njit(cache=True, fastmath=FASTMATH)
def solve_list(vel, gp, lam, wlam, track, tol, max_sweeps, dp_ij, dp_f, dp_sec, chg, rows):
    """The stepper's dashpot solve on one thread, on the compact list of the step's contacts
    (written by the force pass, or by :func:`gather_compact`; all rows one chunk, ``dp_sec``
    row 0): the warm start from the list's impulses, then Gauss–Seidel passes until a *full*
    sweep moves no velocity by more than ``tol`` (m s-1), or ``max_sweeps`` passes; then each
    impulse is kept in its slot of ``lam``/``wlam`` for the next step. Returns the passes.

    After the first full sweep, a pass visits only the worklist of the entries one of whose
    grains changed speed by more than ``ACTIVE_FRACTION * tol`` in the pass before
    (:func:`_active_rows`); when such a pass moves nothing by more than ``tol``, a full sweep
    checks it, so the solve ends on the same criterion as plain Gauss–Seidel. ``chg`` (N,) and
    ``rows`` (D,) are work space (:class:`sim.state.Work` ``dp_chg``, ``dp_rows``)."""
    b = dp_sec[0, SEC_BASE]
    n = dp_sec[0, SEC_INT]
    eps = ACTIVE_FRACTION * tol
    _warm(b, b + n, vel, gp, dp_ij, dp_f)
    _zero(chg, 0, chg.shape[0])
    most = _sweep_list(b, n, rows, True, vel, gp, dp_ij, dp_f, chg)
    sweeps = 1
    while most > tol and sweeps < max_sweeps:
        m = _active_rows(b, b + n, dp_ij, chg, eps, rows)
        _zero(chg, 0, chg.shape[0])
        sweeps += 1
        most = _sweep_list(b, m, rows, False, vel, gp, dp_ij, dp_f, chg)
        if most <= tol and sweeps < max_sweeps:      # quiet: a full sweep checks
            sweeps += 1
            most = _sweep_list(b, n, rows, True, vel, gp, dp_ij, dp_f, chg)
    _store(b, b + n, lam, wlam, dp_ij, dp_f)
    _finish(vel, track, sweeps)
    return sweeps


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _chunk_sweep(c, full, vel, gp, dp_ij, dp_f, dp_sec, chg, rows, chunk, cw_i):
    """Chunk c's share of a pass: its grains' speed changes ``chg`` zeroed, then its internal
    entries (or their worklist, ``cw_i[c, CW_ACTIVE_INT]`` rows) swept. Returns its largest
    change, m s-1."""
    _zero(chg, chunk[c, 0], chunk[c, 1])
    count = dp_sec[c, SEC_INT] if full else cw_i[c, CW_ACTIVE_INT]
    return _sweep_list(dp_sec[c, SEC_BASE], count, rows, full, vel, gp, dp_ij, dp_f, chg)


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _crossing_sweeps(full, vel, gp, dp_ij, dp_f, dp_sec, chg, rows, cw_i, cw_f):
    """The serial end of a pass: the entries across chunk boundaries (or their worklists,
    ``cw_i[c, CW_ACTIVE_CROSS]``), chunk after chunk. Returns the pass's largest change, the
    chunks' own ones (``cw_f[c, 6]``) included."""
    most = 0.0
    for c in range(dp_sec.shape[0]):
        most = max(most, cw_f[c, 6])
        x = dp_sec[c, SEC_BASE] + dp_sec[c, SEC_CAP] - dp_sec[c, SEC_CROSS]
        count = dp_sec[c, SEC_CROSS] if full else cw_i[c, CW_ACTIVE_CROSS]
        most = max(most, _sweep_list(x, count, rows, full, vel, gp, dp_ij, dp_f, chg))
    return most


@njit(cache=True, inline="always")
def _chunk_worklists(c, eps, dp_ij, dp_sec, chg, rows, cw_i):
    """Chunk c's worklists of the next pass (:func:`_active_rows`), internal and crossing,
    counted in ``cw_i[c, CW_ACTIVE_INT]``, ``cw_i[c, CW_ACTIVE_CROSS]``. Only reads ``chg``."""
    b = dp_sec[c, SEC_BASE]
    x = b + dp_sec[c, SEC_CAP] - dp_sec[c, SEC_CROSS]
    cw_i[c, CW_ACTIVE_INT] = _active_rows(b, b + dp_sec[c, SEC_INT], dp_ij, chg, eps, rows)
    cw_i[c, CW_ACTIVE_CROSS] = _active_rows(x, x + dp_sec[c, SEC_CROSS], dp_ij, chg, eps, rows)


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _chunk_warm(c, vel, gp, dp_ij, dp_f, dp_sec):
    """Chunk c's internal entries: their impulses applied to the velocities (warm start)."""
    b = dp_sec[c, SEC_BASE]
    _warm(b, b + dp_sec[c, SEC_INT], vel, gp, dp_ij, dp_f)


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _crossing_warm(vel, gp, dp_ij, dp_f, dp_sec):
    """The entries across chunk boundaries, warm started chunk after chunk."""
    for c in range(dp_sec.shape[0]):
        e = dp_sec[c, SEC_BASE] + dp_sec[c, SEC_CAP]
        _warm(e - dp_sec[c, SEC_CROSS], e, vel, gp, dp_ij, dp_f)


@njit(cache=True, fastmath=FASTMATH, inline="always")
def _chunk_store(c, lam, wlam, dp_ij, dp_f, dp_sec):
    """Chunk c's impulses, internal and crossing, kept in their slots (:func:`_store`)."""
    b = dp_sec[c, SEC_BASE]
    e = b + dp_sec[c, SEC_CAP]
    _store(b, b + dp_sec[c, SEC_INT], lam, wlam, dp_ij, dp_f)
    _store(e - dp_sec[c, SEC_CROSS], e, lam, wlam, dp_ij, dp_f)


# Each step of the chunked solve comes twice, as a loop over the chunks on Numba's threads
# (prange) and the same loop on one thread (range), around the one body above: the same
# visits in the same order, so the same numbers whatever the threads.
@njit(cache=True, fastmath=FASTMATH, parallel=True)
def _pass_parallel(full, vel, gp, dp_ij, dp_f, dp_sec, chg, rows, chunk, cw_i, cw_f):
    """One pass of :func:`solve_list_chunked`: every chunk's share (:func:`_chunk_sweep`) in
    parallel, then :func:`_crossing_sweeps` serially. The worklists of the pass were read
    from ``chg`` before, in a separate parallel region: Numba fuses adjacent parallel loops
    over the same range, which would let one chunk zero what another still reads. Returns
    the largest change, m s-1."""
    for c in prange(dp_sec.shape[0]):
        cw_f[c, 6] = _chunk_sweep(c, full, vel, gp, dp_ij, dp_f, dp_sec, chg, rows, chunk, cw_i)
    return _crossing_sweeps(full, vel, gp, dp_ij, dp_f, dp_sec, chg, rows, cw_i, cw_f)


@njit(cache=True, fastmath=FASTMATH)
def _pass_serial(full, vel, gp, dp_ij, dp_f, dp_sec, chg, rows, chunk, cw_i, cw_f):
    """:func:`_pass_parallel` on one thread."""
    for c in range(dp_sec.shape[0]):
        cw_f[c, 6] = _chunk_sweep(c, full, vel, gp, dp_ij, dp_f, dp_sec, chg, rows, chunk, cw_i)
    return _crossing_sweeps(full, vel, gp, dp_ij, dp_f, dp_sec, chg, rows, cw_i, cw_f)


@njit(cache=True, parallel=True)
def _worklists_parallel(eps, dp_ij, dp_sec, chg, rows, cw_i):
    """Every chunk's worklists of the next pass (:func:`_chunk_worklists`) in parallel."""
    for c in prange(dp_sec.shape[0]):
        _chunk_worklists(c, eps, dp_ij, dp_sec, chg, rows, cw_i)


@njit(cache=True)
def _worklists_serial(eps, dp_ij, dp_sec, chg, rows, cw_i):
    """:func:`_worklists_parallel` on one thread."""
    for c in range(dp_sec.shape[0]):
        _chunk_worklists(c, eps, dp_ij, dp_sec, chg, rows, cw_i)


@njit(cache=True, fastmath=FASTMATH, parallel=True)
def _warm_parallel(vel, gp, dp_ij, dp_f, dp_sec):
    """The warm start: the chunks' internal entries in parallel, then the crossing ones."""
    for c in prange(dp_sec.shape[0]):
        _chunk_warm(c, vel, gp, dp_ij, dp_f, dp_sec)
    _crossing_warm(vel, gp, dp_ij, dp_f, dp_sec)


@njit(cache=True, fastmath=FASTMATH)
def _warm_serial(vel, gp, dp_ij, dp_f, dp_sec):
    """:func:`_warm_parallel` on one thread."""
    for c in range(dp_sec.shape[0]):
        _chunk_warm(c, vel, gp, dp_ij, dp_f, dp_sec)
    _crossing_warm(vel, gp, dp_ij, dp_f, dp_sec)


@njit(cache=True, fastmath=FASTMATH, parallel=True)
def _store_parallel(lam, wlam, dp_ij, dp_f, dp_sec):
    """Every chunk's impulses kept in their slots (:func:`_chunk_store`), in parallel."""
    for c in prange(dp_sec.shape[0]):
        _chunk_store(c, lam, wlam, dp_ij, dp_f, dp_sec)


@njit(cache=True, fastmath=FASTMATH)
def _store_serial(lam, wlam, dp_ij, dp_f, dp_sec):
    """:func:`_store_parallel` on one thread."""
    for c in range(dp_sec.shape[0]):
        _chunk_store(c, lam, wlam, dp_ij, dp_f, dp_sec)


@njit(cache=True, inline="always")
def _pass(parallel, full, vel, gp, dp_ij, dp_f, dp_sec, chg, rows, chunk, cw_i, cw_f):
    if parallel:
        return _pass_parallel(full, vel, gp, dp_ij, dp_f, dp_sec, chg, rows, chunk, cw_i, cw_f)
    return _pass_serial(full, vel, gp, dp_ij, dp_f, dp_sec, chg, rows, chunk, cw_i, cw_f)


@njit(cache=True, fastmath=FASTMATH)
def solve_list_chunked(vel, gp, lam, wlam, track, tol, max_sweeps, chunk, cw_i, cw_f, dp_ij,
                       dp_f, dp_sec, chg, rows, parallel):
    """:func:`solve_list` over the row chunks ``chunk``, on Numba's threads with ``parallel``,
    else on one thread chunk after chunk, with the same numbers either way. Per pass: each
    chunk's internal entries (pairs within its rows, its rows' wall contacts), or their
    worklist, then the pairs across chunk boundaries serially (``cw_f[c, 6]`` holds chunk c's
    largest change of the pass; ``cw_i[c, CW_ACTIVE_*]`` its worklists' lengths). On one
    thread the chunks cost no parallel region per pass (some 40 a step)."""
    eps = ACTIVE_FRACTION * tol
    if parallel:
        _warm_parallel(vel, gp, dp_ij, dp_f, dp_sec)
    else:
        _warm_serial(vel, gp, dp_ij, dp_f, dp_sec)
    most = _pass(parallel, True, vel, gp, dp_ij, dp_f, dp_sec, chg, rows, chunk, cw_i, cw_f)
    sweeps = 1
    while most > tol and sweeps < max_sweeps:
        if parallel:
            _worklists_parallel(eps, dp_ij, dp_sec, chg, rows, cw_i)
        else:
            _worklists_serial(eps, dp_ij, dp_sec, chg, rows, cw_i)
        sweeps += 1
        most = _pass(parallel, False, vel, gp, dp_ij, dp_f, dp_sec, chg, rows, chunk, cw_i,
                     cw_f)
        if most <= tol and sweeps < max_sweeps:      # quiet: a full sweep checks
            sweeps += 1
            most = _pass(parallel, True, vel, gp, dp_ij, dp_f, dp_sec, chg, rows, chunk, cw_i,
                         cw_f)
    if parallel:
        _store_parallel(lam, wlam, dp_ij, dp_f, dp_sec)
    else:
        _store_serial(lam, wlam, dp_ij, dp_f, dp_sec)
    _finish(vel, track, sweeps)
    return sweeps


@njit(cache=True, fastmath=FASTMATH)
def gather_compact(pos, gp, nbs, nb, hst, wkind, wpar, wnear, wst, mp, dt, lam, wlam, chunk,
                   dp_ij, dp_f, dp_sec):
    """Write the compact list of every chunk's live contacts (laid out by
    :func:`dashpot_list_need` for the same ``chunk``), as the stepper's force pass does."""
    for c in range(chunk.shape[0]):
        _gather_rows(c, chunk[c, 0], chunk[c, 1], pos, gp, nbs, nb, hst, wkind, wpar, wnear,
                     wst, mp, dt, lam, wlam, dp_ij, dp_f, dp_sec)


@njit(cache=True, fastmath=FASTMATH)
def solve_compact(pos, vel, gp, nbs, nb, hst, wkind, wpar, wnear, wst, mp, dt, lam, wlam,
                  track, tol, max_sweeps, dp_ij, dp_f, dp_sec, chg, rows):
    """:func:`gather_compact` then :func:`solve_list`, serially (``dp_sec`` laid out with
    ``chunk = [[0, N, 0]]``): the stepper's solve from the positions, for the tests and the
    benchmarks."""
    _gather_rows(0, 0, pos.shape[0], pos, gp, nbs, nb, hst, wkind, wpar, wnear, wst, mp, dt,
                 lam, wlam, dp_ij, dp_f, dp_sec)
    return solve_list(vel, gp, lam, wlam, track, tol, max_sweeps, dp_ij, dp_f, dp_sec, chg,
                      rows)


@njit(cache=True, fastmath=FASTMATH)
def solve_compact_parallel(pos, vel, gp, nbs, nb, hst, wkind, wpar, wnear, wst, mp, dt, lam,
                           wlam, track, tol, max_sweeps, chunk, cw_i, cw_f, dp_ij, dp_f,
                           dp_sec, chg, rows):
    """:func:`gather_compact` then :func:`solve_list_chunked` on ``chunk``, on Numba's
    threads."""
    gather_compact(pos, gp, nbs, nb, hst, wkind, wpar, wnear, wst, mp, dt, lam, wlam, chunk,
                   dp_ij, dp_f, dp_sec)
    return solve_list_chunked(vel, gp, lam, wlam, track, tol, max_sweeps, chunk, cw_i, cw_f,
                              dp_ij, dp_f, dp_sec, chg, rows, True)


@njit(cache=True)
def dashpots_of(grains, contacts, walls, work, stat, tol, parallel):
    """The step's dashpot solve on the engine's containers (:mod:`sim.state`), on the compact
    list that the step's force pass wrote, until a full sweep moves no velocity by more than
    ``tol`` (m s-1), in at most :data:`MAX_SWEEPS` passes: :func:`solve_list_chunked` for an
    engine of several row chunks (on Numba's threads with ``parallel``; the same numbers on
    one thread) and :func:`solve_list` for one. Returns the number of passes. (The stepper
    checks that the list fits when it starts and at every rebuild: ``OVERFLOW_DASHPOT``.)"""
    if parallel or work.chunk.shape[0] > 1:
        return solve_list_chunked(grains.tq[1], grains.gp, contacts.lam, walls.wlam,
                                  stat.track, tol, MAX_SWEEPS, work.chunk, work.cw_i,
                                  work.cw_f, work.dp_ij, work.dp_f, work.dp_sec, work.dp_chg,
                                  work.dp_rows, parallel)
    return solve_list(grains.tq[1], grains.gp, contacts.lam, walls.wlam, stat.track, tol,
                      MAX_SWEEPS, work.dp_ij, work.dp_f, work.dp_sec, work.dp_chg,
                      work.dp_rows)
