"""Replicas: analysis.pool on a cube with a replica dimension, an extra grid dimension and the
cube's non-numeric variables (task_name), and the figures drawn from such cubes."""
import numpy as np
import pytest
import xarray as xr

from helpers import fake_task
from helpers.synthetic import make_raw
from workflow import analysis, figures
from workflow.figures import data as figdata
from workflow.data.cube import build_cube
from workflow.study.study import load_study

R = 0.005


def _synthetic(n_rep=3):
    ds = make_raw(D=[8.0, 16.0], alpha=[60.0], extra={"contact.mu_s": [0.4, 0.8],
                                                       "replica": np.arange(n_rep)},
                  n_blocks=4, noise=0.05, n_r=6, n_z=10, seed=3,
                  flow=lambda D, a: analysis.beverloo_rate(D * R, 0.6, 1.4) + 0 * a)
    grid = ("D", "alpha", "contact.mu_s", "replica")
    shape = tuple(ds.sizes[d] for d in grid)
    ds["task_name"] = (grid, np.array([f"task-{i}" for i in range(int(np.prod(shape)))])
                       .reshape(shape))
    ds["task_done"] = (grid, np.ones(shape, dtype=np.int8))
    return ds


def test_pool_stacks_blocks_averages_numbers_and_drops_strings():
    ds = _synthetic(n_rep=3)
    pooled = analysis.pool(ds, "replica")
    assert "replica" not in pooled.dims
    assert pooled.sizes["block"] == 3 * ds.sizes["block"]
    assert pooled["block"].values.tolist() == list(range(12))
    assert "contact.mu_s" in pooled.dims                  # other grid dims are kept
    assert "task_name" not in pooled                      # strings are not averaged
    # sums and counts recombine exactly: the pooled blocks are the replicas' blocks
    for name in ("center_n", "center_sum_v", "wall_sum_v", "field_n"):
        np.testing.assert_allclose(pooled[name].sum("block"),
                                   ds[name].sum(("replica", "block")).transpose(
                                       *pooled[name].sum("block").dims))
    np.testing.assert_allclose(
        pooled["center_sum_v"].isel(block=slice(4, 8)),
        ds["center_sum_v"].isel(replica=1).transpose(*pooled["center_sum_v"].dims))
    xr.testing.assert_allclose(pooled["discharged_mass"],
                               ds["discharged_mass"].mean("replica"))
    assert float(pooled["task_done"].min()) == 1.0
    # and the derived variables follow: centre exponent 2 of the synthetic profiles
    out = analysis.derive(pooled)
    assert set(out["exponent_center"].dims) == {"D", "alpha", "contact.mu_s"}
    np.testing.assert_allclose(out["exponent_center"], 2.0, atol=0.1)
    assert analysis.pool(out, "absent") is out


def test_figures_of_a_synthetic_cube_with_replicas_and_strings(tmp_path):
    ds = _synthetic(n_rep=2)
    data, _, notes = figdata.figure_data(ds)
    assert "replica" not in data.dims and "contact.mu_s" not in data.dims
    assert "2 replicas pooled" in notes and "contact.mu_s = 0.4 (first of 2)" in notes
    paths = figures.make_figures(ds, tmp_path)
    assert [p.name for p in paths] == ["figure2.png", "figure3.png", "figure4.png",
                                       "flow_rate.png"]


@pytest.fixture
def merged_cube(tmp_path, make_study):
    """The cube merged from fake task files of a study with replicas and a swept mu_s."""
    study = load_study(make_study(grid='"contact.mu_s" = [0.8, 1.0]', top="replicas = 2"))
    out = tmp_path / "out"
    tdir = out / study.name / "tasks"
    tdir.mkdir(parents=True)
    for t in study.tasks():
        fake_task.run_task(t.params, tdir, t.name, coords=t.coords)
    return build_cube(study, out)


@pytest.mark.slow
def test_figures_of_a_merged_cube_with_replicas(merged_cube, tmp_path):
    cube = merged_cube
    assert cube["task_name"].dtype.kind in "UO" and "replica" in cube["task_name"].dims
    pooled = analysis.pool(cube, "replica")
    assert "task_name" not in pooled and "replica" not in pooled.dims
    assert pooled.sizes["block"] == 2 * cube.sizes["block"]
    paths = figures.make_figures(cube, tmp_path / "figs")
    assert {p.name for p in paths} == {"figure2.png", "figure3.png", "figure4.png",
                                       "flow_rate.png"}
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    _, _, notes = figdata.figure_data(cube)
    assert "2 replicas pooled" in notes and "contact.mu_s = 0.8 (first of 2)" in notes
