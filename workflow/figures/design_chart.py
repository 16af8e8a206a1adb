"""``design_chart.png``: I_MF over (wall angle, wall friction) with Ketterhagen's I_MF = 0.3
contour, each point marked by its I_LMF regime, Jenike's theoretical boundary, and the same
map for two other rho windows (how far the I_MF boundary moves with the window)."""
from __future__ import annotations

import numpy as np
import xarray as xr
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .. import analysis
from ..analysis import design_chart as dc
from ..analysis.regime import Regime
from ..analysis.window import window_names
from .style import COLUMN_WIDTH, NotDrawn, new_figure, figure_title

#: the marker of each I_LMF regime ("": none), in the legend's order
MARKERS = {Regime.MASS_FLOW: "o", Regime.FUNNEL_FLOW_PRECURSOR: "s", Regime.FUNNEL_FLOW: "x",
           Regime.UNDETERMINED: ""}


def _edges(values: np.ndarray) -> np.ndarray:
    v = np.sort(np.asarray(values, float))
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate([[2 * v[0] - mid[0]], mid, [2 * v[-1] - mid[-1]]])


def _map(ax, chart: xr.Dataset, key: str, window: str, norm, delta: float, marks: bool):
    imf = chart["I_MF"].sel(window=window).transpose(key, "alpha")
    a, m = chart["alpha"].values.astype(float), chart[key].values.astype(float)
    mesh = ax.pcolormesh(_edges(a), _edges(m), imf.values, norm=norm, cmap="viridis",
                         shading="flat")
    if a.size >= 2 and m.size >= 2 and np.isfinite(imf.values).sum() >= 4:
        ax.contour(a, m, imf.values, levels=[analysis.MASS_FLOW_THRESHOLD],
                   colors="darkorange", linewidths=1.2)
    mu = np.linspace(max(m.min(), 1e-3), m.max(), 100)
    alpha_c = 90.0 - dc.jenike_half_angle(dc.jenike_friction(chart, key, mu), delta)
    ax.plot(alpha_c, mu, color="r", ls="--", lw=1.0)
    ax.set_xlim(_edges(a)[[0, -1]])
    ax.set_ylim(_edges(m)[[0, -1]])
    ax.set_xlabel("α (deg from horizontal)")
    if marks:
        reg = chart["ilmf_regime"].transpose(key, "alpha").values
        for code, marker in MARKERS.items():
            if not marker:
                continue
            jj, ii = np.nonzero(reg == code)
            colours = {"c": "k"} if marker == "x" else {"facecolors": "none", "edgecolors": "k"}
            ax.scatter(a[ii], m[jj], marker=marker, s=14, linewidths=0.8, **colours)
    return mesh, _window_text(chart, key, window, a)


def _window_text(chart: xr.Dataset, key: str, window: str, alpha: np.ndarray) -> str:
    """The window's rho range at the smallest and the largest alpha (it is set per point, and
    grows with the bed height, so one range would misstate it), m."""
    names = window_names(analysis.profile_dim(chart))
    lo = chart[names.lo].sel(window=window).mean(key)
    hi = chart[names.hi].sel(window=window).mean(key)
    ends = [f"{float(lo.sel(alpha=x)):.2f}–{float(hi.sel(alpha=x)):.2f} m at {x:g}°"
            for x in dict.fromkeys((alpha.min(), alpha.max()))]
    coordinate = "h" if analysis.is_silo(chart) else "ρ"
    return f"{window} window, {coordinate} = " + "\n… ".join(ends)


def _friction_axis(ax, chart: xr.Dataset, key: str) -> None:
    """Label the wall-friction axis: its symbol, or with a tied wall friction
    (``[grid.zip]``) one tick per grid point naming both values."""
    if dc.tied_friction(chart, key) is None:
        ax.set_ylabel(f"wall friction {dc.friction_symbol(key)}")
        return
    ax.set_yticks(chart[key].values.astype(float), dc.friction_labels(chart, key), fontsize=6)
    ax.set_ylabel("wall friction (tied)")


def figure_design_chart(cube: xr.Dataset, delta: float = dc.EFFECTIVE_FRICTION_DEG,
                        notes: list[str] = ()) -> Figure:
    """The chart; raises :class:`NotDrawn` when the grid lacks alpha or a wall-friction key."""
    key = dc.wall_friction_key(cube)
    if key is None or "alpha" not in cube.dims:
        raise NotDrawn("the grid does not sweep both alpha and a wall friction ("
                       + ", ".join(dc.WALL_FRICTION_KEYS) + ")")
    if not analysis.has_raw(cube, "center"):
        raise NotDrawn("the cube has no raw sums (center_n, center_sum_v)")
    chart = dc.chart_data(cube)           # with the cube's hopper.shape: labels h or ρ
    norm = Normalize(vmin=0.0, vmax=max(1.0, float(chart["I_MF"].max())))   # NaN: 1
    fig = new_figure(2 * COLUMN_WIDTH, 3.2)
    grid = fig.add_gridspec(1, 4, width_ratios=[2, 1, 1, 0.08])
    main = fig.add_subplot(grid[0, 0])
    mesh, text = _map(main, chart, key, "default", norm, delta, marks=True)
    _friction_axis(main, chart, key)
    main.set_title(f"(a) {text.replace(' window, ', ' window' + chr(10))}", loc="left",
                   fontsize=7)
    for k, (name, tag) in enumerate((("lower half", "(b)"), ("upper half", "(c)"))):
        ax = fig.add_subplot(grid[0, 1 + k], sharey=main)
        _, text = _map(ax, chart, key, name, norm, delta, marks=False)
        ax.tick_params(labelleft=False)
        ax.set_xlabel("α (deg)")          # the narrow panels: the full label would collide
        ax.set_title(f"{tag} {text.replace(' window, ', chr(10))}", loc="left", fontsize=7)
    fig.colorbar(mesh, cax=fig.add_subplot(grid[0, 3]), label="I$_{MF}$")
    handles = [Line2D([], [], color="darkorange", lw=1.2, label="I$_{MF}$ = 0.3"),
               Line2D([], [], color="r", ls="--",
                      label=f"Jenike, δ = {delta:g}° (mass flow to its right)")]
    handles += [Line2D([], [], ls="", marker=mk, color="k", mfc="none", label=code.label)
                for code, mk in MARKERS.items() if mk]
    fig.legend(handles=handles, fontsize=6, loc="outside lower center", ncol=len(handles),
               frameon=False)
    figure_title(fig, "Design chart: I_MF (colour) and the I_LMF regime (markers)", list(notes))
    return fig
