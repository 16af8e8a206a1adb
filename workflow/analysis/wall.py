"""The grain–cone contacts along rho: the friction the wall exerts (a diagnostic of the wall
law)."""
from __future__ import annotations

import xarray as xr

from .params import BLOCK


def wall_friction(ds: xr.Dataset) -> xr.Dataset:
    """The grain–cone contacts along rho, from ``wallc_*`` (a diagnostic of the wall law).

    Returns
    -------
    xarray.Dataset
        ``wall_mobilised_friction`` (1): mean |F_t|/f_n of the contacts, the friction the wall
        actually exerts (mu_d for a contact that slides); ``wall_sliding_fraction`` (1): the
        fraction of them that slide; ``wall_contacts`` (1): contact-samples; dims
        (grid..., rho). Empty without ``wallc_n``.
    """
    if "wallc_n" not in ds:
        return xr.Dataset()
    n = ds["wallc_n"].fillna(0)
    n = n.sum(BLOCK) if BLOCK in n.dims else n
    total = {k: ds[k].fillna(0).sum(BLOCK) if BLOCK in ds[k].dims else ds[k].fillna(0)
             for k in ("wallc_sum_ratio", "wallc_sliding")}
    some = n.where(n > 0)
    return xr.Dataset({
        "wall_mobilised_friction": (total["wallc_sum_ratio"] / some).assign_attrs(
            units="1", long_name="mean mobilised friction |F_t|/f_n of the grain-cone contacts",
            cell_methods="time: mean"),
        "wall_sliding_fraction": (total["wallc_sliding"] / some).assign_attrs(
            units="1", long_name="fraction of the grain-cone contacts that slide",
            cell_methods="time: mean"),
        "wall_contacts": n.assign_attrs(units="1", long_name="grain-cone contact-samples",
                                        cell_methods="time: sum"),
    })
