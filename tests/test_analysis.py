"""Tests of workflow.analysis, workflow.data.accessor and workflow.report.tables on synthetic
cubes."""

import csv
import itertools

import numpy as np
import pytest
import xarray as xr

from helpers.synthetic import make_raw, power_law
from workflow import analysis
from workflow.analysis import format_value_err
import workflow.data.accessor  # noqa: F401  (registers ds.hopper)
from workflow.analysis.speeds import speed_of_sums
from workflow.report.tables import write_tables

R = 0.005


def close(actual, desired, rtol=1e-7, atol=0.0):
    """assert_allclose after broadcasting labelled arrays against each other."""
    if isinstance(actual, xr.DataArray) and isinstance(desired, xr.DataArray):
        actual, desired = xr.broadcast(actual, desired)
        desired = desired.transpose(*actual.dims)
    np.testing.assert_allclose(np.asarray(actual, float), np.asarray(desired, float),
                               rtol=rtol, atol=atol)


def small(**kw):
    """A synthetic raw dataset with a tiny meridional grid (fast)."""
    kw.setdefault("n_r", 4)
    kw.setdefault("n_z", 4)
    kw.setdefault("duration", 2.0)
    return make_raw(**kw)


# --------------------------------------------------------------------------- profiles
def test_profile_is_modulus_of_mean_vector_and_exact():
    ds = small(v_center=power_law(0.05, 2.0), v_wall=power_law(0.03, 1.7), angle_deg=35.0)
    prof = analysis.profiles(ds)
    rho = ds["rho"]
    close(prof["v_center"], 0.05 * (rho / 0.1) ** -2.0, rtol=1e-12)
    close(prof["v_wall"], 0.03 * (rho / 0.1) ** -1.7, rtol=1e-12)
    assert float(prof["n_center"].isel(D=0, alpha=0, rho=0)) == 10 * 40


def test_modulus_of_mean_not_mean_of_moduli():
    """Two blocks with opposite velocities: the time-averaged vector is zero."""
    ds = small(n_blocks=2)
    ds["center_sum_v"][dict(block=1)] = -ds["center_sum_v"][dict(block=0)]
    prof = analysis.profiles(ds)
    close(prof["v_center"], 0.0, atol=1e-15)


def test_empty_bins_are_nan_and_counts_zero():
    ds = small(rho_top=lambda D, a: 0.15 + 0 * D * a)
    prof = analysis.profiles(ds)
    above = prof.sel(rho=slice(0.16, None))
    assert above["v_center"].isnull().all() and above["v_wall"].isnull().all()
    assert (above["n_center"] == 0).all()
    assert prof["v_center"].sel(rho=slice(None, 0.15)).notnull().all()


def test_batch_means_error_by_hand():
    ds = small(noise=0.2, seed=3)
    prof = analysis.profiles(ds)
    n = ds["center_n"].isel(D=0, alpha=0, rho=5).values
    s = ds["center_sum_v"].isel(D=0, alpha=0, rho=5).values
    per_block = np.linalg.norm(s / n[:, None], axis=1)
    expected = per_block.std(ddof=1) / np.sqrt(per_block.size)
    assert float(prof["v_center_err"].isel(D=0, alpha=0, rho=5)) == pytest.approx(expected,
                                                                                rel=1e-12)


def test_error_nan_with_fewer_than_two_blocks():
    ds = small(noise=0.1, n_blocks=4, empty_blocks=3)
    prof = analysis.profiles(ds)
    assert prof["v_center"].notnull().all()
    assert prof["v_center_err"].isnull().all()
    ds2 = small(noise=0.1, n_blocks=4, empty_blocks=2)
    assert analysis.profiles(ds2)["v_center_err"].notnull().all()


def test_nan_padding_of_an_outer_join_reads_as_empty():
    ds = small(D=[6.0, 8.0])
    padded = ds.copy()
    for v in ("center_n", "center_sum_v", "wall_n", "wall_sum_v"):
        padded[v] = padded[v].where(padded["rho"] < 0.2)
    prof = analysis.profiles(padded)
    assert prof["v_center"].sel(rho=slice(0.2, None)).isnull().all()
    close(prof["v_center"].sel(rho=slice(None, 0.19)),
                               analysis.profiles(ds)["v_center"].sel(rho=slice(None, 0.19)))


