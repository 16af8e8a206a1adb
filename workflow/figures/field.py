"""The paper's figure 2: log10 speed maps on (r, z), one panel per D, with the cone wall."""
from __future__ import annotations

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

from .style import NotDrawn, _new_figure, _title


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
                 notes: list[str] = ()) -> Figure:
    """Figure 2: log10 speed maps (m s-1) on (r, z), one panel per D, shared colour bar.
    Raises :class:`NotDrawn` without a speed field to show."""
    from matplotlib.colors import Normalize
    if "speed_field" not in ds or "r" not in edges:
        raise NotDrawn("the cube has no (r, z) speed field (field_n, field_sum_v)")
    if not diameters:
        raise NotDrawn(f"no D has a speed field at α = {alpha:g}°")
    fields = [ds["speed_field"].sel(D=d, alpha=alpha) for d in diameters]
    logs = np.concatenate([np.log10(f.values[np.isfinite(f.values) & (f.values > 0)])
                           for f in fields])
    if logs.size == 0:
        raise NotDrawn(f"the speed field is zero or NaN everywhere at α = {alpha:g}°")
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
