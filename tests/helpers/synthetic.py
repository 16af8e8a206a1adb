"""Synthetic raw datasets with the schema of docs/dataset.md and known answers.

:func:`make_raw` builds the sums and counts a task (or a cube of tasks) would write, from
given speed functions, so that tests of the analysis can compare with exact values.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

COMPONENTS = ["rho", "phi", "theta"]
DT = 1e-5          #: s, protocol.dt of a dataset with a solid fraction
BAND_WIDTH = 2.0   #: R, bins.band_width of a dataset with a solid fraction


def power_law(amplitude: float, exponent: float, rho_ref: float = 0.1):
    """Speed function v(rho, D, alpha) = amplitude * (rho / rho_ref)^-exponent (m s-1)."""
    return lambda rho, D, alpha: amplitude * (rho / rho_ref) ** (-exponent) + 0.0 * D * alpha


def _bounds(centres: np.ndarray, width: float) -> np.ndarray:
    return np.stack([centres - width / 2, centres + width / 2], axis=-1)


def _direction(angle_deg: float) -> xr.DataArray:
    """Unit vector mostly along -e_rho, tilted by angle_deg towards e_phi."""
    a = np.deg2rad(angle_deg)
    return xr.DataArray([-np.cos(a), np.sin(a), 0.0], dims="component",
                        coords={"component": COMPONENTS})


def _grid(D, alpha, extra):
    coords = {"D": np.asarray(D, float), "alpha": np.asarray(alpha, float)}
    for name, values in (extra or {}).items():
        coords[name] = np.asarray(values)
    return coords


def _band(speed, counts, blocks, noise, rng, direction):
    """Sums and counts of one band: per-block mean vector = speed * (1 + noise * eps)."""
    shape = tuple(counts.sizes[d] for d in counts.dims)
    eps = xr.DataArray(rng.standard_normal(shape), dims=counts.dims)
    mean = speed * (1.0 + noise * eps) * direction
    return counts, (counts * mean).where(counts > 0, 0.0)


def make_raw(v_center=None, v_wall=None, *, D=(8.0,), alpha=(60.0,), extra=None,
             n_rho=30, rho_width=0.01, rho_first=0.005, n_blocks=10, count=40,
             rho_top=None, empty_blocks=None, noise=0.0, seed=0, angle_deg=20.0,
             field_speed=None, cell=0.01, n_r=12, n_z=30, flow=None, duration=4.0,
             sample_interval=0.005, mass_noise=0.0, radius=0.005, density=8000.0,
             average_start=1.0, solid_fraction=None):
    """A raw dataset / cube with known profiles.

    Parameters
    ----------
    v_center, v_wall : callable(rho, D, alpha) -> speed (m s-1), optional
        Speed of the time-averaged velocity in the bands, given DataArrays; default power
        laws with exponents 2.0 (centre) and 1.8 (wall).
    D, alpha : sequence of float
        Grid values (R, degrees).
    extra : dict, optional
        Further grid dimensions, name -> values (the profiles do not depend on them).
    n_rho, rho_width, rho_first : int, float, float
        Number of rho bins, their width and the first centre (m).
    n_blocks, count : int
        Blocks and grain-samples per block and bin.
    rho_top : callable(D, alpha) -> rho (m), optional
        Bins above it are empty (the free surface).
    empty_blocks : int, optional
        Number of leading blocks left empty in every bin.
    noise : float
        Relative Gaussian scatter of each block's mean velocity.
    angle_deg : float
        Tilt of the velocity from -e_rho towards e_phi (the modulus does not change).
    field_speed : callable(r, z, D, alpha) -> speed, optional
        Speed on the meridional grid (default 0.1 m/s everywhere inside the cone).
    flow : callable(D, alpha) -> kg s-1, optional
        Discharge rate (default 1 kg/s); the series is W t plus a random walk of
        `mass_noise` kg per sqrt(s).
    solid_fraction : callable(rho, D, alpha) -> solid fraction, optional
        A bed of this time-averaged solid fraction (1): the counts of each band become
        solid fraction x band volume x snapshots per block / grain volume (zero where
        `rho_top` or `empty_blocks` empty them; `count` is then unused), and the dataset
        carries the sampling parameters the analysis needs to recover it. Without it the
        counts are `count` everywhere and the sampling parameters are left out (the
        analysis then has no solid fraction).
    """
    rng = np.random.default_rng(seed)
    v_center = v_center or power_law(0.05, 2.0)
    v_wall = v_wall or power_law(0.04, 1.8)
    coords = _grid(D, alpha, extra)
    rho_c = rho_first + rho_width * np.arange(n_rho)
    rho = xr.DataArray(rho_c, dims="rho", coords={"rho": rho_c})
    Dg, ag = xr.DataArray(coords["D"], dims="D"), xr.DataArray(coords["alpha"], dims="alpha")
    grid = {k: v for k, v in coords.items()}
    block = xr.DataArray(np.arange(n_blocks), dims="block")
    ones = xr.ones_like(block, dtype=float)
    for name, values in (extra or {}).items():
        ones = ones * xr.DataArray(np.ones(len(values)), dims=name)
    counts = (ones * xr.ones_like(rho) * xr.ones_like(Dg) * xr.ones_like(ag)) * count
    if rho_top is not None:
        counts = counts.where(rho <= rho_top(Dg, ag), 0.0)
    if empty_blocks:
        counts = counts.where(block >= empty_blocks, 0.0)
    order = ["D", "alpha", *(extra or {}), "block", "rho"]
    counts = counts.transpose(*order).drop_vars(list(counts.coords))
    direction = _direction(angle_deg)
    attrs = {"grains.radius": radius, "grains.density": density,
             "protocol.average_start": average_start, "Conventions": "CF-1.10"}
    by_band = {"center": counts, "wall": counts}
    if solid_fraction is not None:
        attrs.update({"protocol.dt": DT, "protocol.sample_interval": sample_interval,
                      "protocol.duration": duration, "bins.blocks": n_blocks,
                      "bins.band_width": BAND_WIDTH, "grains.polydispersity": 0.0})
        skeleton = xr.Dataset(coords={**grid, "block": np.arange(n_blocks), "rho": rho_c},
                              attrs=attrs)
        skeleton["rho_bnds"] = (("rho", "nv"), _bounds(rho_c, rho_width))
        by_band = _bed_counts(solid_fraction(rho, Dg, ag), counts, skeleton, n_blocks, order)
    data = {}
    for band, fn in (("center", v_center), ("wall", v_wall)):
        speed = fn(rho, Dg, ag).drop_vars(["rho", "D", "alpha"], errors="ignore")
        n, s = _band(speed, by_band[band], n_blocks, noise, rng, direction)
        data[f"{band}_n"] = n.transpose(*order)
        data[f"{band}_sum_v"] = s.transpose(*order, "component")
        data[f"{band}_sum_v2"] = (s ** 2 / n.where(n > 0, 1)).transpose(*order, "component")
    data.update(_field(field_speed, Dg, ag, ones, count, cell, n_r, n_z, direction, extra))
    data.update(_mass(flow, Dg, ag, duration, sample_interval, mass_noise, rng, extra))
    r_c = cell * (0.5 + np.arange(n_r))
    z_c = cell * (0.5 + np.arange(n_z))
    t = np.arange(0.0, duration + sample_interval / 2, sample_interval)
    ds = xr.Dataset(data, coords={**grid, "block": np.arange(n_blocks), "rho": rho_c,
                                  "r": r_c, "z": z_c, "component": COMPONENTS, "time": t})
    ds["rho_bnds"] = (("rho", "nv"), _bounds(rho_c, rho_width))
    ds["r_bnds"] = (("r", "nv"), _bounds(r_c, cell))
    ds["z_bnds"] = (("z", "nv"), _bounds(z_c, cell))
    ds.attrs.update(attrs)
    return ds


def _bed_counts(fraction, counts, skeleton, n_blocks, order):
    """Counts per band of a bed of solid fraction `fraction` (1, over rho and the grid):
    fraction x region volume x snapshots per block / grain volume where `counts` > 0."""
    from workflow import analysis

    per_block = analysis.snapshots(skeleton) / n_blocks / analysis.grain_volume(skeleton)
    volumes = analysis.region_volumes(skeleton)
    fraction = fraction.drop_vars(["rho", "D", "alpha"], errors="ignore")
    return {band: ((counts > 0) * fraction * volumes[band].drop_vars(list(volumes[band].coords))
                   * per_block).transpose(*order)
            for band in ("center", "wall")}


def _field(field_speed, Dg, ag, ones, count, cell, n_r, n_z, direction, extra):
    r_c = cell * (0.5 + np.arange(n_r))
    z_c = cell * (0.5 + np.arange(n_z))
    r = xr.DataArray(r_c, dims="r")
    z = xr.DataArray(z_c, dims="z")
    inside = r <= z / np.tan(np.deg2rad(ag))
    n = (ones * inside * xr.ones_like(Dg)).astype(float) * count
    speed = field_speed(r, z, Dg, ag) if field_speed else 0.1 + 0.0 * r * z * Dg * ag
    s = n * speed * direction
    order = ["D", "alpha", *(extra or {}), "block", "r", "z"]
    return {"field_n": n.transpose(*order), "field_sum_v": s.transpose(*order, "component")}


def _mass(flow, Dg, ag, duration, dt, mass_noise, rng, extra):
    t = xr.DataArray(np.arange(0.0, duration + dt / 2, dt), dims="time")
    rate = flow(Dg, ag) if flow else 1.0 + 0.0 * Dg * ag
    dims = ["D", "alpha", *(extra or {})]
    rate = rate * xr.DataArray(np.ones([len(v) for v in (extra or {}).values()]),
                               dims=list(extra or {}))
    rate = rate.transpose(*dims)
    steps = rng.standard_normal(rate.shape + (t.size,)) * mass_noise * np.sqrt(dt)
    walk = np.cumsum(steps, axis=-1)
    walk -= walk[..., :1]
    mass = rate * t + xr.DataArray(walk, dims=[*dims, "time"])
    return {"discharged_mass": mass.transpose(*dims, "time")}


def add_wall_contacts(raw: xr.Dataset, sticking, mobilised=0.3, fn=2.0) -> xr.Dataset:
    """``raw`` with the grain–cone contact sums ``wallc_*`` of a known sticking fraction.

    Block b holds (b + 1) x ``wall_n`` contacts in each rho bin (so that pooling over the
    blocks is weighted by their contacts), of which the fraction ``1 - sticking`` slides.

    Parameters
    ----------
    raw : xarray.Dataset
        A dataset of :func:`make_raw` (it gives ``wall_n``, (grid..., block, rho)).
    sticking : float or xarray.DataArray
        Fraction of the contacts that stick, 1; any of the dims of ``wall_n``.
    mobilised : float or xarray.DataArray
        Mobilised friction |F_t|/f_n of every contact, 1.
    fn : float
        Normal force of every contact, N.
    """
    n = raw["wall_n"] * (1.0 + raw["block"])
    order = n.dims
    out = raw.copy()
    out["wallc_n"] = n
    out["wallc_sliding"] = (n * (1.0 - sticking)).transpose(*order)
    out["wallc_sum_ratio"] = (n * mobilised).transpose(*order)
    out["wallc_sum_fn"] = n * fn
    return out


def hopper_result(cfg, *, nrho=6, nr=4, nz=5, nt=7, nphi=3, ng=11, **fields):
    """A :class:`sim.hopper.HopperResult` of the real shapes without a simulation: edges from
    0 to 1 m (rho, r, z; phi to 0.5 rad), every sum and count 1, the grains at rest at the
    origin with R = 5 mm; ``fields`` replace any of them (``field_n=...``, ``r_edges=...``).

    Parameters
    ----------
    cfg : sim.hopper.HopperConfig
        The run's configuration (its ``n_blocks`` sizes the blocks).
    nrho, nr, nz, nt, nphi, ng : int
        The numbers of rho bins, r and z cells, samples in time, phi columns and grains.
    """
    from sim.hopper import HopperResult

    nb = cfg.n_blocks
    ones = {
        "center_n": (nb, nrho), "center_sum_v": (nb, nrho, 3), "center_sum_v2": (nb, nrho, 3),
        "center_sum_speed": (nb, nrho), "wall_n": (nb, nrho), "wall_sum_v": (nb, nrho, 3),
        "wall_sum_v2": (nb, nrho, 3), "wall_sum_speed": (nb, nrho), "field_n": (nb, nr, nz),
        "field_sum_v": (nb, nr, nz, 3), "discharged_mass": (nt,), "n_inside": (nt,),
        "discharged_count": (nt,), "reinserted_count": (nt,), "grid_n": (nb, nrho, nphi),
        "grid_sum_v": (nb, nrho, nphi, 3), "grid_sum_speed": (nb, nrho, nphi),
        "wallc_n": (nb, nrho), "wallc_sum_ratio": (nb, nrho), "wallc_sliding": (nb, nrho),
        "wallc_sum_fn": (nb, nrho)}
    values = {k: np.ones(shape) for k, shape in ones.items()}
    values.update(
        rho_edges=np.linspace(0, 1, nrho + 1), r_edges=np.linspace(0, 1, nr + 1),
        z_edges=np.linspace(0, 1, nz + 1), phi_edges=np.linspace(0, 0.5, nphi + 1),
        time=np.linspace(0, 1, nt), final_position=np.zeros((ng, 3)),
        final_velocity=np.zeros((ng, 3)), grain_radius=np.full(ng, 0.005))
    values.update(fields)
    return HopperResult(config=cfg, **values)