def test_ilmf_is_exactly_the_ratio():
    ds = small(v_center=power_law(0.05, 2.1), v_wall=power_law(0.02, 1.6), noise=0.05, seed=1)
    prof = analysis.profiles(ds)
    close(prof["I_LMF"], prof["v_wall"] / prof["v_center"], rtol=1e-14)
    ds0 = small(v_center=power_law(0.05, 2.0), v_wall=power_law(0.035, 2.0))
    close(analysis.profiles(ds0)["I_LMF"], 0.7, rtol=1e-12)


def test_ilmf_error_propagation():
    ds = small(noise=0.1, seed=2)
    p = analysis.profiles(ds)
    rel = np.sqrt((p.v_center_err / p.v_center) ** 2 + (p.v_wall_err / p.v_wall) ** 2)
    close(p["I_LMF_err"], p["I_LMF"] * rel, rtol=1e-12)


# --------------------------------------------------------------------------- speed field
def test_speed_field_3x3_neighbourhood_by_hand():
    rng = np.random.default_rng(0)
    nb, nr, nz = 2, 3, 4
    n = rng.integers(0, 4, size=(nb, nr, nz)).astype(float)
    n[:, 0, 0] = 0.0  # one empty cell -> NaN
    s = rng.normal(size=(nb, nr, nz, 3)) * n[..., None]
    ds = xr.Dataset({"field_n": (("block", "r", "z"), n),
                     "field_sum_v": (("block", "r", "z", "component"), s)},
                    coords={"r": np.arange(nr) * 0.01, "z": np.arange(nz) * 0.01,
                            "component": ["rho", "phi", "theta"]})
    got = analysis.speed_field(ds)["speed_field"].values
    N, S = n.sum(0), s.sum(0)
    for i, j in itertools.product(range(nr), range(nz)):
        ii = slice(max(i - 1, 0), i + 2)
        jj = slice(max(j - 1, 0), j + 2)
        mean = S[ii, jj].sum((0, 1)) / N[ii, jj].sum()
        expected = np.nan if N[i, j] == 0 else np.linalg.norm(mean)
        close(got[i, j], expected, rtol=1e-12)
    assert np.isnan(got[0, 0])


# --------------------------------------------------------------------------- window
def test_default_window():
    top = 0.22
    ds = small(D=[8.0, 16.0], alpha=[45.0, 60.0], rho_top=lambda D, a: top + 0 * D * a)
    lo, hi = analysis.default_window(ds)
    rho_o = ds["D"] * R / 2 / np.cos(np.deg2rad(ds["alpha"]))
    close(lo, rho_o + 3 * 0.01, rtol=1e-12)
    last = float(ds["rho"].where(ds["rho"] <= top).max())
    close(hi, 0.8 * last, rtol=1e-12)


def test_default_window_needs_half_the_blocks():
    ds = small(n_blocks=4)
    # above rho = 0.2 only one of the four blocks has wall data: not covered
    ds["wall_n"] = ds["wall_n"].where((ds["rho"] < 0.2) | (ds["block"] == 0), 0.0)
    _, hi = analysis.default_window(ds)
    assert float(hi.squeeze()) == pytest.approx(0.8 * float(ds["rho"].where(ds["rho"] < 0.2).max()))


def test_window_from_attribute_D_for_a_single_task():
    ds = small().isel(D=0, alpha=0, drop=True)
    ds.attrs.update({"hopper.D": 12.0, "hopper.alpha": 60.0})
    lo, _ = analysis.default_window(ds)
    assert float(lo) == pytest.approx(12 * R / 2 / np.cos(np.deg2rad(60)) + 0.03)


# --------------------------------------------------------------------------- exponents
@pytest.mark.parametrize("n_c, n_w", [(2.0, 1.8), (2.176, 1.868)])
def test_exact_power_law_exponents(n_c, n_w):
    ds = small(v_center=power_law(0.05, n_c), v_wall=power_law(0.04, n_w),
               D=[6.0, 24.0], alpha=[45.0, 75.0], n_rho=60)
    e = analysis.exponents(ds)
    assert e["exponent_center"].notnull().all()
    close(e["exponent_center"], n_c, atol=1e-6)
    close(e["exponent_wall"], n_w, atol=1e-6)
    e2 = analysis.exponents(ds, rho_min=0.1, rho_max=0.2)
    close(e2["exponent_center"], n_c, atol=1e-6)


def test_exponent_uses_only_the_window():
    """A profile that breaks outside the window must not change the fitted exponent."""
    def vc(rho, D, a):
        return xr.where(rho < 0.1, 0.05 * (rho / 0.1) ** -2.0, 0.05 * (rho / 0.1) ** -1.0)
    ds = small(v_center=vc)
    inner = analysis.exponents(ds, rho_min=0.02, rho_max=0.095)
    outer = analysis.exponents(ds, rho_min=0.105, rho_max=0.25)
    assert float(inner["exponent_center"].squeeze()) == pytest.approx(2.0, abs=1e-9)
    assert float(outer["exponent_center"].squeeze()) == pytest.approx(1.0, abs=1e-9)


