#!/usr/bin/env python
"""The README's performance table, measured in one run (issue 10).

One after the other, on an otherwise idle machine (each figure is a median of the bench's
repetitions; every ratio is of two figures measured in this run):

1. ``hopper bench`` on the 20000-grain flowing bed, one thread, for each integrator at its
   step (Gear 1e-6 s, the paper's; Verlet 5e-6 s; the implicit preset at the step and
   ``protocol.dashpot_tolerance`` of ``studies/paper-fast.toml``, and the same at 5e-5 s,
   :data:`IMPLICIT_LONG_DT`), with each scheme's
   simulated seconds per wall hour over Verlet's (the engine ratio). These become
   the entries of ``OUT/bench/.bench.json``, and ``hopper plan`` turns them into the wall time
   of the paper's study (``studies/paper.toml``, its Verlet variant, ``studies/paper-fast.toml``;
   15 tasks on 2 workers of one thread each).
2. The 2-thread speed-up: ``hopper bench --threads 2`` (Verlet 5e-6 s, 20000 grains: the
   serial engine is timed in the same call).
3. In-task against bench: one 20000-grain task (Verlet 5e-6 s, 2 threads, through
   ``hopper run`` and dask, after a small task that fills Numba's cache with the kernels
   only a task calls) whose task file records the flow phase's throughput
   (``flow_particle_steps_per_s``, protocol included); divided by step 2's 2-thread figure.
4. Per core against LAMMPS: ``benchmarks/compare_lammps.py`` on the 5000-grain settled bed
   (hopperflow's Verlet against ``pair_style gran/hertz/history``, both at dt = 1e-6 s, one
   core each), if the ``lammps`` package is installed (``pip install -e '.[lammps]'``).

Usage: ``python benchmarks/perf_table.py [--out DIR] [--quick] [--update FILE ...]``
(``--quick``: 5000 grains and short phases, to try the script; its numbers are not the
table's). Writes ``DIR/perf.json`` and prints the table in Markdown, headed by the date, the
commit and the machine; ``--update`` puts it between the ``<!-- perf:begin -->`` and
``<!-- perf:end -->`` lines of each FILE (the README, docs/performance.md).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

from sim.atomic import write_text_atomic  # noqa: E402
from workflow.run.plan import plan  # noqa: E402
from workflow.run.task import CODE_COMMIT  # noqa: E402
from workflow.study.study import load_study  # noqa: E402

PRESET = ROOT / "studies" / "paper-fast.toml"
_PRESET_DT = float(load_study(PRESET).base["protocol.dt"])
#: the implicit scheme at twice the preset's step: is it worth moving the preset there?
IMPLICIT_LONG_DT = 5e-5
#: (key, integrator, dt in s, label) of the table's rows; the implicit rows run with the
#: preset's dashpot tolerance
SCHEMES = [("gear4", "gear4", 1e-6, "Gear, dt = 1e-6 s (the paper's)"),
           ("verlet", "verlet", 5e-6, "velocity Verlet, dt = 5e-6 s"),
           ("implicit", "implicit", _PRESET_DT,
            f"implicit preset, dt = {_PRESET_DT:g} s (studies/paper-fast.toml)"),
           ("implicit_long", "implicit", IMPLICIT_LONG_DT,
            f"implicit, dt = {IMPLICIT_LONG_DT:g} s (the preset at twice its step)")]
BEGIN, END = "<!-- perf:begin -->", "<!-- perf:end -->"


def provenance() -> dict:
    """The commit of the measured code (as task files record it, ``+dirty`` when sim/ or
    workflow/ differ from it; :data:`workflow.run.task.CODE_COMMIT`) and the CPU model, for
    the table's heading."""
    commit, _, dirty = CODE_COMMIT.partition("+")
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        lscpu = ""
    model = next((line.split(":", 1)[1].strip() for line in lscpu.splitlines()
                  if line.startswith("Model name")), "unknown CPU")
    return {"commit": commit[:7] + (f"+{dirty}" if dirty else ""), "cpu": model}


def update_files(paths: list[Path], table: str) -> None:
    """Replace the block between :data:`BEGIN` and :data:`END` in each file by ``table``."""
    for path in paths:
        text = path.read_text()
        if BEGIN not in text or END not in text:
            raise SystemExit(f"{path}: no {BEGIN} ... {END} block to update")
        head, rest = text.split(BEGIN, 1)
        tail = rest.split(END, 1)[1]
        write_text_atomic(path, f"{head}{BEGIN}\n{table}\n{END}{tail}")


def log(*a):
    print(*a, file=sys.stderr, flush=True)


def python(*args) -> subprocess.CompletedProcess:
    """This Python on ``args`` in the repository, with this checkout first on the path."""
    return subprocess.run([sys.executable, *args], cwd=ROOT, check=True, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})


def hopper(*args) -> subprocess.CompletedProcess:
    return python("-m", "workflow.cli", *args)


