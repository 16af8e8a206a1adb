"""Tests of a silo's figures (workflow.figures on a synthetic silo cube): the height axis, the
walls and stagnant zone of figure 2, ilmf_height.png, janssen.png and the Beverloo band."""

import numpy as np
import pytest
import xarray as xr
from matplotlib.collections import PolyCollection

from helpers.synthetic import _direction, make_raw
from test_figures import check_png, cube as cone_cube
from workflow import analysis, figures
from workflow.analysis import literature
from workflow.analysis.coordinate import SILO_DIMS
from workflow.analysis.janssen import janssen_stress
from workflow.analysis.params import silo_geometry
from workflow.analysis.silo import stagnant_zone
from workflow.figures import data as figdata, field as figfield, silo as figsilo

R = 0.005
SILO_DIAMETER = 40.0          # R: R_s = 0.1 m
RS = 0.5 * SILO_DIAMETER * R
THETA = 40.0                  # deg: the synthetic stagnant zone's boundary from the horizontal
SIGMA_INF, LAMBDA = 3000.0, 0.08        # Pa, m: the synthetic settled bed's Janssen law
TOP = 0.25                    # m: the settled surface above the bottom cone's vertex
K_WALL, K_DIRECT, MU_MOB = 0.5, 0.4, 0.3   # the synthetic bed's contact-stress factors
CELL = 0.005


def ilmf(h):
    """The synthetic I_LMF(h): 1 - exp(-h / 0.04), 0.5 at h = 0.04 ln 2."""
    return 1.0 - np.exp(-h / 0.04)


def silo_cube(D=(6.0, 8.0, 10.0, 12.0, 14.0), alpha=(0.0,), noise=0.0, stress=True):
    """A silo's raw cube in its own names (``height``, ``hopper.shape = "silo"``): the centre
    speed falls off the orifice, I_LMF = :func:`ilmf`, a flowing channel r < D/2 + h / tan
    THETA over a stagnant bed (1 % of its speed), and a settled bed whose wall stress follows
    Janssen's law (SIGMA_INF, LAMBDA) below TOP."""
    def v_c(h, D, a):
        return 0.1 * (1.0 + np.exp(-h / 0.03)) * (D / 8.0) ** 2.5

    def v_w(h, D, a):
        return v_c(h, D, a) * ilmf(h)

    raw = make_raw(v_c, v_w, D=D, alpha=alpha, n_rho=30, rho_width=0.01, noise=noise,
                   n_r=int(round(RS / CELL)), n_z=64, cell=CELL,
                   flow=lambda D, a: analysis.beverloo_rate(D * R, 0.6, 1.4) + 0 * a)
    raw.attrs.update({"hopper.shape": "silo", "hopper.silo_diameter": SILO_DIAMETER,
                      "grains.count": 9000, "grains.polydispersity": 0.0})
    # the field: every cell filled, the flowing channel inside the wedge
    geo = silo_geometry(raw)
    r = xr.DataArray(raw["r"].values, dims="r")
    z = xr.DataArray(raw["z"].values, dims="z")
    h = z - geo["z_o"]
    channel = r < 0.5 * geo["D"] + h.clip(0) / np.tan(np.deg2rad(THETA))
    speed = 0.1 * xr.where(channel, 1.0, 0.01)
    n = (40.0 * xr.ones_like(raw["field_n"])).transpose(*raw["field_n"].dims)
    raw["field_n"] = n
    raw["field_sum_v"] = (n * speed * _direction(20.0)).transpose(*raw["field_sum_v"].dims)
    # the settled bed: wall normal force per height bin, sigma_w 2 pi R_s dh
    height = xr.DataArray(raw["rho"].values, dims="rho")     # (renamed below)
    depth = TOP - (geo["z_o"] + height)
    sigma = xr.where(depth > 0, janssen_stress(depth.clip(0), SIGMA_INF, LAMBDA), 0.0)
    raw["settled_wall_fn"] = sigma * 2 * np.pi * RS * 0.01
    raw["settled_wall_contacts"] = xr.where(depth > 0, 50.0, 0.0) + 0 * raw["settled_wall_fn"]
    raw["settled_top"] = TOP + 0.0 * geo["z_o"]
    if stress:      # the contact stress: sigma_zz Janssen's, sigma_w = K_WALL sigma_zz
        szz = sigma / K_WALL
        comps = xr.DataArray(["zz", "rr", "tt", "rz"], dims="stress_component")
        factor = xr.DataArray([1.0, K_DIRECT, K_DIRECT, 0.0], dims="stress_component",
                              coords={"stress_component": comps})
        raw = raw.assign_coords(stress_component=comps)
        raw["settled_stress"] = szz * factor
        raw["settled_stress_contacts"] = xr.where(depth > 0, 300.0, 0.0) + 0 * szz
        raw["settled_wall_ft_z"] = MU_MOB * raw["settled_wall_fn"]
        raw["settled_wall_ft"] = 1.2 * MU_MOB * raw["settled_wall_fn"]
    return raw.rename({k: v for k, v in SILO_DIMS.items() if k in raw.variables})


