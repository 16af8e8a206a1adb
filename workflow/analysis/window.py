"""The rho window of I_MF and the exponent fits: the default (clear of the orifice, of the
free surface and of the dilute part of the bed), the reason a case has none, the window
actually used, and its mask and variables.

The window is on the profile coordinate of the dataset (:func:`~.coordinate.profile_dim`:
``rho`` for a cone, ``height`` for a silo), and its variables carry that name
(:func:`window_names`: ``fit_rho_min`` or ``fit_height_min``, ...). The bounds ``rho_min`` and
``rho_max`` of the functions are on that coordinate (m) whatever its name.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np
import xarray as xr

from .coordinate import PROFILE_DIMS, coordinate_name, profile_dim
from .density import solid_fraction
from .params import BANDS, BLOCK, PROFILE, bin_width, orifice_distance
from .speeds import raw_sums, has_raw

WINDOW_SKIP_BINS = 3  #: default window starts this many rho bins above the orifice rim
WINDOW_TOP_FRACTION = 0.8  #: default window ends at this fraction of the covered rho range
COVERAGE_FRACTION = 0.5  #: a rho bin is covered if both bands have data in this many blocks
DENSE_FRACTION = 0.5  #: the dense bed ends below this fraction of its dense solid fraction
DENSE_REFERENCE_PART = 0.5  #: the dense value: median over this lower part of the range
DILUTE_SOLID_FRACTION = 0.3  #: a bed whose dense value is below this solid fraction is dilute
MIN_WINDOW_BINS = 4  #: fewer dense rho bins above rho_min: no window, NaN and a note
#: why a case has no default window (the same name for both shapes)
WINDOW_NOTE = "window_note"


class WindowNames(NamedTuple):
    """The names of a window's variables along one profile coordinate."""

    lo: str         #: ``fit_<dim>_min``: the lower bound (m)
    hi: str         #: ``fit_<dim>_max``: the upper bound (m)
    dense: str      #: ``dense_<dim>_max``: the top of the dense bed (m)


def window_names(dim: str) -> WindowNames:
    """The names of the window's variables along the profile coordinate ``dim``
    (``"rho"``: ``fit_rho_min``, ``fit_rho_max``, ``dense_rho_max``; ``"height"``:
    ``fit_height_min``, ...)."""
    return WindowNames(*(coordinate_name(t, dim)
                         for t in ("fit_{}_min", "fit_{}_max", "dense_{}_max")))


#: the variables of the window in a derived dataset, of either shape
WINDOW_VARIABLES = tuple(n for dim in PROFILE_DIMS.values()
                         for n in window_names(dim)) + (WINDOW_NOTE,)


def _coverage(ds: xr.Dataset) -> xr.DataArray:
    """Bins where both bands have data in at least half of the blocks (bool, (grid..., rho))."""
    ok = None
    for band in BANDS:
        if has_raw(ds, band):
            n = raw_sums(ds, band)[0]
            have = ((n > 0).mean(BLOCK) >= COVERAGE_FRACTION) if BLOCK in n.dims else n > 0
        elif f"n_{band}" in ds:
            have = ds[f"n_{band}"].fillna(0) > 0
        else:
            have = ds[f"v_{band}"].notnull()
        ok = have if ok is None else ok & have
    return ok


def _dense_top(ds: xr.Dataset, rho_min: xr.DataArray, covered_top: xr.DataArray
               ) -> tuple[xr.DataArray, xr.DataArray, xr.DataArray]:
    """The top of the dense bed and the dense values of its axis and wall regions, dims
    (grid...).

    Returns
    -------
    top : xarray.DataArray
        Centre (m) of the last rho bin, going up from ``rho_min``, before the solid fraction of
        the axis or of the wall region falls below :data:`DENSE_FRACTION` of its dense value
        (a region without volume in a bin, NaN, does not end it); NaN where the first bin is
        already below, +inf where the solid fraction is unknown.
    dense_center, dense_wall : xarray.DataArray
        Each region's dense solid fraction (1): its median over the bins from ``rho_min`` up
        to :data:`DENSE_REFERENCE_PART` of the way to ``covered_top`` (m; the highest over the
        profile definitions). NaN, both, where either is unknown.
    """
    frac = solid_fraction(ds)
    if frac is None:
        return xr.DataArray(np.inf), xr.DataArray(np.nan), xr.DataArray(np.nan)
    dim = profile_dim(ds)
    rho = ds[dim].astype(float)
    if PROFILE in covered_top.dims:
        covered_top = covered_top.max(PROFILE)
    above = rho >= rho_min
    lower = above & (rho <= rho_min + DENSE_REFERENCE_PART * (covered_top - rho_min))
    dense, refs = True, []
    for region in BANDS:
        nu = frac[f"solid_fraction_{region}"]
        refs.append(nu.where(lower).median(dim))
        # a bin whose region holds no grain centre (NaN: near the orifice of a steep cone the
        # wall's columns are narrower than a grain) is unknown, not thin
        dense = dense & ~(nu < DENSE_FRACTION * refs[-1])
    run = above & ((above & ~dense).cumsum(dim) == 0)
    known = refs[0].notnull() & refs[1].notnull()
    top = xr.where(known, rho.where(run).max(dim), np.inf)
    return top, refs[0].where(known), refs[1].where(known)


