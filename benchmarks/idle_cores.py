"""The makespan of a small study with and without the idle cores going to the last tasks.

Runs the same three-task study (D = 8, 12, 16 R at alpha = 60 deg; ``--grains`` grains, the
implicit integrator at the preset's step) through ``hopper run`` on a local cluster of 2
workers, alternately with ``[execution] fill_idle_cores = false`` and ``true``, each into a
fresh output folder, and prints the wall time of every run and the medians. With three tasks
on two workers the third runs alone; with the option on it takes the idle core as a second
engine thread once the first two are done.

Usage::

    python benchmarks/idle_cores.py [--grains 4000] [--duration 0.4] [--rounds 2]
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

STUDY = """name = "idle"
seed = 3
[grid]
D = [8, 12, 16]
alpha = [60]
[grains]
count = {grains}
[protocol]
integrator = "implicit"
dt = {dt!r}
dashpot_tolerance = 1e-6
lattice_spacing = 2.4
settle_time = 0.2
duration = {duration!r}
average_start = {average!r}
[bins]
blocks = 2
[execution]
workers = 2
fill_idle_cores = {fill}
"""


def run_once(tmp: Path, fill: bool, grains: int, duration: float, dt: float) -> float:
    """Wall seconds of one ``hopper run`` of the study into a fresh folder."""
    study = tmp / f"idle-{'on' if fill else 'off'}.toml"
    study.write_text(STUDY.format(grains=grains, duration=duration, dt=dt,
                                  average=duration / 4, fill=str(fill).lower()))
    out = Path(tempfile.mkdtemp(dir=tmp))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "workflow.cli", "run", str(study), "--output",
                    str(out)], cwd=ROOT, check=True, capture_output=True)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--grains", type=int, default=4000)
    ap.add_argument("--duration", type=float, default=0.4, help="flow time, s")
    ap.add_argument("--dt", type=float, default=5e-5, help="time step, s")
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args(argv)
    walls: dict[bool, list[float]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        run_once(tmp, True, 500, 0.05, a.dt)           # compile or load Numba's cache
        for r in range(a.rounds):
            for fill in (False, True):
                w = run_once(tmp, fill, a.grains, a.duration, a.dt)
                walls[fill].append(w)
                print(f"round {r + 1}: fill_idle_cores = {str(fill).lower():5s} {w:6.1f} s",
                      flush=True)
    off, on = statistics.median(walls[False]), statistics.median(walls[True])
    print(f"median makespan: {off:.1f} s without, {on:.1f} s with the idle cores shared "
          f"({on / off:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
