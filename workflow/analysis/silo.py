"""The variables only a silo has (:func:`silo_variables`): its stagnant zone, the transition
height of I_LMF and Janssen's law on the settled bed.

Works on a silo's dataset, along its profile coordinate ``height`` (m above the orifice
plane, :mod:`workflow.analysis.coordinate`), once :func:`workflow.analysis.derive` has added the
profiles and the speed field; every case of the grid is analysed on its own with the numpy
functions of :mod:`workflow.analysis.funnel` and :mod:`workflow.analysis.janssen`
(docs/silos.md has the definitions).

Per case (dims (grid...)): ``stagnant_fraction`` (1), ``stagnant_angle`` and
``stagnant_angle_err`` (degree, the boundary's angle from the horizontal),
``transition_height`` (m, dims (grid..., profile)), ``janssen_sigma_inf``,
``janssen_length`` (+ ``_err``), ``janssen_K_length``, ``janssen_K_saturation``,
``settled_bulk_density`` and ``janssen_note``; ``wall_stress_settled`` (Pa, dims (grid...,
height)) is the settled bed's wall normal stress; ``apparent_mass`` (kg) the settled bed's
load on its floor over g, and ``apparent_mass_fraction`` (1) that over the filled mass:
Janssen's classic curve, 1 where the walls carry nothing.
"""
from __future__ import annotations

import math

import numpy as np
import xarray as xr

from .funnel import (DEFAULT_MIN_COUNT, DEFAULT_STAGNANT_FRACTION, DEFAULT_TRANSITION_LEVEL,
                     stagnant_boundary, stagnant_fraction, stagnant_mask, transition_height)
from .janssen import janssen_K_from_length, janssen_K_from_saturation, janssen_fit
from .coordinate import profile_dim
from .params import SCHEMA, edges_of, grid_dims, parameter, silo_geometry
from .density import grain_volume
from .bed_stress import BedStress, bed_stress_measures

__all__ = ["SILO_VARIABLES", "silo_variables", "settled_wall_stress", "janssen_bins",
           "stagnant_zone", "wall_friction"]

#: what the settled bed's contact stress adds (task files with ``settled_stress``):
#: BedStress's fields as ``janssen_<field>`` per case, and three profiles along the height
BED_STRESS_VARIABLES = tuple(f"janssen_{k}" for k in BedStress._fields if k != "n") + (
    "vertical_stress_settled", "radial_stress_settled", "wall_friction_mobilised")
#: the variables :func:`silo_variables` adds
SILO_VARIABLES = ("stagnant_fraction", "stagnant_angle", "stagnant_angle_err",
                  "transition_height", "janssen_sigma_inf", "janssen_sigma_inf_err",
                  "janssen_length", "janssen_length_err", "janssen_K_length",
                  "janssen_K_saturation", "settled_bulk_density", "janssen_K_linear",
                  "janssen_K_linear_err", "janssen_note",
                  "wall_stress_settled", "apparent_mass", "apparent_mass_fraction"
                  ) + BED_STRESS_VARIABLES
