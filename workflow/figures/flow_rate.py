"""``flow_rate.png``: the flow rate against D per alpha, with error bars and the Beverloo fit;
for a silo also the band of the published Beverloo coefficients."""
from __future__ import annotations

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from .. import analysis
from ..analysis.coordinate import is_silo
from ..analysis.literature import BEVERLOO_C_RANGE, BEVERLOO_K_RANGE, beverloo_band
from .style import COLUMN_WIDTH, NotDrawn, case_colors, new_figure, figure_title


def _beverloo_label(fit: xr.Dataset, alpha: float) -> str:
    f = fit.sel(alpha=alpha)
    C = analysis.format_value_err(float(f["beverloo_C"]), float(f["beverloo_C_err"]))
    k = analysis.format_value_err(float(f["beverloo_k"]), float(f["beverloo_k_err"]))
    return f"C = {C}, k = {k}"


def _literature_band(ax, diameters: np.ndarray, radius: float, density: float) -> None:
    """Shade the rates Beverloo's law gives over the published C and k
    (:func:`analysis.literature.beverloo_band`) across the D range drawn (R)."""
    lo, hi = float(diameters.min()), float(diameters.max())
    dd = np.linspace(lo - 0.05 * max(hi - lo, 10.0), hi + 0.05 * max(hi - lo, 10.0), 200)
    low, high = beverloo_band(dd * radius, radius, density)
    ok = np.isfinite(low) & np.isfinite(high)
    if not ok.any():
        return
    label = (f"Beverloo, published C = {BEVERLOO_C_RANGE[0]:g}–{BEVERLOO_C_RANGE[1]:g}, "
             f"k = {BEVERLOO_K_RANGE[0]:g}–{BEVERLOO_K_RANGE[1]:g} (d = 2R)")
    ax.fill_between(dd[ok], low[ok], high[ok], color="0.85", lw=0, zorder=0, label=label,
                    gid="literature_band")
    bottom, top = ax.get_ylim()
    ax.set_ylim(min(bottom, float(low[ok].min()) / 1.2), max(top, float(high[ok].max()) * 1.2))


def figure_flow_rate(ds: xr.Dataset, notes: list[str] = ()) -> Figure:
    """Flow rate (kg s-1) against D (R) per alpha, with error bars and the Beverloo fit.
    Raises :class:`NotDrawn` when no task has a positive flow rate to show."""
    if "flow_rate" not in ds:
        raise NotDrawn("the cube has no flow rate (no discharged_mass series)")
    if not np.isfinite(ds["flow_rate"].values).any():
        raise NotDrawn("no task has a flow rate (the discharge series are NaN or too short)")
    fit = analysis.beverloo_fit(ds)
    radius, density = fit.attrs["grains.radius"], fit.attrs["grains.density"]
    fig = new_figure(COLUMN_WIDTH, 3.4 if is_silo(ds) else 2.8)     # a silo's legend below
    ax = fig.subplots()
    alphas, d_all = ds["alpha"].values, ds["D"].values.astype(float)
    shown = []
    for color, a in zip(case_colors(len(alphas)), alphas):
        W = ds["flow_rate"].sel(alpha=a).values
        E = ds["flow_rate_err"].sel(alpha=a).values if "flow_rate_err" in ds else None
        clogged = (np.isfinite(ds["flow_stopped_at"].sel(alpha=a).values)
                   if "flow_stopped_at" in ds else np.zeros(W.shape, bool))
        ok = np.isfinite(W) & (W > 0) & ~clogged          # a clog has no rate to show
        if clogged.any():
            notes = [*notes, "clogged: " + ", ".join(f"D = {d:g}R, α = {a:g}°"
                                                      for d in d_all[clogged])]
        if not ok.any():
            continue
        shown.append(W[ok])
        C, k = float(fit["beverloo_C"].sel(alpha=a)), float(fit["beverloo_k"].sel(alpha=a))
        label = f"α = {a:g}°"
        if np.isfinite(C) and np.isfinite(k):
            label += ": " + _beverloo_label(fit, a)
            dd = np.linspace(max(d_all[ok].min() * 0.9, 2 * k + 0.5), d_all[ok].max() * 1.05, 200)
            ax.plot(dd, analysis.beverloo_rate(dd * radius, C, k, radius, density), "-",
                    color=color, lw=1.0)
        ax.errorbar(d_all[ok], W[ok], yerr=None if E is None else E[ok], fmt="o", ms=3.5,
                    color=color, capsize=2, label=label)
    if not shown:
        raise NotDrawn("no task has a positive flow rate outside the clogged ones"
                       + (f" ({'; '.join(notes)})" if notes else ""))
    if (fit["beverloo_n"] < 3).all():
        notes = [*notes, "Beverloo fit needs ≥ 3 D values"]
    values = np.concatenate(shown)
    ax.set_yscale("log")
    ax.set_ylim(values.min() / 2.0, values.max() * 2.0)
    if is_silo(ds):
        _literature_band(ax, d_all[np.isfinite(d_all)], radius, density)
    ax.set_xlabel("D (R)")
    ax.set_ylabel("flow rate W (kg s$^{-1}$)")
    if is_silo(ds):     # below the axes: the band fills the frame's corners
        fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", frameon=False)
    else:
        ax.legend(loc="upper left", frameon=False)
    figure_title(fig, "Flow rate; lines: Beverloo fit", list(notes))
    return fig
