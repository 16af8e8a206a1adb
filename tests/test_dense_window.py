"""The default window ends where the bed stops being dense: the solid fraction along rho, its
volumes against a Monte Carlo of the engine's binning, the rule on synthetic beds with a free
surface, and the note of a case without a window in the cube, the tables and the figures."""

import csv

import numpy as np
import pytest
import xarray as xr

from helpers.synthetic import make_raw
from workflow import analysis, figures
from workflow.analysis.window import dense_window
from workflow.report.tables import write_tables
from workflow.atomic import write_netcdf
from workflow.figures import data as figdata

R = 0.005
WIDTH = 0.01        # the synthetic rho bins (m)
DENSE, FALLING = 0.6, 0.05


def bed(surface=None, dilute_D=None, noise=0.0, **kw):
    """A synthetic raw dataset whose bed has the solid fraction DENSE up to rho = surface (m;
    no surface: everywhere) and FALLING above it (grains falling through the axis keep every
    bin covered); the whole bed FALLING at D = dilute_D. ``noise``: relative scatter of the
    solid fraction bin by bin."""
    scatter = np.random.default_rng(4).standard_normal(kw.get("n_rho", 30))

    def fraction(rho, D, alpha):
        nu = DENSE * (1 + noise * xr.DataArray(scatter[:rho.size], dims="rho"))
        if surface is not None:
            nu = xr.where(rho <= surface, nu, FALLING)
        if dilute_D is not None:
            nu = xr.where(D == dilute_D, FALLING, nu)
        return nu + 0 * D * alpha

    kw.setdefault("n_r", 4)
    kw.setdefault("n_z", 4)
    kw.setdefault("duration", 2.0)
    kw.setdefault("noise", 0.02)
    return make_raw(solid_fraction=fraction, **kw)


# --------------------------------------------------------------------------- solid fraction
def test_solid_fraction_recovers_the_synthetic_bed():
    ds = bed(surface=0.15, D=[8.0, 16.0], alpha=[45.0, 60.0])
    frac = analysis.solid_fraction(ds)
    want = xr.where(ds["rho"] <= 0.15, DENSE, FALLING)
    for region in ("center", "wall"):
        got = frac[f"solid_fraction_{region}"]
        ok = got.notnull()
        assert int(ok.sum()) > 0.8 * got.size        # NaN only below the orifice plane
        np.testing.assert_allclose(got.where(ok), want.broadcast_like(got).where(ok),
                                   rtol=1e-10)
    # 111 snapshots: steps 50..160 of 10 ms at sample_interval 5 ms ... per the engine's rule
    ds.attrs.update({"protocol.sample_interval": 0.005, "protocol.average_start": 0.25,
                     "protocol.duration": 0.8, "protocol.dt": 1e-5})
    assert float(analysis.snapshots(ds)) == 111.0
    assert analysis.solid_fraction(make_raw().drop_vars(["center_n", "wall_n"])) is None


def _monte_carlo(ds, n=2_000_000, seed=0):
    """Volumes (m3) per rho bin of the axis and wall regions where the engine bins grain
    centres (sim/kernels/binning.py: inside the cone, above the orifice plane) and a centre
    can be (at least a grain radius from the wall), from uniform points in a cylinder around
    the cone."""
    alpha = float(ds["alpha"]) if "alpha" in ds.coords else float(ds.attrs["hopper.alpha"])
    D = float(ds["D"]) if "D" in ds.coords else float(ds.attrs["hopper.D"])
    tan_a, sin_a = np.tan(np.deg2rad(alpha)), np.sin(np.deg2rad(alpha))
    edges = np.append(ds["rho_bnds"].values[:, 0], ds["rho_bnds"].values[-1, 1])
    top = edges[-1]
    rng = np.random.default_rng(seed)
    r_box = top / np.sqrt(1 + tan_a ** 2)
    r = r_box * np.sqrt(rng.uniform(size=n))
    z = rng.uniform(0.0, top, size=n)
    rho = np.hypot(r, z)
    wall_dist = (z / tan_a - r) * sin_a
    binned = (z >= D * R / 2 * tan_a) & (wall_dist >= R) & (rho < top)
    if "phi_frac" in ds.dims:
        nphi = ds.sizes["phi_frac"]
        m = np.minimum((np.arctan2(r, z) / (np.deg2rad(90 - alpha) / nphi)).astype(int),
                       nphi - 1)
        regions = {"center": m < 2, "wall": m >= nphi - 2}
    else:
        regions = {"center": r < 2 * R, "wall": wall_dist < 2 * R}
    box = np.pi * r_box ** 2 * top
    return {k: np.histogram(rho[binned & sel], edges)[0] * box / n
            for k, sel in regions.items()}, box / n


