"""Numba's cache index under a file lock (sim.cache_lock): two processes saving different
signatures of one kernel at once must not leave an index that pairs one signature with the
other's code (numba/numba issues 4807, 10128; what killed a study's dask workers compiling
from a cold cache).

The race is forced deterministically with two threads on two ``IndexDataCacheFile``
objects of one cache folder (``flock`` on two descriptors conflicts within one process as
between processes). Numba's unlocked save, driven through the losing interleaving (A and B
read the empty index, A writes its index, B writes its index and its data, A writes its
data), ends with B's signature mapped to A's code; the locked save cannot interleave and
keeps both entries right.
"""
from __future__ import annotations

import threading

import pytest

from sim import cache_lock

pytest.importorskip("fcntl")

#: s: how long a thread waits for the other's step. Unlocked, each wait ends as soon as the
#: other thread gets there (a long bound keeps a loaded machine from reordering the steps);
#: locked, the other thread is blocked and every wait runs out, so it is kept short.
WAIT_UNLOCKED, WAIT_LOCKED = 30.0, 0.5


def _racing_pair(tmp_path, save, wait):
    """Two cache files of one folder whose steps are ordered for the losing interleaving
    (each wait times out where the other thread is blocked); returns the final index as
    ``{key: data}`` read back through a third, plain cache file."""
    from numba.core.caching import IndexDataCacheFile

    ev = {name: threading.Event() for name in ("a_loaded", "b_loaded", "a_index", "b_data")}

    class Hooked(IndexDataCacheFile):
        role = ""

        def _load_index(self):
            out = super()._load_index()
            if self.role == "a":
                ev["a_loaded"].set()
                ev["b_loaded"].wait(wait)
            else:
                ev["b_loaded"].set()
                ev["a_index"].wait(wait)
            return out

        def _save_index(self, overloads):
            super()._save_index(overloads)
            if self.role == "a":
                ev["a_index"].set()
                ev["b_data"].wait(wait)

        def _save_data(self, name, data):
            super()._save_data(name, data)
            if self.role == "b":
                ev["b_data"].set()

    files = {}
    for role in ("a", "b"):
        f = Hooked(str(tmp_path), "kernel-1.py", ("stamp", 1))
        f.role = role
        files[role] = f
    ta = threading.Thread(target=save, args=(files["a"], "sig_a", "code of sig_a"))
    tb = threading.Thread(target=save, args=(files["b"], "sig_b", "code of sig_b"))
    ta.start()
    assert ev["a_loaded"].wait(60)
    tb.start()
    ta.join(120)
    tb.join(120)
    plain = IndexDataCacheFile(str(tmp_path), "kernel-1.py", ("stamp", 1))
    return {key: plain.load(key) for key in ("sig_a", "sig_b")}


def test_numbas_unlocked_save_pairs_a_signature_with_anothers_code(tmp_path):
    """The failure the lock exists for, reproduced with Numba's own save (so that this file
    shows what the lock prevents, and fails if Numba's behaviour changes under it)."""
    from numba.core.caching import IndexDataCacheFile

    original = getattr(IndexDataCacheFile.save, "__wrapped__", IndexDataCacheFile.save)
    loaded = _racing_pair(tmp_path, original, WAIT_UNLOCKED)
    assert loaded["sig_b"] == "code of sig_a"          # the wrong machine code
    assert loaded["sig_a"] is None                     # and A's entry lost


def test_the_locked_save_keeps_each_signature_with_its_own_code(tmp_path):
    from numba.core.caching import IndexDataCacheFile

    cache_lock.install()
    assert cache_lock.installed()
    loaded = _racing_pair(tmp_path, IndexDataCacheFile.save, WAIT_LOCKED)
    assert loaded == {"sig_a": "code of sig_a", "sig_b": "code of sig_b"}


def test_importing_the_kernels_installs_the_lock_once():
    import sim.kernels  # noqa: F401
    from numba.core.caching import IndexDataCacheFile

    assert cache_lock.installed()
    save = IndexDataCacheFile.save
    cache_lock.install()
    assert IndexDataCacheFile.save is save              # idempotent: not wrapped twice


def test_an_unwritable_cache_folder_saves_unlocked(tmp_path):
    """Where the lock file cannot be made, the block still runs (Numba then decides)."""
    ran = []
    with cache_lock.index_lock(str(tmp_path / "missing" / "kernel.nbi")):
        ran.append(True)
    assert ran == [True]


def _threads_launched_after(statement):
    """Whether Numba's threading layer has started after ``statement`` in a fresh process."""
    import subprocess
    import sys
    code = (f"{statement}\nfrom numba.np.ufunc import parallel\n"
            "print(parallel._is_initialized)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300, check=True)
    return out.stdout.strip().splitlines()[-1] == "True"


def test_importing_the_kernels_starts_numbas_threads():
    """A serial kernel that calls a parallel one can come from the cache referring to the
    threading layer's entry points, which Numba fills in only when it launches its threads
    (numba/numba 8578): importing the kernels launches them, where importing Numba does not."""
    assert not _threads_launched_after("import numba")
    assert _threads_launched_after("import sim.kernels")
