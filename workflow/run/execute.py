"""Run the tasks of a study on dask.distributed: skip what is done, retry and record failures,
show progress fed from the workers, end with a summary.

>>> from workflow.study.study import load_study
>>> result = run_study(load_study("studies/tiny.toml"), "outputs")
>>> print(result.summary()); result.exit_code

Layout under ``<output>/<study>/``: see :mod:`workflow.run.layout` (``study.toml``,
``hopper.lock``, and per task in ``tasks/`` ``<task>.nc`` written by the task function,
atomically, ``<task>.ckpt`` its checkpoint while it runs, ``<task>.failed.json`` why it
failed, written here, and ``<task>.nc.corrupt-<UTC time>``, a task file that failed the check
of :mod:`workflow.run.taskfile`, moved aside; the task reran).  The cost plan (``hopper plan``) is
:mod:`workflow.run.plan`, the progress display :mod:`workflow.run.progress`.

The task function is :func:`workflow.run.task.run_task` (imported plainly below), or a callable
passed as ``task_fn``; the tests swap in fakes through the hook of
:func:`resolve_task_function`.  It is called on a worker as
``task_fn(params, task_dir, name, progress=cb, checkpoint_interval=s, threads=n)`` (plus
``coords={dim: value}`` when it accepts that keyword, and in a study with ``[grid.zip]``
``tied={name: (dim, value)}`` when it accepts that one too).  ``cb(dict)`` forwards the dict to the
client as a dask worker event on a topic private to this run; the client's handler feeds the
progress display (and an optional ``on_event`` hook).
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import errno
import importlib
import inspect
import json
import logging
import os
import sys
import time
import traceback
import uuid
from pathlib import Path
from typing import Any, Callable, TextIO

from sim.atomic import write_text_atomic
from .idle import IdleCores
from .layout import study_dir, study_hint, task_paths
from .lock import study_lock
from .outdir import OutputError, prepare_study_dir, remove_stale_temporaries
from .progress import ProgressBoard
from ..study.study import RunError, Study, Task, write_resolved
# The real task function, imported at module level: it brings numba, xarray and sim, which
# `hopper --help` and the other verbs load anyway (workflow.study.schema imports sim.hopper,
# workflow.data.accessor xarray), so this costs the CLI a few milliseconds; the dask scheduler
# process never imports this module.
from .task import run_task
from .taskfile import CheckedFiles, move_aside
from .texttable import format_table
from .timefmt import format_seconds

__all__ = ["RunResult", "TaskRecord", "Interrupted", "run_study", "resolve_task_function",
           "open_client", "TASK_FUNCTION_ENV"]

CONNECT_TIMEOUT = "20s"       # how long to try reaching an existing scheduler
SLOT_RECOUNT_S = 5.0          # how often a run recounts the worker threads (for the ETA)
#: a run on its own local cluster stops, with a diagnosis, once the cluster has had no worker
#: for this long (s): its worker processes died and were not replaced (seen: every worker
#: crashing in native code), and waiting longer would wait forever
WORKERLESS_LIMIT_S = 120.0
#: test hook: the environment variable naming a ``module:function`` to run instead of
#: :func:`workflow.run.task.run_task` (the CLI tests run fake tasks through it, in-process and in
#: subprocesses); unset in production
TASK_FUNCTION_ENV = "HOPPER_TASK_FUNCTION"
log = logging.getLogger("hopperflow")


class Interrupted(Exception):
    """``hopper run`` was interrupted; checkpoints are kept and a rerun continues."""


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


# ------------------------------------------------------------------------------ task function
def resolve_task_function(task_fn: Callable | str | None = None) -> Callable:
    """The task function to run.

    Parameters
    ----------
    task_fn : callable, str or None
        A callable is returned as it is.  Otherwise -- the test hook -- a ``"module:function"``
        string, else the one named by the environment variable ``$HOPPER_TASK_FUNCTION``
        (:data:`TASK_FUNCTION_ENV`), is imported by name; with neither, the real
        :func:`workflow.run.task.run_task`.

    Raises
    ------
    RunError
        The named function cannot be imported.
    """
    if callable(task_fn):
        return task_fn
    spec = task_fn or os.environ.get(TASK_FUNCTION_ENV)
    if not spec:
        return run_task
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
                  checkpoint_interval: float, threads: int, coords: dict | None,
                  tied: dict | None = None) -> dict:
    """Runs on a dask worker: call the task function with a progress callback that forwards
    every message to the client as a worker event."""
    try:
        from distributed import get_worker
        worker = get_worker()
        address = worker.address
    except (ImportError, ValueError):   # not on a worker (direct call): progress goes nowhere
        worker, address = None, "local"
    t0 = time.time()
    total = (float(params.get("protocol.settle_time", 0.0))
             + float(params.get("protocol.duration", 0.0)))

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
    if tied:
        kwargs["tied"] = tied
    path = task_fn(params, Path(task_dir), name, **kwargs)
    wall = time.time() - t0
    progress({"phase": "finished", "sim_time": total, "total_time": total, "wall_s": wall})
    return {"path": str(path) if path is not None else None, "wall_s": wall, "worker": address}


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
        text = head + "\n" + format_table(["task", "state", "attempts", "wall", "reason"], rows)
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
#: dask settings of the local cluster that ``hopper run`` starts itself. Its tasks are hours
#: of CPU-bound engine calls, so the cluster's own bookkeeping should take as little CPU as it
#: can: with dask's defaults an idle 2-worker LocalCluster took 4.7 % of a core in the client
#: process (scheduler, nannies: a 20 ms tick, a 0.5 s system monitor, a 0.1 s memory monitor)
#: and 3.5 % in each worker (the statistical profiler sampling the task's thread every
#: 10 ms), about 12 % of a core in all; with these, 0.9 % and 0.4 % each, 1.7 % in all
#: (measured with psutil over 60 s). The price: no "Profile" page on the dashboard, and its
#: resource plots update every 5 s. A cluster of your own (``--scheduler``) keeps its config:
#: the same keys in a dask YAML file or as ``DASK_DISTRIBUTED__...`` variables do the same.
LOCAL_CLUSTER_CONFIG = {
    # no heartbeat deadline: a local worker that dies is seen at once (its process ends),
    # while one that is merely frozen (a laptop asleep, a stopped process) for more than
    # dask's default 5 minutes would otherwise be dropped and its task restarted from its
    # last checkpoint, losing the work since
    "distributed.scheduler.worker-ttl": None,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}


def open_client(scheduler: str = "", workers: int = 2, *, source: str = "--scheduler"):
    """A dask Client: to ``scheduler`` (address or scheduler-file path) if given, else to a new
    LocalCluster of ``workers`` processes x 1 thread with :data:`LOCAL_CLUSTER_CONFIG`.
    Returns ``(client, cluster_or_None)``."""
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
    import dask

    with dask.config.set(LOCAL_CLUSTER_CONFIG):       # read when the cluster starts
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.CRITICAL)
        client = Client(cluster)
    cluster._hopper_dashboard = has_dashboard
    return client, cluster


def dashboard_address(client, cluster) -> str | None:
    """The address of dask's dashboard for the run's first line, or None where there is
    none: a local cluster's when bokeh (the optional extra ``dashboard``) is installed; an
    external scheduler's when it serves one (its ``services`` list ``"dashboard"``)."""
    if cluster is not None:
        return cluster.dashboard_link if getattr(cluster, "_hopper_dashboard", False) else None
    try:
        services = client.scheduler_info().get("services", {})
    except Exception:                 # noqa: BLE001 (no address is no reason to stop the run)
        return None
    return client.dashboard_link if "dashboard" in services else None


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