def test_noisy_exponent_errors_are_calibrated():
    seeds = np.arange(200)
    ds = small(noise=0.1, extra={"replica": seeds}, n_rho=25, seed=11)
    e = analysis.exponents(ds).squeeze()
    for band, true in (("center", 2.0), ("wall", 1.8)):
        n, err = e[f"exponent_{band}"].values, e[f"exponent_{band}_err"].values
        pulls = (n - true) / err
        assert np.mean(np.abs(pulls) < 3) > 0.95
        ratio = np.mean(err) / np.std(n, ddof=1)
        assert 0.5 < ratio < 2.0, ratio


def test_exponent_errors_are_calibrated_when_a_block_profile_tilts_as_a_whole():
    """In a hopper a block's whole profile moves together. Here each block's profiles tilt by
    rho^(-eps), eps ~ N(0, 0.05) per block, on top of a small independent noise per bin: the
    fit over the pooled bins sees only the bin noise (its error would be several times too
    small), while the batch means over the blocks see the tilts."""
    rng = np.random.default_rng(5)
    seeds = np.arange(120)
    ds = small(noise=0.01, extra={"replica": seeds}, n_rho=25, seed=12)
    eps = xr.DataArray(rng.normal(0.0, 0.05, (seeds.size, ds.sizes["block"])),
                       dims=("replica", "block"), coords={"replica": seeds})
    for band in ("center", "wall"):
        ds[f"{band}_sum_v"] = ds[f"{band}_sum_v"] * ds["rho"] ** -eps
    e = analysis.exponents(ds).squeeze()
    for band, true in (("center", 2.0), ("wall", 1.8)):
        n, err = e[f"exponent_{band}"].values, e[f"exponent_{band}_err"].values
        ratio = np.mean(err) / np.std(n, ddof=1)
        assert 0.6 < ratio < 1.6, (band, ratio)
        assert abs(np.mean(n) - true) < 0.02    # pooling rho^-eps biases it by ~ sigma^2
        # the pooled fit's own error misses the tilts: far below the real spread
        fit_err = [analysis.fit_power_law(ds["rho"].values, p[f"v_{band}"].values,
                                          p[f"v_{band}_err"].values)[1]
                   for p in (analysis.profiles(ds.isel(replica=[k])).squeeze()
                             for k in range(10))]
        assert np.mean(fit_err) < 0.5 * np.std(n, ddof=1)


def test_fit_power_law_scales_with_reduced_chi_square():
    x = np.linspace(1, 2, 10)
    y = x ** -2.0 * (1 + 0.01 * np.sin(7 * x))
    _, e1 = analysis.fit_power_law(x, y, 0.001 * y)
    _, e2 = analysis.fit_power_law(x, y, 0.1 * y)
    assert e1 == pytest.approx(e2, rel=1e-9)  # scaled covariance: weights' scale drops out
    n, e = analysis.fit_power_law(x[:2], y[:2])
    assert np.isfinite(n) and np.isnan(e)
    assert np.isnan(analysis.fit_power_law(x[:1], y[:1])[0])


# --------------------------------------------------------------------------- I_MF
def _analytic_mean(a, n, lo, hi):
    """Mean of a * rho^-n over [lo, hi] (integral)."""
    return a / (hi - lo) * (hi ** (1 - n) - lo ** (1 - n)) / (1 - n)


def test_imf_matches_the_analytic_mean_of_power_laws():
    # fine bins: centres 0.5 mm + k mm; edges on whole mm
    ds = small(v_center=power_law(1.0, 2.2, 1.0), v_wall=power_law(0.8, 1.9, 1.0),
               n_rho=300, rho_width=0.001, rho_first=0.0005)
    for lo, hi in [(0.05, 0.2), (0.1, 0.25), (0.03, 0.08)]:
        got = float(analysis.mass_flow_index(ds, lo, hi)["I_MF"].squeeze())
        rho = ds["rho"].values
        sel = rho[(rho >= lo) & (rho <= hi)]
        discrete = np.mean(0.8 * sel ** -1.9) / np.mean(sel ** -2.2)
        assert got == pytest.approx(discrete, rel=1e-12)
        analytic = _analytic_mean(0.8, 1.9, lo, hi) / _analytic_mean(1.0, 2.2, lo, hi)
        assert got == pytest.approx(analytic, rel=1e-3)