@pytest.fixture(scope="module")
def sweep():
    """The flat-bottomed silo's D sweep, its figure data and edges."""
    raw = silo_cube()
    ds, edges, notes = figdata.figure_data(raw)
    return raw, ds, edges, notes


def test_the_synthetic_cube_is_a_silos(sweep):
    raw, ds, _, _ = sweep
    assert "height" in raw.dims and "rho" not in raw.dims
    # the figures' data keeps the silo's names: its height and its window along it
    assert analysis.coordinate.is_silo(ds) and "height" in ds.dims and "rho" not in ds.dims
    assert "fit_height_min" in ds and "dense_height_max" in ds and "fit_rho_min" not in ds
    derived = analysis.derive(raw)
    assert np.allclose(derived["stagnant_angle"], THETA, atol=1.5)
    assert np.allclose(derived["janssen_sigma_inf"], SIGMA_INF, rtol=1e-3)


def test_make_figures_draws_a_silo(tmp_path, sweep):
    raw = sweep[0]
    left_out = {}
    paths = figures.make_figures(raw, tmp_path, skipped=left_out.__setitem__)
    names = [p.name for p in paths]
    for name in ("figure2.png", "figure3.png", "flow_rate.png", "ilmf_height.png",
                 "janssen.png"):
        assert name in names, (name, left_out)
    for p in paths:
        check_png(p)
    assert "janssen.png" not in left_out and "ilmf_height.png" not in left_out


def test_a_cones_figures_and_left_out_messages_are_unchanged(tmp_path):
    """No silo figure for a cone, nor any message about one."""
    ds = cone_cube(D=[6.0, 8.0, 16.0, 24.0], alpha=[45.0, 60.0])
    left_out = {}
    paths = figures.make_figures(ds, tmp_path, skipped=left_out.__setitem__)
    assert [p.name for p in paths] == ["figure2.png", "figure3.png", "figure4.png",
                                       "flow_rate.png"]
    assert left_out == {
        "figure1.png": "the cube has no final grain positions (final_position)",
        "convergence.png": "no single averaging window in time (protocol.duration: expected "
                           "one value for the whole dataset (select a single grid point of a "
                           "swept time))",
        "wall_friction.png": "the cube has no grain–wall contact sums (wallc_n, ...)",
        "design_chart.png": "the grid does not sweep both alpha and a wall friction "
                            "(wall.mu_d, wall.mu_s)"}


