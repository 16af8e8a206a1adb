"""The one atomic writer (sim.atomic) and its one rule, for every kind of file: the
temporary file fsynced, renamed onto the target, then the folder fsynced."""
import os
import stat

import pytest
import xarray as xr

import sim.atomic
from sim.atomic import atomic_path, atomic_write, create_exclusive, write_text_atomic
from workflow.atomic import write_netcdf


@pytest.fixture
def calls(monkeypatch):
    """The fsyncs (of a "file" or a "folder") and renames, in order."""
    seen = []
    real_fsync, real_replace, real_link = os.fsync, os.replace, os.link

    def fsync(fd):
        seen.append("folder" if stat.S_ISDIR(os.fstat(fd).st_mode) else "file")
        real_fsync(fd)

    def replace(a, b):
        seen.append("replace")
        real_replace(a, b)

    def link(a, b):
        seen.append("link")
        real_link(a, b)

    monkeypatch.setattr(sim.atomic.os, "fsync", fsync)
    monkeypatch.setattr(sim.atomic.os, "replace", replace)
    monkeypatch.setattr(sim.atomic.os, "link", link)
    return seen


def _binary(path):
    with atomic_write(path) as fh:
        fh.write(b"x")


def _by_name(path):
    with atomic_path(path) as tmp:
        tmp.write_bytes(b"x")


@pytest.mark.parametrize("write", [
    lambda p: write_text_atomic(p, "x"), _binary, _by_name,
    lambda p: write_netcdf(xr.Dataset({"a": ("x", [1.0])}), p)])
def test_file_fsynced_then_renamed_then_the_folder(tmp_path, calls, write):
    path = tmp_path / "sub" / "f"                          # the folder is made
    write(path)
    assert calls == ["file", "replace", "folder"]
    assert path.exists() and [p.name for p in path.parent.iterdir()] == ["f"]
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_exclusive_creation_links_instead_of_renaming(tmp_path, calls):
    path = tmp_path / "lock"
    create_exclusive(path, "mine")
    assert calls == ["file", "link", "folder"] and path.read_text() == "mine"
    with pytest.raises(FileExistsError):
        create_exclusive(path, "theirs")
    assert path.read_text() == "mine" and [p.name for p in tmp_path.iterdir()] == ["lock"]


# ------------------------------------------------------------------ interrupted writes
def _dead_pid() -> int:
    """The pid of a process that has ended (a child, waited for)."""
    import subprocess
    import sys
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_temporary_names_carry_their_writer(tmp_path):
    with atomic_path(tmp_path / "a.nc") as tmp:
        host, pid = sim.atomic.temporary_writer(tmp)
        assert (host, pid) == (sim.atomic.host_name(), os.getpid())
    assert sim.atomic.temporary_writer(tmp_path / ".a.nc.1234-0123abcd.tmp") == (None, 1234)
    assert sim.atomic.temporary_writer(tmp_path / ".x.tmp") is None
    assert sim.atomic.temporary_writer(tmp_path / "a.nc") is None


def test_stale_temporaries_of_gone_writers_are_removed(tmp_path):
    """Of the leftovers of interrupted writes, those of a process of this machine that has
    ended (either name format, at any depth) go; a live writer's, another machine's and
    files of other names stay."""
    from workflow.run.outdir import remove_stale_temporaries
    here, dead = sim.atomic.host_name(), _dead_pid()
    (tmp_path / "tasks").mkdir()
    (tmp_path / "figures").mkdir()
    gone = [tmp_path / "tasks" / f".D8_alpha60-3f2a91c0.nc.{dead}@{here}-0123abcd.tmp",
            tmp_path / "figures" / f".figure3.png.{dead}-89abcdef.tmp",
            tmp_path / f".cube.nc.{dead}@{here}-00000000.tmp"]
    kept = [tmp_path / "tasks" / f".D8_alpha75-1.nc.{os.getpid()}@{here}-0123abcd.tmp",
            tmp_path / "tasks" / f".D8_alpha75-1.nc.{dead}@otherhost-0123abcd.tmp",
            tmp_path / "tasks" / "D8_alpha60-3f2a91c0.nc", tmp_path / ".notes.tmp"]
    for p in gone + kept:
        p.write_text("x")
    removed = remove_stale_temporaries(tmp_path)
    assert sorted(removed) == sorted(gone)
    assert not any(p.exists() for p in gone) and all(p.exists() for p in kept)
    assert remove_stale_temporaries(tmp_path) == []


def _schedulers_seen_by_xarray(path):
    """In a dask worker: the scheduler xarray sees (and picks its write lock by) inside
    write_netcdf, and outside it."""
    from pathlib import Path

    from xarray.backends import locks

    seen = getattr(locks, "get_dask_scheduler", None) or locks._get_scheduler

    class Probe:                         # stands in for a Dataset: records, writes a byte
        def to_netcdf(self, tmp, **kw):
            Path(tmp).write_bytes(b"x")
            self.inside = seen()

    probe = Probe()
    write_netcdf(probe, path)
    return probe.inside, seen()


@pytest.mark.slow
def test_a_task_file_is_written_in_a_worker_without_the_schedulers_lock(dask_client,
                                                                        tmp_path):
    """Inside a dask worker xarray would take a write lock held by the scheduler, a round
    trip per variable (a small task file 13x slower); write_netcdf writes synchronously."""
    inside, outside = dask_client.submit(_schedulers_seen_by_xarray, str(tmp_path / "f.nc"),
                                         pure=False).result()
    assert outside == "distributed"      # what xarray sees in a worker's task
    assert inside != "distributed"
    assert (tmp_path / "f.nc").read_bytes() == b"x"
