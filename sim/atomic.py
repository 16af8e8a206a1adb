"""Atomic file writes: the one writer of every file hopperflow writes (checkpoints here; task
files, the cube, tables, figures, records and the study lock in :mod:`workflow`, which may
import ``sim`` while ``sim`` never imports ``workflow``).

One rule for all of them: the content goes to a new temporary file beside the target; when it
is complete, the file is fsynced, renamed onto the target (``os.replace``), and the folder is
fsynced where the platform allows. A reader, or a run resumed after a crash of the machine,
finds the previous file or the complete new one, never a part; a failed write (a full disk,
an interrupt) removes the temporary file, leaves the target as it was and propagates.

The temporary file is ``.<name>.<pid>@<host>-<random>.tmp`` in the target's folder (created if
missing; earlier versions wrote ``.<name>.<pid>-<random>.tmp``), made with the permissions
``open(path, "w")`` would give (``0o666`` less the umask). A writer killed before its
``os.replace`` leaves that file behind; :func:`temporary_writer` reads its host and pid back
so that the next run can remove the files whose writer is gone.
"""
from __future__ import annotations

import os
import re
import socket
import uuid
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO, Iterator

__all__ = ["atomic_path", "atomic_write", "write_text_atomic", "create_exclusive",
           "temporary_writer", "host_name"]

#: a temporary file's name: ``.<name>.<pid>@<host>-<8 hex>.tmp`` (earlier: no ``@<host>``)
_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)(?:@(?P<host>[A-Za-z0-9_-]+))?"
                        r"-[0-9a-f]{8}\.tmp$")


def host_name() -> str:
    """This machine's name, made safe for a file name (letters, digits, ``_`` and ``-``)."""
    return re.sub(r"[^A-Za-z0-9_-]", "_", socket.gethostname()) or "host"


def temporary_writer(path: str | os.PathLike) -> tuple[str | None, int] | None:
    """``(host, pid)`` of the writer of a temporary file of this module, from its name (host
    None for the earlier names without one); None for any other file."""
    m = _TEMPORARY.match(Path(path).name)
    if m is None:
        return None
    return m.group("host"), int(m.group("pid"))


def _temporary(path: Path) -> Path:
    """Create a new empty temporary file beside ``path`` (and the folder); its path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}@{host_name()}-{uuid.uuid4().hex[:8]}.tmp")
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    return tmp


def _fsync_file(path: Path) -> None:
    """Flush ``path``'s content to the disk (errors propagate: the write is not durable)."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_folder(folder: Path) -> None:
    """Flush the folder's entries (the rename) to the disk where the platform allows it."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:                  # no folder handles here (not POSIX)
        return
    try:
        os.fsync(fd)
    except OSError:                  # some file systems refuse to fsync a folder
        pass
    finally:
        os.close(fd)


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield the path of a new empty temporary file beside ``path``, for writers that take a
    file name (``Dataset.to_netcdf``, ``Figure.savefig``); when the block ends normally, fsync
    it, rename it onto ``path`` and fsync the folder.

    Parameters
    ----------
    path : path-like
        The file to write; its folder is created if missing.
    """
    path = Path(path)
    tmp = _temporary(path)
    try:
        yield tmp
        _fsync_file(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    _fsync_folder(path.parent)


@contextmanager
def atomic_write(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """Yield a binary file open on a new temporary file beside ``path``; when the block ends
    normally, close it and rename it onto ``path`` as :func:`atomic_path` does.

    Parameters
    ----------
    path : path-like
        The file to write; its folder is created if missing.
    """
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            yield fh


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``path``."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def create_exclusive(path: str | os.PathLike, text: str) -> Path:
    """Create ``path`` holding ``text`` (UTF-8) only if it does not exist yet, atomically.

    The text goes to a temporary file first (fsynced), which is then hard-linked to ``path``:
    the link fails with :class:`FileExistsError` when ``path`` exists, so of several processes
    racing for the same name exactly one wins, and no reader ever sees a half-written file.
    Where the file system has no hard links, ``O_CREAT | O_EXCL`` is used (still exclusive; a
    reader may then briefly see the file before its text). The folder is fsynced after.
    """
    path = Path(path)
    tmp = _temporary(path)
    try:
        tmp.write_text(text, encoding="utf-8")
        _fsync_file(tmp)
        try:
            os.link(tmp, path)
        except FileExistsError:
            raise
        except OSError:              # no hard links here (some network or FUSE file systems)
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
    finally:
        tmp.unlink(missing_ok=True)
    _fsync_folder(path.parent)
    return path
