"""Interleaved A/B timing of the hot loop: an old checkout against this tree.

Two worker processes are started, one importing ``sim`` from ``--old`` (a checkout of another
commit, e.g. ``git worktree add /tmp/old-hf 1fa9fda``) and one from this tree. Each builds the
``hopper bench`` standard case (alpha = 60 deg, D = 8R, the settled bed of ``--grains`` grains
from the bench cache, paper model, Gear, dt = 1e-6 s), runs 200 untimed steps and, for the
flowing phase (the default), removes the lid and runs 2000 more (compiling the kernels or
loading them from its own cache). Then the driver asks them
*in turn*, old, new, old, new, ..., to run ``--steps`` steps, so that a changing load on the
machine hits both alike; only one worker runs at a time. It prints every timing, the medians
in particle-steps per second, the new/old ratio of the medians and the median of the ratios of
back-to-back pairs (the more robust figure on a loaded machine), and the same per second of
the worker's CPU time (``time.process_time``: time spent waiting for a core is not counted,
which makes it the least noisy figure on a machine shared with other work; with
``--threads`` > 1 it adds the threads' CPU time).

Both workers run the same steps from the same state, so at the end their positions, velocities
and contact lists must be bit-for-bit identical; the script checks that (a digest of each) and
exits 1 when they differ.

Usage::

    nice -n 19 python benchmarks/state_ab.py --old /tmp/old-hf --grains 5000 --repeats 11
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

WORKER = r"""
import hashlib, json, sys, time
import numpy as np
import sim
from sim.hopper import hopper_walls
from workflow.run.bench import settled_bed, standard_config

n, threads, phase = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
pos, rad, height, _ = settled_bed(n, log=lambda *a: print(*a, file=sys.stderr))
cfg = standard_config(n)
cone, lid = hopper_walls(cfg, height)
t0 = time.perf_counter()
s = sim.Simulation(pos, rad, cfg.model, walls=[cone, lid], dt=1e-6, integrator="gear4",
                   threads=threads)
s.run(200)
if phase == "flowing":
    s.set_wall_active(lid, False)
    s.run(2000)
print(json.dumps({"ready": time.perf_counter() - t0, "sim": sim.__file__}), flush=True)
for line in sys.stdin:
    cmd = json.loads(line)
    if cmd["op"] == "run":
        t, c = time.perf_counter(), time.process_time()
        s.run(cmd["steps"])
        dt, dc = time.perf_counter() - t, time.process_time() - c
        print(json.dumps({"rate": s.n * cmd["steps"] / dt, "cpu_rate": s.n * cmd["steps"] / dc}),
              flush=True)
    elif cmd["op"] == "digest":
        h = hashlib.sha256()
        for a in (s.position, s.velocity, s.angular_velocity, s.contacts()):
            h.update(np.ascontiguousarray(a).tobytes())
        print(json.dumps({"digest": h.hexdigest(), "step": s.step,
                          "contacts": list(s.n_contacts)}), flush=True)
    else:
        break
"""


def _start(tree: Path, grains: int, threads: int, phase: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(tree))
    return subprocess.Popen([sys.executable, "-c", WORKER, str(grains), str(threads), phase],
                            cwd=str(tree), env=env, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)


def _ask(p: subprocess.Popen, **cmd) -> dict:
    p.stdin.write(json.dumps(cmd) + "\n")
    p.stdin.flush()
    return json.loads(p.stdout.readline())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--old", required=True, help="checkout of the baseline commit")
    ap.add_argument("--new", default=str(HERE), help="checkout to compare (default: this tree)")
    ap.add_argument("--grains", type=int, default=5000)
    ap.add_argument("--steps", type=int, default=500, help="steps per timed repetition")
    ap.add_argument("--repeats", type=int, default=11, help="timed repetitions per side (>= 5)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--phase", choices=("flowing", "settled"), default="flowing",
                    help="flowing: the lid removed and 2000 steps run first (default); "
                         "settled: the bed at rest on the closed lid")
    a = ap.parse_args(argv)
    trees = {"old": Path(a.old).resolve(), "new": Path(a.new).resolve()}
    workers = {}
    for name, tree in trees.items():          # one at a time: compilation competes for cores
        t = time.perf_counter()
        workers[name] = _start(tree, a.grains, a.threads, a.phase)
        ready = json.loads(workers[name].stdout.readline())
        print(f"{name}: {ready['sim']} ready in {time.perf_counter() - t:.0f} s", flush=True)
    rates = {"old": [], "new": []}
    cpu = {"old": [], "new": []}
    for r in range(a.repeats):
        for name in (("old", "new") if r % 2 == 0 else ("new", "old")):
            got = _ask(workers[name], op="run", steps=a.steps)
            rates[name].append(got["rate"])
            cpu[name].append(got["cpu_rate"])
        print(f"  repeat {r + 1}: old {rates['old'][-1] / 1e6:.3f}  "
              f"new {rates['new'][-1] / 1e6:.3f} M particle-steps/s (wall); per CPU second "
              f"old {cpu['old'][-1] / 1e6:.3f}  new {cpu['new'][-1] / 1e6:.3f}", flush=True)
    digests = {name: _ask(w, op="digest") for name, w in workers.items()}
    for w in workers.values():
        w.stdin.write(json.dumps({"op": "quit"}) + "\n")
        w.stdin.close()
        w.wait()
    med = {k: statistics.median(v) for k, v in rates.items()}
    same = digests["old"]["digest"] == digests["new"]["digest"]
    print(f"grains {a.grains}, threads {a.threads}, {a.repeats} x {a.steps} steps each, "
          f"interleaved ({a.phase} phase)")
    print(f"  old median {med['old'] / 1e6:.3f} M particle-steps/s "
          f"(min {min(rates['old']) / 1e6:.3f}, max {max(rates['old']) / 1e6:.3f})")
    print(f"  new median {med['new'] / 1e6:.3f} M particle-steps/s "
          f"(min {min(rates['new']) / 1e6:.3f}, max {max(rates['new']) / 1e6:.3f})")
    pairs = [new / old for old, new in zip(rates["old"], rates["new"])]
    print(f"  new/old {med['new'] / med['old']:.3f} (ratio of the medians); median of the "
          f"{len(pairs)} back-to-back ratios {statistics.median(pairs):.3f}")
    cmed = {k: statistics.median(v) for k, v in cpu.items()}
    cpairs = [new / old for old, new in zip(cpu["old"], cpu["new"])]
    print(f"  per CPU second (process time, less sensitive to the load): old median "
          f"{cmed['old'] / 1e6:.3f}, new median {cmed['new'] / 1e6:.3f} M particle-steps/s, "
          f"new/old {cmed['new'] / cmed['old']:.3f}; median of the back-to-back ratios "
          f"{statistics.median(cpairs):.3f}")
    print(f"  final state (step {digests['new']['step']}, contacts "
          f"{digests['new']['contacts']}): {'bit-for-bit identical' if same else 'DIFFERENT'}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
