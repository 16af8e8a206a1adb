"""The study-wide progress display of ``hopper run``: tasks done, the simulated time of each
running task, and an ETA.

Fed by the progress messages the tasks send from the workers (:mod:`workflow.run.execute` passes
each one to :meth:`ProgressBoard.on_message`, in the client's event thread) and by the
executor's accounting of finished tasks; drawn on a stream, redrawn in place on a terminal.
"""
from __future__ import annotations

import threading
import time
from typing import TextIO

from .timefmt import format_seconds

__all__ = ["ProgressBoard"]


class ProgressBoard:
    """The study-wide progress display: tasks done, simulated time per running task, ETA.

    Parameters
    ----------
    n_total : int
        Tasks of the study.
    n_skipped : int
        Tasks already done before this run (not run again).
    slots : int or None
        Tasks that run at once (worker threads); ``None`` when unknown, and then the ETA is
        unknown too (``?``) rather than a guess.
    stream : text stream or None
        Where the display goes; ``None``: nowhere.
    interval : float, optional
        Least wall seconds between two redraws (default: 1 s on a terminal, else 30 s).
    tty : bool, optional
        Redraw one line in place (default: whether ``stream`` is a terminal).

    The ETA (s) is the remaining simulated time of the running tasks at their measured
    rates, plus the queued tasks at the mean full-task wall time, over ``slots``.
    """

    def __init__(self, n_total: int, n_skipped: int, slots: int | None, stream: TextIO | None,
                 interval: float | None = None, tty: bool | None = None):
        self.n_total, self.n_skipped = n_total, n_skipped
        self.slots = slots if slots and slots > 0 else None
        self.stream = stream
        self.tty = (stream is not None and hasattr(stream, "isatty") and stream.isatty()) \
            if tty is None else tty
        self.interval = interval if interval is not None else (1.0 if self.tty else 30.0)
        self.lock = threading.Lock()
        self.running: dict[str, dict] = {}     # task -> {"first": msg, "last": msg}
        self.walls: list[float] = []           # full wall times of tasks finished this run
        self.n_done = self.n_failed = 0
        self.n_left = n_total - n_skipped       # tasks of this run not finished yet
        self.messages = 0
        self._last_render = 0.0
        self._drawn = False

    # called from the client's event-loop thread
    def on_message(self, msg: dict) -> None:
        name = msg.get("task")
        if not name:
            return
        with self.lock:
            self.messages += 1
            if msg.get("phase") == "finished":
                self.running.pop(name, None)
                return
            ent = self.running.setdefault(name, {"first": msg, "last": msg})
            if ent["first"].get("sim_time") in (None, 0.0) or msg.get("phase") == "started":
                ent["first"] = msg
            ent["last"] = msg

    def set_slots(self, slots: int | None) -> None:
        """A new count of the worker threads; ``None`` (not counted) keeps the last one."""
        if slots and slots > 0:
            with self.lock:
                self.slots = slots

    def attempt_failed(self, name: str) -> None:
        with self.lock:
            self.running.pop(name, None)

    def finished(self, name: str, ok: bool, wall: float | None) -> None:
        with self.lock:
            self.running.pop(name, None)
            self.n_left -= 1
            if ok:
                self.n_done += 1
                if wall:
                    self.walls.append(wall)
            else:
                self.n_failed += 1

    @staticmethod
    def _remaining(ent: dict) -> tuple[float | None, float | None]:
        """(remaining wall s, full-task wall s) estimated from a running task's messages."""
        a, b = ent["first"], ent["last"]
        try:
            ds = float(b["sim_time"]) - float(a["sim_time"])
            dw = float(b["wall_s"]) - float(a["wall_s"])
            total = float(b["total_time"])
            if ds <= 0 or dw <= 0:
                return None, None
            rate = ds / dw
            return (total - float(b["sim_time"])) / rate, total / rate
        except (KeyError, TypeError, ValueError):
            return None, None

    def eta(self) -> float | None:
        with self.lock:
            if self.slots is None:
                return None
            est = [self._remaining(e) for e in self.running.values()]
            fulls = [f for _, f in est if f] + self.walls
            per_task = sum(fulls) / len(fulls) if fulls else None
            remaining = 0.0
            for rem, _ in est:
                if rem is None:
                    if per_task is None:
                        return None
                    rem = per_task / 2
                remaining += rem
            queued = max(0, self.n_left - len(self.running))
            if queued:
                if per_task is None:
                    return None
                remaining += queued * per_task
            return remaining / self.slots

    def line(self) -> str:
        eta = self.eta()
        with self.lock:
            parts = [f"{self.n_done + self.n_skipped}/{self.n_total} done"]
            if self.n_skipped:
                parts[0] += f" ({self.n_skipped} skipped)"
            if self.n_failed:
                parts.append(f"{self.n_failed} failed")
            parts.append(f"{len(self.running)} running")
            run = []
            for name, ent in sorted(self.running.items()):
                m = ent["last"]
                st, tt = m.get("sim_time"), m.get("total_time")
                short = name.rsplit("-", 1)[0]
                if isinstance(st, (int, float)) and isinstance(tt, (int, float)):
                    run.append(f"{short} {m.get('phase', '')} {st:.3g}/{tt:.3g} s"
                               .replace("  ", " "))
                else:
                    run.append(f"{short} {m.get('phase', '')}".strip())
        text = "[hopper] " + ", ".join(parts)
        if run:
            text += " | " + "; ".join(run)
        return text + f" | ETA {format_seconds(eta)}"

    def render(self, force: bool = False) -> None:
        if self.stream is None:
            return
        now = time.monotonic()
        if not force and now - self._last_render < self.interval:
            return
        self._last_render = now
        text = self.line()
        if self.tty:
            self.stream.write("\r\033[K" + text)
            self._drawn = True
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def say(self, text: str) -> None:
        """Print a line without garbling the live display."""
        if self.stream is None:
            return
        if self.tty and self._drawn:
            self.stream.write("\r\033[K")
        self.stream.write(text + "\n")
        self.stream.flush()
        if self.tty and self._drawn:
            self._last_render = 0.0

    def close(self) -> None:
        if self.stream is not None and self.tty and self._drawn:
            self.stream.write("\r\033[K" + self.line() + "\n")
            self.stream.flush()
