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
from ..analysis.coordinate import is_silo
from .style import (COLUMN_WIDTH, NotDrawn, _colors, _new_figure, _panel_label, _title,
                    profile_label)


def _points(ds: xr.Dataset, var: str) -> list[tuple[str, dict]]:
    """(label, selection) of every grid point of `var` that has data (replica 0)."""
    dims = [d for d in analysis.grid_dims(ds[[var]]) if d != "replica"]
    out = []
    for combo in itertools.product(*[ds[d].values for d in dims]):
        sel = dict(zip(dims, combo))
        if "replica" in ds[var].dims:
            sel["replica"] = ds["replica"].values[0]
        if bool(ds[var].sel(sel).notnull().any()):
            out.append((", ".join(f"{d.split('.')[-1]} = {v:g}" if isinstance(v, float)
                                  else f"{d} = {v}" for d, v in zip(dims, combo)), sel))
    return out


#: columns of the legend of the cases, below the panels
LEGEND_COLUMNS = 4


def _legend_height(n: int) -> float:
    """Height (in) that a legend of ``n`` cases in :data:`LEGEND_COLUMNS` columns adds."""
    return 0.18 * -(-n // LEGEND_COLUMNS)


def _cases_legend(fig: Figure, ax, keys: list = (), exclude: list = ()) -> None:
    """One legend of the cases (the labelled lines of ``ax`` other than ``exclude``), after
    the line-style ``keys``, below all panels, where it covers no data however many cases
    there are."""
    handles, labels = ax.get_legend_handles_labels()
    keep = [(h, h.get_label()) for h in keys] + [
        (h, lab) for h, lab in zip(handles, labels) if h not in exclude]
    if keep:
        fig.legend(*zip(*keep), loc="outside lower center", frameon=False,
                   ncol=min(LEGEND_COLUMNS, len(keep)))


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
    points = _points(series, "I_MF_block")
    stopped_at = cube["flow_stopped_at"] if "flow_stopped_at" in cube else \
        analysis.flow_stop(cube)["flow_stopped_at"]
    clogged = [label for label, sel in points if _stopped(stopped_at, sel)]
    points = [(label, sel) for label, sel in points if label not in clogged]
    if clogged:     # a bed at rest above an arch: its per-block numbers are noise
        notes = [*notes, "clogged, left out: " + "; ".join(clogged)]
    if not points:
        raise NotDrawn("no grid point that flowed has an I_MF per block")
    fig = _new_figure(2 * COLUMN_WIDTH, 2.6 + _legend_height(len(points) + 3))
    axes = fig.subplots(1, 3)
    coord = "h" if is_silo(cube) else "ρ"
    panels = ((axes[0], ("exponent_center", "exponent_wall"),
               f"exponent n (v ~ {coord}$^{{-n}}$)"),
              (axes[1], ("I_MF",), "I$_{MF}$"),
              (axes[2], ("I_LMF_low", "I_LMF_top"), "I$_{LMF}$"))
    styles = ("-", "--")
    for color, (label, sel) in zip(_colors(len(points)), points):
        s = series.sel(sel)
        for ax, names, _ in panels:
            for style, q in zip(styles, names):
                ax.plot(s["t_mid"], s[f"{q}_block"], "o", ms=3, color=color, mfc="none")
                ax.plot(s["t_end"], s[f"{q}_growing"], style, color=color,
                        label=label if (ax is axes[1]) else None)
    for (ax, names, ylabel), tag in zip(panels, "abc"):
        ax.set_xlabel("time since opening (s)")
        ax.set_ylabel(ylabel)
        _panel_label(ax, f"({tag})")
    keys = [Line2D([], [], color="k", ls="-", label="centre / near the orifice"),
            Line2D([], [], color="k", ls="--", label="wall / top of the window"),
            Line2D([], [], color="k", ls="", marker="o", mfc="none", ms=3, label="one block")]
    _cases_legend(fig, axes[1], keys)
    _title(fig, "Stationarity: per block (markers) and growing windows (lines); profiles: "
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
    fig = _new_figure(2 * COLUMN_WIDTH, 2.6 + _legend_height(len(points)))
    ax_a, ax_b = fig.subplots(1, 2)
    for color, (label, sel) in zip(_colors(len(points)), points):
        w = wf.sel(sel)
        enough = w["wall_contacts"] >= 20
        ax_a.plot(w["rho"], w["wall_mobilised_friction"].where(enough), color=color,
                  label=label)
        ax_b.plot(w["rho"], w["wall_sliding_fraction"].where(enough), color=color)
    mu_d = analysis.parameter(cube, "wall.mu_d", np.nan)
    mu_line = []
    if mu_d.ndim == 0 and np.isfinite(float(mu_d)):
        mu_line = [ax_a.axhline(float(mu_d), color="0.5", lw=0.8, ls=":", label="wall μ$_d$")]
    ax_a.set_ylabel("|F$_t$| / f$_n$ of the wall contacts")
    ax_b.set_ylabel("fraction of wall contacts sliding")
    for ax, tag in ((ax_a, "(a)"), (ax_b, "(b)")):
        ax.set_xlabel(profile_label(is_silo(cube)))
        _panel_label(ax, tag)
    if mu_line:
        ax_a.legend(handles=mu_line, frameon=False, loc="upper left")
    _cases_legend(fig, ax_a, exclude=mu_line)
    _title(fig, "Friction exerted by the " + ("silo's walls" if is_silo(cube) else "cone wall"),
           list(notes))
    return fig
