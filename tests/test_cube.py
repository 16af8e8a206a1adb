"""Merging per-task files (written by the fake task function, no dask) into the cube."""
from __future__ import annotations

import sys
import types

import numpy as np
import pytest
import xarray as xr

from helpers import fake_task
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
            assert np.isnan(v).all() and np.isnan(
                cube["discharged_mass"].sel(D=8.0, alpha=60.0)).all()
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


# ------------------------------------------------------------ the grid's columns line up
def _old_fractions(alpha, n=10):
    """The grid columns as task files before 2026-12-16 wrote them: the engine's phi edges
    divided by the wall's angle, a last digit apart from one angle to another."""
    edges = np.linspace(0.0, np.deg2rad(90.0 - alpha), n + 1)
    frac = edges / edges[-1]
    return frac, 0.5 * (frac[:-1] + frac[1:])


def _with_columns(path, alpha, column_of_all=0):
    """Give the task file at ``path`` a (block, rho, phi_frac) ``grid_n`` in the old
    fractions of ``alpha``, every sample in one column."""
    ds = xr.load_dataset(path)
    edges, centres = _old_fractions(alpha)
    n = np.zeros((ds.sizes["block"], ds.sizes["rho"], len(centres)))
    n[:, :, column_of_all] = 1.0
    ds = ds.assign_coords(phi_frac=("phi_frac", centres, {"bounds": "phi_frac_bnds"}))
    ds["phi_frac_bnds"] = (("phi_frac", "nv"), np.stack([edges[:-1], edges[1:]], -1))
    ds["grid_n"] = (("block", "rho", "phi_frac"), n)
    ds.to_netcdf(path)


def _two_angles(make_study):
    from conftest import TINY
    text = TINY.format(name="t", count=200, retries=1, grid="", top="")
    return load_study(make_study(text=text.replace("D = [6, 8]", "D = [8]")
                                 .replace("alpha = [60, 75]", "alpha = [45, 55]")))


def test_columns_a_last_digit_apart_merge_into_one(tmp_path, make_study):
    """Task files at 45 and 55 deg carry phi_frac values a last digit apart (0.05 against
    0.049999999999999996); the cube has 10 columns, not 17, and each task's samples stay in
    its first column (they used to land in two columns, and the grid's axis and wall
    profiles lost their neighbour columns)."""
    assert (_old_fractions(45.0)[1] != _old_fractions(55.0)[1]).sum() == 5
    study = _two_angles(make_study)
    out = tmp_path / "out"
    tasks = _write_tasks(study, out)
    for t in tasks:
        _with_columns(out / study.name / "tasks" / f"{t.name}.nc", t.coords["alpha"])
    cube = merge_tasks(study, out)
    assert cube.sizes["phi_frac"] == 10
    np.testing.assert_array_equal(cube["phi_frac"], np.round(0.05 + 0.1 * np.arange(10), 12))
    first = cube["grid_n"].isel(phi_frac=0)
    assert (first == 1.0).all() and (cube["grid_n"].isel(phi_frac=slice(1, None)) == 0).all()
    assert np.isfinite(cube["phi_frac_bnds"]).all()


def test_the_task_file_writes_the_same_columns_for_every_angle():
    from sim.hopper import HopperConfig
    from helpers.synthetic import hopper_result
    from workflow.run.task import result_to_dataset
    got = set()
    for alpha in (45.0, 55.0, 65.0, 85.0):
        cfg = HopperConfig(n_grains=10, alpha_deg=alpha)
        res = hopper_result(cfg, nphi=10, phi_edges=np.linspace(0, np.deg2rad(90 - alpha), 11))
        ds = result_to_dataset(res, {"hopper.alpha": alpha})
        got.add(tuple(ds["phi_frac"].values.tolist()))
        np.testing.assert_array_equal(ds["phi_frac_bnds"].values[:, 0], np.linspace(0, 1, 11)[:-1])
    assert len(got) == 1


def test_a_cube_whose_columns_did_not_line_up_is_stale(tmp_path, make_study):
    import os
    from workflow.data.cube import cube_is_stale
    study = _two_angles(make_study)
    out = tmp_path / "out"
    tasks = _write_tasks(study, out)
    assert cube_is_stale(study, out) == "it does not exist"
    build_cube(study, out, derive=False)
    assert cube_is_stale(study, out) == ""
    # a cube merged before the fix: its phi_frac holds near-equal values
    path = cube_path(study, out)
    bad = xr.load_dataset(path).assign_coords(phi_frac=("phi_frac", [0.05, 0.05 + 1e-17 + 6e-17]))
    bad.to_netcdf(path)
    later = path.stat().st_mtime
    for t in tasks:
        os.utime(out / study.name / "tasks" / f"{t.name}.nc", (later - 10, later - 10))
    assert "phi_frac columns did not line up" in cube_is_stale(study, out)
    # a task file newer than the cube
    build_cube(study, out, derive=False)
    t = out / study.name / "tasks" / f"{tasks[0].name}.nc"
    os.utime(t, (path.stat().st_mtime + 10,) * 2)
    assert "newer" in cube_is_stale(study, out)


def test_hopper_analyze_merges_a_stale_cube_again(tmp_path, make_study, capsys):
    """A cube merged before the columns lined up (17 near-equal phi_frac values) is not read
    as it is: the CLI merges the task files again and says why."""
    from workflow.cli import _cube
    study = _two_angles(make_study)
    out = tmp_path / "out"
    tasks = _write_tasks(study, out)
    for t in tasks:
        _with_columns(out / study.name / "tasks" / f"{t.name}.nc", t.coords["alpha"])
    good = build_cube(study, out, derive=False)
    path = cube_path(study, out)
    bad = good.reindex(phi_frac=np.sort(np.r_[good["phi_frac"].values, 0.05 - 6e-18]))
    bad.to_netcdf(path)
    assert xr.open_dataset(path).sizes["phi_frac"] == 11
    cube = _cube(study, str(out))
    assert "did not line up" in capsys.readouterr().err
    assert cube.sizes["phi_frac"] == 10 and xr.open_dataset(path).sizes["phi_frac"] == 10