def test_imf_moves_with_the_window_only_when_exponents_differ():
    diff = small(v_center=power_law(1.0, 2.2, 1.0), v_wall=power_law(0.8, 1.9, 1.0))
    same = small(v_center=power_law(1.0, 2.0, 1.0), v_wall=power_law(0.7, 2.0, 1.0))
    widths, positions = [0.03, 0.06, 0.1], [0.04, 0.08, 0.12]
    scan_d = analysis.imf_window_scan(diff, widths, positions).squeeze()
    scan_s = analysis.imf_window_scan(same, widths, positions).squeeze()
    assert scan_d.dims == ("width", "position")
    close(scan_s, 0.7, rtol=1e-12)
    # v_w / v_c = 0.8 rho^0.3 grows with rho: windows higher up give larger I_MF
    assert (scan_d.diff("position") > 0).all()
    assert float(scan_d.max() - scan_d.min()) > 0.1


def test_imf_error_and_regime_flag():
    seeds = np.arange(100)
    ds = small(noise=0.1, extra={"replica": seeds}, seed=5)
    m = analysis.mass_flow_index(ds, 0.06, 0.2).squeeze()
    truth = float(analysis.mass_flow_index(small(), 0.06, 0.2)["I_MF"].squeeze())
    pulls = (m["I_MF"] - truth) / m["I_MF_err"]
    assert float((np.abs(pulls) < 3).mean()) > 0.95
    ratio = float(m["I_MF_err"].mean() / m["I_MF"].std(ddof=1))
    assert 0.5 < ratio < 2.0, ratio
    assert (m["mass_flow"] == 1).all()
    funnel = small(v_wall=power_law(0.01, 2.0))
    f = analysis.mass_flow_index(funnel)
    assert float(f["I_MF"].squeeze()) == pytest.approx(0.2, rel=1e-9)
    assert int(f["mass_flow"].squeeze()) == 0
    assert list(f["mass_flow"].attrs["flag_values"]) == [-1, 0, 1]


def test_imf_error_from_stored_profiles_is_the_propagated_one():
    """Without raw sums (a derived or compact cube) the I_MF error is propagated from the
    per-bin errors: (dI/I)^2 = sum over bands of (sqrt(sum e_i^2) / n / <v>)^2, over the bins
    of the window only; NaN once a bin of the window has no error."""
    rho = np.linspace(0.02, 0.3, 15)
    vc, vw = 0.1 * (0.05 / rho) ** 2, 0.07 * (0.05 / rho) ** 2.1
    ec, ew = 0.05 * vc, 0.03 * vw
    ec[-1] = np.nan                                  # outside the window: no effect
    ds = xr.Dataset({"v_center": ("rho", vc), "v_wall": ("rho", vw),
                     "v_center_err": ("rho", ec), "v_wall_err": ("rho", ew)},
                    coords={"rho": rho})
    lo, hi = 0.05, 0.2
    m = analysis.mass_flow_index(ds, lo, hi)
    inside = (rho >= lo) & (rho <= hi)
    index = vw[inside].mean() / vc[inside].mean()
    n = inside.sum()
    rel = np.hypot(np.sqrt((ec[inside] ** 2).sum()) / n / vc[inside].mean(),
                   np.sqrt((ew[inside] ** 2).sum()) / n / vw[inside].mean())
    assert float(m["I_MF"]) == pytest.approx(index, rel=1e-12)
    assert float(m["I_MF_err"]) == pytest.approx(index * rel, rel=1e-12)
    assert "propagated" in m["I_MF_err"].attrs["long_name"]
    ds["v_wall_err"][7] = np.nan                     # inside: the error is unknown
    assert np.isnan(float(analysis.mass_flow_index(ds, lo, hi)["I_MF_err"]))


def test_one_regime_enumeration_codes_the_flag_and_the_tables_words():
    """The mass_flow flag's codes are those of analysis.Regime, its flag_meanings the words
    of the tables; the I_LMF rule's precursor has a code of its own."""
    R_ = analysis.Regime
    assert (R_.UNDETERMINED, R_.FUNNEL_FLOW, R_.MASS_FLOW) == (-1, 0, 1)
    flag = analysis.mass_flow_flag(xr.DataArray([np.nan, 0.1, 0.3, 0.9]))
    assert flag.values.tolist() == [R_.UNDETERMINED, R_.FUNNEL_FLOW, R_.MASS_FLOW, R_.MASS_FLOW]
    meanings = flag.attrs["flag_meanings"].split()
    assert [analysis.regime_label(v) for v in flag.attrs["flag_values"]] == [
        m.replace("_", " ") for m in meanings] == ["undetermined", "funnel flow", "mass flow"]
    assert analysis.regime_label(R_.FUNNEL_FLOW_PRECURSOR) == "funnel-flow precursor"
    assert len({int(r) for r in R_}) == len(R_) == 4
    assert analysis.regime_label(7) == "undetermined"


