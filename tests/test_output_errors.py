"""Unusable output paths are user errors (workflow/outdir.py), and a full disk during a task
write leaves no partial task file but a failure record.

Read-only folders, as the tests may run as root (for whom permission bits do not stop a
write): as root the folder is made immutable (``chattr +i``, which stops root too), else it is
``chmod 0o555``; where neither really stops a write the test is skipped, and
``test_permission_and_read_only_errors_simulated`` covers the same messages by making the
file-system calls raise what the kernel would.  A real read-only file system is a read-only
tmpfs mounted in a private mount namespace (``unshare -m``), where the machine allows it.
"""
from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
from contextlib import contextmanager
from pathlib import Path

import pytest

from helpers import fake_task
import workflow.run.outdir
from workflow.cli import main
from workflow.run.execute import run_study
from workflow.run.outdir import OutputError, prepare_study_dir
from workflow.study.study import load_study

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _fake_tasks(monkeypatch):
    monkeypatch.setenv("HOPPER_TASK_FUNCTION", "helpers.fake_task:run_task")


def _run(study, out, capsys) -> tuple[int, str]:
    rc = main(["run", str(study), "--output", str(out)])
    return rc, capsys.readouterr().err


def test_output_path_that_is_a_file(tmp_path, make_study, capsys):
    study = make_study()
    f = tmp_path / "results"
    f.write_text("not a folder")
    rc, err = _run(study, f, capsys)
    assert rc == 2
    assert err == (f"hopper: error: {f}: is a file; expected a folder for the study's outputs "
                   "(use --output DIR to write elsewhere)\n")
    rc, err = _run(study, f / "deeper", capsys)                 # a file further up the path
    assert rc == 2 and err.startswith(f"hopper: error: {f}: is a file; expected a folder")
    (tmp_path / "out" / "t").mkdir(parents=True)
    (tmp_path / "out" / "t" / "tasks").write_text("")           # a file where tasks/ goes
    rc, err = _run(study, tmp_path / "out", capsys)
    assert rc == 2 and err.startswith(f"hopper: error: {tmp_path / 'out' / 't' / 'tasks'}: "
                                      "is a file")
    assert f.read_text() == "not a folder"                      # untouched


@contextmanager
def _read_only_folder(path: Path):
    """``path`` made unwritable for this process, really; yields how (or skips)."""
    path.mkdir(parents=True, exist_ok=True)
    if os.geteuid() == 0:
        how = "chattr +i (root)"
        if shutil.which("chattr") is None or subprocess.run(
                ["chattr", "+i", str(path)], capture_output=True).returncode != 0:
            pytest.skip("root, and chattr +i is not available here: see the simulated test")
        undo = ["chattr", "-i", str(path)]
    else:
        how = "chmod 0o555"
        path.chmod(0o555)
        undo = None
    try:
        try:
            (path / "probe").touch()
        except OSError:
            pass
        else:
            (path / "probe").unlink()
            pytest.skip(f"{how} does not stop writes here: see the simulated test")
        yield how
    finally:
        if undo:
            subprocess.run(undo, check=True)
        else:
            path.chmod(0o755)


def test_read_only_output_folder(tmp_path, make_study, capsys):
    study = make_study()
    out = tmp_path / "ro"
    with _read_only_folder(out) as how:
        rc, err = _run(study, out, capsys)
    print(f"read-only folder made by {how}")
    assert rc == 2, err
    assert err.startswith(f"hopper: error: {out}: cannot create {out / 't' / 'tasks'}: ")
    assert ("permission denied" in err or "operation not permitted" in err)
    assert err.rstrip().endswith("expected a folder that hopper can write to (use --output "
                                 "DIR to write elsewhere)")
    assert list(out.iterdir()) == []                             # nothing started


