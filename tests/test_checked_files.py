"""The record of task files that passed their check (tasks/.checked.json): a file is opened
once, and checked again whenever it or its task changed; failures are never remembered."""
from __future__ import annotations

import dataclasses
import os
import tomllib

import pytest

from helpers import fake_task
from workflow.run import taskfile
from workflow.run.taskfile import CHECKED_FILE, CheckedFiles
from workflow.study.study import parse_study


STUDY = """name = "memo"
seed = 1
[grid]
D = [6, 8]
[grains]
count = 200
[protocol]
settle_time = 0.02
duration = 0.05
reinsert_interval = 0.01
average_start = 0.01
[bins]
blocks = 2
"""


@pytest.fixture
def done(tmp_path):
    """Two finished fake tasks in tmp_path; returns (tasks, tasks folder)."""
    tasks = parse_study(tomllib.loads(STUDY)).tasks()
    for t in tasks:
        fake_task.run_task(t.params, tmp_path, t.name, coords=dict(t.coords))
    return tasks, tmp_path


@pytest.fixture
def opened(monkeypatch):
    """The task files check_task_file opened, in order."""
    seen = []
    real = taskfile.check_task_file

    def counting(path, task):
        seen.append(os.path.basename(path))
        return real(path, task)

    monkeypatch.setattr(taskfile, "check_task_file", counting)
    return seen


def test_a_passed_file_is_opened_once_across_processes(done, opened):
    tasks, tdir = done
    first = CheckedFiles(tdir)
    assert [first.check(tdir / f"{t.name}.nc", t) for t in tasks] == [None, None]
    first.save()
    assert (tdir / CHECKED_FILE).exists()
    again = CheckedFiles(tdir)                         # a later command reads the record
    assert [again.check(tdir / f"{t.name}.nc", t) for t in tasks] == [None, None]
    assert opened == [f"{t.name}.nc" for t in tasks]   # opened by the first only


def test_a_replaced_file_or_a_changed_task_is_checked_again(done, opened):
    tasks, tdir = done
    memo = CheckedFiles(tdir)
    for t in tasks:
        memo.check(tdir / f"{t.name}.nc", t)
    memo.save()
    t0, t1 = tasks
    # the file of t0 rewritten (atomically: another inode); t1's task has another parameter
    fake_task.run_task(t0.params, tdir, t0.name, coords=dict(t0.coords))
    changed = dataclasses.replace(t1, params=dict(t1.params, **{"grains.count": 300}))
    memo = CheckedFiles(tdir)
    assert memo.check(tdir / f"{t0.name}.nc", t0) is None
    problem = memo.check(tdir / f"{t1.name}.nc", changed)
    assert problem is not None and "grains.count" in problem
    assert opened[2:] == [f"{t0.name}.nc", f"{t1.name}.nc"]
    memo.save()
    # the failure is not remembered: the file is opened again at the next check
    assert CheckedFiles(tdir).check(tdir / f"{t1.name}.nc", changed) is not None
    assert opened[-1] == f"{t1.name}.nc" and len(opened) == 5


def test_a_broken_record_counts_as_empty(done, opened):
    tasks, tdir = done
    (tdir / CHECKED_FILE).write_text("{not json")
    memo = CheckedFiles(tdir)
    assert memo.passed == {}
    assert memo.check(tdir / f"{tasks[0].name}.nc", tasks[0]) is None
    assert len(opened) == 1


def test_a_corrupt_file_with_a_stale_record_is_caught(done):
    """A file truncated in place after it passed changes its size: checked, and failed."""
    tasks, tdir = done
    memo = CheckedFiles(tdir)
    path = tdir / f"{tasks[0].name}.nc"
    assert memo.check(path, tasks[0]) is None
    memo.save()
    data = path.read_bytes()
    with open(path, "r+b") as f:
        f.truncate(len(data) // 2)
    assert CheckedFiles(tdir).check(path, tasks[0]) is not None
