"""Run the tasks of a study on dask.distributed: skip what is done, retry and record failures,
show progress fed from the workers, end with a summary.

>>> from workflow.study import load_study
>>> result = run_study(load_study("studies/tiny.toml"), "outputs")
>>> print(result.summary()); result.exit_code

Layout under ``<output>/<study>/``: ``study.toml`` (the resolved manifest), ``hopper.lock``
(while a run holds the study, :mod:`workflow.lock`), and in ``tasks/`` per task ``<task>.nc``
(written by the task function, atomically), ``<task>.ckpt`` (its checkpoint while it runs),
``<task>.failed.json`` (why it failed, written here) and ``<task>.nc.corrupt-<UTC time>`` (a
task file that failed the check of :mod:`workflow.taskfile`, moved aside; the task reran).

The task function (default :func:`workflow.task.run_task`, imported lazily; or the
``module:function`` named by the environment variable ``HOPPER_TASK_FUNCTION``) is called on a
worker as ``task_fn(params, task_dir, name, progress=cb, checkpoint_interval=s, threads=n)``
(plus ``coords={dim: value}`` when it accepts that keyword).  ``cb(dict)`` forwards the dict to
the client as a dask worker event on a topic private to this run; the client's handler feeds
the progress display (and an optional ``on_event`` hook).
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import errno
import importlib
import inspect
import json
import logging
import math
import os
import sys
import threading
import time
import traceback
import uuid
from pathlib import Path
from typing import Any, Callable, TextIO

from .atomic import write_text_atomic
from .lock import describe as describe_lock, read_lock, study_lock
from .outdir import OutputError, prepare_study_dir
from .timefmt import format_seconds
from .study import RunError, Study, Task, write_resolved
from .taskfile import check_task_file, corrupt_copies, move_aside

__all__ = [
    "DEFAULT_THROUGHPUT", "RunResult", "TaskRecord", "PlanRow", "Interrupted", "run_study",
    "plan", "format_plan", "task_state", "task_paths", "read_throughput",
    "resolve_task_function", "open_client", "study_dir",
]

CONNECT_TIMEOUT = "20s"       # how long to try reaching an existing scheduler
DEFAULT_THROUGHPUT = 4e6      # particle-steps per second per task, when nothing was measured
SLOT_RECOUNT_S = 5.0          # how often a run recounts the worker threads (for the ETA)
_THROUGHPUT_KEYS = ("particle_steps_per_s", "particle_steps_per_second", "throughput")
log = logging.getLogger("hopperflow")


class Interrupted(Exception):
    """``hopper run`` was interrupted; checkpoints are kept and a rerun continues."""


# ------------------------------------------------------------------------------ paths, state
def study_dir(study: Study, output: str | os.PathLike = "outputs") -> Path:
    return Path(output) / study.name


def task_paths(sdir: Path, name: str) -> dict[str, Path]:
    tdir = Path(sdir) / "tasks"
    return {"nc": tdir / f"{name}.nc", "ckpt": tdir / f"{name}.ckpt",
            "failed": tdir / f"{name}.failed.json"}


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


def _read_failure(path: Path) -> dict:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


# ------------------------------------------------------------------------------ plan
def read_throughput(output: str | os.PathLike = "outputs") -> tuple[float, str]:
    """Particle-steps per second for cost estimates, and where the number came from.

    Read from ``<output>/.bench.json`` (key ``particle_steps_per_s``; also accepted:
    ``particle_steps_per_second``, ``throughput``), else :data:`DEFAULT_THROUGHPUT`.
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
    task: Task
    state: str
    particle_steps: float
    wall_s: float
    note: str = ""


def plan(study: Study, output: str | os.PathLike = "outputs") -> tuple[list[PlanRow], float, str]:
    """Every task with its state and cost: ``(rows, throughput, throughput_source)``."""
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
            note = _read_failure(paths["failed"]).get("reason", "")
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


def _table(header: list[str], rows: list[list[str]]) -> str:
    w = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)]
    line = lambda cells: "  ".join(c.ljust(w[i]) for i, c in enumerate(cells)).rstrip()  # noqa: E731
    return "\n".join([line(header), line(["-" * x for x in w])] + [line(r) for r in rows])


