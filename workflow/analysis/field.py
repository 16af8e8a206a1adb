"""The meridional (r, z) speed map of the paper's figure 2."""
from __future__ import annotations

import xarray as xr

from .params import BLOCK, neighbour_sum
from .speeds import speed_of_sums, raw_sums


def speed_field(ds: xr.Dataset) -> xr.Dataset:
    """Meridional speed map as in the paper's figure 2.

    Each cell's mean velocity is (sum of ``field_sum_v``) / (sum of ``field_n``) over the
    cell and its 8 neighbours and all blocks; the map is its modulus.  Cells that hold no
    sample themselves are NaN (so the map does not bleed through the wall).

    Returns
    -------
    xarray.Dataset
        ``speed_field`` (m s-1) and ``n_field`` (1, own samples), dims (grid..., r, z).
    """
    n, s = raw_sums(ds, "field")
    if BLOCK in n.dims:
        n, s = n.sum(BLOCK), s.sum(BLOCK)
    speed = speed_of_sums(neighbour_sum(s), neighbour_sum(n)).where(n > 0)
    speed = speed.transpose(*[d for d in n.dims])
    return xr.Dataset({
        "speed_field": speed.assign_attrs(
            units="m s-1", cell_methods="time: mean",
            long_name="modulus of the time-averaged velocity, 3x3-cell neighbourhood",
            comment="mean velocity = sum of field_sum_v / sum of field_n over the cell and its "
                    "8 neighbours; NaN in cells without samples of their own"),
        "n_field": n.assign_attrs(units="1", long_name="grain-samples per meridional cell",
                                  cell_methods="time: sum"),
    })
