"""Janssen's law read off the settled bed's contact stress: the redirection coefficient K by
its definition, the wall friction the bed actually mobilises, and the Janssen length they
predict (docs/silos.md, "Janssen from the contact stress").

Janssen's slice of a bed in a cylinder of diameter D_s balances its weight against the change
of the mean vertical stress sigma_v and the wall's shear tau_w,

    d sigma_v / dd = rho_b g - (4 / D_s) tau_w,   tau_w = mu_mob sigma_w,   sigma_w = K sigma_v,

so sigma_v = rho_b g lambda (1 - exp(-d / lambda)) with lambda = D_s / (4 mu_mob K). The
classic prediction takes the wall friction fully mobilised, mu_mob = mu_w. The task files hold
every factor of it at the opening: sigma_v (the contact stress sigma_zz, :mod:`sim.stress`),
the wall's normal stress sigma_w, and the vertical friction the cylinder exerts (the sum of
the F_t,z of its contacts), so K = sigma_w / sigma_v and mu_mob = sum F_t,z / sum f_n are
measured, not fitted. Pure numpy: one case at a time (:mod:`workflow.analysis.silo` loops).
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .janssen import janssen_fit

#: contacts a height bin needs for its contact stress to enter the bed's averages
MIN_STRESS_CONTACTS = 20


class BedStress(NamedTuple):
    """One case's Janssen factors from the contact stress (:func:`bed_stress_measures`).

    ``K_wall`` (+ ``_err``): sigma_w / sigma_zz, the K of Janssen's slice balance;
    ``K_direct`` (+ ``_err``): sigma_rr / sigma_zz inside the bed (the cross-section's mean
    horizontal-radial over vertical stress); ``mu_mobilised`` (+ ``_err``): sum F_t,z / sum
    f_n of the cylinder's contacts, the vertical friction the wall exerts per unit of its
    normal force; ``ft_ratio``: sum |F_t| / sum f_n, the friction in any direction;
    ``length_predicted``: D_s / (4 mu_w K_wall) (m), Janssen's length with the friction fully
    mobilised; ``length_mobilised``: D_s / (4 mu_mobilised K_wall) (m), with the friction the
    wall exerts; ``vertical_sigma_inf``, ``vertical_length`` (+ ``_err``): Janssen's curve
    fitted to sigma_zz(d) (Pa, m; NaN with the fit's reason in ``vertical_note``); ``n``:
    bins averaged. Errors are standard errors from the scatter of the bins.
    """
    K_wall: float
    K_wall_err: float
    K_direct: float
    K_direct_err: float
    mu_mobilised: float
    mu_mobilised_err: float
    ft_ratio: float
    length_predicted: float
    length_mobilised: float
    vertical_sigma_inf: float
    vertical_sigma_inf_err: float
    vertical_length: float
    vertical_length_err: float
    vertical_note: str
    n: int


def _mean_err(x: np.ndarray) -> tuple[float, float]:
    if x.size == 0:
        return np.nan, np.nan
    if x.size == 1:
        return float(x[0]), np.nan
    return float(np.mean(x)), float(np.std(x, ddof=1) / math.sqrt(x.size))


def _ratio_of_sums(num: np.ndarray, den: np.ndarray) -> tuple[float, float]:
    """sum num / sum den, and its standard error from the bins' own ratios' scatter."""
    ok = den > 0
    if not np.any(ok) or np.sum(den[ok]) <= 0:
        return np.nan, np.nan
    value = float(np.sum(num[ok]) / np.sum(den[ok]))
    return value, _mean_err(num[ok] / den[ok])[1]


def bed_stress_measures(depth, use, sigma_zz, sigma_rr, sigma_w, stress_contacts, wall_fn,
                        wall_ft_z, wall_ft, silo_diameter: float, mu_wall: float) -> BedStress:
    """Janssen's factors of one settled bed from its profiles along the height.

    Parameters
    ----------
    depth : ndarray, shape (NH,)
        Depth of each height bin's middle below the settled surface (m).
    use : ndarray of bool, shape (NH,)
        The bins of Janssen's window (:func:`workflow.analysis.silo.janssen_bins` below the
        surface); of them, the averages take those with at least :data:`MIN_STRESS_CONTACTS`
        contacts in ``stress_contacts`` and sigma_zz > 0.
    sigma_zz, sigma_rr : ndarray, shape (NH,)
        Mean contact stress components (Pa, compression positive).
    sigma_w : ndarray, shape (NH,)
        Wall normal stress (Pa).
    stress_contacts : ndarray, shape (NH,)
        Contacts summed in the contact stress per bin.
    wall_fn, wall_ft_z, wall_ft : ndarray, shape (NH,)
        Per bin, the cylinder's contacts' sums of f_n, F_t,z (positive up) and |F_t| (N).
    silo_diameter : float
        D_s (m).
    mu_wall : float
        The wall's friction coefficient mu_w of the contact law (1).
    """
    arrays = [np.asarray(a, dtype=float) for a in
              (depth, sigma_zz, sigma_rr, sigma_w, stress_contacts, wall_fn, wall_ft_z, wall_ft)]
    d, szz, srr, sw, nc, fn, ftz, ft = arrays
    shape = d.shape
    for name, a in zip(("sigma_zz", "sigma_rr", "sigma_w", "stress_contacts", "wall_fn",
                        "wall_ft_z", "wall_ft"), arrays[1:]):
        if a.shape != shape:
            raise ValueError(f"{name}: expected the shape of depth {shape}, got {a.shape}")
    sel = np.asarray(use, dtype=bool) & np.isfinite(szz) & (szz > 0) & np.isfinite(sw) & (
        nc >= MIN_STRESS_CONTACTS)
    k_wall, k_wall_err = _mean_err(sw[sel] / szz[sel])
    k_dir, k_dir_err = _mean_err(srr[sel] / szz[sel])
    wall_ok = sel & np.isfinite(fn) & np.isfinite(ftz) & np.isfinite(ft)
    mu_mob, mu_err = _ratio_of_sums(ftz[wall_ok], fn[wall_ok])
    ratio, _ = _ratio_of_sums(ft[wall_ok], fn[wall_ok])
    with np.errstate(divide="ignore", invalid="ignore"):
        lam_pred = silo_diameter / (4.0 * mu_wall * k_wall) if mu_wall > 0 else np.inf
        lam_mob = (silo_diameter / (4.0 * mu_mob * k_wall)
                   if np.isfinite(mu_mob) and mu_mob > 0 else np.inf)
    fit = janssen_fit(d[sel], szz[sel], szz[sel] / np.sqrt(nc[sel]))
    return BedStress(k_wall, k_wall_err, k_dir, k_dir_err, mu_mob, mu_err, ratio,
                     float(lam_pred) if np.isfinite(k_wall) else np.nan,
                     float(lam_mob) if np.isfinite(k_wall) else np.nan,
                     fit.sigma_inf, fit.sigma_inf_err, fit.lambda_, fit.lambda_err, fit.note,
                     int(sel.sum()))