#: units and long names of the per-case ones
_BED_STRESS_ATTRS = {
    "K_wall": ("1", "Janssen's K by its definition: wall normal stress over the mean "
                    "vertical contact stress, sigma_w / sigma_zz, over the fit's bins"),
    "K_wall_err": ("1", "standard error of janssen_K_wall (scatter of the bins)"),
    "K_direct": ("1", "mean radial over vertical contact stress inside the bed, sigma_rr / "
                      "sigma_zz, over the fit's bins"),
    "K_direct_err": ("1", "standard error of janssen_K_direct (scatter of the bins)"),
    "mu_mobilised": ("1", "vertical wall friction the settled bed mobilises: sum F_t,z / sum "
                          "f_n of the grain-cylinder contacts of the fit's bins"),
    "mu_mobilised_err": ("1", "standard error of janssen_mu_mobilised (scatter of the bins)"),
    "ft_ratio": ("1", "sum |F_t| / sum f_n of the grain-cylinder contacts of the fit's bins"),
    "length_predicted": ("m", "Janssen length with the wall friction fully mobilised, D_s / "
                              "(4 mu_w K_wall)"),
    "length_mobilised": ("m", "Janssen length with the friction the wall exerts, D_s / (4 "
                              "mu_mobilised K_wall)"),
    "vertical_sigma_inf": ("Pa", "saturation of Janssen's curve fitted to sigma_zz(d)"),
    "vertical_sigma_inf_err": ("Pa", "standard error of janssen_vertical_sigma_inf"),
    "vertical_length": ("m", "Janssen length of the curve fitted to sigma_zz(d)"),
    "vertical_length_err": ("m", "standard error of janssen_vertical_length"),
    "vertical_note": ("", "why the fit to sigma_zz failed ('ok' where it fitted)"),
}

#: contacts a height bin of the settled bed needs for its wall stress to enter Janssen's fit
MIN_JANSSEN_CONTACTS = 5
GRAVITY_DEFAULT = 10.0
#: grain radii above the cylinder's lower edge where Janssen's fit starts
EDGE_CLEARANCE = 2.0


def settled_wall_stress(ds: xr.Dataset) -> xr.DataArray | None:
    """The settled bed's wall normal stress (Pa) per height bin: the grain–cylinder normal
    forces just before the opening over the bin's cylinder area, ``sum f_n / (2 pi R_s dh)``;
    dims (grid..., height). None without ``settled_wall_fn``."""
    if "settled_wall_fn" not in ds or "settled_top" not in ds:
        return None
    dim = profile_dim(ds)
    edges = edges_of(ds, dim)
    dh = xr.DataArray(np.diff(edges), dims=dim, coords={dim: ds[dim].values})
    rs = silo_geometry(ds)["Rs"]
    stress = ds["settled_wall_fn"] / (2.0 * math.pi * rs * dh)
    return stress.assign_attrs(units="Pa", long_name="wall normal stress of the settled bed "
                                                     "(grain-cylinder contacts at the opening)")


def _cases(da: xr.DataArray, dims: list[str]):
    """Index dicts of every grid point of ``da`` over ``dims``."""
    sizes = [da.sizes[d] for d in dims]
    for idx in np.ndindex(*sizes):
        yield dict(zip(dims, idx))


def _scalar(ds, da, sel):
    """The value of a grid DataArray ``da`` (maybe 0-d) at the grid point ``sel``."""
    sub = {k: v for k, v in sel.items() if k in da.dims}
    return float(da.isel(sub)) if sub else float(da)


def _bulk_density(ds, geo, sel, top):
    """Mass (kg) of the grains over the silo's volume up to ``top`` (m): the settled bed's
    bulk density, kg m-3."""
    rs, z_o, z_c, tan_a = (_scalar(ds, geo[k], sel) for k in ("Rs", "z_o", "z_c", "tan_alpha"))
    volume = math.pi * rs ** 2 * max(top - z_c, 0.0)
    if tan_a > 0:
        volume += math.pi * (min(top, z_c) ** 3 - z_o ** 3) / (3.0 * tan_a ** 2)
    mass = (_scalar(ds, parameter(ds, "grains.count"), sel)
            * _scalar(ds, grain_volume(ds), sel)
            * _scalar(ds, parameter(ds, "grains.density", SCHEMA), sel))
    return mass / volume if volume > 0 else np.nan


