"""The grid and the bins of a dataset: its dimension names, the task parameters it carries
(coordinates or attributes), the distance to the orifice, bin widths and edges, and the 3 x 3
neighbourhood sums of the (r, z) and (rho, phi) grids."""
from __future__ import annotations

import difflib

import numpy as np
import xarray as xr

from .coordinate import COLUMN_DIMS, PROFILE_DIMS, is_silo, profile_dim

BLOCK = "block"
COMPONENT = "component"
BANDS = ("center", "wall")
PROFILE = "profile"
#: profile definitions, the paper's first (the default in tables and figures)
PROFILES = ("grid", "band")
#: dimensions that are bins, frames or series, not grid parameters
INTERNAL_DIMS = frozenset({"block", "r", "z", "component", "stress_component", "time", "nv",
                           "grain", "xyz", "profile", *PROFILE_DIMS.values(),
                           *COLUMN_DIMS.values()})


def grid_dims(ds: xr.Dataset | xr.DataArray) -> list[str]:
    """Names of the grid (parameter) dimensions of `ds`, in order: every dimension that is
    not a bin, frame, block or time dimension (``D``, ``alpha``, ``replica``, ...)."""
    return [d for d in ds.dims if d not in INTERNAL_DIMS]


class UnknownParameter(KeyError):
    """A parameter name that is no field of the study schema (a misspelled key)."""

    def __str__(self) -> str:           # the message, not KeyError's repr of it
        return str(self.args[0]) if self.args else ""


def _field(key: str):
    """The schema's field ``key`` (:class:`workflow.study.schema.Field`), else
    :class:`UnknownParameter` with the nearest name.

    The schema is imported here, on the first call, not with :mod:`workflow.analysis`: it
    imports the engine's constants (``import workflow`` loads no engine)."""
    from ..study.schema import FIELD_BY_NAME
    if key in FIELD_BY_NAME:
        return FIELD_BY_NAME[key]
    close = difflib.get_close_matches(key, FIELD_BY_NAME, n=1)
    hint = f"; did you mean {close[0]!r}?" if close else ""
    raise UnknownParameter(f"unknown task parameter {key!r}: expected the dotted name of a "
                           f"field of the study schema (workflow/study/schema.py){hint}")


def schema_default(key: str) -> float:
    """The default of the numeric task parameter ``key`` in the study schema (its unit there:
    m for ``grains.radius``, R for lengths in radii, ...); NaN for a default that is derived
    (an inherited ``[wall]`` field, ``seed``).

    Raises
    ------
    UnknownParameter
        when `key` is no field of the schema; TypeError when the field is text."""
    f = _field(key)
    if f.type is str:
        raise TypeError(f"task parameter {key!r} is text ({f.default!r} by default), "
                        "not a number")
    return np.nan if f.default is None else float(f.default)


#: ``parameter(ds, key, SCHEMA)``: fall back to the schema's default
SCHEMA = "schema"


def parameter(ds: xr.Dataset, key: str, default: float | str = np.nan,
              coord: str | None = None) -> xr.DataArray:
    """A task parameter as a DataArray that broadcasts against the grid.

    Looks for a coordinate named `coord` or `key` (a swept parameter), then for a global
    attribute `key` or `coord` (a fixed parameter), then falls back to `default`: NaN (the
    parameter is unknown: a case's D or alpha is never guessed), a number, or :data:`SCHEMA`,
    the schema's default (:func:`schema_default`; for an inherited ``[wall]`` field such as
    ``wall.mu_s``, whose default is "the ``[contact]`` value", the dataset's ``contact.``
    value). A task's dataset leaves out only the parameters added later while they hold
    their defaults, so the schema's default is the right fallback for those.

    Parameters
    ----------
    ds : xarray.Dataset
    key : str
        Dotted parameter name, a field of the study schema
        (:data:`workflow.study.schema.FIELD_BY_NAME`), e.g. ``"grains.radius"`` or
        ``"hopper.D"``.
    default : float or "schema", optional
        Value when the parameter is nowhere to be found (NaN when not given); ``"schema"``
        (:data:`SCHEMA`): the schema's default.
    coord : str, optional
        Short coordinate name, e.g. ``"D"`` for ``"hopper.D"``.

    Returns
    -------
    xarray.DataArray
        Scalar, or 1-D along the swept dimension, dtype float.

    Raises
    ------
    UnknownParameter
        (a KeyError) when `key` is no field of the study schema, with the nearest one.
    """
    f = _field(key)
    for name in (coord, key):
        if name and name in ds.coords:
            return ds.coords[name].astype(float)
    for name in (key, coord):
        if name and name in ds.attrs:
            return xr.DataArray(float(np.asarray(ds.attrs[name]).ravel()[0]))
    if not (isinstance(default, str) and default == SCHEMA):
        return xr.DataArray(float(default))
    from ..study.schema import WALL_INHERITED
    if key in WALL_INHERITED:                # its default is the [contact] value
        return parameter(ds, "contact." + f.key, SCHEMA)
    return xr.DataArray(schema_default(key))


