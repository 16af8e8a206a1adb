"""The design chart of a study over the wall angle and the wall friction: I_MF, the flow regime
read from the I_LMF(rho) profile, and Jenike's theoretical mass-flow boundary for cones.

Regime rule (:func:`ilmf_regime`, on the I_LMF profile over the rho window; thresholds are the
module constants; the codes are those of :class:`~.regime.Regime`):

* **funnel flow** (``Regime.FUNNEL_FLOW``): somewhere in the window the wall is nearly stagnant:
  the running mean of I_LMF over 3 consecutive bins drops below ``FUNNEL_ILMF`` = 0.3 (the
  threshold of the classic criterion, applied locally);
* **mass flow** (``Regime.MASS_FLOW``): the wall keeps up with the axis at the top of the window,
  ``I_LMF_top >= MASS_ILMF`` = 0.8, and I_LMF does not fall up the hopper
  (``I_LMF_top >= I_LMF_low - RISE_TOLERANCE``): the paper's "increasing with rho ... close to
  unity";
* **funnel-flow precursor** (``Regime.FUNNEL_FLOW_PRECURSOR``): neither: no stagnant wall, but a
  wall velocity that stays well below the axis velocity (the paper's D = 24R: flat near 0.65) or
  falls up the hopper;
* undetermined (``Regime.UNDETERMINED``): fewer than 3 bins with both profiles in the window.

Jenike's boundary (:func:`jenike_half_angle`) is the closed-form approximation of his radial
stress field result for conical hoppers (as reviewed by A. Drescher, Powder Technol. 73 (1992)
251-260, and given e.g. in D. Schulze, Powders and Bulk Solids (Springer, 2008)):

    theta_c = 90 deg - 1/2 arccos[(1 - sin delta) / (2 sin delta)]
              - 1/2 [phi_x + arcsin(sin phi_x / sin delta)]

with theta_c the largest half-angle (from the vertical) of a cone that discharges in mass flow,
phi_x = atan(mu_wall) the wall friction angle and delta the effective angle of internal
friction of the bulk solid. In the paper's angle alpha (from the horizontal) mass flow needs
``alpha > 90 deg - theta_c``.

The wall friction is the grid dimension ``wall.mu_d`` or ``wall.mu_s``; when the other one is
tied to it (``[grid.zip]``: a coordinate along that dimension), the chart's axis names both
values (:func:`friction_labels`) and Jenike's boundary takes the preferred one, ``wall.mu_d``
(:func:`jenike_friction`).
"""
from __future__ import annotations

import math

import numpy as np
import xarray as xr

from .. import analysis
from .regime import ILMF_REGIMES, Regime, flag_attributes
from .window import window_dataset

FUNNEL_ILMF = 0.3
MASS_ILMF = 0.8
RISE_TOLERANCE = 0.05
#: effective angle of internal friction assumed for Jenike's boundary, deg: a value typical of
#: DEM packings of frictional spheres (stated, not measured by hopperflow)
EFFECTIVE_FRICTION_DEG = 35.0
#: grid keys that hold the wall friction, in order of preference
WALL_FRICTION_KEYS = ("wall.mu_d", "wall.mu_s")


def _regime_1d(ilmf: np.ndarray, low: float, top: float) -> int:
    """The :class:`~.regime.Regime` code of one I_LMF profile (1-D, NaN outside the window)
    with its means ``low`` and ``top`` at the window's ends (module docstring)."""
    v = ilmf[np.isfinite(ilmf)]
    if v.size < 3 or not (np.isfinite(low) and np.isfinite(top)):
        return int(Regime.UNDETERMINED)
    running = np.convolve(v, np.ones(3) / 3, mode="valid")
    if running.min() < FUNNEL_ILMF:
        return int(Regime.FUNNEL_FLOW)
    if top >= MASS_ILMF and top >= low - RISE_TOLERANCE:
        return int(Regime.MASS_FLOW)
    return int(Regime.FUNNEL_FLOW_PRECURSOR)


def ilmf_regime(ds: xr.Dataset, rho_min=None, rho_max=None) -> xr.DataArray:
    """The flow regime of every grid point from its I_LMF(rho) over the window (module
    docstring), along the dataset's profile coordinate (a silo's height): the codes of
    :class:`~.regime.Regime` (int8), dims (grid..., [profile])."""
    prof = analysis.profiles(ds)
    dim = analysis.profile_dim(ds)
    lo, hi = analysis.resolve_window(ds, rho_min, rho_max)
    ilmf = prof["I_LMF"].where(analysis.in_window(prof[dim], lo, hi))
    low, top = analysis.window_ends(ilmf, dim=dim)
    reg = xr.apply_ufunc(_regime_1d, ilmf, low, top,
                         input_core_dims=[[dim], [], []], vectorize=True,
                         output_dtypes=[np.int8])
    return reg.astype(np.int8).rename("ilmf_regime").assign_attrs(
        long_name="flow regime from the I_LMF(rho) profile", units="1",
        **flag_attributes(ILMF_REGIMES))


