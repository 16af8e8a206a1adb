"""The centre and wall speed profiles from the stored sums and counts: the band and the
(rho, phi) grid definitions (a silo's (height, r_frac) grid, :mod:`.coordinate`), per block and
time-averaged with batch-means errors, the mean-speed view, and the local mass flow index
I_LMF = v_w / v_c."""
from __future__ import annotations

import numpy as np
import xarray as xr

from .coordinate import column_dim, profile_dim
from .params import BANDS, BLOCK, COMPONENT, PROFILE, PROFILES, neighbour_sum


def has_raw(ds: xr.Dataset, band: str) -> bool:
    """True when the sums and counts of `band` (``center``, ``wall`` or ``field``) exist."""
    return f"{band}_n" in ds and f"{band}_sum_v" in ds


def speed_of_sums(sum_v: xr.DataArray, n: xr.DataArray) -> xr.DataArray:
    """|sum_v / n| over ``component``; NaN where n == 0."""
    mean = sum_v / n.where(n > 0)
    return np.sqrt((mean ** 2).sum(COMPONENT, skipna=False))


def grid_column_sums(ds: xr.Dataset, band: str) -> tuple[xr.DataArray, xr.DataArray]:
    """The paper's profile sums from the (rho, phi) grid (a silo's (height, r_frac) grid):
    counts (grid..., block, <profile dim>) and velocity sums (..., component) of the axis
    column (``band = "center"``) or the wall column (``"wall"``), each cell pooled with its
    neighbouring cells (3 x 3 along the profile coordinate and the columns)."""
    n, s = ds["grid_n"].fillna(0), ds["grid_sum_v"].fillna(0)
    column = 0 if band == "center" else -1
    dims = (profile_dim(ds), column_dim(ds))
    pick = {dims[1]: column}
    return (neighbour_sum(n, dims).isel(pick, drop=True),
            neighbour_sum(s, dims).isel(pick, drop=True))


def profile_definitions(ds: xr.Dataset) -> list[str]:
    """The profile definitions ``ds`` can give, in :data:`PROFILES` order."""
    have = {"grid": "grid_n" in ds and "grid_sum_v" in ds and column_dim(ds) in ds.dims,
            "band": has_raw(ds, "center") and has_raw(ds, "wall")}
    return [p for p in PROFILES if have[p]]


def raw_sums(ds: xr.Dataset, band: str) -> tuple[xr.DataArray, xr.DataArray]:
    """Counts and sums of a profile (``center``, ``wall``) or of the (r, z) field with NaN
    padding (from outer joins) read as empty. With the (rho, phi) grid present, the centre and
    wall sums have a dimension ``profile`` ("grid", "band")."""
    n, s = ds[f"{band}_n"].fillna(0), ds[f"{band}_sum_v"].fillna(0)
    if band == "field" or profile_definitions(ds)[:1] != ["grid"]:
        return n, s
    n_g, s_g = grid_column_sums(ds, band)
    index = xr.DataArray(list(PROFILES), dims=PROFILE, name=PROFILE,
                         attrs={"long_name": "definition of the centre and wall profiles: "
                                "grid = the paper's (rho, phi) grid, axis and wall columns with "
                                "neighbour averaging; band = fixed-width bands"})
    return (xr.concat([n_g, n], dim=index, coords="minimal", join="outer"),
            xr.concat([s_g, s], dim=index, coords="minimal", join="outer"))


def mean_speed_view(ds: xr.Dataset) -> xr.Dataset:
    """``ds`` with the velocity sums of the profiles replaced by the speed sums ``sum |v|``
    (as the first component, the others zero), so that every profile, index and fit uses the
    mean speed <|v|> instead of the modulus of the mean velocity |<v>|. Needs the
    ``*_sum_speed`` variables; the (r, z) field keeps its mean velocity."""
    out = ds.copy()
    for part in ("center", "wall", "grid"):
        if f"{part}_sum_speed" not in ds:
            raise KeyError(f"{part}_sum_speed is missing: these task files predate the speed "
                           "sums; rerun the tasks for the mean speed")
        first = xr.DataArray([1.0, 0.0, 0.0], dims=COMPONENT,
                             coords={COMPONENT: ds[f"{part}_sum_v"][COMPONENT]})
        out[f"{part}_sum_v"] = (ds[f"{part}_sum_speed"] * first).transpose(
            *ds[f"{part}_sum_v"].dims)
    return out.drop_vars([v for v in out.data_vars if v.endswith("_sum_v2")])


