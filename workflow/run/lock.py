"""One runner per study: the lock file ``<output>/<study>/hopper.lock``.

``hopper run`` holds it for its whole run.  The file is JSON — ``host``, ``pid``, ``started``
(UTC), ``command``, plus ``pid_start`` and ``boot_id`` (to tell a reused pid or a rebooted
machine from the original process) and a random ``token`` (so that a run removes only its
own lock) — and it is created atomically and exclusively (:func:`sim.atomic.create_exclusive`):
of two runs starting together exactly one gets it.

A second run of the same study refuses at once (:class:`LockError`, exit status 2).  A lock
whose process is gone *on this host* is stale and is taken over with a warning.  A lock from
another host cannot be checked from here: ``hopper run --unlock`` (:func:`unlock`) removes it.

>>> with study_lock(sdir, command="hopper run studies/tiny.toml"):
...     ...   # run the tasks
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import json
import logging
import os
import shlex
import socket
import sys
import uuid
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

from sim.atomic import create_exclusive
from ..study.study import HopperError
from .timefmt import format_seconds

__all__ = ["LOCK_NAME", "LockError", "LockInfo", "lock_path", "read_lock", "acquire",
           "release", "study_lock", "unlock", "describe"]

LOCK_NAME = "hopper.lock"
log = logging.getLogger("hopperflow")


class LockError(HopperError):
    """The study is locked by another run (or the lock cannot be taken or removed)."""


def lock_path(sdir: str | os.PathLike) -> Path:
    return Path(sdir) / LOCK_NAME


# ------------------------------------------------------------------------------ this process
def _boot_id() -> str:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        return ""


def _pid_start(pid: int) -> str:
    """The start time of process ``pid`` in clock ticks since boot (Linux), else ``""``."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return ""
    return stat.rsplit(")", 1)[-1].split()[19]      # field 22 of proc(5), after "(comm)"


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` runs on this machine."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:          # exists, owned by someone else
        return True
    except OSError:
        return False
    return True


# ------------------------------------------------------------------------------ the lock file
@dataclasses.dataclass
class LockInfo:
    path: Path
    host: str = "?"
    pid: int = -1
    started: str = "?"
    command: str = "?"
    pid_start: str = ""
    boot_id: str = ""
    token: str = ""
    error: str = ""                  # why the file could not be read ("" when it could)

    @property
    def here(self) -> bool:
        """Written on this host."""
        return self.host == socket.gethostname()

    def alive(self) -> bool | None:
        """Is the holder still running?  ``None`` when that cannot be told from here (another
        host, an unreadable lock file)."""
        if self.error or not self.here:
            return None
        if self.boot_id and _boot_id() and self.boot_id != _boot_id():
            return False             # the machine rebooted since
        if self.pid <= 0 or not pid_alive(self.pid):
            return False
        if self.pid_start and _pid_start(self.pid) and _pid_start(self.pid) != self.pid_start:
            return False             # the pid now belongs to another process
        return True

    def holder(self) -> str:
        if self.error:
            return f"unknown (the lock file cannot be read: {self.error})"
        since = self.started
        try:
            age = _dt.datetime.now(_dt.timezone.utc) - _dt.datetime.fromisoformat(self.started)
            since += f", {format_seconds(age.total_seconds())} ago"
        except (TypeError, ValueError):
            pass
        return f"pid {self.pid} on host {self.host} (started {since}; command: {self.command})"


def read_lock(sdir: str | os.PathLike) -> LockInfo | None:
    """The lock of the study folder ``sdir``, or ``None`` when there is none."""
    path = lock_path(sdir)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except OSError as e:
        return LockInfo(path, error=f"{type(e).__name__}: {e}")
    try:
        d = json.loads(text)
        fields = {f.name for f in dataclasses.fields(LockInfo)} - {"path", "error"}
        info = LockInfo(path, **{k: v for k, v in d.items() if k in fields})
        info.pid = int(info.pid)
        return info
    except (ValueError, TypeError, AttributeError) as e:
        return LockInfo(path, error=f"not a hopper lock file ({type(e).__name__}: {e})")


def describe(info: LockInfo | None, study_hint: str = "STUDY") -> str:
    """One line for ``hopper plan``: who holds the lock, or ``""`` when there is none."""
    if info is None:
        return ""
    alive = info.alive()
    if alive is False:
        return (f"stale lock {info.path}: {info.holder()} — that process is gone; the next "
                "`hopper run` takes it over")
    if alive is None and not info.error:
        return (f"locked by {info.holder()} — another host: if that run crashed, remove the "
                f"lock with `hopper run {study_hint} --unlock`")
    if info.error:
        return (f"locked: {info.path} cannot be read ({info.error}); if no run of this study "
                f"is going, remove it with `hopper run {study_hint} --unlock`")
    return f"locked by {info.holder()} — running now"


def _refusal(info: LockInfo, study_hint: str) -> LockError:
    unlock = f"`hopper run {study_hint} --unlock`"
    if info.error:
        how = (f"if no other `hopper run` of this study is going, remove it with {unlock} "
               "and run again")
    elif info.here:
        how = (f"that run is still going: wait for it to finish, or stop it (Ctrl-C in its "
               f"terminal, or `kill {info.pid}`) and run again — finished tasks and "
               "checkpoints are kept")
    else:
        how = (f"it was taken on another host, where hopper cannot tell whether it still runs: "
               f"if that run is going, wait for it; if it crashed, remove the lock with "
               f"{unlock} and run again")
    return LockError(str(info.path), None, f"the study is locked by another `hopper run`: "
                     f"{info.holder()}; {how}")


# ------------------------------------------------------------------------------ take, give back
def acquire(sdir: str | os.PathLike, command: str | None = None, *, study_hint: str = "STUDY",
            warn: Callable[[str], None] | None = None) -> LockInfo:
    """Take the lock of ``sdir`` or raise :class:`LockError` naming its holder.

    A stale lock (its process gone on this host) is taken over; ``warn(text)`` (default: the
    log) is told so.  ``study_hint`` is how the refusal names the study in its advice.
    """
    path = lock_path(sdir)
    me = LockInfo(path, host=socket.gethostname(), pid=os.getpid(),
                  started=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
                  command=command if command is not None else shlex.join(sys.argv),
                  pid_start=_pid_start(os.getpid()), boot_id=_boot_id(),
                  token=uuid.uuid4().hex)
    body = {k: v for k, v in dataclasses.asdict(me).items() if k not in ("path", "error")}
    text = json.dumps(body, indent=2) + "\n"
    for _ in range(3):
        try:
            create_exclusive(path, text)
            return me
        except FileExistsError:
            pass
        except OSError as e:
            raise LockError(str(path), None, f"cannot create the lock file "
                            f"({type(e).__name__}: {e}); expected a writable study folder"
                            ) from None
        held = read_lock(sdir)
        if held is None:             # released meanwhile: try again
            continue
        if held.alive() is not False:
            raise _refusal(held, study_hint)
        if _take_over(held):
            (warn or log.warning)(f"[hopper] warning: took over the stale lock {path}: "
                                  f"{held.holder()} — that process is gone")
            continue
    held = read_lock(sdir)
    raise _refusal(held or me, study_hint)


def _take_over(stale: LockInfo) -> bool:
    """Move the stale lock out of the way, unless another run replaced it meanwhile."""
    aside = stale.path.with_name(f".{stale.path.name}.stale-{uuid.uuid4().hex[:8]}")
    try:
        os.rename(stale.path, aside)
    except FileNotFoundError:
        return True                  # someone else removed it: just try to create ours
    moved = _read_token(aside)
    if moved != stale.token:
        try:                         # it was a fresh lock of another run: put it back
            os.link(aside, stale.path)
        except OSError:
            pass
        aside.unlink(missing_ok=True)
        return False
    aside.unlink(missing_ok=True)
    return True


def _read_token(path: Path) -> str | None:
    try:
        return str(json.loads(path.read_text(encoding="utf-8")).get("token", ""))
    except (OSError, ValueError, AttributeError):
        return None


def release(info: LockInfo) -> bool:
    """Remove the lock if it is still ``info``'s own; ``False`` if it was not."""
    held = read_lock(info.path.parent)
    if held is None or held.token != info.token:
        log.warning("[hopper] warning: the lock %s is no longer this run's; left alone",
                    info.path)
        return False
    info.path.unlink(missing_ok=True)
    return True


@contextmanager
def study_lock(sdir: str | os.PathLike, command: str | None = None, *,
               study_hint: str = "STUDY", warn: Callable[[str], None] | None = None
               ) -> Iterator[LockInfo]:
    """Hold the study lock for the ``with`` block (released on any exit, Ctrl-C included)."""
    info = acquire(sdir, command, study_hint=study_hint, warn=warn)
    try:
        yield info
    finally:
        release(info)


def unlock(sdir: str | os.PathLike) -> LockInfo | None:
    """Remove the lock of ``sdir`` (``hopper run --unlock``); the removed lock, or ``None``.

    Refuses (:class:`LockError`) when its holder is provably still running on this host.
    """
    info = read_lock(sdir)
    if info is None:
        return None
    if info.alive():
        raise LockError(str(info.path), None, f"not removed: {info.holder()} is still "
                        f"running on this host; stop it first (`kill {info.pid}`), or let it "
                        "finish")
    try:
        info.path.unlink()
    except FileNotFoundError:
        pass
    except OSError as e:
        raise LockError(str(info.path), None, f"cannot remove the lock ({type(e).__name__}: "
                        f"{e}); expected a writable study folder") from None
    return info
