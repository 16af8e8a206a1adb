"""The profile coordinate of a dataset: rho for the paper's cone, the height for a silo.

A cone's task files and cube have their profiles along ``rho`` (m, the distance from the
cone's vertex) and the paper's grid in columns ``phi_frac`` (fractions of the wall's polar
angle); a silo's (``hopper.shape = "silo"``) along ``height`` (m, above the orifice plane) with
columns ``r_frac`` (fractions of the side wall's radius at that height). The coordinate is data:
every analysis function asks :func:`profile_dim` (and :func:`column_dim`) which one a dataset
has and works along it, and the derived variables that carry it are named after it
(``fit_rho_min`` for a cone, ``fit_height_min`` for a silo: :func:`coordinate_name`). Only the
geometry (the orifice's position on the coordinate, the volumes of the density regions) and
the words of tables and figures ask :func:`is_silo`.

One rule says which shape a dataset is (:func:`shape`): its attribute ``hopper.shape`` (every
task file and cube carries it), or, for a dataset without it (an analysis result, a
DataArray), whether it has a ``height`` dimension.
"""
from __future__ import annotations

import xarray as xr

from ..study.shapes import COLUMN_DIMS, CONE, PROFILE_DIMS, SHAPE_KEY, SILO, SILO_DIMS

__all__ = ["CONE", "SILO", "SHAPE_KEY", "PROFILE_DIMS", "COLUMN_DIMS", "SILO_DIMS", "shape",
           "is_silo", "profile_dim", "column_dim", "coordinate_name"]


def shape(ds: xr.Dataset | xr.DataArray) -> str:
    """The hopper shape of ``ds``, :data:`CONE` or :data:`SILO`: its attribute ``hopper.shape``
    where it has one, else ``"silo"`` when it has a ``height`` dimension."""
    attr = ds.attrs.get(SHAPE_KEY)
    if attr is not None:
        return str(attr)
    return SILO if PROFILE_DIMS[SILO] in ds.dims else CONE


def is_silo(ds: xr.Dataset | xr.DataArray) -> bool:
    """Whether ``ds`` is a silo's (:func:`shape`)."""
    return shape(ds) == SILO


def profile_dim(ds: xr.Dataset | xr.DataArray) -> str:
    """The profile coordinate of ``ds``: ``"height"`` for a silo's, else ``"rho"``."""
    return PROFILE_DIMS[SILO if is_silo(ds) else CONE]


def column_dim(ds: xr.Dataset | xr.DataArray) -> str:
    """The grid's column dimension of ``ds``: ``"r_frac"`` for a silo's, else
    ``"phi_frac"``."""
    return COLUMN_DIMS[SILO if is_silo(ds) else CONE]


def coordinate_name(template: str, dim: str) -> str:
    """The name of a derived variable that carries the profile coordinate ``dim``:
    ``coordinate_name("fit_{}_min", "height")`` is ``"fit_height_min"``."""
    return template.format(dim)