@pytest.mark.parametrize("grid", [False, True])
@pytest.mark.parametrize("D, alpha", [(8.0, 60.0), (24.0, 45.0), (8.0, 85.0)])
def test_region_volumes_match_a_monte_carlo_of_the_binning(grid, D, alpha):
    rho = 0.005 + WIDTH * np.arange(20 if alpha < 80 else 45)   # 85 deg: the orifice at 0.23 m
    ds = xr.Dataset(coords={"D": [D], "alpha": [alpha], "rho": rho},
                    attrs={"grains.radius": R, "bins.band_width": 2.0,
                           "grains.polydispersity": 0.0})   # the Monte Carlo's cut: R
    ds["rho_bnds"] = (("rho", "nv"), np.stack([rho - WIDTH / 2, rho + WIDTH / 2], -1))
    if grid:
        frac = np.linspace(0, 1, 11)
        ds = ds.assign_coords(phi_frac=0.5 * (frac[1:] + frac[:-1]))
        ds["phi_frac_bnds"] = (("phi_frac", "nv"), np.stack([frac[:-1], frac[1:]], -1))
    got = analysis.region_volumes(ds)
    want, per_point = _monte_carlo(ds.isel(D=0, alpha=0))
    for region in ("center", "wall"):
        v = got[region].squeeze().values
        sigma = np.sqrt(np.maximum(want[region], per_point) * per_point)   # Poisson
        assert np.all(np.abs(v - want[region]) <= 4 * sigma + 1e-3 * v), region
        assert v[-1] > 0


# --------------------------------------------------------------------------- the rule
@pytest.mark.parametrize("surface", [0.125, 0.15, 0.2])
@pytest.mark.parametrize("noise", [0.0, 0.15])
def test_the_window_ends_at_the_free_surface(surface, noise):
    ds = bed(surface=surface, noise=noise)
    w = dense_window(ds)
    hi = float(w["fit_rho_max"].squeeze())
    assert abs(hi - surface) <= WIDTH, (hi, surface)
    assert float(w["dense_rho_max"].squeeze()) == pytest.approx(hi)
    assert str(w["window_note"].squeeze().values) == ""
    # the coverage rule alone (every bin has samples) reaches far above the surface
    _, old = analysis.default_window(make_raw(n_r=4, n_z=4, duration=2.0))
    assert float(old.squeeze()) > surface + 3 * WIDTH


def _with_grid(ds, n_phi=10):
    """``ds`` with (rho, phi) grid counts of the same bed: the first and the last two columns
    hold the centre and the wall band's samples scaled to their volumes, the others the mean
    of the two; the velocity sums are the centre band's mean velocity."""
    band = analysis.region_volumes(ds)
    frac = np.linspace(0, 1, n_phi + 1)
    ds = ds.assign_coords(phi_frac=0.5 * (frac[1:] + frac[:-1]))
    ds["phi_frac_bnds"] = (("phi_frac", "nv"), np.stack([frac[:-1], frac[1:]], -1))
    grid = analysis.region_volumes(ds)
    axis, wall = (ds[f"{r}_n"] * (grid[r] / band[r]).fillna(0.0) / 2 for r in ("center", "wall"))
    columns = [axis] * 2 + [0.5 * (axis + wall)] * (n_phi - 4) + [wall] * 2
    n = xr.concat(columns, dim="phi_frac").transpose(*ds["center_n"].dims, "phi_frac")
    ds["grid_n"] = n
    mean = (ds["center_sum_v"] / ds["center_n"]).fillna(0.0)
    ds["grid_sum_v"] = (ds["grid_n"] * mean).transpose(*ds["grid_n"].dims, "component")
    return ds


