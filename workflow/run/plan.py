"""The cost plan of a study (``hopper plan``): every task with its state and estimated cost.

>>> from workflow.study.study import load_study
>>> print(format_plan(load_study("studies/tiny.toml"), "outputs"))

A task's cost is its particle-steps (:meth:`workflow.study.study.Task.cost`), its estimated wall
time that cost over the throughput measured by ``hopper bench`` for the task's integrator and
time step (:func:`read_throughput`). Nothing here runs a task or takes the study lock; the
lock is only reported.
"""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from .benchrecord import (DEFAULT_DT, DEFAULT_INTEGRATOR, THROUGHPUT_KEYS, dashpot_key,
                          describe_key, entry_key, entry_throughput_for, nondefault_tolerance,
                          read_entries, record_path, same_step, same_tolerance, select_entry)
from .layout import read_failure, study_dir, study_hint, task_paths, task_state
from .lock import describe as describe_lock, read_lock
from ..study.study import Study, Task
from .taskfile import CheckedFiles, corrupt_copies
from .task import STEP_PARAMETERS, config_from_params, step_warnings
from .texttable import format_table
from .timefmt import format_seconds

__all__ = ["DEFAULT_THROUGHPUT", "PlanRow", "plan", "format_plan", "read_throughput"]

DEFAULT_THROUGHPUT = 4e6      # particle-steps per second per task, when nothing was measured


def _bench_command(integrator: str, dt: float, dashpot_tolerance: float | None = None) -> str:
    """The ``hopper bench`` command that measures ``integrator`` at step ``dt`` (s) (and,
    implicit, at ``dashpot_tolerance``, m/s)."""
    default = integrator == DEFAULT_INTEGRATOR and same_step(dt, DEFAULT_DT)
    flags = "" if default else f" --integrator {integrator} --dt {dt:g}"
    tol = nondefault_tolerance(integrator, dashpot_tolerance)
    if tol is not None:
        flags += f" --dashpot-tolerance {tol:g}"
    return f"hopper bench{flags}"


def _load_record(output: str | os.PathLike) -> tuple[Path, list[dict] | None]:
    """The bench record's path and usable entries; ``None`` when there is no record, ``[]``
    when it cannot be read."""
    path = record_path(output)
    if not path.exists():
        return path, None
    try:
        return path, read_entries(path)
    except (OSError, ValueError):
        return path, []


def _entry_label(entry: dict) -> str:
    """Which record a bench entry is: integrator, step, grains and threads."""
    label = describe_key(*entry_key(entry))
    if "integrator" not in entry:
        return f"an old single-entry record, taken as {label}"
    extra = [f"{entry['grains']} grains" if "grains" in entry else "",
             f"{entry['threads']} thread{'s' * (entry['threads'] != 1)}"
             if isinstance(entry.get("threads"), int) else ""]
    return ", ".join([label] + [x for x in extra if x])


def _throughput_from(path: Path, entries: list[dict] | None, integrator: str,
                     dt: float, dashpot_tolerance: float | None = None,
                     threads: int = 1, grains: int | None = None) -> tuple[float, str]:
    """:func:`read_throughput` from an already read record (:func:`_load_record`)."""
    cmd = _bench_command(integrator, dt, dashpot_tolerance)
    if path.parent != Path("outputs"):             # the record goes beside these outputs
        cmd += f" --output {path.parent}"
    if entries is None:
        return DEFAULT_THROUGHPUT, f"default; run `{cmd}` to measure this machine"
    if not entries:
        return DEFAULT_THROUGHPUT, (f"default; {path} has no usable "
                                    f"'{THROUGHPUT_KEYS[0]}' — run `{cmd}`")
    entry, exact = select_entry(entries, integrator, dt, dashpot_tolerance, grains)
    if entry is None:
        have = ", ".join(describe_key(*entry_key(e)) for e in entries)
        return DEFAULT_THROUGHPUT, (f"default; {path} has no record for {integrator} "
                                    f"(recorded: {have}) — run `{cmd}`")
    rate, how = entry_throughput_for(entry, threads)
    label = _entry_label(entry) + (f" ({how})" if how else "")
    if exact:
        return rate, f"measured, from {path}: {label}"
    _, step, tol = entry_key(entry)
    want = dashpot_key(integrator, dashpot_tolerance)
    notes = ([] if same_step(step, dt) else [f"the nearest recorded step to dt = {dt:g} s"]) + (
        [] if same_tolerance(tol, want)
        else [f"measured at a dashpot tolerance of {tol:g} m/s, the tasks have {want:g}"])
    return rate, (f"measured, from {path}: {label}, {'; '.join(notes)} — run `{cmd}` to "
                  f"measure this one")


