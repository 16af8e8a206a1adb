"""Execution on dask.distributed with fake task functions (tests/helpers/fake_task.py): skipping,
--force, failures and retries, resume from checkpoints, progress, an external scheduler, the
CLI end to end, and the plan."""
from __future__ import annotations

import json
import logging
import os
import shutil
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest
import xarray as xr

from helpers import fake_task
from workflow.cli import main
from workflow.run.execute import run_study
from workflow.run.layout import task_state
from workflow.run.plan import format_plan, plan
from workflow.run.progress import ProgressBoard
from workflow.study.study import RunError, load_study


def _calls(out: Path, name: str = "t") -> list[str]:
    p = out / name / "tasks" / "calls.log"
    return p.read_text().split() if p.exists() else []


# ------------------------------------------------------------------------------ skip / force
@pytest.mark.slow
def test_second_run_skips_changed_param_reruns_force_reruns(tmp_path, make_study, dask_client):
    out = tmp_path / "out"
    study = load_study(make_study())
    r1 = run_study(study, out, client=dask_client, task_fn=fake_task.run_task, stream=None)
    assert r1.ok and r1.exit_code == 0 and len(r1.ran) == 4
    names = sorted(t.name for t in study.tasks())
    assert sorted(_calls(out)) == names
    assert all((out / "t" / "tasks" / f"{n}.nc").exists() for n in names)
    resolved = load_study(out / "t" / "study.toml")      # written, every default filled in
    assert [t.params for t in resolved.tasks()] == [t.params for t in study.tasks()]

    r2 = run_study(study, out, client=dask_client, task_fn=fake_task.run_task, stream=None)
    assert len(r2.ran) == 0 and len(r2.skipped) == 4 and r2.exit_code == 0
    assert sorted(_calls(out)) == names                   # nothing ran again

    changed = load_study(make_study(count=300))           # a changed parameter: new tasks
    r3 = run_study(changed, out, client=dask_client, task_fn=fake_task.run_task, stream=None)
    assert len(r3.ran) == 4
    assert not {t.name for t in changed.tasks()} & set(names)
    assert all((out / "t" / "tasks" / f"{n}.nc").exists() for n in names)   # old ones kept

    r4 = run_study(study, out, client=dask_client, task_fn=fake_task.run_task, stream=None,
                   force=True)
    assert len(r4.ran) == 4 and len(_calls(out)) == 12


# ------------------------------------------------------------------------------ failures
def test_failure_is_recorded_retried_and_others_complete(tmp_path, make_study, dask_client):
    out = tmp_path / "out"
    study = load_study(make_study(retries=1))
    r = run_study(study, out, client=dask_client, task_fn=fake_task.failing_task, stream=None)
    assert r.exit_code == 1 and not r.ok
    assert sorted(x.coords["alpha"] for x in r.failed) == [75.0, 75.0]
    assert sorted(x.coords["alpha"] for x in r.ran) == [60.0, 60.0]
    calls = _calls(out)
    for rec in r.failed:
        assert calls.count(rec.name) == 2                 # 1 attempt + 1 retry
        info = json.loads((out / "t" / "tasks" / f"{rec.name}.failed.json").read_text())
        assert info["reason"] == "RuntimeError: simulated blow-up: 3 grains left the domain " \
                                 "at t = 0.012 s"
        assert len(info["attempts"]) == 2 and "failing_task" in info["attempts"][0]["traceback"]
        assert info["params"]["hopper.alpha"] == 75.0
        assert task_state(out / "t", rec.name) == "failed"
    text = r.summary()
    assert "2 ran, 0 skipped (already done), 2 failed" in text and "simulated blow-up" in text
    rows, _ = plan(study, out)
    assert sorted(row.state for row in rows) == ["done", "done", "failed", "failed"]


def test_transient_failure_succeeds_on_retry(tmp_path, make_study, dask_client):
    out = tmp_path / "out"
    r = run_study(load_study(make_study(retries=1)), out, client=dask_client,
                  task_fn=fake_task.flaky_task, stream=None)
    assert r.ok and len(r.ran) == 4
    assert sorted(x.attempts for x in r.ran) == [1, 1, 2, 2]
    assert not list((out / "t" / "tasks").glob("*.failed.json"))