def _workerless(seconds: float, left: int) -> str:
    """Why a run on its own local cluster stopped: the cluster lost every worker."""
    return (f"has had no worker for {seconds:.0f} s with {left} task{'s' * (left != 1)} "
            "left: its worker processes died and were not replaced (a crash in native code, "
            "such as a segmentation fault, or the machine out of memory: see the system log, "
            "e.g. dmesg). Finished tasks and checkpoints are kept: run the same command "
            "again to continue")


def _note(stream: TextIO | None, text: str) -> None:
    """A warning before the progress display exists: to ``stream``, else to the log."""
    if stream is None:
        log.warning(text)
    else:
        stream.write(text + "\n")
        stream.flush()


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
    :class:`workflow.run.outdir.OutputError`) and, with ``lock`` (the default), the study lock
    is taken for the run (:mod:`workflow.run.lock`; :class:`workflow.run.lock.LockError` when
    another run holds it; ``command`` is recorded in it, default ``sys.argv``); with the lock
    held, the temporary files of interrupted writes whose writer is gone are removed
    (:func:`workflow.run.outdir.remove_stale_temporaries`).  Pass
    ``lock=False`` when the caller holds the lock already.  A task file that fails
    :func:`check_task_file` is moved aside and its task rerun.
    """
    sdir = prepare_study_dir(study_dir(study, output))
    kwargs = dict(workers=workers, scheduler=scheduler, force=force, task_fn=task_fn,
                  client=client, on_event=on_event, stream=stream,
                  display_interval=display_interval, poll=poll)
    if not lock:
        return _run_tasks(study, sdir, **kwargs)
    with study_lock(sdir, command, study_hint=study_hint(study, output),
                    warn=lambda text: _note(stream, text)):
        stale = remove_stale_temporaries(sdir)
        if stale:
            _note(stream, f"removed {len(stale)} temporary file(s) of interrupted writes "
                          f"whose writer is gone (e.g. {stale[0].relative_to(sdir)})")
        return _run_tasks(study, sdir, **kwargs)


def _select(study: Study, sdir: Path, force: bool, stream: TextIO | None,
            checked: CheckedFiles
            ) -> tuple[dict[str, TaskRecord], list[Task], dict[str, str]]:
    """Skipped records, the tasks to run, and ``{task: where its corrupt output went}``; the
    task files found done are checked through ``checked`` (saved by the caller)."""
    records: dict[str, TaskRecord] = {}
    todo: list[Task] = []
    corrupt: dict[str, str] = {}
    for t in study.tasks():
        p = task_paths(sdir, t.name)
        if p["nc"].exists() and not force:
            problem = checked.check(p["nc"], t)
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


def _record_failure(path: Path, record: dict, board: ProgressBoard) -> None:
    """Write ``<task>.failed.json``; on a full disk (or any write error) say so and go on —
    the run's summary still lists the failure."""
    try:
        write_text_atomic(path, json.dumps(record, indent=2, default=str) + "\n")
    except OSError as e:
        board.say(f"[hopper] warning: the failure record {path} could not be written "
                  f"({type(e).__name__}: {e})")


