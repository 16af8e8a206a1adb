"""The solid fraction of the bed along rho, near the axis and near the wall, from the stored
grain-sample counts: the samples of a rho bin's region over the snapshots, times the mean grain
volume, divided by the volume of the region where a binned grain centre can lie.

The regions are those of the profiles: with the (rho, phi) grid (the paper's), the axis region
is its first :data:`DENSITY_COLUMNS` polar-angle columns and the wall region its last ones (the
columns the grid profiles pool); without it, the fixed-width centre and wall bands. Each region
is cut to where the engine bins a grain centre: inside the cone and above the orifice plane
``z_o = rho_o sin(alpha)``, and no closer to the wall than the smallest grain radius
``R (1 - polydispersity)`` (no grain centre comes closer). Where the wall's grid columns are
narrower than a grain radius (near the orifice of a steep cone) no centre fits in them: that
region has no volume and its solid fraction is NaN, unknown rather than empty. The grains
touching the wall pack in a layer, so the wall region's solid fraction is not the bed's
packing; it serves to find where the bed thins out, against its own dense value.
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .coordinate import column_dim, is_silo, profile_dim
from .params import (BANDS, BLOCK, SCHEMA, edges_of, orifice_distance, parameter,
                     silo_geometry)

DENSITY_COLUMNS = 2  #: polar-angle columns of the grid in the axis and in the wall region
VOLUME_STEPS = 32    #: midpoint-rule steps per rho bin of the region volumes


def _sub_rho(ds: xr.Dataset) -> tuple[xr.DataArray, xr.DataArray]:
    """Midpoints (m) of :data:`VOLUME_STEPS` equal steps across each bin of the profile
    coordinate (:func:`~.coordinate.profile_dim`, ``rho`` or ``height``), dims (<profile dim>,
    step), and the step length (m), dims (<profile dim>,)."""
    dim = profile_dim(ds)
    edges = edges_of(ds, dim)
    step = np.diff(edges) / VOLUME_STEPS
    frac = (np.arange(VOLUME_STEPS) + 0.5)
    mid = edges[:-1, None] + step[:, None] * frac[None, :]
    coords = {dim: ds[dim].values}
    return (xr.DataArray(mid, dims=(dim, "step"), coords=coords),
            xr.DataArray(step, dims=dim, coords=coords))


def smallest_radius(ds: xr.Dataset) -> xr.DataArray:
    """The smallest grain radius (m), ``R (1 - p)`` (``grains.radius``,
    ``grains.polydispersity``): no grain centre comes closer to a wall."""
    return (parameter(ds, "grains.radius", SCHEMA)
            * (1.0 - parameter(ds, "grains.polydispersity", SCHEMA)))


def _accessible(ds: xr.Dataset, rho: xr.DataArray) -> tuple[xr.DataArray, xr.DataArray]:
    """The polar angle of the wall phi_w (rad, over the grid) and the largest polar angle
    (rad) of a binned grain centre at distance ``rho`` (m): inside the cone at least the
    smallest grain radius from the wall (``rho sin(phi_w - phi) >= R_min``) and above the
    orifice plane (not cut where D is unknown)."""
    alpha = parameter(ds, "hopper.alpha", coord="alpha")
    phi_wall = np.deg2rad(90.0 - alpha)
    z_o = (orifice_distance(ds) * np.sin(np.deg2rad(alpha))).fillna(0.0)
    off_wall = phi_wall - np.arcsin(np.clip(smallest_radius(ds) / rho, 0.0, 1.0))
    return phi_wall, np.minimum(off_wall, np.arccos(np.clip(z_o / rho, -1.0, 1.0)))


def _volume(rho: xr.DataArray, step: xr.DataArray, phi_lo, phi_hi) -> xr.DataArray:
    """Volume (m3) per rho bin of the solid of revolution phi_lo(rho) <= phi <= phi_hi(rho)
    (rad; empty where phi_hi < phi_lo): the integral of 2 pi rho^2 (cos phi_lo - cos phi_hi)
    over each bin."""
    ring = 2.0 * np.pi * rho ** 2 * (np.cos(phi_lo) - np.cos(np.maximum(phi_hi, phi_lo)))
    return ring.sum("step") * step


def region_volumes(ds: xr.Dataset) -> dict[str, xr.DataArray]:
    """Volume (m3) of the axis (``"center"``) and the wall (``"wall"``) region of every rho
    bin where a binned grain centre can lie, dims (grid..., rho).

    With the (rho, phi) grid: the first and the last :data:`DENSITY_COLUMNS` columns (edges
    from ``phi_frac_bnds``, fractions of phi_w = 90 deg - alpha); otherwise the centre band
    (cylindrical radius below ``bins.band_width``) and the wall band (distance to the wall,
    normal to it, below ``bins.band_width``). Both cut to where the engine bins a grain
    centre (module docstring).
    """
    rho, step = _sub_rho(ds)
    if is_silo(ds):
        return _silo_region_volumes(ds, rho, step)
    phi_wall, top = _accessible(ds, rho)
    if column_dim(ds) in ds.dims:
        frac = edges_of(ds, column_dim(ds))
        lo = {"center": 0.0, "wall": frac[-1 - DENSITY_COLUMNS] * phi_wall}
        hi = {"center": np.minimum(frac[DENSITY_COLUMNS] * phi_wall, top), "wall": top}
    else:
        radius = parameter(ds, "grains.radius", SCHEMA)
        width = parameter(ds, "bins.band_width", SCHEMA) * radius
        reach = np.arcsin(np.clip(width / rho, 0.0, 1.0))
        lo = {"center": 0.0, "wall": np.maximum(phi_wall - reach, 0.0)}
        hi = {"center": np.minimum(reach, top), "wall": top}
    return {region: _volume(rho, step, lo[region], hi[region]) for region in BANDS}


def _silo_region_volumes(ds: xr.Dataset, h: xr.DataArray,
                         step: xr.DataArray) -> dict[str, xr.DataArray]:
    """:func:`region_volumes` of a silo, whose profile coordinate ``height`` is the height h
    (m) above the orifice plane: the grid's columns are fractions f of the side wall's radius
    r_w(z) = min(z / tan(alpha), R_s) at z = z_o + h, so a region f_lo <= f < f_hi of a bin
    holds the integral of pi r_w(z)^2 (f_hi^2 - f_lo^2) dh (without the grid: the centre band
    r < width and the wall band r_w - width <= r < r_w)."""
    geo = silo_geometry(ds)
    rs, tan_a = geo["Rs"], geo["tan_alpha"]
    z = geo["z_o"] + h
    r_w = xr.where(tan_a > 0, np.minimum(z / tan_a.where(tan_a > 0), rs), rs)
    # a centre keeps R_min from the cylinder and, above an inclined bottom, R_min normal to
    # it: (r_cone(z) - r) sin(alpha) >= R_min
    r_min = smallest_radius(ds)
    sin_a = np.sin(np.arctan(tan_a))
    r_cone = xr.where(tan_a > 0, z / tan_a.where(tan_a > 0) - r_min / sin_a.where(tan_a > 0),
                      np.inf)
    reach = np.maximum(np.minimum(rs - r_min, r_cone), 0.0)
    if column_dim(ds) in ds.dims:
        frac = edges_of(ds, column_dim(ds))
        lo = {"center": 0.0, "wall": frac[-1 - DENSITY_COLUMNS] * r_w}
        hi = {"center": frac[DENSITY_COLUMNS] * r_w, "wall": r_w}
    else:
        width = parameter(ds, "bins.band_width", SCHEMA) * geo["R"]
        lo = {"center": 0.0, "wall": np.maximum(r_w - width, 0.0)}
        hi = {"center": np.minimum(width, r_w), "wall": r_w}
    return {region: (np.pi * (np.maximum(np.minimum(hi[region], reach), lo[region]) ** 2
                              - lo[region] ** 2)).sum("step") * step
            for region in BANDS}


def region_counts(ds: xr.Dataset) -> dict[str, xr.DataArray] | None:
    """Grain-samples (1) of the axis and the wall region per rho bin, summed over the blocks,
    dims (grid..., rho); the regions of :func:`region_volumes`. None without the counts."""
    column = column_dim(ds)
    if column in ds.dims and "grid_n" in ds:
        n = ds["grid_n"].fillna(0)
        columns = {"center": slice(0, DENSITY_COLUMNS), "wall": slice(-DENSITY_COLUMNS, None)}
        counts = {r: n.isel({column: columns[r]}).sum(column) for r in BANDS}
    elif all(f"{r}_n" in ds for r in BANDS):
        counts = {r: ds[f"{r}_n"].fillna(0) for r in BANDS}
    else:
        return None
    return {r: c.sum(BLOCK) if BLOCK in c.dims else c for r, c in counts.items()}


def _steps(seconds: xr.DataArray, dt: xr.DataArray) -> xr.DataArray:
    """Time steps in ``seconds`` as the engine counts them (``sim.hopper.HopperConfig.steps``:
    rounded, at least 1 for a positive interval)."""
    return xr.where(seconds > 0, np.maximum(1.0, np.round(seconds / dt)), 0.0)


def snapshots(ds: xr.Dataset) -> xr.DataArray:
    """Snapshots (1) behind the counts summed over the blocks, dims (grid...); NaN where the
    dataset lacks a sampling parameter.

    The engine bins the velocities at flow steps f = k s (k >= 1, s the steps of
    ``protocol.sample_interval``) with ``f`` at least the steps of ``protocol.average_start``
    and at most those of ``protocol.duration`` (all with ``protocol.dt``). Pooled replicas
    (more blocks than ``bins.blocks``) count once per replica.
    """
    names = ("protocol.dt", "protocol.sample_interval", "protocol.average_start",
             "protocol.duration")
    dt, every, start, duration = (parameter(ds, n) for n in names)
    every, start, end = (_steps(x, dt) for x in (every, start, duration))
    first = np.ceil(np.maximum(start, every) / every)
    count = np.maximum(np.floor(end / every) - first + 1.0, 0.0)
    blocks = ds.sizes.get(BLOCK, 1)
    return count * blocks / parameter(ds, "bins.blocks", blocks)


def grain_volume(ds: xr.Dataset) -> xr.DataArray:
    """Mean grain volume (m3): 4/3 pi R^3 (1 + p^2) for radii uniform in R [1 - p, 1 + p]
    (``grains.radius``, ``grains.polydispersity``)."""
    radius = parameter(ds, "grains.radius", SCHEMA)
    p = parameter(ds, "grains.polydispersity", SCHEMA)
    return 4.0 / 3.0 * np.pi * radius ** 3 * (1.0 + p ** 2)


def solid_fraction(ds: xr.Dataset) -> xr.Dataset | None:
    """Time-averaged solid fraction of the axis and the wall region per rho bin.

    Parameters
    ----------
    ds : xarray.Dataset
        Raw dataset or cube with ``grid_n`` (or ``center_n``, ``wall_n``) and the
        ``discharged_mass`` series.

    Returns
    -------
    xarray.Dataset or None
        ``solid_fraction_center``, ``solid_fraction_wall`` (1), dims (grid..., rho):
        samples x mean grain volume / (snapshots x region volume); NaN where the region has
        no volume or the snapshots are unknown (:func:`snapshots`). None without the counts.
    """
    counts = region_counts(ds)
    if counts is None:
        return None
    volumes = region_volumes(ds)
    per_sample = grain_volume(ds) / snapshots(ds)
    out = {}
    for region in BANDS:
        where = "axis" if region == "center" else "cone wall"
        frac = counts[region] * per_sample / volumes[region].where(volumes[region] > 0)
        out[f"solid_fraction_{region}"] = frac.assign_attrs(
            units="1", long_name=f"solid fraction near the {where} (time average)",
            cell_methods="time: mean")
    return xr.Dataset(out)
