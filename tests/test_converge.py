"""benchmarks/converge.py without a hopper run: the profile comparison's statistics against
known z-scores, the run cache refusing a file made with other parameters, and --seeds on
synthetic runs (pooling, the seed-to-seed spread, runs shared between calls)."""
import json

import numpy as np
import pytest
import xarray as xr
from scipy.stats import chi2
from scipy.stats import t as student

import converge
from helpers.synthetic import make_raw
from workflow import analysis


@pytest.fixture(scope="module")
def cv():
    return converge


def _profiles(shift_sigma=0.0, bins=8):
    """A derived-like dataset: v_c and v_w on rho with errors 0.01 m/s, window 0.1-0.8 m."""
    rho = np.linspace(0.05, 0.95, bins + 2)
    v = 0.5 / rho
    err = np.full_like(rho, 0.01)
    data = {}
    for band in ("center", "wall"):
        data[f"v_{band}"] = (("profile", "rho"), [v + shift_sigma * err * np.sqrt(2)])
        data[f"v_{band}_err"] = (("profile", "rho"), [err])
    data["fit_rho_min"] = (("profile",), [0.1])
    data["fit_rho_max"] = (("profile",), [0.9])
    return xr.Dataset(data, coords={"rho": rho, "profile": ["grid"]})


def test_profile_comparison_statistics(cv):
    same = cv.compare_profiles(_profiles(), _profiles())["grid"]["center"]
    assert same["bins"] == 8 and same["within_2sigma"] == 8          # bins with |z| <= 2
    assert same["chi2_per_bin"] == 0.0 and same["chi2_p"] == pytest.approx(1.0)
    # every bin 3 combined sigma off: z = 3, chi^2 = 9 per bin
    off = cv.compare_profiles(_profiles(), _profiles(shift_sigma=3.0))["grid"]["wall"]
    assert off["within_2sigma"] == 0.0
    assert off["chi2_per_bin"] == pytest.approx(9.0)
    assert off["chi2_p"] == pytest.approx(chi2.sf(72.0, 8)) and off["chi2_p"] < 1e-10
    one = cv.compare_profiles(_profiles(), _profiles(shift_sigma=1.0))["grid"]["center"]
    assert one["chi2_p"] == pytest.approx(chi2.sf(8.0, 8))       # about 0.43


def test_difference_p_value(cv):
    # 1.0 +- 0.3 against 0.0 +- 0.4: 2 combined sigma apart
    assert cv._p_differ(1.0, 0.3, 0.0, 0.4) == pytest.approx(0.0455, abs=1e-4)
    assert cv._p_differ(0.5, 0.1, 0.5, 0.2) == pytest.approx(1.0)


def test_cached_run_refuses_other_parameters(cv, tmp_path):
    params = {"grains.count": 300, "protocol.dt": 1e-5, "seed": 1}
    path = tmp_path / "implicit_2.5e-05.nc"
    key = json.dumps(dict(params, **{"protocol.integrator": "implicit", "protocol.dt": 2.5e-5}),
                     sort_keys=True, default=float)
    xr.Dataset({"x": ("a", [1.0])}).assign_attrs(converge_params=key,
                                                 converge_wall_s=12.0).to_netcdf(path)
    ds, wall = cv._cached_run(params, "implicit", 2.5e-5, path)       # the same: reused
    assert wall == 12.0 and float(ds.x[0]) == 1.0
    with pytest.raises(SystemExit, match="other parameters"):
        cv._cached_run(dict(params, seed=2), "implicit", 2.5e-5, path)
    with pytest.raises(SystemExit, match="other parameters"):
        cv._cached_run(params, "implicit", 5e-5, path)
    assert cv._run_path(tmp_path, "gear4", 1e-6, seed=2).name == "gear4_1e-06_seed2.nc"
    assert cv._run_path(None, "gear4", 1e-6) is None



def _derived(shift_sigma=0.0):
    """:func:`_profiles` with the scalars the comparison table reads (W, exponents, I_MF)."""
    ds = _profiles(shift_sigma)
    for q, v in (("exponent_center", 2.0), ("exponent_wall", 2.5), ("I_MF", 0.55)):
        ds[q] = (("profile",), [v])
        ds[q + "_err"] = (("profile",), [0.05])
    return ds.assign(flow_rate=1.8, flow_rate_err=0.05)


