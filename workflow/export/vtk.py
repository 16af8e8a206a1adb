"""VTK XML files for ParaView and other VTK readers, by the optional library pyevtk.

pyevtk (the ``vtk`` extra: ``pip install "hopperflow[vtk]"``) is imported only here and only
when a file is written, so that the core install does without it. Both files hold binary
("appended raw") arrays, little- or big-endian as the machine, with 64-bit block headers:

* the grains, :func:`write_grains`: a ``.vtu`` unstructured grid of one vertex cell per grain,
  with the point arrays ``radius`` (m), ``velocity`` (m s-1, 3 components) and ``speed``
  (m s-1);
* a meridional map, :func:`write_meridional_grid`: a ``.vtr`` rectilinear grid in the x–z
  plane (x = the cylindrical radius r, y = 0, z = the height above the cone vertex, m) whose
  cells are the map's (r, z) cells, with one cell array per map.

Every file is written atomically (:mod:`sim.atomic`): a reader finds the old file or the
complete new one.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

import numpy as np

from sim.atomic import atomic_path

from ..study.study import HopperError

__all__ = ["ExportError", "EXTRA", "require_pyevtk", "write_grains", "write_meridional_grid"]

#: the optional extra that installs the library
EXTRA = "vtk"


class ExportError(HopperError):
    """``hopper export`` cannot write its files (exit status 2): the library is missing, a
    file exists, no task is done, an unknown task."""


def require_pyevtk():
    """The module ``pyevtk.hl``; :class:`ExportError` naming the extra when it is missing."""
    try:
        from pyevtk import hl
    except ImportError as e:
        raise ExportError("hopper export", None, "writing VTK files needs the optional "
                          f"'{EXTRA}' extra (the pyevtk package), which is not installed "
                          f"({e}); install it with: pip install \"hopperflow[{EXTRA}]\" (in a "
                          f"checkout: pip install -e \".[{EXTRA}]\")") from None
    return hl


def _write_atomically(path: Path, write: Callable[[str], object]) -> Path:
    """Run ``write(stem)``, a pyevtk writer that adds ``path``'s extension to ``stem``, into a
    temporary file that then replaces ``path`` (:func:`sim.atomic.atomic_path`)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        stem = tmp.with_name(tmp.name + "-vtk")
        made = stem.with_name(stem.name + path.suffix)
        try:
            write(str(stem))
            os.replace(made, tmp)
        finally:
            made.unlink(missing_ok=True)
    return path


def write_grains(path: str | os.PathLike, position, radius, velocity) -> Path:
    """Write the grains as a ``.vtu`` file of points (one vertex cell per grain).

    Parameters
    ----------
    path : path-like
        The file, ending in ``.vtu``; its folder is created if missing.
    position : (N, 3) array of float
        Grain centres, m (the cone vertex at the origin, z up).
    radius : (N,) array of float
        Grain radii, m.
    velocity : (N, 3) array of float
        Grain velocities, m s-1.

    Returns
    -------
    pathlib.Path
        ``path``. The arrays keep their floating-point type (float32 as the task files store
        them, float64 otherwise); ``speed`` = |velocity| is added.
    """
    hl = require_pyevtk()
    x = np.asarray(position)
    v = np.asarray(velocity, dtype=x.dtype)
    r = np.ascontiguousarray(radius, dtype=x.dtype)
    if x.ndim != 2 or x.shape[1] != 3 or v.shape != x.shape or r.shape != x.shape[:1]:
        raise ValueError(f"position, velocity (N, 3) and radius (N,): got {x.shape}, "
                         f"{v.shape}, {r.shape}")
    cols = lambda a: tuple(np.ascontiguousarray(a[:, k]) for k in range(3))  # noqa: E731
    data = {"radius": r, "velocity": cols(v),
            "speed": np.ascontiguousarray(np.linalg.norm(v, axis=1), dtype=x.dtype)}
    return _write_atomically(Path(path), lambda stem: hl.pointsToVTK(stem, *cols(x), data=data))


def write_meridional_grid(path: str | os.PathLike, r_edges, z_edges,
                          cells: dict[str, np.ndarray]) -> Path:
    """Write maps over the meridional (r, z) cells as a ``.vtr`` rectilinear grid in the x–z
    plane (x = r, y = 0).

    Parameters
    ----------
    path : path-like
        The file, ending in ``.vtr``; its folder is created if missing.
    r_edges : (NR + 1,) array of float
        Cell edges along the cylindrical radius, m, increasing.
    z_edges : (NZ + 1,) array of float
        Cell edges along the height, m, increasing.
    cells : dict of str to (NR, NZ) array of float
        The cell arrays by name (NaN where a map has no value; VTK keeps it).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    hl = require_pyevtk()
    x = np.ascontiguousarray(r_edges, dtype=np.float64)
    z = np.ascontiguousarray(z_edges, dtype=np.float64)
    shape = (x.size - 1, z.size - 1)
    data = {}
    for name, a in cells.items():
        a = np.asarray(a, dtype=np.float64)
        if a.shape != shape:
            raise ValueError(f"{name}: expected the cells' shape {shape}, got {a.shape}")
        data[name] = np.ascontiguousarray(a[:, None, :])   # (NR, 1, NZ), pyevtk's layout
    return _write_atomically(Path(path), lambda stem: hl.gridToVTK(
        stem, x, np.zeros(1), z, cellData=data))