def test_parameter_raises_on_an_unknown_key():
    """A misspelled key is an error naming the nearest schema field, not a silent default;
    a known key absent from the dataset still gives the default."""
    ds = small()
    with pytest.raises(analysis.UnknownParameter, match="did you mean 'grains.radius'"):
        analysis.parameter(ds, "grains.radus", 0.005)
    with pytest.raises(KeyError, match="unknown task parameter 'nothing.like.it'"):
        analysis.parameter(ds, "nothing.like.it")
    assert float(analysis.parameter(xr.Dataset(), "grains.radius", 0.004)) == 0.004
    assert float(analysis.parameter(xr.Dataset(attrs={"grains.radius": 0.003}),
                                    "grains.radius", 0.004)) == 0.003


# --------------------------------------------------------------------------- flow rate
def test_flow_rate_exact_slope_after_average_start():
    t = np.arange(0, 4.0001, 0.01)
    mass = np.where(t < 1.0, 5.0 * t, 5.0 + 2.5 * (t - 1.0))
    ds = xr.Dataset({"discharged_mass": ("time", mass)}, coords={"time": t},
                    attrs={"protocol.average_start": 1.0})
    f = analysis.flow_rate(ds)
    assert float(f["flow_rate"]) == pytest.approx(2.5, rel=1e-10)
    assert float(f["flow_rate_err"]) == pytest.approx(0.0, abs=1e-8)
    # without the attribute: the second half of the series (t >= 2) is also slope 2.5
    del ds.attrs["protocol.average_start"]
    assert float(analysis.flow_rate(ds)["flow_rate"]) == pytest.approx(2.5, rel=1e-10)
    ds.attrs["protocol.average_start"] = 0.0  # would mix in the 5 kg/s start
    assert float(analysis.flow_rate(ds)["flow_rate"]) > 2.6


def test_flow_rate_error_is_calibrated_for_a_random_walk():
    seeds = np.arange(200)
    ds = small(extra={"replica": seeds}, mass_noise=0.5, duration=5.0, seed=7,
               flow=lambda D, a: 3.0 + 0 * D * a)
    f = analysis.flow_rate(ds).squeeze()
    pulls = (f["flow_rate"] - 3.0) / f["flow_rate_err"]
    assert float((np.abs(pulls) < 3).mean()) > 0.95
    ratio = float(f["flow_rate_err"].mean() / f["flow_rate"].std(ddof=1))
    assert 0.5 < ratio < 2.0, ratio


def test_flow_rate_ignores_nan_padding():
    ds = small(D=[6.0, 8.0], duration=4.0, flow=lambda D, a: D / 4 + 0 * a)
    ds["discharged_mass"] = ds["discharged_mass"].where(
        (ds["D"] == 6.0) | (ds["time"] <= 3.0))  # the D = 8 task ran shorter
    f = analysis.flow_rate(ds).squeeze()
    close(f["flow_rate"], [1.5, 2.0], rtol=1e-10)


# --------------------------------------------------------------------------- clogs
@pytest.mark.parametrize("stop,expected", [
    (None, np.nan),          # flowing to the end
    (1.33, 1.33),            # the last grain left at 1.33 s, then nothing for 2.7 s
    (0.0, 0.0),              # nothing ever left
    (3.7, np.nan),           # stopped 0.3 s before the end: shorter than CLOG_TIME
])
def test_clog_time_is_the_last_discharge_of_a_run_that_stopped(stop, expected):
    t = np.round(np.arange(0.0, 4.0001, 0.005), 6)
    mass = 2.0 * t if stop is None else 2.0 * np.minimum(t, stop)
    got = analysis.clog_time(t, mass)
    if np.isnan(expected):
        assert np.isnan(got)
    else:
        assert got == pytest.approx(expected, abs=1e-9)


def test_a_pause_that_ends_is_not_a_clog():
    t = np.round(np.arange(0.0, 4.0001, 0.005), 6)
    mass = np.where(t < 1.0, t, np.where(t < 2.0, 1.0, t - 1.0))   # 1 s without discharge
    assert np.isnan(analysis.clog_time(t, mass))
    assert np.isnan(analysis.clog_time(t[:50], np.zeros(50)))      # 0.25 s: too short to say