def format_plan(study: Study, output: str | os.PathLike = "outputs",
                workers: int | None = None) -> str:
    rows, rate, source = plan(study, output)
    workers = workers or study.execution["workers"]
    counts = {s: sum(r.state == s for r in rows) for s in ("done", "partial", "pending", "failed")}
    n_corrupt = sum(r.state == "corrupt" for r in rows)
    lock = describe_lock(read_lock(study_dir(study, output)), _study_hint(study, output))
    head = (f"study {study.name}: {len(rows)} tasks over {' x '.join(study.dims) or 'no grid'} "
            f"({', '.join(f'{n} {s}' for s, n in counts.items())}"
            f"{f', {n_corrupt} corrupt' if n_corrupt else ''}) -> {study_dir(study, output)}\n"
            + (f"{lock}\n" if lock else "")
            + f"throughput: {rate:.3g} particle-steps/s per task ({source})\n")
    body = _table(["task", "state", "grains", "particle-steps", "est. wall", "note"],
                  [[r.task.name, r.state, str(r.task.params["grains.count"]),
                    f"{r.particle_steps:.3g}", format_seconds(r.wall_s), r.note] for r in rows])
    todo = [r for r in rows if r.state != "done"]
    tot_steps = sum(r.particle_steps for r in todo)
    tot_wall = sum(r.wall_s for r in todo)
    tail = (f"\nto run: {len(todo)} tasks, {tot_steps:.3g} particle-steps, {format_seconds(tot_wall)} "
            f"of task time, about {format_seconds(tot_wall / max(1, min(workers, len(todo) or 1)))} "
            f"on {workers} worker{'s' * (workers != 1)} (partial tasks counted in full)")
    return head + body + tail


# ------------------------------------------------------------------------------ task function
def resolve_task_function(task_fn: Callable | str | None = None) -> Callable:
    """The task function: given, a ``"module:function"`` string, ``$HOPPER_TASK_FUNCTION``,
    or :func:`workflow.task.run_task`."""
    if callable(task_fn):
        return task_fn
    spec = task_fn or os.environ.get("HOPPER_TASK_FUNCTION") or "workflow.task:run_task"
    mod, _, attr = spec.partition(":")
    try:
        fn = getattr(importlib.import_module(mod), attr or "run_task")
    except (ImportError, AttributeError) as e:
        raise RunError("task function", spec, f"cannot be imported ({type(e).__name__}: "
                         f"{e}); expected 'module:function'") from None
    return fn


def _accepts(fn: Callable, kw: str) -> bool:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return False
    return kw in sig.parameters or any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())


def _plain(v: Any) -> Any:
    """A msgpack-friendly copy of a progress value."""
    if v is None or isinstance(v, (bool, int, float, str)):
        return v
    if hasattr(v, "item") and callable(v.item):
        try:
            return v.item()
        except (TypeError, ValueError):
            pass
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return str(v)


def _execute_task(task_fn: Callable, params: dict, task_dir: str, name: str, topic: str,
                  checkpoint_interval: float, threads: int, coords: dict | None) -> dict:
    """Runs on a dask worker: call the task function with a progress callback that forwards
    every message to the client as a worker event."""
    try:
        from distributed import get_worker
        worker = get_worker()
        address = worker.address
    except (ImportError, ValueError):   # not on a worker (direct call): progress goes nowhere
        worker, address = None, "local"
    t0 = time.time()
    total = float(params.get("protocol.settle_time", 0.0)) + float(params.get("protocol.duration", 0.0))

    def progress(msg: dict) -> None:
        try:
            m = {str(k): _plain(v) for k, v in dict(msg).items()}
            m.setdefault("task", name)
            m["worker"] = address
            m["sent"] = time.time()
            if worker is not None:
                worker.log_event(topic, m)
        except Exception:   # progress must never break a simulation
            pass

    progress({"phase": "started", "sim_time": 0.0, "total_time": total, "wall_s": 0.0})
    kwargs = dict(progress=progress, checkpoint_interval=checkpoint_interval, threads=threads)
    if coords is not None:
        kwargs["coords"] = coords
    path = task_fn(params, Path(task_dir), name, **kwargs)
    wall = time.time() - t0
    progress({"phase": "finished", "sim_time": total, "total_time": total, "wall_s": wall})
    return {"path": str(path) if path is not None else None, "wall_s": wall, "worker": address}