def stagnant_zone(speed, count, r_edges, z_edges, z_o: float, rs: float,
                  fraction: float = DEFAULT_STAGNANT_FRACTION):
    """One case's stagnant zone as :func:`silo_variables` defines it: ``(mask, filled,
    boundary)``, the stagnant and filled cells above the orifice plane (arrays (NR, NZ)) and
    the :class:`~.funnel.StagnantBoundary` fitted up to 2 R_s above it; None when the
    centre-line column has no speed or no cell is filled.

    The reference speed is the centre-line speed of each row (the innermost cell; rows where
    it is missing take the largest one), so the criterion is relative to the flowing channel
    at the same height (docs/silos.md).

    Parameters
    ----------
    speed, count : ndarray, shape (NR, NZ)
        The speed field (m s-1) and its grain-samples.
    r_edges, z_edges : ndarray
        Cell edges (m).
    z_o, rs : float
        Orifice plane (m above the bottom cone's vertex) and cylinder radius (m).
    fraction : float
        Stagnant threshold as a fraction of the row's centre-line speed.
    """
    speed = np.asarray(speed, dtype=float)
    count = np.asarray(count, dtype=float)
    z_edges = np.asarray(z_edges, dtype=float)
    z_mid = 0.5 * (z_edges[:-1] + z_edges[1:])
    above = z_mid >= z_o
    v_ref = np.where(np.isfinite(speed[0]) & (speed[0] > 0), speed[0], np.nan)
    if not np.isfinite(v_ref).any():
        return None
    v_ref = np.where(np.isfinite(v_ref), v_ref, np.nanmax(v_ref))
    mask = stagnant_mask(speed, count, v_ref, fraction) & above[None, :]
    filled = (count >= DEFAULT_MIN_COUNT) & above[None, :]
    if not filled.any():
        return None
    boundary = stagnant_boundary(mask, filled, r_edges, z_edges, z_o, h_max=2.0 * rs)
    return mask, filled, boundary


def silo_variables(ds: xr.Dataset, fraction: float = DEFAULT_STAGNANT_FRACTION,
                   level: float = DEFAULT_TRANSITION_LEVEL) -> xr.Dataset:
    """The silo's own variables (module docstring) of a silo's derived dataset (needs
    ``speed_field``, ``n_field`` and ``I_LMF``; parts that are missing give NaN).

    Parameters
    ----------
    ds : xarray.Dataset
        A silo's task dataset or cube after :func:`workflow.analysis.derive`'s profiles.
    fraction : float
        Stagnant threshold as a fraction of the centre-line speed of the same row.
    level : float
        The I_LMF the transition height is taken at.
    """
    geo = silo_geometry(ds)
    out = {}
    grid = grid_dims(ds["speed_field"]) if "speed_field" in ds else []
    shape = [ds.sizes[d] for d in grid]
    coords = {d: ds[d] for d in grid if d in ds.coords}
    nan = lambda: np.full(shape, np.nan)              # noqa: E731
    frac, angle, angle_err = nan(), nan(), nan()
    if "speed_field" in ds:
        r_edges, z_edges = edges_of(ds, "r"), edges_of(ds, "z")
        for sel in _cases(ds["speed_field"], grid):
            idx = tuple(sel[d] for d in grid)
            speed = ds["speed_field"].isel(sel).transpose("r", "z").values
            count = ds["n_field"].isel(sel).transpose("r", "z").values
            zone = stagnant_zone(speed, count, r_edges, z_edges, _scalar(ds, geo["z_o"], sel),
                                 _scalar(ds, geo["Rs"], sel), fraction)
            if zone is not None:
                mask, filled, b = zone
                frac[idx] = stagnant_fraction(mask, filled, r_edges, z_edges)
                angle[idx], angle_err[idx] = b.angle, b.angle_err
    out["stagnant_fraction"] = xr.DataArray(frac, dims=grid, coords=coords, attrs={
        "units": "1", "long_name": f"volume fraction of the bed slower than {fraction:g} of "
                                   "the centre-line speed at its height (stagnant zone)"})
    out["stagnant_angle"] = xr.DataArray(angle, dims=grid, coords=coords, attrs={
        "units": "degree", "long_name": "angle of the stagnant zone's boundary from the "
                                        "horizontal"})
    out["stagnant_angle_err"] = xr.DataArray(angle_err, dims=grid, coords=coords, attrs={
        "units": "degree", "long_name": "standard error of stagnant_angle"})
    if "I_LMF" in ds:
        ilmf = ds["I_LMF"]
        dim = profile_dim(ds)
        height = ds[dim].values.astype(float)
        th = xr.apply_ufunc(lambda v: transition_height(height, v, level), ilmf,
                            input_core_dims=[[dim]], vectorize=True)
        out["transition_height"] = th.assign_attrs(
            units="m", long_name=f"height above the orifice where I_LMF first reaches {level:g}")
    out.update(_janssen(ds, geo))
    return xr.Dataset(out)