def _settle_attempt(fut, t: Task, sdir: Path, attempts: list[dict], retries: int, moved: str,
                    board: ProgressBoard) -> TaskRecord | None:
    """Account for one finished attempt (the dask future ``fut``) of task ``t``: retry it or
    record how the task ended.

    An attempt succeeded when its future finished and the task file exists: the stale failure
    record is removed and a ``done`` record returned.  Otherwise the attempt's failure (why,
    and the traceback) is appended to ``attempts``; while at most ``retries`` attempts have
    failed the function returns ``None`` and the caller submits the task again, else it writes
    ``<task>.failed.json`` (:func:`_record_failure`) and returns a ``failed`` record.
    ``moved`` is where the task's corrupt output was moved before it ran ("" if not); every
    outcome is told to the progress ``board``.
    """
    p = task_paths(sdir, t.name)
    if fut.status == "finished":
        res = fut.result()
        if p["nc"].exists():
            p["failed"].unlink(missing_ok=True)
            board.finished(t.name, True, res["wall_s"])
            board.say(f"[hopper] done {t.name} in {format_seconds(res['wall_s'])}")
            return TaskRecord(t.name, t.coords, "done", len(attempts) + 1, res["wall_s"],
                              worker=res.get("worker", ""), corrupt=moved)
        err: dict = {"error": f"the task function returned but wrote no output {p['nc'].name}",
                     "traceback": "", "exception": ""}
    else:
        err = _failure(fut)
    err.update(attempt=len(attempts) + 1, time=_now())
    attempts.append(err)
    board.attempt_failed(t.name)
    if len(attempts) <= retries:
        board.say(f"[hopper] {t.name} attempt {err['attempt']} failed: {err['error']} — "
                  "retrying")
        return None
    board.finished(t.name, False, None)
    record = {"task": t.name, "state": "failed", "reason": err["error"], "attempts": attempts,
              "coords": t.coords, "params": t.params, "recorded": _now()}
    if moved:
        record["corrupt_output_moved_to"] = moved
    _record_failure(p["failed"], record, board)
    board.say(f"[hopper] FAILED {t.name} after {len(attempts)} attempt(s): {err['error']}")
    return TaskRecord(t.name, t.coords, "failed", len(attempts), reason=err["error"],
                      corrupt=moved)


