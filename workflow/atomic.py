"""NetCDF files of the workflow (task files, the cube) written atomically, by the one writer
of :mod:`sim.atomic` (temporary file beside the target, fsync, ``os.replace``, fsync of the
folder); the other files use :mod:`sim.atomic` directly."""
from __future__ import annotations

import os
from pathlib import Path

from sim.atomic import atomic_path

__all__ = ["write_netcdf"]


def write_netcdf(ds, path: str | os.PathLike, **to_netcdf) -> Path:
    """Write the :class:`xarray.Dataset` ``ds`` to ``path`` atomically; ``to_netcdf`` are the
    keywords of :meth:`xarray.Dataset.to_netcdf` (engine, encoding, ...). Returns ``path``."""
    with atomic_path(path) as tmp:
        ds.to_netcdf(tmp, **to_netcdf)
    return Path(path)