def _note(has_data: bool, dense_center: float, dense_wall: float, bins: int,
          dim: str = "rho") -> str:
    """The reason a case has no default window: a region's dense value (1) is dilute, or
    the dense bed gives fewer than :data:`MIN_WINDOW_BINS` ``bins`` (bins of the profile
    coordinate ``dim``); "" where it has one, where the dense values are unknown (NaN) and
    where the case has no samples at all (a missing task)."""
    if not has_data or not np.isfinite(dense_center):
        return ""
    # the thinner region; the axis where both are the same to round-off
    region, dense = (("wall", dense_wall) if dense_wall < dense_center * (1 - 1e-9)
                     else ("axis", dense_center))
    if dense < DILUTE_SOLID_FRACTION:
        return (f"dilute: no dense window ({region} solid fraction {dense:.2f} < "
                f"{DILUTE_SOLID_FRACTION:g})")
    if bins < MIN_WINDOW_BINS:
        return f"dense bed too shallow: {bins} {dim} bins (< {MIN_WINDOW_BINS})"
    return ""


def dense_window(ds: xr.Dataset) -> xr.Dataset:
    """The default rho window (the rules: :func:`default_window`), the top of the dense bed
    and the reason a case has no window.

    Parameters
    ----------
    ds : xarray.Dataset
        Raw dataset or cube (or derived profiles, for the coverage rule alone).

    Returns
    -------
    xarray.Dataset
        Named after the profile coordinate (:func:`window_names`; here a cone's):
        ``fit_rho_min`` (m, dims (grid...)), ``fit_rho_max`` (m, dims (grid..., [profile]);
        NaN where the case has no window), ``dense_rho_max`` (m, dims (grid...): the top of the
        dense bed; NaN where unknown, below ``rho_min`` or the bed is dilute) and
        ``window_note`` (str, dims (grid...): ``""`` where the case has a window, else
        ``"dilute: no dense window (axis solid fraction 0.03 < 0.3)"`` or ``"dense bed too
        shallow: 2 rho bins (< 4)"``).
    """
    dim = profile_dim(ds)
    names = window_names(dim)
    width = bin_width(ds, dim)
    covered = _coverage(ds)
    rho = ds[dim].astype(float)
    first = rho.where(covered).min(dim) - 0.5 * width
    if PROFILE in first.dims:                   # one start for both profile definitions
        first = first.min(PROFILE)
    rho_o = orifice_distance(ds)
    rho_o = xr.where(rho_o.notnull(), rho_o, first)
    rho_min = rho_o + WINDOW_SKIP_BINS * width
    covered_top = rho.where(covered).max(dim)
    top, dense_center, dense_wall = _dense_top(ds, rho_min, covered_top)
    rho_max = np.minimum(WINDOW_TOP_FRACTION * covered_top, top)
    bins = in_window(rho, rho_min, top).sum(dim)          # the dense bins above rho_min
    has_data = covered.any(dim)
    if PROFILE in has_data.dims:
        has_data = has_data.any(PROFILE)
    with np.errstate(invalid="ignore"):          # (NaN dense values: no solid fraction)
        note = xr.apply_ufunc(np.vectorize(lambda *a: _note(*a, dim=dim), otypes=[object]),
                              has_data, dense_center, dense_wall, bins)
    top = top.where(~(np.minimum(dense_center, dense_wall) < DILUTE_SOLID_FRACTION))
    rho_max = rho_max.transpose(*[d for d in covered.dims if d in rho_max.dims])
    order = [*rho_min.dims, *[d for d in covered.dims if d not in rho_min.dims]]
    top, note = (v.transpose(*[d for d in order if d in v.dims]) for v in (top, note))
    return xr.Dataset({
        names.lo: rho_min, names.hi: rho_max.where(note == ""),
        names.dense: top.where(np.isfinite(top)).assign_attrs(
            units="m", long_name="top of the dense bed: the last rho bin above fit_rho_min "
            "before the solid fraction falls below half its dense value"),
        WINDOW_NOTE: note.astype(str).assign_attrs(
            long_name="why the case has no default rho window ('' where it has one)"),
    })