def _run_tasks(study: Study, sdir: Path, *, workers, scheduler, force, task_fn, client,
               on_event, stream, display_interval, poll) -> RunResult:
    ex = study.execution
    tdir = (sdir / "tasks").resolve()
    write_resolved(study, sdir / "study.toml")

    tasks = study.tasks()
    checked = CheckedFiles(tdir)          # the checks that passed: one record for the run
    records, todo, corrupt = _select(study, sdir, force, stream, checked)
    checked.save()

    result = RunResult(study, sdir, [])
    if not todo:
        result.records = [records[t.name] for t in tasks]
        if stream is not None:
            stream.write(f"[hopper] all {len(tasks)} tasks of {study.name} are done; nothing to "
                         "run (--force reruns them)\n")
        return result

    fn = resolve_task_function(task_fn)
    pass_coords = _accepts(fn, "coords")
    pass_tied = _accepts(fn, "tied")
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
    # idle cores at the end go to the running tasks (a local cluster: all on this machine)
    share = IdleCores(tdir, slots if cluster is not None and ex["fill_idle_cores"] else 0,
                       int(ex["threads_per_task"]), [t.name for t in todo])

    def submit(t: Task) -> None:
        n = len(attempts[t.name]) + 1
        fut = client.submit(_execute_task, fn, t.params, str(tdir), t.name, topic,
                            float(ex["checkpoint_interval"]), int(ex["threads_per_task"]),
                            dict(t.coords) if pass_coords else None,
                            dict(t.tied) if pass_tied and pass_coords else None,
                            key=f"hopper-{t.name}-a{n}-{uuid.uuid4().hex[:8]}", pure=False)
        pending[fut] = t

    try:
        where = "a local cluster" if cluster is not None else \
            f"the scheduler {getattr(client.scheduler, 'address', '?')}"
        dash = dashboard_address(client, cluster)
        threads = (f"{slots} worker thread{'s' * (slots != 1)}" if slots else
                   f"an unknown number of worker threads ({why_no_slots}; no ETA until they "
                   "can be counted)")
        board.say(f"[hopper] {study.name}: {len(todo)} of {len(tasks)} tasks to run on {where}"
                  f" with {threads}" + (f"; dashboard {dash}" if dash else ""))
        for t in todo:
            submit(t)
        counted = time.monotonic()
        workerless_since = None
        while pending:
            if time.monotonic() - counted > SLOT_RECOUNT_S:   # workers join and leave
                counted = time.monotonic()
                now_slots = _count_slots(client)[0]
                board.set_slots(now_slots)
                workerless_since = (None if now_slots else
                                    counted if workerless_since is None else workerless_since)
                if cluster is not None and workerless_since is not None and \
                        counted - workerless_since > WORKERLESS_LIMIT_S:
                    raise RunError("the local dask cluster", None, _workerless(
                        counted - workerless_since, len(pending)))
            done_now = [f for f in list(pending) if f.done()]
            for fut in done_now:
                t = pending.pop(fut)
                rec = _settle_attempt(fut, t, sdir, attempts[t.name], int(ex["retries"]),
                                      corrupt.get(t.name, ""), board)
                if rec is None:
                    submit(t)
                else:
                    records[t.name] = rec
                    if rec.state == "done":      # checked while the workers work, once
                        checked.check(task_paths(sdir, t.name)["nc"], t)
            share.update([t.name for t in pending.values()], board)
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
        share.clear()
        checked.save()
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
