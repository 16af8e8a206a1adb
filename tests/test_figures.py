"""Tests of workflow.figures on small synthetic cubes."""

import numpy as np
import pytest
from matplotlib import image

from helpers.synthetic import make_raw
from workflow import analysis, figures
from workflow.figures import data as figdata, profiles as figprofiles, style as plotstyle

R = 0.005
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def cube(**kw):
    kw.setdefault("n_r", 10)
    kw.setdefault("n_z", 20)
    kw.setdefault("duration", 2.0)
    kw.setdefault("noise", 0.05)
    kw.setdefault("flow", lambda D, a: analysis.beverloo_rate(D * R, 0.6, 1.4) + 0 * a)
    kw.setdefault("field_speed", lambda r, z, D, a: 0.01 * (D / 8) ** 2.5
                  * ((r ** 2 + z ** 2) / 0.01) ** -1.0)
    return make_raw(**kw)


def check_png(path, min_bytes=8000):
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, path
    assert len(data) > min_bytes, (path, len(data))
    pixels = image.imread(path)
    assert pixels.std() > 0.05, f"{path} looks blank"
    return pixels


def test_make_figures_writes_the_four_pngs(tmp_path):
    ds = cube(D=[6.0, 8.0, 16.0, 24.0], alpha=[45.0, 60.0])
    paths = figures.make_figures(ds, tmp_path / "figs")
    assert [p.name for p in paths] == ["figure2.png", "figure3.png", "figure4.png",
                                       "flow_rate.png"]
    for p in paths:
        assert p.exists()
        check_png(p)
    # 200 dpi: figure 3 is two journal columns (6.8 in) wide, give or take the layout
    width = image.imread(paths[1]).shape[1]
    assert abs(width - 6.8 * plotstyle.DPI) < 0.05 * 6.8 * plotstyle.DPI
    leftovers = [p for p in (tmp_path / "figs").iterdir() if p.suffix != ".png"
                 or p.name.startswith(".")]
    assert leftovers == []


def test_degenerate_grid_one_D_one_alpha(tmp_path):
    ds = cube(D=[8.0], alpha=[60.0])
    paths = figures.make_figures(ds, tmp_path)
    assert {p.name for p in paths} == {"figure2.png", "figure3.png", "figure4.png",
                                       "flow_rate.png"}
    for p in paths:
        check_png(p)
    data, _, notes = figdata.figure_data(ds)
    fig = figures.figure_flow_rate(data, notes)
    assert "needs ≥ 3 D" in fig._suptitle.get_text()


def test_single_task_without_grid_dims(tmp_path):
    ds = cube().isel(D=0, alpha=0, drop=True)
    ds.attrs.update({"hopper.D": 8.0, "hopper.alpha": 45.0})
    data, edges, _ = figdata.figure_data(ds)
    assert data["v_center"].dims[:2] == ("D", "alpha")
    assert data["alpha"].values.tolist() == [45.0] and data["D"].values.tolist() == [8.0]
    paths = figures.make_figures(ds, tmp_path)
    assert len(paths) == 4


def test_figure2_panels_and_cone_wall():
    ds = cube(D=[6.0, 8.0, 16.0, 24.0], alpha=[60.0])
    data, edges, notes = figdata.figure_data(ds)
    fig = figures.figure_field(data, edges, 60.0, [8.0, 16.0, 24.0], notes)
    panels = [ax for ax in fig.axes if ax.get_title().startswith("D = ")]
    assert [ax.get_title() for ax in panels] == ["D = 8R", "D = 16R", "D = 24R"]
    for ax in panels:
        slopes = []
        for line in ax.get_lines():
            x, y = line.get_xdata(), line.get_ydata()
            slopes.append((y[-1] - y[0]) / (x[-1] - x[0]))
        assert np.allclose(sorted(slopes), [-np.tan(np.deg2rad(60)), np.tan(np.deg2rad(60))])
    colorbar = [ax for ax in fig.axes if "m s" in ax.get_ylabel() and ax not in panels]
    assert colorbar, "shared colour bar with units"


