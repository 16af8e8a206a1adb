"""The paper's figures from a study cube (PNG, 200 dpi, written atomically).

* ``figure2.png``: speed maps on (r, z) in log10 colour scale, one panel per D at one alpha,
  with the cone wall r = z / tan(alpha) (paper: alpha = 60, D = 8, 16, 24 R).  The map is
  azimuthally averaged; it is drawn mirrored about the axis to show the whole cone.
* ``figure3.png``: (a) v_center (solid) and v_wall (dashed) against rho, log-log, one colour per
  D at one alpha; (b) I_LMF against rho (paper: alpha = 60). Each curve is at full strength
  inside its fit window (``fit_rho_min`` .. ``fit_rho_max``, the bins I_MF and the exponents
  use) and faded outside it, where the orifice and the free surface distort it; panel (b)'s
  scale is the window's.
* ``figure4.png``: the same across alpha at one D (paper: D = 8 R).
* ``flow_rate.png``: flow rate against D with error bars and the Beverloo fit per alpha.
* ``figure1.png`` (:mod:`workflow.figures.snapshot`): the grains in a slab through the axis at the
  end of the run, coloured by speed.
* ``convergence.png`` and ``wall_friction.png`` (:mod:`workflow.figures.convergence`): the
  quantities against time since the opening, and the friction the wall exerts along rho.
* ``design_chart.png`` (:mod:`workflow.figures.design_chart`) when the grid has ``alpha`` and a
  wall-friction key.

Each figure adapts to the grid of the cube: missing points (NaN) are skipped, a single D or
alpha is fine, requested values that are absent fall back to the nearest ones present.
Replicas are pooled (their blocks combined) and any other extra grid dimension is fixed at its
first value; the figure titles say so.  Only the object-oriented matplotlib API is used (no
pyplot state, no global backend change).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import NullFormatter

from .. import analysis
from ..analysis.params import _edges
from .convergence import figure_convergence, figure_wall_friction
from .design_chart import figure_design_chart
from .snapshot import figure_snapshot
from .style import (COLUMN_WIDTH, _colors, _new_figure, _panel_label, _style, _title,
                        save_figure)

__all__ = ["make_figures", "figure_field", "figure_profiles", "figure_flow_rate"]

PAPER_FIELD_D = (8.0, 16.0, 24.0)
PAPER_ALPHA = 60.0
#: opacity of the profile bins outside the fit window in figures 3 and 4
FADED = 0.35
PAPER_D = 8.0
FIGURE_VARIABLES = ("v_center", "v_wall", "v_center_err", "v_wall_err", "I_LMF", "I_LMF_err",
                    "speed_field", "I_MF", "I_MF_err", "flow_rate", "flow_rate_err",
                    "fit_rho_min", "fit_rho_max", "flow_stopped_at")


# --------------------------------------------------------------------------- data
def _reduce_extra(cube: xr.Dataset) -> tuple[xr.Dataset, list[str]]:
    """Pool replicas, fix other extra grid dims at their first value; notes for titles."""
    notes = []
    if "replica" in cube.dims:
        n = cube.sizes["replica"]
        if analysis.has_raw(cube, "center"):
            cube, how = analysis.pool(cube, "replica"), "pooled"
        else:
            cube, how = cube.mean("replica", keep_attrs=True), "averaged"
        notes.append(f"{n} replicas {how}")
    for dim in analysis.grid_dims(cube):
        if dim in ("D", "alpha"):
            continue
        value = cube[dim].values[0] if dim in cube.coords else 0
        notes.append(f"{dim} = {value:g} (first of {cube.sizes[dim]})"
                     if isinstance(value, (int, float, np.number)) else f"{dim} = {value}")
        cube = cube.isel({dim: 0})
    return cube, notes


def _ensure_grid(ds: xr.Dataset, source: xr.Dataset) -> xr.Dataset:
    """Give every figure variable the dims D and alpha (length 1 when not swept)."""
    out = {}
    for name in FIGURE_VARIABLES:
        if name not in ds:
            continue
        da = ds[name]
        for dim, key in (("D", "hopper.D"), ("alpha", "hopper.alpha")):
            if dim not in da.dims:
                value = float(analysis.parameter(source, key, coord=dim).values.ravel()[0])
                da = da.drop_vars(dim, errors="ignore").expand_dims({dim: [value]})
        out[name] = da.transpose("D", "alpha", ...)
    return xr.Dataset(out)


def figure_data(cube: xr.Dataset, profile: str = analysis.PROFILES[0]
                ) -> tuple[xr.Dataset, dict, list[str]]:
    """Derived variables on (D, alpha, bins), the (r, z) cell edges, and title notes; the
    profiles of definition `profile` ("grid", the paper's, or "band") where the cube has both."""
    reduced, notes = _reduce_extra(cube)
    derived = analysis.derive(reduced) if analysis.has_raw(reduced, "center") else reduced
    if analysis.PROFILE in derived.dims:
        if profile not in derived[analysis.PROFILE].values:
            raise ValueError(f"profile = {profile!r}: expected one of "
                             f"{derived[analysis.PROFILE].values.tolist()}")
        derived = derived.sel({analysis.PROFILE: profile})
        notes.append("profiles: " + ("the paper's (ρ, φ) grid" if profile == "grid"
                                     else "fixed-width bands"))
    edges = {d: _edges(reduced, d) for d in ("r", "z") if d in reduced.dims}
    ds = _ensure_grid(derived, reduced)
    ds.attrs.update(reduced.attrs)
    return ds, edges, notes


def _with_data(ds: xr.Dataset, var: str, dim: str, fixed: dict) -> np.ndarray:
    """Values of `dim` where `var` has any finite value at the `fixed` selection."""
    if var not in ds:
        return np.array([])
    da = ds[var].sel(fixed)
    other = [d for d in da.dims if d != dim]
    have = da.notnull().any(other) if other else da.notnull()
    return ds[dim].values[have.values]


def _nearest(values: np.ndarray, wanted: float | None, default: float) -> float | None:
    """The value of `values` closest to `wanted` (or `default`); None when empty."""
    if len(values) == 0:
        return None
    target = default if wanted is None else wanted
    return float(values[np.argmin(np.abs(np.asarray(values, float) - target))])


def _field_diameters(values: np.ndarray, wanted) -> list[float]:
    """The D values for figure 2: the wanted ones present, else up to 3 spread over the grid."""
    values = np.sort(np.asarray(values, float))
    if values.size == 0:
        return []
    wanted = PAPER_FIELD_D if wanted is None else np.atleast_1d(wanted)
    present = [float(v) for v in values if np.any(np.isclose(v, wanted))]
    if present:
        return present
    idx = np.unique(np.linspace(0, values.size - 1, min(3, values.size)).round().astype(int))
    return [float(values[i]) for i in idx]


# --------------------------------------------------------------------------- drawing
def _field_panel(ax, field: xr.DataArray, edges: dict, alpha: float, norm):
    """One log10 speed map, mirrored about the axis, with the cone wall."""
    f = field.transpose("z", "r").values
    with np.errstate(divide="ignore", invalid="ignore"):
        logf = np.ma.masked_invalid(np.log10(np.where(f > 0, f, np.nan)))
    r, z = edges["r"], edges["z"]
    mesh = ax.pcolormesh(r, z, logf, norm=norm, cmap="viridis", shading="flat")
    ax.pcolormesh(-r[::-1], z, logf[:, ::-1], norm=norm, cmap="viridis", shading="flat")
    rows = np.where(np.any(~np.ma.getmaskarray(logf), axis=1))[0]
    ztop = z[rows.max() + 1] if rows.size else z[-1]
    zz = np.array([0.0, ztop])
    rw = zz / np.tan(np.deg2rad(alpha))
    for sign in (1, -1):
        ax.plot(sign * rw, zz, color="k", lw=1.0)
    ax.set_xlim(-max(r.max(), rw.max()), max(r.max(), rw.max()))
    ax.set_ylim(0.0, ztop)
    ax.set_aspect("equal")
    ax.set_xlabel("r (m)")
    return mesh


def figure_field(ds: xr.Dataset, edges: dict, alpha: float, diameters: list[float],
                 notes: list[str] = ()) -> Figure | None:
    """Figure 2: log10 speed maps (m s-1) on (r, z), one panel per D, shared colour bar."""
    from matplotlib.colors import Normalize
    if "speed_field" not in ds or not diameters or "r" not in edges:
        return None
    fields = [ds["speed_field"].sel(D=d, alpha=alpha) for d in diameters]
    logs = np.concatenate([np.log10(f.values[np.isfinite(f.values) & (f.values > 0)])
                           for f in fields])
    if logs.size == 0:
        return None
    norm = Normalize(vmin=np.floor(logs.min() * 4) / 4, vmax=np.ceil(logs.max() * 4) / 4)
    n = len(diameters)
    fig = _new_figure(min(2.3 * n + 0.9, 7.2), 3.0)
    axes = fig.subplots(1, n, sharey=True, squeeze=False)[0]
    for ax, d, f in zip(axes, diameters, fields):
        mesh = _field_panel(ax, f, edges, alpha, norm)
        ax.set_title(f"D = {d:g}R")
    axes[0].set_ylabel("z (m)")
    fig.colorbar(mesh, ax=list(axes), shrink=0.9,
                 label=r"$\log_{10}\,|\langle \mathbf{v} \rangle|$  (m s$^{-1}$)")
    _title(fig, f"Speed field, α = {alpha:g}°", list(notes))
    return fig


def _profile_series(ds: xr.Dataset, sel: dict):
    """rho, v_c, v_w, I_LMF, I_LMF_err at one grid point, NaN/<=0 masked, and ``inside``: the
    bins of the fit window (``fit_rho_min`` <= rho <= ``fit_rho_max``; all when the dataset
    has no window)."""
    p = ds.sel(sel)
    rho = p["rho"].values
    vc, vw = p["v_center"].values, p["v_wall"].values
    ilmf = p["I_LMF"].values
    err = p["I_LMF_err"].values if "I_LMF_err" in p else np.full_like(ilmf, np.nan)
    ok = np.isfinite(vc) & np.isfinite(vw) & (vc > 0) & (vw > 0)
    lo = float(p["fit_rho_min"]) if "fit_rho_min" in p else -np.inf
    hi = float(p["fit_rho_max"]) if "fit_rho_max" in p else np.inf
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


def _series_label(dim: str, value: float) -> str:
    return f"D = {value:g}R" if dim == "D" else f"α = {value:g}°"


def figure_profiles(ds: xr.Dataset, dim: str, values: list[float], fixed: dict,
                    notes: list[str] = ()) -> Figure | None:
    """Figures 3 and 4: (a) v_c solid, v_w dashed vs rho (log-log), (b) I_LMF vs rho.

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
    """
    series = [(v, _profile_series(ds, {dim: v, **fixed})) for v in values]
    series = [(v, s) for v, s in series if s[0].size]
    if not series:
        return None
    fig = _new_figure(2 * COLUMN_WIDTH, 3.6)
    ax_a, ax_b = fig.subplots(1, 2)
    for color, (v, (rho, vc, vw, ilmf, err, inside)) in zip(_colors(len(series)), series):
        # the whole profile faded, then the fit window's part at full strength: the bins
        # near the orifice and the free surface (re-inserted grains falling) are shown but
        # marked as outside the window that I_MF and the exponents use
        for values, style in ((vc, "-"), (vw, "--")):
            ax_a.loglog(rho, values, style, color=color, alpha=FADED, lw=0.9)
            ax_a.loglog(rho, _inside_only(values, inside), style, color=color)
        imf = ds["I_MF"].sel({dim: v, **fixed}) if "I_MF" in ds else None
        label = _series_label(dim, v)
        stopped = _stopped_at(ds, {dim: v, **fixed})
        if np.isfinite(stopped):          # a bed at rest above an arch: no I_MF to quote
            label += f", clogged at {stopped:.2f} s"
        elif imf is not None and np.isfinite(imf):
            err_imf = float(ds["I_MF_err"].sel({dim: v, **fixed})) if "I_MF_err" in ds else np.nan
            label += ", $I_{MF}$ = " + analysis.format_value_err(float(imf), err_imf)
        ax_b.semilogx(rho, ilmf, "-", color=color, alpha=FADED, lw=0.9)
        ax_b.semilogx(rho, _inside_only(ilmf, inside), "-", color=color, label=label)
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
    ax_a.set_xlabel("ρ (m)")
    ax_a.set_ylabel(r"$|\langle \mathbf{v} \rangle|$ (m s$^{-1}$)")
    ax_b.axhline(1.0, color="0.6", lw=0.8, ls=":")
    # the scale of the window's values: outside it I_LMF may shoot far up (free surface)
    in_window = [ilmf[inside] for _, (_, _, _, ilmf, _, inside) in series
                 if np.any(inside & np.isfinite(ilmf))]
    peak = max((float(np.nanmax(x)) for x in in_window), default=1.0)
    ax_b.set_ylim(0.0, max(1.15, 1.1 * peak))
    ax_b.set_xlabel("ρ (m)")
    ax_b.set_ylabel(r"$I_{LMF} = v_w / v_c$")
    _panel_label(ax_a, "(a)")
    _panel_label(ax_b, "(b)")
    other = next(iter(fixed))
    main = (f"Velocity profiles at D = {fixed[other]:g}R" if other == "D"
            else f"Velocity profiles at α = {fixed[other]:g}°")
    _title(fig, main, list(notes))
    return fig


def _beverloo_label(fit: xr.Dataset, alpha: float) -> str:
    f = fit.sel(alpha=alpha)
    C = analysis.format_value_err(float(f["beverloo_C"]), float(f["beverloo_C_err"]))
    k = analysis.format_value_err(float(f["beverloo_k"]), float(f["beverloo_k_err"]))
    return f"C = {C}, k = {k}"


def figure_flow_rate(ds: xr.Dataset, notes: list[str] = ()) -> Figure | None:
    """Flow rate (kg s-1) against D (R) per alpha, with error bars and the Beverloo fit."""
    if "flow_rate" not in ds or not np.isfinite(ds["flow_rate"].values).any():
        return None
    fit = analysis.beverloo_fit(ds)
    radius, density = fit.attrs["grains.radius"], fit.attrs["grains.density"]
    fig = _new_figure(COLUMN_WIDTH, 2.8)
    ax = fig.subplots()
    alphas, d_all = ds["alpha"].values, ds["D"].values.astype(float)
    shown = []
    for color, a in zip(_colors(len(alphas)), alphas):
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
        return None
    if (fit["beverloo_n"] < 3).all():
        notes = [*notes, "Beverloo fit needs ≥ 3 D values"]
    values = np.concatenate(shown)
    ax.set_yscale("log")
    ax.set_ylim(values.min() / 2.0, values.max() * 2.0)
    ax.set_xlabel("D (R)")
    ax.set_ylabel("flow rate W (kg s$^{-1}$)")
    ax.legend(loc="upper left", frameon=False)
    _title(fig, "Flow rate; lines: Beverloo fit", list(notes))
    return fig


# --------------------------------------------------------------------------- files
def make_figures(cube: xr.Dataset, figures_dir, figure3_alpha=None, figure4_D=None,
                 figure2_D=None, figure2_alpha=None, profile: str = analysis.PROFILES[0]
                 ) -> list[Path]:
    """Draw the paper's figures 1-4, the flow-rate plot, the stationarity and the wall-friction
    figures of a study cube.

    Parameters
    ----------
    cube : xarray.Dataset
        Raw cube (sums and counts) or one with the derived variables.
    figures_dir : str or pathlib.Path
        Output folder, created if needed.
    figure3_alpha : float, optional
        alpha (deg) of figure 3 (default 60, else the nearest present).
    figure4_D : float, optional
        D (R) of figure 4 (default 8, else the nearest present).
    figure2_D : sequence of float, optional
        D values (R) of the panels of figure 2 (default 8, 16, 24 where present).
    figure2_alpha : float, optional
        alpha (deg) of figure 2 (default: that of figure 3).
    profile : {"grid", "band"}
        Profile definition of figures 3 and 4 (default the paper's grid).

    Returns
    -------
    list of pathlib.Path
        The PNG files written (a figure without any data to show is skipped).
    """
    out = Path(figures_dir)
    out.mkdir(parents=True, exist_ok=True)
    ds, edges, notes = figure_data(cube, profile)
    with _style():
        figs = _draw_all(ds, edges, notes, figure3_alpha, figure4_D, figure2_D, figure2_alpha)
        figs += [("figure1", figure_snapshot(cube)),
                 ("convergence", figure_convergence(cube, profile)),
                 ("wall_friction", figure_wall_friction(cube)),
                 ("design_chart", figure_design_chart(cube))]
        return [save_figure(fig, out / f"{name}.png") for name, fig in figs if fig is not None]


def _draw_all(ds, edges, notes, figure3_alpha, figure4_D, figure2_D, figure2_alpha):
    alpha3 = _nearest(_with_data(ds, "v_center", "alpha", {}), figure3_alpha, PAPER_ALPHA)
    alpha2 = _nearest(_with_data(ds, "speed_field", "alpha", {}),
                      figure2_alpha if figure2_alpha is not None else alpha3, PAPER_ALPHA)
    d4 = _nearest(_with_data(ds, "v_center", "D", {}), figure4_D, PAPER_D)
    figs = []
    if alpha2 is not None:
        ds2 = _with_data(ds, "speed_field", "D", {"alpha": alpha2})
        figs.append(("figure2", figure_field(ds, edges, alpha2, _field_diameters(ds2, figure2_D),
                                             notes)))
    if alpha3 is not None:
        d3 = list(_with_data(ds, "v_center", "D", {"alpha": alpha3}))
        figs.append(("figure3", figure_profiles(ds, "D", d3, {"alpha": alpha3}, notes)))
    if d4 is not None:
        a4 = list(_with_data(ds, "v_center", "alpha", {"D": d4}))
        figs.append(("figure4", figure_profiles(ds, "alpha", a4, {"D": d4}, notes)))
    figs.append(("flow_rate", figure_flow_rate(ds, notes)))
    return figs