def test_clogged_tasks_are_marked_in_the_tables_and_left_out_of_beverloo(tmp_path):
    D = [6.0, 8.0, 12.0, 16.0]
    ds = small(D=D, alpha=[60.0], duration=4.0,
               flow=lambda D, a: analysis.beverloo_rate(D * R, 0.6, 1.4) + 0 * a)
    flowing = analysis.derive(ds)
    assert not np.isfinite(flowing["flow_stopped_at"]).any()
    texts = write_tables(ds, tmp_path / "flowing")
    assert "clogged" not in texts["imf"] and "| flow |" not in texts["imf"]
    # D = 6R stops at 1.5 s: the cumulative mass stays flat from there
    m = ds["discharged_mass"]
    stuck = xr.where(ds["time"] <= 1.5, m, m.sel(time=1.5, method="nearest"))
    ds["discharged_mass"] = xr.where(ds["D"] == 6.0, stuck, m).transpose(*m.dims)
    d = analysis.derive(ds)
    assert float(d["flow_stopped_at"].sel(D=6.0, alpha=60.0)) == pytest.approx(1.5)
    assert np.isnan(d["flow_stopped_at"].sel(D=[8.0, 12.0, 16.0])).all()
    texts = write_tables(ds, tmp_path / "clogged")
    for name in ("imf", "exponents", "flow_rate"):
        assert "| clogged at 1.50 s |" in texts[name] and "| flowing |" in texts[name], name
    assert "none (clogged)" in texts["imf"]
    fit = analysis.beverloo_fit(d).squeeze()
    assert int(fit["beverloo_n"]) == 3                  # D = 6R left out
    assert float(fit["beverloo_C"]) == pytest.approx(0.6, rel=1e-3)
    assert float(fit["beverloo_k"]) == pytest.approx(1.4, rel=1e-2)


def test_a_partial_studys_tables_say_which_tasks_have_not_run(tmp_path):
    """A cube merged while the study runs has NaN where a task is missing (task_done 0):
    the tables call those rows 'not run yet', not 'flowing', and the rest keep their label."""
    ds = small(D=[6.0, 8.0], alpha=[60.0], duration=4.0,
               flow=lambda D, a: analysis.beverloo_rate(D * R, 0.6, 1.4) + 0 * a)
    done = xr.DataArray([[1], [0]], dims=("D", "alpha"),
                        coords={"D": ds["D"], "alpha": ds["alpha"]})
    keep = [v for v in ds.data_vars if {"D", "alpha"} <= set(ds[v].dims)]
    for v in keep:
        if ds[v].dtype.kind == "f":
            ds[v] = ds[v].where(done == 1)
    ds["task_done"] = done
    texts = write_tables(ds, tmp_path)
    for name in ("imf", "exponents", "flow_rate"):
        line8 = next(x for x in texts[name].splitlines() if x.startswith("| grid | 8 |")
                     or x.startswith("| 8 |"))
        line6 = next(x for x in texts[name].splitlines() if x.startswith("| grid | 6 |")
                     or x.startswith("| 6 |"))
        assert line8.rstrip().endswith("| not run yet |"), name
        assert line6.rstrip().endswith("| flowing |"), name
        assert "not run yet' where the task has no output" in texts[name]
    assert texts["imf"].count("not run yet") >= 2     # the regime and the flow column


# --------------------------------------------------------------------------- Beverloo
def _rates(D, W, err):
    return xr.Dataset({"flow_rate": ("D", W), "flow_rate_err": ("D", err)}, coords={"D": D},
                      attrs={"grains.radius": R, "grains.density": 8000.0})


def test_beverloo_recovers_C_and_k():
    D = np.array([6.0, 8.0, 12.0, 16.0, 24.0])
    W = analysis.beverloo_rate(D * R, 0.58, 1.5, R, 8000.0)
    fit = analysis.beverloo_fit(_rates(D, W, 0.01 * W))
    assert float(fit["beverloo_C"]) == pytest.approx(0.58, rel=1e-6)
    assert float(fit["beverloo_k"]) == pytest.approx(1.5, rel=1e-6)
    assert str(fit["beverloo_note"].values) == "ok"
    # W = C 0.6 rho sqrt(g) (D - k d)^2.5, by hand for one point
    assert W[1] == pytest.approx(0.58 * 4800 * np.sqrt(10) * (8 * R - 3 * R) ** 2.5)