def test_profiles_are_along_the_height(sweep):
    _, ds, _, notes = sweep
    fig = figures.figure_profiles(ds, "D", [6.0, 10.0, 14.0], {"alpha": 0.0}, notes)
    ax_a, ax_b = fig.axes[:2]
    for ax in (ax_a, ax_b):
        assert ax.get_xlabel() == "h, height above the orifice (m)"
        assert ax.get_xscale() == "linear"
    assert ax_a.get_yscale() == "log"
    h, y = ax_b.get_lines()[1].get_data()          # the first case, inside its window
    expected = ds["I_LMF"].sel(D=6.0, alpha=0.0).values
    ok = np.isfinite(y)
    assert ok.sum() > 5
    assert np.allclose(y[ok], np.interp(h[ok], ds["height"].values, expected))


def test_silo_field_draws_the_walls_and_the_stagnant_zone(sweep):
    _, ds, edges, notes = sweep
    cases = figdata.silo_field_cases(ds)
    assert cases == [(6.0, 0.0), (8.0, 0.0), (10.0, 0.0), (12.0, 0.0), (14.0, 0.0)]
    fig = figfield.figure_silo_field(ds, edges, cases[::2], notes)
    panels = [ax for ax in fig.axes if ax.get_title().startswith("D = ")]
    assert len(panels) == 3
    for ax, (d, a) in zip(panels, cases[::2]):
        walls = [ln for ln in ax.get_lines() if ln.get_gid() == "silo_wall"]
        assert len(walls) == 2
        x, z = walls[0].get_data()
        assert np.allclose(x, [0.5 * d * R, RS, RS]) and np.allclose(z[:2], 0.0)
        # the stagnant edge: per row the boundary of funnel.stagnant_boundary, both sides
        sel = {"D": d, "alpha": a}
        _, _, b = stagnant_zone(ds["speed_field"].sel(sel).transpose("r", "z").values,
                                ds["n_field"].sel(sel).transpose("r", "z").values,
                                edges["r"], edges["z"], 0.0, RS)
        steps = {round(float(ln.get_xdata()[0]), 9) for ln in ax.get_lines()
                 if ln.get_gid() == "stagnant_edge" and ln.get_xdata()[0] > 0
                 and ln.get_xdata()[0] == ln.get_xdata()[1]}
        assert steps == {round(float(v), 9) for v in b.r_b[np.isfinite(b.r_b)]}
        fits = [ln for ln in ax.get_lines() if ln.get_gid() == "stagnant_fit"]
        assert len(fits) == 2
        x, z = fits[0].get_data()
        slope = np.degrees(np.arctan((z[1] - z[0]) / (x[1] - x[0])))
        assert slope == pytest.approx(float(ds["stagnant_angle"].sel(sel)), abs=1e-9)
        assert slope == pytest.approx(THETA, abs=1.5)
        assert "θ = " in ax.get_title()


def test_silo_field_across_alpha_at_one_D():
    raw = silo_cube(D=(8.0,), alpha=(0.0, 30.0, 60.0))
    ds, edges, notes = figdata.figure_data(raw)
    cases = figdata.silo_field_cases(ds)
    assert cases == [(8.0, 0.0), (8.0, 30.0), (8.0, 60.0)]
    fig = figfield.figure_silo_field(ds, edges, cases, notes)
    titles = [ax.get_title().split("\n")[0] for ax in fig.axes if ax.get_title()]
    assert titles == ["α = 0°", "α = 30°", "α = 60°"]
    ax = fig.axes[2]
    x, z = next(ln for ln in ax.get_lines() if ln.get_gid() == "silo_wall").get_data()
    tan = np.tan(np.deg2rad(60.0))
    assert np.allclose(x[:2], [4 * R, RS]) and np.allclose(z[:2], [4 * R * tan, RS * tan])


