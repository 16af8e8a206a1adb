"""Figures of the fidelity diagnostics: the paper's quantities against time since the opening
(``convergence.png``) and the friction the cone wall exerts along rho (``wall_friction.png``)."""
from __future__ import annotations

import itertools

import numpy as np
import xarray as xr
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from .. import analysis
from ..analysis.convergence import block_series
from ..analysis.coordinate import is_silo, profile_dim
from .style import (COLUMN_WIDTH, NotDrawn, case_colors, new_figure, panel_label, figure_title,
                    profile_label)


def _case_label(sel: dict, skip: str | None = None) -> str:
    """"D = 8, alpha = 60": the grid labels of the selection ``sel`` (``replica`` and
    ``skip`` left out)."""
    return ", ".join(f"{d.split('.')[-1]} = {v:g}" if isinstance(v, (float, np.floating))
                     else f"{d} = {v}" for d, v in sel.items() if d not in ("replica", skip))


def _points(ds: xr.Dataset, var: str, empty: list | None = None) -> list[tuple[str, dict]]:
    """(label, selection) of every grid point of `var` that has data (replica 0); the labels
    of those without are appended to ``empty`` when given."""
    dims = [d for d in analysis.grid_dims(ds[[var]]) if d != "replica"]
    out = []
    for combo in itertools.product(*[ds[d].values for d in dims]):
        sel = dict(zip(dims, combo))
        if "replica" in ds[var].dims:
            sel["replica"] = ds["replica"].values[0]
        if bool(ds[var].sel(sel).notnull().any()):
            out.append((_case_label(sel), sel))
        elif empty is not None:
            empty.append(_case_label(sel))
    return out


#: the grid dimension whose values get a row of panels each, when there are many cases
ROW_DIM = "alpha"
#: cases beyond which a grid with ROW_DIM and another dimension is drawn one row per value
ROWS_FROM = 6


def _case_rows(points: list[tuple[str, dict]]) -> list[tuple[str | None, list]]:
    """The cases ``points`` grouped into rows of panels: one row per value of
    :data:`ROW_DIM` (its title, then the cases labelled without it) when there are more than
    :data:`ROWS_FROM` cases and the grid has another dimension, else one untitled row."""
    dims = {d for _, sel in points for d in sel if d != "replica"}
    if len(points) <= ROWS_FROM or ROW_DIM not in dims or len(dims) < 2:
        return [(None, points)]
    values = sorted({sel[ROW_DIM] for _, sel in points})
    return [(f"α = {v:g}°", [(_case_label(sel, ROW_DIM), sel) for _, sel in points
                             if sel[ROW_DIM] == v]) for v in values]


def _case_colors(rows: list[tuple[str | None, list]]) -> dict[str, tuple]:
    """One colour per case label, the same in every row (a D keeps its colour across α), in
    the order of the grid's values (a D missing from the first row keeps its place)."""
    skip = ("replica", ROW_DIM) if len(rows) > 1 else ("replica",)
    cases = {label: tuple(v for d, v in sel.items() if d not in skip)
             for _, members in rows for label, sel in members}
    labels = sorted(cases, key=cases.get)
    return dict(zip(labels, case_colors(len(labels))))


def _case_figure(points: list[tuple[str, dict]], ncols: int, keys: int):
    """The cases ``points`` in rows (:func:`_case_rows`), their colours
    (:func:`_case_colors`) and a figure of ``ncols`` panels per row, tall enough for the
    legend of the cases after ``keys`` line-style entries: (rows, colours, figure, axes of
    shape (rows, ncols), sharing x)."""
    rows = _case_rows(points)
    colors = _case_colors(rows)
    fig = new_figure(2 * COLUMN_WIDTH, 2.6 + 2.0 * (len(rows) - 1)
                      + _legend_height(len(colors) + keys))
    return rows, colors, fig, fig.subplots(len(rows), ncols, squeeze=False, sharex=True)


#: columns of the legend of the cases, below the panels
LEGEND_COLUMNS = 4