def block_speed(ds: xr.Dataset, band: str) -> xr.DataArray:
    """Modulus of the mean velocity per block (m s-1), dims (grid..., block, rho)."""
    n, s = raw_sums(ds, band)
    return speed_of_sums(s, n)


def batch_standard_error(per_block: xr.DataArray) -> xr.DataArray:
    """Batch-means standard error over ``block``; NaN with fewer than 2 valid blocks."""
    if BLOCK not in per_block.dims:
        return xr.full_like(per_block, np.nan, dtype=float)
    valid = per_block.notnull().sum(BLOCK)
    std = per_block.std(BLOCK, ddof=1)
    return (std / np.sqrt(valid)).where(valid >= 2)


def band_profile(ds: xr.Dataset, band: str) -> xr.Dataset:
    """Time-averaged speed profile of one band from the raw sums.

    Parameters
    ----------
    ds : xarray.Dataset
        With ``<band>_n`` (grid..., block, rho) and ``<band>_sum_v`` (..., component).
    band : {"center", "wall"}

    Returns
    -------
    xarray.Dataset
        ``v_<band>`` (m s-1), ``v_<band>_err`` (m s-1, batch means), ``n_<band>`` (1),
        each with dims (grid..., rho).
    """
    n, s = raw_sums(ds, band)
    total_n = n.sum(BLOCK) if BLOCK in n.dims else n
    total_s = s.sum(BLOCK) if BLOCK in s.dims else s
    speed = speed_of_sums(total_s, total_n)
    err = (batch_standard_error(speed_of_sums(s, n)) if BLOCK in n.dims
           else xr.full_like(speed, np.nan))
    where = "axis of the cone" if band == "center" else "cone wall"
    out = xr.Dataset({
        f"v_{band}": speed.assign_attrs(
            units="m s-1", long_name=f"modulus of the time-averaged velocity near the {where}",
            cell_methods="time: mean", ancillary_variables=f"v_{band}_err n_{band}"),
        f"v_{band}_err": err.assign_attrs(
            units="m s-1", long_name=f"standard error of v_{band} (batch means over blocks)"),
        f"n_{band}": total_n.assign_attrs(
            units="1", long_name=f"grain-samples in the {band} band", cell_methods="time: sum"),
    })
    return out


def profiles(ds: xr.Dataset) -> xr.Dataset:
    """Centre and wall profiles with their errors and counts, and I_LMF.

    Computed from the raw sums when present, else taken from the derived variables.

    Returns
    -------
    xarray.Dataset
        ``v_center``, ``v_center_err``, ``n_center``, ``v_wall``, ``v_wall_err``, ``n_wall``
        (m s-1 / 1) and ``I_LMF``, ``I_LMF_err`` (1), dims (grid..., rho).
    """
    parts = []
    for band in BANDS:
        if has_raw(ds, band):
            parts.append(band_profile(ds, band))
        else:
            names = [f"v_{band}", f"v_{band}_err", f"n_{band}"]
            parts.append(ds[[v for v in names if v in ds]])
    out = xr.merge(parts, compat="override", join="outer")
    return out.merge(local_mass_flow_index(out))


def local_mass_flow_index(prof: xr.Dataset) -> xr.Dataset:
    """I_LMF(rho) = v_w / v_c with first-order error propagation (bands independent).

    Parameters
    ----------
    prof : xarray.Dataset
        With ``v_center``, ``v_wall`` and optionally their ``_err`` (m s-1).

    Returns
    -------
    xarray.Dataset
        ``I_LMF`` and ``I_LMF_err`` (1), dims (grid..., rho).
    """
    vc, vw = prof["v_center"], prof["v_wall"]
    ratio = vw / vc.where(vc > 0)
    ec = prof.get("v_center_err", xr.full_like(vc, np.nan))
    ew = prof.get("v_wall_err", xr.full_like(vw, np.nan))
    err = np.abs(ratio) * np.sqrt((ew / vw) ** 2 + (ec / vc) ** 2)
    return xr.Dataset({
        "I_LMF": ratio.assign_attrs(units="1", long_name="local mass flow index v_wall/v_center",
                                    cell_methods="time: mean", ancillary_variables="I_LMF_err"),
        "I_LMF_err": err.assign_attrs(units="1", long_name="standard error of I_LMF "
                                      "(propagated from v_center_err and v_wall_err)"),
    })
