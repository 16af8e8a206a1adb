"""Where the implicit integrator's step goes: the dashpot solve against the whole step.

Builds the ``hopper bench`` standard case (alpha = 60 deg, D = 8R, the cached settled bed of
``--grains`` grains, the paper's contact law) with ``integrator = "implicit"`` at ``--dt``, lets
it flow (the lid removed, 2000 steps), then records ``--problems`` of the stepper's dashpot
solves (steps without a neighbour-list rebuild): the positions and contact lists after the
step's force pass, the free velocities v* and the warm-start impulses the stepper started from.
v* is recovered from the step's end velocities v and impulses, ``v* = v - M^-1 sum_k lam_k B_k``.

Then, alternately (so that a changing load on the shared machine hits both alike), it times
100 whole steps of the running simulation and the replay of the recorded solves with the
stepper's own kernel (:func:`sim.kernels.dissipation.solve_list`, serial: the warm start, the
sweeps and the store, on the compact list that the step's force pass writes and that the
replay writes untimed beforehand), and prints the medians:
milliseconds per step and per solve, the solve's share of the step, the mean and
largest sweeps per solve, the entries of the compact list and the nanoseconds per visit
(solve time / (entries x sweeps)). Each replay must reproduce the stepper's end velocities
(checked to 1e-12 m/s; the script exits 1 otherwise), so it times exactly the solve the
stepper ran.

Usage::

    python benchmarks/dashpot_solve.py [--grains 20000] [--dt 2.5e-5] [--problems 10]
                                       [--rounds 5] [--tolerance 1e-7]

``--tolerance`` is the solve's stopping tolerance, m/s (``protocol.dashpot_tolerance``; the
stepper and the replay both use it).
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np
from numba import njit

import sim  # noqa: E402
from sim.hopper import hopper_walls  # noqa: E402
from sim.kernels import dashlist as dl, dissipation as dk  # noqa: E402
from workflow.run.bench import settled_bed, standard_config  # noqa: E402


@njit(cache=True)
def _free_velocities(vel, gp, dp_ij, dp_f, n):
    """v* = v - M^-1 sum_k lam_k B_k over the first n entries of the compact list (the warm
    start with the impulses' signs turned)."""
    opposite = dp_f[:n].copy()
    opposite[:, dl.DP_LAM] = -opposite[:, dl.DP_LAM]
    dk._warm(0, n, vel, gp, dp_ij, opposite)


def record(s, count):
    """``count`` of the stepper's solves (steps without a rebuild): (the arguments of
    :func:`sim.kernels.dissipation.solve_compact` up to the impulses, the stepper's end
    velocities, the list's entries)."""
    g, c, w, work, _ = s.state.containers()
    out = []
    while len(out) < count:
        lam0, wlam0 = c.lam.copy(), w.wlam.copy()
        rebuilds = s.stats().rebuilds
        s.run(1)
        if s.stats().rebuilds != rebuilds:
            continue
        n = int(work.dp_sec[0, dl.SEC_INT])
        v_end = g.tq[1].copy()
        vstar = v_end.copy()
        _free_velocities(vstar, g.gp, work.dp_ij, work.dp_f, n)
        args = (g.tq[0].copy(), vstar, g.gp.copy(), c.nbs.copy(), c.nb.copy(), c.hst.copy(),
                w.wkind.copy(), w.wpar.copy(), w.wnear.copy(), w.wst.copy(), s.mp.copy(),
                s.dt, lam0, wlam0)
        out.append((args, v_end, n))
    return out


def _list_arrays(args, n_grains):
    """The compact list's arrays for one recorded solve, allocated and touched once (so that
    no page fault of a fresh allocation lands in the timed solve)."""
    dp_sec = np.zeros((1, 4), np.int64)
    need = dl.dashpot_list_need(args[3], args[8], one_chunk(n_grains), dp_sec)
    return (np.ones((need, 3), np.int32), np.ones((need, dl.DP_COLUMNS)), dp_sec,
            np.ones(n_grains), np.ones(need, np.int32))


def replay(problems, lists, tol=dk.TOL_V):
    """Run every recorded solve twice and time the second run; returns (wall s of the timed
    runs, sweeps, largest |v - v_stepper|). Each run first writes the compact list from the
    recorded positions and warm start (:func:`sim.kernels.dissipation.gather_compact`, untimed:
    in the stepper the force pass writes it) and then times the stepper's solve on it
    (:func:`sim.kernels.dissipation.solve_list`: the warm start, the sweeps, the store)."""
    t, sweeps, err = 0.0, [], 0.0
    for (args, v_end, _n), (dp_ij, dp_f, dp_sec, chg, rows) in zip(problems, lists):
        pos, vel, gp, nbs, nb, hst, wkind, wpar, wnear, wst, mp, dt, lam0, wlam0 = args
        for timed in (False, True):   # untimed first: the caches as warm as in the stepper
            v, lam, wlam = vel.copy(), lam0.copy(), wlam0.copy()
            dk.gather_compact(pos, gp, nbs, nb, hst, wkind, wpar, wnear, wst, mp, dt, lam, wlam,
                              one_chunk(len(v)), dp_ij, dp_f, dp_sec)
            t0 = time.perf_counter()
            done = dk.solve_list(v, gp, lam, wlam, np.zeros(4), tol, dk.MAX_SWEEPS, dp_ij, dp_f,
                                 dp_sec, chg, rows)
            if timed:
                t += time.perf_counter() - t0
        sweeps.append(done)
        err = max(err, float(np.abs(v - v_end).max()))
    return t, sweeps, err


def one_chunk(n):
    """The serial stepper's chunk table: all n rows one chunk."""
    return np.array([[0, n, 0]], np.int64)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--grains", type=int, default=20000)
    ap.add_argument("--dt", type=float, default=2.5e-5, help="time step, s")
    ap.add_argument("--problems", type=int, default=10, help="solves recorded")
    ap.add_argument("--rounds", type=int, default=5, help="alternating timing rounds")
    ap.add_argument("--tolerance", type=float, default=dk.TOL_V,
                    help=f"the solve's stopping tolerance, m/s (default {dk.TOL_V:g})")
    a = ap.parse_args(argv)
    cfg = standard_config(a.grains)
    pos, rad, height, _ = settled_bed(a.grains)
    cone, lid = hopper_walls(cfg, height)
    s = sim.Simulation(pos, rad, cfg.model, walls=[cone, lid], dt=a.dt, integrator="implicit",
                       dashpot_tolerance=a.tolerance)
    s.run(200)
    s.set_wall_active(lid, False)
    s.run(2000)
    problems = record(s, a.problems)
    lists = [_list_arrays(args, a.grains) for args, _, _ in problems]
    replay(problems, lists, a.tolerance)                     # compile or load the kernel
    steps, solves, rebuilds = [], [], []
    sweeps, worst = [], 0.0
    for _ in range(a.rounds):
        r0 = s.stats().rebuilds
        t0 = time.perf_counter()
        s.run(100)
        steps.append((time.perf_counter() - t0) / 100)
        rebuilds.append(s.stats().rebuilds - r0)
        t, sw, err = replay(problems, lists, a.tolerance)
        solves.append(t / len(problems))
        sweeps, worst = sw, max(worst, err)
    step, solve = statistics.median(steps), statistics.median(solves)
    entries = statistics.mean(n for _, _, n in problems)
    mean_sweeps = statistics.mean(sweeps)
    print(f"implicit, dt = {a.dt:g} s, tolerance {a.tolerance:g} m/s, {a.grains} grains "
          f"(flowing), {a.problems} solves, {a.rounds} rounds:")
    print(f"  step {1e3 * step:.2f} ms, solve {1e3 * solve:.2f} ms "
          f"({100 * solve / step:.0f} % of the step)")
    print(f"  {mean_sweeps:.1f} passes per solve (most {max(sweeps)}; full sweeps and worklists), "
          f"{entries:.0f} entries, "
          f"{1e9 * solve / (entries * mean_sweeps):.1f} ns per entry and pass; "
          f"{statistics.median(rebuilds):.0f} rebuilds per 100 steps")
    print(f"  replay against the stepper: largest |v - v_stepper| {worst:.1e} m/s")
    return 0 if worst <= 1e-12 else 1


if __name__ == "__main__":
    sys.exit(main())
