"""Merging per-task files (written by the fake task function, no dask) into the cube."""
from __future__ import annotations

import sys
import types

import numpy as np
import pytest
import xarray as xr

import fake_task
from workflow.data.cube import CubeError, build_cube, cube_path, merge_tasks, open_cube
from workflow.study.study import load_study


def _write_tasks(study, out, which=None, fn=fake_task.run_task):
    tdir = out / study.name / "tasks"
    tdir.mkdir(parents=True, exist_ok=True)
    tasks = study.tasks()
    for i, t in enumerate(tasks):
        if which is None or i in which:
            if fn is fake_task.run_task_no_coords:
                fn(t.params, tdir, t.name)
            else:
                fn(t.params, tdir, t.name, coords=t.coords)
    return tasks


def test_partial_study_merges_into_a_cube_with_missing_marked(tmp_path, make_study):
    study = load_study(make_study())
    out = tmp_path / "out"
    tasks = _write_tasks(study, out, which={0, 1, 3})      # D6_alpha60, D6_alpha75, D8_alpha75
    cube = build_cube(study, out, derive=False)
    assert list(cube["task_done"].dims) == ["D", "alpha"]
    assert cube["D"].values.tolist() == [6.0, 8.0] and cube["alpha"].values.tolist() == [60.0, 75.0]
    assert cube["D"].attrs["units"] == "1" and cube["alpha"].attrs["units"] == "degree"
    for d in ("block", "rho", "r", "z", "component", "time"):
        assert d in cube.dims
    assert cube["task_done"].values.tolist() == [[1, 1], [0, 1]]
    assert cube["task_done"].dtype.kind == "i"
    assert cube["task_name"].sel(D=8.0, alpha=60.0).item() == tasks[2].name
    for t in tasks:
        v = cube["center_sum_v"].sel(D=t.coords["D"], alpha=t.coords["alpha"])
        if t is tasks[2]:
            assert np.isnan(v).all() and np.isnan(cube["discharged_mass"].sel(D=8.0, alpha=60.0)).all()
        else:
            assert float(v.isel(block=0, rho=0, component=0)) == fake_task.expected_value(t.params)
    assert cube["rho_bnds"].dims == ("rho", "nv")          # bounds are not spread over the grid
    # the bin grids differ (D = 6: 4 rho bins, D = 8: 5): the cube has the union, and a
    # finished task has zero samples (not NaN) in the bins it does not have
    assert cube["center_n"].dims == ("D", "alpha", "block", "rho")
    assert cube["field_sum_v"].dims == ("D", "alpha", "block", "r", "z", "component")
    assert cube.sizes["rho"] == 5 and not np.isnan(cube["rho_bnds"]).any()
    assert cube["rho_bnds"].values[-1].tolist() == pytest.approx([0.04, 0.05])
    assert (cube["center_n"].sel(D=6.0).isel(rho=-1) == 0).all()
    assert (cube["center_n"].sel(D=8.0, alpha=75.0) == 10).all()
    assert cube.attrs["hopper_tasks_done"] == 3 and cube.attrs["hopper_tasks_total"] == 4
    assert cube.attrs["grains.count"] == 200 and "hopper.D" not in cube.attrs
    assert cube.attrs["Conventions"] == "CF-1.10"
    # written atomically, opens with plain xarray, equal to what was returned
    path = cube_path(study, out)
    assert path.exists() and not list(path.parent.glob("*.tmp"))
    again = xr.open_dataset(path)
    xr.testing.assert_identical(again.load(), open_cube(path))
    xr.testing.assert_allclose(again["center_sum_v"], cube["center_sum_v"])


def test_complete_study_and_files_without_grid_dims(tmp_path, make_study):
    study = load_study(make_study())
    _write_tasks(study, tmp_path / "a")
    a = merge_tasks(study, tmp_path / "a")
    b_out = tmp_path / "b"
    _write_tasks(study, b_out, fn=fake_task.run_task_no_coords)
    b = merge_tasks(study, b_out)
    assert int(a["task_done"].sum()) == 4 and a["center_n"].dtype.kind == "i"
    xr.testing.assert_identical(a.drop_attrs(), b.drop_attrs())


