"""The paper's figure 2: log10 speed maps on (r, z), one panel per D, with the cone wall; a
silo's (:func:`figure_silo_field`) with its walls and its stagnant zone."""
from __future__ import annotations

import numpy as np
import xarray as xr
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from ..analysis.funnel import DEFAULT_MIN_COUNT, DEFAULT_STAGNANT_FRACTION
from .silo import EDGE, draw_stagnant_zone, silo_sizes, silo_wall
from .style import NotDrawn, new_figure, figure_title


def _speed_map(ax, field: xr.DataArray, edges: dict, norm):
    """One log10 speed map, mirrored about the axis; (mesh, the log10 map (z, r))."""
    f = field.transpose("z", "r").values
    with np.errstate(divide="ignore", invalid="ignore"):
        logf = np.ma.masked_invalid(np.log10(np.where(f > 0, f, np.nan)))
    r, z = edges["r"], edges["z"]
    mesh = ax.pcolormesh(r, z, logf, norm=norm, cmap="viridis", shading="flat")
    ax.pcolormesh(-r[::-1], z, logf[:, ::-1], norm=norm, cmap="viridis", shading="flat")
    return mesh, logf


def _field_panel(ax, field: xr.DataArray, edges: dict, alpha: float, norm):
    """One log10 speed map, mirrored about the axis, with the cone wall."""
    mesh, logf = _speed_map(ax, field, edges, norm)
    r, z = edges["r"], edges["z"]
    rows = np.where(np.any(~np.ma.getmaskarray(logf), axis=1))[0]
    ztop = z[rows.max() + 1] if rows.size else z[-1]
    zz = np.array([0.0, ztop])
    rw = zz / np.tan(np.deg2rad(alpha))
    for sign in (1, -1):
        ax.plot(sign * rw, zz, color="k", lw=1.0)
    cols = np.where(np.any(~np.ma.getmaskarray(logf), axis=0))[0]
    half = 1.04 * max(r[cols.max() + 1] if cols.size else r[-1], rw.max())
    ax.set_xlim(-half, half)        # the bed and its cone, not the grid's whole width
    ax.set_ylim(0.0, ztop)
    ax.set_aspect("equal")
    ax.set_xlabel("r (m)")
    return mesh


def _norm(fields: list[xr.DataArray], where: str):
    """The shared log10 colour scale of the maps, in quarter decades."""
    from matplotlib.colors import Normalize
    logs = np.concatenate([np.log10(f.values[np.isfinite(f.values) & (f.values > 0)])
                           for f in fields])
    if logs.size == 0:
        raise NotDrawn(f"the speed field is zero or NaN everywhere at {where}")
    return Normalize(vmin=np.floor(logs.min() * 4) / 4, vmax=np.ceil(logs.max() * 4) / 4)


SPEED_LABEL = r"$\log_{10}\,|\langle \mathbf{v} \rangle|$  (m s$^{-1}$)"


def figure_field(ds: xr.Dataset, edges: dict, alpha: float, diameters: list[float],
                 notes: list[str] = ()) -> Figure:
    """Figure 2: log10 speed maps (m s-1) on (r, z), one panel per D, shared colour bar.
    Raises :class:`NotDrawn` without a speed field to show."""
    if "speed_field" not in ds or "r" not in edges:
        raise NotDrawn("the cube has no (r, z) speed field (field_n, field_sum_v)")
    if not diameters:
        raise NotDrawn(f"no D has a speed field at α = {alpha:g}°")
    fields = [ds["speed_field"].sel(D=d, alpha=alpha) for d in diameters]
    norm = _norm(fields, f"α = {alpha:g}°")
    n = len(diameters)
    fig = new_figure(min(2.3 * n + 0.9, 7.2), 3.0)
    axes = fig.subplots(1, n, sharey=True, squeeze=False)[0]
    for ax, d, f in zip(axes, diameters, fields):
        mesh = _field_panel(ax, f, edges, alpha, norm)
        ax.set_title(f"D = {d:g}R")
    axes[0].set_ylabel("z (m)")
    fig.colorbar(mesh, ax=list(axes), shrink=0.9, label=SPEED_LABEL)
    figure_title(fig, f"Speed field, α = {alpha:g}°", list(notes))
    return fig


