"""Is a task file a result?  A cheap check before a task is skipped as done.

:func:`check_task_file` opens ``tasks/<task>.nc`` with netCDF4, reads its header and one value,
and checks that it carries the task's name (attribute ``task``) and every parameter of the task
(as attributes, docs/dataset.md), and that the variables of the per-task dataset exist with the
dimensions and sizes they should have.  It reads no bulk data: a few milliseconds per file.

A file that fails (a truncated copy, a full disk, a file of another task) is not a result:
:func:`move_aside` renames it to ``tasks/<task>.nc.corrupt-<UTC time>`` — never deleted — and
the task is run again.

:class:`CheckedFiles` remembers the files that passed in ``tasks/.checked.json``, so that
``hopper plan`` and ``hopper run`` on a large finished study open each file once, not at
every command: a file is checked again as soon as its inode, size or modification time, or
its task's name, parameters or coordinates, differ from what was recorded.
"""
from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
from pathlib import Path

import numpy as np

from ..study.shapes import CONE, PROFILE_DIMS, SHAPE_KEY
from ..study.study import Task
from sim.atomic import write_text_atomic

__all__ = ["REQUIRED_VARIABLES", "CHECKED_FILE", "CheckedFiles", "check_task_file",
           "move_aside", "corrupt_copies"]

#: The record of the task files that passed :func:`check_task_file`, in the tasks folder.
CHECKED_FILE = ".checked.json"

# variable -> its dimensions (after the length-1 grid dimensions, if the file has them); a
# silo's profiles are along "height" instead of "rho"
REQUIRED_VARIABLES = {
    "center_n": ("block", "rho"),
    "center_sum_v": ("block", "rho", "component"),
    "center_sum_v2": ("block", "rho", "component"),
    "wall_n": ("block", "rho"),
    "wall_sum_v": ("block", "rho", "component"),
    "wall_sum_v2": ("block", "rho", "component"),
    "field_n": ("block", "r", "z"),
    "field_sum_v": ("block", "r", "z", "component"),
    "discharged_mass": ("time",),
    "n_inside": ("time",),
}
_FIXED_SIZES = {"component": 3, "nv": 2}


def _same(have, want) -> bool:
    if isinstance(want, str) or isinstance(have, str):
        return str(have) == str(want)
    try:
        a, b = float(have), float(want)
    except (TypeError, ValueError):
        return False
    return a == b or math.isclose(a, b, rel_tol=1e-12, abs_tol=0.0)


def check_task_file(path: str | os.PathLike, task: Task) -> str | None:
    """``None`` if ``path`` looks like ``task``'s finished output, else what is wrong."""
    import netCDF4

    path = Path(path)
    try:
        nc = netCDF4.Dataset(path, "r")
    except Exception as e:     # netCDF4 raises OSError, RuntimeError, ... for a broken file
        return f"cannot be opened as NetCDF ({type(e).__name__}: {e})"
    try:
        return _check_open(nc, task)
    except Exception as e:     # a header that opens but cannot be read through
        return f"cannot be read ({type(e).__name__}: {e})"
    finally:
        nc.close()


