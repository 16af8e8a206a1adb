"""Force and torque accumulation over the half list and the walls (one step's worth).

Equations (paper eqs. 2–6, conventions of :mod:`sim.kernels.contact`): for a pair (i, j) with
``n = (x_i - x_j)/|x_i - x_j|``, overlap ``xi = R_i + R_j - |x_i - x_j|``, ``R_eff = R_i R_j /
(R_i + R_j)``, ``dxi/dt = -(v_i - v_j) . n``, lever arms to the contact point (the middle of
the overlap) ``a_i = R_i - xi/2``, ``a_j = R_j - xi/2`` and contact-point velocity
``vc = v_i - v_j - (a_i w_i + a_j w_j) x n``:

* grain i gets ``F = f_n n + F_t``, grain j gets ``-F``;
* torques ``tau_i = -a_i n x F_t`` and ``tau_j = -a_j n x F_t``.

Because ``a_i + a_j = |x_i - x_j|`` both forces act at the same point, so angular momentum is
conserved exactly. Grain–wall contacts use the same expressions with the wall as a body of
infinite mass at rest, ``R_eff = R_i``, the wall's parameters (``E_eff``, A, k_t, gamma_t, mu_s,
mu_d; by default the grains') and the lever arm ``a = R_i - xi`` (the contact point lies on the
wall surface; the contact point's velocity: :mod:`sim.kernels.wallkin`).

With the "implicit" integrator (``mp[MP_SPLIT]`` = 1) ``f_n`` in ``F`` is only the elastic push
``E_eff sqrt(R_eff) xi^(3/2)``: the dashpot is solved afterwards by
:mod:`sim.kernels.dissipation`, and the tangential force's Coulomb limit uses the step's
paper's normal force at the current velocity
(:func:`sim.kernels.contact.split_normal_force`).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .blocks import block_rows
from .contact import (FASTMATH, normal_force, split_normal_force, tangential_force,
                      tangential_force_rule, wall_spring_path, MP_E_PAIR, MP_E_WALL, MP_A, MP_KT,
                      MP_GT, MP_MUS, MP_MUD, MP_MAXOV, MP_W_A, MP_W_KT, MP_W_GT, MP_W_MUS,
                      MP_W_MUD, MP_W_DECAY, MP_W_DT, MP_SPLIT, MP_RULE, MP_W_RULE, MP_REGIME,
                      MP_W_SLIP, NO_CONTACT)
from .dashlist import place, put_entry, section_end, section_start
from .status import (ST_CODE, ST_I, ST_J, ST_WALL, ST_PAIR_CONTACTS, ST_WALL_CONTACTS,
                     ERR_OVERLAP, ERR_WALL_OVERLAP, OK)
from .wallgeom import wall_contact_distance
from .wallkin import grain_motion, wall_contact_velocity, wall_sliding


#: per-chunk work array columns (int64); the last two: the lengths of the chunk's worklists
#: in a dashpot solve (:func:`sim.kernels.dissipation.solve_list_chunked`)
CW_CODE, CW_I, CW_J, CW_PAIRS, CW_WALLS, CW_ACTIVE_INT, CW_ACTIVE_CROSS = range(7)
CW_SIZE = 8


@njit(cache=True, inline="always")
def _report_overlap(c, cw_i, cw_f, code, i, other, ov, scale):
    """Record in chunk ``c``'s work arrays that grain ``i`` overlaps ``other`` (a grain, or a
    wall's index for ``ERR_WALL_OVERLAP``) by ``ov`` (m), more than allowed for its length
    ``scale`` (m: R_eff for a pair, the grain's radius for a wall); :func:`_finish` reports the
    first chunk's error in the status array."""
    cw_i[c, CW_CODE] = code
    cw_i[c, CW_I] = i
    cw_i[c, CW_J] = other
    cw_f[c, 0] = ov
    cw_f[c, 1] = scale


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", inline="always")
def _force_rows(c, pos, vel, omega, vscale, gp, nbs, nb, hist, hst, wkind, wpar, wnear, whist,
                wst, mp, dt, f, tau, spf, spt, chunk, cw_i, cw_f, lam, wlam, listing, dp_ij,
                dp_f, dp_sec):
    """Forces of the rows ``lo:hi = chunk[c, :2]`` (chunk ``c``): own rows are written
    directly, rows of later chunks (``j >= hi``) go to this chunk's spill buffers ``spf``,
    ``spt`` (C, S, 3) at ``j - hi``. Counts and errors go to ``cw_i[c]``, ``cw_f[c]``.

    With ``listing`` ("implicit") every live contact also gets its entry in chunk c's part of
    the compact dashpot list (:mod:`sim.kernels.dashlist`: its normal, ``c dt``, the clamp
    ``-dt f_el``, m_eff and the warm start from ``lam``/``wlam``), from the geometry computed
    here: what a separate gather pass would compute again. A contact that ends loses its
    impulse with its spring (where ``lam`` has columns)."""
    E_pair = mp[MP_E_PAIR]
    E_wall = mp[MP_E_WALL]
    A = mp[MP_A]
    kt = mp[MP_KT]
    gt = mp[MP_GT]
    mus = mp[MP_MUS]
    mud = mp[MP_MUD]
    maxov = mp[MP_MAXOV]
    A_w = mp[MP_W_A]
    kt_w = mp[MP_W_KT]
    gt_w = mp[MP_W_GT]
    mus_w = mp[MP_W_MUS]
    mud_w = mp[MP_W_MUD]
    decay_w = mp[MP_W_DECAY]
    dt_w = mp[MP_W_DT]
    split = mp[MP_SPLIT] > 0.5      # "implicit": elastic normal force here, dashpot later
    # the readings of the tangential law (contact.tangential_force_rule); the paper's stated
    # law (rules 0, regime 0, no slip length) takes the inlined default kernel
    rule = int(mp[MP_RULE])
    rule_w = int(mp[MP_W_RULE])
    regime = int(mp[MP_REGIME])
    slip_w = mp[MP_W_SLIP]
    wall_path = whist.shape[2] > 3  # [wall] spring_length: column 3 holds the slip path
    stated_pair = rule == 0 and regime == 0
    stated_wall = rule_w == 0 and regime == 0 and not wall_path
    lo = chunk[c, 0]
    hi = chunk[c, 1]
    nw = wkind.shape[0]
    keep_lam = lam.shape[0] > 0
    e, x = section_start(c, dp_sec)      # the list's fill points (with listing)
    for i in range(lo, hi):
        f[i, 0] = 0.0
        f[i, 1] = 0.0
        f[i, 2] = 0.0
        tau[i, 0] = 0.0
        tau[i, 1] = 0.0
        tau[i, 2] = 0.0
    for s in range(chunk[c, 2]):
        for a in range(3):
            spf[c, s, a] = 0.0
            spt[c, s, a] = 0.0
    n_pair = 0
    n_wall = 0
    for i in range(lo, hi):
        xi_ = pos[i, 0]
        yi = pos[i, 1]
        zi = pos[i, 2]
        ri = gp[i, 0]
        vix, viy, viz, wix, wiy, wiz = grain_motion(vel, omega, vscale, i)
        fxi = 0.0
        fyi = 0.0
        fzi = 0.0
        txi = 0.0
        tyi = 0.0
        tzi = 0.0
        # unsigned entry and grain indices: no negative-index wrap on every access
        for k in range(np.uint64(nbs[i]), np.uint64(nbs[i + 1])):
            j = np.uint32(nb[k])
            dx = xi_ - pos[j, 0]
            dy = yi - pos[j, 1]
            dz = zi - pos[j, 2]
            d2 = dx * dx + dy * dy + dz * dz
            rj = gp[j, 0]
            rs = ri + rj
            if d2 >= rs * rs:
                if hst[k] != NO_CONTACT:
                    hst[k] = NO_CONTACT
                    hist[k, 0] = 0.0
                    hist[k, 1] = 0.0
                    hist[k, 2] = 0.0
                    if keep_lam:
                        lam[k] = 0.0
                continue
            d = math.sqrt(d2)
            nx = dx / d
            ny = dy / d
            nz = dz / d
            ov = rs - d
            reff = ri * rj / rs
            if ov > maxov * reff:
                _report_overlap(c, cw_i, cw_f, ERR_OVERLAP, i, j, ov, reff)
                return
            n_pair += 1
            # relative velocity at the contact point
            ai = ri - 0.5 * ov
            aj = rj - 0.5 * ov
            wx = ai * wix + aj * omega[j, 0] * vscale
            wy = ai * wiy + aj * omega[j, 1] * vscale
            wz = ai * wiz + aj * omega[j, 2] * vscale
            vrx = vix - vel[j, 0] * vscale
            vry = viy - vel[j, 1] * vscale
            vrz = viz - vel[j, 2] * vscale
            # the normal part is v_r's alone ((a_i w_i + a_j w_j) x n is tangential), so the
            # tangential one is v_t = v_r - (v_r . n) n - (a_i w_i + a_j w_j) x n
            vn = (vrx * dx + vry * dy + vrz * dz) / d      # v_r . n, begun before n is known
            xi_dot = -vn
            vtx = vrx - vn * nx - (wy * nz - wz * ny)
            vty = vry - vn * ny - (wz * nx - wx * nz)
            vtz = vrz - vn * nz - (wx * ny - wy * nx)
            if split:
                # applied: the elastic part; Coulomb limit: the paper's law at this velocity
                fn_push, fn, cn = split_normal_force(E_pair, reff, ov, xi_dot, A)
                if listing:     # the dashpot c = E_eff sqrt(R_eff xi) A, clamp -dt f_el
                    q, e, x = place(j >= hi, e, x)
                    put_entry(q, i, j, k, nx, ny, nz, dt * cn, -dt * fn_push,
                              1.0 / (gp[i, 1] + gp[j, 1]), lam[k], dp_ij, dp_f)
            else:
                fn = normal_force(E_pair, reff, ov, xi_dot, A)
                fn_push = fn
            if stated_pair:
                ftx, fty, ftz, zx, zy, zz, st = tangential_force(
                    nx, ny, nz, vtx, vty, vtz, hist[k, 0], hist[k, 1], hist[k, 2], hst[k], fn,
                    dt, kt, gt, mus, mud)
            else:
                ftx, fty, ftz, zx, zy, zz, st = tangential_force_rule(
                    nx, ny, nz, vtx, vty, vtz, hist[k, 0], hist[k, 1], hist[k, 2], hst[k], fn,
                    dt, kt, gt, mus, mud, rule, regime)
            hist[k, 0] = zx
            hist[k, 1] = zy
            hist[k, 2] = zz
            hst[k] = st
            fx = fn_push * nx + ftx
            fy = fn_push * ny + fty
            fz = fn_push * nz + ftz
            fxi += fx
            fyi += fy
            fzi += fz
            # n x F_t
            cx = ny * ftz - nz * fty
            cy = nz * ftx - nx * ftz
            cz = nx * fty - ny * ftx
            if j < hi:                      # a row of this chunk: write directly
                f[j, 0] -= fx
                f[j, 1] -= fy
                f[j, 2] -= fz
                tau[j, 0] -= aj * cx
                tau[j, 1] -= aj * cy
                tau[j, 2] -= aj * cz
            else:                           # a later chunk's row: this chunk's spill buffer
                q = j - hi
                spf[c, q, 0] -= fx
                spf[c, q, 1] -= fy
                spf[c, q, 2] -= fz
                spt[c, q, 0] -= aj * cx
                spt[c, q, 1] -= aj * cy
                spt[c, q, 2] -= aj * cz
            txi -= ai * cx
            tyi -= ai * cy
            tzi -= ai * cz
        # walls
        for w in range(nw):
            if wnear[i, w] == 0:
                continue
            dist, nx, ny, nz = wall_contact_distance(wkind, wpar, w, xi_, yi, zi)
            ov = ri - dist
            if ov <= 0.0:
                if wst[i, w] != NO_CONTACT:
                    wst[i, w] = NO_CONTACT
                    whist[i, w, 0] = 0.0
                    whist[i, w, 1] = 0.0
                    whist[i, w, 2] = 0.0
                    if wall_path:
                        whist[i, w, 3] = 0.0
                    if keep_lam:
                        wlam[i, w] = 0.0
                continue
            if ov > maxov * ri:
                _report_overlap(c, cw_i, cw_f, ERR_WALL_OVERLAP, i, w, ov, ri)
                return
            n_wall += 1
            ai = dist
            vn, vtx, vty, vtz = wall_contact_velocity(vix, viy, viz, wix, wiy, wiz, nx, ny, nz,
                                                      ai)
            vtz = wall_sliding(vtz, wpar[w, 7])
            xi_dot = -vn
            if split:
                fn_push, fn, cn = split_normal_force(E_wall, ri, ov, xi_dot, A_w)
                if listing:
                    q, e, x = place(False, e, x)
                    put_entry(q, i, -1 - w, w, nx, ny, nz, dt * cn, -dt * fn_push,
                              1.0 / gp[i, 1], wlam[i, w], dp_ij, dp_f)
            else:
                fn = normal_force(E_wall, ri, ov, xi_dot, A_w)
                fn_push = fn
            # the wall spring's memory: zeta <- decay_w zeta + v_t dt_w (1 and dt: the paper)
            if stated_wall:
                ftx, fty, ftz, zx, zy, zz, st = tangential_force(
                    nx, ny, nz, vtx, vty, vtz, whist[i, w, 0] * decay_w,
                    whist[i, w, 1] * decay_w, whist[i, w, 2] * decay_w, wst[i, w], fn, dt_w,
                    kt_w, gt_w, mus_w, mud_w)
            else:
                decay = decay_w     # forgotten after a slip length: decay 0 this step
                if wall_path:
                    path, forget = wall_spring_path(whist[i, w, 3], vtx, vty, vtz, dt, slip_w)
                    whist[i, w, 3] = path
                    if forget:
                        decay = 0.0
                ftx, fty, ftz, zx, zy, zz, st = tangential_force_rule(
                    nx, ny, nz, vtx, vty, vtz, whist[i, w, 0] * decay, whist[i, w, 1] * decay,
                    whist[i, w, 2] * decay, wst[i, w], fn, dt_w, kt_w, gt_w, mus_w, mud_w,
                    rule_w, regime)
            whist[i, w, 0] = zx
            whist[i, w, 1] = zy
            whist[i, w, 2] = zz
            wst[i, w] = st
            fxi += fn_push * nx + ftx
            fyi += fn_push * ny + fty
            fzi += fn_push * nz + ftz
            txi -= ai * (ny * ftz - nz * fty)
            tyi -= ai * (nz * ftx - nx * ftz)
            tzi -= ai * (nx * fty - ny * ftx)
        f[i, 0] += fxi
        f[i, 1] += fyi
        f[i, 2] += fzi
        tau[i, 0] += txi
        tau[i, 1] += tyi
        tau[i, 2] += tzi
    if listing:
        section_end(c, e, x, dp_sec)
    cw_i[c, CW_PAIRS] = n_pair
    cw_i[c, CW_WALLS] = n_wall
    cw_i[c, CW_CODE] = OK



@njit(cache=True)
def _finish(f, tau, spf, spt, chunk, cw_i, cw_f, status, errval):
    """Add the spill buffers to the rows they belong to; gather counts and the first error."""
    nchunk = cw_i.shape[0]
    for c in range(nchunk):
        hi = chunk[c, 1]
        for q in range(chunk[c, 2]):
            for a in range(3):
                f[hi + q, a] += spf[c, q, a]
                tau[hi + q, a] += spt[c, q, a]
    n_pair = 0
    n_wall = 0
    for c in range(nchunk):
        code = cw_i[c, CW_CODE]
        if code != OK:
            status[ST_CODE] = code
            status[ST_I] = cw_i[c, CW_I]
            if code == ERR_OVERLAP:
                status[ST_J] = cw_i[c, CW_J]
            else:
                status[ST_WALL] = cw_i[c, CW_J]
            errval[0] = cw_f[c, 0]
            errval[1] = cw_f[c, 1]
            return code
        n_pair += cw_i[c, CW_PAIRS]
        n_wall += cw_i[c, CW_WALLS]
    status[ST_PAIR_CONTACTS] = n_pair
    status[ST_WALL_CONTACTS] = n_wall
    return OK


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def compute_forces(pos, vel, omega, vscale, gp, nbs, nb, hist, hst, wkind, wpar, wact,
                   wnear, whist, wst, mp, dt, f, tau, spf, spt, chunk, cw_i, cw_f,
                   status, errval, lam, wlam, listing, dp_ij, dp_f, dp_sec):
    """Accumulate contact forces ``f`` (N) and torques ``tau`` (N m), both (N, 3), and advance
    every contact spring (``hist``, ``whist``) by one step ``dt`` (s); serial, over the chunks
    of ``chunk`` in turn.

    The arrays are fields of the engine's containers, named as there (:mod:`sim.state` gives
    their units and shapes); :func:`forces_of` hands them over from the containers.
    ``pos = tq[0]``; ``vel * vscale`` and ``omega * vscale`` (``tq[1]``, ``rq[1]``) are the
    velocities (m s-1, rad s-1): Gear passes its scaled derivatives with ``vscale = 1/dt``,
    Verlet its velocities with ``vscale = 1``. ``mp`` are the contact parameters
    (:meth:`sim.ContactModel.as_array`). The rows are split into T = ``cw_i.shape[0]`` chunks,
    ``chunk[c] = [lo, hi, spill rows]`` (from :func:`partition`); pairs reaching into a later
    chunk go through the spill buffers ``spf``, ``spt``. With ``listing`` (the "implicit"
    integrator, ``mp[MP_SPLIT]`` = 1) the pass also writes the compact dashpot list ``dp_ij``,
    ``dp_f``, ``dp_sec`` of :mod:`sim.kernels.dashlist` (laid out beforehand by
    :func:`sim.kernels.dashlist.dashpot_list_need`, and big enough), warm started from the
    impulses ``lam``, ``wlam``. Returns ``OK`` or an error code (``status``/``errval`` name the
    grains and the overlap).
    """
    nchunk = cw_i.shape[0]
    for c in range(nchunk):
        # (no more than 30 arguments: Numba cannot inline more into a prange loop)
        _force_rows(c, pos, vel, omega, vscale, gp, nbs, nb, hist, hst, wkind, wpar, wnear,
                    whist, wst, mp, dt, f, tau, spf, spt, chunk, cw_i, cw_f, lam, wlam, listing,
                    dp_ij, dp_f, dp_sec)
    return _finish(f, tau, spf, spt, chunk, cw_i, cw_f, status, errval)


@njit(cache=True, fastmath=FASTMATH, error_model="numpy", parallel=True)
def compute_forces_parallel(pos, vel, omega, vscale, gp, nbs, nb, hist, hst, wkind, wpar,
                            wact, wnear, whist, wst, mp, dt, f, tau, spf, spt, chunk, cw_i,
                            cw_f, status, errval, lam, wlam, listing, dp_ij, dp_f, dp_sec):
    """:func:`compute_forces` with the chunks on parallel threads. No two threads write the
    same memory: a chunk writes its own rows, its own contact slots (the half list stores a
    pair in the row of its lower index) and its own spill buffer."""
    nchunk = cw_i.shape[0]
    for c in prange(nchunk):
        # (no more than 30 arguments: Numba cannot inline more into a prange loop)
        _force_rows(c, pos, vel, omega, vscale, gp, nbs, nb, hist, hst, wkind, wpar, wnear,
                    whist, wst, mp, dt, f, tau, spf, spt, chunk, cw_i, cw_f, lam, wlam, listing,
                    dp_ij, dp_f, dp_sec)
    return _finish(f, tau, spf, spt, chunk, cw_i, cw_f, status, errval)


@njit(cache=True)
def forces_of(grains, contacts, walls, work, stat, vscale, mp, dt, parallel, listing):
    """:func:`compute_forces` (or, with ``parallel``, :func:`compute_forces_parallel`) on the
    engine's containers (:mod:`sim.state`): ``pos``, ``vel``, ``omega`` are ``grains.tq[0]``,
    ``grains.tq[1]``, ``grains.rq[1]``; the other arrays are the fields of the same names
    (``listing``: write the compact dashpot list ``work.dp_ij``, ``work.dp_f``).

    The force kernels themselves take the arrays one by one: handing them the containers made
    the hot loop about 3 % slower (measured with ``benchmarks/state_ab.py``)."""
    tq, rq = grains.tq, grains.rq
    if parallel:
        return compute_forces_parallel(tq[0], tq[1], rq[1], vscale, grains.gp, contacts.nbs,
                                       contacts.nb, contacts.hist, contacts.hst, walls.wkind,
                                       walls.wpar, walls.wact, walls.wnear, walls.whist,
                                       walls.wst, mp, dt, grains.f, grains.tau, work.spf,
                                       work.spt, work.chunk, work.cw_i, work.cw_f, stat.status,
                                       stat.errval, contacts.lam, walls.wlam, listing,
                                       work.dp_ij, work.dp_f, work.dp_sec)
    return compute_forces(tq[0], tq[1], rq[1], vscale, grains.gp, contacts.nbs, contacts.nb,
                          contacts.hist, contacts.hst, walls.wkind, walls.wpar, walls.wact,
                          walls.wnear, walls.whist, walls.wst, mp, dt, grains.f, grains.tau,
                          work.spf, work.spt, work.chunk, work.cw_i, work.cw_f, stat.status,
                          stat.errval, contacts.lam, walls.wlam, listing, work.dp_ij,
                          work.dp_f, work.dp_sec)


#: cost weights of :func:`partition`: a row, a list entry, a live contact on top of its
#: entry, a wall candidate. Measured in situ on 2 threads (the cycle counts of each chunk's
#: force pass, 20000 grains, flowing and settled, Verlet 5e-6 s; docs/performance.md,
#: "Threads inside a task"): with the earlier weights 1, 1, 2, 0 the chunk holding the top of
#: the bed ran 2.3-3 % over the mean, with these 0.2-1 %.
COST_ROW, COST_ENTRY, COST_CONTACT, COST_WALL = 20, 13, 4, 23


@njit(cache=True, inline="always")
def _row_cost(i, nbs, hst, wnear):
    cost = COST_ROW + COST_ENTRY * (nbs[i + 1] - nbs[i])
    for k in range(nbs[i], nbs[i + 1]):
        if hst[k] != 0:
            cost += COST_CONTACT
    for w in range(wnear.shape[1]):
        if wnear[i, w] != 0:
            cost += COST_WALL
    return cost


@njit(cache=True)
def partition(contacts, walls, work):
    """Split the rows into T = ``work.chunk.shape[0]`` contiguous chunks of about equal work and
    size their spill buffers; ``chunk[c] = [lo, hi, spill rows]``. Returns the most spill rows.

    The work of a row is estimated as ``COST_ROW + COST_ENTRY x`` its list entries ``+
    COST_CONTACT x`` its live contacts ``+ COST_WALL x`` its wall candidates (the compressed
    bottom of a bed has far more contacts per grain than its top, so equal row counts would
    leave one thread idle); ``work.iscratch`` holds the rows' costs meanwhile."""
    _row_costs(0, contacts.nbs.shape[0] - 1, contacts.nbs, contacts.hst, walls.wnear,
               work.iscratch)
    return _split(contacts, work)


@njit(cache=True)
def partition_parallel(contacts, walls, work):
    """:func:`partition` with the rows' costs computed on Numba's threads (T equal blocks)."""
    _row_costs_parallel(contacts.nbs, contacts.hst, walls.wnear, work.iscratch,
                        work.chunk.shape[0])
    return _split(contacts, work)


@njit(cache=True, inline="always")
def _row_costs(lo, hi, nbs, hst, wnear, cost):
    for i in range(lo, hi):
        cost[i] = _row_cost(i, nbs, hst, wnear)


@njit(cache=True, parallel=True)
def _row_costs_parallel(nbs, hst, wnear, cost, nblock):
    n = nbs.shape[0] - 1
    for b in prange(nblock):
        lo, hi = block_rows(b, nblock, n)
        _row_costs(lo, hi, nbs, hst, wnear, cost)


@njit(cache=True)
def _split(contacts, work):
    """The chunks of :func:`partition` from the rows' costs ``work.iscratch``, and their spill
    rows; returns the most spill rows."""
    nbs, nb, chunk, cost = contacts.nbs, contacts.nb, work.chunk, work.iscratch
    n = nbs.shape[0] - 1
    nchunk = chunk.shape[0]
    total = 0
    for i in range(n):
        total += cost[i]
    c = 0
    acc = 0
    chunk[0, 0] = 0
    for i in range(n):
        if c < nchunk - 1 and acc * nchunk >= (c + 1) * total:
            chunk[c, 1] = i
            c += 1
            chunk[c, 0] = i
        acc += cost[i]
    chunk[c, 1] = n
    for r in range(c + 1, nchunk):          # degenerate: more chunks than rows
        chunk[r, 0] = n
        chunk[r, 1] = n
    most = 0
    for c in range(nchunk):
        hi = chunk[c, 1]
        top = hi
        for k in range(nbs[chunk[c, 0]], nbs[hi]):
            if nb[k] >= top:
                top = nb[k] + 1
        chunk[c, 2] = top - hi
        most = max(most, top - hi)
    return most
