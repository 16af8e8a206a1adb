"""The paper's profile definition: the (rho, phi) grid, its axis and wall columns and the
neighbour averaging, against hand computations; both definitions side by side."""
import numpy as np
import pytest
import xarray as xr

from workflow import analysis


def _grid_dataset(n, sv, band=True):
    """A raw dataset with only grid sums (n: (B, NRHO, NPHI), sv: (..., 3)) and, optionally,
    band sums that are twice as fast everywhere."""
    B, nrho, nphi = n.shape
    rho = 0.01 * (np.arange(nrho) + 0.5)
    data = {"grid_n": (("block", "rho", "phi_frac"), n),
            "grid_sum_v": (("block", "rho", "phi_frac", "component"), sv)}
    if band:
        for b in ("center", "wall"):
            data[f"{b}_n"] = (("block", "rho"), np.ones((B, nrho)))
            data[f"{b}_sum_v"] = (("block", "rho", "component"),
                                  np.stack([2 * np.ones((B, nrho)), np.zeros((B, nrho)),
                                            np.zeros((B, nrho))], -1))
    return xr.Dataset(data, coords={"block": np.arange(B), "rho": rho,
                                    "phi_frac": (np.arange(nphi) + 0.5) / nphi,
                                    "component": ["rho", "phi", "theta"]})


def _hand_column(n, sv, col):
    """Slow reference: each rho bin's cell pooled with its neighbours (3 x 3, clipped)."""
    B, nrho, nphi = n.shape
    cols = [c for c in (col - 1, col, col + 1) if 0 <= c < nphi]
    N = np.zeros((B, nrho))
    S = np.zeros((B, nrho, 3))
    for k in range(nrho):
        ks = [q for q in (k - 1, k, k + 1) if 0 <= q < nrho]
        for q in ks:
            for c in cols:
                N[:, k] += n[:, q, c]
                S[:, k] += sv[:, q, c]
    return N, S


def test_axis_and_wall_columns_pool_their_neighbours():
    rng = np.random.default_rng(3)
    n = rng.integers(0, 5, (2, 6, 4)).astype(float)
    sv = rng.normal(0, 1, (2, 6, 4, 3)) * n[..., None]
    ds = _grid_dataset(n, sv, band=False)
    for band, col in (("center", 0), ("wall", 3)):
        N, S = analysis.grid_column_sums(ds, band)
        Nh, Sh = _hand_column(n, sv, col)
        assert np.allclose(N.transpose("block", "rho").values, Nh)
        assert np.allclose(S.transpose("block", "rho", "component").values, Sh)


def test_derive_gives_both_definitions():
    """Grid cells with speed 1 in the axis and wall columns' neighbourhoods; the bands have 2:
    v_center and v_wall are 1 for "grid" and 2 for "band", exactly."""
    B, nrho, nphi = 3, 12, 5
    n = np.ones((B, nrho, nphi))
    sv = np.zeros((B, nrho, nphi, 3))
    sv[..., 0] = 1.0
    sv[:, :, 2, 0] = 50.0              # the middle column is not a neighbour of either edge
    out = analysis.derive(_grid_dataset(n, sv))
    assert out["v_center"].dims[0] == "profile"
    assert out["profile"].values.tolist() == ["grid", "band"]
    for name, want in (("v_center", 1.0), ("v_wall", 1.0)):
        assert np.allclose(out[name].sel(profile="grid"), want)
        assert np.allclose(out[name].sel(profile="band"), 2.0)
    assert np.allclose(out["I_LMF"].sel(profile="grid"), 1.0)
    assert set(out["I_MF"].dims) == {"profile"}


def test_middle_column_reaches_the_edges_with_three_columns():
    """With 3 columns the middle one neighbours both edges: a fast middle column raises both
    profiles by the hand-computed pooled mean."""
    n = np.ones((2, 4, 3))
    sv = np.zeros((2, 4, 3, 3))
    sv[:, :, 1, 0] = 3.0
    N, S = analysis.grid_column_sums(_grid_dataset(n, sv, band=False), "wall")
    mean = (S.sel(component="rho") / N).values
    # inner rho bins pool 3 x 2 cells, 3 of them at speed 3: mean 1.5
    assert np.allclose(mean[:, 1:-1], 1.5)


