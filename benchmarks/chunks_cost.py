"""What the fixed row chunks cost: one thread running two chunks against the serial engine.

Since a run's numbers no longer depend on its threads, an engine on one thread runs the same
two row chunks (``Simulation(chunks=2)``, the default) as one on two threads: the serial
kernels visit the two chunks in turn, in the order the threads would, where with
``chunks=1`` they run over all rows at once (the forces on a later chunk's grains go through
its spill buffer, the dashpot solve sweeps chunk by chunk, then the pairs across). This
script times both on the ``hopper bench`` standard bed (alpha = 60 deg, D = 8R, the settled
bed of ``--grains`` grains, the lid removed and 2000 steps of flow run first), in turn,
``--steps`` steps at a time, so that a changing load on the machine hits both alike; with
``--threads 2`` it adds the two-chunk engine on two threads. It prints each timing, the
medians in particle-steps per second, and the median of the ratios of back-to-back pairs
against ``chunks = 1`` (the robust figure on a shared machine), in wall time and in the
process's CPU time.

Usage::

    python benchmarks/chunks_cost.py --grains 20000 --rounds 7 --steps 300
"""
from __future__ import annotations

import argparse
import statistics
import time

import numba

from workflow.run.bench import DEFAULT_DT, DEFAULT_INTEGRATOR, bench_simulation, settled_bed


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", type=int, default=20000)
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--threads", type=int, default=1, choices=(1, 2),
                    help="2: also time the two chunks on two threads")
    ap.add_argument("--integrator", default=DEFAULT_INTEGRATOR)
    ap.add_argument("--dt", type=float, default=DEFAULT_DT)
    a = ap.parse_args(argv)
    pos, rad, height, _ = settled_bed(a.grains)
    variants = [("chunks=1, 1 thread", 1, 1), ("chunks=2, 1 thread", 1, 2)]
    if a.threads == 2:
        variants.append(("chunks=2, 2 threads", 2, 2))
    sims = []
    for label, threads, chunks in variants:
        s = bench_simulation(pos, rad, height, a.grains, threads, a.integrator, a.dt,
                             chunks=chunks)
        s.run(200)
        s.set_wall_active(s.walls[1], False)
        s.run(2000)
        sims.append(s)
        print(f"{label}: ready", flush=True)
    wall = {v[0]: [] for v in variants}
    cpu = {v[0]: [] for v in variants}
    for r in range(a.rounds):
        for (label, threads, _), s in zip(variants, sims):
            numba.set_num_threads(threads)
            t0, c0 = time.perf_counter(), time.process_time()
            s.run(a.steps)
            t1, c1 = time.perf_counter(), time.process_time()
            wall[label].append(a.grains * a.steps / (t1 - t0))
            cpu[label].append(a.grains * a.steps / (c1 - c0))
            print(f"round {r + 1}: {label}: {wall[label][-1] / 1e6:.3f} M particle-steps/s "
                  f"(cpu {cpu[label][-1] / 1e6:.3f})", flush=True)
    base = variants[0][0]
    print(f"\n{a.grains} grains, {a.integrator} at dt = {a.dt:g} s, {a.rounds} rounds of "
          f"{a.steps} steps (flowing)")
    for label, _, _ in variants:
        ratios = [x / y for x, y in zip(wall[label], wall[base])]
        cratios = [x / y for x, y in zip(cpu[label], cpu[base])]
        print(f"{label:22s} median {statistics.median(wall[label]) / 1e6:.3f} M "
              f"particle-steps/s; against chunks=1: wall {statistics.median(ratios):.3f} "
              f"(range {min(ratios):.3f}-{max(ratios):.3f}), cpu "
              f"{statistics.median(cratios):.3f}")


if __name__ == "__main__":
    main()
