"""Idle cores at the end of a study go to the tasks still running (workflow.run.execute)."""
import pytest

from helpers import fake_task
from workflow import load_study, run_study
from workflow.run.idle import IdleCores
from workflow.run.layout import task_files


def _asked(tdir, names):
    out = {}
    for n in names:
        p = task_files(tdir, n)["threads"]
        if p.exists():
            out[n] = int(p.read_text())
    return out


def test_requests_share_the_slots_once_fewer_tasks_are_left(tmp_path):
    names = ["a", "b", "c", "d"]
    task_files(tmp_path, "a")["threads"].write_text("7\n")      # left by a crashed run
    share = IdleCores(tmp_path, 3, 1, names)
    assert _asked(tmp_path, names) == {}
    share.update(names)                       # 4 tasks on 3 slots: nothing idle
    assert _asked(tmp_path, names) == {}
    share.update(["b", "c"])                  # 2 left: 3 slots as 2 + 1
    assert _asked(tmp_path, names) == {"b": 2}
    share.update(["c"])                       # 1 left: all 3; b's request is gone
    assert _asked(tmp_path, names) == {"c": 3}
    share.clear()
    assert _asked(tmp_path, names) == {}


def test_never_fewer_than_threads_per_task_and_off_without_slots(tmp_path):
    share = IdleCores(tmp_path, 3, 2, ["a", "b"])
    share.update(["a", "b"])                  # 3 slots as 2 + 1, but each takes 2 anyway
    assert _asked(tmp_path, ["a", "b"]) == {}
    off = IdleCores(tmp_path, 0, 1, ["a"])
    off.update(["a"])
    assert _asked(tmp_path, ["a"]) == {}


@pytest.mark.slow
def test_the_last_task_of_a_local_run_is_asked_to_take_the_idle_core(tmp_path, make_study):
    """4 tasks on a local cluster of 2 workers: the D = 8, alpha = 75 task waits until it is
    asked for 2 threads, which happens only once the other three are done."""
    study = load_study(make_study(name="idle"))
    out = tmp_path / "out"
    res = run_study(study, out, workers=2, task_fn=fake_task.waits_for_threads_task,
                    stream=None)
    assert res.ok
    tdir = out / "idle" / "tasks"
    saw = sorted(p.name for p in tdir.glob("*.saw"))
    assert len(saw) == 1 and saw[0].startswith("D8_alpha75")
    assert not list(tdir.glob("*.threads"))   # every request removed at the end