def _legend_height(n: int) -> float:
    """Height (in) that a legend of ``n`` cases in :data:`LEGEND_COLUMNS` columns adds."""
    return 0.18 * -(-n // LEGEND_COLUMNS)


def _cases_legend(fig: Figure, colors: dict[str, tuple], keys: list = ()) -> None:
    """One legend of the cases (a line per label of ``colors``), after the line-style
    ``keys``, below all panels, where it covers no data however many cases there are."""
    keep = list(keys) + [Line2D([], [], color=c, label=label) for label, c in colors.items()]
    if keep:
        fig.legend(handles=keep, loc="outside lower center", frameon=False,
                   ncol=min(LEGEND_COLUMNS, len(keep)))


def _row_title(ax, title: str | None) -> None:
    """Name a row of panels (``α = 60°``) above its middle panel."""
    if title:
        ax.set_title(title)


def _stopped(stopped_at: xr.DataArray, sel: dict) -> bool:
    """Whether the grid point ``sel`` clogged (``stopped_at``, the cube's
    ``flow_stopped_at``, finite there)."""
    return bool(np.isfinite(stopped_at.sel({k: v for k, v in sel.items()
                                            if k in stopped_at.dims})).all())


def figure_convergence(cube: xr.Dataset, profile: str = analysis.PROFILES[0],
                       notes: list[str] = ()) -> Figure:
    """Exponents, I_MF and I_LMF (near the orifice, at the top of the window) per time block
    (markers) and for windows growing from the first block (lines), against the time since
    the opening. Raises :class:`NotDrawn` without blocks."""
    if analysis.BLOCK not in cube.dims or cube.sizes[analysis.BLOCK] < 2 \
            or not analysis.has_raw(cube, "center"):
        raise NotDrawn("the cube has no per-block sums of 2 or more time blocks")
    try:
        series = block_series(cube)
    except ValueError as e:         # no single averaging window in time: nothing to plot
        raise NotDrawn(f"no single averaging window in time ({e})") from None
    if analysis.PROFILE in series.dims:
        series = series.sel({analysis.PROFILE: profile})
    without = []
    points = _points(series, "I_MF_block", without)
    if without:     # no dense window (window_note) or no task output yet
        notes = [*notes, "no I_MF per block, left out: " + "; ".join(without)]
    stopped_at = cube["flow_stopped_at"] if "flow_stopped_at" in cube else \
        analysis.flow_stop(cube)["flow_stopped_at"]
    clogged = [label for label, sel in points if _stopped(stopped_at, sel)]
    points = [(label, sel) for label, sel in points if label not in clogged]
    if clogged:     # a bed at rest above an arch: its per-block numbers are noise
        notes = [*notes, "clogged, left out: " + "; ".join(clogged)]
    if not points:
        raise NotDrawn("no grid point that flowed has an I_MF per block")
    rows, colors, fig, grid = _case_figure(points, 3, keys=3)
    coord = "h" if is_silo(cube) else "ρ"
    quantities = ((("exponent_center", "exponent_wall"), f"exponent n (v ~ {coord}$^{{-n}}$)"),
                  (("I_MF",), "I$_{MF}$"),
                  (("I_LMF_low", "I_LMF_top"), "I$_{LMF}$"))
    styles = ("-", "--")
    tags = iter("abcdefghijklmnopqrstuvwxyz")
    for axes, (title, cases) in zip(grid, rows):
        for label, sel in cases:
            s = series.sel(sel)
            for ax, (names, _) in zip(axes, quantities):
                for style, q in zip(styles, names):
                    ax.plot(s["t_mid"], s[f"{q}_block"], "o", ms=3, color=colors[label],
                            mfc="none")
                    ax.plot(s["t_end"], s[f"{q}_growing"], style, color=colors[label])
        for ax, (_, ylabel) in zip(axes, quantities):
            ax.set_ylabel(ylabel)
            panel_label(ax, f"({next(tags)})")
        _row_title(axes[1], title)
    for ax in grid[-1]:
        ax.set_xlabel("time since opening (s)")
    keys = [Line2D([], [], color="k", ls="-", label="centre / near the orifice"),
            Line2D([], [], color="k", ls="--", label="wall / top of the window"),
            Line2D([], [], color="k", ls="", marker="o", mfc="none", ms=3, label="one block")]
    _cases_legend(fig, colors, keys)
    figure_title(fig, "Stationarity: per block (markers) and growing windows (lines); profiles: "
                + profile, list(notes))
    return fig


def figure_wall_friction(cube: xr.Dataset, notes: list[str] = ()) -> Figure:
    """Mean mobilised friction |F_t|/f_n of the grain–cone contacts and the fraction that
    slide, against rho, one colour per grid point. Raises :class:`NotDrawn` without the wall
    diagnostic."""
    wf = analysis.wall_friction(cube)
    if not wf.data_vars:
        raise NotDrawn("the cube has no grain–wall contact sums (wallc_n, ...)")
    points = _points(wf, "wall_mobilised_friction")
    if not points:
        raise NotDrawn("no grid point has grain–wall contacts")
    rows, colors, fig, grid = _case_figure(points, 2, keys=1)
    mu_d = analysis.parameter(cube, "wall.mu_d")
    mu_key = []
    if mu_d.ndim == 0 and np.isfinite(float(mu_d)):
        mu_key = [Line2D([], [], color="0.5", lw=0.8, ls=":", label="wall μ$_d$")]
    tags = iter("abcdefghijklmnopqrstuvwxyz")
    for (ax_a, ax_b), (title, cases) in zip(grid, rows):
        for label, sel in cases:
            w = wf.sel(sel)
            enough = w["wall_contacts"] >= 20
            h = w[profile_dim(cube)]
            ax_a.plot(h, w["wall_mobilised_friction"].where(enough), color=colors[label])
            ax_b.plot(h, w["wall_sliding_fraction"].where(enough), color=colors[label])
        if mu_key:
            ax_a.axhline(float(mu_d), color="0.5", lw=0.8, ls=":")
        ax_a.set_ylabel("|F$_t$| / f$_n$ of the wall contacts")
        ax_b.set_ylabel("fraction of wall contacts sliding")
        for ax in (ax_a, ax_b):
            panel_label(ax, f"({next(tags)})")
        _row_title(ax_b, title)
    for ax in grid[-1]:
        ax.set_xlabel(profile_label(is_silo(cube)))
    _cases_legend(fig, colors, mu_key)
    figure_title(fig, "Friction exerted by the "
                 + ("silo's walls" if is_silo(cube) else "cone wall"), list(notes))
    return fig
