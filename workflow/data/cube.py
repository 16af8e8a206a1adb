"""Merge the per-task datasets of a study into one labelled cube, ``<output>/<study>/cube.nc``.

Each task file carries its swept parameters as length-1 dimension coordinates (``D``,
``alpha``, dotted names, ``replica``), so :func:`xarray.combine_by_coords` lays the tasks out
on the grid; the tied keys of ``[grid.zip]`` after the first are length-1 non-index
coordinates along the zip's dimension, so they come out as coordinates along it.  A partial
study merges what exists: missing tasks become NaN and the integer variable ``task_done``
(over the grid dimensions) says which points are real.  Then
:func:`workflow.analysis.derive` adds the user-facing variables, and the cube is written
atomically (:mod:`sim.atomic`: a temporary file in the same folder, fsync, ``os.replace``).
Opening it needs only xarray: ``xarray.open_dataset("outputs/paper/cube.nc")``.
"""
from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path

import numpy as np
import xarray as xr

from ..study.shapes import COLUMN_DIMS
from ..atomic import write_netcdf
from ..study.study import HopperError, Study, Task

__all__ = ["CubeError", "build_cube", "cube_is_stale", "cube_path", "load_task_dataset",
           "merge_tasks", "open_cube", "GRID_COORD_ATTRS"]

GRID_COORD_ATTRS = {
    "D": {"long_name": "orifice diameter in units of the mean grain radius R", "units": "1"},
    "alpha": {"long_name": "wall angle from the horizontal", "units": "degree"},
    "replica": {"long_name": "replica (independent seed) index", "units": "1"},
}


class CubeError(HopperError):
    """The cube cannot be built (no outputs yet, a task file that does not fit, ...)."""


def cube_path(study: Study, output: str | os.PathLike = "outputs") -> Path:
    return Path(output) / study.name / "cube.nc"


def _bounds_names(ds: xr.Dataset) -> list[str]:
    names = {v for v in ds.data_vars if str(v).endswith("_bnds")}
    names |= {ds[c].attrs["bounds"] for c in ds.variables if "bounds" in ds[c].attrs}
    return sorted(n for n in names if n in ds.data_vars)


#: the grid's column coordinates, fractions of the wall's polar angle (cone) or radius (silo):
#: their values come out of a division by that angle or radius, so tasks of another geometry
#: may carry them a last digit apart; rounded to this many decimals before merging
FRACTION_COORDS = tuple(COLUMN_DIMS.values())
FRACTION_DECIMALS = 12


def canonical_fractions(ds: xr.Dataset) -> xr.Dataset:
    """``ds`` with its grid-column fractions (:data:`FRACTION_COORDS`) and their bounds
    rounded to :data:`FRACTION_DECIMALS` decimals, so that the columns of tasks of other
    angles or radii line up (``0.049999999999999996`` and ``0.05`` are one column)."""
    for dim in FRACTION_COORDS:
        if dim not in ds.dims:
            continue
        ds = ds.assign_coords({dim: (dim, np.round(ds[dim].values, FRACTION_DECIMALS),
                                     ds[dim].attrs)})
        bounds = ds[dim].attrs.get("bounds", f"{dim}_bnds")
        if bounds in ds.variables:
            ds[bounds] = ds[bounds].copy(data=np.round(ds[bounds].values, FRACTION_DECIMALS))
    return ds


def _near_duplicates(cube: xr.Dataset) -> list[str]:
    """The float dimension coordinates of ``cube`` with two values closer than 1e-9 of their
    scale: bins that are one bin in the tasks but did not line up in the merge."""
    bad = []
    for dim in cube.dims:
        if dim not in cube.coords or cube[dim].dtype.kind != "f" or cube.sizes[dim] < 2:
            continue
        v = np.sort(cube[dim].values)
        v = v[np.isfinite(v)]
        scale = max(1.0, float(np.abs(v).max())) if v.size else 1.0
        if v.size > 1 and (np.diff(v) < 1e-9 * scale).any():
            bad.append(str(dim))
    return bad


