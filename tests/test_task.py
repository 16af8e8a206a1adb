"""One real task end to end: parameters → engine → NetCDF, read back with plain xarray."""
import numpy as np
import pytest
import xarray as xr

from sim.hopper import HopperRun
from workflow.study.study import load_study
import workflow.run.task
from workflow.run.task import CODE_COMMIT, config_from_params, run_task

STUDY = "studies/tiny.toml"


@pytest.fixture(scope="module")
def two_tasks(tmp_path_factory):
    out = tmp_path_factory.mktemp("tasks")
    tasks = load_study(STUDY).tasks()[:2]
    with pytest.MonkeyPatch.context() as mp:
        # the checkout "changes" while the tasks run: the files must keep the loaded commit
        mp.setattr(workflow.run.task, "_git_commit", lambda: "changed-during-the-run")
        paths = [run_task(t.params, out, t.name, coords=t.coords) for t in tasks]
    return tasks, paths


def test_task_file_round_trips(two_tasks):
    tasks, paths = two_tasks
    t, path = tasks[0], paths[0]
    assert path.name == f"{t.name}.nc" and not path.with_suffix(".ckpt").exists()
    ds = xr.open_dataset(path)
    direct = HopperRun(config_from_params(t.params)).run()
    # the same parameters and seed give the same numbers, and the file holds them exactly
    assert np.array_equal(ds["discharged_mass"].values.ravel(), direct.discharged_mass)
    assert np.array_equal(ds["wall_sum_v"].values[0, 0], direct.wall_sum_v)
    assert np.array_equal(ds["field_n"].values[0, 0], direct.field_n)
    # CF metadata and provenance
    assert ds.attrs["Conventions"] == "CF-1.10"
    for key in ("title", "source", "references", "history", "git_commit", "numba_version",
                "wall_time_s", "particle_steps_per_s", "kinetic_energy_at_opening_J"):
        assert key in ds.attrs, key
    assert ds.attrs["git_commit"] == CODE_COMMIT != "changed-during-the-run"
    assert ds.attrs["seed"] == t.params["seed"]
    assert ds.attrs["hopper.D"] == t.params["hopper.D"]
    # the engine's share of each phase (hopper bench compares with the flow's throughput)
    for phase in ("settle", "flow"):
        assert 0.0 < ds.attrs[f"{phase}_engine_fraction"] <= 1.0, phase
        assert ds.attrs[f"{phase}_steps_per_rebuild"] >= 1.0, phase
        assert ds.attrs[f"{phase}_particle_steps_per_s"] > 0, phase
    for v in ds.data_vars:             # bounds inherit the units of their coordinate (CF)
        assert "units" in ds[v].attrs or v.endswith("_bnds"), v
    assert ds["rho"].attrs["bounds"] == "rho_bnds" and ds["rho_bnds"].dims == ("rho", "nv")
    assert ds["wall_sum_v"].attrs["units"] == "m s-1"
    assert list(ds["component"].values) == ["rho", "phi", "theta"]
    assert ds.sizes["D"] == 1 and ds.sizes["alpha"] == 1


def test_task_files_combine_by_coords(two_tasks):
    tasks, paths = two_tasks
    cube = xr.combine_by_coords([xr.open_dataset(p) for p in paths], join="outer",
                                data_vars="all", combine_attrs="drop_conflicts")
    dims = set(tasks[0].coords)
    assert dims <= set(cube.dims)
    assert cube.sizes["alpha"] * cube.sizes["D"] == 2
    assert cube["wall_n"].sum() > 0


def test_phase_timing_attrs():
    from workflow.run.task import phase_timing_attrs
    attrs = phase_timing_attrs({"settle": {"steps": 1000, "wall_s": 2.0, "engine_s": 1.5,
                                           "rebuilds": 0},
                                "flow": {"steps": 500, "wall_s": 1.0, "engine_s": 0.9,
                                         "rebuilds": 20}}, n_grains=300)
    assert attrs["settle_particle_steps_per_s"] == pytest.approx(300 * 1000 / 2.0)
    assert attrs["settle_engine_fraction"] == pytest.approx(0.75)
    assert "settle_steps_per_rebuild" not in attrs           # no rebuild: no figure, not 1000
    assert attrs["flow_steps_per_rebuild"] == pytest.approx(25.0)
    assert phase_timing_attrs({"flow": {"steps": 0, "wall_s": 0.0, "engine_s": 0.0,
                                        "rebuilds": 0}}, 300) == {}
