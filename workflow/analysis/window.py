"""The rho window of I_MF and the exponent fits: the default (clear of the orifice and of the
free surface), the window actually used, and its mask and variables."""
from __future__ import annotations

import xarray as xr

from .params import BANDS, BLOCK, bin_width, orifice_distance
from .speeds import _raw, has_raw

WINDOW_SKIP_BINS = 3  #: default window starts this many rho bins above the orifice rim
WINDOW_TOP_FRACTION = 0.8  #: default window ends at this fraction of the covered rho range
COVERAGE_FRACTION = 0.5  #: a rho bin is covered if both bands have data in this many blocks


def _coverage(ds: xr.Dataset) -> xr.DataArray:
    """Bins where both bands have data in at least half of the blocks (bool, (grid..., rho))."""
    ok = None
    for band in BANDS:
        if has_raw(ds, band):
            n = _raw(ds, band)[0]
            have = ((n > 0).mean(BLOCK) >= COVERAGE_FRACTION) if BLOCK in n.dims else n > 0
        elif f"n_{band}" in ds:
            have = ds[f"n_{band}"].fillna(0) > 0
        else:
            have = ds[f"v_{band}"].notnull()
        ok = have if ok is None else ok & have
    return ok


def default_window(ds: xr.Dataset) -> tuple[xr.DataArray, xr.DataArray]:
    """Default rho window (m) for I_MF and the exponent fits.

    ``rho_min = rho_o + 3 * (rho bin width)`` with ``rho_o = (D R / 2)/cos(alpha)`` (clear of
    the orifice); where D or alpha is unknown, 3 bins above the first covered bin.
    ``rho_max = 0.8 * (largest rho covered by both bands in at least half of the blocks)``
    (clear of the free surface).

    Returns
    -------
    rho_min, rho_max : xarray.DataArray
        In m, broadcast over the grid dimensions.
    """
    width = bin_width(ds, "rho")
    covered = _coverage(ds)
    rho = ds["rho"].astype(float)
    first = rho.where(covered).min("rho") - 0.5 * width
    rho_o = orifice_distance(ds)
    rho_o = xr.where(rho_o.notnull(), rho_o, first)
    rho_min = rho_o + WINDOW_SKIP_BINS * width
    rho_max = WINDOW_TOP_FRACTION * rho.where(covered).max("rho")
    return rho_min, rho_max


def resolve_window(ds: xr.Dataset, rho_min=None, rho_max=None
                   ) -> tuple[xr.DataArray, xr.DataArray]:
    """The window actually used: given bounds (m, float or DataArray) or the defaults.

    A dataset carrying ``fit_rho_min`` / ``fit_rho_max`` (from :func:`derive`) and no raw
    sums uses those as defaults.
    """
    if rho_min is None or rho_max is None:
        if not has_raw(ds, "center") and "fit_rho_min" in ds and "fit_rho_max" in ds:
            lo, hi = ds["fit_rho_min"], ds["fit_rho_max"]
        else:
            lo, hi = default_window(ds)
        rho_min = lo if rho_min is None else rho_min
        rho_max = hi if rho_max is None else rho_max
    return xr.DataArray(rho_min).astype(float), xr.DataArray(rho_max).astype(float)


def window_dataset(rho_min: xr.DataArray, rho_max: xr.DataArray) -> xr.Dataset:
    """The window as CF-annotated variables ``fit_rho_min``, ``fit_rho_max`` (m)."""
    return xr.Dataset({
        "fit_rho_min": rho_min.assign_attrs(units="m", long_name="lower rho bound of the "
                                            "averaging / fit window"),
        "fit_rho_max": rho_max.assign_attrs(units="m", long_name="upper rho bound of the "
                                            "averaging / fit window"),
    })


def in_window(rho: xr.DataArray, rho_min, rho_max) -> xr.DataArray:
    """Boolean mask of the rho bins with rho_min <= rho <= rho_max."""
    return (rho >= rho_min) & (rho <= rho_max)