def test_comparison_table_rows(cv, capsys):
    """The table of runs against a reference (Gear, or the default-tolerance implicit run):
    the reference against itself has p = 1; a run 3 sigma off in every bin fails."""
    results = {"runs": []}
    cv._compare(results, [("ref", 2.5e-5, _derived(), 10.0),
                          ("off", 2.5e-5, _derived(shift_sigma=3.0), 5.0)], _derived())
    ref, off = results["runs"]
    assert ref["flow_rate_p"] == pytest.approx(1.0)
    assert ref["profiles_vs_gear"]["grid"]["center"]["chi2_p"] == pytest.approx(1.0)
    assert off["profiles_vs_gear"]["grid"]["wall"]["chi2_p"] < 1e-10
    assert off["profiles"]["grid"]["I_MF_p"] == pytest.approx(1.0)
    out = capsys.readouterr().out
    assert out.count("| off | 2.5e-05 | 5 |") == 1 and "| integrator | dt (s) |" in out


@pytest.mark.parametrize("flags", [["--versus-default-tolerance"],
                                   ["--versus-default-tolerance", "--integrator", "implicit",
                                    "--dashpot-tolerance", "1e-6", "--no-reference"]])
def test_versus_default_tolerance_needs_a_tolerance_and_a_comparison(cv, flags):
    with pytest.raises(SystemExit) as e:
        cv.main(flags)
    assert e.value.code == 2


# --------------------------------------------------------------------------- --seeds: pooling
def _raw_run(seed):
    """A synthetic raw single run (docs/dataset.md) with both profile definitions: the band
    sums of :func:`synthetic.make_raw` (4 blocks, 5 % scatter per block, a noisy discharge)
    and a (rho, phi) grid of 4 columns, the two inner ones the centre band's samples and the
    two outer ones the wall band's."""
    ds = make_raw(D=[8.0], alpha=[60.0], n_blocks=4, noise=0.05, seed=seed, mass_noise=0.02,
                  n_r=6, n_z=10, count=(40, 60)[seed % 2]).squeeze(["D", "alpha"])
    phi = xr.DataArray([0.125, 0.375, 0.625, 0.875], dims="phi_frac", name="phi_frac")
    for var in ("n", "sum_v"):
        cols = [ds[f"center_{var}"]] * 2 + [ds[f"wall_{var}"]] * 2
        ds[f"grid_{var}"] = xr.concat(cols, dim=phi).transpose("block", "rho", "phi_frac", ...)
    return ds.assign_attrs({"protocol.duration": 4.0})


def _blockwise(runs, how):
    """The runs' block sums combined block by block (``how="sum"``: one run of their summed
    samples) or end to end (``how="concat"``: one run with all their blocks); the discharged
    mass is the runs' mean series."""
    if how == "sum":
        out = runs[0].copy()
        for name, var in runs[0].data_vars.items():
            if "block" in var.dims:
                out[name] = sum(r[name] for r in runs)
    else:
        out = xr.concat(runs, "block", data_vars="minimal", coords="minimal", compat="override")
        out = out.assign_coords(block=np.arange(out.sizes["block"]))
    return out.assign(discharged_mass=sum(r["discharged_mass"] for r in runs) / len(runs))


@pytest.mark.slow
def test_pooled_runs_are_the_run_of_their_summed_samples(cv):
    a, b = _raw_run(1), _raw_run(2)
    pooled = cv.pool_runs([analysis.derive(a), b])         # derived or raw: the sums count
    summed = analysis.derive(_blockwise([a, b], "sum"))
    assert pooled.sizes["block"] == 8 and list(pooled["profile"].values) == ["grid", "band"]
    # the profiles, the window and I_MF are those of the summed samples
    for q in ("v_center", "v_wall", "I_MF", "fit_rho_min", "fit_rho_max"):
        xr.testing.assert_allclose(pooled[q], summed[q], rtol=1e-12)
    # the errors (and the exponents, fitted with weights from the errors) those of one run
    # with both runs' blocks
    long = analysis.derive(_blockwise([a, b], "concat"))
    for q in ("v_center_err", "v_wall_err", "I_MF_err", "exponent_center", "exponent_center_err",
              "exponent_wall", "exponent_wall_err", "flow_rate_err"):
        xr.testing.assert_allclose(pooled[q], long[q], rtol=1e-12)
    w = [float(analysis.derive(r).flow_rate) for r in (a, b)]
    assert float(pooled.flow_rate) == pytest.approx(np.mean(w), rel=1e-12)
    with pytest.raises(ValueError):                       # other bins: refused, not padded
        cv.pool_runs([a, b.isel(rho=slice(1, None))])


