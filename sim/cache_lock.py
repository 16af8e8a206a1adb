"""A file lock around Numba's cache index, so that processes compiling at once cannot pair
one signature's index entry with another signature's machine code.

Numba (0.68 and before) saves a cached overload by reading the function's index file
(``<name>.nbi``, signature -> data file), choosing a free data file name, writing the index
back, then writing the data file (``<name>.<n>.nbc``): a read-modify-write with no lock.
Two processes that compile *different* signatures of one kernel at the same time can both
read the same index, both choose ``<name>.1.nbc``, and leave an index that maps one
signature to the other's code; every later process that loads that signature then runs the
wrong machine code and dies (numba/numba issues 4807 and 10128). A study's dask workers
compiling from a cold cache (a fresh clone, a changed kernel) are exactly such processes.

:func:`install` wraps :meth:`numba.core.caching.IndexDataCacheFile.save` so that it runs
under an exclusive ``fcntl.flock`` on ``<name>.nbi.lock`` beside the index: the second
process waits (milliseconds), then reads the first one's index and takes the next free
name. Loading needs no lock: each file is replaced atomically, and a name, once in an index
under the lock, is never given to another signature. Where ``fcntl`` is missing (Windows)
or the lock file cannot be opened (a read-only cache), saving goes on unlocked, as Numba's
own does.
"""
from __future__ import annotations

import contextlib
import functools
import os

try:
    import fcntl
except ImportError:                     # not POSIX: Numba's own unlocked save
    fcntl = None

#: Suffix of the lock file beside each index file.
LOCK_SUFFIX = ".lock"


@contextlib.contextmanager
def index_lock(index_path: str):
    """Hold an exclusive lock on ``index_path + LOCK_SUFFIX`` for the ``with`` block (a no-op
    where locking is unavailable)."""
    if fcntl is None:
        yield
        return
    try:
        fd = os.open(index_path + LOCK_SUFFIX, os.O_CREAT | os.O_RDWR, 0o644)
    except OSError:                     # read-only or missing cache folder: Numba decides
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)                    # closing the descriptor releases the lock


def locked(save):
    """``IndexDataCacheFile.save`` run under :func:`index_lock` of its own index."""
    @functools.wraps(save)
    def save_under_lock(self, key, data):
        with index_lock(self._index_path):
            return save(self, key, data)
    save_under_lock.hopperflow_locked = True
    return save_under_lock


def install() -> None:
    """Wrap Numba's cache save with the lock, once per process (idempotent)."""
    from numba.core import caching
    if not installed():
        caching.IndexDataCacheFile.save = locked(caching.IndexDataCacheFile.save)


def installed() -> bool:
    """Whether Numba's cache save runs under the lock in this process."""
    from numba.core import caching
    return bool(getattr(caching.IndexDataCacheFile.save, "hopperflow_locked", False))