def test_ilmf_height_draws_each_cases_I_LMF_and_transition_height(sweep):
    raw, ds, _, notes = sweep
    fig = figsilo.figure_ilmf_height(ds, notes)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "h, height above the orifice (m)"
    lines = [ln for ln in ax.get_lines() if ln.get_linestyle() == "-"]
    assert len(lines) == ds.sizes["D"]
    derived = analysis.derive(raw)
    assert "profile" not in derived.dims            # (the synthetic cube has no grid profile)
    for line, d in zip(lines, ds["D"].values):
        h, y = line.get_data()
        truth = derived["I_LMF"].sel(D=d, alpha=0.0)
        assert np.allclose(y, truth.sel(height=h).values)
        assert line.get_label().startswith(f"D = {d:g}R, $h_t$ = ")
    marks = [ln for ln in ax.get_lines() if ln.get_marker() == "o" and ln.get_xdata().size]
    heights = sorted(float(m.get_xdata()[0]) for m in marks)
    assert np.allclose(heights, sorted(derived["transition_height"].values.ravel()))
    assert all(float(m.get_ydata()[0]) == 0.5 for m in marks)
    assert np.allclose(heights, 0.04 * np.log(2), atol=0.005)       # the synthetic law
    level = [ln for ln in ax.get_lines() if ln.get_linestyle() == "--"]
    assert len(level) == 1 and np.allclose(level[0].get_ydata(), 0.5)
    handles = fig.legends[0].get_texts()
    assert "transition level 0.5" in [t.get_text() for t in handles]


def test_janssen_draws_the_points_the_fit_and_the_hydrostatic_line(sweep):
    raw, ds, _, notes = sweep
    fig = figsilo.figure_janssen(ds, notes)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "d, depth below the settled surface (m)"
    assert ax.get_ylabel() == "wall normal stress σ$_w$ (Pa)"
    fits = [ln for ln in ax.get_lines() if ln.get_gid() == "janssen_fit"]
    assert len(fits) == ds.sizes["D"]
    for line, d in zip(fits, ds["D"].values):
        sel = {"D": d, "alpha": 0.0}
        x, y = line.get_data()
        s_inf = float(ds["janssen_sigma_inf"].sel(sel))
        lam = float(ds["janssen_length"].sel(sel))
        assert np.allclose(y, janssen_stress(x, s_inf, lam))
        assert s_inf == pytest.approx(SIGMA_INF, rel=1e-3)
    # the points: wall_stress_settled at depth settled_top - height (z_o = 0, flat bottom)
    points = [ln for ln in ax.get_lines() if ln.get_marker() == "o" and ln.get_xdata().size]
    x, y = points[0].get_data()
    stress = ds["wall_stress_settled"].sel(D=6.0, alpha=0.0)
    assert np.allclose(y, stress.sel(height=TOP - x, method="nearest").values)
    hydro = next(ln for ln in ax.get_lines() if ln.get_gid() == "hydrostatic")
    x, y = hydro.get_data()
    rho_b = float(ds["settled_bulk_density"].mean())
    assert np.allclose(y, rho_b * 10.0 * x)


