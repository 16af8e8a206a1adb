"""One profile coordinate: which shape a dataset is, the coordinate its analysis works along,
the names of the variables that carry it, and the ``cube.hopper`` accessor on a silo's cube
(its I_MF, exponents, flow rate and derived variables along the height)."""
import numpy as np
import pytest
import xarray as xr

from helpers.synthetic import make_raw
from test_figures_silo import R, silo_cube
from workflow import analysis
from workflow.analysis import coordinate
from workflow.analysis.powerlaw import fit_power_law
from workflow.analysis.window import WINDOW_SKIP_BINS, in_window, window_names
from workflow.run import task
from workflow.study import shapes


def _bins(dim: str, attrs: dict | None = None) -> xr.Dataset:
    return xr.Dataset(coords={dim: [0.01, 0.02]}, attrs=attrs or {})


@pytest.mark.parametrize("ds,shape", [
    (_bins("rho"), "cone"),                                   # a cone's bins, no attribute
    (_bins("height"), "silo"),                                # a silo's bins, no attribute
    (_bins("rho", {"hopper.shape": "cone"}), "cone"),
    (_bins("height", {"hopper.shape": "silo"}), "silo"),
    (xr.Dataset(attrs={"hopper.shape": "silo"}), "silo"),     # no bins: the attribute says
    (xr.Dataset(), "cone"),
])
def test_one_rule_says_the_shape(ds, shape):
    assert coordinate.shape(ds) == shape
    assert coordinate.is_silo(ds) == (shape == "silo")
    assert coordinate.profile_dim(ds) == {"cone": "rho", "silo": "height"}[shape]
    assert coordinate.column_dim(ds) == {"cone": "phi_frac", "silo": "r_frac"}[shape]


def test_the_attribute_wins_over_the_dimensions():
    """The attribute is the rule where a dataset has it; a DataArray (no attribute) goes by
    its dimensions."""
    assert not coordinate.is_silo(_bins("height", {"hopper.shape": "cone"}))
    assert coordinate.is_silo(xr.DataArray([1.0, 2.0], dims="height"))
    assert coordinate.profile_dim(xr.DataArray([1.0], dims="rho")) == "rho"


def test_silo_dims_exist_once():
    """The task files' renaming of a silo's bins is the coordinate module's map."""
    assert task.SILO_DIMS is coordinate.SILO_DIMS is shapes.SILO_DIMS
    assert coordinate.SILO_DIMS["rho"] == coordinate.PROFILE_DIMS["silo"]
    assert coordinate.SILO_DIMS["phi_frac"] == coordinate.COLUMN_DIMS["silo"]


def test_window_names_carry_the_coordinate():
    assert tuple(window_names("rho")) == ("fit_rho_min", "fit_rho_max", "dense_rho_max")
    assert tuple(window_names("height")) == ("fit_height_min", "fit_height_max",
                                             "dense_height_max")
    for name in ("fit_rho_min", "fit_height_min", "dense_height_max", "window_note"):
        assert name in analysis.DERIVED_VARIABLES, name


def test_a_cone_keeps_its_names():
    out = analysis.derive(make_raw(D=(8.0, 16.0), alpha=(60.0,)))
    assert "rho" in out["I_LMF"].dims
    assert {"fit_rho_min", "fit_rho_max"} <= set(out.data_vars)
    assert not any("height" in str(v) for v in out.variables)


@pytest.fixture(scope="module")
def cube():
    """A synthetic silo cube along the height (two orifices, a flat bottom)."""
    return silo_cube(D=(6.0, 8.0))


def test_the_accessor_gives_a_silos_imf_along_the_height(cube):
    """I_MF over a given window is <v_w> / <v_c> over the height bins inside it."""
    lo, hi = 0.05, 0.2
    got = cube.hopper.imf(rho_min=lo, rho_max=hi)
    prof = cube.hopper.profiles()
    inside = in_window(prof["height"], lo, hi)
    want = prof["v_wall"].where(inside).mean("height") / prof["v_center"].where(
        inside).mean("height")
    np.testing.assert_allclose(got["I_MF"].values, want.transpose(*got["I_MF"].dims).values,
                               rtol=1e-12)
    assert (got["mass_flow"] == int(analysis.Regime.MASS_FLOW)).all()   # I_LMF -> 1 above


def test_the_accessor_default_window_starts_at_the_orifice_plane(cube):
    window = cube.hopper.window()
    assert set(window.data_vars) >= {"fit_height_min", "fit_height_max", "dense_height_max"}
    # a silo's height starts at the orifice plane: the window 3 bins (1 cm each) above it
    np.testing.assert_allclose(window["fit_height_min"].values, WINDOW_SKIP_BINS * 0.01)
    assert cube.hopper.imf()["I_MF"].notnull().all()


def test_the_accessor_gives_a_silos_exponents_along_the_height(cube):
    """The exponents are the power-law fits along the height over the default window."""
    got = cube.hopper.exponents()
    derived = cube.hopper.derive()
    sel = {"D": 8.0, "alpha": 0.0}
    p = derived.sel(sel)
    inside = in_window(p["height"], p["fit_height_min"], p["fit_height_max"]).values
    h = p["height"].values
    n, _ = fit_power_law(h[inside], p["v_center"].values[inside],
                         p["v_center_err"].values[inside])
    assert float(got["exponent_center"].sel(sel)) == pytest.approx(n, rel=1e-12)
    assert "height" not in got.dims and "rho" not in got.dims


def test_the_accessor_gives_a_silos_flow_rate_and_derived_variables(cube):
    rate = cube.hopper.flow_rate()["flow_rate"]
    want = analysis.beverloo_rate(rate["D"] * R, 0.6, 1.4)        # the synthetic discharge
    np.testing.assert_allclose(rate.sel(alpha=0.0).values, want.values, rtol=1e-9)
    derived = cube.hopper.derive()
    assert "height" in derived["I_LMF"].dims and "rho" not in derived.dims
    assert {"fit_height_min", "dense_height_max", "stagnant_fraction",
            "transition_height"} <= set(derived.data_vars)
    assert not {"fit_rho_min", "dense_rho_max"} & set(derived.data_vars)
    # the stored variables again, once the raw sums are gone
    stored = derived.drop_vars([v for v in derived.data_vars if v.startswith(("center_",
                                                                             "wall_"))])
    np.testing.assert_array_equal(stored.hopper.imf()["I_MF"].values, derived["I_MF"].values)
