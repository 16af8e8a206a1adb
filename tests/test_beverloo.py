"""The Beverloo fit's status note: a plain string array (so the fit can go into a NetCDF
file) and, when no grid point can be fitted, said once in the table instead of once per row."""
import numpy as np
import xarray as xr

from helpers.synthetic import make_raw
from workflow import analysis
from workflow.report import tables

R = 0.005


def _cube(D):
    return make_raw(D=D, alpha=[45.0, 60.0], extra={"contact.mu_s": [0.4, 0.8]}, n_r=4, n_z=6,
                    flow=lambda D, a: analysis.beverloo_rate(D * R, 0.6, 1.4) + 0 * a)


def test_beverloo_note_is_a_string_array_that_writes_to_netcdf(tmp_path):
    ds = analysis.derive(_cube([6.0, 8.0, 12.0, 16.0]))
    fit = analysis.beverloo_fit(ds)
    assert fit["beverloo_note"].dtype.kind == "U"
    assert fit["beverloo_note"].dims == ("alpha", "contact.mu_s")
    assert (fit["beverloo_note"] == "ok").all()
    both = ds.merge(fit)
    path = tmp_path / "with_fit.nc"
    both.to_netcdf(path)
    with xr.open_dataset(path) as back:
        assert back["beverloo_note"].values.tolist() == fit["beverloo_note"].values.tolist()
        np.testing.assert_allclose(back["beverloo_k"], fit["beverloo_k"])


def test_a_grid_without_three_diameters_says_so_once(tmp_path):
    texts = tables.write_tables(_cube([6.0, 8.0]), tmp_path)
    md = texts["beverloo"]
    assert md.count("needs >= 3 D values") == 1, md
    assert "No fit at any of the 4 grid points: needs >= 3 D values, has 2." in md
    assert "| alpha" not in md                              # no table of NaN rows
    assert (tmp_path / "beverloo.md").read_text() == md
    csv_lines = (tmp_path / "beverloo.csv").read_text().splitlines()
    assert len(csv_lines) == 1 + 4                         # the CSV keeps one row per point


def test_fitted_grid_still_gets_a_row_per_point(tmp_path):
    md = tables.write_tables(_cube([6.0, 8.0, 12.0, 16.0]), tmp_path)["beverloo"]
    rows = [line for line in md.splitlines() if line.startswith("| 45 ") or
            line.startswith("| 60 ")]
    assert len(rows) == 4 and all(line.rstrip().endswith("| ok |") for line in rows)


def test_the_measured_bulk_density_rescales_C_and_keeps_k():
    """W = C rho_b sqrt(g) (D - k d)^(5/2) with the synthetic C = 0.6 at the assumed rho_b =
    0.6 x 8000: with a measured rho_b of 5200 kg/m3 the same W needs C = 0.6 x 4800 / 5200."""
    ds = analysis.derive(_cube([6.0, 8.0, 12.0, 16.0]))
    rho = xr.full_like(ds["flow_rate"], 5200.0)
    fit = analysis.beverloo_fit(ds.assign(settled_bulk_density=rho))
    np.testing.assert_allclose(fit["beverloo_C"], 0.6, rtol=1e-3)
    np.testing.assert_allclose(fit["beverloo_bulk_density"], 5200.0)
    np.testing.assert_allclose(fit["beverloo_C_measured"], 0.6 * 4800.0 / 5200.0, rtol=1e-3)
    np.testing.assert_allclose(fit["beverloo_k"], 1.4, rtol=1e-3)
    plain = analysis.beverloo_fit(ds)
    assert "beverloo_C_measured" not in plain            # no measurement, no column