def test_dotted_dimension_and_replicas(tmp_path, make_study):
    p = make_study(grid='"contact.mu_s" = [0.8, 1.0]', top="replicas = 2")
    study = load_study(p)
    assert study.dims == ["D", "alpha", "contact.mu_s", "replica"]
    out = tmp_path / "out"
    tasks = _write_tasks(study, out, which=set(range(15)))  # all but the last of 16
    cube = build_cube(study, out, derive=False)
    assert cube["task_done"].dims == ("D", "alpha", "contact.mu_s", "replica")
    assert cube["task_done"].shape == (2, 2, 2, 2) and int(cube["task_done"].sum()) == 15
    assert cube["replica"].values.tolist() == [0, 1]
    last = tasks[-1].coords
    assert int(cube["task_done"].sel(last)) == 0
    t = tasks[5]
    assert float(cube["center_sum_v"].sel(t.coords).isel(block=0, rho=0, component=0)) == \
        fake_task.expected_value(t.params)
    again = xr.open_dataset(cube_path(study, out))
    assert "contact.mu_s" in again.dims and again["contact.mu_s"].values.tolist() == [0.8, 1.0]


def test_no_outputs_and_mismatched_files_are_errors(tmp_path, make_study):
    study = load_study(make_study())
    out = tmp_path / "out"
    with pytest.raises(CubeError, match=r"no task outputs of study 't' yet \(0 of 4 done\)"):
        build_cube(study, out, derive=False)
    tasks = study.tasks()
    tdir = out / "t" / "tasks"
    tdir.mkdir(parents=True)
    fake_task.run_task(tasks[1].params, tdir, tasks[0].name, coords=tasks[1].coords)
    with pytest.raises(CubeError, match="expected the coordinate alpha = 60.0"):
        merge_tasks(study, out)
    (tdir / f"{tasks[0].name}.nc").write_text("not netcdf")
    with pytest.raises(CubeError, match="cannot be read as NetCDF"):
        merge_tasks(study, out)


def test_derive_is_called_and_its_absence_is_a_clear_error(tmp_path, make_study, monkeypatch):
    study = load_study(make_study())
    out = tmp_path / "out"
    _write_tasks(study, out, which={0})
    fake = types.ModuleType("workflow.analysis")
    fake.derive = lambda cube: cube.assign(flow_rate=cube["task_done"] * 2.0)
    monkeypatch.setitem(sys.modules, "workflow.analysis", fake)
    cube = build_cube(study, out)
    assert "flow_rate" in xr.open_dataset(cube_path(study, out))
    assert float(cube["flow_rate"].sel(D=6.0, alpha=60.0)) == 2.0
    monkeypatch.setitem(sys.modules, "workflow.analysis", None)   # import fails
    cube_path(study, out).unlink()
    with pytest.raises(CubeError, match=r"workflow.analysis: derive\(\) is not available"):
        build_cube(study, out)
    assert not cube_path(study, out).exists()


def test_an_infinite_grid_value_finds_its_task(tmp_path, make_study):
    """wall.spring_memory = [0.01, inf]: each task lands on its own point (inf - inf is NaN:
    the matching of a task to its grid point must stay exact there)."""
    study = load_study(make_study(grid='"wall.spring_memory" = [0.01, inf]'))
    out = tmp_path / "out"
    tasks = _write_tasks(study, out)
    cube = build_cube(study, out, derive=False)
    assert cube["wall.spring_memory"].values.tolist() == [0.01, float("inf")]
    assert int(cube["task_done"].sum()) == len(tasks)
    for t in tasks:
        assert str(cube["task_name"].sel(t.coords).values) == t.name
