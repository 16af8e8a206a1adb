"""Is the output path usable?  Checked before any task starts.

:func:`prepare_study_dir` creates ``<output>/<study>/tasks/`` and proves that hopper can write
there by creating and removing a small file in the study folder and in ``tasks/``: the
permission bits alone do not tell (``root`` ignores them; ACLs, read-only mounts, full disks
and network file systems have their own rules), a real write does.  A path that cannot serve
raises :class:`OutputError` — ``hopper: error: <path>: <what was expected>``, exit status 2.

Only this machine is checked: on a cluster the workers write ``tasks/`` too, through their own
view of the shared file system.
"""
from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

from sim.atomic import host_name, temporary_writer

from ..study.study import HopperError
from .lock import pid_alive

__all__ = ["OutputError", "prepare_study_dir", "probe_writable", "remove_stale_temporaries"]


class OutputError(HopperError):
    """The output path cannot hold the study's outputs."""


_WHY = {
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EROFS: "read-only file system",
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
    errno.ENOTDIR: "a part of the path is a file, not a folder",
}


def _error(path: Path, e: OSError, doing: str) -> OutputError:
    why = _WHY.get(e.errno, f"{type(e).__name__}: {e.strerror or e}")
    return OutputError(str(path), None, f"{doing}: {why}; expected a folder that hopper can "
                       "write to (use --output DIR to write elsewhere)")


def _first_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def probe_writable(folder: Path) -> None:
    """Create and remove a small file in ``folder``; :class:`OutputError` if that fails."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".hopper-write-test.", suffix=".tmp")
    except OSError as e:
        raise _error(folder, e, "cannot create a file here") from None
    try:
        os.write(fd, b"ok\n")
    except OSError as e:
        raise _error(folder, e, "cannot write a file here") from None
    finally:
        os.close(fd)
        os.unlink(tmp)


def prepare_study_dir(sdir: str | os.PathLike) -> Path:
    """Create ``sdir`` and ``sdir/tasks`` if needed and check that both are writable folders.

    Returns ``sdir``.  Raises :class:`OutputError` for a file where a folder should be, a
    folder without write permission, a read-only file system or a full disk.
    """
    sdir = Path(sdir)
    tdir = sdir / "tasks"
    for p in (sdir.parent, sdir, tdir):
        if p.exists() and not p.is_dir():
            raise OutputError(str(p), None, "is a file; expected a folder for the study's "
                              "outputs (use --output DIR to write elsewhere)")
    base = _first_existing(tdir)
    if not base.is_dir():
        raise OutputError(str(base), None, "is a file; expected a folder for the study's "
                          "outputs (use --output DIR to write elsewhere)")
    try:
        tdir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise _error(base, e, f"cannot create {tdir}") from None
    probe_writable(sdir)
    probe_writable(tdir)
    return sdir


def remove_stale_temporaries(sdir: str | os.PathLike) -> list[Path]:
    """Remove the temporary files that interrupted atomic writes left in the study folder
    ``sdir`` and its subfolders (``.<name>.<pid>@<host>-<random>.tmp``,
    :func:`sim.atomic.temporary_writer`) whose writer is gone: written on this machine by a
    process that no longer runs. Files of a writer on another machine (a cluster's worker) or
    of a live process are left alone. Call it with the study lock held, before any task
    starts. Returns the files removed."""
    here = host_name()
    removed = []
    for tmp in sorted(Path(sdir).rglob(".*.tmp")):
        writer = temporary_writer(tmp)
        if writer is None or not tmp.is_file():
            continue
        host, pid = writer
        if (host is None or host == here) and not pid_alive(pid):
            try:
                tmp.unlink()
            except FileNotFoundError:
                continue
            removed.append(tmp)
    return removed