def test_interrupted_task_resumes_from_checkpoint_on_rerun(tmp_path, make_study, dask_client):
    out = tmp_path / "out"
    study = load_study(make_study(retries=0))
    r1 = run_study(study, out, client=dask_client, task_fn=fake_task.crash_task, stream=None)
    assert r1.exit_code == 1 and len(r1.failed) == 2 and len(r1.ran) == 2
    crashed = [x.name for x in r1.failed]
    for n in crashed:
        assert (out / "t" / "tasks" / f"{n}.ckpt").exists()
    assert "checkpoint kept" in format_plan(study, out)
    r2 = run_study(study, out, client=dask_client, task_fn=fake_task.crash_task, stream=None)
    assert r2.ok and sorted(x.name for x in r2.ran) == sorted(crashed)
    assert len(r2.skipped) == 2
    for n in crashed:
        tdir = out / "t" / "tasks"
        assert xr.open_dataset(tdir / f"{n}.nc").attrs["resumed_from"] == 0.03
        assert not (tdir / f"{n}.ckpt").exists() and not (tdir / f"{n}.failed.json").exists()


@pytest.mark.slow
def test_killed_worker_resumes_from_checkpoint(tmp_path, make_study):
    from distributed import Client, LocalCluster

    out = tmp_path / "out"
    p = make_study()
    p.write_text(p.read_text().replace("D = [6, 8]", "D = [8]").replace("alpha = [60, 75]",
                                                                       "alpha = [60]"))
    study = load_study(p)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.CRITICAL) as cluster, \
            Client(cluster) as client:
        r = run_study(study, out, client=client, task_fn=fake_task.killing_task, stream=None)
    assert r.ok, r.summary()
    (t,) = study.tasks()
    assert _calls(out) == [t.name, t.name]                 # died once, resumed once
    assert xr.open_dataset(out / "t" / "tasks" / f"{t.name}.nc").attrs["resumed_from"] == 0.03


# ------------------------------------------------------------------------------ progress
def test_progress_messages_reach_the_client_while_tasks_run(tmp_path, make_study, dask_client):
    out = tmp_path / "out"
    tdir = out / "t" / "tasks"
    seen: list[dict] = []

    def on_event(msg):
        seen.append(msg)
        if msg.get("phase") == "flow":                     # acknowledge: the task may finish
            (tdir / f"{msg['task']}.seen").touch()

    r = run_study(load_study(make_study()), out, client=dask_client,
                  task_fn=fake_task.progress_task, on_event=on_event, stream=None)
    assert r.ok, r.summary()
    for t in r.ran:
        assert (tdir / f"{t.name}.acked").exists()        # the task saw the acknowledgement
        msgs = [m for m in seen if m["task"] == t.name]
        assert msgs[0]["phase"] == "started" and msgs[-1]["phase"] == "finished"
        flow = [m for m in msgs if m["phase"] == "flow"]
        assert flow and ({"task", "sim_time", "total_time", "phase", "wall_s", "worker"}
                         <= set(flow[0]))
        assert flow[0]["total_time"] == pytest.approx(0.07)
    assert r.events >= len(seen) > 8


def test_progress_board_line_and_eta():
    import io

    board = ProgressBoard(n_total=4, n_skipped=1, slots=1, stream=io.StringIO(), tty=False)
    board.on_message({"task": "D8_alpha60-aaaa", "phase": "flow", "sim_time": 1.0,
                      "total_time": 10.0, "wall_s": 10.0})
    board.on_message({"task": "D8_alpha60-aaaa", "phase": "flow", "sim_time": 2.0,
                      "total_time": 10.0, "wall_s": 20.0})
    line = board.line()
    assert "1/4 done (1 skipped)" in line and "1 running" in line
    assert "D8_alpha60 flow 2/10 s" in line
    # 8 s of sim left at 0.1 s/s = 80 s, plus 2 queued tasks of 100 s each, on 1 slot
    assert board.eta() == pytest.approx(80 + 200)
    board.finished("D8_alpha60-aaaa", True, 100.0)
    assert "2/4 done" in board.line()


# ------------------------------------------------------------------------------ external cluster
def _dask_cli() -> list[str]:
    exe = Path(sys.executable).with_name("dask")
    return [str(exe)] if exe.exists() else [shutil.which("dask") or "dask"]


