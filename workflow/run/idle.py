"""Idle cores at the end of a study: the engine threads each running task is asked to take
once fewer tasks are left than the cluster has worker slots (``[execution]
fill_idle_cores``; a local cluster only). The request is a one-line file
``tasks/<task>.threads`` that :func:`workflow.run.task.run_task` reads at every progress report.
"""
from __future__ import annotations

from pathlib import Path

from sim.atomic import write_text_atomic

from .layout import task_files
from .progress import ProgressBoard

__all__ = ["IdleCores"]


class IdleCores:
    """The engine threads each running task is asked to take (``tasks/<name>.threads``,
    read by :func:`workflow.run.task.run_task`) once fewer tasks are left than there are
    worker slots: the ``slots`` shared out as evenly as possible (the earlier tasks get the
    remainder), never fewer than ``threads_per_task``. ``slots = 0`` turns it off.
    Requests left by an earlier run of these tasks are removed first."""

    def __init__(self, tdir: Path, slots: int, threads_per_task: int, names: list[str]):
        self.tdir, self.slots, self.base = tdir, int(slots or 0), int(threads_per_task)
        self.asked: dict[str, int] = {}
        for name in names:
            task_files(tdir, name)["threads"].unlink(missing_ok=True)

    def update(self, running: list[str], board: ProgressBoard | None = None) -> None:
        """Ask again, given the names of the tasks not yet finished (in submission order)."""
        for name in [n for n in self.asked if n not in running]:
            task_files(self.tdir, name)["threads"].unlink(missing_ok=True)
            del self.asked[name]
        if not running or len(running) >= self.slots:
            return
        each, extra = divmod(self.slots, len(running))
        for k, name in enumerate(running):
            want = max(self.base, each + (k < extra))
            if self.asked.get(name, self.base) != want:
                write_text_atomic(task_files(self.tdir, name)["threads"], f"{want}\n")
                self.asked[name] = want
                if board is not None:
                    board.say(f"[hopper] {name}: {want} engine threads (idle cores at the end "
                              "of the study)")

    def clear(self) -> None:
        """Remove every request still standing."""
        self.update([])
