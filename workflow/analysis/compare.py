"""Two profiles compared bin by bin with their standard errors: the z-scores and how many bins
agree within k sigma. The one definition of the benchmarks (``benchmarks/converge.py``: a run
against the reference integrator; ``benchmarks/peer_profiles.py``: an engine against another).
"""
from __future__ import annotations

import numpy as np

__all__ = ["SIGMAS", "z_scores", "compare_bins"]

#: the k of the "within k sigma" counts :func:`compare_bins` reports
SIGMAS = (1, 2)


def z_scores(a, err_a, b, err_b) -> np.ndarray:
    """z = (a - b) / sqrt(err_a**2 + err_b**2), bin by bin, the errors taken as independent.

    Parameters
    ----------
    a, b : array_like, shape (n,)
        The two profiles' values in the same bins (any unit, the same for both).
    err_a, err_b : array_like, shape (n,)
        Their standard errors (the unit of the values), >= 0.

    Returns
    -------
    ndarray, shape (n,)
        z (1); NaN where a value or an error is not finite or both errors are 0 (the bin is
        not compared).
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ea, eb = np.asarray(err_a, dtype=float), np.asarray(err_b, dtype=float)
    usable = np.isfinite(a) & np.isfinite(b) & np.isfinite(ea) & np.isfinite(eb) & (ea + eb > 0)
    combined = np.sqrt(ea ** 2 + eb ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(usable, (a - b) / np.where(usable, combined, 1.0), np.nan)


def compare_bins(a, err_a, b, err_b) -> dict:
    """Profile ``a`` against profile ``b`` over the bins where both can be compared.

    "Within k sigma" means |z| <= k, z as in :func:`z_scores`.

    Parameters
    ----------
    a, err_a, b, err_b : array_like, shape (n,)
        As in :func:`z_scores`.

    Returns
    -------
    dict
        ``z``: ndarray (n,), the z-scores (NaN in the bins not compared); ``bins``: int, the
        bins compared (m); ``within_<k>sigma`` for each k of :data:`SIGMAS` (``within_1sigma``,
        ``within_2sigma``): int, the bins with |z| <= k; ``chi2``: float, the sum of z**2;
        ``chi2_per_bin``: float, its mean; ``max_abs_z``: float, the largest |z|. The floats
        are NaN when m = 0.
    """
    z = z_scores(a, err_a, b, err_b)
    used = z[np.isfinite(z)]
    out = {"z": z, "bins": int(used.size)}
    out.update({f"within_{k}sigma": int(np.sum(np.abs(used) <= k)) for k in SIGMAS})
    some = used.size > 0
    out["chi2"] = float(np.sum(used ** 2)) if some else float("nan")
    out["chi2_per_bin"] = float(np.mean(used ** 2)) if some else float("nan")
    out["max_abs_z"] = float(np.max(np.abs(used))) if some else float("nan")
    return out