def janssen_bins(z: np.ndarray, contacts: np.ndarray, z_c: float, radius: float) -> np.ndarray:
    """Which height bins of a settled bed Janssen's fit may take (besides lying below the
    surface with a finite stress): those with at least :data:`MIN_JANSSEN_CONTACTS`
    grain–cylinder contacts whose centre ``z`` (m) is at least :data:`EDGE_CLEARANCE` grain
    radii above the cylinder's lower edge ``z_c`` (m). The grains of the lower bins rest on
    the bottom as well, so their wall force is not the column's (an edge dip)."""
    return (np.asarray(contacts) >= MIN_JANSSEN_CONTACTS) & (
        np.asarray(z) >= z_c + EDGE_CLEARANCE * radius)


def linear_K(depth: np.ndarray, stress: np.ndarray, bulk_density: float,
             gravity: float = GRAVITY_DEFAULT) -> tuple[float, float]:
    """K of the hydrostatic limit sigma_w = K rho_b g d (Janssen's law for d << lambda, and
    the whole profile where the wall friction carries no weight): the least-squares slope
    through the origin, ``K = sum(sigma d) / (rho_b g sum(d^2))``, with its standard error
    from the residuals. ``depth`` (m) and ``stress`` (Pa) are (n,) arrays; NaN for n < 2."""
    d = np.asarray(depth, float)
    s = np.asarray(stress, float)
    if d.size < 2 or not np.isfinite(bulk_density) or bulk_density <= 0:
        return np.nan, np.nan
    scale = bulk_density * gravity
    k = float(np.sum(s * d) / (scale * np.sum(d * d)))
    resid = s - k * scale * d
    err = float(np.sqrt(np.sum(resid ** 2) / (d.size - 1) / np.sum(d * d)) / scale)
    return k, err


