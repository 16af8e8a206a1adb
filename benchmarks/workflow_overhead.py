"""The workflow's own cost: an 800-task study of the test suite's fake task
(tests/helpers/fake_task.py, milliseconds of work each) through `hopper plan`, `hopper run`
(tasks, cube, tables, figures, report), and again `hopper plan`, `analyze` and `plot` on the
finished study.

Each phase's wall time is printed (seconds, the median of ``--repeat`` runs), and the whole;
the target is the whole under 150 s on a 2-core machine (docs/performance.md). ``--profile PHASE``
writes a cProfile of one phase (plan, analyze or plot; run in this process) to
``--output``/PHASE.prof and prints its top functions.

    python benchmarks/workflow_overhead.py [--tasks 800] [--repeat 1] [--output DIR]
"""
from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def study_text(n_tasks: int) -> str:
    """A grid of about ``n_tasks`` points: D x alpha x mu_s (the fake's value depends on all
    three)."""
    ds = [6, 8, 10, 12, 14, 16, 18, 20, 22, 24]
    alphas = [45, 50, 55, 60, 65, 70, 75, 80]
    n_mu = max(1, round(n_tasks / (len(ds) * len(alphas))))
    mus = [round(0.6 + 0.05 * k, 2) for k in range(n_mu)]   # mu_s >= the default mu_d 0.6
    return (f'name = "overhead"\nseed = 1\n[grid]\nD = {ds}\nalpha = {alphas}\n'
            f'"contact.mu_s" = {mus}\n[grains]\ncount = 200\n'
            '[protocol]\nsettle_time = 0.02\nduration = 0.05\nreinsert_interval = 0.01\n'
            'average_start = 0.01\n[bins]\nblocks = 2\n[execution]\nworkers = 2\n')


def _env() -> dict:
    env = dict(os.environ, HOPPER_TASK_FUNCTION="helpers.fake_task:run_task")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "tests"), str(ROOT),
                                         env.get("PYTHONPATH", "")])
    return env


def hopper(args: list[str]) -> float:
    """Wall seconds of one `hopper ...` command in a fresh process."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "workflow.cli", *args], cwd=ROOT, env=_env(),
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", type=int, default=800)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--output", type=Path, default=None,
                    help="folder for the study's outputs (default: a temporary one)")
    ap.add_argument("--profile", choices=("plan", "analyze", "plot"), default=None)
    args = ap.parse_args(argv)
    out = args.output or Path(tempfile.mkdtemp(prefix="overhead-"))
    out.mkdir(parents=True, exist_ok=True)
    study = out / "overhead.toml"
    study.write_text(study_text(args.tasks))
    phases: dict[str, list[float]] = {}
    for _ in range(args.repeat):
        target = ["--output", str(out / "runs")]
        shutil.rmtree(out / "runs", ignore_errors=True)      # its own outputs, from scratch
        for phase, cmd in (("plan (nothing run)", ["plan", str(study)]),
                           ("run (tasks, cube, tables, figures, report)",
                            ["run", str(study), "--workers", "2"]),
                           ("plan (all done)", ["plan", str(study)]),
                           ("analyze", ["analyze", str(study)]),
                           ("plot", ["plot", str(study)])):
            phases.setdefault(phase, []).append(hopper(cmd + target))
    n = len(list((out / "runs" / "overhead" / "tasks").glob("*.nc")))
    print(f"{n} tasks of the fake task, median of {args.repeat} run(s), wall seconds:")
    total = 0.0
    for phase, times in phases.items():
        med = statistics.median(times)
        total += med
        print(f"  {phase:45s} {med:7.1f}")
    print(f"  {'the whole':45s} {total:7.1f}")
    if args.profile:
        sys.path[:0] = [str(ROOT / "tests"), str(ROOT)]
        os.environ.update(_env())
        from workflow.cli import main as cli
        prof = out / f"{args.profile}.prof"
        cProfile.runctx("cli([args.profile, str(study), '--output', str(out / 'runs')])",
                        globals(), {"cli": cli, "args": args, "study": study, "out": out},
                        filename=str(prof))
        pstats.Stats(str(prof)).sort_stats("cumulative").print_stats(25)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