def test_beverloo_noisy_within_errors_and_per_alpha():
    D = np.array([6.0, 8.0, 12.0, 16.0, 24.0])
    rng = np.random.default_rng(4)
    alphas = [45.0, 60.0, 75.0]
    k_true = np.array([1.3, 1.5, 1.7])
    W = analysis.beverloo_rate(D[None, :] * R, 0.6, k_true[:, None], R, 8000.0)
    err = 0.02 * W
    ds = xr.Dataset({"flow_rate": (("alpha", "D"), W + err * rng.standard_normal(W.shape)),
                     "flow_rate_err": (("alpha", "D"), err)},
                    coords={"alpha": alphas, "D": D})
    fit = analysis.beverloo_fit(ds)
    assert fit["beverloo_k"].dims == ("alpha",)
    pull = (fit["beverloo_k"] - k_true) / fit["beverloo_k_err"]
    assert (np.abs(pull) < 4).all()
    assert (fit["beverloo_k_err"] > 0).all()


def test_beverloo_needs_three_diameters():
    D = np.array([8.0, 16.0])
    W = analysis.beverloo_rate(D * R, 0.58, 1.5, R, 8000.0)
    fit = analysis.beverloo_fit(_rates(D, W, 0.01 * W))
    assert np.isnan(float(fit["beverloo_C"])) and np.isnan(float(fit["beverloo_k"]))
    assert ">= 3 D" in str(fit["beverloo_note"].values)
    assert int(fit["beverloo_n"]) == 2


# --------------------------------------------------------------------------- notation
@pytest.mark.parametrize("value, err, text", [
    (1.8683, 0.0031, "1.868(3)"), (2.1762, 0.0049, "2.176(5)"), (0.7134, 0.12, "0.71(12)"),
    (0.75, 0.0196, "0.75(2)"), (0.75, 0.0149, "0.750(15)"), (1.8683, 0.0096, "1.868(10)"),
    (123.4, 16.0, "123(16)"),
    (1234.0, 56.0, "1230(60)"), (-0.5012, 0.0123, "-0.501(12)"), (3.0, 0.3, "3.0(3)"),
])
def test_format_value_err(value, err, text):
    assert format_value_err(value, err) == text


def test_format_value_err_degenerate():
    assert format_value_err(np.nan, 0.1) == "nan"
    assert format_value_err(1.23456, np.nan) == "1.235"
    assert format_value_err(2.0, 0.0) == "2"
    assert format_value_err(0.6000000000000001, 4e-16) == "0.6"
    with pytest.raises(ValueError):
        format_value_err(1.0, -0.1)


# --------------------------------------------------------------------------- derive, pool
DESIGN_NAMES = ["v_center", "v_wall", "n_center", "n_wall", "speed_field", "I_LMF", "I_MF",
                "exponent_center", "exponent_wall", "exponent_center_err",
                "exponent_wall_err", "flow_rate", "flow_rate_err"]


def test_derive_adds_the_design_variables_with_cf_attributes():
    ds = small(D=[6.0, 8.0], alpha=[60.0], extra={"contact.mu_s": [0.4, 0.8]})
    out = analysis.derive(ds)
    for name in DESIGN_NAMES:
        assert name in out, name
        assert "units" in out[name].attrs and "long_name" in out[name].attrs, name
    assert out["v_center"].attrs["units"] == "m s-1"
    assert out["flow_rate"].attrs["units"] == "kg s-1"
    assert out["I_MF"].attrs["units"] == "1"
    assert out["v_center"].attrs["cell_methods"] == "time: mean"
    assert set(out["I_MF"].dims) == {"D", "alpha", "contact.mu_s"}
    assert set(out["speed_field"].dims) == {"D", "alpha", "contact.mu_s", "r", "z"}
    assert "center_sum_v" in out  # raw kept
    # a custom window reaches the exponents and I_MF
    custom = analysis.derive(ds, rho_min=0.1, rho_max=0.2)
    assert float(custom["fit_rho_min"]) == 0.1
    assert not np.allclose(custom["I_MF"], out["I_MF"])


def test_derive_survives_netcdf_round_trip(tmp_path):
    out = analysis.derive(small())
    path = tmp_path / "cube.nc"
    out.to_netcdf(path)
    back = xr.open_dataset(path)
    close(back["I_MF"], out["I_MF"])
    assert back["mass_flow"].attrs["flag_meanings"] == "undetermined funnel_flow mass_flow"


