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
