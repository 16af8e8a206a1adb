"""The step loop: no Python between steps.

One call advances up to ``n_steps`` and returns the number of steps completed. It stops early
(returning fewer) when a fixed-size array must grow (``status[ST_CODE]`` is an OVERFLOW code:
Python grows it and calls again) or when the run went wrong (an ERR code: Python raises a
SimulationError that names the step, the grains and the values).

The neighbour list is rebuilt at the start of a step when a grain may have moved more than
half the skin by the end of it: ``sqrt(max |x - x_ref|^2) + 2 v_max dt > skin/2``.

With ``parallel`` the force and integration kernels run in C = ``cw_i.shape[0]`` chunks on
Numba's threads (see :mod:`sim.kernels.forces`); the rebuild stays serial.
"""
from __future__ import annotations

import math

from numba import njit

from .dissipation import MAX_SWEEPS, TOL_V, solve_dashpots, solve_dashpots_parallel
from .forces import compute_forces, compute_forces_parallel, partition
from .integrators import (gear_correct, gear_correct_parallel, gear_predict,
                          gear_predict_parallel, verlet_drift, verlet_drift_parallel,
                          verlet_first_half, verlet_first_half_parallel, verlet_second_half,
                          verlet_second_half_parallel)
from .neighbors import (build_and_scatter, prepare_rebuild, ERR_NAN, OK, OVERFLOW_SPILL,
                        ST_CODE, ST_I, ST_NEED_S, ST_PREDICTED, ST_STEP)

GEAR = 0
VERLET = 1
IMPLICIT = 2        # leapfrog on the elastic forces + backward-Euler dashpots


