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
    keywords of :meth:`xarray.Dataset.to_netcdf` (engine, encoding, ...). Returns ``path``.

    The write runs with dask's synchronous scheduler: inside a dask worker (where a study's
    task files are written) xarray otherwise sees the distributed scheduler, takes a lock held
    by the scheduler and reopens the file for every variable, which made a small task file
    13 times slower to write (1.7 s against 0.13 s, measured in a 2-worker LocalCluster). A
    file is written by one process, so that lock protects nothing here."""
    import dask

    with atomic_path(path) as tmp, dask.config.set(scheduler="synchronous"):
        ds.to_netcdf(tmp, **to_netcdf)
    return Path(path)
