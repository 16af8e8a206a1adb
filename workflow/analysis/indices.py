"""The classic mass flow index I_MF over a rho window (with its regime flag and its
sensitivity to the window), and I_LMF near the orifice and at the top of the window.

All along the profile coordinate of the dataset (:func:`~.coordinate.profile_dim`: ``rho``
for a cone, ``height`` for a silo); ``rho_min``, ``rho_max`` are bounds on it (m)."""
from __future__ import annotations

import numpy as np
import xarray as xr

from .coordinate import profile_dim
from .params import BANDS, BLOCK
from .regime import Regime, flag_attributes
from .speeds import batch_standard_error, block_speed, has_raw, profiles
from .window import in_window, resolve_window

MASS_FLOW_THRESHOLD = 0.3  #: I_MF >= threshold -> mass flow (Ketterhagen et al.)
#: CF flag attributes of ``mass_flow`` (the codes of :class:`~.regime.Regime`)
MASS_FLOW_FLAGS = flag_attributes()


def _imf_blocks(ds: xr.Dataset, mask: xr.DataArray, dim: str) -> xr.DataArray | None:
    """Classic index per block (None without raw sums or blocks); ``dim``: the profile
    coordinate."""
    if not (has_raw(ds, "center") and has_raw(ds, "wall")) or BLOCK not in ds.dims:
        return None
    vc, vw = block_speed(ds, "center"), block_speed(ds, "wall")
    both = mask & vc.notnull() & vw.notnull()
    return vw.where(both).mean(dim) / vc.where(both).mean(dim)


def _imf_propagated(prof: xr.Dataset, both: xr.DataArray, index: xr.DataArray,
                    dim: str) -> xr.DataArray:
    """I_MF error from per-bin errors, bins and bands taken as independent:
    (δI/I)² = Σ_b (SE(<v_b>)/<v_b>)², SE(<v_b>) = sqrt(Σ_i e_{b,i}²) / n over the n bins of
    the window; NaN where a bin of the window has no error."""
    parts = []
    for band in BANDS:
        v, e = prof[f"v_{band}"].where(both), prof.get(f"v_{band}_err")
        if e is None:
            return xr.full_like(index, np.nan)
        count = both.sum(dim)
        mean = v.mean(dim)
        err = e.where(both)
        known = (err.notnull() == both).all(dim)        # every bin of the window has one
        se = (np.sqrt((err ** 2).sum(dim)) / count).where(known)
        parts.append((se / mean) ** 2)
    return np.abs(index) * np.sqrt(parts[0] + parts[1])


def mass_flow_flag(index: xr.DataArray) -> xr.DataArray:
    """Regime flag (:class:`~.regime.Regime`): mass flow (1, I_MF >= 0.3), funnel flow (0),
    undetermined (-1, NaN)."""
    flag = xr.where(index >= MASS_FLOW_THRESHOLD, int(Regime.MASS_FLOW),
                    int(Regime.FUNNEL_FLOW)).where(index.notnull(), int(Regime.UNDETERMINED))
    return flag.astype(np.int8).assign_attrs(
        long_name="flow regime from the classic mass flow index (I_MF >= 0.3: mass flow)",
        units="1", **MASS_FLOW_FLAGS)


def mass_flow_index(ds: xr.Dataset, rho_min=None, rho_max=None) -> xr.Dataset:
    """Classic mass flow index over a rho window.

    I_MF = (mean of v_w over the rho bins of the window) / (mean of v_c over the same bins),
    using the bins where both profiles are defined.

    Parameters
    ----------
    ds : xarray.Dataset
        Raw or derived dataset.
    rho_min, rho_max : float or xarray.DataArray, optional
        Window bounds (m); default :func:`default_window`.

    Returns
    -------
    xarray.Dataset
        ``I_MF``, ``I_MF_err`` (1) and ``mass_flow`` (flag), dims (grid...).  The error is
        the batch-means SE of the per-block index when raw sums are present (this keeps the
        correlation between the bands), else propagated from ``v_*_err``.
    """
    prof = profiles(ds)
    dim = profile_dim(ds)
    lo, hi = resolve_window(ds, rho_min, rho_max)
    mask = in_window(prof[dim], lo, hi)
    both = mask & prof["v_center"].notnull() & prof["v_wall"].notnull()
    index = prof["v_wall"].where(both).mean(dim) / prof["v_center"].where(both).mean(dim)
    per_block = _imf_blocks(ds, mask, dim)
    if per_block is not None:
        err, how = batch_standard_error(per_block), "batch means of the per-block index"
    else:
        err, how = (_imf_propagated(prof, both, index, dim),
                    "propagated from v_center/v_wall errors")
    return xr.Dataset({
        "I_MF": index.assign_attrs(units="1", long_name="mass flow index <v_wall>/<v_center> "
                                   "over the rho window", cell_methods="time: mean rho: mean"),
        "I_MF_err": err.assign_attrs(units="1", long_name=f"standard error of I_MF ({how})"),
        "mass_flow": mass_flow_flag(index),
    })