def test_janssen_b_draws_the_vertical_stress_its_fit_and_the_prediction(sweep):
    raw, ds, _, notes = sweep
    full, _ = figdata.janssen_data(raw)
    assert full["janssen_K_wall"].values == pytest.approx(K_WALL, rel=1e-9)
    assert full["janssen_mu_mobilised"].values == pytest.approx(MU_MOB, rel=1e-9)
    fig = figsilo.figure_janssen(full, notes)
    assert len(fig.axes) == 3
    ax = fig.axes[1]
    assert ax.get_ylabel() == "mean vertical stress σ$_{zz}$ (Pa)"
    fits = [ln for ln in ax.get_lines() if ln.get_gid() == "vertical_fit"]
    preds = [ln for ln in ax.get_lines() if ln.get_gid() == "janssen_prediction"]
    assert len(fits) == len(preds) == ds.sizes["D"]
    sel = {"D": 6.0, "alpha": 0.0}
    x, y = fits[0].get_data()
    assert np.allclose(y, janssen_stress(x, SIGMA_INF / K_WALL, LAMBDA), rtol=1e-3)
    lam_p = float(full["janssen_length_predicted"].sel(sel))
    assert lam_p == pytest.approx(2 * RS / (4 * 0.8 * K_WALL))       # mu_w: the paper's 0.8
    rho_b = float(full["settled_bulk_density"].sel(sel))
    x, y = preds[0].get_data()
    assert np.allclose(y, janssen_stress(x, rho_b * 10.0 * lam_p, lam_p))
    # Janssen with the measured friction, where its length lies within the bed
    lam_m = full["janssen_length_mobilised"].values.ravel()
    mobil = [ln for ln in ax.get_lines() if ln.get_gid() == "janssen_mobilised"]
    deepest = max(float(ln.get_xdata().max()) for ln in preds)
    assert len(mobil) == int(np.sum((lam_m > 0) & (lam_m < deepest)))
    for ln in mobil:
        x, y = ln.get_data()
        lam = float(lam_m[0])
        assert np.allclose(y / y[-1], (1 - np.exp(-x / lam)) / (1 - np.exp(-x[-1] / lam)))
    # (c): the mobilised friction F_t,z / f_n per bin, against the walls' mu_s and mu_d
    mob = fig.axes[2]
    pts = [ln for ln in mob.get_lines() if ln.get_gid() == "mobilised"]
    assert len(pts) == ds.sizes["D"]
    assert np.allclose(pts[0].get_data()[1], MU_MOB, rtol=1e-9)
    levels = sorted(ln.get_ydata()[0] for ln in mob.get_lines()
                    if ln.get_gid() in ("wall_mu_s", "wall_mu_d"))
    assert levels == pytest.approx([0.6, 0.8])          # the paper's wall friction
    # the legend names the cases and the line styles, below the panels: nothing clipped
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "D = 6R" in texts and "Janssen's fit" in texts
    check_rendered_inside(fig)