def read_throughput(output: str | os.PathLike = "outputs", integrator: str = DEFAULT_INTEGRATOR,
                    dt: float = DEFAULT_DT, threads: int = 1,
                    dashpot_tolerance: float | None = None,
                    grains: int | None = None) -> tuple[float, str]:
    """Particle-steps per second for cost estimates of ``integrator`` at step ``dt``, and
    where the number came from.

    Parameters
    ----------
    output : path-like
        The output root; the number is read from ``<output>/.bench.json``
        (:mod:`workflow.run.benchrecord`; an old single-entry file describes the default, Gear
        at dt = 1e-6 s).
    integrator : str
        The time integrator to estimate for (``protocol.integrator``; default ``gear4``).
    dt : float
        Its time step, s (``protocol.dt``; default 1e-6).
    threads : int
        Engine threads per task (``execution.threads_per_task``): a 2-thread bench gives a
        1-thread task the serial figure it timed in the same call
        (:func:`workflow.run.benchrecord.entry_throughput_for`).
    dashpot_tolerance : float, optional
        The implicit integrator's ``protocol.dashpot_tolerance``, m/s (default 1e-7): the
        sweeps, and so the throughput, depend on it.
    grains : int, optional
        The tasks' number of grains: of several benches of the same scheme, the one of the
        nearest size is used (the throughput per grain depends on the size through the
        caches).

    Returns
    -------
    throughput : float
        Particle-steps per second per task (grains x time steps / wall s): the record's entry
        for ``integrator`` at ``dt``, else its entry for ``integrator`` at the nearest step;
        :data:`DEFAULT_THROUGHPUT` when nothing usable was measured for ``integrator``.
    source : str
        Where ``throughput`` came from (which record, or why the default), for the plan's
        header.
    """
    return _throughput_from(*_load_record(output), integrator, dt, dashpot_tolerance, threads,
                            grains)


@dataclasses.dataclass
class PlanRow:
    """One task of the plan.

    Attributes
    ----------
    task : Task
    state : str
        ``done``, ``partial``, ``pending``, ``failed`` or ``corrupt``
        (:func:`workflow.run.layout.task_state`).
    particle_steps : float
        The task's cost, grains x time steps.
    wall_s : float
        Its estimated wall time, s (``particle_steps`` / ``throughput``).
    note : str
        What the plan says about it (a failure reason, a checkpoint, a corrupt file).
    throughput : float
        Particle-steps per second used for ``wall_s``, that of the task's integrator and step
        (:func:`read_throughput`).
    """

    task: Task
    state: str
    particle_steps: float
    wall_s: float
    note: str = ""
    throughput: float = DEFAULT_THROUGHPUT


def _task_key(params: dict) -> tuple[str, float, float | None]:
    """``(integrator, dt, dashpot tolerance)`` of a task's or a study's parameters, dt in s,
    the tolerance in m/s for the implicit integrator and ``None`` for the others (a task
    without ``protocol.dashpot_tolerance`` has the default)."""
    integrator = str(params.get("protocol.integrator", DEFAULT_INTEGRATOR))
    return (integrator, float(params.get("protocol.dt", DEFAULT_DT)),
            dashpot_key(integrator, params.get("protocol.dashpot_tolerance")))


