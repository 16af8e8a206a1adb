"""The paper's figures 3 and 4: v_c and v_w against rho (log-log) and I_LMF against rho, one
curve per D (figure 3) or per alpha (figure 4), faded outside the fit window."""
from __future__ import annotations

import numpy as np
import xarray as xr
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import NullFormatter

from .. import analysis
from ..analysis.coordinate import is_silo, profile_dim
from ..analysis.window import window_names
from .style import (COLUMN_WIDTH, NotDrawn, case_colors, new_figure, panel_label, figure_title,
                    profile_label)

#: opacity of the profile bins outside the fit window in figures 3 and 4
FADED = 0.35


def _profile_series(ds: xr.Dataset, sel: dict):
    """rho (the profile coordinate, a silo's height), v_c, v_w, I_LMF, I_LMF_err at one grid
    point, NaN/<=0 masked and cut above the dense bed (``dense_rho_max``, where known), and
    ``inside``: the bins of the fit window (``fit_rho_min`` <= rho <= ``fit_rho_max``; all
    when the dataset has no window; a silo's ``fit_height_min``, ...)."""
    p = ds.sel(sel)
    dim = profile_dim(ds)
    names = window_names(dim)
    rho = p[dim].values
    vc, vw = p["v_center"].values, p["v_wall"].values
    ilmf = p["I_LMF"].values
    err = p["I_LMF_err"].values if "I_LMF_err" in p else np.full_like(ilmf, np.nan)
    ok = np.isfinite(vc) & np.isfinite(vw) & (vc > 0) & (vw > 0)
    if names.dense in p:                          # (a NaN top cuts nothing)
        ok &= ~(rho > float(p[names.dense]))
    lo = float(p[names.lo]) if names.lo in p else -np.inf
    hi = float(p[names.hi]) if names.hi in p else np.inf
    inside = ~((rho < lo) | (rho > hi))           # a NaN bound excludes nothing
    return rho[ok], vc[ok], vw[ok], ilmf[ok], err[ok], inside[ok]


