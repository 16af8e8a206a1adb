"""The ``hopper`` command line.

    hopper run STUDY.toml [--output DIR] [--workers N] [--scheduler ADDRESS] [--force]
    hopper run STUDY.toml [--output DIR] --unlock  remove a lock left by a crashed run
    hopper plan STUDY.toml [--output DIR]          tasks, their state, estimated cost
    hopper analyze STUDY.toml [--output DIR]       tables from the cube
    hopper plot STUDY.toml [--output DIR]          figures from the cube
    hopper export STUDY.toml [--task NAME] [--output DIR] [--force]
                                                   VTK files of the done tasks (ParaView)
    hopper bench [--grains N] [--integrator I] [--dt S] [--json]
                                                   engine throughput on the standard hopper case

User errors (a bad study file, an unreachable scheduler, a missing cube, an output path that
cannot be written, a study locked by another run) print
``hopper: error: <file>: <field>: <what was expected>`` and exit with status 2, without a
traceback.  Failed tasks make ``hopper run`` exit with status 1 after the summary; an
interrupted run exits with 130 (run the same command again to continue).  Set
``HOPPER_DEBUG=1`` to see tracebacks of unexpected errors.
"""
from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from .study.study import HopperError, RunError, load_study

__all__ = ["main", "build_parser"]


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {v}")
    return v


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    ap = argparse.ArgumentParser(
        prog="hopper",
        description="DEM parameter studies of granular discharge through conical hoppers.",
        epilog="Study-file fields, analysis and execution on clusters: README.md "
               "(study-file fields also in docs/study-fields.md).")
    ap.add_argument("--version", action="version", version=f"hopperflow {__version__}")
    sub = ap.add_subparsers(dest="verb", metavar="VERB", required=True)

    def study_cmd(name: str, help_: str) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_, description=help_)
        p.add_argument("study", metavar="STUDY.toml", help="the study file")
        p.add_argument("--output", metavar="DIR", default="outputs",
                       help="output root; the study writes under DIR/<name>/ (default: outputs)")
        return p

    p = study_cmd("run", "run the study's tasks (skipping finished ones), then merge the cube, "
                         "write the tables and draw the figures")
    p.add_argument("--workers", type=_positive_int, metavar="N",
                   help="local worker processes (default: [execution] workers)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="address (tcp://host:port) or scheduler file of a running dask "
                        "scheduler (default: [execution] scheduler, else a local cluster)")
    p.add_argument("--force", action="store_true",
                   help="rerun tasks whose output already exists")
    p.add_argument("--unlock", action="store_true",
                   help="only remove the study's lock (DIR/<name>/hopper.lock) left by a run "
                        "that crashed, e.g. on another host, and exit; refused while its run "
                        "is alive on this host")
    p.set_defaults(func=_cmd_run)

    p = study_cmd("plan", "list the tasks with their state (done / partial / pending / "
                          "failed / corrupt), their estimated cost, and who holds the lock")
    p.add_argument("--workers", type=_positive_int, metavar="N",
                   help="workers assumed for the wall-time estimate")
    p.set_defaults(func=_cmd_plan)

    p = study_cmd("analyze", "write and print the tables (exponents, I_MF, flow rates) from "
                             "the cube")
    p.add_argument("--compact", metavar="PATH", type=Path,
                   help="also write the compact cube to PATH (.nc): the derived variables "
                        "without the raw per-block sums and grain snapshots, compressed, to "
                        "commit or send (docs/running.md, \"The compact cube\"); a file "
                        "there that is not a compact cube is never replaced")
    p.set_defaults(func=_cmd_analyze)

    p = study_cmd("plot", "draw the figures from the cube")
    p.set_defaults(func=_cmd_plot)

    p = study_cmd("report", "write DIR/<name>/report.html: one self-contained page with the "
                            "study as run, the plan and provenance of every task, the tables "
                            "and the figures (embedded); opens in any browser")
    p.set_defaults(func=_cmd_report)

    p = study_cmd("export", "write VTK files for ParaView of the done tasks: the grains at the "
                            "end of the run (.grains.vtu) and the (r, z) speed map "
                            "(.field.vtr), in DIR/<name>/export/; needs the optional extra "
                            "'vtk' (pip install \"hopperflow[vtk]\")")
    p.add_argument("--task", metavar="NAME",
                   help="only this task (a name as `hopper plan` lists it; default: every "
                        "done task)")
    p.add_argument("--force", action="store_true",
                   help="overwrite the files of an earlier export")
    p.set_defaults(func=_cmd_export)

    # Listed for `hopper -h` only: main() hands `hopper bench ...` to workflow.run.bench, which
    # parses its own flags (`hopper bench -h`), before this parser runs.
    sub.add_parser("bench", help="engine throughput on the standard hopper case "
                                 "(flags: hopper bench -h)")
    return ap


# ------------------------------------------------------------------------------ helpers
# The post-processing modules are imported where they are used, not at the top: matplotlib
# (workflow.figures) alone takes about a second, which `hopper --help`, `hopper plan` and
# `hopper run` before its tasks finish need not wait for.
def _unavailable(module: str, what: str, e: ImportError) -> RunError:
    return RunError(module, None, f"{what} is not available ({e})")


def _cube(study, output: str):
    """The study's cube: cube.nc while it stands for the task files, else merged again from
    them (it is derived from them alone; the reason is printed)."""
    from .data.cube import build_cube, cube_is_stale, cube_path, open_cube

    path = cube_path(study, output)
    stale = cube_is_stale(study, output)
    if not stale:
        return open_cube(path)
    print(f"[hopper] {path}: {stale}; merging the task outputs", file=sys.stderr)
    return build_cube(study, output)


def _tables(cube, sdir: Path) -> None:
    try:
        from .report.tables import write_tables
    except ImportError as e:
        raise _unavailable("workflow.report.tables",
                           "writing tables (workflow.report.tables.write_tables)", e) from None
    texts = write_tables(cube, sdir / "tables")
    for name, text in texts.items():
        print(f"\n## {name}\n\n{text.rstrip()}")
    print(f"\n[hopper] tables written to {sdir / 'tables'}")


def _figures(cube, sdir: Path) -> None:
    try:
        from .figures import make_figures
    except ImportError as e:
        raise _unavailable("workflow.figures", "drawing figures (workflow.figures.make_figures)",
                           e) from None
    def skipped(name: str, reason: str) -> None:
        print(f"hopper: {name} not drawn: {reason}", file=sys.stderr)

    paths = make_figures(cube, sdir / "figures", skipped=skipped)
    for p in paths or []:
        print(f"[hopper] figure {p}")


# ------------------------------------------------------------------------------ verbs
def _cmd_plan(args) -> int:
    from .run.plan import format_plan

    study = load_study(args.study)
    print(format_plan(study, args.output, args.workers))
    return 0


def _cmd_unlock(study, args) -> int:
    from .run.lock import lock_path, unlock

    sdir = Path(args.output) / study.name
    removed = unlock(sdir)
    if removed is None:
        print(f"[hopper] {lock_path(sdir)} does not exist; the study is not locked")
    else:
        print(f"[hopper] removed the lock {removed.path} of {removed.holder()}; run the same "
              "command without --unlock to continue the study")
    return 0


def _cmd_run(args) -> int:
    from .run.layout import study_dir
    from .run.lock import study_lock
    from .run.outdir import prepare_study_dir

    study = load_study(args.study)
    if args.unlock:
        return _cmd_unlock(study, args)
    sdir = prepare_study_dir(study_dir(study, args.output))
    hint = args.study if args.output == "outputs" else f"{args.study} --output {args.output}"
    warn = lambda text: print(text, file=sys.stderr)  # noqa: E731
    command = "hopper " + shlex.join(getattr(args, "argv", sys.argv[1:]))
    with study_lock(sdir, command, study_hint=hint, warn=warn):
        return _run_locked(study, args)


def _run_locked(study, args) -> int:
    """``hopper run`` while it holds the study lock: the tasks, then the merge, tables and
    figures."""
    from .data.cube import build_cube
    from .run.execute import run_study

    result = run_study(study, args.output, workers=args.workers, scheduler=args.scheduler,
                       force=args.force, lock=False)
    print(result.summary())
    status = result.exit_code
    if not any(r.state in ("done", "skipped") for r in result.records):
        print("[hopper] no task finished; no cube to merge", file=sys.stderr)
        return status or 1
    sdir = result.study_dir
    cube = build_cube(study, args.output)
    done = int(cube["task_done"].sum())
    print(f"[hopper] cube {sdir / 'cube.nc'} ({done} of {int(cube['task_done'].size)} "
          "tasks)")
    steps = (_tables, _figures, lambda cube, sdir: _report(study, args.output))
    for step in steps:
        try:
            step(cube, sdir)
        except HopperError:
            raise
        except Exception as e:   # a post-processing bug must not hide the run's summary
            if os.environ.get("HOPPER_DEBUG"):
                raise
            what = "report" if step is steps[-1] else step.__name__.strip("_")
            print(f"hopper: error: {what}: {type(e).__name__}: {e}",
                  file=sys.stderr)
            status = status or 1
    return status


def _cmd_analyze(args) -> int:
    study = load_study(args.study)
    cube = _cube(study, args.output)
    if args.compact is not None:             # refused before the tables are written
        from .data.compact import compact_target_problem, write_compact

        problem = compact_target_problem(args.compact)
        if problem:
            raise HopperError(str(args.compact), "--compact", problem)
    _tables(cube, Path(args.output) / study.name)
    if args.compact is not None:
        path = write_compact(cube, args.compact)
        print(f"[hopper] compact cube {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return 0


def _cmd_plot(args) -> int:
    study = load_study(args.study)
    _figures(_cube(study, args.output), Path(args.output) / study.name)
    return 0


def _report(study, output: str) -> None:
    from .report import write_report

    print(f"[hopper] report {write_report(study, output)}")


def _cmd_report(args) -> int:
    _report(load_study(args.study), args.output)
    return 0


def _cmd_export(args) -> int:
    from .export import export_study

    study = load_study(args.study)
    skipped = lambda file, reason: print(f"hopper: {file} not written: {reason}",  # noqa: E731
                                         file=sys.stderr)
    paths = export_study(study, args.output, task=args.task, force=args.force, skipped=skipped)
    for p in paths:
        print(f"[hopper] wrote {p}")
    return 0


def _cmd_bench(argv: list[str]) -> int:
    try:
        from .run.bench import main as bench_main
    except ImportError as e:
        raise _unavailable("workflow.run.bench", "the benchmark (workflow.run.bench.main)",
                           e) from None
    rc = bench_main(argv)
    return int(rc or 0)


# ------------------------------------------------------------------------------ main
def main(argv: list[str] | None = None) -> int:
    from .run.execute import Interrupted

    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        if argv and argv[0] == "bench":      # workflow.run.bench parses its own flags
            return _cmd_bench(argv[1:])
        args = parser.parse_args(argv)
        args.argv = argv
        return args.func(args)
    except HopperError as e:
        for line in e.lines():
            print(f"hopper: {e.label}: {line}", file=sys.stderr)
        return e.exit_status
    except (Interrupted, KeyboardInterrupt):
        print("hopper: interrupted; run the same command again to continue", file=sys.stderr)
        return 130
    except Exception as e:
        if os.environ.get("HOPPER_DEBUG"):
            raise
        print(f"hopper: error: {type(e).__name__}: {e} (set HOPPER_DEBUG=1 for the traceback)",
              file=sys.stderr)
        return 1


if __name__ == "__main__":   # python -m workflow.cli
    sys.exit(main())