def test_figure2_frames_the_bed_not_the_whole_grid():
    """The (r, z) grid spans the widest cone of a study (α = 75° is three times as wide as
    60° at the top): a 60° panel ends just past its cone wall, not at the grid's edge."""
    ds = cube(D=[8.0, 16.0], alpha=[60.0], n_r=40)
    data, edges, notes = figdata.figure_data(ds)
    assert edges["r"].max() > 0.35
    fig = figures.figure_field(data, edges, 60.0, [8.0, 16.0], notes)
    for ax in (ax for ax in fig.axes if ax.get_title().startswith("D = ")):
        wall = max(np.max(line.get_xdata()) for line in ax.get_lines())
        assert wall == pytest.approx(0.2 / np.tan(np.deg2rad(60.0)), rel=0.1)
        assert ax.get_xlim() == pytest.approx((-1.04 * wall, 1.04 * wall), rel=0.02)


def test_field_diameters_fall_back_to_the_grid():
    assert figdata.field_diameters(np.array([6.0, 8.0, 16.0, 24.0]), None) == [8.0, 16.0, 24.0]
    assert figdata.field_diameters(np.array([6.0, 12.0]), None) == [6.0, 12.0]
    assert figdata.field_diameters(np.array([5.0, 6.0, 7.0, 9.0, 10.0]), None) == [5.0, 7.0,
                                                                                   10.0]
    # no value wanted: the one nearest the default; a wanted value wins over the default
    assert figdata.nearest_value(np.array([45.0, 75.0]), None, 55.0) == 45.0
    assert figdata.nearest_value(np.array([45.0, 75.0]), None, 65.0) == 75.0
    assert figdata.nearest_value(np.array([75.0, 45.0]), None, 50.0) == 45.0
    assert figdata.nearest_value(np.array([45.0, 75.0]), 70.0, 50.0) == 75.0
    assert figdata.nearest_value(np.array([45.0, 60.0, 75.0]), None, 60.0) == 60.0
    assert figdata.nearest_value(np.array([]), 70.0, 60.0) is None


def test_profiles_skip_missing_points_and_label_axes():
    ds = cube(D=[6.0, 8.0, 12.0], alpha=[60.0])
    ds["center_n"].loc[dict(D=12.0)] = 0.0  # the D = 12 task failed
    data, _, notes = figdata.figure_data(ds)
    d_values = list(figdata.with_data(data, "v_center", "D", {"alpha": 60.0}))
    assert d_values == [6.0, 8.0]
    fig = figures.figure_profiles(data, "D", d_values, {"alpha": 60.0}, notes)
    ax_a, ax_b = fig.axes[:2]
    assert ax_a.get_xscale() == "log" and ax_a.get_yscale() == "log"
    assert "m s" in ax_a.get_ylabel() and "(m)" in ax_a.get_xlabel()
    # per D: centre solid, wall dashed, each drawn faded over all bins and at full strength
    # inside the fit window
    styles = [(line.get_linestyle(), line.get_alpha()) for line in ax_a.get_lines()]
    faded = figprofiles.FADED
    assert styles == [("-", faded), ("-", None), ("--", faded), ("--", None)] * 2
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert len(labels) == 2 and labels[0].startswith("D = 6R") and "I_{MF}" in labels[0]
    keys = [t.get_text() for t in ax_a.get_legend().get_texts()]
    assert keys == ["centre $v_c$", "wall $v_w$", "outside the fit window"]


def test_profiles_outside_the_fit_window_are_faded_and_do_not_set_the_scale():
    ds = cube(D=[8.0], alpha=[60.0])
    data, _, notes = figdata.figure_data(ds)
    lo, hi = float(data["fit_rho_min"].squeeze()), float(data["fit_rho_max"].squeeze())
    rho = data["rho"].values
    top = rho > hi
    assert top.any() and (rho < lo).any()
    data["I_LMF"].loc[dict(rho=rho[top])] = 7.0      # the free surface's spike
    fig = figures.figure_profiles(data, "D", [8.0], {"alpha": 60.0}, notes)
    ax_a, ax_b = fig.axes[:2]
    faded, strong = ax_b.get_lines()[:2]             # then the line I_LMF = 1
    x, y = np.asarray(strong.get_xdata()), np.asarray(strong.get_ydata())
    inside = (x >= lo) & (x <= hi)
    assert np.all(np.isnan(y[~inside])) and np.all(np.isfinite(y[inside]))
    assert np.nanmax(faded.get_ydata()) == 7.0 and faded.get_alpha() == figprofiles.FADED
    assert ax_b.get_ylim()[1] < 2.0                   # the window's scale, not the spike's


