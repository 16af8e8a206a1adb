"""The compact cube of a study: its derived variables without the raw sums, small enough to
commit and to send (``hopper analyze STUDY --compact PATH``).

A full cube (:func:`workflow.data.cube.build_cube`) carries the raw per-block sums and counts
of every bin (so that any window, subset or pooling recombines exactly) and each task's final
grain snapshot. The compact cube keeps what a reader explores:

- the profiles v_center, v_wall with their errors and counts, I_LMF and its error, along the
  profile coordinate (``rho``, a silo's ``height``);
- the default window and its notes, I_MF with its error and regime flag, the exponents, the
  ends of I_LMF in the window, the flow rate and the clogging time, the wall-contact
  measures, the solid fractions, a silo's own variables;
- the meridional speed map ``speed_field`` and its counts ``n_field``;
- the discharge series (``time``: discharged mass, grains inside, ...), so that the flow rate
  can be taken again over another interval;
- every coordinate with its bounds, the task parameters and the provenance (attributes),
  CF attributes kept;

and drops every variable over the ``block`` dimension (the raw sums) and over ``grain`` (the
snapshots). It is written with zlib compression (lossless: the numbers are the full cube's).

What works on it (:class:`workflow.data.accessor.HopperAccessor`, ``cube.hopper``): every
call that reads the stored profiles: ``profiles``, ``ilmf``, ``window``, ``imf`` and
``exponents`` (the default window, or a window of one's own, from the stored profiles and
their errors: a new window's I_MF error is then propagated from the per-bin errors instead
of the batch means of the per-block index), ``imf_scan``, ``flow_rate``, ``beverloo``,
``field``, ``derive``. What needs the full cube: ``pool`` (pooling replicas into blocks),
and anything that re-bins (:func:`workflow.analysis.profiles` with another band, the
per-block profiles, the grain snapshots of ``hopper export``).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import xarray as xr

from .. import analysis
from ..atomic import write_netcdf

__all__ = ["COMPACT_ATTR", "RAW_DIMS", "compact_cube", "compact_target_problem", "is_compact",
           "write_compact", "CompactCubeError"]

#: the global attribute that marks a compact cube (its value says what was left out)
COMPACT_ATTR = "hopperflow_compact"
#: a variable over one of these dimensions is raw data, left out of the compact cube
RAW_DIMS = ("block", "grain")
#: zlib level of the compact file (lossless)
COMPRESSION_LEVEL = 4


class CompactCubeError(KeyError):
    """A call that needs the raw per-block sums, made on a compact cube."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def is_compact(ds: xr.Dataset) -> bool:
    """Whether ``ds`` is a compact cube (:func:`compact_cube`)."""
    return COMPACT_ATTR in ds.attrs


def compact_cube(cube: xr.Dataset) -> xr.Dataset:
    """The compact cube (module docstring) of a full cube or a per-task dataset.

    Parameters
    ----------
    cube : xarray.Dataset
        A cube of :func:`~workflow.data.cube.build_cube` (derived or not: the derived
        variables are computed here from the raw sums when they are missing).

    Returns
    -------
    xarray.Dataset
        The derived variables, the discharge series, the coordinates and bounds; no variable
        over :data:`RAW_DIMS`; the attributes of ``cube`` plus :data:`COMPACT_ATTR`.
    """
    if is_compact(cube):
        return cube.copy()
    if not all(analysis.has_raw(cube, b) or f"v_{b}" in cube for b in analysis.BANDS):
        raise ValueError("the dataset has neither the raw sums nor the derived profiles of a "
                         "hopperflow cube")
    derived = cube if "v_center" in cube else analysis.derive(cube)
    raw = [name for name, v in derived.data_vars.items() if set(v.dims) & set(RAW_DIMS)]
    out = derived.drop_vars(raw)
    used = {d for v in out.data_vars.values() for d in v.dims}
    out = out.drop_vars([c for c, v in out.coords.items() if not set(v.dims) <= used])
    out.attrs = dict(cube.attrs)
    out.attrs[COMPACT_ATTR] = ("derived variables only: the raw per-block sums and the grain "
                               "snapshots were left out (" + ", ".join(sorted(raw)) + ")")
    return out


def _encoding(ds: xr.Dataset) -> dict:
    """zlib for every numeric variable; text and object variables as they are."""
    enc = {}
    for name, v in ds.variables.items():
        if np.issubdtype(v.dtype, np.number) and v.ndim > 0:
            enc[name] = {"zlib": True, "complevel": COMPRESSION_LEVEL}
    return enc


def compact_target_problem(path: str | os.PathLike) -> str | None:
    """Why the compact cube may not be written to ``path``, or None: the path must end in
    ``.nc``, and a file already there must be a compact cube (anything else, a user's file,
    is never replaced)."""
    path = Path(path)
    if path.suffix != ".nc":
        return "expected a NetCDF path ending in .nc"
    if not path.exists():
        return None
    try:
        with xr.open_dataset(path) as old:
            ours = is_compact(old)
    except (OSError, ValueError):
        ours = False
    return None if ours else ("exists and is not a compact cube of hopperflow; expected a new "
                              "path (it is never replaced)")


def write_compact(cube: xr.Dataset, path: str | os.PathLike) -> Path:
    """Write the compact cube of ``cube`` to ``path`` atomically (NetCDF-4, zlib); returns
    ``path``. An existing compact cube at ``path`` is replaced whole by the new one; any other
    file there is left as it is (ValueError, :func:`compact_target_problem`)."""
    path = Path(path)
    problem = compact_target_problem(path)
    if problem:
        raise ValueError(f"{path}: {problem}")
    out = compact_cube(cube)
    return write_netcdf(out, path, engine="netcdf4", encoding=_encoding(out))
