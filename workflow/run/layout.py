"""Where a study's files live under the output root, and the state of each task read from them.

Layout under ``<output>/<study>/``: ``study.toml`` (the resolved manifest), ``hopper.lock``
(while a run holds the study, :mod:`workflow.run.lock`), and in ``tasks/`` per task ``<task>.nc``
(its result), ``<task>.ckpt`` (its checkpoint while it runs), ``<task>.failed.json`` (why it
failed) and ``<task>.nc.corrupt-<UTC time>`` (a task file that failed the check of
:mod:`workflow.run.taskfile`, moved aside).  Used by the executor (:mod:`workflow.run.execute`)
and by the cost plan (:mod:`workflow.run.plan`).
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from ..study.study import Study, Task
from .taskfile import check_task_file

__all__ = ["study_dir", "task_files", "task_paths", "task_state", "read_failure", "study_hint"]


def study_dir(study: Study, output: str | os.PathLike = "outputs") -> Path:
    """The folder of ``study`` under the output root ``output``: ``<output>/<study name>``."""
    return Path(output) / study.name


def task_files(task_dir: str | os.PathLike, name: str) -> dict[str, Path]:
    """The files of task ``name`` in the tasks folder ``task_dir``: keys ``nc`` (result),
    ``ckpt`` (checkpoint), ``failed`` (failure record) and ``threads`` (the engine threads
    the run asks a running task to take, while it has idle cores: :mod:`workflow.run.execute`)."""
    tdir = Path(task_dir)
    return {"nc": tdir / f"{name}.nc", "ckpt": tdir / f"{name}.ckpt",
            "failed": tdir / f"{name}.failed.json", "threads": tdir / f"{name}.threads"}


def task_paths(sdir: Path, name: str) -> dict[str, Path]:
    """The files of task ``name`` in the study folder ``sdir`` (:func:`task_files` of its
    ``tasks/`` folder)."""
    return task_files(Path(sdir) / "tasks", name)


def task_state(sdir: Path, name: str, task: Task | None = None) -> str:
    """``done`` (output exists), ``failed`` (failure record), ``partial`` (checkpoint exists)
    or ``pending``; given the ``task``, an output that fails :func:`check_task_file` is
    ``corrupt``."""
    p = task_paths(sdir, name)
    if p["nc"].exists():
        if task is not None and check_task_file(p["nc"], task) is not None:
            return "corrupt"
        return "done"
    if p["failed"].exists():
        return "failed"
    if p["ckpt"].exists():
        return "partial"
    return "pending"


def read_failure(path: Path) -> dict:
    """The failure record at ``path`` (a ``<task>.failed.json``), ``{}`` when unreadable."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def study_hint(study: Study, output: str | os.PathLike) -> str:
    """How to name this study on the command line, for advice in messages."""
    hint = str(study.path)
    return hint if Path(output) == Path("outputs") else f"{hint} --output {output}"
