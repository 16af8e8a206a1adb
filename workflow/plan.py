"""The cost plan of a study (``hopper plan``): every task with its state and estimated cost.

>>> from workflow.study import load_study
>>> print(format_plan(load_study("studies/tiny.toml"), "outputs"))

A task's cost is its particle-steps (:meth:`workflow.study.Task.cost`), its estimated wall
time that cost over the throughput measured by ``hopper bench`` (:func:`read_throughput`).
Nothing here runs a task or takes the study lock; the lock is only reported.
"""
from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

from .layout import read_failure, study_dir, study_hint, task_paths, task_state
from .lock import describe as describe_lock, read_lock
from .study import Study, Task
from .taskfile import check_task_file, corrupt_copies
from .texttable import format_table
from .timefmt import format_seconds

__all__ = ["DEFAULT_THROUGHPUT", "PlanRow", "plan", "format_plan", "read_throughput"]

DEFAULT_THROUGHPUT = 4e6      # particle-steps per second per task, when nothing was measured
_THROUGHPUT_KEYS = ("particle_steps_per_s", "particle_steps_per_second", "throughput")


def read_throughput(output: str | os.PathLike = "outputs") -> tuple[float, str]:
    """Particle-steps per second for cost estimates, and where the number came from.

    Parameters
    ----------
    output : path-like
        The output root; the number is read from ``<output>/.bench.json`` (key
        ``particle_steps_per_s``; also accepted: ``particle_steps_per_second``,
        ``throughput``).

    Returns
    -------
    throughput : float
        Particle-steps per second per task (grains x time steps / wall s);
        :data:`DEFAULT_THROUGHPUT` when nothing usable was measured.
    source : str
        Where ``throughput`` came from, for the plan's header.
    """
    path = Path(output) / ".bench.json"
    if path.exists():
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            for k in _THROUGHPUT_KEYS:
                v = data.get(k) if isinstance(data, dict) else None
                if isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0:
                    return float(v), f"measured, from {path}"
        except (OSError, ValueError):
            pass
        return DEFAULT_THROUGHPUT, (f"default; {path} has no usable "
                                    f"'{_THROUGHPUT_KEYS[0]}' — run `hopper bench`")
    return DEFAULT_THROUGHPUT, "default; run `hopper bench` to measure this machine"


@dataclasses.dataclass
class PlanRow:
    """One task of the plan.

    Attributes
    ----------
    task : Task
    state : str
        ``done``, ``partial``, ``pending``, ``failed`` or ``corrupt``
        (:func:`workflow.layout.task_state`).
    particle_steps : float
        The task's cost, grains x time steps.
    wall_s : float
        Its estimated wall time, s (``particle_steps`` / throughput).
    note : str
        What the plan says about it (a failure reason, a checkpoint, a corrupt file).
    """

    task: Task
    state: str
    particle_steps: float
    wall_s: float
    note: str = ""


def plan(study: Study, output: str | os.PathLike = "outputs") -> tuple[list[PlanRow], float, str]:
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
    throughput : float
        Particle-steps per second per task used for ``wall_s`` (:func:`read_throughput`).
    source : str
        Where the throughput came from.
    """
    sdir = study_dir(study, output)
    rate, source = read_throughput(output)
    rows = []
    for t in study.tasks():
        paths = task_paths(sdir, t.name)
        problem = check_task_file(paths["nc"], t) if paths["nc"].exists() else None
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
        moved = corrupt_copies(paths["nc"])
        if moved and st != "corrupt":
            note = "; ".join(x for x in (note, f"corrupt output moved aside to {moved[-1].name}")
                             if x)
        cost = t.cost()
        rows.append(PlanRow(t, st, cost, cost / rate, note))
    return rows, rate, source


def format_plan(study: Study, output: str | os.PathLike = "outputs",
                workers: int | None = None) -> str:
    """The text of ``hopper plan``: a header (task counts by state, the lock, the
    throughput), the table of :func:`plan` and the total still to run.

    Parameters
    ----------
    study : Study
    output : path-like
        The output root.
    workers : int, optional
        Tasks assumed to run at once for the wall-time estimate (default: the study's
        ``[execution] workers``).
    """
    rows, rate, source = plan(study, output)
    workers = workers or study.execution["workers"]
    counts = {s: sum(r.state == s for r in rows) for s in ("done", "partial", "pending", "failed")}
    n_corrupt = sum(r.state == "corrupt" for r in rows)
    lock = describe_lock(read_lock(study_dir(study, output)), study_hint(study, output))
    head = (f"study {study.name}: {len(rows)} tasks over {' x '.join(study.dims) or 'no grid'} "
            f"({', '.join(f'{n} {s}' for s, n in counts.items())}"
            f"{f', {n_corrupt} corrupt' if n_corrupt else ''}) -> {study_dir(study, output)}\n"
            + (f"{lock}\n" if lock else "")
            + f"throughput: {rate:.3g} particle-steps/s per task ({source})\n")
    body = format_table(["task", "state", "grains", "particle-steps", "est. wall", "note"],
                        [[r.task.name, r.state, str(r.task.params["grains.count"]),
                          f"{r.particle_steps:.3g}", format_seconds(r.wall_s), r.note]
                         for r in rows])
    todo = [r for r in rows if r.state != "done"]
    tot_steps = sum(r.particle_steps for r in todo)
    tot_wall = sum(r.wall_s for r in todo)
    tail = (f"\nto run: {len(todo)} tasks, {tot_steps:.3g} particle-steps, {format_seconds(tot_wall)} "
            f"of task time, about {format_seconds(tot_wall / max(1, min(workers, len(todo) or 1)))} "
            f"on {workers} worker{'s' * (workers != 1)} (partial tasks counted in full)")
    return head + body + tail
