"""Numba kernels of the DEM engine: arrays and scalars in, no Python objects, cache=True.

Numba's on-disk cache is keyed on each function's own source file, so a kernel whose callee
(in another file) changed would be loaded stale. On import, this package compares a digest of
all kernel sources with the one recorded beside the cache and, when they differ, removes the
package's cached kernels so that they are compiled afresh: in ``__pycache__`` beside the
sources and, when ``NUMBA_CACHE_DIR`` is set, in the folder Numba keeps for this package there.

Importing the package also puts Numba's cache saves under a file lock
(:mod:`sim.cache_lock`), so that processes compiling at once from a cold cache (a
study's dask workers) cannot leave an index that pairs a signature with another one's code.

And it starts Numba's threading layer (:func:`launch_numba_threads`) before any kernel runs: a
serial kernel that calls a parallel one (``prepare_rebuild`` and its permutation, the force
and solve dispatchers) can be loaded from the cache with references to the threading layer's
entry points, which Numba fills in only when it launches its threads; a process that ran such
a kernel first called a null pointer and died (numba/numba issues 8578 and 4807; seen as
every dask worker of a fresh clone segfaulting in its first rebuild).
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path


def cache_dirs(here: Path) -> list[Path]:
    """The folders where Numba may keep the cache of the kernels in ``here``: ``__pycache__``
    beside them, and with ``NUMBA_CACHE_DIR`` set the subfolder Numba names for ``here``
    (its own rule, :class:`numba.core.caching.UserProvidedCacheLocator`)."""
    dirs = [here / "__pycache__"]
    from numba.core import config
    from numba.core.caching import UserProvidedCacheLocator
    if config.CACHE_DIR:
        sub = UserProvidedCacheLocator.get_suitable_cache_subpath(str(here / "kernel.py"))
        dirs.append(Path(config.CACHE_DIR) / sub)
    return dirs


def invalidate_stale_cache(here: Path, cache: Path | None = None) -> bool:
    """Remove the Numba cache files in ``cache`` (default ``here/__pycache__``) when the
    sources ``here/*.py`` differ from the digest recorded there; returns True when it removed
    them."""
    digest = hashlib.sha256()
    for src in sorted(here.glob("*.py")):
        digest.update(src.name.encode())
        digest.update(src.read_bytes())
    key = digest.hexdigest()
    cache = here / "__pycache__" if cache is None else cache
    stamp = cache / "kernels-source.sha256"
    try:
        if stamp.read_text() == key:
            return False
    except OSError:
        pass
    try:
        cache.mkdir(parents=True, exist_ok=True)
        for f in list(cache.glob("*.nbi")) + list(cache.glob("*.nbc")):
            try:
                f.unlink()
            except FileNotFoundError:      # another process cleaned it first
                pass
        tmp = cache / f".kernels-source.{os.getpid()}.tmp"
        tmp.write_text(key)
        tmp.replace(stamp)
    except OSError:                        # a read-only installation: nothing to clean here
        return False
    return True


def launch_numba_threads() -> int:
    """Start Numba's threading layer now (idempotent); returns its thread count."""
    import numba
    return numba.get_num_threads()          # launches the threads on its first call


from ..cache_lock import install as _install_cache_lock   # noqa: E402

_install_cache_lock()
launch_numba_threads()
for _cache in cache_dirs(Path(__file__).resolve().parent):
    invalidate_stale_cache(Path(__file__).resolve().parent, _cache)
