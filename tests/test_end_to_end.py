"""The user's main path with the real engine: `hopper run` on the tiny study, through a local
dask cluster, to the cube, the tables and the figures; a second run reuses everything."""

import numpy as np

import sim.simulation
import pytest
import xarray as xr

import workflow  # noqa: F401  (registers the accessor)
from workflow.cli import main
from conftest import copy_tiny_outputs

STUDY = "studies/tiny.toml"
pytestmark = pytest.mark.slow         # the real engine through dask: about 20 s


@pytest.fixture(scope="module")
def tiny_run(tiny_outputs, tmp_path_factory):
    """A copy of the session's tiny run (conftest.tiny_outputs): these tests run it again."""
    return copy_tiny_outputs(tiny_outputs, tmp_path_factory.mktemp("outputs")), tiny_outputs[1]


def test_run_produces_cube_tables_and_figures(tiny_run):
    root, rc = tiny_run
    assert rc == 0
    cube = xr.open_dataset(root / "cube.nc")
    assert set(cube["v_center"].dims) == {"profile", "D", "alpha", "rho"}
    assert cube["profile"].values.tolist() == ["grid", "band"]
    for name in ("I_LMF", "I_MF", "exponent_center", "exponent_wall"):
        assert "profile" in cube[name].dims, name
    # both definitions round-trip: the cube's profiles equal those derived from each task file
    from workflow import analysis
    for f in sorted((root / "tasks").glob("*.nc")):
        task = analysis.derive(xr.load_dataset(f))
        at = {"D": float(task["D"].values[0]), "alpha": float(task["alpha"].values[0])}
        for prof in ("grid", "band"):
            a = cube["v_center"].sel(at).sel(profile=prof).dropna("rho")
            b = task["v_center"].sel(profile=prof).squeeze(drop=True).sel(rho=a["rho"])
            assert a.size > 3 and np.allclose(a.values, b.values, rtol=1e-12), (f.name, prof)
    assert cube.sizes["D"] == 2 and cube.sizes["alpha"] == 2
    assert int(cube["task_done"].sum()) == 4
    for name in ("v_center", "v_wall", "n_center", "n_wall", "speed_field", "I_LMF", "I_MF",
                 "exponent_center", "exponent_wall", "exponent_center_err", "flow_rate",
                 "flow_rate_err"):
        assert name in cube, name
    # the grains flow out of every hopper of the grid
    assert np.all(cube["flow_rate"].values > 0)
    # I_LMF is the ratio of the profiles the cube holds
    ratio = (cube.v_wall / cube.v_center).values
    assert np.allclose(cube.I_LMF.values[np.isfinite(ratio)], ratio[np.isfinite(ratio)])
    for f in ("figure1.png", "figure2.png", "flow_rate.png", "wall_friction.png"):
        assert (root / "figures" / f).stat().st_size > 10_000, f
    # 200 grains make a bed a few grains deep: dilute (solid fraction about 0.1) in every case,
    # so no case has a default window, and figures 3, 4 and the convergence are left out
    notes = cube["window_note"].values.astype(str).ravel()
    assert all(n.startswith("dilute: no dense window") for n in notes), notes
    assert np.isnan(cube["I_MF"].values).all()
    for f in ("figure3.png", "figure4.png", "convergence.png"):
        assert not (root / "figures" / f).exists(), f
    for t in ("exponents", "imf", "flow_rate"):
        assert (root / "tables" / f"{t}.csv").exists() and (root / "tables" / f"{t}.md").exists()
    assert (root / "study.toml").exists()
    assert not list((root / "tasks").glob("*.ckpt"))     # checkpoints are removed when done
    for f in (root / "tasks").glob("*.nc"):              # Gear at 1e-6 s: a validated step
        attrs = xr.open_dataset(f).attrs
        assert attrs["step_warning"] == ""
        # the neighbour list's settings: the default skin (0.2 R) and look-ahead
        assert np.isclose(attrs["engine_skin_m"], 0.2 * attrs["grains.radius"], rtol=0.02)
        assert attrs["engine_skin_lookahead_steps"] == sim.simulation.DEFAULT_SKIN_LOOKAHEAD


def test_second_run_reuses_every_task(tiny_run, capsys):
    root, _ = tiny_run
    before = {p.name: p.stat().st_mtime_ns for p in (root / "tasks").glob("*.nc")}
    assert len(before) == 4
    rc = main(["run", STUDY, "--output", str(root.parent), "--workers", "1"])
    assert rc == 0
    after = {p.name: p.stat().st_mtime_ns for p in (root / "tasks").glob("*.nc")}
    assert after == before                               # nothing ran again, nothing rewritten
    out, err = capsys.readouterr()
    assert "0 ran, 4 skipped" in out
    # the one figure the tiny grid cannot give is named, with the reason
    assert "hopper: design_chart.png not drawn: the grid does not sweep both alpha" in err


def test_export_writes_every_real_task_for_paraview(tiny_run):
    """`hopper export` on the real tasks: the grains (200, at the end of the run) and the
    speed map read back as the task files and the analysis hold them."""
    pytest.importorskip("pyevtk", reason="the optional 'vtk' extra (pyevtk) is not installed")
    from helpers.vtkread import read_vtk_xml
    from workflow import analysis

    root, _ = tiny_run
    assert main(["export", STUDY, "--output", str(root.parent)]) == 0
    tasks = sorted((root / "tasks").glob("*.nc"))
    assert len(list((root / "export").iterdir())) == 2 * len(tasks) == 8
    for f in tasks:
        ds = xr.load_dataset(f).squeeze(drop=True)
        _, grains = read_vtk_xml(root / "export" / f"{f.stem}.grains.vtu")
        assert grains["Points/points"].shape == (200, 3)
        assert np.array_equal(grains["Points/points"], ds["final_position"].values)
        assert np.array_equal(grains["PointData/velocity"], ds["final_velocity"].values)
        _, field = read_vtk_xml(root / "export" / f"{f.stem}.field.vtr")
        speed = analysis.speed_field(ds)["speed_field"].transpose("r", "z")
        got = field["CellData/speed_field"].reshape(ds.sizes["z"], ds.sizes["r"]).T
        assert np.array_equal(got, speed.values, equal_nan=True)
        assert np.isfinite(got).sum() > 10
