"""A draining silo (``[protocol] reinsertion = "off"``): the flow rate against the fill height,
and the height below which it departs from Beverloo's height-free rate (docs/silos.md,
"Where the flow feels the fill height").

Beverloo's law has no fill height in it: the rate is set at the orifice, and the bed above
it only has to be deep enough for the pressure there to have saturated (Janssen). As the bed
drains, W stays at its plateau W_inf until the fill height falls to about the silo's
diameter, then drops. Here W is the least-squares slope of the discharged mass over
consecutive windows of the discharge, and the fill height is the mass still inside over the
settled bed's bulk density and the cylinder's cross-section, h_fill = M_in / (rho_b pi R_s^2):
the height of a flat bed of that mass (a funnel-flow silo keeps its stagnant shoulders, so
h_fill does not fall to zero when the flow stops). :func:`drain_curve` and
:func:`departure_height` are pure numpy; :func:`drain_cases` applies them to each case of a
silo cube whose runs drained.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import xarray as xr

from .params import SCHEMA, grid_dims, parameter, silo_geometry
from .silo import filled_mass

#: s: the window of each flow-rate point (about 40 samples at the default 0.005 s)
DRAIN_WINDOW = 0.2
#: the plateau is the mean W over the windows filled deeper than this many silo diameters
PLATEAU_DIAMETERS = 1.5
#: a window departs from the plateau when its W is this many standard errors below it
DEPARTURE_SIGMAS = 3.0


class DrainCurve(NamedTuple):
    """The flow rate along a drain (:func:`drain_curve`): per window, ``t`` (s, its middle),
    ``W`` (kg s-1), ``W_err`` (kg s-1, from the slope's residuals) and ``h_fill`` (m, at its
    middle); arrays (n,)."""
    t: np.ndarray
    W: np.ndarray
    W_err: np.ndarray
    h_fill: np.ndarray


class Departure(NamedTuple):
    """Where the drain's W leaves its plateau (:func:`departure_height`): ``plateau`` and
    ``plateau_err`` (kg s-1, the mean and standard error of the plateau windows), ``height``
    (m, the fill height where W first falls more than :data:`DEPARTURE_SIGMAS` errors below
    the plateau and stays below; NaN if it never does), ``n_plateau`` windows; ``note``:
    ``"ok"`` or why the values are NaN."""
    plateau: float
    plateau_err: float
    height: float
    n_plateau: int
    note: str


def drain_curve(t, discharged_mass, total_mass: float, bulk_density: float,
                silo_radius: float, window: float = DRAIN_WINDOW,
                t_start: float = 0.0) -> DrainCurve:
    """The flow rate in consecutive windows of a draining discharge, with the fill height.

    Parameters
    ----------
    t : ndarray, shape (m,)
        Times since the orifice opened (s), increasing; NaN entries (padding) are dropped.
    discharged_mass : ndarray, shape (m,)
        Cumulative discharged mass (kg).
    total_mass : float
        The bed's mass at the opening (kg), > 0.
    bulk_density : float
        The settled bed's bulk density (kg m-3), > 0.
    silo_radius : float
        R_s (m), > 0.
    window : float
        Window length (s), > 0; the last, shorter remainder is dropped.
    t_start : float
        The windows start here (s after the opening): the flow's start-up is left out.
    """
    t = np.asarray(t, dtype=float)
    m = np.asarray(discharged_mass, dtype=float)
    if t.shape != m.shape or t.ndim != 1:
        raise ValueError(f"t, discharged_mass: expected two 1-D arrays of one shape, got "
                         f"{t.shape} and {m.shape}")
    for name, v in (("total_mass", total_mass), ("bulk_density", bulk_density),
                    ("silo_radius", silo_radius), ("window", window)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name}: expected a finite value > 0, got {v!r}")
    ok = np.isfinite(t) & np.isfinite(m)
    t, m = t[ok], m[ok]
    keep = t >= t_start
    t, m = t[keep], m[keep]
    area = math.pi * silo_radius ** 2
    out = [[], [], [], []]
    if t.size < 3:
        return DrainCurve(*(np.array(a) for a in out))
    edges = np.arange(t[0], t[-1] + 1e-12, window)
    for lo, hi in zip(edges[:-1], edges[1:]):
        sel = (t >= lo) & (t < hi)
        if sel.sum() < 3:
            continue
        tt, mm = t[sel], m[sel]
        slope, icpt = np.polyfit(tt, mm, 1)
        resid = mm - (slope * tt + icpt)
        tc = tt - tt.mean()
        err = math.sqrt(np.sum(resid ** 2) / (tt.size - 2) / np.sum(tc * tc))
        mid = 0.5 * (lo + hi)
        inside = total_mass - float(np.interp(mid, tt, mm))
        out[0].append(mid)
        out[1].append(float(slope))
        out[2].append(err)
        out[3].append(inside / (bulk_density * area))
    return DrainCurve(*(np.array(a) for a in out))


def departure_height(curve: DrainCurve, silo_diameter: float,
                     plateau_diameters: float = PLATEAU_DIAMETERS,
                     sigmas: float = DEPARTURE_SIGMAS) -> Departure:
    """The plateau of W over the windows filled deeper than ``plateau_diameters`` silo
    diameters, and the fill height where W leaves it.

    The plateau's error is the standard error of its windows' scatter (the windows' own
    errors, from their residuals, ignore the discharge's correlations). Going down the
    drain, the departure is the first window whose W is more than ``sigmas`` combined errors
    (the plateau's and its own, in quadrature) below the plateau, with every later window
    below too; its fill height is reported.
    """
    h, W, err = curve.h_fill, curve.W, curve.W_err
    deep = h >= plateau_diameters * silo_diameter
    n = int(deep.sum())
    if n < 2:
        return Departure(np.nan, np.nan, np.nan, n,
                         f"needs >= 2 windows filled deeper than {plateau_diameters:g} silo "
                         f"diameters, has {n}")
    plateau = float(np.mean(W[deep]))
    p_err = float(np.std(W[deep], ddof=1) / math.sqrt(n))
    below = W < plateau - sigmas * np.hypot(p_err, err)
    order = np.argsort(-h)                       # down the drain
    b = below[order]
    stays = np.flip(np.logical_and.accumulate(np.flip(b)))
    first = np.flatnonzero(stays)
    height = float(h[order][first[0]]) if first.size else np.nan
    return Departure(plateau, p_err, height, n, "ok" if first.size else "never departs")


def drains(ds: xr.Dataset) -> bool:
    """Whether the runs of ``ds`` drained: ``protocol.reinsertion = "off"`` (a silo or a
    cone; the attribute or a grid coordinate) and a discharge series."""
    if "discharged_mass" not in ds:
        return False
    key = "protocol.reinsertion"
    rule = ds.coords[key].values if key in ds.coords else ds.attrs.get(key, "uniform")
    return bool(np.any(np.asarray(rule) == "off"))


def drain_cases(ds: xr.Dataset, window: float = DRAIN_WINDOW) -> list[dict]:
    """Every drained case of a silo's derived cube (``settled_bulk_density`` present, see
    :func:`workflow.analysis.derive`): dicts with ``sel`` (the grid point), ``curve``
    (:class:`DrainCurve`), ``departure`` (:class:`Departure`), ``silo_diameter`` (m),
    ``total_mass`` (kg) and ``bulk_density`` (kg m-3). The windows start at the study's
    ``protocol.average_start`` (the start-up left out). Empty unless :func:`drains`."""
    if not drains(ds) or "settled_bulk_density" not in ds:
        return []
    series = ds["discharged_mass"]
    dims = grid_dims(series)
    total = filled_mass(ds)
    rs = silo_geometry(ds)["Rs"]
    start = parameter(ds, "protocol.average_start", SCHEMA)
    out = []
    for idx in np.ndindex(*[ds.sizes[d] for d in dims]):
        sel = dict(zip(dims, idx))
        r_s, mass, rho_b = (_at(da, sel) for da in (rs, total, ds["settled_bulk_density"]))
        if not (np.isfinite(rho_b) and rho_b > 0):
            continue
        curve = drain_curve(ds["time"].values, series.isel(sel).values, mass, rho_b, r_s,
                            window, _at(start, sel))
        out.append({"sel": {d: ds[d].values[i].item() for d, i in sel.items()},
                    "curve": curve, "departure": departure_height(curve, 2.0 * r_s),
                    "silo_diameter": 2.0 * r_s, "total_mass": mass, "bulk_density": rho_b})
    return out


def _at(da: xr.DataArray, sel: dict) -> float:
    """``da`` (maybe 0-d, maybe without some of the dims of ``sel``) at the index ``sel``."""
    sub = {k: v for k, v in sel.items() if k in da.dims}
    return float(da.isel(sub)) if sub else float(da)

