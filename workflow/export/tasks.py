"""What ``hopper export`` writes for a study: per done task, its grains at the end of the run
and its time-averaged (r, z) speed map, as VTK files (:mod:`workflow.export.vtk`).

Files, in ``<output>/<study>/export/``:

* ``<task>.grains.vtu``: the snapshot the task file keeps (``final_position``,
  ``final_velocity``, ``grain_radius``: the grains at the end of the run, as figure 1 draws
  them);
* ``<task>.field.vtr``: the speed map of figure 2 (:func:`workflow.analysis.speed_field`:
  ``speed_field``, m s-1, NaN in cells without samples, and ``n_field``, the samples).

An existing file is never overwritten unless ``force``: then the export stops before writing
anything and names the files.
"""
from __future__ import annotations

import difflib
import os
from pathlib import Path
from typing import Callable

import numpy as np
import xarray as xr

from ..analysis.field import speed_field
from ..data.cube import load_task_dataset
from ..study.study import Study, Task
from .vtk import ExportError, require_pyevtk, write_grains, write_meridional_grid

__all__ = ["export_dir", "export_study", "GRAINS_SUFFIX", "FIELD_SUFFIX"]

GRAINS_SUFFIX = ".grains.vtu"
FIELD_SUFFIX = ".field.vtr"
SNAPSHOT = ("final_position", "final_velocity", "grain_radius")


def export_dir(study: Study, output: str | os.PathLike = "outputs") -> Path:
    """The folder of the study's VTK files: ``<output>/<study name>/export``."""
    return Path(output) / study.name / "export"


def _tasks_dir(study: Study, output: str | os.PathLike) -> Path:
    """The folder of the study's task files: ``<output>/<study name>/tasks``."""
    return Path(output) / study.name / "tasks"


def _task_file(study: Study, output: str | os.PathLike, name: str) -> Path:
    """The task file of task ``name``: ``<tasks folder>/<name>.nc``."""
    return _tasks_dir(study, output) / f"{name}.nc"


def _tasks_to_export(study: Study, output: str | os.PathLike, task: str | None) -> list[Task]:
    """The done tasks of ``study`` (its task file exists), or the one named ``task``."""
    tasks = study.tasks()
    done = [t for t in tasks if _task_file(study, output, t.name).exists()]
    if task is None:
        if not done:
            raise ExportError(str(_tasks_dir(study, output)), None, f"no task of study "
                              f"{study.name!r} is done yet (0 of {len(tasks)}); run "
                              f"`hopper run {study.path}` first")
        return done
    named = [t for t in tasks if t.name == task]
    if not named:
        close = difflib.get_close_matches(task, [t.name for t in tasks], n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else \
            f" (`hopper plan {study.path}` lists them)"
        raise ExportError("--task", None, f"study {study.name!r} has no task {task!r}{hint}")
    if named[0] not in done:
        raise ExportError(str(_task_file(study, output, task)), None, "the task is not done "
                          f"(no task file); run `hopper run {study.path}` first")
    return named


def _edges(ds: xr.Dataset, dim: str) -> np.ndarray:
    """The cell edges (m) of ``dim`` from its bounds ``<dim>_bnds`` (dim, nv)."""
    b = ds[f"{dim}_bnds"].transpose(dim, "nv").values
    return np.append(b[:, 0], b[-1, 1])


def _write_task(ds: xr.Dataset, grains: Path, field: Path,
                skipped: Callable[[str, str], None]) -> list[Path]:
    """The two files of one task's dataset ``ds`` (grid dimensions dropped); a part the file
    lacks is left out and named through ``skipped(file, reason)``."""
    written = []
    if all(v in ds for v in SNAPSHOT):
        written.append(write_grains(grains, ds["final_position"].transpose("grain", "xyz").values,
                                    ds["grain_radius"].values,
                                    ds["final_velocity"].transpose("grain", "xyz").values))
    else:
        skipped(str(grains), "the task file has no final grain positions (final_position)")
    if "field_n" in ds and "field_sum_v" in ds:
        maps = speed_field(ds)
        written.append(write_meridional_grid(field, _edges(ds, "r"), _edges(ds, "z"), {
            name: maps[name].transpose("r", "z").values for name in ("speed_field", "n_field")}))
    else:
        skipped(str(field), "the task file has no meridional field (field_n, field_sum_v)")
    return written


def export_study(study: Study, output: str | os.PathLike = "outputs", task: str | None = None,
                 force: bool = False,
                 skipped: Callable[[str, str], None] | None = None) -> list[Path]:
    """Write the VTK files of the study's done tasks (or of the one named ``task``) into
    :func:`export_dir`.

    Parameters
    ----------
    study : Study
        The study (:func:`workflow.load_study`).
    output : path-like
        The output root; the task files are read from ``<output>/<study>/tasks/``.
    task : str, optional
        Only this task (its name, as ``hopper plan`` lists it).
    force : bool
        Overwrite files of an earlier export; without it an existing file stops the export
        before anything is written.
    skipped : callable(file, reason), optional
        Told of every file left out because its task file lacks the data.

    Returns
    -------
    list of pathlib.Path
        The files written, per task the grains (``.grains.vtu``) then the map
        (``.field.vtr``).

    Raises
    ------
    ExportError
        pyevtk is missing (the ``vtk`` extra), no task is done, ``task`` is unknown or not done,
        or a file exists and ``force`` is false.
    """
    require_pyevtk()
    tasks = _tasks_to_export(study, output, task)
    dest = export_dir(study, output)
    targets = [(t, dest / f"{t.name}{GRAINS_SUFFIX}", dest / f"{t.name}{FIELD_SUFFIX}")
               for t in tasks]
    existing = [str(p) for _, *paths in targets for p in paths if p.exists()]
    if existing and not force:
        raise ExportError(str(dest), None, f"{len(existing)} file(s) exist already, not "
                          "overwritten (pass --force to replace them): " + ", ".join(existing))
    written = []
    for t, grains, field in targets:
        ds = load_task_dataset(_task_file(study, output, t.name), t, study.dims)
        ds = ds.isel({d: 0 for d in study.dims}, drop=True)
        written += _write_task(ds, grains, field, skipped or (lambda file, reason: None))
    return written