def default_window(ds: xr.Dataset) -> tuple[xr.DataArray, xr.DataArray]:
    """Default rho window (m) for I_MF and the exponent fits.

    * ``rho_min = rho_o + 3 * (rho bin width)`` (:data:`WINDOW_SKIP_BINS`) with
      ``rho_o = (D R / 2) / cos(alpha)`` (m), clear of the orifice; where D or alpha is
      unknown, 3 bins above the first covered bin.
    * ``rho_max`` (m) = the lower of

      - ``0.8 * (largest rho covered by both profiles in at least half of the blocks)``
        (:data:`WINDOW_TOP_FRACTION`, :data:`COVERAGE_FRACTION`), clear of the free surface;
      - the top of the dense bed: the centre of the last rho bin, going up from ``rho_min``,
        before the time-averaged solid fraction (1, :func:`analysis.solid_fraction`: samples x
        mean grain volume / (snapshots x the region's volume in m3)) of the axis or of the
        wall region falls below 0.5 (:data:`DENSE_FRACTION`) of its dense value, the median
        over the lower half (:data:`DENSE_REFERENCE_PART`) of the bins from ``rho_min`` to the
        largest covered rho. Without the counts or the sampling parameters for a solid
        fraction, the first rule alone.

    * None (``rho_max`` NaN, so NaN exponents, I_MF and I_LMF at the window's ends) where the
      dense value of the axis or of the wall region is below a solid fraction of 0.3
      (:data:`DILUTE_SOLID_FRACTION`), or where the dense bed holds fewer than 4 rho bins
      from ``rho_min`` up (:data:`MIN_WINDOW_BINS`). The reason is the ``window_note`` of
      :func:`dense_window`. (A window that the first rule alone makes short stays as it was.)

    Returns
    -------
    rho_min, rho_max : xarray.DataArray
        In m along the profile coordinate, broadcast over the grid dimensions (rho_max also
        over ``profile``).
    """
    w = dense_window(ds)
    names = window_names(profile_dim(ds))
    return w[names.lo], w[names.hi]


def _stored_or_default(ds: xr.Dataset) -> xr.Dataset:
    """The default window: the stored one of a dataset carrying ``fit_<dim>_min`` /
    ``fit_<dim>_max`` (from :func:`derive`) and no raw sums, else :func:`dense_window`."""
    names = window_names(profile_dim(ds))
    if not has_raw(ds, "center") and names.lo in ds and names.hi in ds:
        return ds[[v for v in (*names, WINDOW_NOTE) if v in ds]]
    return dense_window(ds)


def _resolved(default: xr.Dataset | None, names: WindowNames, rho_min, rho_max
              ) -> tuple[xr.DataArray, xr.DataArray]:
    """Given bounds (m) where given, else those of the ``default`` window (its variables
    ``names``)."""
    rho_min = default[names.lo] if rho_min is None else rho_min
    rho_max = default[names.hi] if rho_max is None else rho_max
    return xr.DataArray(rho_min).astype(float), xr.DataArray(rho_max).astype(float)


def resolve_window(ds: xr.Dataset, rho_min=None, rho_max=None
                   ) -> tuple[xr.DataArray, xr.DataArray]:
    """A window of your own, the other half of the window API beside :func:`default_window`:
    the given bounds (m along the profile coordinate, float or DataArray), a bound left
    ``None`` taking the default window's (the stored one of a derived cube, else
    :func:`default_window`'s). Returns ``(rho_min, rho_max)`` as DataArrays."""
    given = rho_min is not None and rho_max is not None
    return _resolved(None if given else _stored_or_default(ds), window_names(profile_dim(ds)),
                     rho_min, rho_max)


def window_variables(ds: xr.Dataset, rho_min=None, rho_max=None) -> xr.Dataset:
    """The window of :func:`resolve_window` as the variables of :func:`window_names` (a cone's
    named here): ``fit_rho_min``, ``fit_rho_max`` (m), and where the dataset gives them
    ``dense_rho_max`` (m) and ``window_note`` (str, dims (grid...)). The note belongs to the
    default top: it is ``""`` everywhere when ``rho_max`` is given."""
    dim = profile_dim(ds)
    names = window_names(dim)
    default = _stored_or_default(ds)
    out = window_dataset(*_resolved(default, names, rho_min, rho_max), dim=dim)
    for name in (names.dense, WINDOW_NOTE):
        if name in default:
            out[name] = default[name]
    if rho_max is not None and WINDOW_NOTE in out:
        out[WINDOW_NOTE] = xr.full_like(out[WINDOW_NOTE], "")
    return out


def window_dataset(rho_min: xr.DataArray, rho_max: xr.DataArray, dim: str = "rho"
                   ) -> xr.Dataset:
    """The window as CF-annotated variables ``fit_<dim>_min``, ``fit_<dim>_max`` (m) of the
    profile coordinate ``dim`` (:func:`window_names`)."""
    names = window_names(dim)
    return xr.Dataset({
        names.lo: rho_min.assign_attrs(units="m", long_name="lower rho bound of the "
                                       "averaging / fit window"),
        names.hi: rho_max.assign_attrs(units="m", long_name="upper rho bound of the "
                                       "averaging / fit window"),
    })


def in_window(rho: xr.DataArray, rho_min, rho_max) -> xr.DataArray:
    """Boolean mask of the bins of a profile coordinate ``rho`` (``rho`` or ``height``,
    m) with rho_min <= rho <= rho_max."""
    return (rho >= rho_min) & (rho <= rho_max)
