"""Pooling a grid dimension (replicas) into the time blocks."""
from __future__ import annotations

import numpy as np
import xarray as xr

from .derived import DERIVED_VARIABLES
from .params import BLOCK


def pool(raw: xr.Dataset, dim: str = "replica") -> xr.Dataset:
    """Pool a grid dimension (e.g. replicas) into the ``block`` dimension.

    Sums and counts with a ``block`` dimension are stacked (dim, block) -> block, so every
    replica's blocks become batches of one longer run; other numeric variables with `dim`
    (``discharged_mass``, ``task_done``, ...) are averaged over it.  Non-numeric variables
    with `dim` (``task_name``: each replica is a different task) are dropped, since no one
    value stands for the pooled point.  Derived variables are dropped too (run
    :func:`derive` again).  Returns `raw` unchanged when `dim` is absent.
    """
    if dim not in raw.dims:
        return raw
    out = {}
    for name, var in raw.data_vars.items():
        if name in DERIVED_VARIABLES:
            continue
        if dim not in var.dims:
            out[name] = var
        elif var.dtype.kind not in "biufc":
            continue
        elif BLOCK in var.dims:
            st = var.stack(_pooled=(dim, BLOCK)).drop_vars(["_pooled", dim, BLOCK])
            st = st.rename({"_pooled": BLOCK}).transpose(*[d for d in var.dims if d != dim])
            out[name] = st.assign_coords({BLOCK: np.arange(st.sizes[BLOCK])})
        else:
            out[name] = var.mean(dim, keep_attrs=True)
    coords = {k: v for k, v in raw.coords.items() if dim not in v.dims and k != BLOCK}
    return xr.Dataset(out, coords=coords, attrs=dict(raw.attrs))