def test_read_only_file_system(tmp_path, make_study):
    """A real read-only tmpfs, in a private mount namespace (nothing leaks out of it)."""
    if shutil.which("unshare") is None:
        pytest.skip("no unshare here: see the simulated test")
    out = tmp_path / "rofs"
    out.mkdir()
    script = 'mount -t tmpfs -o ro none "$1" || exit 99; shift; exec "$@"'
    proc = subprocess.run(["unshare", "-m", "sh", "-c", script, "sh", str(out), sys.executable,
                           "-m", "workflow.cli", "run", str(make_study()), "--output", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=120,
                          env=dict(os.environ, HOPPER_TASK_FUNCTION="helpers.fake_task:run_task"))
    if proc.returncode == 99 or "unshare failed" in proc.stderr:
        pytest.skip(f"cannot mount a read-only tmpfs here ({proc.stderr.strip()[:200]})")
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr == (f"hopper: error: {out}: cannot create {out / 't' / 'tasks'}: "
                           "read-only file system; expected a folder that hopper can write to "
                           "(use --output DIR to write elsewhere)\n")


@pytest.mark.parametrize("code, words", [(errno.EACCES, "permission denied"),
                                         (errno.EROFS, "read-only file system"),
                                         (errno.ENOSPC, "no space left on the device")])
def test_permission_and_read_only_errors_simulated(tmp_path, make_study, capsys, monkeypatch,
                                                   code, words):
    """What the kernel returns to a non-root user (or on a read-only mount), simulated: the
    first file-system write under the output root raises ``OSError(code)``."""
    out = tmp_path / "out"
    out.mkdir()
    real_mkdir, real_mkstemp = os.mkdir, workflow.run.outdir.tempfile.mkstemp

    def refuse(path):
        if Path(path).resolve().is_relative_to(out.resolve()):
            raise OSError(code, os.strerror(code), str(path))

    def mkdir(path, *a, **k):
        refuse(path)
        return real_mkdir(path, *a, **k)

    def mkstemp(*a, dir=None, **k):
        refuse(dir)
        return real_mkstemp(*a, dir=dir, **k)

    monkeypatch.setattr(os, "mkdir", mkdir)
    rc, err = _run(make_study(), out, capsys)
    assert rc == 2 and err.startswith(f"hopper: error: {out}: cannot create "
                                      f"{out / 't' / 'tasks'}: {words}; expected a folder")
    monkeypatch.setattr(os, "mkdir", real_mkdir)
    (out / "t" / "tasks").mkdir(parents=True)                    # the folders exist already
    monkeypatch.setattr(workflow.run.outdir.tempfile, "mkstemp", mkstemp)
    rc, err = _run(make_study(), out, capsys)
    assert rc == 2 and err.startswith(f"hopper: error: {out / 't'}: cannot create a file "
                                      f"here: {words}; expected a folder")
    with pytest.raises(OutputError):
        prepare_study_dir(out / "t")
    assert not (out / "t" / "tasks" / "calls.log").exists()      # no task started


# ------------------------------------------------------------------------------ full disk
def test_full_disk_during_a_task_write(tmp_path, make_study, dask_client):
    out = tmp_path / "out"
    study = load_study(make_study(retries=0))
    r = run_study(study, out, client=dask_client, task_fn=fake_task.full_disk_task, stream=None)
    assert r.exit_code == 1 and len(r.failed) == 4
    tdir = out / "t" / "tasks"
    left = sorted(p.name for p in tdir.iterdir())
    assert not [n for n in left if ".nc" in n and not n.endswith(".failed.json")], left
    for rec in r.failed:
        assert rec.reason.startswith("no space left on the device writing ")
        info = json.loads((tdir / f"{rec.name}.failed.json").read_text())
        assert info["state"] == "failed" and info["reason"] == rec.reason
        (attempt,) = info["attempts"]
        assert "full_disk_task" in attempt["traceback"]
        assert attempt["exception"].startswith("OSError: [Errno 28] No space left on device")
        assert "OSError: [Errno 28] No space left on device" in attempt["traceback"]
    assert "no space left on the device" in r.summary()


def test_full_disk_in_the_task_writer_leaves_no_file(tmp_path, monkeypatch):
    """workflow.run.task.write_atomic itself (in this process): the temporary file goes too."""
    import xarray as xr

    from workflow.run.task import write_atomic

    def to_netcdf(self, path, *a, **k):
        Path(path).write_bytes(b"\x89HDF" + b"\0" * 1000)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(xr.Dataset, "to_netcdf", to_netcdf)
    with pytest.raises(OSError) as e:
        write_atomic(xr.Dataset({"a": ("x", [1.0])}), tmp_path / "task.nc")
    assert e.value.errno == errno.ENOSPC
    assert list(tmp_path.iterdir()) == []