@pytest.mark.slow
def test_run_through_an_external_scheduler(tmp_path, make_study):
    sched_file = tmp_path / "scheduler.json"
    procs = []
    env = dict(os.environ)
    try:
        procs.append(subprocess.Popen(
            _dask_cli() + ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                           "--scheduler-file", str(sched_file)],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        deadline = time.time() + 60
        while not sched_file.exists():
            assert time.time() < deadline, "the dask scheduler did not start"
            assert procs[0].poll() is None, "the dask scheduler exited"
            time.sleep(0.2)
        procs.append(subprocess.Popen(
            _dask_cli() + ["worker", "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard",
                           "--scheduler-file", str(sched_file)],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path))
        from distributed import Client
        with Client(scheduler_file=str(sched_file), timeout="30s") as c:
            c.wait_for_workers(1, timeout=60)
            address = c.scheduler.address
        assert address.startswith("tcp://127.0.0.1:")
        out = tmp_path / "out"
        r = run_study(load_study(make_study()), out, scheduler=address,
                      task_fn=fake_task.run_task, stream=None)
        assert r.ok and len(r.ran) == 4
        assert all(x.worker.startswith("tcp://127.0.0.1:") for x in r.ran)
        # the same, by scheduler file, in [execution]: all done, nothing to run
        r2 = run_study(load_study(make_study()), out, scheduler=str(sched_file),
                       task_fn=fake_task.run_task, stream=None)
        assert len(r2.skipped) == 4
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=5)


def test_unreachable_scheduler_is_a_run_failure(tmp_path, make_study, capsys, monkeypatch):
    import workflow.run.execute
    monkeypatch.setattr(workflow.run.execute, "CONNECT_TIMEOUT", "2s")
    monkeypatch.setenv("HOPPER_TASK_FUNCTION", "helpers.fake_task:run_task")
    p = make_study()
    assert main(["run", str(p), "--output", str(tmp_path / "o"), "--scheduler",
                 "tcp://127.0.0.1:9"]) == 1           # not an error in the study file
    err = capsys.readouterr().err
    assert "hopper: run failed: --scheduler: cannot connect to the dask scheduler" in err
    assert "Traceback" not in err