def test_mean_speed_view_uses_the_speed_sums():
    n = np.ones((2, 5, 3))
    sv = np.zeros((2, 5, 3, 3))
    sv[..., 0] = 1.0
    sv[..., 1] = -1.0                    # |<v>| = sqrt(2)
    ds = _grid_dataset(n, sv)
    ds["grid_sum_speed"] = (("block", "rho", "phi_frac"), np.full((2, 5, 3), 3.0))
    ds["center_sum_speed"] = (("block", "rho"), np.full((2, 5), 4.0))
    ds["wall_sum_speed"] = (("block", "rho"), np.full((2, 5), 5.0))
    vec = analysis.derive(ds)
    spd = analysis.derive(analysis.mean_speed_view(ds))
    assert np.allclose(vec["v_center"].sel(profile="grid"), np.sqrt(2.0))
    assert np.allclose(spd["v_center"].sel(profile="grid"), 3.0)
    assert np.allclose(spd["v_center"].sel(profile="band"), 4.0)
    assert np.allclose(spd["v_wall"].sel(profile="band"), 5.0)
    with pytest.raises(KeyError, match="speed"):
        analysis.mean_speed_view(ds.drop_vars("grid_sum_speed"))


def _drifting_wall(B=5, nrho=12, nphi=5):
    """A grid dataset of B blocks over 0.5-3 s whose wall columns move at w_b = 0.4 + 0.1 b
    and whose axis columns at 1 (m/s); returns it and w."""
    w = 0.4 + 0.1 * np.arange(B)
    n = np.ones((B, nrho, nphi))
    sv = np.zeros((B, nrho, nphi, 3))
    sv[:, :, :2, 0] = 1.0
    sv[:, :, 3:, 0] = w[:, None, None]
    ds = _grid_dataset(n, sv)
    ds.attrs.update({"protocol.average_start": 0.5, "protocol.duration": 3.0})
    return ds, w


def test_block_series_follows_a_drift_per_block_and_for_growing_windows():
    """The wall speed drifts block by block, w_b = 0.4 + 0.1 b, the axis stays at 1: the
    per-block I_MF is w_b, the growing-window I_MF is the mean of w_0..w_b (equal counts)."""
    from workflow.analysis.convergence import block_series, stationary_from
    ds, w = _drifting_wall()
    B = len(w)
    out = block_series(ds, 0.02, 0.1).sel(profile="grid")
    assert np.allclose(out["I_MF_block"], w)
    assert np.allclose(out["I_MF_growing"], np.cumsum(w) / np.arange(1, B + 1))
    assert np.allclose(out["t_mid"], [0.75, 1.25, 1.75, 2.25, 2.75])
    assert np.allclose(out["t_end"], [1.0, 1.5, 2.0, 2.5, 3.0])
    assert np.allclose(out["I_LMF_top_block"], w)
    # a drift is never "stationary" within 0.01; a constant series is from its first block
    assert np.isnan(stationary_from(out["I_MF_block"], 0.01))
    flat = out["I_MF_block"] * 0 + 0.7
    assert stationary_from(flat, 0.01) == 0.75


def test_halves_pool_each_half_of_the_blocks_over_the_whole_runs_window():
    """w_b = 0.4 + 0.1 b over 5 blocks: the first half is blocks 0, 1 (I_MF 0.45), the second
    2..4 (I_MF 0.7); the split falls at the end of block 1; fewer than two blocks is an
    error."""
    from workflow.analysis.convergence import halves
    ds, w = _drifting_wall()
    first, second, times = halves(ds, 0.02, 0.1)
    assert np.allclose(first["I_MF"].sel(profile="grid"), 0.45)
    assert np.allclose(second["I_MF"].sel(profile="grid"), 0.7)
    assert times == pytest.approx((0.5, 1.5, 3.0))
    with pytest.raises(ValueError, match="two time blocks"):
        halves(ds.isel(block=[0]), 0.02, 0.1)