def test_a_clogged_case_is_named_and_kept_out_of_the_flow_rate_figure():
    ds = cube(D=[6.0, 8.0, 12.0], alpha=[60.0])
    m = ds["discharged_mass"]
    stuck = m.where(ds["time"] <= 0.8, m.sel(time=0.8, method="nearest"))
    ds["discharged_mass"] = m.where(ds["D"] != 6.0, stuck).transpose(*m.dims)
    data, _, notes = figdata.figure_data(ds)
    fig = figures.figure_profiles(data, "D", [6.0, 8.0, 12.0], {"alpha": 60.0}, notes)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels[0] == "D = 6R, clogged at 0.80 s", labels
    assert "I_{MF}" in labels[1] and "clogged" not in labels[1]
    fig = figures.figure_flow_rate(data, notes)
    points = [line for line in fig.axes[0].get_lines() if line.get_marker() == "o"]
    assert sorted(np.asarray(points[0].get_xdata()).tolist()) == [8.0, 12.0]
    notes = [t.get_text() for t in fig.texts]
    assert any("clogged: D = 6R, α = 60°" in t for t in notes), notes


def test_a_clogged_case_is_left_out_of_the_convergence_figure_with_a_note():
    """A bed at rest above an arch has per-block exponents that are noise (the paper study's
    D = 6R, alpha = 45 deg gave -2 against +2.5): the stationarity figure names it instead."""
    from workflow.figures.convergence import figure_convergence
    ds = cube(D=[6.0, 8.0, 12.0], alpha=[60.0], n_blocks=4)
    ds.attrs.update({"protocol.average_start": 0.0, "protocol.duration": 2.0})
    flowing = figure_convergence(ds)
    m = ds["discharged_mass"]
    stuck = m.where(ds["time"] <= 0.8, m.sel(time=0.8, method="nearest"))
    ds["discharged_mass"] = m.where(ds["D"] != 6.0, stuck).transpose(*m.dims)
    fig = figure_convergence(ds)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels[3:] == ["D = 8, alpha = 60", "D = 12, alpha = 60"], labels
    assert len(fig.axes[1].get_lines()) == len(flowing.axes[1].get_lines()) * 2 // 3
    notes = [t.get_text() for t in fig.texts] + [fig._suptitle.get_text()]
    assert any("clogged, left out: D = 6, alpha = 60" in t for t in notes), notes


def test_many_cases_get_a_row_of_panels_per_alpha_with_one_colour_per_D():
    """Eight cases (4 D x 2 alpha) are more than one row of panels can tell apart: the
    stationarity and wall-friction figures draw a row per alpha, a D in the same colour in
    both rows, and one legend of the D values."""
    from workflow.figures.convergence import ROWS_FROM, figure_convergence
    ds = cube(D=[6.0, 8.0, 12.0, 16.0], alpha=[60.0, 45.0], n_blocks=3)   # rows sorted
    ds.attrs.update({"protocol.average_start": 0.0, "protocol.duration": 2.0})
    assert 8 > ROWS_FROM
    # D = 6R at 45 deg without data (as a clogged case left out): D = 6 keeps its place
    ds["center_n"] = ds["center_n"].where((ds["D"] != 6.0) | (ds["alpha"] != 45.0), 0)
    fig = figure_convergence(ds)
    assert "no I_MF per block, left out: D = 6, alpha = 45" in fig._suptitle.get_text()
    assert len(fig.axes) == 6
    assert [fig.axes[i].get_title() for i in (1, 4)] == ["α = 45°", "α = 60°"]
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels[3:] == ["D = 6", "D = 8", "D = 12", "D = 16"], labels
    handles = fig.legends[0].legend_handles[3:]
    for row, first in ((0, 1), (3, 0)):   # I_MF panels: a line per D, in the legend's colour
        lines = [ln for ln in fig.axes[row + 1].get_lines() if ln.get_linestyle() == "-"]
        assert [ln.get_color() for ln in lines] == [h.get_color() for h in handles[first:]]


