"""benchmarks/converge.py without a hopper run: the profile comparison's statistics against
known z-scores, and the run cache refusing a file made with other parameters."""
import json

import numpy as np
import pytest
import xarray as xr
from scipy.stats import chi2

import converge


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
