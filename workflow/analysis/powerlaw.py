"""Power-law exponents of the centre and wall profiles, v ~ rho^-n, over a rho window (along
the dataset's profile coordinate, :func:`~.coordinate.profile_dim`: a silo's height)."""
from __future__ import annotations

import numpy as np
import xarray as xr

from .coordinate import profile_dim
from .params import BANDS, BLOCK
from .speeds import batch_standard_error, block_speed, has_raw, profiles
from .window import in_window, resolve_window


def fit_power_law(x: np.ndarray, y: np.ndarray, ey: np.ndarray | None = None
                  ) -> tuple[float, float]:
    """Weighted least squares of log y = c - n log x.

    Parameters
    ----------
    x, y : ndarray, shape (m,)
        Positions (m) and values (> 0); non-finite or non-positive entries are dropped.
    ey : ndarray, shape (m,), optional
        Standard errors of y; weights 1/(ey/y)^2 on log y.  Points with a usable error are
        fitted weighted when there are at least 2 of them, else all points unweighted.

    Returns
    -------
    n, n_err : float
        The exponent (positive for a decay y ~ x^-n) and its standard error from the fit
        covariance, scaled by the reduced chi-square when dof > 0 (NaN if unweighted and
        dof == 0).  NaN, NaN with fewer than 2 points.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    sig = np.ones_like(y)
    weighted = False
    if ey is not None:
        ey = np.asarray(ey, float)
        good = ok & np.isfinite(ey) & (ey > 0)
        if good.sum() >= 2:
            ok, sig, weighted = good, np.where(good, ey / np.where(y > 0, y, 1.0), 1.0), True
    if ok.sum() < 2:
        return np.nan, np.nan
    X, Y, w = np.log(x[ok]), np.log(y[ok]), 1.0 / sig[ok] ** 2
    A = np.column_stack([np.ones_like(X), X])
    cov = np.linalg.inv(A.T @ (A * w[:, None]))
    coef = cov @ (A.T @ (w * Y))
    dof = X.size - 2
    if dof > 0:
        cov = cov * float(np.sum(w * (Y - A @ coef) ** 2)) / dof
    elif not weighted:
        return float(-coef[1]), np.nan
    return float(-coef[1]), float(np.sqrt(cov[1, 1]))


def _fit_profile(rho: xr.DataArray, v: xr.DataArray, err: xr.DataArray, dim: str
                 ) -> tuple[xr.DataArray, xr.DataArray]:
    """Vectorised :func:`fit_power_law` along the profile coordinate ``dim`` over the
    grid."""
    return xr.apply_ufunc(fit_power_law, rho, v, err, input_core_dims=[[dim]] * 3,
                          output_core_dims=[[], []], vectorize=True)


def exponents(ds: xr.Dataset, rho_min=None, rho_max=None) -> xr.Dataset:
    """Power-law exponents of the centre and wall profiles, v ~ rho^-n, over a rho window.

    Parameters
    ----------
    ds : xarray.Dataset
        Raw or derived dataset.
    rho_min, rho_max : float or xarray.DataArray, optional
        Fit window (m); default :func:`default_window`.

    Returns
    -------
    xarray.Dataset
        ``exponent_center``, ``exponent_center_err``, ``exponent_wall``,
        ``exponent_wall_err`` (1), dims (grid...); n > 0 for a decay.  Weighted least squares
        on log v with weights from ``v_*_err``. The error is the batch-means error over the
        time blocks: the same fit on each block's profile alone, ``std(ddof=1)/sqrt(blocks)``.
        Without raw sums in 2 or more blocks it is the fit's covariance scaled by the reduced
        chi-square, which treats the rho bins as independent (they are not in a hopper: a
        block's whole profile moves together, and that error comes out 2-10 times smaller).
    """
    prof = profiles(ds)
    dim = profile_dim(ds)
    lo, hi = resolve_window(ds, rho_min, rho_max)
    mask = in_window(prof[dim], lo, hi)
    rho = prof[dim].astype(float)
    out = {}
    for band in BANDS:
        v = prof[f"v_{band}"].where(mask)
        err = prof.get(f"v_{band}_err", xr.full_like(v, np.nan))
        n, n_err = _fit_profile(rho, v, err, dim)
        # (with one block the batch means are undefined: skip the fits that would say so)
        if has_raw(ds, band) and ds[f"{band}_n"].sizes.get(BLOCK, 0) >= 2:
            # batch means: the exponent fitted in each time block alone (the same bins and
            # weights); the fit's own error treats the rho bins as independent, but a block's
            # whole profile moves together, and on hopper runs it is 2-10 times too small
            per_block, _ = _fit_profile(rho, block_speed(ds, band).where(mask), err, dim)
            se = batch_standard_error(per_block)
            n_err = xr.where(se.notnull(), se, n_err)
        where = "centre" if band == "center" else "wall"
        out[f"exponent_{band}"] = n.assign_attrs(
            units="1", long_name=f"power-law exponent n of the {where} profile, v ~ rho^-n",
            ancillary_variables=f"exponent_{band}_err")
        out[f"exponent_{band}_err"] = n_err.assign_attrs(
            units="1", long_name=f"standard error of exponent_{band} (batch means over the "
            "time blocks of the exponent fitted in each block; without 2 or more blocks, the "
            "weighted least-squares error scaled by the reduced chi-square)")
    return xr.Dataset(out)
