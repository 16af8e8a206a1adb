"""What the paper's figures draw: the cube reduced to (D, alpha) (replicas pooled, other grid
dimensions fixed), the derived variables of one profile definition, the (r, z) cell edges, and
the grid points each figure picks."""
from __future__ import annotations

import numpy as np
import xarray as xr

from .. import analysis
from ..analysis.coordinate import SHAPE_KEY, SILO, coordinate_name, is_silo, profile_dim
from ..analysis.params import edges_of

PAPER_FIELD_D = (8.0, 16.0, 24.0)
PAPER_ALPHA = 60.0
PAPER_D = 8.0
#: what the figures draw; ``{}``: the profile coordinate (:func:`figure_variables`)
FIGURE_VARIABLES = ("v_center", "v_wall", "v_center_err", "v_wall_err", "I_LMF", "I_LMF_err",
                    "speed_field", "I_MF", "I_MF_err", "flow_rate", "flow_rate_err",
                    "fit_{}_min", "fit_{}_max", "flow_stopped_at", "dense_{}_max",
                    "window_note")
#: what a silo's figures draw besides (the silo's own variables, analysis.silo)
SILO_FIGURE_VARIABLES = ("n_field", "stagnant_fraction", "stagnant_angle", "stagnant_angle_err",
                         "transition_height", "janssen_sigma_inf", "janssen_sigma_inf_err",
                         "janssen_length", "janssen_length_err", "settled_bulk_density",
                         "janssen_note", "wall_stress_settled", "settled_top",
                         "janssen_K_linear", "janssen_K_linear_err",
                         "settled_wall_contacts")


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


def figure_variables(ds: xr.Dataset) -> tuple[str, ...]:
    """The variables the figures of ``ds`` draw: :data:`FIGURE_VARIABLES` named along its
    profile coordinate (``fit_rho_min``, a silo's ``fit_height_min``, ...) and a silo's
    :data:`SILO_FIGURE_VARIABLES`."""
    dim = profile_dim(ds)
    return tuple(coordinate_name(name, dim) for name in FIGURE_VARIABLES) + (
        SILO_FIGURE_VARIABLES if is_silo(ds) else ())


def _ensure_grid(ds: xr.Dataset, source: xr.Dataset) -> xr.Dataset:
    """Give every figure variable (:func:`figure_variables` of ``source``) the dims D and
    alpha (length 1 when not swept)."""
    out = {}
    for name in figure_variables(source):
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
    profiles of definition `profile` ("grid", the paper's, or "band") where the cube has both.

    A silo's cube comes back along its ``height`` (:func:`analysis.profile_dim`), with its
    window ``fit_height_min``, ... and its own variables (:data:`SILO_FIGURE_VARIABLES`), and
    the attribute ``hopper.shape = "silo"`` (:func:`is_silo`), which the figures ask for
    their labels and walls."""
    silo = is_silo(cube)
    reduced, notes = _reduce_extra(cube)
    if analysis.has_raw(reduced, "center"):
        derived = analysis.derive(reduced)
    else:
        derived = reduced
    if analysis.PROFILE in derived.dims:
        if profile not in derived[analysis.PROFILE].values:
            raise ValueError(f"profile = {profile!r}: expected one of "
                             f"{derived[analysis.PROFILE].values.tolist()}")
        derived = derived.sel({analysis.PROFILE: profile})
        grid = "the (h, r/R_s) grid" if silo else "the paper's (ρ, φ) grid"
        notes.append("profiles: " + (grid if profile == "grid" else "fixed-width bands"))
    edges = {d: edges_of(reduced, d) for d in ("r", "z") if d in reduced.dims}
    ds = _ensure_grid(derived, reduced)
    ds.attrs.update(reduced.attrs)
    if silo:
        ds.attrs[SHAPE_KEY] = SILO
    return ds, edges, notes


def with_data(ds: xr.Dataset, var: str, dim: str, fixed: dict) -> np.ndarray:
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
    values = [float(v) for v in with_data(ds, "v_center", dim, fixed)]
    if "window_note" not in ds:
        return values, {}
    notes = {v: str(ds["window_note"].sel({dim: v, **fixed}).values) for v in values}
    left_out = {v: note for v, note in notes.items() if note}
    return [v for v in values if v not in left_out], left_out


def nearest_value(values: np.ndarray, wanted: float | None, default: float) -> float | None:
    """The value of `values` closest to `wanted` (or `default`); None when empty."""
    if len(values) == 0:
        return None
    target = default if wanted is None else wanted
    return float(values[np.argmin(np.abs(np.asarray(values, float) - target))])


def field_diameters(values: np.ndarray, wanted) -> list[float]:
    """The D values for figure 2: the wanted ones present, else up to 3 spread over the grid."""
    values = np.sort(np.asarray(values, float))
    if values.size == 0:
        return []
    wanted = PAPER_FIELD_D if wanted is None else np.atleast_1d(wanted)
    present = [float(v) for v in values if np.any(np.isclose(v, wanted))]
    if present:
        return present
    return _spread(values, 3)


def _spread(values: np.ndarray, n: int) -> list[float]:
    """Up to ``n`` of the sorted ``values``, spread from the first to the last."""
    values = np.sort(np.asarray(values, float))
    if values.size == 0:
        return []
    idx = np.unique(np.linspace(0, values.size - 1, min(n, values.size)).round().astype(int))
    return [float(values[i]) for i in idx]


#: the most panels a silo's figure 2 draws
SILO_FIELD_PANELS = 5


def silo_field_cases(ds: xr.Dataset, wanted_D=None, wanted_alpha=None
                     ) -> list[tuple[float, float]]:
    """The (D, alpha) panels of a silo's figure 2: across alpha at one D (the wanted one, else
    the nearest to 8 R) when the grid sweeps alpha and no alpha is asked for; else across D
    (the wanted ones present, else up to :data:`SILO_FIELD_PANELS` spread over the grid) at
    one alpha (the wanted one, else the nearest to 0, the flat bottom)."""
    alphas = with_data(ds, "speed_field", "alpha", {})
    if len(alphas) > 1 and wanted_alpha is None:
        want = None if wanted_D is None else float(np.atleast_1d(wanted_D)[0])
        d = nearest_value(with_data(ds, "speed_field", "D", {}), want, PAPER_D)
        have = with_data(ds, "speed_field", "alpha", {"D": d})
        return [(d, a) for a in _spread(have, SILO_FIELD_PANELS)]
    a = nearest_value(alphas, wanted_alpha, 0.0)
    if a is None:
        return []
    have = with_data(ds, "speed_field", "D", {"alpha": a})
    diameters = (_spread(have, SILO_FIELD_PANELS) if wanted_D is None
                 else field_diameters(have, wanted_D))
    return [(d, a) for d in diameters]


def janssen_data(cube: xr.Dataset) -> tuple[xr.Dataset, list[str]]:
    """The derived cube of a silo study with every grid dimension kept (the Janssen figures
    show every case, :func:`workflow.figures.silo.grid_cases`), replicas averaged; and the
    title notes."""
    ds = cube if "wall_stress_settled" in cube else analysis.derive(cube)
    notes = []
    if "replica" in ds.dims:
        notes.append(f"{ds.sizes['replica']} replicas averaged")
        ds = ds.mean("replica", keep_attrs=True)
    return ds, notes

