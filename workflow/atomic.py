"""Atomic file writes: a temporary file beside the target, renamed onto it only when complete.

An interrupted write never leaves a file that looks done, and never touches an existing
result until the new one is whole.
"""
from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_path(path, mode: int = 0o644):
    """Yield a temporary path in ``path``'s folder; on success rename it onto ``path``.

    On any exception the temporary file is removed and the exception re-raised.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def create_exclusive(path, text: str) -> Path:
    """Create ``path`` holding ``text`` (UTF-8) only if it does not exist yet, atomically.

    The text goes to a temporary file first, which is then hard-linked to ``path``: the link
    fails with :class:`FileExistsError` when ``path`` exists, so of several processes racing
    for the same name exactly one wins, and no reader ever sees a half-written file.  Where
    the file system has no hard links, ``O_CREAT | O_EXCL`` is used (still exclusive; a
    reader may then briefly see the file before its text).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        try:
            os.link(tmp, path)
        except FileExistsError:
            raise
        except OSError:              # no hard links here (some network or FUSE file systems)
            fd2 = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            with os.fdopen(fd2, "w", encoding="utf-8") as fh:
                fh.write(text)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path