# ------------------------------------------------------------------------------ CLI end to end
@pytest.mark.slow
def test_cli_run_merges_analyzes_plots_and_plan_reports(tmp_path, make_study, monkeypatch,
                                                        capsys):
    monkeypatch.setenv("HOPPER_TASK_FUNCTION", "helpers.fake_task:run_task")
    fake_analysis = types.ModuleType("workflow.analysis")
    fake_analysis.derive = lambda cube: cube.assign(I_MF=cube["task_done"] * 0.5)
    fake_tables = types.ModuleType("workflow.report.tables")
    fake_tables.write_tables = lambda cube, d: {"imf": "| D | I_MF |\n|---|---|\n| 6 | 0.5 |"}
    fake_figures = types.ModuleType("workflow.figures")

    def make_figures(cube, d, skipped=None):
        Path(d).mkdir(parents=True, exist_ok=True)
        (Path(d) / "figure2.png").write_bytes(b"png")
        return [Path(d) / "figure2.png"]
    fake_figures.make_figures = make_figures
    for name, mod in (("analysis", fake_analysis), ("report.tables", fake_tables),
                      ("figures", fake_figures)):
        monkeypatch.setitem(sys.modules, f"workflow.{name}", mod)

    study = make_study(name="cli")
    out = tmp_path / "out"
    assert main(["plan", str(study), "--output", str(out)]) == 0
    text = capsys.readouterr().out
    assert "4 tasks over D x alpha (0 done, 0 partial, 4 pending, 0 failed)" in text
    assert "4e+06 particle-steps/s per task (default" in text
    assert main(["run", str(study), "--output", str(out), "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert "4 ran, 0 skipped" in text and "## imf" in text and "figure2.png" in text
    cube = xr.open_dataset(out / "cli" / "cube.nc")
    assert dict(cube.sizes)["D"] == 2 and "I_MF" in cube and int(cube.task_done.sum()) == 4
    assert main(["plan", str(study), "--output", str(out)]) == 0
    assert "(4 done, 0 partial, 0 pending, 0 failed)" in capsys.readouterr().out
    assert main(["analyze", str(study), "--output", str(out)]) == 0
    assert "## imf" in capsys.readouterr().out
    assert main(["plot", str(study), "--output", str(out)]) == 0
    assert "figure2.png" in capsys.readouterr().out


def test_plan_cost_uses_measured_throughput(tmp_path, make_study):
    study = load_study(make_study())
    out = tmp_path / "out"
    rows, throughputs = plan(study, out)
    rate, source = throughputs[("gear4", 1e-6, None)]
    assert rate == 4e6 and source.startswith("default")
    steps = 200 * (0.02 + 0.05) / 1e-6
    assert [r.particle_steps for r in rows] == pytest.approx([steps] * 4)
    assert [r.state for r in rows] == ["pending"] * 4
    out.mkdir()
    (out / ".bench.json").write_text(json.dumps({"particle_steps_per_s": 7e6}))
    rows, throughputs = plan(study, out)
    rate, source = throughputs[("gear4", 1e-6, None)]
    assert rate == 7e6 and source.startswith("measured") and rows[0].wall_s == \
        pytest.approx(steps / 7e6)
    tdir = out / "t" / "tasks"
    tdir.mkdir(parents=True)
    (tdir / f"{rows[1].task.name}.ckpt").write_text("x")
    (tdir / f"{rows[2].task.name}.nc").write_text("x")            # not NetCDF: corrupt
    t3 = rows[3].task
    fake_task.run_task(t3.params, tdir, t3.name, coords=t3.coords)
    assert [r.state for r in plan(study, out)[0]] == ["pending", "partial", "corrupt", "done"]
    assert "measured, from" in format_plan(study, out)


# ------------------------------------------------------------------------------ slots, tracebacks
def test_unknown_worker_count_gives_no_eta_rather_than_a_guess():
    import io

    from workflow.run.execute import _count_slots

    class Broken:
        def nthreads(self):
            raise OSError("scheduler gone")

    class Empty:
        def nthreads(self):
            return {}

    assert _count_slots(Broken()) == (None, "the worker threads could not be counted "
                                            "(OSError: scheduler gone)")
    assert _count_slots(Empty()) == (None, "no workers have joined the scheduler yet")
    board = ProgressBoard(n_total=2, n_skipped=0, slots=None, stream=io.StringIO(), tty=False)
    board.finished("a", True, 100.0)
    assert board.eta() is None and board.line().endswith("ETA ?")
    board.set_slots(None)                      # a failed recount keeps what was known
    assert board.slots is None
    board.set_slots(4)
    assert board.eta() == pytest.approx(100.0 / 4)


def test_failure_records_keep_the_traceback(dask_client):
    from workflow.run.execute import _failure

    def boom():
        raise RuntimeError("deep down")

    fut = dask_client.submit(boom, pure=False)
    while not fut.done():
        time.sleep(0.02)
    err = _failure(fut)
    assert err["error"] == "RuntimeError: deep down"
    assert "in boom" in err["traceback"] and err["traceback"].rstrip().endswith(
        "RuntimeError: deep down")

    fut = dask_client.submit(time.sleep, 30, pure=False)
    fut.cancel()
    while fut.status != "cancelled":
        time.sleep(0.02)
    err = _failure(fut)                        # fetching the result raises: its traceback
    assert err["error"].startswith("cancelled (the scheduler lost the task)")
    assert "CancelledError" in err["traceback"] and "Traceback" in err["traceback"]


def test_local_cluster_runs_with_little_bookkeeping():
    """`hopper run`'s own LocalCluster: no statistical profiler sampling the task threads every
    10 ms, 1 s ticks and monitors (LOCAL_CLUSTER_CONFIG); the caller's dask config is left as
    it was."""
    import importlib

    import dask
    importlib.import_module("distributed")        # registers the distributed.* defaults
    from workflow.run.execute import LOCAL_CLUSTER_CONFIG, open_client

    before = dask.config.get("distributed.worker.profile.enabled")
    client, cluster = open_client("", 1)
    try:
        profile = client.run(lambda: dask.config.get("distributed.worker.profile.enabled"))
        assert list(profile.values()) == [False]
        worker = client.run(lambda dask_worker: {k: v.callback_time for k, v in
                                                 dask_worker.periodic_callbacks.items()})
        (times,) = worker.values()
        assert "profile" not in times and "profile-cycle" not in times
        assert times["tick"] >= 1000 and times["memory_monitor"] >= 1000 and \
            times["monitor"] >= 5000
        sched = client.run_on_scheduler(lambda dask_scheduler: {
            k: v.callback_time for k, v in dask_scheduler.periodic_callbacks.items()})
        assert sched["tick"] >= 1000 and sched["monitor"] >= 5000
    finally:
        client.close()
        cluster.close()
    assert dask.config.get("distributed.worker.profile.enabled") == before
    assert LOCAL_CLUSTER_CONFIG["distributed.worker.profile.enabled"] is False


@pytest.mark.slow
def test_a_run_removes_the_temporaries_of_an_interrupted_one(tmp_path, make_study, dask_client):
    """A SIGKILLed run leaves `.<file>.<pid>@<host>-….tmp` files behind; the next run removes
    those whose writer is gone, says so, and its results are complete."""
    import io
    import sim.atomic
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    out = tmp_path / "out"
    study = load_study(make_study())
    left = out / "t" / "tasks" / f".D8_alpha60-x.nc.{p.pid}@{sim.atomic.host_name()}-0123abcd.tmp"
    left.parent.mkdir(parents=True)
    left.write_text("half a file")
    stream = io.StringIO()
    r = run_study(study, out, client=dask_client, task_fn=fake_task.run_task, stream=stream)
    assert r.ok and not left.exists()
    assert "removed 1 temporary file(s) of interrupted writes" in stream.getvalue()


def test_the_dashboard_address_is_given_where_a_dashboard_runs():
    """A local cluster's address when bokeh is there; an external scheduler's when it serves
    a dashboard; none otherwise (fakes of the two dask objects)."""
    from workflow.run.execute import dashboard_address

    class Cluster:
        dashboard_link = "http://127.0.0.1:8787/status"

    class Client:
        dashboard_link = "http://10.0.0.5:8787/status"

        def __init__(self, services):
            self.services = services

        def scheduler_info(self):
            if self.services is None:
                raise OSError("the scheduler went away")
            return {"services": self.services}

    local = Cluster()
    local._hopper_dashboard = True
    assert dashboard_address(Client({}), local) == "http://127.0.0.1:8787/status"
    local._hopper_dashboard = False                      # no bokeh: no dashboard
    assert dashboard_address(Client({}), local) is None
    assert dashboard_address(Client({"dashboard": 8787}), None) == "http://10.0.0.5:8787/status"
    assert dashboard_address(Client({}), None) is None
    assert dashboard_address(Client(None), None) is None


def test_a_local_cluster_that_loses_every_worker_stops_the_run(tmp_path, make_study,
                                                               monkeypatch):
    """Every worker of the run's own local cluster gone (seen: each one segfaulting at its
    first task) is a run failure with a diagnosis once WORKERLESS_LIMIT_S has passed, not a
    wait for ever. The worker count is faked to zero after the first count."""
    import workflow.run.execute as ex
    real = ex._count_slots
    counts = []

    def vanishing(client):
        counts.append(1)
        return real(client) if len(counts) == 1 else (None, "no workers")

    monkeypatch.setattr(ex, "_count_slots", vanishing)
    monkeypatch.setattr(ex, "SLOT_RECOUNT_S", 0.1)
    monkeypatch.setattr(ex, "WORKERLESS_LIMIT_S", 1.0)
    study = load_study(make_study())
    t0 = time.monotonic()
    with pytest.raises(RunError, match="has had no worker for 1 s with 4 tasks left: its "
                                       "worker processes died"):
        run_study(study, tmp_path / "out", workers=1, task_fn=fake_task.gated_task,
                  stream=None)
    assert time.monotonic() - t0 < 30 and len(counts) > 5


def test_a_local_cluster_keeps_a_frozen_worker():
    """The run's own local cluster has no heartbeat deadline (dask's default drops a worker
    silent for 5 minutes: a laptop that slept through a run would restart its tasks)."""
    from workflow.run.execute import open_client
    client, cluster = open_client("", 1)
    try:
        assert client.run_on_scheduler(lambda dask_scheduler: dask_scheduler.worker_ttl) \
            is None
    finally:
        client.close()
        cluster.close()