def test_extra_dims_are_reduced_and_said(tmp_path):
    ds = cube(D=[8.0, 16.0], alpha=[60.0], extra={"replica": [0, 1], "contact.mu_s": [0.4, 0.8]})
    data, _, notes = figdata.figure_data(ds)
    assert "replica" not in data.dims and "contact.mu_s" not in data.dims
    assert any("2 replicas pooled" in n for n in notes)
    assert any("contact.mu_s = 0.4 (first of 2)" in n for n in notes)
    paths = figures.make_figures(ds, tmp_path)
    assert len(paths) == 4


def test_font_sizes_are_at_least_8pt():
    ds = cube(D=[8.0, 16.0], alpha=[45.0, 60.0])
    data, edges, notes = figdata.figure_data(ds)
    with plotstyle.paper_style():
        fig = figures.figure_profiles(data, "alpha", [45.0, 60.0], {"D": 8.0}, notes)
        sizes = [t.get_fontsize() for ax in fig.axes
                 for t in [ax.xaxis.label, ax.yaxis.label, *ax.get_xticklabels(),
                           *(ax.get_legend().get_texts() if ax.get_legend() else [])]]
        sizes += [t.get_fontsize() for legend in fig.legends for t in legend.get_texts()]
    assert min(sizes) >= 8


@pytest.mark.parametrize("missing", ["speed_field", "flow_rate"])
def test_figures_without_a_part_are_skipped(tmp_path, missing):
    ds = analysis.derive(cube(D=[8.0, 16.0], alpha=[60.0]))
    raw = [v for v in ds.data_vars if "_sum_" in v or v.endswith("_n") or v == "discharged_mass"]
    stored = ds.drop_vars(raw + [missing])
    names = {p.name for p in figures.make_figures(stored, tmp_path)}
    gone = "figure2.png" if missing == "speed_field" else "flow_rate.png"
    assert gone not in names and "figure3.png" in names


ALL_FIGURES = ["figure2.png", "figure3.png", "figure4.png", "flow_rate.png", "figure1.png",
               "convergence.png", "wall_friction.png", "design_chart.png"]


def test_every_figure_left_out_is_named_with_its_reason(tmp_path):
    ds = cube(D=[6.0, 8.0, 16.0, 24.0], alpha=[45.0, 60.0])
    left_out = {}
    paths = figures.make_figures(ds, tmp_path, skipped=left_out.__setitem__)
    assert sorted([p.name for p in paths] + list(left_out)) == sorted(ALL_FIGURES)
    assert left_out["figure1.png"] == "the cube has no final grain positions (final_position)"
    assert left_out["design_chart.png"].startswith("the grid does not sweep both alpha and a "
                                                   "wall friction (wall.mu_d, wall.mu_s)")
    assert all(left_out.values())


def test_a_third_swept_key_whose_first_value_clogged_names_the_missing_flow_rate(tmp_path):
    """The 800-task study's case: a third swept key (contact.mu_s) is fixed at its first
    value, and there every task clogged: figures 2-4 are drawn, flow_rate.png is named."""
    ds = cube(D=[6.0, 8.0, 16.0], alpha=[60.0], extra={"contact.mu_s": [0.4, 0.8]})
    first = {"contact.mu_s": 0.4}
    ds["discharged_mass"].loc[first] = ds["discharged_mass"].sel(first).isel(time=0)   # stuck
    left_out = {}
    names = [p.name for p in figures.make_figures(ds, tmp_path, skipped=left_out.__setitem__)]
    assert names[:3] == ["figure2.png", "figure3.png", "figure4.png"]
    assert "flow_rate.png" not in names
    reason = left_out["flow_rate.png"]
    assert reason.startswith("no task has a positive flow rate outside the clogged ones")
    assert "contact.mu_s = 0.4 (first of 2)" in reason and "clogged: D = 6R" in reason


def test_hopper_plot_prints_what_it_leaves_out(tmp_path, capsys):
    from workflow.cli import _figures

    _figures(cube(D=[8.0, 16.0], alpha=[60.0]), tmp_path)
    out, err = capsys.readouterr()
    assert f"[hopper] figure {tmp_path / 'figures' / 'figure3.png'}" in out
    assert ("hopper: design_chart.png not drawn: the grid does not sweep both alpha and a wall "
            "friction") in err
    assert "hopper: figure1.png not drawn: the cube has no final grain positions" in err