def _same(a, b) -> bool:
    if isinstance(b, str) or isinstance(a, str):
        return str(a) == str(b)
    try:
        return bool(np.isclose(float(a), float(b), rtol=1e-9, atol=0.0))
    except (TypeError, ValueError):
        return a == b


def load_task_dataset(path: str | os.PathLike, task: Task, dims: list[str]) -> xr.Dataset:
    """Load one task file into memory with every grid dimension as a length-1 dimension on
    every (non-bounds) data variable, grid dimensions first."""
    path = Path(path)
    try:
        ds = xr.load_dataset(path)
    except Exception as e:  # unreadable file: name it
        raise CubeError(str(path), None, f"cannot be read as NetCDF ({type(e).__name__}: {e}); "
                        "`hopper run` moves it aside and reruns the task") from None
    for v in ds.variables.values():
        v.encoding = {}
    ds = canonical_fractions(ds.set_coords(_bounds_names(ds)))
    for dim in dims:
        val = task.coords[dim]
        if dim in ds.dims:
            have = ds[dim].values
            if have.size != 1 or not _same(have.ravel()[0], val):
                raise CubeError(str(path), dim, f"expected the coordinate {dim} = {val!r} of task "
                                f"{task.name}, the file has {have.tolist()!r}")
        elif dim in ds.coords:
            if not _same(ds[dim].values.ravel()[0], val):
                raise CubeError(str(path), dim, f"expected {dim} = {val!r}, the file has "
                                f"{ds[dim].values.tolist()!r}")
            ds = ds.expand_dims(dim)
        else:
            ds = ds.expand_dims({dim: [val]})
        for k, a in GRID_COORD_ATTRS.get(dim, {}).items():
            ds[dim].attrs.setdefault(k, a)
    ds = _tie(ds, task, path)
    updates = {}               # one assign for all: a variable at a time re-aligns each time
    for name, var in ds.data_vars.items():
        missing = [d for d in dims if d not in var.dims]
        if missing:
            var = var.expand_dims({d: ds[d].values for d in missing})
        order = (*dims, *[d for d in var.dims if d not in dims])
        if missing or var.dims != order:
            updates[name] = var.transpose(*order)
    return ds.assign(updates) if updates else ds


def _tie(ds: xr.Dataset, task: Task, path: Path) -> xr.Dataset:
    """``ds`` with the task's tied ``[grid.zip]`` coordinates as length-1 coordinates along
    the zip's dimension: checked where the file has them, added where it does not.

    Raises
    ------
    CubeError
        The file has a tied coordinate of another value than the task's.
    """
    for name, (dim, val) in task.tied.items():
        if name in ds.variables:
            have = ds[name].values.ravel()
            if have.size != 1 or not _same(have[0], val):
                raise CubeError(str(path), name, f"expected the tied coordinate {name} = "
                                f"{val!r} of task {task.name}, the file has "
                                f"{have.tolist()!r}")
            ds = ds.drop_vars(name)
        ds = ds.assign_coords({name: (dim, [val])})
    return ds


def _merge_bounds(cube: xr.Dataset, arrays: list[xr.DataArray]) -> xr.DataArray:
    """Bounds (x, nv) over the cube's coordinate x, from the tasks' own bounds."""
    first = arrays[0]
    dim = next(d for d in first.dims if d in cube.indexes)
    other = [d for d in first.dims if d != dim]
    values = np.full((cube.sizes[dim],) + tuple(first.sizes[d] for d in other), np.nan)
    index = cube.indexes[dim]
    for a in arrays:
        a = a.transpose(dim, *other)
        pos = index.get_indexer(a[dim].values)
        ok = pos >= 0
        values[pos[ok]] = a.values[ok]
    return xr.DataArray(values, dims=(dim, *other), attrs=dict(first.attrs))