def _janssen(ds: xr.Dataset, geo: dict) -> dict[str, xr.DataArray]:
    """Janssen's law fitted to the settled bed's wall stress, per case."""
    stress = settled_wall_stress(ds)
    if stress is None:
        return {}
    grid = grid_dims(stress)
    shape = [stress.sizes[d] for d in grid]
    coords = {d: ds[d] for d in grid if d in ds.coords}
    names = ("janssen_sigma_inf", "janssen_sigma_inf_err", "janssen_length",
             "janssen_length_err", "janssen_K_length", "janssen_K_saturation",
             "settled_bulk_density", "janssen_K_linear", "janssen_K_linear_err")
    vals = {k: np.full(shape, np.nan) for k in names}
    notes = np.full(shape, "", dtype=object)
    h = ds[profile_dim(ds)].values.astype(float)
    mu_wall = wall_friction(ds, "mu_s")
    gravity = GRAVITY_DEFAULT
    bed = _bed_inputs(ds, stress)
    bed_vals = {k: np.full(shape, "" if k == "vertical_note" else np.nan,
                           dtype=object if k == "vertical_note" else float)
                for k in BedStress._fields if k != "n"}
    for sel in _cases(stress, grid):
        idx = tuple(sel[d] for d in grid)
        top = _scalar(ds, ds["settled_top"], sel)
        z_o = _scalar(ds, geo["z_o"], sel)
        contacts = ds["settled_wall_contacts"].isel(
            {k: v for k, v in sel.items() if k in ds["settled_wall_contacts"].dims}).values
        s = stress.isel(sel).values
        depth = top - (z_o + h)
        use = (depth > 0) & np.isfinite(s) & janssen_bins(
            z_o + h, contacts, _scalar(ds, geo["z_c"], sel), _scalar(ds, geo["R"], sel))
        err = s / np.sqrt(np.maximum(contacts, 1))
        fit = janssen_fit(depth[use], s[use], err[use])
        notes[idx] = fit.note
        rs = _scalar(ds, geo["Rs"], sel)
        rho_b = _bulk_density(ds, geo, sel, top)
        vals["janssen_sigma_inf"][idx], vals["janssen_sigma_inf_err"][idx] = \
            fit.sigma_inf, fit.sigma_inf_err
        vals["janssen_length"][idx], vals["janssen_length_err"][idx] = fit.lambda_, fit.lambda_err
        vals["settled_bulk_density"][idx] = rho_b
        k_lin, k_err = linear_K(depth[use], s[use], rho_b, gravity)
        vals["janssen_K_linear"][idx], vals["janssen_K_linear_err"][idx] = k_lin, k_err
        if bed is not None:
            one = bed_stress_measures(
                depth, use, *(bed[k].isel(_sub(bed[k], sel)).values for k in BED_INPUTS),
                2.0 * rs, _scalar(ds, mu_wall, sel))
            for k, v in one._asdict().items():
                if k != "n":
                    bed_vals[k][idx] = v
        if np.isfinite(fit.lambda_):
            vals["janssen_K_length"][idx] = janssen_K_from_length(
                fit.lambda_, 2.0 * rs, _scalar(ds, mu_wall, sel))
            vals["janssen_K_saturation"][idx] = janssen_K_from_saturation(
                fit.sigma_inf, fit.lambda_, rho_b, gravity)
    units = {"janssen_sigma_inf": ("Pa", "saturation wall stress of Janssen's fit"),
             "janssen_sigma_inf_err": ("Pa", "standard error of janssen_sigma_inf"),
             "janssen_length": ("m", "Janssen length lambda of the fit"),
             "janssen_length_err": ("m", "standard error of janssen_length"),
             "janssen_K_length": ("1", "Janssen's K from the length, D_s / (4 mu_w lambda)"),
             "janssen_K_saturation": ("1", "Janssen's K from the saturation stress, "
                                           "sigma_inf / (rho_b g lambda)"),
             "settled_bulk_density": ("kg m-3", "bulk density of the settled bed"),
             "janssen_K_linear": ("1", "K of sigma_w = K rho_b g d fitted through the origin "
                                       "(no wall friction carrying weight)"),
             "janssen_K_linear_err": ("1", "standard error of janssen_K_linear")}
    out = {k: xr.DataArray(v, dims=grid, coords=coords,
                           attrs={"units": units[k][0], "long_name": units[k][1]})
           for k, v in vals.items()}
    out["janssen_note"] = xr.DataArray(notes.astype(str), dims=grid, coords=coords,
                                       attrs={"long_name": "why Janssen's fit failed ('' "
                                                           "where it fitted)"})
    out["wall_stress_settled"] = stress
    if bed is not None:
        for k, v in bed_vals.items():
            unit, long_name = _BED_STRESS_ATTRS[k]
            out[f"janssen_{k}"] = xr.DataArray(
                v.astype(str) if k == "vertical_note" else v, dims=grid, coords=coords,
                attrs={"long_name": long_name, **({"units": unit} if unit else {})})
        out["vertical_stress_settled"] = bed["sigma_zz"].assign_attrs(
            units="Pa", long_name="mean vertical contact stress sigma_zz of the settled bed")
        out["radial_stress_settled"] = bed["sigma_rr"].assign_attrs(
            units="Pa", long_name="mean radial contact stress sigma_rr of the settled bed")
        with np.errstate(divide="ignore", invalid="ignore"):
            mob = xr.where(bed["wall_fn"] > 0, bed["wall_ft_z"] / bed["wall_fn"], np.nan)
        out["wall_friction_mobilised"] = mob.assign_attrs(
            units="1", long_name="vertical friction of the cylinder's contacts per unit normal "
                                 "force, F_t,z / f_n, per height bin of the settled bed")
    out.update(apparent_mass(ds))
    return out