def test_pool_replicas_into_blocks():
    ds = small(noise=0.2, extra={"replica": [0, 1, 2]}, seed=9)
    pooled = analysis.pool(ds)
    assert "replica" not in pooled.dims and pooled.sizes["block"] == 30
    p = analysis.profiles(pooled)
    expected = speed_of_sums(ds["center_sum_v"].sum(["replica", "block"]),
                        ds["center_n"].sum(["replica", "block"]))
    close(p["v_center"], expected, rtol=1e-12)


# --------------------------------------------------------------------------- accessor
def test_accessor_raw_and_derived_agree():
    ds = small(noise=0.05, D=[6.0, 8.0, 12.0],
               flow=lambda D, a: analysis.beverloo_rate(D * R, 0.6, 1.4) + 0 * a)
    derived = analysis.derive(ds)
    stored_only = derived.drop_vars([v for v in ds.data_vars if v != "rho_bnds"])
    for obj in (ds, stored_only):
        close(obj.hopper.imf()["I_MF"], derived["I_MF"], rtol=1e-12)
        close(obj.hopper.exponents()["exponent_wall"],
                                   derived["exponent_wall"], rtol=1e-12)
        close(obj.hopper.ilmf(), derived["I_LMF"], rtol=1e-12)
        close(obj.hopper.flow_rate()["flow_rate"], derived["flow_rate"])
        close(obj.hopper.field(), derived["speed_field"])
    # a new window from the stored profiles matches the raw computation
    close(stored_only.hopper.imf(0.1, 0.2)["I_MF"],
                               ds.hopper.imf(0.1, 0.2)["I_MF"], rtol=1e-12)
    bev = ds.hopper.beverloo()
    assert float(bev["beverloo_k"].squeeze()) == pytest.approx(1.4, rel=1e-6)


def test_import_workflow_registers_accessor():
    import workflow  # noqa: F401
    assert hasattr(xr.Dataset(), "hopper")


# --------------------------------------------------------------------------- tables
def test_imf_table_reads_the_ilmf_regime_from_the_profile(tmp_path):
    """A wall at 0.1, 0.6 and 0.9 of the centre speed at every rho (I_LMF flat at that
    value) is funnel flow, a funnel-flow precursor and mass flow by the I_LMF rule, while
    I_MF's threshold (0.3) calls the last two mass flow; the table shows both."""
    ratio = {45.0: 0.1, 60.0: 0.6, 75.0: 0.9}
    ds = small(v_center=power_law(0.05, 2.0),
               v_wall=lambda rho, D, a: power_law(0.05, 2.0)(rho, D, a)
               * xr.apply_ufunc(np.vectorize(ratio.get), a),
               alpha=list(ratio))
    texts = write_tables(ds, tmp_path / "tables")
    with open(tmp_path / "tables" / "imf.csv") as fh:
        rows = [r for r in csv.DictReader(fh) if r.get("profile", "band") == "band"]
    want = {45.0: ("funnel flow", "funnel flow"), 60.0: ("mass flow", "funnel-flow precursor"),
            75.0: ("mass flow", "mass flow")}
    assert {float(r["alpha"]): (r["regime"], r["ilmf_regime"]) for r in rows} == want
    assert "| I_MF regime | I_LMF regime |" in texts["imf"]


def test_write_tables(tmp_path):
    ds = small(D=[6.0, 8.0, 12.0], alpha=[45.0, 60.0], noise=0.05, mass_noise=0.05,
               flow=lambda D, a: analysis.beverloo_rate(D * R, 0.6, 1.4) + 0 * a)
    texts = write_tables(ds, tmp_path / "tables")
    assert set(texts) == {"exponents", "imf", "flow_rate", "beverloo"}
    files = sorted(p.name for p in (tmp_path / "tables").iterdir())
    assert files == sorted(f"{n}.{x}" for n in texts for x in ("csv", "md"))
    derived = analysis.derive(ds)
    with open(tmp_path / "tables" / "imf.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6
    for row in rows:
        want = derived["I_MF"].sel(D=float(row["D"]), alpha=float(row["alpha"]))
        assert float(row["I_MF"]) == pytest.approx(float(want), rel=1e-10)
        assert row["regime"] == "mass flow"
        assert row["ilmf_regime"] in ("mass flow", "funnel-flow precursor")
    e = derived.sel(D=8.0, alpha=45.0)
    cell = format_value_err(float(e["exponent_center"]), float(e["exponent_center_err"]))
    assert "| 8 | 45 |" in texts["exponents"] and cell in texts["exponents"]
    assert "| 45 |" in texts["beverloo"] and "ok" in texts["beverloo"]
