"""Corrupt task files are not results (workflow/taskfile.py): the cheap check, and a truncated
file moved aside and rerun, giving the cube of a clean run."""
from __future__ import annotations

import re
import shutil

import pytest
import xarray as xr

from helpers import fake_task
from workflow.data.cube import build_cube
from workflow.run.execute import run_study
from workflow.run.plan import format_plan, plan
from workflow.study.study import load_study
from workflow.run.taskfile import check_task_file, move_aside


@pytest.mark.slow
def test_truncated_task_file_is_moved_aside_and_rerun(tmp_path, make_study, dask_client):
    study = load_study(make_study())
    clean = tmp_path / "clean"
    assert run_study(study, clean, client=dask_client, task_fn=fake_task.run_task,
                     stream=None).ok
    reference = build_cube(study, clean, derive=False, write=False)

    out = tmp_path / "out"
    assert run_study(study, out, client=dask_client, task_fn=fake_task.run_task,
                     stream=None).ok
    tdir = out / "t" / "tasks"
    victim = study.tasks()[1]
    nc = tdir / f"{victim.name}.nc"
    cut = nc.read_bytes()[: nc.stat().st_size // 2]
    nc.write_bytes(cut)                                    # a broken copy, a full disk

    rows = {r.task.name: r for r in plan(study, out)[0]}
    assert rows[victim.name].state == "corrupt"
    assert "cannot be opened as NetCDF" in rows[victim.name].note
    assert "(3 done, 0 partial, 0 pending, 0 failed, 1 corrupt)" in format_plan(study, out)

    r = run_study(study, out, client=dask_client, task_fn=fake_task.run_task, stream=None)
    assert r.ok and [x.name for x in r.ran] == [victim.name] and len(r.skipped) == 3
    (moved,) = tdir.glob(f"{victim.name}.nc.corrupt-*")
    assert re.fullmatch(rf"{victim.name}\.nc\.corrupt-\d{{8}}T\d{{6}}Z", moved.name)
    assert moved.read_bytes() == cut                       # kept as it was, not deleted
    assert r.ran[0].corrupt == str(moved)
    text = r.summary()
    assert f"corrupt output moved to {moved.name}" in text
    assert "1 task file(s) were corrupt" in text
    assert open(tdir / "calls.log").read().split().count(victim.name) == 2

    assert check_task_file(nc, victim) is None
    xr.testing.assert_identical(build_cube(study, out, derive=False, write=False)
                                .drop_attrs(), reference.drop_attrs())
    rows = {r.task.name: r for r in plan(study, out)[0]}
    assert [r.state for r in rows.values()] == ["done"] * 4
    assert f"corrupt output moved aside to {moved.name}" in rows[victim.name].note


@pytest.fixture
def good(tmp_path, make_study):
    study = load_study(make_study())
    tasks = study.tasks()
    tdir = tmp_path / "tasks"
    tdir.mkdir()
    for t in tasks:
        fake_task.run_task(t.params, tdir, t.name, coords=t.coords)
    return tasks, tdir


def _rewrite(path, change):
    ds = xr.load_dataset(path)
    ds = change(ds)
    path.unlink()
    ds.to_netcdf(path)


@pytest.mark.parametrize("damage, message", [
    (lambda ds: ds.assign_attrs({"contact.mu_s": 0.5}), "has contact.mu_s = 0.5, expected 0.8"),
    (lambda ds: ds.drop_vars("field_sum_v"), "lacks the variable 'field_sum_v'"),
    (lambda ds: ds.isel(block=[0]), "has 1 values along 'block', expected 10"),
    (lambda ds: ds.drop_attrs(), "has no attribute 'task'"),
    (lambda ds: ds.assign(n_inside=ds.n_inside.expand_dims(extra=2)),
     "has n_inside over ('extra', 'time'), expected ('time',)"),
])
def test_check_names_what_is_wrong(good, damage, message):
    tasks, tdir = good
    t = tasks[0]
    path = tdir / f"{t.name}.nc"
    assert check_task_file(path, t) is None
    _rewrite(path, damage)
    assert check_task_file(path, t).startswith(message)


def test_file_of_another_task_is_not_a_result(good):
    tasks, tdir = good
    shutil.copy(tdir / f"{tasks[1].name}.nc", tdir / f"{tasks[0].name}.nc")
    assert check_task_file(tdir / f"{tasks[0].name}.nc", tasks[0]) == \
        f"is the output of task {tasks[1].name!r}, expected {tasks[0].name!r}"


def test_check_of_a_real_task_file(tmp_path):
    """A file of the real writer (workflow.run.task, from a HopperResult of the real shapes, no
    simulation) passes the check; under another task's name it does not."""
    from helpers.synthetic import hopper_result
    from workflow.run.task import config_from_params, result_to_dataset, write_atomic

    study = load_study("studies/tiny.toml")
    t = study.tasks()[0]
    res = hopper_result(config_from_params(t.params))
    path = write_atomic(result_to_dataset(res, t.params, t.coords, t.name),
                        tmp_path / f"{t.name}.nc")
    assert check_task_file(path, t) is None
    assert check_task_file(path, study.tasks()[1]).startswith("is the output of task")


def test_move_aside_never_overwrites(tmp_path):
    a = tmp_path / "x.nc"
    a.write_text("1")
    first = move_aside(a)
    a.write_text("2")
    second = move_aside(a)
    assert first != second and first.read_text() == "1" and second.read_text() == "2"
    assert not a.exists()


def test_a_string_grid_coordinate_checks_out(tmp_path, make_study):
    """A study swept over a string field (the tangential-spring rule) writes task files that
    the check accepts, so a rerun skips them instead of moving them aside as corrupt."""
    study = load_study(make_study(grid='"contact.spring" = ["slip_line", "plane"]'))
    tdir = tmp_path / "tasks"
    tdir.mkdir()
    tasks = study.tasks()
    assert {t.coords["contact.spring"] for t in tasks} == {"slip_line", "plane"}
    for t in tasks:
        fake_task.run_task(t.params, tdir, t.name, coords=t.coords)
        assert check_task_file(tdir / f"{t.name}.nc", t) is None
    other = [t for t in tasks if t.coords["contact.spring"] == "plane"][0]
    bad = [t for t in tasks if t.coords["contact.spring"] == "slip_line"][0]
    problem = check_task_file(tdir / f"{bad.name}.nc", other)
    assert problem is not None                       # the check can still fail