def wall_friction(ds: xr.Dataset, name: str = "mu_s") -> xr.DataArray:
    """The walls' friction coefficient ``name`` ("mu_s" or "mu_d") per grid point: the
    ``[wall]`` value, else the ``[contact]`` one (the walls take it when unset)."""
    try:
        mu = parameter(ds, f"wall.{name}")
    except (TypeError, ValueError):             # unset: the [contact] value
        mu = xr.DataArray(np.nan)
    return xr.where(mu.notnull(), mu, parameter(ds, f"contact.{name}", SCHEMA))


#: the profiles :func:`workflow.analysis.bed_stress.bed_stress_measures` takes, in its order
BED_INPUTS = ("sigma_zz", "sigma_rr", "sigma_w", "stress_contacts", "wall_fn", "wall_ft_z",
              "wall_ft")


def _sub(da: xr.DataArray, sel: dict) -> dict:
    return {k: v for k, v in sel.items() if k in da.dims}


def _bed_inputs(ds: xr.Dataset, wall_stress: xr.DataArray) -> dict | None:
    """The settled bed's profiles along the height that the contact stress's Janssen factors
    need (:data:`BED_INPUTS`), or None for task files older than ``settled_stress``."""
    if "settled_stress" not in ds or "settled_wall_ft_z" not in ds:
        return None
    st = ds["settled_stress"]
    return {"sigma_zz": st.sel(stress_component="zz", drop=True),
            "sigma_rr": st.sel(stress_component="rr", drop=True),
            "sigma_w": wall_stress, "stress_contacts": ds["settled_stress_contacts"],
            "wall_fn": ds["settled_wall_fn"], "wall_ft_z": ds["settled_wall_ft_z"],
            "wall_ft": ds["settled_wall_ft"]}


def apparent_mass(ds: xr.Dataset) -> dict[str, xr.DataArray]:
    """Janssen's apparent mass of the settled bed: its vertical load on the floor at the
    opening over g, ``apparent_mass = settled_bottom_load / g`` (kg), and its fraction of the
    filled mass, ``apparent_mass_fraction = apparent_mass / sum m_i`` (1; the grains' own
    radii where the dataset has them, else N times the mean grain's mass): 1 when the
    walls carry none of the weight, below 1 as the wall friction carries it (Janssen's
    saturation). Empty without ``settled_bottom_load`` (a task file older than it)."""
    if "settled_bottom_load" not in ds:
        return {}
    load = ds["settled_bottom_load"]
    mass = load / GRAVITY_DEFAULT
    filled = filled_mass(ds)
    return {
        "apparent_mass": mass.assign_attrs(
            units="kg", long_name="apparent mass of the settled bed: its vertical load on "
                                  "the floor (bottom and closed orifice) over g"),
        "apparent_mass_fraction": (mass / filled).assign_attrs(
            units="1", long_name="apparent mass over the filled mass (1: the walls carry "
                                 "none of the weight)"),
    }


def filled_mass(ds: xr.Dataset) -> xr.DataArray:
    """The mass of the grains of each case (kg, dims (grid...)): from the task's own radii
    where the dataset has them (``grain_radius``), else the grain count times the mean
    grain's mass of the radius distribution."""
    density = parameter(ds, "grains.density", SCHEMA)
    if "grain_radius" in ds:
        return 4.0 / 3.0 * math.pi * (ds["grain_radius"].astype(float) ** 3).sum("grain") * density
    return parameter(ds, "grains.count") * grain_volume(ds) * density

