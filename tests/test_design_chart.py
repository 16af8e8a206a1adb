"""The design chart: the I_LMF regime rule on synthetic profiles, Jenike's boundary, and the
chart, its table and its window panels from a tiny real cube (alpha x wall.mu_d)."""
import math

import numpy as np
import pytest
import xarray as xr

from workflow.analysis import design_chart as dc
from workflow.analysis.regime import Regime
from workflow.cli import main

RHO = np.linspace(0.05, 0.3, 14)


@pytest.mark.parametrize("profile,want", [
    # the paper's D <= 12R: rising to 1
    (0.8 + 0.2 * (RHO - RHO[0]) / (RHO[-1] - RHO[0]), Regime.MASS_FLOW),
    (np.full(RHO.size, 0.95), Regime.MASS_FLOW),                        # flat and high
    (np.full(RHO.size, 0.65), Regime.FUNNEL_FLOW_PRECURSOR),    # the paper's D = 24R: flat, low
    (0.8 - 0.5 * (RHO - RHO[0]) / (RHO[-1] - RHO[0]), Regime.FUNNEL_FLOW_PRECURSOR),  # falling
    (np.where(RHO > 0.2, 0.15, 0.7), Regime.FUNNEL_FLOW),       # stagnant wall up the hopper
    (np.r_[np.full(12, np.nan), 0.9, 0.9], Regime.UNDETERMINED),        # too few bins
])
def test_regime_rule_on_synthetic_profiles(profile, want):
    v = np.asarray(profile, float)
    ok = v[np.isfinite(v)]
    low, top = (ok[:3].mean(), ok[-3:].mean()) if ok.size >= 3 else (np.nan, np.nan)
    assert dc._regime_1d(v, low, top) == want


def test_regime_rule_is_robust_to_one_noisy_bin():
    v = np.full(RHO.size, 0.9)
    v[6] = 0.2                         # one bin below 0.3: its 3-bin running mean is not
    assert dc._regime_1d(v, 0.9, 0.9) == Regime.MASS_FLOW


def test_jenike_boundary():
    d = 35.0
    s = math.sin(math.radians(d))
    smooth = 90 - 0.5 * math.degrees(math.acos((1 - s) / (2 * s)))  # a frictionless wall
    assert dc.jenike_half_angle(0.0, d) == pytest.approx(smooth)
    theta = dc.jenike_half_angle(np.array([0.1, 0.3, 0.5]), d)
    assert np.all(np.diff(theta) < 0)                               # more friction: steeper
    assert np.isnan(dc.jenike_half_angle(math.tan(math.radians(40.0)), d))  # phi_x > delta


@pytest.mark.slow
def test_chart_from_a_tiny_real_cube(tmp_path):
    study = tmp_path / "chart.toml"
    study.write_text('name = "chart"\nseed = 3\n[grid]\nD = [8]\nalpha = [60, 75]\n'
                     '"wall.mu_d" = [0.2, 0.6]\n[grains]\ncount = 200\n'
                     '[protocol]\nsettle_time = 0.02\nduration = 0.05\n'
                     'reinsert_interval = 0.01\naverage_start = 0.01\n'
                     '[bins]\nblocks = 2\n[execution]\nworkers = 2\n')
    assert main(["run", str(study), "--output", str(tmp_path / "out")]) == 0
    root = tmp_path / "out" / "chart"
    png = root / "figures" / "design_chart.png"
    assert png.stat().st_size > 20_000
    table = (root / "tables" / "design_chart.md").read_text()
    assert table.count("\n| 60 |") + table.count("\n| 75 |") == 4
    cube = xr.open_dataset(root / "cube.nc")
    chart = dc.chart_data(cube)
    assert chart["I_MF"].dims == ("window", "alpha", "wall.mu_d")
    assert chart["window"].values.tolist() == ["default", "lower half", "upper half"]
    # the default window's I_MF is the cube's (grid profiles)
    assert np.allclose(chart["I_MF"].sel(window="default").squeeze(),
                       cube["I_MF"].sel(profile="grid").squeeze(), equal_nan=True)
    assert set(np.unique(chart["ilmf_regime"].values)) <= set(Regime)
    assert chart["ilmf_regime"].attrs["flag_meanings"] == (
        "undetermined funnel_flow mass_flow funnel-flow_precursor")
