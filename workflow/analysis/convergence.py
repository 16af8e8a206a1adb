"""Stationarity of a run: the paper's quantities per time block and for growing windows.

The averaging window of a task, ``[average_start, duration]`` after the opening, is split into
B equal time blocks (``block``). :func:`block_series` evaluates the exponents, I_MF and I_LMF
near the orifice and at the top of the rho window for every block on its own and for the
windows growing from the first block, all over the same rho window (the whole run's default),
so that a drift in time is not mistaken for a change of the window.
"""
from __future__ import annotations

import numpy as np
import xarray as xr

from .. import analysis

#: quantities followed in time
QUANTITIES = ("exponent_center", "exponent_wall", "I_MF", "I_LMF_low", "I_LMF_top")


def block_times(ds: xr.Dataset) -> tuple[np.ndarray, np.ndarray]:
    """Start and end (s after the opening) of each time block, from ``protocol.average_start``
    and ``protocol.duration`` (coordinates or attributes); shape (B,) each."""
    blocks = ds.sizes[analysis.BLOCK]
    start = analysis.parameter(ds, "protocol.average_start")
    end = analysis.parameter(ds, "protocol.duration")
    for name, p in (("protocol.average_start", start), ("protocol.duration", end)):
        if p.ndim or not np.isfinite(float(p)):
            raise ValueError(f"{name}: expected one value for the whole dataset (select a "
                             "single grid point of a swept time)")
    edges = np.linspace(float(start), float(end), blocks + 1)
    return edges[:-1], edges[1:]


def _quantities(ds: xr.Dataset, lo, hi) -> xr.Dataset:
    ex = analysis.exponents(ds, lo, hi)
    parts = [ex[["exponent_center", "exponent_wall"]],
             analysis.mass_flow_index(ds, lo, hi)[["I_MF"]],
             analysis.ilmf_window_ends(ds, lo, hi)]
    return xr.merge(parts, compat="override")


def block_series(ds: xr.Dataset, rho_min=None, rho_max=None) -> xr.Dataset:
    """The quantities of :data:`QUANTITIES` per block and for growing windows.

    Parameters
    ----------
    ds : xarray.Dataset
        Raw task dataset or cube (with the ``block`` dimension and the sums).
    rho_min, rho_max : float or xarray.DataArray, optional
        The rho window (m); default: that of the whole run (:func:`analysis.default_window`).

    Returns
    -------
    xarray.Dataset
        ``<q>_block`` (each block alone) and ``<q>_growing`` (blocks 0..b pooled) for every
        quantity q, dims (grid..., [profile], block); coordinates ``t_mid`` (s, the block's
        centre) and ``t_end`` (s, the end of the growing window).
    """
    if analysis.BLOCK not in ds.dims:
        raise ValueError("block_series: the dataset has no time blocks")
    lo, hi = analysis.resolve_window(ds, rho_min, rho_max)
    t0, t1 = block_times(ds)
    single, growing = [], []
    for b in range(ds.sizes[analysis.BLOCK]):
        single.append(_quantities(ds.isel({analysis.BLOCK: [b]}), lo, hi))
        growing.append(_quantities(ds.isel({analysis.BLOCK: slice(0, b + 1)}), lo, hi))
    block = xr.DataArray(np.arange(len(t0)), dims=analysis.BLOCK)
    one = xr.concat(single, dim=block)
    grow = xr.concat(growing, dim=block)
    out = xr.Dataset({f"{q}_block": one[q] for q in QUANTITIES})
    out.update({f"{q}_growing": grow[q] for q in QUANTITIES})
    return out.assign_coords(
        t_mid=(analysis.BLOCK, 0.5 * (t0 + t1), {"units": "s", "long_name":
                                                 "centre of the time block after opening"}),
        t_end=(analysis.BLOCK, t1, {"units": "s", "long_name":
                                    "end of the growing window after opening"}))


def halves(ds: xr.Dataset, rho_min=None, rho_max=None) -> tuple[xr.Dataset, xr.Dataset,
                                                                 tuple[float, float, float]]:
    """The quantities of :data:`QUANTITIES` over the first and the second half of the time
    blocks, each half pooled, over the same rho window (the whole run's default).

    With B blocks the first half is blocks 0..B//2-1, the second the rest. The halves do not
    overlap, so their difference in units of twice the whole window's batch-means error is
    the z-score of one against the other (for equal halves each half's error is sqrt(2)
    times the whole window's).

    Returns
    -------
    first, second : xarray.Dataset
        One variable per quantity, dims (grid..., [profile]).
    times : tuple of float
        Start, split and end of the averaging (s after the opening).
    """
    if analysis.BLOCK not in ds.dims or ds.sizes[analysis.BLOCK] < 2:
        raise ValueError("halves: the dataset needs at least two time blocks")
    lo, hi = analysis.resolve_window(ds, rho_min, rho_max)
    t0, t1 = block_times(ds)
    h = ds.sizes[analysis.BLOCK] // 2
    first = _quantities(ds.isel({analysis.BLOCK: slice(0, h)}), lo, hi)
    second = _quantities(ds.isel({analysis.BLOCK: slice(h, None)}), lo, hi)
    return first, second, (float(t0[0]), float(t1[h - 1]), float(t1[-1]))


def stationary_from(series: xr.DataArray, err: float) -> float:
    """The earliest block centre (s) from which every later block of a 1-D per-block series
    lies within ``err`` of the mean of those later blocks; NaN when none does."""
    v = np.asarray(series.values, float)
    t = np.asarray(series["t_mid"].values, float)
    for b in range(len(v) - 1):
        rest = v[b:]
        rest = rest[np.isfinite(rest)]
        if rest.size >= 2 and np.all(np.abs(rest - rest.mean()) <= err):
            return float(t[b])
    return float("nan")