def plan(study: Study, output: str | os.PathLike = "outputs"
         ) -> tuple[list[PlanRow], dict[tuple, tuple[float, str]]]:
    """Every task of ``study`` with its state and cost.

    Parameters
    ----------
    study : Study
    output : path-like
        The output root (the study's files are under ``<output>/<study>/``).

    Returns
    -------
    rows : list of PlanRow
        One per task, in the study's task order.
    throughputs : dict
        ``(integrator, dt in s, dashpot tolerance in m/s or None)`` -> ``(particle-steps per
        second per task, where it came from)`` (:func:`read_throughput`), one item per
        integrator, step and tolerance of the study's tasks, in task order (the study's own
        when it has no tasks).
    """
    sdir = study_dir(study, output)
    path, entries = _load_record(output)
    tasks = study.tasks()
    threads = int(study.execution["threads_per_task"])
    grains: dict[tuple, int] = {}      # the largest task of each key
    for p in [t.params for t in tasks] or [study.base]:
        k = _task_key(p)
        grains[k] = max(grains.get(k, 0), int(p["grains.count"]))
    throughputs = {k: _throughput_from(path, entries, *k, threads=threads, grains=g)
                   for k, g in grains.items()}
    rows = []
    tdir = sdir / "tasks"
    checked = CheckedFiles(tdir)
    try:
        listing = os.listdir(tdir)
    except OSError:
        listing = []
    for t in tasks:
        paths = task_paths(sdir, t.name)
        problem = checked.check(paths["nc"], t) if paths["nc"].exists() else None
        st = "corrupt" if problem else task_state(sdir, t.name)
        note = ""
        if st == "corrupt":
            note = f"{paths['nc'].name} {problem}; `hopper run` moves it aside and reruns"
        elif st == "failed":
            note = read_failure(paths["failed"]).get("reason", "")
            if paths["ckpt"].exists():
                note = "checkpoint kept; " + note
        elif st == "partial":
            note = "resumes from its checkpoint"
        moved = corrupt_copies(paths["nc"], listing)
        if moved and st != "corrupt":
            note = "; ".join(x for x in (note, f"corrupt output moved aside to {moved[-1].name}")
                             if x)
        cost = t.cost()
        rate = throughputs[_task_key(t.params)][0]
        rows.append(PlanRow(t, st, cost, cost / rate, note, rate))
    checked.save()
    return rows, throughputs


def _throughput_lines(throughputs: dict[tuple, tuple[float, str]]) -> str:
    """The plan header's throughput line(s): one, or one per integrator and step."""
    if len(throughputs) == 1:
        rate, source = next(iter(throughputs.values()))
        return f"throughput: {rate:.3g} particle-steps/s per task ({source})\n"
    return "throughput by integrator and step:\n" + "".join(
        f"  {describe_key(*k)}: {rate:.3g} particle-steps/s per task ({source})\n"
        for k, (rate, source) in throughputs.items())


def _step_warnings(rows: list[PlanRow]) -> list[str]:
    """The step warnings of the plan's tasks (:func:`workflow.run.task.step_warnings`), each
    once; one configuration is built per distinct set of the parameters they depend on."""
    out, seen = [], set()
    for r in rows:
        key = tuple(r.task.params[k] for k in STEP_PARAMETERS)
        if key not in seen:
            seen.add(key)
            cfg = config_from_params(r.task.params)
            out += [w for w in step_warnings(cfg) if w not in out]
    return out


def format_plan(study: Study, output: str | os.PathLike = "outputs",
                workers: int | None = None) -> str:
    """The text of ``hopper plan``: a header (task counts by state, the lock, the step
    warnings (:func:`_step_warnings`), the throughput of each integrator and step, and which
    bench record gave it), the table of :func:`plan` and the total still to run.

    Parameters
    ----------
    study : Study
    output : path-like
        The output root.
    workers : int, optional
        Tasks assumed to run at once for the wall-time estimate (default: the study's
        ``[execution] workers``).
    """
    rows, throughputs = plan(study, output)
    workers = workers or study.execution["workers"]
    counts = {s: sum(r.state == s for r in rows) for s in ("done", "partial", "pending", "failed")}
    n_corrupt = sum(r.state == "corrupt" for r in rows)
    lock = describe_lock(read_lock(study_dir(study, output)), study_hint(study, output))
    warnings = _step_warnings(rows)
    head = (f"study {study.name}: {len(rows)} tasks over {' x '.join(study.dims) or 'no grid'} "
            f"({', '.join(f'{n} {s}' for s, n in counts.items())}"
            f"{f', {n_corrupt} corrupt' if n_corrupt else ''}) -> {study_dir(study, output)}\n"
            + (f"{lock}\n" if lock else "")
            + "".join(f"warning: {w}\n" for w in warnings)
            + _throughput_lines(throughputs))
    body = format_table(["task", "state", "grains", "particle-steps", "est. wall", "note"],
                        [[r.task.name, r.state, str(r.task.params["grains.count"]),
                          f"{r.particle_steps:.3g}", format_seconds(r.wall_s), r.note]
                         for r in rows])
    todo = [r for r in rows if r.state != "done"]
    tot_steps = sum(r.particle_steps for r in todo)
    tot_wall = sum(r.wall_s for r in todo)
    tail = (f"\nto run: {len(todo)} tasks, {tot_steps:.3g} particle-steps, "
            f"{format_seconds(tot_wall)} of task time, about "
            f"{format_seconds(tot_wall / max(1, min(workers, len(todo) or 1)))} "
            f"on {workers} worker{'s' * (workers != 1)} (partial tasks counted in full)")
    return head + body + tail