# ------------------------------------------------------------------------------ progress
class ProgressBoard:
    """The study-wide progress display: tasks done, simulated time per running task, ETA."""

    def __init__(self, n_total: int, n_skipped: int, slots: int | None, stream: TextIO | None,
                 interval: float | None = None, tty: bool | None = None):
        """``slots``: tasks that run at once (worker threads); ``None`` when unknown, and then
        the ETA is unknown too (``?``) rather than a guess."""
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
                    run.append(f"{short} {m.get('phase', '')} {st:.3g}/{tt:.3g} s".replace("  ", " "))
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


# ------------------------------------------------------------------------------ results
@dataclasses.dataclass
class TaskRecord:
    name: str
    coords: dict
    state: str                 # "done" (ran now), "skipped" (output existed), "failed"
    attempts: int = 0
    wall_s: float | None = None
    reason: str = ""
    worker: str = ""
    corrupt: str = ""          # where its corrupt output was moved before it reran ("" if not)


@dataclasses.dataclass
class RunResult:
    study: Study
    study_dir: Path
    records: list[TaskRecord]
    events: int = 0            # progress messages received from the workers

    @property
    def failed(self) -> list[TaskRecord]:
        return [r for r in self.records if r.state == "failed"]

    @property
    def ran(self) -> list[TaskRecord]:
        return [r for r in self.records if r.state == "done"]

    @property
    def skipped(self) -> list[TaskRecord]:
        return [r for r in self.records if r.state == "skipped"]

    @property
    def corrupt(self) -> list[TaskRecord]:
        """Tasks whose existing output failed the check, was moved aside and reran."""
        return [r for r in self.records if r.corrupt]

    @property
    def ok(self) -> bool:
        return not self.failed

    @property
    def exit_code(self) -> int:
        return 0 if self.ok else 1

    def summary(self) -> str:
        def reason(r: TaskRecord) -> str:
            moved = f"corrupt output moved to {Path(r.corrupt).name}" if r.corrupt else ""
            return "; ".join(x for x in (moved, r.reason[:100]) if x)

        rows = [[r.name, r.state, str(r.attempts), format_seconds(r.wall_s) if r.wall_s else "",
                 reason(r)] for r in self.records]
        head = (f"study {self.study.name}: {len(self.ran)} ran, {len(self.skipped)} skipped "
                f"(already done), {len(self.failed)} failed — {self.study_dir}")
        text = head + "\n" + _table(["task", "state", "attempts", "wall", "reason"], rows)
        if self.corrupt:
            text += (f"\n{len(self.corrupt)} task file(s) were corrupt: moved aside to "
                     f"{self.study_dir / 'tasks'}/<task>.nc.corrupt-<UTC time> (kept, not "
                     "deleted) and the task(s) rerun.")
        if self.failed:
            text += (f"\n{len(self.failed)} task(s) failed; reasons in "
                     f"{self.study_dir / 'tasks'}/<task>.failed.json. Fix the cause and run the "
                     "same command again: finished tasks are kept, checkpoints resume.")
        return text