@njit(cache=True)
def run_steps(method, n_steps, dt, gc, tq, rq, gp, ids, xref, f, tau,
              nb, nbc, hist, hst, wkind, wpar, wact, wnear, whist, wst,
              mp, grav, skin, cutoff, max_cells, grid, cell_start, cell_of, order, new_of_old,
              scratch, iscratch, cb_i, cb_j, cb_z, cb_s, spf, spt, chunk, cw_i, cw_f,
              status, errval, track, force_rebuild, rebuild_every_step, parallel, predicted,
              lam, wlam):
    """Advance the state by up to ``n_steps`` steps of ``dt`` (s) with ``method`` (GEAR,
    VERLET or IMPLICIT: drift, forces without the normal dashpot, a whole kick, then the
    dashpots solved implicitly by :mod:`sim.kernels.dissipation` in ``lam``, ``wlam``), serially or (``parallel``) on Numba's threads. Array arguments are described in
    :mod:`sim.kernels.neighbors`, :mod:`sim.kernels.forces` and
    :mod:`sim.kernels.integrators`; all are updated in place.

    Gear fuses each step's corrector with the next step's predictor (one pass over memory);
    ``predicted`` says that the state handed in is already predicted, and
    ``status[ST_PREDICTED]`` says so of the state handed back (only when the call stops early
    for Python to grow an array: a completed call always ends corrected)."""
    status[ST_CODE] = OK
    status[ST_PREDICTED] = 1 if predicted else 0
    for s in range(n_steps):
        need = force_rebuild or rebuild_every_step
        if not need:
            need = math.sqrt(track[0]) + 2.0 * math.sqrt(track[1]) * dt > 0.5 * skin
        if need:
            code = prepare_rebuild(tq, rq, gp, ids, whist, wst, nb, nbc, hist, hst, cutoff,
                                   max_cells, grid, cell_start, cell_of, order, new_of_old,
                                   scratch, iscratch, cb_i, cb_j, cb_z, cb_s, status)
            if code != OK:
                status[ST_STEP] = s
                return s
            code = build_and_scatter(tq, gp, skin, grid, cell_start, cell_of, nb, nbc, hist,
                                     hst, wkind, wpar, wact, wnear, wst, xref,
                                     cb_i, cb_j, cb_z, cb_s, status)
            if code != OK:
                status[ST_STEP] = s
                return s
            track[0] = 0.0
            force_rebuild = False
            widest = partition(nb, nbc, hst, chunk)
            if widest > spf.shape[1]:
                status[ST_CODE] = OVERFLOW_SPILL
                status[ST_NEED_S] = widest
                status[ST_STEP] = s
                return s
        if method == GEAR:
            if parallel:
                if not predicted:
                    gear_predict_parallel(tq)
                    gear_predict_parallel(rq)
                code = compute_forces_parallel(tq[0], tq[1], rq[1], 1.0 / dt, gp, nb, nbc,
                                               hist, hst, wkind, wpar, wact, wnear, whist, wst,
                                               mp, dt, f, tau, spf, spt, chunk, cw_i, cw_f,
                                               status, errval)
            else:
                if not predicted:
                    gear_predict(tq)
                    gear_predict(rq)
                code = compute_forces(tq[0], tq[1], rq[1], 1.0 / dt, gp, nb, nbc, hist, hst,
                                      wkind, wpar, wact, wnear, whist, wst, mp, dt, f, tau,
                                      spf, spt, chunk, cw_i, cw_f, status, errval)
            if code != OK:
                status[ST_STEP] = s
                return s
            predicted = s < n_steps - 1            # fuse the next predictor, except at the end
            if parallel:
                bad = gear_correct_parallel(tq, rq, f, tau, gp, grav, dt, gc, xref, track,
                                            chunk, cw_f, predicted)
            else:
                bad = gear_correct(tq, rq, f, tau, gp, grav, dt, gc, xref, track, predicted)
            status[ST_PREDICTED] = 1 if predicted else 0
        else:
            if method == IMPLICIT:          # drift with the velocity of the last solve
                if parallel:
                    verlet_drift_parallel(tq, rq, dt)
                else:
                    verlet_drift(tq, rq, dt)
            elif parallel:
                verlet_first_half_parallel(tq, rq, dt)
            else:
                verlet_first_half(tq, rq, dt)
            if parallel:
                code = compute_forces_parallel(tq[0], tq[1], rq[1], 1.0, gp, nb, nbc, hist,
                                               hst, wkind, wpar, wact, wnear, whist, wst, mp,
                                               dt, f, tau, spf, spt, chunk, cw_i, cw_f,
                                               status, errval)
            else:
                code = compute_forces(tq[0], tq[1], rq[1], 1.0, gp, nb, nbc, hist, hst,
                                      wkind, wpar, wact, wnear, whist, wst, mp, dt, f, tau,
                                      spf, spt, chunk, cw_i, cw_f, status, errval)
            if code != OK:
                status[ST_STEP] = s
                return s
            # Verlet: the second half kick; implicit: a whole kick to the free velocities
            kick = 2.0 * dt if method == IMPLICIT else dt
            if parallel:
                bad = verlet_second_half_parallel(tq, rq, f, tau, gp, grav, kick, xref, track,
                                                  chunk, cw_f)
            else:
                bad = verlet_second_half(tq, rq, f, tau, gp, grav, kick, xref, track)
            if method == IMPLICIT and bad < 0:      # then the dashpots, implicitly
                if parallel:
                    solve_dashpots_parallel(tq[0], tq[1], gp, nb, nbc, hst, wkind, wpar, wnear,
                                            wst, mp, dt, lam, wlam, track, TOL_V,
                                            MAX_SWEEPS, chunk, cw_f)
                else:
                    solve_dashpots(tq[0], tq[1], gp, nb, nbc, hst, wkind, wpar, wnear, wst,
                                   mp, dt, lam, wlam, track, TOL_V, MAX_SWEEPS)
        if bad >= 0:
            status[ST_CODE] = ERR_NAN
            status[ST_I] = bad
            status[ST_STEP] = s
            return s
    return n_steps