def check_rendered_inside(fig):
    """Every text of the figure (title, labels, legend) lies inside the canvas."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    items = [fig._suptitle, *fig.legends] + [t for ax in fig.axes for t in
                                             (ax.title, ax._left_title, ax.xaxis.label,
                                              ax.yaxis.label)]
    for item in items:
        if item is None or (hasattr(item, "get_text") and not item.get_text()):
            continue
        ext = item.get_window_extent(renderer)
        assert ext.x0 >= box.x0 - 1 and ext.x1 <= box.x1 + 1, item
        assert ext.y0 >= box.y0 - 1 and ext.y1 <= box.y1 + 1, item


def test_janssen_mass_draws_the_slices_the_floor_and_janssens_curve(sweep):
    raw = sweep[0]
    full, notes = figdata.janssen_data(raw)
    fig = figsilo.figure_janssen_mass(full, notes)
    ax = fig.axes[0]
    sel = {"D": 8.0, "alpha": 0.0}
    points = [ln for ln in ax.get_lines() if ln.get_gid() == "slice_mass"]
    assert len(points) == full.sizes["D"]
    x, y = points[1].get_data()
    rho_b = float(full["settled_bulk_density"].sel(sel))
    area = np.pi * RS ** 2
    depth = x / (rho_b * area)
    szz = full["vertical_stress_settled"].sel(sel).sel(height=TOP - depth, method="nearest")
    assert np.allclose(y, szz.values * area / 10.0)
    # Janssen's saturation mass M = rho_b A lambda_p, reached deep in the bed
    lam_p = float(full["janssen_length_predicted"].sel(sel))
    pred = [ln for ln in ax.get_lines() if ln.get_gid() == "janssen_prediction"][1]
    mm, m_app = pred.get_data()
    assert np.allclose(m_app, rho_b * area * lam_p * -np.expm1(-mm / (rho_b * area * lam_p)))
    check_rendered_inside(fig)


def test_janssen_shows_every_case_of_a_study_that_sweeps_a_contact_parameter():
    raw = silo_cube(D=(8.0,))
    two = xr.concat([raw, raw.assign(settled_wall_fn=0.5 * raw["settled_wall_fn"])],
                    dim=xr.DataArray([100.0, 5000.0], dims="contact.kt",
                                     attrs={"units": "N m-1"}),
                    data_vars=["settled_wall_fn"], coords="minimal", compat="override")
    full, notes = figdata.janssen_data(two)
    fig = figsilo.figure_janssen(full, notes)
    texts = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "contact.kt = 100 N m-1" in texts and "contact.kt = 5000 N m-1" in texts
    fits = [ln for ln in fig.axes[0].get_lines() if ln.get_gid() == "janssen_fit"]
    assert len(fits) == 2


def test_janssen_without_the_contact_stress_is_one_panel_and_no_mass_figure(tmp_path):
    raw = silo_cube(D=(8.0,), stress=False)
    left_out = {}
    names = [p.name for p in figures.make_figures(raw, tmp_path, skipped=left_out.__setitem__)]
    assert "janssen.png" in names and "janssen_mass.png" not in names
    assert left_out["janssen_mass.png"].startswith("the cube has no contact stress")
    full, notes = figdata.janssen_data(raw)
    assert len(figsilo.figure_janssen(full, notes).axes) == 1


def test_janssen_is_left_out_without_contacts(tmp_path):
    raw = silo_cube(D=(8.0,))
    raw["settled_wall_contacts"] = 0.0 * raw["settled_wall_contacts"]
    left_out = {}
    names = [p.name for p in figures.make_figures(raw, tmp_path, skipped=left_out.__setitem__)]
    assert "janssen.png" not in names and "ilmf_height.png" in names
    assert left_out["janssen.png"].startswith("no case has grain–wall contacts below the "
                                              "settled surface")


def test_flow_rate_of_a_silo_has_the_literature_band(sweep):
    _, ds, _, notes = sweep
    fig = figures.figure_flow_rate(ds, notes)
    ax = fig.axes[0]
    band = [c for c in ax.collections if isinstance(c, PolyCollection)
            and c.get_gid() == "literature_band"]
    assert len(band) == 1
    vertices = band[0].get_paths()[0].vertices
    d = vertices[:, 0]
    low, high = literature.beverloo_band(d * R, R, 8000.0)
    assert np.all((vertices[:, 1] >= low - 1e-9 * high) & (vertices[:, 1] <= high * (1 + 1e-9)))
    assert ax.get_lines(), "the Beverloo fit is drawn"
    cone = figures.figure_flow_rate(figdata.figure_data(cone_cube(D=[6.0, 8.0, 16.0],
                                                                  alpha=[60.0]))[0])
    assert not [c for c in cone.axes[0].collections if c.get_gid() == "literature_band"]


def test_a_clogged_silo_is_named_but_not_drawn(sweep):
    """A clogged silo's bed creeps at rest: its I_LMF is noise. Figure 3 names it in the legend
    ("not drawn") and draws the others; ilmf_height.png leaves it out."""
    _, ds, _, notes = sweep
    ds = ds.copy()
    stopped = xr.full_like(ds["I_MF"].isel({k: 0 for k in ds["I_MF"].dims
                                            if k not in ("D", "alpha")}, drop=True), np.nan)
    stopped.loc[{"D": 6.0}] = 0.04
    ds["flow_stopped_at"] = stopped
    fig = figures.figure_profiles(ds, "D", [6.0, 10.0, 14.0], {"alpha": 0.0}, notes)
    texts = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert any(t.startswith("D = 6R, clogged at 0.04 s (not drawn)") for t in texts)
    ax_b = fig.axes[1]
    drawn = [ln for ln in ax_b.get_lines() if len(ln.get_xdata()) and ln.get_label()[:1] != "_"]
    assert [ln.get_label().split(",")[0] for ln in drawn] == ["D = 10R", "D = 14R"]
    fig = figsilo.figure_ilmf_height(ds, notes)
    labels = [ln.get_label() for ln in fig.axes[0].get_lines() if ln.get_linestyle() == "-"]
    assert not any(lab.startswith("D = 6R") for lab in labels) and len(labels) == 4