def _inside_only(values: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """``values`` with the bins outside the fit window set to NaN (a gap in the line)."""
    return np.where(inside, values, np.nan)


def _stopped_at(ds: xr.Dataset, where: dict) -> float:
    """The case's ``flow_stopped_at`` (s; NaN while it flows or without the variable)."""
    if "flow_stopped_at" not in ds:
        return np.nan
    return float(ds["flow_stopped_at"].sel({k: v for k, v in where.items()
                                            if k in ds["flow_stopped_at"].dims}))


def series_label(dim: str, value: float) -> str:
    return f"D = {value:g}R" if dim == "D" else f"α = {value:g}°"


def left_out_note(dim: str, left_out: dict) -> str:
    """Caption text naming the cases a profile figure leaves out, with their reasons
    (``""`` when none)."""
    if not left_out:
        return ""
    return "left out: " + ", ".join(f"{series_label(dim, v)} ({reason})"
                                    for v, reason in left_out.items())


def figure_profiles(ds: xr.Dataset, dim: str, values: list[float], fixed: dict,
                    notes: list[str] = (), left_out: dict | None = None) -> Figure:
    """Figures 3 and 4: (a) v_c solid, v_w dashed vs rho (log-log), (b) I_LMF vs rho.
    Raises :class:`NotDrawn` when no curve has a positive centre and wall speed.

    A silo's (:func:`analysis.coordinate.is_silo`) along its height above the orifice, on a
    linear axis: its speeds do not fall as a power of the height (they level off in the
    cylinder), so (a) is semi-log and (b) linear.

    Parameters
    ----------
    ds : xarray.Dataset
        From :func:`figure_data`.
    dim : {"D", "alpha"}
        The dimension that varies between the curves.
    values : list of float
        Its values to draw.
    fixed : dict
        The other dimension's value, e.g. ``{"alpha": 60.0}``.
    notes : list of str
        Title notes.
    left_out : dict of float to str, optional
        Values of ``dim`` not drawn, with the reason (:func:`data.profile_cases`); the title
        names them.
    """
    series = [(v, _profile_series(ds, {dim: v, **fixed})) for v in values]
    series = [(v, s) for v, s in series if s[0].size]
    left = left_out_note(dim, left_out or {})
    if not series:
        at = ", ".join(series_label(k, x) for k, x in fixed.items())
        what = (f"no {'D' if dim == 'D' else 'α'} has positive centre and wall speeds at {at}"
                if values or not left else f"no case at {at} has a default window")
        raise NotDrawn(what + (f"; {left}" if left else ""))
    silo = is_silo(ds)
    fig = new_figure(2 * COLUMN_WIDTH, 3.6)
    ax_a, ax_b = fig.subplots(1, 2)
    plot_a = ax_a.semilogy if silo else ax_a.loglog
    plot_b = ax_b.plot if silo else ax_b.semilogx
    for color, (v, (rho, vc, vw, ilmf, err, inside)) in zip(case_colors(len(series)), series):
        stopped = _stopped_at(ds, {dim: v, **fixed})
        if silo and np.isfinite(stopped):
            # a silo's clogged bed creeps at 1e-8 m/s: its ratio is noise that would set the
            # axes of every other case; named in the legend, not drawn
            ax_b.plot([], [], ls="", label=f"{series_label(dim, v)}, clogged at "
                                           f"{stopped:.2f} s (not drawn)")
            continue
        # the whole profile faded, then the fit window's part at full strength: the bins
        # near the orifice and the free surface (re-inserted grains falling) are shown but
        # marked as outside the window that I_MF and the exponents use
        for values, style in ((vc, "-"), (vw, "--")):
            plot_a(rho, values, style, color=color, alpha=FADED, lw=0.9)
            plot_a(rho, _inside_only(values, inside), style, color=color)
        imf = ds["I_MF"].sel({dim: v, **fixed}) if "I_MF" in ds else None
        label = series_label(dim, v)
        if np.isfinite(stopped):          # a bed at rest above an arch: no I_MF to quote
            label += f", clogged at {stopped:.2f} s"
        elif imf is not None and np.isfinite(imf):
            err_imf = float(ds["I_MF_err"].sel({dim: v, **fixed})) if "I_MF_err" in ds else np.nan
            label += ", $I_{MF}$ = " + analysis.format_value_err(float(imf), err_imf)
        plot_b(rho, ilmf, "-", color=color, alpha=FADED, lw=0.9)
        plot_b(rho, _inside_only(ilmf, inside), "-", color=color, label=label)
        ax_b.fill_between(rho, ilmf - err, ilmf + err, where=inside, color=color, alpha=0.2,
                          lw=0)
    # the line styles in (a)'s lower left corner, which the falling profiles leave free; the
    # colours (with I_MF) once for both panels, below them
    keys = [Line2D([], [], color="k", ls="-"), Line2D([], [], color="k", ls="--"),
            Line2D([], [], color="k", ls="-", alpha=FADED, lw=0.9)]
    ax_a.legend(keys, ["centre $v_c$", "wall $v_w$", "outside the fit window"],
                loc="lower left", frameon=False)
    handles, labels = ax_b.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(3, len(handles)),
               frameon=False)
    for ax in (ax_a, ax_b):     # unlabelled minor ticks: labels like 3x10^-2 collide
        ax.xaxis.set_minor_formatter(NullFormatter())
    ax_a.set_xlabel(profile_label(silo))
    ax_a.set_ylabel(r"$|\langle \mathbf{v} \rangle|$ (m s$^{-1}$)")
    ax_b.axhline(1.0, color="0.6", lw=0.8, ls=":")
    # the scale of the window's values: outside it I_LMF may shoot far up (free surface)
    in_window = [ilmf[inside] for v, (_, _, _, ilmf, _, inside) in series
                 if np.any(inside & np.isfinite(ilmf))
                 and not (silo and np.isfinite(_stopped_at(ds, {dim: v, **fixed})))]
    peak = max((float(np.nanmax(x)) for x in in_window), default=1.0)
    ax_b.set_ylim(0.0, max(1.15, 1.1 * peak))
    ax_b.set_xlabel(profile_label(silo))
    ax_b.set_ylabel(r"$I_{LMF} = v_w / v_c$")
    panel_label(ax_a, "(a)")
    panel_label(ax_b, "(b)")
    other = next(iter(fixed))
    main = (f"Velocity profiles at D = {fixed[other]:g}R" if other == "D"
            else f"Velocity profiles at α = {fixed[other]:g}°")
    figure_title(fig, main, list(notes) + ([left] if left else []))
    return fig