# ------------------------------------------------------------------------------ client
def open_client(scheduler: str = "", workers: int = 2, *, source: str = "--scheduler"):
    """A dask Client: to ``scheduler`` (address or scheduler-file path) if given, else to a new
    LocalCluster of ``workers`` processes x 1 thread.  Returns ``(client, cluster_or_None)``."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            if scheduler.endswith(".json") or os.path.isfile(scheduler):
                if not os.path.isfile(scheduler):
                    raise OSError(f"scheduler file {scheduler} does not exist")
                client = Client(scheduler_file=scheduler, timeout=CONNECT_TIMEOUT)
            else:
                client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as e:
            raise RunError(source, None, f"cannot connect to the dask scheduler "
                             f"{scheduler!r} ({type(e).__name__}: {e}); expected the address "
                             "of a running scheduler, e.g. tcp://host:8786") from None
        return client, None
    try:
        import bokeh  # noqa: F401
        has_dashboard = True
    except ImportError:
        has_dashboard = False
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.CRITICAL)
    cluster._hopper_dashboard = has_dashboard
    return Client(cluster), cluster


# ------------------------------------------------------------------------------ run
def _reason(exc: BaseException | None) -> str:
    if exc is None:
        return "unknown error"
    name = type(exc).__name__
    if name == "KilledWorker":
        return (f"the worker process died while running this task ({exc}); a crash, the "
                "memory limit or a killed process — rerun to resume from the checkpoint")
    if name.endswith("CancelledError"):       # CancelledError, FutureCancelledError
        return f"cancelled (the scheduler lost the task): {exc}".rstrip(": ")
    if isinstance(exc, OSError) and exc.errno == errno.ENOSPC:
        where = f" writing {exc.filename}" if exc.filename else ""
        return (f"no space left on the device{where} (OSError ENOSPC); free some space and "
                "run again — no partial task file was kept")
    text = str(exc).strip().splitlines()
    return f"{name}: {text[0] if text else ''}".rstrip(": ")


def _failure(fut) -> dict:
    """Why a future did not finish: ``error`` (one line), ``exception`` and the full
    ``traceback`` — the worker's when the task raised; for a cancelled or lost task (whose
    ``exception()`` is ``None``) the one of the error that fetching its result raises."""
    exc: BaseException | None = None
    tb = None
    try:
        if fut.status == "error":
            exc = fut.exception()
            try:
                tb = fut.traceback()
            except Exception as e:
                log.debug("no traceback for %s: %s", fut.key, e)
        else:
            fut.result(timeout=10)
    except BaseException as e:   # a cancelled future raises its CancelledError here
        exc, tb = e, e.__traceback__
    if tb is None and exc is not None:
        tb = exc.__traceback__
    if exc is None:
        text = f"(no exception was reported; the future's status is {fut.status!r})"
    else:
        text = "".join(traceback.format_exception(type(exc), exc, tb))
    return {"error": _reason(exc), "traceback": text,
            "exception": f"{type(exc).__name__}: {exc}" if exc is not None else ""}


def _count_slots(client) -> tuple[int | None, str]:
    """Worker threads of the cluster (tasks that run at once), or ``None`` and why not."""
    try:
        n = sum(client.nthreads().values())
    except Exception as e:
        return None, f"the worker threads could not be counted ({type(e).__name__}: {e})"
    if n < 1:
        return None, "no workers have joined the scheduler yet"
    return n, ""


def _note(stream: TextIO | None, text: str) -> None:
    """A warning before the progress display exists: to ``stream``, else to the log."""
    if stream is None:
        log.warning(text)
    else:
        stream.write(text + "\n")
        stream.flush()


def _study_hint(study: Study, output: str | os.PathLike) -> str:
    """How to name this study on the command line, for advice in messages."""
    hint = str(study.path)
    return hint if Path(output) == Path("outputs") else f"{hint} --output {output}"


def run_study(study: Study, output: str | os.PathLike = "outputs", *,
              workers: int | None = None, scheduler: str | None = None, force: bool = False,
              task_fn: Callable | str | None = None, client=None,
              on_event: Callable[[dict], None] | None = None,
              stream: TextIO | None = sys.stderr, display_interval: float | None = None,
              poll: float = 0.1, lock: bool = True, command: str | None = None) -> RunResult:
    """Run every task of ``study`` that is not done; return a :class:`RunResult`.

    ``workers``/``scheduler`` override ``[execution]``; ``client`` (an existing
    ``distributed.Client``) overrides both.  ``force`` reruns done tasks too (their outputs are
    replaced atomically when the new run finishes; checkpoints and failure records are
    cleared first).  ``on_event(msg)`` is called, in the client's event thread, with every
    progress message a task sends.  ``stream`` receives the progress display and notes
    (``None``: silent).

    Before any task starts, the output folder is checked (:func:`prepare_study_dir`, raises
    :class:`workflow.outdir.OutputError`) and, with ``lock`` (the default), the study lock is
    taken for the run (:mod:`workflow.lock`; :class:`workflow.lock.LockError` when another run
    holds it; ``command`` is recorded in it, default ``sys.argv``).  Pass ``lock=False`` when
    the caller holds the lock already.  A task file that fails :func:`check_task_file` is
    moved aside and its task rerun.
    """
    sdir = prepare_study_dir(study_dir(study, output))
    kwargs = dict(workers=workers, scheduler=scheduler, force=force, task_fn=task_fn,
                  client=client, on_event=on_event, stream=stream,
                  display_interval=display_interval, poll=poll)
    if not lock:
        return _run_tasks(study, sdir, **kwargs)
    with study_lock(sdir, command, study_hint=_study_hint(study, output),
                    warn=lambda text: _note(stream, text)):
        return _run_tasks(study, sdir, **kwargs)


def _select(study: Study, sdir: Path, force: bool, stream: TextIO | None
            ) -> tuple[dict[str, TaskRecord], list[Task], dict[str, str]]:
    """Skipped records, the tasks to run, and ``{task: where its corrupt output went}``."""
    records: dict[str, TaskRecord] = {}
    todo: list[Task] = []
    corrupt: dict[str, str] = {}
    for t in study.tasks():
        p = task_paths(sdir, t.name)
        if p["nc"].exists() and not force:
            problem = check_task_file(p["nc"], t)
            if problem is None:
                records[t.name] = TaskRecord(t.name, t.coords, "skipped")
                continue
            try:
                moved = move_aside(p["nc"])
            except OSError as e:
                raise OutputError(str(p["nc"]), None, f"{problem}, and it cannot be moved aside "
                                 f"({type(e).__name__}: {e}); expected a writable tasks/ "
                                 "folder") from None
            corrupt[t.name] = str(moved)
            _note(stream, f"[hopper] warning: {p['nc']} {problem}: not a result; moved aside "
                          f"to {moved.name} and the task runs again")
        elif force:
            for k in ("ckpt", "failed"):
                p[k].unlink(missing_ok=True)
        todo.append(t)
    return records, todo, corrupt


def _record_failure(path: Path, record: dict, board: "ProgressBoard") -> None:
    """Write ``<task>.failed.json``; on a full disk (or any write error) say so and go on —
    the run's summary still lists the failure."""
    try:
        write_text_atomic(path, json.dumps(record, indent=2, default=str) + "\n")
    except OSError as e:
        board.say(f"[hopper] warning: the failure record {path} could not be written "
                  f"({type(e).__name__}: {e})")


