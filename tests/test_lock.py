"""One runner per study (workflow/lock.py): a second run refuses while the first completes, a
stale lock is taken over, a lock from another host needs `hopper run --unlock`, and the lock
file is created by exactly one of several racing processes."""
from __future__ import annotations

import io
import json
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from helpers import fake_task
from sim.atomic import create_exclusive
from workflow.cli import main
from workflow.run.execute import run_study
from workflow.run.plan import format_plan
from workflow.run.lock import LockError, LockInfo, _pid_start, read_lock
from workflow.study.study import load_study

ROOT = Path(__file__).resolve().parents[1]


def _calls(out: Path) -> list[str]:
    p = out / "t" / "tasks" / "calls.log"
    return p.read_text().split() if p.exists() else []


def _write_lock(sdir: Path, **fields) -> Path:
    sdir.mkdir(parents=True, exist_ok=True)
    body = {"host": socket.gethostname(), "pid": 1, "started": "2025-01-01T00:00:00+00:00",
            "command": "hopper run crashed.toml", "token": "old"}
    body.update(fields)
    path = sdir / "hopper.lock"
    path.write_text(json.dumps(body))
    return path


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


@pytest.mark.slow
def test_second_run_refuses_at_once_while_the_first_completes(tmp_path, make_study,
                                                              dask_client):
    out = tmp_path / "out"
    study_file = make_study()
    study = load_study(study_file)
    tdir = out / "t" / "tasks"
    lock = out / "t" / "hopper.lock"
    box: dict = {}

    def first():
        try:
            box["result"] = run_study(study, out, client=dask_client, stream=None,
                                      task_fn=fake_task.gated_task, command="the first run")
        except BaseException as e:      # noqa: BLE001 (reported below)
            box["error"] = e

    th = threading.Thread(target=first)
    th.start()
    try:
        deadline = time.time() + 60
        while not list(tdir.glob("*.started")):
            assert time.time() < deadline and th.is_alive(), box
            time.sleep(0.05)
        assert json.loads(lock.read_text())["pid"] == os.getpid()
        # a second `hopper run` of the same study, from another process: refused at once
        env = dict(os.environ, HOPPER_TASK_FUNCTION="helpers.fake_task:run_task")
        t0 = time.time()
        second = subprocess.run([sys.executable, "-m", "workflow.cli", "run", str(study_file),
                                 "--output", str(out)], cwd=ROOT, env=env, text=True,
                                capture_output=True, timeout=120)
        refused_in = time.time() - t0
        assert second.returncode == 2, second.stderr
        err = second.stderr
        assert err.startswith(f"hopper: error: {lock}: the study is locked by another "
                              f"`hopper run`: pid {os.getpid()} on host {socket.gethostname()}")
        assert "command: the first run" in err and "wait for it to finish" in err
        assert "Traceback" not in err
        # from this process (the Python API) too, and `hopper plan` says who holds it
        with pytest.raises(LockError, match="locked by another"):
            run_study(study, out, client=dask_client, stream=None, task_fn=fake_task.run_task)
        assert f"locked by pid {os.getpid()} on host" in format_plan(study, out)
        assert th.is_alive()                          # the first run is still going
    finally:
        tdir.mkdir(parents=True, exist_ok=True)
        (tdir / "go").touch()
        th.join(120)
    assert "error" not in box, box
    r = box["result"]
    assert r.ok and len(r.ran) == 4, r.summary()
    assert sorted(_calls(out)) == sorted(t.name for t in study.tasks())   # each ran once
    assert not lock.exists()                           # released at the end
    print(f"second run refused in {refused_in:.2f} s")


def test_stale_lock_is_taken_over_with_a_warning(tmp_path, make_study, dask_client):
    out = tmp_path / "out"
    study = load_study(make_study())
    pid = _dead_pid()
    lock = _write_lock(out / "t", pid=pid)
    assert f"stale lock {lock}: pid {pid}" in format_plan(study, out)
    stream = io.StringIO()
    r = run_study(study, out, client=dask_client, task_fn=fake_task.run_task, stream=stream)
    assert r.ok and len(r.ran) == 4
    text = stream.getvalue()
    assert f"warning: took over the stale lock {lock}: pid {pid} on host" in text
    assert "that process is gone" in text
    assert not lock.exists()


def test_liveness_of_a_lock_holder():
    me = dict(host=socket.gethostname(), pid=os.getpid())
    assert LockInfo(Path("x"), **me, pid_start=_pid_start(os.getpid())).alive() is True
    assert LockInfo(Path("x"), **me, pid_start="1").alive() is False       # the pid was reused
    assert LockInfo(Path("x"), **me, boot_id="another-boot").alive() is False   # rebooted
    assert LockInfo(Path("x"), host=socket.gethostname(), pid=_dead_pid()).alive() is False
    assert LockInfo(Path("x"), host="node17.elsewhere", pid=os.getpid()).alive() is None
    assert LockInfo(Path("x"), error="garbage").alive() is None


def test_lock_from_another_host_needs_unlock(tmp_path, make_study, dask_client, capsys):
    out = tmp_path / "out"
    study_file = make_study()
    lock = _write_lock(out / "t", host="node17.elsewhere", pid=4242)
    args = ["run", str(study_file), "--output", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"hopper: error: {lock}: the study is locked by another `hopper run`: "
                          "pid 4242 on host node17.elsewhere")
    assert f"`hopper run {study_file} --output {out} --unlock`" in err
    assert "another host" in format_plan(load_study(study_file), out)
    assert lock.exists()
    assert main(args + ["--unlock"]) == 0
    assert "removed the lock" in capsys.readouterr().out and not lock.exists()
    assert main(args + ["--unlock"]) == 0
    assert "not locked" in capsys.readouterr().out
    r = run_study(load_study(study_file), out, client=dask_client, task_fn=fake_task.run_task,
                  stream=None)
    assert r.ok and len(r.ran) == 4


def test_unlock_refuses_while_the_holder_runs_on_this_host(tmp_path, make_study, capsys):
    out = tmp_path / "out"
    lock = _write_lock(out / "t", pid=os.getpid(), pid_start=_pid_start(os.getpid()))
    assert main(["run", str(make_study()), "--output", str(out), "--unlock"]) == 2
    err = capsys.readouterr().err
    assert f"hopper: error: {lock}: not removed: pid {os.getpid()}" in err
    assert lock.exists()


def test_an_unreadable_lock_is_not_taken_over(tmp_path, make_study, dask_client):
    out = tmp_path / "out"
    (out / "t").mkdir(parents=True)
    (out / "t" / "hopper.lock").write_text("{half a")
    with pytest.raises(LockError, match="cannot be read.*--unlock"):
        run_study(load_study(make_study()), out, client=dask_client,
                  task_fn=fake_task.run_task, stream=None)
    assert read_lock(out / "t").error


def test_exactly_one_of_racing_creators_gets_the_lock_file(tmp_path):
    path = tmp_path / "hopper.lock"
    n = 16
    barrier = threading.Barrier(n)
    won: list[int] = []

    def racer(i):
        barrier.wait()
        try:
            create_exclusive(path, json.dumps({"racer": i}))
            won.append(i)
        except FileExistsError:
            pass

    threads = [threading.Thread(target=racer, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(won) == 1
    assert json.loads(path.read_text()) == {"racer": won[0]}          # whole, the winner's
    assert [p.name for p in tmp_path.iterdir()] == ["hopper.lock"]    # no temporary left