def test_a_steep_cone_whose_wall_columns_hold_no_centre_near_the_orifice_keeps_its_window():
    """At alpha = 85 deg the wall's two grid columns (1 deg wide) are narrower than a grain
    radius up to rho = R / (0.2 phi_w) = 0.29 m, above the window's start (0.26 m): no centre
    fits there, the region has no volume and its solid fraction is NaN, which must not end
    the dense bed (it did: "dense bed too shallow: 0 rho bins")."""
    ds = _with_grid(bed(surface=0.45, alpha=[85.0], n_rho=60))
    vol = analysis.region_volumes(ds)["wall"].squeeze()
    rho = ds["rho"]
    assert (vol.where((rho > 0.23) & (rho < 0.28)).fillna(0) == 0).all()
    assert (vol.where(rho > 0.3).dropna("rho") > 0).all()
    frac = analysis.solid_fraction(ds)["solid_fraction_wall"].squeeze()
    assert frac.sel(rho=0.265, method="nearest").isnull()
    w = dense_window(ds)
    assert str(w["window_note"].squeeze().values) == ""
    assert abs(float(w["dense_rho_max"].squeeze()) - 0.45) <= WIDTH
    assert (abs(w["fit_rho_max"].squeeze() - 0.45) <= WIDTH).all()


def test_with_the_grid_profiles_the_note_is_over_the_grid_dimensions_only():
    ds = _with_grid(bed(surface=0.15, D=[8.0, 24.0], dilute_D=24.0))
    frac = analysis.solid_fraction(ds)
    np.testing.assert_allclose(frac["solid_fraction_center"].sel(D=8.0).sel(rho=[0.105, 0.205],
                                                                        method="nearest"),
                               [[DENSE, FALLING]], rtol=1e-10)
    w = dense_window(ds)
    assert set(w["fit_rho_max"].dims) == {"profile", "D", "alpha"}
    for name in ("fit_rho_min", "dense_rho_max", "window_note"):
        assert w[name].dims == ("D", "alpha"), name
    assert w["window_note"].sel(D=24.0).item().startswith("dilute")
    assert w["window_note"].sel(D=8.0).item() == ""
    assert abs(w["dense_rho_max"].sel(D=8.0).item() - 0.15) <= WIDTH
    assert (abs(w["fit_rho_max"].sel(D=8.0) - 0.15) <= WIDTH).all()


@pytest.mark.parametrize("top", [None, 0.16])
def test_a_dense_bed_keeps_the_coverage_window(top):
    """A bed dense up to its last sample: today's window, also where the coverage rule makes
    it short (samples up to 0.16 m: at D = 16R, alpha = 60 deg a window of one bin, while
    the dense bed holds five above rho_min = 0.11 m)."""
    rho_top = None if top is None else (lambda D, a: top + 0 * D * a)
    dense = analysis.derive(bed(D=[8.0, 16.0], alpha=[45.0, 60.0], rho_top=rho_top))
    plain = analysis.derive(make_raw(D=[8.0, 16.0], alpha=[45.0, 60.0], n_r=4, n_z=4,
                                     duration=2.0, noise=0.02, rho_top=rho_top))
    for name in ("fit_rho_min", "fit_rho_max"):
        xr.testing.assert_allclose(dense[name], plain[name])
    xr.testing.assert_allclose(dense["I_MF"], plain["I_MF"])
    assert (dense["window_note"] == "").all() and (plain["window_note"] == "").all()
    assert plain["dense_rho_max"].isnull().all()          # no solid fraction: no dense top


def test_a_dilute_case_has_no_window_and_says_why():
    out = analysis.derive(bed(D=[8.0, 24.0], dilute_D=24.0))
    fine, dilute = out.sel(D=8.0).squeeze(), out.sel(D=24.0).squeeze()
    assert str(fine["window_note"].values) == ""
    assert str(dilute["window_note"].values) == \
        f"dilute: no dense window (axis solid fraction {FALLING:.2f} < 0.3)"
    for name in ("fit_rho_max", "I_MF", "I_MF_err", "exponent_center", "exponent_wall",
                 "exponent_center_err", "I_LMF_low", "I_LMF_top"):
        assert np.isnan(dilute[name].values).all(), name
        assert np.isfinite(fine[name].values).all(), name
    assert int(dilute["mass_flow"]) == -1
    assert np.isnan(float(dilute["dense_rho_max"])) and np.isfinite(float(fine["dense_rho_max"]))
    assert np.isfinite(dilute["v_center"]).any()          # the profiles themselves stay