def bench(out: Path, integrator: str, dt: float, grains: int, threads: int, steps: int,
          repeats: int, dashpot_tolerance: float | None = None) -> dict:
    t0 = time.perf_counter()
    tol = [] if dashpot_tolerance is None else ["--dashpot-tolerance", repr(dashpot_tolerance)]
    r = hopper("bench", "--json", "--grains", str(grains), "--integrator", integrator,
               "--dt", repr(dt), "--threads", str(threads), "--steps", str(steps),
               "--repeats", str(repeats), "--output", str(out), *tol)
    res = json.loads(r.stdout)
    log(f"  bench {integrator} dt={dt:g} threads={threads}: "
        f"{res['particle_steps_per_s'] / 1e6:.2f} M particle-steps/s "
        f"({time.perf_counter() - t0:.0f} s)")
    return res


def study_variant(src: Path, dst: Path, integrator: str, dt: float) -> Path:
    """``src`` with only the integrator and step changed (a line-wise edit of its TOML)."""
    lines = []
    for line in src.read_text().splitlines():
        key = line.split("=")[0].strip()
        if key == "dt":
            line = f"dt = {dt!r}"
        elif key == "integrator":
            line = f'integrator = "{integrator}"'
        elif key == "name":
            line = f'name = "{src.stem}-{integrator}"'
        lines.append(line)
    text = "\n".join(lines) + "\n"
    if 'integrator = ' not in text:
        text = text.replace("[protocol]\n", f'[protocol]\nintegrator = "{integrator}"\n')
    write_text_atomic(dst, text)
    return dst


def study_wall(study_path: Path, bench_dir: Path, workers: int = 2) -> tuple[float, int, str]:
    """``hopper plan``'s estimate: (wall s on ``workers`` workers, tasks, where its throughput
    came from)."""
    study = load_study(study_path)
    rows, throughputs = plan(study, bench_dir)
    task_time = sum(r.wall_s for r in rows)
    return task_time / workers, len(rows), "; ".join(src for _, src in throughputs.values())


def in_task(tmp: Path, grains: int, threads: int, settle: float, duration: float,
            name: str = "intask") -> dict:
    """One task through ``hopper run`` (dask, one worker); its task file's timing attrs."""
    import xarray as xr
    study = tmp / f"{name}.toml"
    write_text_atomic(study, f"""name = "{name}"
seed = 1
[grid]
D = [8]
alpha = [60]
[grains]
count = {grains}
[protocol]
integrator = "verlet"
dt = 5e-6
lattice_spacing = 2.4
settle_time = {settle}
duration = {duration}
average_start = {duration / 2}
[bins]
blocks = 2
[execution]
workers = 1
threads_per_task = {threads}
""")
    t0 = time.perf_counter()
    hopper("run", str(study), "--output", str(tmp / "runs"))
    files = sorted((tmp / "runs" / name / "tasks").glob("*.nc"))
    with xr.open_dataset(files[0]) as ds:
        attrs = {k: float(v) for k, v in ds.attrs.items()
                 if k.startswith(("flow_", "settle_")) or k in ("particle_steps_per_s",
                                                               "wall_time_s")}
    log(f"  task {grains} grains, {threads} threads: flow "
        f"{attrs['flow_particle_steps_per_s'] / 1e6:.2f} M particle-steps/s, engine "
        f"{100 * attrs['flow_engine_fraction']:.1f} % of the flow's wall time "
        f"({time.perf_counter() - t0:.0f} s)")
    return attrs


