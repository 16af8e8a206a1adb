"""Atomic binary writes for the engine's own files (checkpoints).

``sim`` never imports ``workflow``, so this is the engine's small helper; the workflow's
path-based writers (NetCDF, text) are :mod:`workflow.atomic`.
"""
from __future__ import annotations

import os
import uuid
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO, Iterator

__all__ = ["atomic_write"]


@contextmanager
def atomic_write(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """Yield a binary file open on a new temporary file beside ``path``; when the block ends
    normally, flush it, fsync it and rename it onto ``path`` (``os.replace``).

    A reader (or a resumed run) sees the previous file or the complete new one, never a part:
    on any exception (a full disk, an interrupt) the temporary file is removed, ``path`` is
    left as it was and the exception propagates.  The temporary file is
    ``.<name>.<pid>-<random>.tmp`` in the same folder, created with the usual permissions
    (``0o666`` less the umask).

    Parameters
    ----------
    path : path-like
        The file to write; its folder must exist.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
