"""The step loop: no Python between steps.

One call advances up to ``n_steps`` and returns the number of steps completed. It stops early
(returning fewer) when a fixed-size array must grow (``status[ST_CODE]`` is an OVERFLOW code:
Python grows it and calls again) or when the run went wrong (an ERR code: Python raises a
SimulationError that names the step, the grains and the values).

The neighbour list is rebuilt at the start of a step when a grain may have moved more than
its half skin ``h_i`` (:mod:`sim.kernels.neighbors`) by the step's force evaluation:
``|x_i - x_ref,i| + ahead |v_i| dt > h_i``, with ``ahead = 1`` for IMPLICIT (its drift is
``dt v`` with the velocities the last solve left) and 2 for Gear and Verlet (a margin for
their predictor and half kick). Every ``h_i >= skin/2``, so the integrators' maxima answer
first, for free: ``sqrt(max |x - x_ref|^2) + ahead v_max dt <= skin/2`` needs no rebuild;
only past that bound, and with a look-ahead (per-grain half skins), is each grain checked
(:func:`sim.kernels.neighbors.list_expired`).

The arrays come in the engine's five containers (:mod:`sim.state`). With ``parallel`` the
force kernels run in T = ``work.cw_i.shape[0]`` chunks of about equal work on Numba's threads
(see :mod:`sim.kernels.forces`), the integration kernels in T equal blocks of rows; so do the
rebuild's list and wall candidates
(:func:`sim.kernels.neighbors.build_and_scatter_parallel`), its permutation and its spring
restore, while its sort and the partition's split stay serial.
"""
from __future__ import annotations

import math

from numba import njit

from .forces import forces_of, partition, partition_parallel
from .dashlist import dashpot_list_need
from .dissipation import dashpots_of
from .integrators import (gear_correct, gear_correct_parallel, gear_predict,
                          gear_predict_parallel, verlet_first_half, verlet_first_half_parallel,
                          verlet_second_half, verlet_second_half_parallel)
from .neighbors import (build_and_scatter, build_and_scatter_parallel, list_expired,
                        prepare_rebuild)
from .status import (ERR_NAN, OK, OVERFLOW_DASHPOT, OVERFLOW_SPILL, ST_CODE, ST_I, ST_NEED_D,
                     ST_NEED_S, ST_PREDICTED, ST_STEP)

GEAR = 0
VERLET = 1
IMPLICIT = 2        # leapfrog on the elastic and tangential forces + implicit dashpots