def lammps(tmp: Path, grains: int, steps: int, repeats: int) -> dict | None:
    import importlib.util
    if importlib.util.find_spec("lammps") is None:
        log("  LAMMPS: the lammps package is not installed; skipped")
        return None
    js = tmp / "lammps.json"
    t0 = time.perf_counter()
    python(str(ROOT / "benchmarks" / "compare_lammps.py"), "--grains", str(grains),
           "--engines", "verlet,hertz_history", "--flow-time", "0", "--no-check",
           "--no-profiles", "--steps", str(steps), "--repeats", str(repeats), "--json", str(js))
    res = json.loads(js.read_text())
    log(f"  LAMMPS comparison ({time.perf_counter() - t0:.0f} s)")
    return res


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="outputs/perf", help="folder of the results")
    p.add_argument("--quick", action="store_true", help="small and short, to try the script")
    p.add_argument("--update", nargs="*", type=Path, default=[],
                   help="files whose perf:begin/perf:end block gets the table")
    a = p.parse_args(argv)
    out = Path(a.out).resolve()
    (out / "bench").mkdir(parents=True, exist_ok=True)
    (out / "bench2").mkdir(parents=True, exist_ok=True)
    grains = 5000 if a.quick else 20000
    steps, repeats = (200, 2) if a.quick else (1000, 5)
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    result = {"started": started, "grains": grains, "cpu_count": os.cpu_count(),
              "schemes": {}, **provenance()}
    log(f"[perf] {started}: {grains} grains")
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        for key, integ, dt, label in SCHEMES:
            st, rp = (steps // 2, max(2, repeats - 2)) if integ == "implicit" else (steps,
                                                                                   repeats)
            src = PRESET if integ == "implicit" else ROOT / "studies" / "paper.toml"
            tol = (load_study(src).base.get("protocol.dashpot_tolerance")
                   if integ == "implicit" else None)       # the preset's, if it sets one
            b = bench(out / "bench", integ, dt, grains, 1, st, rp, tol)
            variant = study_variant(src, tmp / f"paper-{key}.toml", integ, dt)
            wall, n, source = study_wall(variant, out / "bench")
            result["schemes"][key] = {
                "label": label, "dt": dt, "particle_steps_per_s": b["particle_steps_per_s"],
                "simulated_s_per_wall_hour": b["simulated_s_per_wall_s"] * 3600,
                "paper_study_wall_s": wall, "paper_study_tasks": n, "plan_throughput": source,
                "engine_bytes_per_grain": b["engine_bytes_per_grain"]}
        b2 = bench(out / "bench2", "verlet", 5e-6, grains, 2, steps, repeats)
        result["threads2"] = {k: b2[k] for k in ("particle_steps_per_s",
                                                 "serial_particle_steps_per_s",
                                                 "threads_speedup", "threads_speedup_settled")}
        settle, duration = (0.1, 0.1) if a.quick else (0.2, 0.3)
        # a small task first compiles the kernels that only a task calls (binning, the wall
        # contacts, reinsertion) into Numba's cache: a cold cache put their compilation into
        # the measured task's flow phase (2 % of it in a fresh checkout)
        in_task(tmp, 2000, 2, 0.01, 0.11, name="warmup")    # 0.11 s: one reinsertion
        task = in_task(tmp, grains, 2, settle, duration)
        result["in_task"] = {**task, "ratio_to_bench":
                             task["flow_particle_steps_per_s"] / b2["particle_steps_per_s"]}
        result["lammps"] = lammps(tmp, 5000, steps, repeats)
    write_text_atomic(out / "perf.json", json.dumps(result, indent=1))
    table = markdown(result)
    print(table)
    update_files(a.update, table)
    return 0


def _hours(s: float) -> str:
    return f"{s / 3600:.1f} h" if s < 48 * 3600 else f"{s / 86400:.1f} days"


def markdown(r: dict) -> str:
    lines = [f"Measured {r['started']} by `benchmarks/perf_table.py` on commit "
             f"{r.get('commit', '?')}, {r['cpu_count']} cores ({r.get('cpu', '?')}), "
             f"{r['grains']} grains, flowing bed, one thread per scheme.", "",
             "| scheme | M particle-steps/s | simulated s per wall hour | over Verlet | "
             "the paper's study (15 tasks, 2 workers), `hopper plan` | engine memory |",
             "|---|---|---|---|---|---|"]
    verlet = r["schemes"]["verlet"]["simulated_s_per_wall_hour"]
    for s in r["schemes"].values():
        lines.append(f"| {s['label']} | {s['particle_steps_per_s'] / 1e6:.2f} | "
                     f"{s['simulated_s_per_wall_hour']:.1f} | "
                     f"{s['simulated_s_per_wall_hour'] / verlet:.2f}x | "
                     f"{_hours(s['paper_study_wall_s'])} | "
                     f"{s['engine_bytes_per_grain']:.0f} B/grain |")
    t2, it = r["threads2"], r["in_task"]
    lines += ["", f"- 2 threads (Verlet 5e-6 s, flowing): {t2['particle_steps_per_s'] / 1e6:.2f} "
              f"against {t2['serial_particle_steps_per_s'] / 1e6:.2f} M particle-steps/s serial, "
              f"a speed-up of {t2['threads_speedup']:.2f}x (settled "
              f"{t2['threads_speedup_settled']:.2f}x).",
              f"- In-task (the same, 2 threads, through `hopper run`): flow phase "
              f"{it['flow_particle_steps_per_s'] / 1e6:.2f} M particle-steps/s, "
              f"{100 * it['ratio_to_bench']:.0f} % of the bench; the engine had "
              f"{100 * it['flow_engine_fraction']:.1f} % of the flow's wall time; the list was "
              f"rebuilt every {it['flow_steps_per_rebuild']:.0f} steps."]
    lm = r.get("lammps")
    if lm:
        lines.append(f"- Per core against LAMMPS gran/hertz/history (5000 grains, dt = 1e-6 s): "
                     f"{_lammps_line(lm)}")
    return "\n".join(lines)


def _lammps_line(lm: dict) -> str:
    try:
        eng = {e["engine"]: e for e in lm["engines"]}
        v, h = eng["verlet"], eng["hertz_history"]
        return (f"settled {v['settled'] / h['settled']:.2f}x, flowing "
                f"{v['flowing'] / h['flowing']:.2f}x ({v['flowing'] / 1e6:.2f} against "
                f"{h['flowing'] / 1e6:.2f} M particle-steps/s)")
    except (KeyError, TypeError, ZeroDivisionError):
        return "see perf.json"


if __name__ == "__main__":
    sys.exit(main())