def _placeholder(template: xr.Dataset, task: Task, dims: list[str]) -> xr.Dataset:
    """A dataset shaped like ``template`` at ``task``'s grid point, every data variable NaN."""
    out = {}
    for name, var in template.data_vars.items():
        if var.dtype.kind in "fc":
            out[name] = xr.full_like(var, np.nan)
        elif var.dtype.kind in "iub":
            out[name] = xr.full_like(var, np.nan, dtype=float)
        else:
            out[name] = xr.full_like(var, "", dtype=object) if var.dtype.kind in "OSU" else var
    ph = xr.Dataset(out, coords=template.coords, attrs={})
    ph = ph.assign_coords({d: [task.coords[d]] for d in dims})
    return ph.assign_coords({name: (dim, [val]) for name, (dim, val) in task.tied.items()})


def merge_tasks(study: Study, output: str | os.PathLike = "outputs") -> xr.Dataset:
    """Combine the existing task files of ``study`` into a raw cube (no derived variables)."""
    sdir = Path(output) / study.name
    dims = study.dims
    tasks = study.tasks()
    loaded: dict[str, xr.Dataset] = {}
    for t in tasks:
        p = sdir / "tasks" / f"{t.name}.nc"
        if p.exists():
            loaded[t.name] = load_task_dataset(p, t, dims)
    if not loaded:
        raise CubeError(str(sdir / "tasks"), None, f"no task outputs of study {study.name!r} "
                        f"yet (0 of {len(tasks)} done); expected at least one — run "
                        f"`hopper run {study.path}` first")
    # bin bounds are per bin, not per task: set them aside, merge them over the union of bins
    bounds: dict[str, list[xr.DataArray]] = {}
    for name, ds in loaded.items():
        names = _bounds_names(ds.reset_coords())
        for b in names:
            bounds.setdefault(b, []).append(ds[b])
        loaded[name] = ds.drop_vars(names)
    template = next(iter(loaded.values()))
    dtypes = {k: v.dtype for k, v in template.data_vars.items()}
    parts = [loaded[t.name] if t.name in loaded else _placeholder(template, t, dims)
             for t in tasks]
    if len(parts) == 1:
        cube = parts[0]
    else:
        try:
            # bin grids may differ between tasks (they follow the geometry): first bring every
            # task onto the union of bins, so that only the grid dimensions differ
            parts = list(xr.align(*parts, join="outer", exclude=dims))
            cube = xr.combine_by_coords(parts, data_vars="all", coords="different",
                                        compat="no_conflicts", join="outer",
                                        combine_attrs="drop_conflicts")
        except (ValueError, TypeError) as e:
            raise CubeError(str(sdir / "tasks"), None, "the task files do not combine into one "
                            f"cube ({type(e).__name__}: {e})") from None
    # the bins (not the time series: a swept time step may put its samples a last digit
    # apart, and each task's series stands on its own)
    bad = [d for d in _near_duplicates(cube) if d not in dims and d != "time"]
    if bad:
        raise CubeError(str(sdir / "tasks"), bad[0], "the tasks' bins do not line up: values "
                        "of this coordinate differ by round-off between task files, so one "
                        "bin would become several in the cube")
    cube = cube.assign({name: cube[name].transpose(*dims, *[d for d in var.dims
                                                          if d not in dims])
                        for name, var in template.data_vars.items()})   # grid dims first
    for b, arrays in bounds.items():
        cube[b] = _merge_bounds(cube, arrays)

    # which grid points are real, and which task made them
    shape = [cube.sizes[d] for d in dims]
    done = np.zeros(shape, dtype=np.int8)
    names = np.full(shape, "", dtype=object)
    for t in tasks:
        idx = []
        for d in dims:
            vals = cube[d].values
            v = t.coords[d]
            if vals.dtype.kind in "iuf":      # nearest value; an exact match (inf too) first
                with np.errstate(invalid="ignore"):
                    diff = np.abs(vals.astype(float) - float(v))
                diff[vals.astype(float) == float(v)] = 0.0
                idx.append(int(np.nanargmin(diff)))
            else:
                idx.append(int(np.nonzero(vals.astype(str) == str(v))[0][0]))
        done[tuple(idx)] = 1 if t.name in loaded else 0
        names[tuple(idx)] = t.name
    coords = {d: cube[d] for d in dims}
    # sums and counts of a finished task are 0 in bins outside its own bin grid (a grid that
    # depends on the geometry); NaN stays only where the whole task is missing
    done_da = xr.DataArray(done.astype(bool), dims=dims, coords=coords)
    filled = {}
    for name, var in cube.data_vars.items():
        if name.endswith(("_n", "_sum_v", "_sum_v2")) and var.dtype.kind == "f":
            var = var.where(~(done_da & var.isnull()), 0.0)
            if done.all() and dtypes.get(name, np.dtype(float)).kind in "iu":
                var = var.astype(dtypes[name])
            filled[name] = var
    cube = cube.assign(filled)
    cube["task_done"] = xr.DataArray(done, dims=dims, coords=coords, attrs={
        "long_name": "1 where the task's output exists, 0 where it is missing (NaN)",
        "units": "1", "flag_values": np.array([0, 1], dtype=np.int8),
        "flag_meanings": "missing done"})
    cube["task_name"] = xr.DataArray(names.astype(str), dims=dims, coords=coords,
                                     attrs={"long_name": "task name (tasks/<task_name>.nc)"})

    for k in list(cube.attrs):   # per-task attributes that survived a partial merge
        if k in study.swept or k in ("seed", "history", "hopper.task", "task"):
            del cube.attrs[k]
    from .. import __version__
    n_done = len(loaded)
    stamp = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    cube.attrs.update({
        "Conventions": "CF-1.10",
        "title": f"hopperflow study {study.name}: merged cube",
        "hopper_study": study.name,
        "description": study.description,
        "hopper_tasks_done": n_done,
        "hopper_tasks_total": len(tasks),
        "history": f"{stamp}: merged {n_done} of {len(tasks)} tasks with hopperflow "
                   f"{__version__} (workflow.data.cube)",
    })
    cube.attrs.setdefault("source", f"hopperflow {__version__}")
    return cube