def jenike_half_angle(mu_wall, delta_deg: float = EFFECTIVE_FRICTION_DEG):
    """Jenike's limiting half-angle theta_c (deg from the vertical) of a conical hopper in
    mass flow, for wall friction coefficient(s) ``mu_wall`` and the effective angle of
    internal friction ``delta_deg``; NaN where the wall friction angle exceeds delta (no
    mass flow at any angle)."""
    d = math.radians(delta_deg)
    phi = np.arctan(np.asarray(mu_wall, dtype=float))
    ratio = np.sin(phi) / math.sin(d)
    with np.errstate(invalid="ignore"):
        theta = 90.0 - 0.5 * math.degrees(math.acos((1 - math.sin(d)) / (2 * math.sin(d)))) \
            - 0.5 * np.degrees(phi + np.arcsin(np.where(ratio <= 1, ratio, np.nan)))
    return np.where(theta > 0, theta, np.nan)


def wall_friction_key(ds: xr.Dataset) -> str | None:
    """The grid dimension that holds the wall friction, or None."""
    return next((k for k in WALL_FRICTION_KEYS if k in ds.dims), None)


def tied_friction(ds: xr.Dataset, key: str) -> str | None:
    """The other wall-friction key tied to the dimension ``key`` (``[grid.zip]``): a
    coordinate along ``key`` alone; None when there is none."""
    return next((k for k in WALL_FRICTION_KEYS
                 if k != key and k in ds.coords and ds[k].dims == (key,)), None)


def friction_symbol(name: str) -> str:
    """``"wall.mu_s"`` -> ``"μ_s"``."""
    return name.split(".")[-1].replace("mu_", "μ_")


def friction_labels(ds: xr.Dataset, key: str) -> list[str]:
    """One label per value along the dimension ``key``: ``"μ_s = 0.4"``, and with a tied
    wall friction ``"μ_s = 0.4, μ_d = 0.3"``."""
    tied = tied_friction(ds, key)
    names = [key] + ([tied] if tied else [])
    return [", ".join(f"{friction_symbol(n)} = {float(ds[n].values[i]):g}" for n in names)
            for i in range(ds.sizes[key])]


def jenike_friction(ds: xr.Dataset, key: str, values) -> np.ndarray:
    """The wall friction coefficient Jenike's boundary takes at ``values`` along the axis
    ``key``: the values themselves, or, where the preferred key of
    :data:`WALL_FRICTION_KEYS` is tied to ``key``, that one interpolated between the grid
    points."""
    values = np.asarray(values, dtype=float)
    tied = tied_friction(ds, key)
    if tied is None or WALL_FRICTION_KEYS.index(tied) > WALL_FRICTION_KEYS.index(key):
        return values
    x, y = ds[key].values.astype(float), ds[tied].values.astype(float)
    order = np.argsort(x)
    return np.interp(values, x[order], y[order])


def chart_data(cube: xr.Dataset, windows: dict | None = None,
               profile: str = analysis.PROFILES[0]) -> xr.Dataset:
    """Everything the design chart shows, on (alpha, <wall friction key>, window).

    Parameters
    ----------
    cube : xarray.Dataset
        A raw cube with the grid dimensions ``alpha`` and a wall-friction key.
    windows : dict, optional
        Window name -> (rho_min, rho_max) in m, floats or DataArrays; default: the default
        window ``"default"`` and its lower and upper halves ``"lower half"``, ``"upper half"``.
    profile : str
        Profile definition (the paper's ``"grid"`` by default).

    Returns
    -------
    xarray.Dataset
        ``I_MF``, ``I_MF_err`` (dims ..., window), ``ilmf_regime``, ``flow_rate``,
        ``fit_rho_min``/``fit_rho_max`` per window (a silo's ``fit_height_min``, ...), other
        grid dims at their first value; a wall friction tied to the key stays a coordinate
        along it; the cube's attribute ``hopper.shape``.
    """
    key = wall_friction_key(cube)
    if "alpha" not in cube.dims or key is None:
        raise ValueError("design chart: the grid needs alpha and a wall friction key "
                         f"({' or '.join(WALL_FRICTION_KEYS)})")
    lo, hi = analysis.resolve_window(cube)
    mid = 0.5 * (lo + hi)
    windows = windows or {"default": (lo, hi), "lower half": (lo, mid), "upper half": (mid, hi)}
    parts = []
    for name, (a, b) in windows.items():
        imf = analysis.mass_flow_index(cube, a, b)
        win = window_dataset(*analysis.resolve_window(cube, a, b),
                                      dim=analysis.profile_dim(cube))
        parts.append(xr.merge([imf[["I_MF", "I_MF_err"]], win]).expand_dims(window=[name]))
    out = xr.concat(parts, dim="window")
    out["ilmf_regime"] = ilmf_regime(cube)
    out["flow_rate"] = analysis.flow_rate(cube)["flow_rate"]
    if analysis.PROFILE in out.dims:
        out = out.sel({analysis.PROFILE: profile})
    for dim in [d for d in analysis.grid_dims(out) if d not in ("alpha", key, "window")]:
        out = out.isel({dim: 0})
    return out.assign_attrs({analysis.coordinate.SHAPE_KEY: analysis.coordinate.shape(cube)})