def orifice_distance(ds: xr.Dataset) -> xr.DataArray:
    """Distance rho_o from the cone vertex to the orifice rim, ``(D R / 2) / cos(alpha)`` (m):
    where the profile coordinate (:func:`~.coordinate.profile_dim`) starts; 0 for a silo,
    whose height is measured from the orifice plane.

    D comes from the coordinate ``D`` (units of R) or the attribute ``hopper.D``; alpha
    (degrees) from ``alpha`` / ``hopper.alpha``; R from ``grains.radius`` (the schema's
    default where the dataset does not carry it, as for every parameter).
    NaN where D or alpha is unknown.
    """
    radius = parameter(ds, "grains.radius", SCHEMA)
    diameter = parameter(ds, "hopper.D", coord="D")
    alpha = parameter(ds, "hopper.alpha", coord="alpha")
    if is_silo(ds):
        return 0.0 * diameter * alpha    # a silo's profiles start at the orifice plane
    return diameter * radius / 2.0 / np.cos(np.deg2rad(alpha))


def silo_geometry(ds: xr.Dataset) -> dict[str, xr.DataArray]:
    """The silo's sizes (m) as DataArrays over the grid: ``R`` (mean grain radius),
    ``D`` (orifice), ``Rs`` (cylinder radius), ``z_o`` (orifice plane above the bottom cone's
    vertex), ``z_c`` (the bottom's edge), ``tan_alpha``."""
    radius = parameter(ds, "grains.radius", SCHEMA)
    d = parameter(ds, "hopper.D", coord="D") * radius
    rs = 0.5 * parameter(ds, "hopper.silo_diameter") * radius
    tan_a = np.tan(np.deg2rad(parameter(ds, "hopper.alpha", coord="alpha")))
    return {"R": radius, "D": d, "Rs": rs, "z_o": 0.5 * d * tan_a, "z_c": rs * tan_a,
            "tan_alpha": tan_a}


def bin_width(ds: xr.Dataset, dim: str | None = None) -> float:
    """Width of the bins along `dim` (m; default the profile coordinate,
    :func:`~.coordinate.profile_dim`): from ``<dim>_bnds`` when present, else the median
    spacing of the centres."""
    dim = dim or profile_dim(ds)
    bounds = f"{dim}_bnds"
    if bounds in ds.variables:
        edges = np.asarray(ds[bounds].values, dtype=float)
        widths = np.abs(edges[..., 1] - edges[..., 0])
    else:
        widths = np.diff(np.asarray(ds[dim].values, dtype=float))
    widths = widths[np.isfinite(widths)]
    return float(np.median(widths)) if widths.size else np.nan


def edges_of(ds: xr.Dataset, dim: str) -> np.ndarray:
    """Bin edges along `dim` (m), from ``<dim>_bnds`` or from the midpoints of the centres."""
    bounds = f"{dim}_bnds"
    if bounds in ds.variables:
        b = np.asarray(ds[bounds].values, dtype=float)
        return np.append(b[:, 0], b[-1, 1])
    c = np.asarray(ds[dim].values, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[2 * c[0] - mid[0]], mid, [2 * c[-1] - mid[-1]]])


def _box3(a: np.ndarray) -> np.ndarray:
    """Sum over each cell and its 8 neighbours on the last two axes (zero outside)."""
    p = np.pad(a, [(0, 0)] * (a.ndim - 2) + [(1, 1), (1, 1)])
    nr, nz = a.shape[-2:]
    return sum(p[..., i:i + nr, j:j + nz] for i in range(3) for j in range(3))


def neighbour_sum(da: xr.DataArray, dims: tuple[str, str] = ("r", "z")) -> xr.DataArray:
    """3x3 neighbourhood sum on `dims` (cells beyond the grid count as empty)."""
    return xr.apply_ufunc(_box3, da, input_core_dims=[list(dims)],
                          output_core_dims=[list(dims)])