def imf_window_scan(ds: xr.Dataset, widths=None, positions=None) -> xr.DataArray:
    """I_MF for windows of several sizes and positions (the paper's sensitivity argument).

    Parameters
    ----------
    ds : xarray.Dataset
        Raw or derived dataset.
    widths : array_like, optional
        Window lengths along rho (m).  Default: 1/4, 1/2, 3/4 and 1 of the mean default
        window length.
    positions : array_like, optional
        Lower window edges rho_min (m).  Default: 6 positions from the mean default
        ``rho_min`` to the mean default ``rho_max`` minus the smallest width.

    Returns
    -------
    xarray.DataArray
        ``I_MF`` with dims (grid..., width, position); window [position, position + width].
        ``.max(["width", "position"]) - .min(...)`` is the spread the choice of window causes.
    """
    lo, hi = resolve_window(ds)
    length = float((hi - lo).mean())
    if widths is None:
        widths = length * np.array([0.25, 0.5, 0.75, 1.0])
    widths = np.atleast_1d(np.asarray(widths, dtype=float))
    if positions is None:
        positions = np.linspace(float(lo.mean()), float(hi.mean()) - widths.min(), 6)
    positions = np.atleast_1d(np.asarray(positions, dtype=float))
    prof = profiles(ds)
    dim = profile_dim(ds)
    w = xr.DataArray(widths, dims="width", coords={"width": widths})
    p = xr.DataArray(positions, dims="position", coords={"position": positions})
    both = in_window(prof[dim], p, p + w) & prof["v_center"].notnull() & prof["v_wall"].notnull()
    index = prof["v_wall"].where(both).mean(dim) / prof["v_center"].where(both).mean(dim)
    index = index.transpose(*[d for d in index.dims if d not in ("width", "position")],
                            "width", "position")
    index["width"].attrs.update(units="m", long_name="length of the rho window")
    index["position"].attrs.update(units="m", long_name="lower rho bound of the window")
    return index.rename("I_MF").assign_attrs(units="1", long_name="mass flow index for "
                                             "window [position, position + width]")


def window_ends(ilmf: xr.DataArray, bins: int = 3, dim: str | None = None
                ) -> tuple[xr.DataArray, xr.DataArray]:
    """Means of an I_LMF profile already cut to the window (NaN outside) over its first and
    its last ``bins`` defined bins along ``dim`` (default its profile coordinate,
    :func:`~.coordinate.profile_dim`)."""
    dim = dim or profile_dim(ilmf)
    rank = ilmf.notnull().cumsum(dim).where(ilmf.notnull())
    count = ilmf.notnull().sum(dim)
    return (ilmf.where(rank <= bins).mean(dim),
            ilmf.where(rank > count - bins).mean(dim))


def ilmf_window_ends(ds: xr.Dataset, rho_min=None, rho_max=None, bins: int = 3
                     ) -> xr.Dataset:
    """I_LMF near the orifice and at the top of the rho window: the means of I_LMF over the
    first and the last ``bins`` bins of the window where both profiles are defined.

    Returns
    -------
    xarray.Dataset
        ``I_LMF_low`` and ``I_LMF_top`` (1), dims (grid..., [profile]).
    """
    prof = profiles(ds)
    dim = profile_dim(ds)
    lo, hi = resolve_window(ds, rho_min, rho_max)
    low, top = window_ends(prof["I_LMF"].where(in_window(prof[dim], lo, hi)), bins, dim)
    where = f"mean over the first {bins} rho bins of the window"
    return xr.Dataset({
        "I_LMF_low": low.assign_attrs(units="1", long_name=f"I_LMF near the orifice ({where})"),
        "I_LMF_top": top.assign_attrs(units="1", long_name=f"I_LMF at the top of the window "
                                      f"(mean over the last {bins} rho bins of the window)"),
    })
