"""The paper's figure 1: a snapshot of the grains in a thin slab through the hopper axis,
coloured by speed, with the cone drawn (from the final positions stored in the task files)."""
from __future__ import annotations

import numpy as np
import xarray as xr
from matplotlib.collections import EllipseCollection
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from .. import analysis
from ..analysis.coordinate import is_silo
from .silo import silo_wall
from .style import COLUMN_WIDTH, NotDrawn, new_figure, figure_title

#: half-thickness of the slab |y| < SLAB * R through the axis
SLAB = 2.0
PAPER_D, PAPER_ALPHA = 8.0, 60.0


def _nearest_point(cube: xr.Dataset) -> tuple[xr.Dataset, list[str]]:
    """The final positions, velocities and radii at the grid point nearest D = 8R,
    alpha = 60 deg that has them (other grid dims at their first value, replica 0), in one
    selection, and notes naming the choice."""
    ds, notes = cube[["final_position", "final_velocity", "grain_radius"]], []
    have_data = ds["final_position"].notnull()
    for dim, want in (("D", PAPER_D), ("alpha", PAPER_ALPHA)):
        if dim in ds.dims:
            have = ds[dim].values[have_data.any([d for d in have_data.dims if d != dim]).values]
            if have.size == 0:
                raise ValueError("final_position: no task of the cube has it")
            pick = {dim: have[np.argmin(np.abs(have.astype(float) - want))]}
            ds, have_data = ds.sel(pick), have_data.sel(pick)
    for dim in [d for d in ds["final_position"].dims if d not in ("grain", "xyz")]:
        notes.append(f"{dim} = {ds[dim].values[0]}" if dim != "replica" else "replica 0")
        ds = ds.isel({dim: 0})
    return ds, notes


def figure_snapshot(cube: xr.Dataset, notes: list[str] = ()) -> Figure:
    """Grains with |y| < SLAB R in the x-z plane at the end of the run, coloured by speed (log
    scale), drawn to scale, with the cone wall and the orifice (a silo's: its bottom and
    cylinder). Raises :class:`NotDrawn` without positions."""
    if "final_position" not in cube:
        raise NotDrawn("the cube has no final grain positions (final_position)")
    point, extra = _nearest_point(cube)
    pos = point["final_position"]
    ok = point["grain_radius"].notnull().values
    x, v, r = (pos.values[ok], point["final_velocity"].values[ok],
               point["grain_radius"].values[ok])
    D = float(pos["D"]) if "D" in pos.coords else float(analysis.parameter(cube, "hopper.D"))
    alpha = float(pos["alpha"]) if "alpha" in pos.coords else \
        float(analysis.parameter(cube, "hopper.alpha"))
    R = float(analysis.parameter(cube, "grains.radius", analysis.SCHEMA))
    tan_a = np.tan(np.radians(alpha))
    z_o = 0.5 * D * R * tan_a
    inside = (np.abs(x[:, 1]) < SLAB * R) & (x[:, 2] > z_o - 4 * R)
    speed = np.linalg.norm(v[inside], axis=1)
    xs, zs, rs = x[inside, 0], x[inside, 2], r[inside]
    if xs.size == 0:
        raise NotDrawn(f"no grain in the slab |y| < {SLAB:g}R above the orifice")
    top = float(zs.max()) + 2 * R
    silo = is_silo(cube)
    fig = new_figure(COLUMN_WIDTH, COLUMN_WIDTH * (1.3 if silo else 1.1))
    ax = fig.add_subplot()
    floor = max(float(np.percentile(speed, 2)), 1e-5)
    norm = LogNorm(vmin=floor, vmax=max(float(speed.max()), 10 * floor))
    grains = EllipseCollection(2 * rs, 2 * rs, np.zeros_like(rs), units="xy",
                               offsets=np.column_stack([xs, zs]), offset_transform=ax.transData,
                               cmap="viridis", norm=norm, linewidths=0)
    grains.set_array(np.maximum(speed, floor))
    ax.add_collection(grains)
    if silo:            # the bottom from the orifice's rim to the cylinder, then the cylinder
        rs = 0.5 * float(analysis.parameter(cube, "hopper.silo_diameter")) * R
        rw, zw = silo_wall({"D": D * R, "Rs": rs, "z_o": z_o, "z_c": rs * tan_a}, top)
        for sign in (1, -1):
            ax.plot(sign * rw, zw, color="k", lw=1.0)
        ax.set_xlim(-rs - R, rs + R)
        ax.xaxis.set_major_locator(MaxNLocator(nbins=3, symmetric=True))
    else:
        zz = np.array([z_o, top])
        for sign in (1, -1):
            ax.plot(sign * zz / tan_a, zz, color="k", lw=1.0)
            ax.plot([sign * (zz[0] / tan_a), sign * (zz[0] / tan_a) + sign * 3 * R],
                    [z_o, z_o], color="k", lw=0.6)
        ax.set_xlim(-top / tan_a - R, top / tan_a + R)
    ax.set_ylim(min(float(zs.min()) - R, z_o - 4 * R), top)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("z (m)")
    fig.colorbar(grains, ax=ax, label="speed |v| (m s$^{-1}$)", shrink=0.7)
    figure_title(fig, f"Snapshot at the end of the run, slab |y| < {SLAB:g}R, D = {D:g}R, "
                f"α = {alpha:g}°", [*extra, *notes])
    return fig