@njit(cache=True)
def run_steps(method, n_steps, dt, gc, mp, tol_v, grav, skin, look, cutoff, max_cells,
              grains, contacts, walls, work, stat,
              force_rebuild, rebuild_every_step, parallel, predicted):
    """Advance the state by up to ``n_steps`` steps of ``dt`` (s) with ``method`` (GEAR,
    VERLET or IMPLICIT), serially or (``parallel``) on Numba's threads.

    IMPLICIT: drift with the last velocities, forces without the normal dashpot (``mp`` says
    so), a whole kick to the free velocities, then every contact's dashpot solved at the
    end-of-step velocities (:mod:`sim.kernels.dissipation`).

    Parameters
    ----------
    gc : (5,) float64
        Gear corrector coefficients.
    mp : float64 array
        Contact parameters (:meth:`sim.ContactModel.as_array`).
    tol_v : float
        IMPLICIT: the dashpot solve's tolerance, m s-1 (it stops when a Gauss–Seidel sweep
        moves no velocity by more than this; :func:`sim.kernels.dissipation.dashpots_of`).
    grav : (3,) float64
        Gravity, m s-2.
    skin, cutoff : float
        Verlet skin and smallest cell side, m.
    look : float
        The skin's look-ahead time, s (0: every half skin is ``skin/2``;
        :func:`sim.kernels.neighbors.half_skins`).
    max_cells : int
        Most cells of the rebuild grid.
    grains, contacts, walls, work, stat : Grains, Contacts, Walls, Work, Status
        The engine's containers (:mod:`sim.state` describes every field); updated in place.
    force_rebuild, rebuild_every_step : bool
        Rebuild the list at the first step / at every step.

    Gear fuses each step's corrector with the next step's predictor, and Verlet each step's
    second half kick with the next step's first half kick and drift (one pass over memory);
    ``predicted`` says that the state handed in is already predicted (drifted), and
    ``status[ST_PREDICTED]`` says so of the state handed back (only when the call stops early
    for Python to grow an array: a completed call always ends corrected)."""
    tq, rq, gp, xref, f, tau = (grains.tq, grains.rq, grains.gp, grains.xref, grains.f,
                                grains.tau)
    cw_f = work.cw_f
    status, track = stat.status, stat.track
    status[ST_CODE] = OK
    status[ST_PREDICTED] = 1 if predicted else 0
    listing = method == IMPLICIT        # the force pass writes the compact dashpot list
    # the rebuild's look-ahead: the step's drift moves a grain by at most ``ahead * dt *
    # v_max`` before the forces. IMPLICIT drifts with exactly the velocities the last solve
    # left (v_max = sqrt(track[1]), raised by the solve), so 1; Verlet's drift adds half a
    # kick and Gear's predictor the higher derivatives, so 2 leaves them a margin
    ahead = 1.0 if method == IMPLICIT else 2.0
    inv_vunit = 1.0 / dt if method == GEAR else 1.0     # Gear stores dt v
    if listing and not (force_rebuild or rebuild_every_step):
        # lay it out (only a rebuild changes the layout, and it lays it out again)
        rows = dashpot_list_need(contacts.nbs, walls.wnear, work.chunk, work.dp_sec)
        if rows > work.dp_ij.shape[0]:
            status[ST_CODE] = OVERFLOW_DASHPOT
            status[ST_NEED_D] = rows
            status[ST_STEP] = 0
            return 0
    for s in range(n_steps):
        need = force_rebuild or rebuild_every_step
        if not need:
            need = math.sqrt(track[0]) + ahead * math.sqrt(track[1]) * dt > 0.5 * skin
            if need and look > 0.0:
                need = list_expired(tq[0], tq[1], inv_vunit, xref, work.hskin, ahead * dt)
        if need:
            code = prepare_rebuild(grains, contacts, walls, work, stat, cutoff, max_cells,
                                   parallel)
            if code != OK:
                status[ST_STEP] = s
                return s
            if parallel:
                code = build_and_scatter_parallel(grains, contacts, walls, work, stat, skin,
                                                  look, inv_vunit)
            else:
                code = build_and_scatter(grains, contacts, walls, work, stat, skin, look,
                                         inv_vunit)
            if code != OK:
                status[ST_STEP] = s
                return s
            track[0] = 0.0
            force_rebuild = False
            widest = (partition_parallel(contacts, walls, work) if parallel
                      else partition(contacts, walls, work))
            if widest > work.spf.shape[1]:
                status[ST_CODE] = OVERFLOW_SPILL
                status[ST_NEED_S] = widest
                status[ST_STEP] = s
                return s
            if method == IMPLICIT:              # the compact dashpot list must hold them all
                need = dashpot_list_need(contacts.nbs, walls.wnear, work.chunk, work.dp_sec)
                if need > work.dp_ij.shape[0]:
                    status[ST_CODE] = OVERFLOW_DASHPOT
                    status[ST_NEED_D] = need
                    status[ST_STEP] = s
                    return s
        if method == GEAR:
            if parallel:
                if not predicted:
                    gear_predict_parallel(tq)
                    gear_predict_parallel(rq)
            else:
                if not predicted:
                    gear_predict(tq)
                    gear_predict(rq)
            code = forces_of(grains, contacts, walls, work, stat, 1.0 / dt, mp, dt, parallel,
                             False)
            if code != OK:
                status[ST_STEP] = s
                return s
            predicted = s < n_steps - 1            # fuse the next predictor, except at the end
            if parallel:
                bad = gear_correct_parallel(tq, rq, f, tau, gp, grav, dt, gc, xref, track,
                                            cw_f, predicted)
            else:
                bad = gear_correct(tq, rq, f, tau, gp, grav, dt, gc, xref, track, predicted)
            status[ST_PREDICTED] = 1 if predicted else 0
        else:
            # Verlet: kick by dt/2 and drift, forces, kick by dt/2; implicit: drift with the
            # velocities of the last solve, forces, kick by dt to the free velocities, solve
            first_kick, second_kick = (0.0, dt) if method == IMPLICIT else (0.5 * dt, 0.5 * dt)
            if not predicted:
                if parallel:
                    verlet_first_half_parallel(tq, rq, dt, first_kick)
                else:
                    verlet_first_half(tq, rq, dt, first_kick)
            code = forces_of(grains, contacts, walls, work, stat, 1.0, mp, dt, parallel,
                             listing)
            if code != OK:
                status[ST_STEP] = s
                return s
            # Verlet fuses the next step's first half into this one's second (one pass over
            # memory), except at the end; the implicit solve must come between the two
            predicted = method == VERLET and s < n_steps - 1
            next_kick = first_kick if predicted else 0.0
            if parallel:
                bad = verlet_second_half_parallel(tq, rq, f, tau, gp, grav, second_kick, xref,
                                                  track, cw_f, dt, next_kick)
            else:
                bad = verlet_second_half(tq, rq, f, tau, gp, grav, second_kick, xref, track,
                                         dt, next_kick)
            status[ST_PREDICTED] = 1 if predicted else 0
            if method == IMPLICIT and bad < 0:      # then the dashpots, implicitly
                dashpots_of(grains, contacts, walls, work, stat, tol_v, parallel)
        if bad >= 0:
            status[ST_CODE] = ERR_NAN
            status[ST_I] = bad
            status[ST_STEP] = s
            return s
    return n_steps
