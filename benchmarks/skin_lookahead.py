"""What per-grain half skins buy: the flowing bed with ``Simulation(skin_lookahead=K)`` for
several K, side by side.

With a look-ahead of K steps each grain's half skin is ``min(h_max, max(skin/2, |v| K dt))``
at a rebuild (:func:`sim.kernels.neighbors.half_skins`), so the grains falling freely below
the orifice, which set the rebuild cadence with a uniform ``skin/2``, get skins that last
about K steps, and the bed's own grains keep ``skin/2``. This script times the ``hopper
bench`` standard bed (alpha = 60 deg, D = 8R, the settled bed of ``--grains`` grains, the lid
removed and 2000 steps of flow run first) for each K in turn, ``--steps`` steps at a time, so
that a changing load on the machine hits them alike, and prints per round and K the time a
step, the steps per rebuild and the list entries, then the medians and the median ratio of
back-to-back rounds against the first K given (the robust figure on a shared machine).

Usage::

    python benchmarks/skin_lookahead.py --grains 20000 --integrator implicit --dt 5e-5 \
        --looks 0 10 20 40
"""
from __future__ import annotations

import argparse
import statistics
import time

from workflow.run.bench import DEFAULT_DT, DEFAULT_INTEGRATOR, bench_simulation, settled_bed


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", type=int, default=20000)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--looks", type=int, nargs="+", default=[0, 10, 20, 40],
                    help="look-aheads K to compare, in steps (the first is the reference)")
    ap.add_argument("--integrator", default=DEFAULT_INTEGRATOR)
    ap.add_argument("--dt", type=float, default=DEFAULT_DT)
    ap.add_argument("--tolerance", type=float, default=1e-6,
                    help="the implicit dashpot solve's tolerance, m/s (the preset's)")
    a = ap.parse_args(argv)
    pos, rad, height, _ = settled_bed(a.grains)
    sims = []
    for look in a.looks:
        s = bench_simulation(pos, rad, height, a.grains, 1, a.integrator, a.dt,
                             dashpot_tolerance=a.tolerance, skin_lookahead=look)
        s.run(200)
        s.set_wall_active(s.walls[1], False)
        s.run(2000)
        sims.append(s)
        print(f"K = {look}: ready", flush=True)
    ms = {k: [] for k in a.looks}
    cpu = {k: [] for k in a.looks}
    per = {k: [] for k in a.looks}
    entries = {k: [] for k in a.looks}
    for r in range(a.rounds):
        for look, s in zip(a.looks, sims):
            b0 = s.stats().rebuilds
            t0, c0 = time.perf_counter(), time.process_time()
            s.run(a.steps)
            t1, c1 = time.perf_counter(), time.process_time()
            st = s.stats()
            ms[look].append(1e3 * (t1 - t0) / a.steps)
            cpu[look].append(1e3 * (c1 - c0) / a.steps)
            per[look].append(a.steps / max(st.rebuilds - b0, 1))
            entries[look].append(st.list_entries)
            print(f"round {r + 1}: K = {look}: {ms[look][-1]:.3f} ms a step "
                  f"(cpu {cpu[look][-1]:.3f}), "
                  f"{per[look][-1]:.1f} steps per rebuild, {st.list_entries} entries",
                  flush=True)
    base = a.looks[0]
    print(f"\n{a.grains} grains, {a.integrator} at dt = {a.dt:g} s, {a.rounds} rounds of "
          f"{a.steps} steps (flowing); medians")
    print(f"| K (steps) | ms a step | against K = {base}, wall | against K = {base}, cpu | "
          "steps per rebuild | list entries |")
    print("|---:|---:|---:|---:|---:|---:|")
    for look in a.looks:
        ratios = [x / y for x, y in zip(ms[look], ms[base])]
        cratios = [x / y for x, y in zip(cpu[look], cpu[base])]
        print(f"| {look} | {statistics.median(ms[look]):.2f} | {statistics.median(ratios):.3f} "
              f"({min(ratios):.3f}-{max(ratios):.3f}) | {statistics.median(cratios):.3f} "
              f"({min(cratios):.3f}-{max(cratios):.3f}) | {statistics.median(per[look]):.1f} | "
              f"{statistics.median(entries[look]):.0f} |")


if __name__ == "__main__":
    main()