def _derive(cube: xr.Dataset) -> xr.Dataset:
    try:
        from ..analysis import derive
    except ImportError as e:
        raise CubeError("workflow.analysis", None, f"derive() is not available ({e}); cannot "
                        "add the user-facing variables (use derive=False for the raw cube)"
                        ) from None
    return derive(cube)


def build_cube(study: Study, output: str | os.PathLike = "outputs", *, derive: bool = True,
               write: bool = True) -> xr.Dataset:
    """Merge the task files, add the derived variables, write ``cube.nc`` atomically."""
    cube = merge_tasks(study, output)
    if derive:
        cube = _derive(cube)
    if write:
        write_netcdf(cube, cube_path(study, output))
    return cube


def cube_is_stale(study: Study, output: str | os.PathLike = "outputs") -> str:
    """Why ``cube.nc`` no longer stands for the study's task files ("" when it does): a task
    file newer than the cube, or bins that did not line up in the merge (a cube written before
    :func:`canonical_fractions`)."""
    path = cube_path(study, output)
    if not path.exists():
        return "it does not exist"
    built = path.stat().st_mtime
    tasks = Path(output) / study.name / "tasks"
    newer = [p.name for p in tasks.glob("*.nc") if p.stat().st_mtime > built]
    if newer:
        return f"{len(newer)} task file(s) are newer, e.g. {newer[0]}"
    with xr.open_dataset(path) as cube:
        bad = [d for d in _near_duplicates(cube) if d in FRACTION_COORDS]
    if bad:
        return f"its {bad[0]} columns did not line up when it was merged"
    return ""


def open_cube(path: str | os.PathLike) -> xr.Dataset:
    """Load a cube written by :func:`build_cube` (plain xarray; nothing else needed)."""
    path = Path(path)
    if not path.exists():
        raise CubeError(str(path), None, "no cube yet; expected `hopper run STUDY` to have "
                        "written it")
    return xr.load_dataset(path)