def test_a_shallow_dense_bed_has_no_window():
    # rho_min = 0.07; samples up to 0.135, so the dense value is the median of the bins at
    # 0.075-0.095 and the dense bed holds two bins, 0.075 and 0.085 (the coverage rule alone:
    # 0.075-0.105, four bins)
    ds = bed(surface=0.09, rho_top=lambda D, a: 0.14 + 0 * D * a)
    w = dense_window(ds)
    assert str(w["window_note"].squeeze().values) == "dense bed too shallow: 2 rho bins (< 4)"
    assert np.isnan(float(w["fit_rho_max"].squeeze()))
    # a window given in full is used as given, without a note
    out = analysis.derive(ds, rho_min=0.07, rho_max=0.2)
    assert np.isfinite(float(out["I_MF"].squeeze()))
    assert str(out["window_note"].squeeze().values) == ""


def test_the_note_survives_netcdf_and_the_accessor(tmp_path):
    out = analysis.derive(bed(D=[8.0, 24.0], dilute_D=24.0))
    path = write_netcdf(out, tmp_path / "cube.nc")
    back = xr.load_dataset(path)
    assert back["window_note"].dims == ("D", "alpha")
    assert back["window_note"].sel(D=24.0).item().startswith("dilute: no dense window")
    assert back["window_note"].sel(D=8.0).item() == ""
    stored = back.drop_vars([v for v in back.data_vars if v.endswith(("_n", "_sum_v",
                                                                     "_sum_v2"))])
    window = stored.hopper.window()
    assert window["window_note"].sel(D=24.0).item().startswith("dilute")
    assert window["fit_rho_max"].sel(D=24.0).isnull().all()
    again = analysis.derive(stored)
    assert again["window_note"].sel(D=24.0).item().startswith("dilute")
    # pooling replicas drops the derived note; deriving the pooled sums makes it again
    rep = bed(D=[8.0, 24.0], dilute_D=24.0, extra={"replica": [0, 1]})
    pooled = analysis.derive(analysis.pool(analysis.derive(rep)))
    assert pooled["window_note"].sel(D=24.0).item().startswith("dilute")
    assert pooled["window_note"].sel(D=8.0).item() == ""


# --------------------------------------------------------------------------- tables, figures
def test_the_tables_print_the_note_in_place_of_the_numbers(tmp_path):
    texts = write_tables(bed(D=[8.0, 24.0], dilute_D=24.0), tmp_path)
    note = f"dilute: no dense window (axis solid fraction {FALLING:.2f} < 0.3)"
    rows = [line for line in texts["exponents"].splitlines() if line.startswith("| 24 |")]
    assert rows == [f"| 24 | 60 | 0.150 | — | {note} | {note} |"]
    fine = [line for line in texts["exponents"].splitlines() if line.startswith("| 8 |")]
    assert len(fine) == 1 and "dilute" not in fine[0] and "nan" not in fine[0]
    assert f"| {note} | undetermined |" in texts["imf"]
    assert "the reason stands in place of its numbers" in texts["imf"]
    with open(tmp_path / "exponents.csv") as fh:
        by_d = {float(r["D"]): r for r in csv.DictReader(fh)}
    assert by_d[24.0]["window_note"] == note and by_d[24.0]["exponent_center"] == ""
    assert by_d[8.0]["window_note"] == ""
    # a study where every case has its window keeps its columns
    plain = write_tables(bed(D=[8.0, 16.0]), tmp_path / "plain")
    assert "in place of its numbers" not in plain["exponents"]
    with open(tmp_path / "plain" / "exponents.csv") as fh:
        assert "window_note" not in next(csv.reader(fh))


def test_the_profile_figures_leave_a_case_without_window_out(tmp_path, capsys):
    ds = bed(surface=0.2, D=[8.0, 16.0, 24.0], alpha=[60.0], dilute_D=24.0)
    data, _, notes = figdata.figure_data(ds)
    drawn, left_out = figdata.profile_cases(data, "D", {"alpha": 60.0})
    assert drawn == [8.0, 16.0]
    assert list(left_out) == [24.0] and left_out[24.0].startswith("dilute: no dense window")
    fig = figures.figure_profiles(data, "D", drawn, {"alpha": 60.0}, notes, left_out)
    assert "left out: D = 24R (dilute: no dense window" in fig._suptitle.get_text()
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert [x.split(",")[0] for x in labels] == ["D = 8R", "D = 16R"]
    # the profiles stop at the top of the dense bed
    for line in fig.axes[0].get_lines():
        assert np.nanmax(np.asarray(line.get_xdata(), float)) <= 0.2
    from workflow.cli import _figures
    _figures(ds, tmp_path)
    err = capsys.readouterr().err
    assert "hopper: figure3.png (D = 24R) not drawn: dilute: no dense window" in err