def test_seed_spread_on_a_known_case(cv):
    def runs(w0):
        out = []
        for k in range(3):
            ds = _derived().assign(flow_rate=w0 + 0.2 * k)
            for q in cv.SEED_QUANTITIES:
                ds[q] = ds[q] + 0.01 * k
            out.append(ds)
        return out
    ref = cv.seed_spread(runs(1.0), _derived().assign(flow_rate=1.2, flow_rate_err=0.05))
    w = ref["flow_rate"]
    assert w["values"] == pytest.approx([1.0, 1.2, 1.4]) and w["mean"] == pytest.approx(1.2)
    assert w["scatter_err"] == pytest.approx(0.2 / np.sqrt(3))       # std(ddof=1) / sqrt(n)
    assert ref["I_MF grid"]["scatter_err"] == pytest.approx(0.01 / np.sqrt(3))
    assert w["mean_err"] == pytest.approx(0.05 / np.sqrt(3))        # sqrt(3 * 0.05**2) / 3
    assert w["pooled"] == 1.2 and w["pooled_err"] == 0.05 and "p_welch" not in w
    other = cv.seed_spread(runs(1.2), _derived().assign(flow_rate=1.4, flow_rate_err=0.05), ref)
    # Welch: t = 0.2 / sqrt(2 * 0.04 / 3) = 1.2247 with 4 degrees of freedom
    assert other["flow_rate"]["p_welch"] == pytest.approx(2 * student.sf(0.2 / np.sqrt(0.08 / 3),
                                                                         4))
    assert other["flow_rate"]["p_block"] == pytest.approx(cv._p_differ(1.4, 0.05, 1.2, 0.05))
    one = cv.seed_spread(runs(1.0)[:1], _derived())
    assert np.isnan(one["flow_rate"]["scatter_err"])


@pytest.mark.slow
def test_seeds_share_runs_between_calls_and_compare_the_pooled_runs(cv, tmp_path, monkeypatch):
    """--seeds without a simulation: the runs are synthetic, made by separate calls
    (--no-reference) and compared from their files by a last call."""
    made = []

    def fake_run(params, integrator, dt):
        made.append((integrator, params["seed"]))
        offset = {"gear4": 0, "implicit": 10}[integrator]
        return analysis.derive(_raw_run(params["seed"] + offset)), 2.0

    monkeypatch.setattr(cv, "run_case", fake_run)
    monkeypatch.setattr(cv, "_collisions", lambda *args: None)
    common = ["--seeds", "1,2", "--runs-dir", str(tmp_path)]
    assert cv.main(common + ["--integrator", "implicit", "--dts", "5e-5",
                             "--dashpot-tolerance", "1e-6", "--no-reference"]) == 0
    assert cv.main(common + ["--integrator", "gear4", "--dts", "1e-6", "--no-reference"]) == 0
    assert sorted(p.name for p in tmp_path.glob("*.nc")) == [
        "gear4_1e-06_seed1.nc", "gear4_1e-06_seed2.nc",
        "implicit_5e-05_seed1_tol1e-06.nc", "implicit_5e-05_seed2_tol1e-06.nc"]
    assert len(made) == 4
    out = tmp_path / "out.json"
    assert cv.main(common + ["--integrator", "implicit", "--dts", "5e-5", "--dashpot-tolerance",
                             "1e-6", "--json", str(out)]) == 0
    assert len(made) == 4                                  # every run read from its file
    res = json.loads(out.read_text())
    ref, cand = res["runs"]
    assert res["seeds"] == [1, 2] and ref["seed_walls_s"] == [2.0, 2.0] and ref["wall_s"] == 4.0
    assert ref["flow_rate_p"] == pytest.approx(1.0) and "verdict" not in ref
    assert cand["integrator"] == "implicit (tol 1e-06)" and len(cand["spread"]["flow_rate"][
        "values"]) == 2
    assert cand["verdict"] == ("passes" if cand["smallest_p"] >= cv.PASS_P else "fails")
    assert cand["smallest_p"] == min([cand["flow_rate_p"]] + [
        v["I_MF_p"] for v in cand["profiles"].values()] + [
        c["chi2_p"] for v in cand["profiles_vs_gear"].values() for c in v.values()])


@pytest.mark.parametrize("flags", [["--seeds", "1,2", "--seed", "3"],
                                   ["--seeds", "1,2", "--integrator", "gear4"]])
def test_seeds_refuse_what_they_replace(cv, flags):
    with pytest.raises(SystemExit) as e:
        cv.main(flags)
    assert e.value.code == 2