def _run_tasks(study: Study, sdir: Path, *, workers, scheduler, force, task_fn, client,
               on_event, stream, display_interval, poll) -> RunResult:
    ex = study.execution
    tdir = (sdir / "tasks").resolve()
    write_resolved(study, sdir / "study.toml")

    tasks = study.tasks()
    records, todo, corrupt = _select(study, sdir, force, stream)

    result = RunResult(study, sdir, [])
    if not todo:
        result.records = [records[t.name] for t in tasks]
        if stream is not None:
            stream.write(f"[hopper] all {len(tasks)} tasks of {study.name} are done; nothing to "
                         "run (--force reruns them)\n")
        return result

    fn = resolve_task_function(task_fn)
    pass_coords = _accepts(fn, "coords")
    own_client = client is None
    cluster = None
    if own_client:
        addr = scheduler if scheduler is not None else ex["scheduler"]
        src = "--scheduler" if scheduler else f"{study.path}: execution.scheduler"
        client, cluster = open_client(addr, workers or ex["workers"], source=src)
    topic = f"hopper-progress-{uuid.uuid4().hex[:12]}"
    slots, why_no_slots = _count_slots(client)
    board = ProgressBoard(len(tasks), len(tasks) - len(todo), slots, stream, display_interval)

    def handler(event: Any) -> None:
        msg = event[1] if isinstance(event, tuple) and len(event) == 2 else event
        if not isinstance(msg, dict):
            return
        board.on_message(msg)
        if on_event is not None:
            try:
                on_event(msg)
            except Exception:
                log.exception("on_event hook failed")

    client.subscribe_topic(topic, handler)
    attempts: dict[str, list[dict]] = {t.name: [] for t in todo}
    pending: dict[Any, Task] = {}

    def submit(t: Task) -> None:
        n = len(attempts[t.name]) + 1
        fut = client.submit(_execute_task, fn, t.params, str(tdir), t.name, topic,
                            float(ex["checkpoint_interval"]), int(ex["threads_per_task"]),
                            dict(t.coords) if pass_coords else None,
                            key=f"hopper-{t.name}-a{n}-{uuid.uuid4().hex[:8]}", pure=False)
        pending[fut] = t

    try:
        where = "a local cluster" if cluster is not None else \
            f"the scheduler {getattr(client.scheduler, 'address', '?')}"
        dash = None
        if cluster is not None:
            if getattr(cluster, "_hopper_dashboard", False):
                dash = cluster.dashboard_link
        threads = (f"{slots} worker thread{'s' * (slots != 1)}" if slots else
                   f"an unknown number of worker threads ({why_no_slots}; no ETA until they "
                   "can be counted)")
        board.say(f"[hopper] {study.name}: {len(todo)} of {len(tasks)} tasks to run on {where}"
                  f" with {threads}" + (f"; dashboard {dash}" if dash else ""))
        for t in todo:
            submit(t)
        counted = time.monotonic()
        while pending:
            if time.monotonic() - counted > SLOT_RECOUNT_S:   # workers join and leave
                counted = time.monotonic()
                board.set_slots(_count_slots(client)[0])
            done_now = [f for f in list(pending) if f.done()]
            for fut in done_now:
                t = pending.pop(fut)
                p = task_paths(sdir, t.name)
                moved = corrupt.get(t.name, "")
                if fut.status == "finished":
                    res = fut.result()
                    if not p["nc"].exists():
                        err: dict = {"error": "the task function returned but wrote no "
                                              f"output {p['nc'].name}", "traceback": "",
                                     "exception": ""}
                    else:
                        p["failed"].unlink(missing_ok=True)
                        records[t.name] = TaskRecord(t.name, t.coords, "done",
                                                     len(attempts[t.name]) + 1, res["wall_s"],
                                                     worker=res.get("worker", ""),
                                                     corrupt=moved)
                        board.finished(t.name, True, res["wall_s"])
                        board.say(f"[hopper] done {t.name} in {format_seconds(res['wall_s'])}")
                        continue
                else:
                    err = _failure(fut)
                err.update(attempt=len(attempts[t.name]) + 1, time=_now())
                attempts[t.name].append(err)
                board.attempt_failed(t.name)
                if len(attempts[t.name]) <= int(ex["retries"]):
                    board.say(f"[hopper] {t.name} attempt {err['attempt']} failed: "
                              f"{err['error']} — retrying")
                    submit(t)
                    continue
                board.finished(t.name, False, None)
                record = {"task": t.name, "state": "failed", "reason": err["error"],
                          "attempts": attempts[t.name], "coords": t.coords,
                          "params": t.params, "recorded": _now()}
                if moved:
                    record["corrupt_output_moved_to"] = moved
                _record_failure(p["failed"], record, board)
                records[t.name] = TaskRecord(t.name, t.coords, "failed", len(attempts[t.name]),
                                             reason=err["error"], corrupt=moved)
                board.say(f"[hopper] FAILED {t.name} after {len(attempts[t.name])} "
                          f"attempt(s): {err['error']}")
            board.render()
            if pending:
                time.sleep(poll)
        board.close()
    except KeyboardInterrupt:
        for fut in list(pending):
            fut.cancel()
        board.say("[hopper] interrupted; finished tasks and checkpoints are kept — run the "
                  "same command again to continue")
        raise Interrupted(study.name) from None
    finally:
        result.events = board.messages
        try:
            client.unsubscribe_topic(topic)
        except Exception:
            pass
        if own_client:
            try:
                client.close()
            finally:
                if cluster is not None:
                    cluster.close()
    result.records = [records[t.name] for t in tasks]
    return result
