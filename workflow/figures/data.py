"""What the paper's figures draw: the cube reduced to (D, alpha) (replicas pooled, other grid
dimensions fixed), the derived variables of one profile definition, the (r, z) cell edges, and
the grid points each figure picks."""
from __future__ import annotations

import numpy as np
import xarray as xr

from .. import analysis
from ..analysis.params import _edges

PAPER_FIELD_D = (8.0, 16.0, 24.0)
PAPER_ALPHA = 60.0
PAPER_D = 8.0
FIGURE_VARIABLES = ("v_center", "v_wall", "v_center_err", "v_wall_err", "I_LMF", "I_LMF_err",
                    "speed_field", "I_MF", "I_MF_err", "flow_rate", "flow_rate_err",
                    "fit_rho_min", "fit_rho_max", "flow_stopped_at", "dense_rho_max",
                    "window_note")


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


def profile_cases(ds: xr.Dataset, dim: str, fixed: dict) -> tuple[list[float], dict]:
    """The cases figures 3 and 4 draw along ``dim`` at ``fixed`` (e.g. ``{"alpha": 60.0}``):
    every value with a centre profile, less those without a default window.

    Returns
    -------
    drawn : list of float
        The values of ``dim`` to draw.
    left_out : dict of float to str
        The values left out, each with its ``window_note`` (e.g. ``"dilute: no dense
        window (...)"``).
    """
    values = [float(v) for v in _with_data(ds, "v_center", dim, fixed)]
    if "window_note" not in ds:
        return values, {}
    notes = {v: str(ds["window_note"].sel({dim: v, **fixed}).values) for v in values}
    left_out = {v: note for v, note in notes.items() if note}
    return [v for v in values if v not in left_out], left_out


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