def _silo_panel(ax, ds: xr.Dataset, edges: dict, sel: dict, norm) -> tuple:
    """One silo's log10 speed map, mirrored, with its walls (bottom and cylinder) and its
    stagnant zone; (mesh, caption, top of the bed drawn (m))."""
    field = ds["speed_field"].sel(sel)
    mesh, logf = _speed_map(ax, field, edges, norm)
    r, z = edges["r"], edges["z"]
    sizes = silo_sizes(ds, sel)
    # the top: the highest row with a filled cell (the reinserted grains fall through the
    # empty space above the bed and give it a speed, but not a bed)
    if "n_field" in ds:
        count = ds["n_field"].sel(sel).transpose("z", "r").values
        rows = np.where(np.any(count >= DEFAULT_MIN_COUNT, axis=1))[0]
    else:
        rows = np.where(np.any(~np.ma.getmaskarray(logf), axis=1))[0]
    ztop = z[min(rows.max() + 2, z.size - 1)] if rows.size else z[-1]
    rw, zw = silo_wall(sizes, ztop)
    for sign in (1, -1):
        ax.plot(sign * rw, zw, color="k", lw=1.2, gid="silo_wall")
    caption = draw_stagnant_zone(ax, ds, edges, sel, sizes)
    half = max(r.max(), sizes["Rs"]) * 1.04
    ax.set_xlim(-half, half)
    ax.xaxis.set_major_locator(MaxNLocator(nbins=3, symmetric=True))
    # a margin below the orifice plane, so that a flat bottom (at z = 0) shows off the frame
    ax.set_ylim(min(0.0, z[0], sizes["z_o"]) - 0.03 * (ztop - z[0]), ztop)
    ax.set_aspect("equal")
    ax.set_xlabel("r (m)")
    return mesh, caption, ztop, half


def figure_silo_field(ds: xr.Dataset, edges: dict, cases: list[tuple[float, float]],
                      notes: list[str] = ()) -> Figure:
    """A silo's figure 2: log10 speed maps on (r, z), one panel per (D, alpha) case
    (:func:`data.silo_field_cases`), with the walls and the stagnant zone's boundary (white:
    per row the inner edge of the stagnant run at the wall, below 5 % of the row's
    centre-line speed; red dashed: its fitted line, angle θ in the panel's title).
    Raises :class:`NotDrawn` without a speed field to show."""
    if "speed_field" not in ds or "r" not in edges:
        raise NotDrawn("the cube has no (r, z) speed field (field_n, field_sum_v)")
    if not cases:
        raise NotDrawn("no case has a speed field")
    fields = [ds["speed_field"].sel(D=d, alpha=a) for d, a in cases]
    norm = _norm(fields, ", ".join(f"D = {d:g}R, α = {a:g}°" for d, a in cases))
    by_alpha = len({a for _, a in cases}) > 1
    n = len(cases)
    width = min(1.5 * n + 0.9, 7.2)
    fig = new_figure(width, 3.0)
    axes = fig.subplots(1, n, sharey=True, squeeze=False)[0]
    tops, halves = [], []
    for ax, (d, a) in zip(axes, cases):
        mesh, caption, ztop, half = _silo_panel(ax, ds, edges, {"D": d, "alpha": a}, norm)
        tops.append(ztop)
        halves.append(half)
        title = f"α = {a:g}°" if by_alpha else f"D = {d:g}R"
        ax.set_title(title + (f"\n{caption}" if caption else ""))
    for ax in axes:                     # sharey: one height for all, that of the tallest bed
        ax.set_ylim(top=max(tops))
    axes[0].set_ylabel("z (m)")
    # the figure's height from the panels' aspect (equal scales), within a sane range
    panel_w = (width - 0.9) / n
    fig.set_figheight(float(np.clip(panel_w * max(tops) / (2 * max(halves)) + 1.3, 2.6, 6.0)))
    fig.colorbar(mesh, ax=list(axes), shrink=0.9, label=SPEED_LABEL)
    keys = [Line2D([], [], color="k", lw=1.2, label="silo wall"),
            Line2D([], [], label="stagnant zone's edge", **EDGE),
            Line2D([], [], color="tab:red", ls="--", lw=1.2, label="fitted boundary")]
    fig.legend(handles=keys, loc="outside lower center", ncol=3, frameon=False)
    d0, a0 = cases[0]
    fixed = f"D = {d0:g}R" if by_alpha else f"α = {a0:g}°"
    figure_title(fig, f"Speed field, {fixed}; stagnant: < {DEFAULT_STAGNANT_FRACTION:.0%} of the "
                "centre-line speed", list(notes))
    return fig