def _check_open(nc, task: Task) -> str | None:
    attrs = set(nc.ncattrs())
    if "task" not in attrs:
        return "has no attribute 'task' (the task name); expected a hopperflow task file"
    if str(nc.getncattr("task")) != task.name:
        return f"is the output of task {nc.getncattr('task')!r}, expected {task.name!r}"
    for key, want in task.params.items():
        if key not in attrs:
            return f"lacks the parameter attribute {key!r}"
        have = nc.getncattr(key)
        if isinstance(have, np.generic):
            have = have.item()
        if isinstance(want, bool):
            want = int(want)
        if not _same(have, want):
            return f"has {key} = {have!r}, expected {want!r}"
    sizes = {name: len(dim) for name, dim in nc.dimensions.items()}
    grid = [d for d in task.coords if d in sizes]
    for d in grid:
        if sizes[d] != 1:
            return f"has {sizes[d]} values along the grid dimension {d!r}, expected 1"
        if d in nc.variables:
            have = nc.variables[d][0]
            have = have.item() if hasattr(have, "item") else have     # a string: itself
            if not _same(have, task.coords[d]):
                return f"has {d} = {have!r}, expected {task.coords[d]!r}"
    want_sizes = dict(_FIXED_SIZES, block=int(task.params["bins.blocks"]))
    for d, n in want_sizes.items():
        if d in sizes and sizes[d] != n:
            return f"has {sizes[d]} values along {d!r}, expected {n}"
    profile = PROFILE_DIMS[task.params.get(SHAPE_KEY, CONE)]
    for name, dims in REQUIRED_VARIABLES.items():
        dims = tuple(profile if d == "rho" else d for d in dims)   # a silo's: the height
        if name not in nc.variables:
            return f"lacks the variable {name!r}"
        have = tuple(d for d in nc.variables[name].dimensions if d not in grid)
        if have != dims:
            return f"has {name} over {have}, expected {dims}"
        if any(sizes[d] == 0 for d in dims):
            return f"has an empty {name} ({' x '.join(str(sizes[d]) for d in dims)})"
    last = nc.variables["discharged_mass"][-1]    # one value: touches the data, cheaply
    if np.ma.is_masked(last):
        return "has no value at the end of discharged_mass (a file cut short?)"
    return None


def _task_digest(task: Task) -> str:
    """A digest of what :func:`check_task_file` compares a file with: the task's name,
    parameters, coordinates and tied coordinates."""
    text = json.dumps([task.name, task.params, task.coords, task.tied], sort_keys=True,
                      default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


class CheckedFiles:
    """:func:`check_task_file` that remembers the files that passed, in
    ``<task_dir>/.checked.json`` (``{task: [inode, size, mtime_ns, task digest]}``).

    A file whose inode, size or modification time (ns), or whose task (name, parameters,
    coordinates), differs from the record is opened and checked again; a failed check is
    never remembered. An unreadable record counts as empty, and one that cannot be written
    (a read-only folder) is not written: the checks then run every time, as without it.
    """

    def __init__(self, task_dir: str | os.PathLike):
        self.path = Path(task_dir) / CHECKED_FILE
        try:
            passed = json.loads(self.path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            passed = {}
        self.passed: dict[str, list] = passed if isinstance(passed, dict) else {}
        self.changed = False

    def check(self, path: str | os.PathLike, task: Task) -> str | None:
        """``None`` if ``path`` is ``task``'s finished output, else what is wrong (as
        :func:`check_task_file`)."""
        try:
            st = os.stat(path)
        except OSError:
            return check_task_file(path, task)
        key = [st.st_ino, st.st_size, st.st_mtime_ns, _task_digest(task)]
        if self.passed.get(task.name) == key:
            return None
        problem = check_task_file(path, task)
        if problem is None:
            self.passed[task.name] = key
            self.changed = True
        elif self.passed.pop(task.name, None) is not None:
            self.changed = True
        return problem

    def save(self) -> None:
        """Write the record atomically if it changed (silently not, where it cannot be)."""
        if not self.changed:
            return
        try:
            write_text_atomic(self.path, json.dumps(self.passed, sort_keys=True) + "\n")
        except OSError:
            return
        self.changed = False


def move_aside(path: str | os.PathLike) -> Path:
    """Rename ``path`` to ``<path>.corrupt-<UTC time>`` (never overwriting); the new path."""
    path = Path(path)
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    target = path.with_name(f"{path.name}.corrupt-{stamp}")
    n = 1
    while target.exists():
        target = path.with_name(f"{path.name}.corrupt-{stamp}-{n}")
        n += 1
    os.rename(path, target)
    return target


def corrupt_copies(path: str | os.PathLike, listing: list[str] | None = None) -> list[Path]:
    """The files moved aside from ``path`` so far, oldest first; ``listing`` is the names in
    its folder if already at hand (one ``os.listdir`` for a whole plan)."""
    path = Path(path)
    if listing is None:
        return sorted(path.parent.glob(f"{path.name}.corrupt-*"))
    prefix = f"{path.name}.corrupt-"
    return sorted(path.parent / n for n in listing if n.startswith(prefix))
