"""Analysis of hopper-discharge datasets: profiles, indices, power-law fits, flow rates.

Pure functions on :mod:`xarray` objects (numpy / scipy only).  Every function accepts either a
*raw* dataset (the sums and counts of ``docs/dataset.md``: ``center_n``, ``center_sum_v``,
``wall_n``, ``wall_sum_v``, ``field_n``, ``field_sum_v``, ``discharged_mass``) or a dataset on
which :func:`derive` already ran, with any number of extra grid dimensions (``D``, ``alpha``,
``replica``, ``contact.mu_s`` ...).  Raw variables are used when present, so that windows and
errors are recomputed exactly from the sums.

Conventions (see the README, section Analysis):

* Two definitions of the profiles, side by side along a dimension ``profile``:
  ``"grid"`` (the paper's, the default in tables and figures): the (rho, phi) grid of
  ``grid_n`` / ``grid_sum_v``, each cell averaged with its neighbouring cells (3 x 3, cells
  beyond the grid count as empty); v_c(rho) is the axis column (phi column 0), v_w(rho) the
  wall column (the last); ``"band"``: the fixed-width centre and wall bands (``center_*``,
  ``wall_*``). A dataset without the grid sums has the band definition only.
* v_c(rho), v_w(rho): modulus of the time-averaged velocity vector, mean component = sum over
  blocks of ``sum_v`` / sum over blocks of ``n`` (the paper's "modulus of the average
  velocity"); :func:`mean_speed_view` gives the mean speed <|v|> instead.
* Errors of time averages: batch means over the ``block`` dimension (the modulus per block,
  SE = std(ddof=1) / sqrt(number of blocks with data); NaN with fewer than 2 such blocks).
* Default rho window (for I_MF and the exponents), see :func:`default_window`:
  ``rho_min = rho_o + 3 * bin width`` with ``rho_o = (D R / 2) / cos(alpha)`` the distance from
  the vertex to the orifice rim, ``rho_max = 0.8 * (largest rho where both bands have data in at
  least half of the blocks)``.  Every function takes ``rho_min`` / ``rho_max`` (m) to override.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import xarray as xr
from scipy import optimize

BLOCK = "block"
COMPONENT = "component"
BANDS = ("center", "wall")
PHI = "phi_frac"
PROFILE = "profile"
#: profile definitions, the paper's first (the default in tables and figures)
PROFILES = ("grid", "band")
#: dimensions that are bins, frames or series, not grid parameters
INTERNAL_DIMS = frozenset({"block", "rho", "r", "z", "component", "time", "nv", "phi_frac",
                           "grain", "xyz", "profile"})

DEFAULT_RADIUS = 0.005  #: m, mean grain radius when the attribute is missing
DEFAULT_DENSITY = 8000.0  #: kg m-3, grain density when the attribute is missing
BULK_FRACTION = 0.6  #: bulk density = BULK_FRACTION * grain density (Beverloo)
GRAVITY = 10.0  #: m s-2
MASS_FLOW_THRESHOLD = 0.3  #: I_MF >= threshold -> mass flow (Ketterhagen et al.)
WINDOW_SKIP_BINS = 3  #: default window starts this many rho bins above the orifice rim
WINDOW_TOP_FRACTION = 0.8  #: default window ends at this fraction of the covered rho range
COVERAGE_FRACTION = 0.5  #: a rho bin is covered if both bands have data in this many blocks
DEFAULT_FLOW_BLOCKS = 10  #: batches for the flow-rate error when there is no block dimension
#: s: no grain discharged during the last CLOG_TIME of a run means the flow stopped (a clog;
#: a flowing 20000-grain hopper at D = 8R loses ~500 grains per second)
CLOG_TIME = 0.5

MASS_FLOW_FLAGS = {"flag_values": np.array([-1, 0, 1], dtype=np.int8),
                   "flag_meanings": "undetermined funnel_flow mass_flow"}

DERIVED_VARIABLES = (
    "v_center", "v_center_err", "n_center", "v_wall", "v_wall_err", "n_wall",
    "I_LMF", "I_LMF_err", "speed_field", "n_field", "fit_rho_min", "fit_rho_max",
    "I_MF", "I_MF_err", "mass_flow", "exponent_center", "exponent_center_err",
    "exponent_wall", "exponent_wall_err", "flow_rate", "flow_rate_err", "I_LMF_low",
    "I_LMF_top", "wall_mobilised_friction", "wall_sliding_fraction", "wall_contacts",
    "flow_stopped_at",
)


# --------------------------------------------------------------------------- parameters
def grid_dims(ds: xr.Dataset | xr.DataArray) -> list[str]:
    """Names of the grid (parameter) dimensions of `ds`, in order: every dimension that is
    not a bin, frame, block or time dimension (``D``, ``alpha``, ``replica``, ...)."""
    return [d for d in ds.dims if d not in INTERNAL_DIMS]


def parameter(ds: xr.Dataset, key: str, default: float = np.nan,
              coord: str | None = None) -> xr.DataArray:
    """A task parameter as a DataArray that broadcasts against the grid.

    Looks for a coordinate named `coord` or `key` (a swept parameter), then for a global
    attribute `key` or `coord` (a fixed parameter), then falls back to `default`.

    Parameters
    ----------
    ds : xarray.Dataset
    key : str
        Dotted parameter name, e.g. ``"grains.radius"`` or ``"hopper.D"``.
    default : float
        Value when the parameter is nowhere to be found.
    coord : str, optional
        Short coordinate name, e.g. ``"D"`` for ``"hopper.D"``.

    Returns
    -------
    xarray.DataArray
        Scalar, or 1-D along the swept dimension, dtype float.
    """
    for name in (coord, key):
        if name and name in ds.coords:
            return ds.coords[name].astype(float)
    for name in (key, coord):
        if name and name in ds.attrs:
            return xr.DataArray(float(np.asarray(ds.attrs[name]).ravel()[0]))
    return xr.DataArray(float(default))


def orifice_distance(ds: xr.Dataset) -> xr.DataArray:
    """Distance rho_o from the cone vertex to the orifice rim, ``(D R / 2) / cos(alpha)`` (m).

    D comes from the coordinate ``D`` (units of R) or the attribute ``hopper.D``; alpha
    (degrees) from ``alpha`` / ``hopper.alpha``; R from ``grains.radius`` (default 5 mm).
    NaN where D or alpha is unknown.
    """
    radius = parameter(ds, "grains.radius", DEFAULT_RADIUS)
    diameter = parameter(ds, "hopper.D", coord="D")
    alpha = parameter(ds, "hopper.alpha", coord="alpha")
    return diameter * radius / 2.0 / np.cos(np.deg2rad(alpha))


def bin_width(ds: xr.Dataset, dim: str = "rho") -> float:
    """Width of the bins along `dim` (m): from ``<dim>_bnds`` when present, else the median
    spacing of the centres."""
    bounds = f"{dim}_bnds"
    if bounds in ds.variables:
        edges = np.asarray(ds[bounds].values, dtype=float)
        widths = np.abs(edges[..., 1] - edges[..., 0])
    else:
        widths = np.diff(np.asarray(ds[dim].values, dtype=float))
    widths = widths[np.isfinite(widths)]
    return float(np.median(widths)) if widths.size else np.nan


def _edges(ds: xr.Dataset, dim: str) -> np.ndarray:
    """Bin edges along `dim` (m), from ``<dim>_bnds`` or from the midpoints of the centres."""
    bounds = f"{dim}_bnds"
    if bounds in ds.variables:
        b = np.asarray(ds[bounds].values, dtype=float)
        return np.append(b[:, 0], b[-1, 1])
    c = np.asarray(ds[dim].values, dtype=float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[2 * c[0] - mid[0]], mid, [2 * c[-1] - mid[-1]]])


# --------------------------------------------------------------------------- band speeds
def has_raw(ds: xr.Dataset, band: str) -> bool:
    """True when the sums and counts of `band` (``center``, ``wall`` or ``field``) exist."""
    return f"{band}_n" in ds and f"{band}_sum_v" in ds


def _modulus(sum_v: xr.DataArray, n: xr.DataArray) -> xr.DataArray:
    """|sum_v / n| over ``component``; NaN where n == 0."""
    mean = sum_v / n.where(n > 0)
    return np.sqrt((mean ** 2).sum(COMPONENT, skipna=False))


def grid_column_sums(ds: xr.Dataset, band: str) -> tuple[xr.DataArray, xr.DataArray]:
    """The paper's profile sums from the (rho, phi) grid: counts (grid..., block, rho) and
    velocity sums (..., component) of the axis column (``band = "center"``) or the wall column
    (``"wall"``), each cell pooled with its neighbouring cells (3 x 3 in rho and phi)."""
    n, s = ds["grid_n"].fillna(0), ds["grid_sum_v"].fillna(0)
    column = 0 if band == "center" else -1
    pick = {PHI: column}
    return (neighbour_sum(n, ("rho", PHI)).isel(pick, drop=True),
            neighbour_sum(s, ("rho", PHI)).isel(pick, drop=True))


def profile_definitions(ds: xr.Dataset) -> list[str]:
    """The profile definitions ``ds`` can give, in :data:`PROFILES` order."""
    have = {"grid": "grid_n" in ds and "grid_sum_v" in ds and PHI in ds.dims,
            "band": has_raw(ds, "center") and has_raw(ds, "wall")}
    return [p for p in PROFILES if have[p]]


def _raw(ds: xr.Dataset, band: str) -> tuple[xr.DataArray, xr.DataArray]:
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
    n, s = _raw(ds, band)
    return _modulus(s, n)


def _batch_se(per_block: xr.DataArray) -> xr.DataArray:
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
    n, s = _raw(ds, band)
    total_n = n.sum(BLOCK) if BLOCK in n.dims else n
    total_s = s.sum(BLOCK) if BLOCK in s.dims else s
    speed = _modulus(total_s, total_n)
    err = _batch_se(_modulus(s, n)) if BLOCK in n.dims else xr.full_like(speed, np.nan)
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


# --------------------------------------------------------------------------- speed field
def _box3(a: np.ndarray) -> np.ndarray:
    """Sum over each cell and its 8 neighbours on the last two axes (zero outside)."""
    p = np.pad(a, [(0, 0)] * (a.ndim - 2) + [(1, 1), (1, 1)])
    nr, nz = a.shape[-2:]
    return sum(p[..., i:i + nr, j:j + nz] for i in range(3) for j in range(3))


def neighbour_sum(da: xr.DataArray, dims: tuple[str, str] = ("r", "z")) -> xr.DataArray:
    """3x3 neighbourhood sum on `dims` (cells beyond the grid count as empty)."""
    return xr.apply_ufunc(_box3, da, input_core_dims=[list(dims)],
                          output_core_dims=[list(dims)])


def speed_field(ds: xr.Dataset) -> xr.Dataset:
    """Meridional speed map as in the paper's figure 2.

    Each cell's mean velocity is (sum of ``field_sum_v``) / (sum of ``field_n``) over the
    cell and its 8 neighbours and all blocks; the map is its modulus.  Cells that hold no
    sample themselves are NaN (so the map does not bleed through the wall).

    Returns
    -------
    xarray.Dataset
        ``speed_field`` (m s-1) and ``n_field`` (1, own samples), dims (grid..., r, z).
    """
    n, s = _raw(ds, "field")
    if BLOCK in n.dims:
        n, s = n.sum(BLOCK), s.sum(BLOCK)
    speed = _modulus(neighbour_sum(s), neighbour_sum(n)).where(n > 0)
    speed = speed.transpose(*[d for d in n.dims])
    return xr.Dataset({
        "speed_field": speed.assign_attrs(
            units="m s-1", cell_methods="time: mean",
            long_name="modulus of the time-averaged velocity, 3x3-cell neighbourhood",
            comment="mean velocity = sum of field_sum_v / sum of field_n over the cell and its "
                    "8 neighbours; NaN in cells without samples of their own"),
        "n_field": n.assign_attrs(units="1", long_name="grain-samples per meridional cell",
                                  cell_methods="time: sum"),
    })


# --------------------------------------------------------------------------- windows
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


# --------------------------------------------------------------------------- I_MF
def _imf_blocks(ds: xr.Dataset, mask: xr.DataArray) -> xr.DataArray | None:
    """Classic index per block (None without raw sums or blocks)."""
    if not (has_raw(ds, "center") and has_raw(ds, "wall")) or BLOCK not in ds.dims:
        return None
    vc, vw = block_speed(ds, "center"), block_speed(ds, "wall")
    both = mask & vc.notnull() & vw.notnull()
    return vw.where(both).mean("rho") / vc.where(both).mean("rho")


def _imf_propagated(prof: xr.Dataset, both: xr.DataArray, index: xr.DataArray) -> xr.DataArray:
    """I_MF error from per-bin errors, bins and bands taken as independent."""
    parts = []
    for band in BANDS:
        v, e = prof[f"v_{band}"].where(both), prof.get(f"v_{band}_err")
        if e is None:
            return xr.full_like(index, np.nan)
        count = both.sum("rho")
        mean = v.mean("rho")
        se = np.sqrt((e.where(both) ** 2).sum("rho", skipna=False)) / count
        parts.append((se / mean) ** 2)
    return np.abs(index) * np.sqrt(parts[0] + parts[1])


def mass_flow_flag(index: xr.DataArray) -> xr.DataArray:
    """Regime flag: 1 mass flow (I_MF >= 0.3), 0 funnel flow, -1 undetermined (NaN)."""
    flag = xr.where(index >= MASS_FLOW_THRESHOLD, 1, 0).where(index.notnull(), -1)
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
    lo, hi = resolve_window(ds, rho_min, rho_max)
    mask = in_window(prof["rho"], lo, hi)
    both = mask & prof["v_center"].notnull() & prof["v_wall"].notnull()
    index = prof["v_wall"].where(both).mean("rho") / prof["v_center"].where(both).mean("rho")
    per_block = _imf_blocks(ds, mask)
    if per_block is not None:
        err, how = _batch_se(per_block), "batch means of the per-block index"
    else:
        err, how = _imf_propagated(prof, both, index), "propagated from v_center/v_wall errors"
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
    w = xr.DataArray(widths, dims="width", coords={"width": widths})
    p = xr.DataArray(positions, dims="position", coords={"position": positions})
    both = in_window(prof["rho"], p, p + w) & prof["v_center"].notnull() & prof["v_wall"].notnull()
    index = prof["v_wall"].where(both).mean("rho") / prof["v_center"].where(both).mean("rho")
    index = index.transpose(*[d for d in index.dims if d not in ("width", "position")],
                            "width", "position")
    index["width"].attrs.update(units="m", long_name="length of the rho window")
    index["position"].attrs.update(units="m", long_name="lower rho bound of the window")
    return index.rename("I_MF").assign_attrs(units="1", long_name="mass flow index for "
                                             "window [position, position + width]")


# --------------------------------------------------------------------------- exponents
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


def _fit_profile(rho: xr.DataArray, v: xr.DataArray, err: xr.DataArray
                 ) -> tuple[xr.DataArray, xr.DataArray]:
    """Vectorised :func:`fit_power_law` along ``rho`` over the grid."""
    return xr.apply_ufunc(fit_power_law, rho, v, err, input_core_dims=[["rho"]] * 3,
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
    lo, hi = resolve_window(ds, rho_min, rho_max)
    mask = in_window(prof["rho"], lo, hi)
    rho = prof["rho"].astype(float)
    out = {}
    for band in BANDS:
        v = prof[f"v_{band}"].where(mask)
        err = prof.get(f"v_{band}_err", xr.full_like(v, np.nan))
        n, n_err = _fit_profile(rho, v, err)
        # (with one block the batch means are undefined: skip the fits that would say so)
        if has_raw(ds, band) and ds[f"{band}_n"].sizes.get(BLOCK, 0) >= 2:
            # batch means: the exponent fitted in each time block alone (the same bins and
            # weights); the fit's own error treats the rho bins as independent, but a block's
            # whole profile moves together, and on hopper runs it is 2-10 times too small
            per_block, _ = _fit_profile(rho, block_speed(ds, band).where(mask), err)
            se = _batch_se(per_block)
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


def window_ends(ilmf: xr.DataArray, bins: int = 3) -> tuple[xr.DataArray, xr.DataArray]:
    """Means of an I_LMF profile already cut to the window (NaN outside) over its first and
    its last ``bins`` defined rho bins."""
    rank = ilmf.notnull().cumsum("rho").where(ilmf.notnull())
    count = ilmf.notnull().sum("rho")
    return (ilmf.where(rank <= bins).mean("rho"),
            ilmf.where(rank > count - bins).mean("rho"))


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
    lo, hi = resolve_window(ds, rho_min, rho_max)
    low, top = window_ends(prof["I_LMF"].where(in_window(prof["rho"], lo, hi)), bins)
    where = f"mean over the first {bins} rho bins of the window"
    return xr.Dataset({
        "I_LMF_low": low.assign_attrs(units="1", long_name=f"I_LMF near the orifice ({where})"),
        "I_LMF_top": top.assign_attrs(units="1", long_name=f"I_LMF at the top of the window "
                                      f"(mean over the last {bins} rho bins of the window)"),
    })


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


# --------------------------------------------------------------------------- flow rate
def _slope(t: np.ndarray, m: np.ndarray) -> float:
    """Least-squares slope of m(t); NaN with fewer than 2 distinct times."""
    if t.size < 2 or np.ptp(t) == 0:
        return np.nan
    tc = t - t.mean()
    return float(np.sum(tc * (m - m.mean())) / np.sum(tc * tc))


def _finite_series(t, mass) -> tuple[np.ndarray, np.ndarray]:
    """``t`` and ``mass`` as float arrays without the entries where either is NaN (padding)."""
    t, mass = np.asarray(t, float), np.asarray(mass, float)
    ok = np.isfinite(t) & np.isfinite(mass)
    return t[ok], mass[ok]


def fit_flow_rate(t: np.ndarray, mass: np.ndarray, t_start: float = np.nan,
                  n_blocks: int = DEFAULT_FLOW_BLOCKS) -> tuple[float, float]:
    """Discharge rate from a cumulative-mass series.

    Parameters
    ----------
    t : ndarray, shape (m,)
        Times since the orifice opened (s).
    mass : ndarray, shape (m,)
        Cumulative discharged mass (kg); NaN entries (padding) are dropped.
    t_start : float
        Start of the averaging window (s); NaN: the second half of the series.
    n_blocks : int
        Number of consecutive batches for the error.

    Returns
    -------
    rate, rate_err : float
        Least-squares slope of mass vs time over ``t >= t_start`` (kg s-1) and its standard
        error by batch means: the slope fitted in each of `n_blocks` consecutive batches of
        the window, SE = std(ddof=1)/sqrt(number of batches).  (The regression SE of a
        cumulative series ignores its strong autocorrelation, so it is not used.)
    """
    t, mass = _finite_series(t, mass)
    if t.size < 2:
        return np.nan, np.nan
    if not np.isfinite(t_start):
        t_start = t[0] + 0.5 * (t[-1] - t[0])
    sel = t >= t_start
    t, mass = t[sel], mass[sel]
    rate = _slope(t, mass)
    batches = [b for b in np.array_split(np.arange(t.size), max(int(n_blocks), 1)) if b.size >= 2]
    slopes = np.array([_slope(t[b], mass[b]) for b in batches])
    slopes = slopes[np.isfinite(slopes)]
    err = float(np.std(slopes, ddof=1) / np.sqrt(slopes.size)) if slopes.size >= 2 else np.nan
    return rate, err


def _has_series(ds: xr.Dataset) -> bool:
    """Whether ``ds`` holds the discharged-mass time series."""
    return "discharged_mass" in ds and "time" in ds["discharged_mass"].dims


def _grid_nan(ds: xr.Dataset) -> xr.DataArray:
    """NaN over the grid dimensions of ``ds``."""
    shape = {d: ds.sizes[d] for d in grid_dims(ds)}
    return xr.DataArray(np.full(tuple(shape.values()), np.nan), dims=tuple(shape),
                        coords={d: ds[d] for d in shape if d in ds.coords})


def flow_rate(ds: xr.Dataset) -> xr.Dataset:
    """Mass flow rate through the orifice from ``discharged_mass`` (grid..., time).

    The window is ``time >= protocol.average_start`` (coordinate or attribute), else the
    second half of each series; the error is by batch means over as many batches as the
    dataset has blocks (see :func:`fit_flow_rate`).

    Returns
    -------
    xarray.Dataset
        ``flow_rate``, ``flow_rate_err`` (kg s-1), dims (grid...).  NaN without
        ``discharged_mass``.
    """
    if not _has_series(ds):
        rate, err = _grid_nan(ds), _grid_nan(ds)
    else:
        start = parameter(ds, "protocol.average_start")
        blocks = ds.sizes.get(BLOCK, DEFAULT_FLOW_BLOCKS)
        rate, err = xr.apply_ufunc(
            fit_flow_rate, ds["time"].astype(float), ds["discharged_mass"], start,
            kwargs={"n_blocks": blocks}, input_core_dims=[["time"], ["time"], []],
            output_core_dims=[[], []], vectorize=True)
    return xr.Dataset({
        "flow_rate": rate.assign_attrs(units="kg s-1", long_name="mass flow rate through the "
                                       "orifice", cell_methods="time: mean",
                                       ancillary_variables="flow_rate_err"),
        "flow_rate_err": err.assign_attrs(units="kg s-1", long_name="standard error of "
                                          "flow_rate (batch means of the slope over blocks)"),
    })


def clog_time(t: np.ndarray, mass: np.ndarray, quiet: float = CLOG_TIME) -> float:
    """When the discharge stopped, from a cumulative-mass series.

    Parameters
    ----------
    t, mass : ndarray, shape (m,)
        Times since the orifice opened (s) and the cumulative discharged mass (kg), as in
        :func:`fit_flow_rate`.
    quiet : float
        s: the run must end with this long a stretch without any discharge.

    Returns
    -------
    float
        The time of the last discharge (s; the series' start when nothing ever left) when no
        mass left during the last ``quiet`` seconds of the series, else NaN (still flowing,
        or a series shorter than ``quiet``).
    """
    t, mass = _finite_series(t, mass)
    if t.size < 2 or t[-1] - t[0] < quiet:
        return np.nan
    recent = mass[t >= t[-1] - quiet]
    if recent.max() > recent.min():
        return np.nan
    rises = np.nonzero(np.diff(mass) > 0)[0]
    return float(t[rises[-1] + 1]) if rises.size else float(t[0])


def flow_stop(ds: xr.Dataset) -> xr.Dataset:
    """``flow_stopped_at`` (grid...), s after the opening: when the discharge stopped for good
    (no grain left during the last :data:`CLOG_TIME` of the run, :func:`clog_time`), NaN while
    it flows. A clogged task's profiles, indices and exponents describe a bed at rest above an
    arch, not a discharge: the tables say so."""
    if not _has_series(ds):
        stopped = _grid_nan(ds)
    else:
        stopped = xr.apply_ufunc(clog_time, ds["time"].astype(float), ds["discharged_mass"],
                                 input_core_dims=[["time"], ["time"]], vectorize=True)
    return xr.Dataset({"flow_stopped_at": stopped.assign_attrs(
        units="s", long_name="time after the opening when the discharge stopped (clogged); "
                             f"NaN while flowing (no discharge in the last {CLOG_TIME:g} s)")})


# --------------------------------------------------------------------------- Beverloo
def beverloo_rate(diameter_m, C, k, radius=DEFAULT_RADIUS, density=DEFAULT_DENSITY,
                  g=GRAVITY):
    """Beverloo's law W = C rho_b sqrt(g) (D - k d)^(5/2) (kg s-1).

    Parameters
    ----------
    diameter_m : array_like
        Orifice diameter D (m).
    C, k : float
        Discharge coefficient (1) and empty-annulus coefficient (1).
    radius : float
        Grain radius R (m), d = 2 R.
    density : float
        Grain density (kg m-3); bulk density rho_b = 0.6 * density.
    g : float
        Gravity (m s-2).
    """
    if not hasattr(diameter_m, "dims"):  # keep DataArrays labelled
        diameter_m = np.asarray(diameter_m, float)
    gap = np.maximum(diameter_m - 2.0 * k * radius, 0.0)
    return C * BULK_FRACTION * density * np.sqrt(g) * gap ** 2.5


def _beverloo_1d(D_R, W, W_err, radius, density):
    """Fit (C, k) for one series W(D); returns (C, C_err, k, k_err, n_points, note)."""
    ok = np.isfinite(D_R) & np.isfinite(W) & (W > 0)
    npts = int(ok.sum())
    if npts < 3:
        return np.nan, np.nan, np.nan, np.nan, npts, f"needs >= 3 D values, has {npts}"
    Dm = D_R[ok] * radius
    sigma = W_err[ok]
    sigma = sigma if np.all(np.isfinite(sigma) & (sigma > 0)) else None
    k_max = Dm.min() / (2.0 * radius)
    k0 = min(1.5, 0.5 * k_max)
    C0 = float(np.mean(W[ok] / beverloo_rate(Dm, 1.0, k0, radius, density)))

    def model(x, C, k):
        return beverloo_rate(x, C, k, radius, density)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optimize.OptimizeWarning)
            popt, pcov = optimize.curve_fit(model, Dm, W[ok], p0=[C0, k0], sigma=sigma,
                                            bounds=([0.0, -np.inf], [np.inf, k_max]))
    except (RuntimeError, ValueError) as exc:
        return np.nan, np.nan, np.nan, np.nan, npts, f"fit failed: {exc}"
    errs = np.sqrt(np.diag(pcov))
    note = "ok" if sigma is not None else "ok (unweighted: flow_rate_err missing)"
    return popt[0], errs[0], popt[1], errs[1], npts, note


def beverloo_fit(ds: xr.Dataset) -> xr.Dataset:
    """Fit Beverloo's law W = C rho_b sqrt(g) (D R - k 2R)^(5/2) over ``D`` per grid point.

    One fit per combination of the other grid dimensions (alpha, ...), with
    ``sigma = flow_rate_err`` (scipy.optimize.curve_fit, errors scaled by the reduced
    chi-square).  rho_b = 0.6 * ``grains.density`` (default 8000 kg m-3), g = 10 m s-2,
    d = 2 ``grains.radius`` (default 5 mm). Clogged tasks (``flow_stopped_at``, see
    :func:`flow_stop`) are left out.

    Returns
    -------
    xarray.Dataset
        ``beverloo_C``, ``beverloo_C_err``, ``beverloo_k``, ``beverloo_k_err`` (1),
        ``beverloo_n`` (number of D values used) and ``beverloo_note`` (``"ok"`` or the
        reason for NaN, e.g. fewer than 3 D values), dims (grid dims other than D...).
    """
    rates = ds if "flow_rate" in ds else flow_rate(ds)
    W = rates["flow_rate"]
    stopped = ds["flow_stopped_at"] if "flow_stopped_at" in ds else flow_stop(ds)["flow_stopped_at"]
    W = W.where(~np.isfinite(stopped))        # a clogged task has no discharge rate to fit
    if "D" not in W.dims:
        W = W.expand_dims(D=np.atleast_1d(parameter(ds, "hopper.D", coord="D").values))
    W_err = rates["flow_rate_err"].broadcast_like(W) if "flow_rate_err" in rates \
        else xr.full_like(W, np.nan)
    radius = float(parameter(ds, "grains.radius", DEFAULT_RADIUS).mean())
    density = float(parameter(ds, "grains.density", DEFAULT_DENSITY).mean())
    other = [d for d in W.dims if d != "D"]
    W, W_err = W.transpose(*other, "D"), W_err.transpose(*other, "D")
    D_R = W["D"].values.astype(float)
    shape = tuple(W.sizes[d] for d in other)
    flat_W, flat_E = W.values.reshape(-1, D_R.size), W_err.values.reshape(-1, D_R.size)
    rows = [_beverloo_1d(D_R, w, e, radius, density) for w, e in zip(flat_W, flat_E)]
    cols = list(zip(*rows)) if rows else [[]] * 6
    coords = {d: W[d] for d in other if d in W.coords}

    def arr(values, dtype=float):
        return xr.DataArray(np.asarray(values, dtype=dtype).reshape(shape), dims=other,
                            coords=coords)

    return xr.Dataset({
        "beverloo_C": arr(cols[0]).assign_attrs(units="1", long_name="Beverloo coefficient C"),
        "beverloo_C_err": arr(cols[1]).assign_attrs(units="1", long_name="standard error of C"),
        "beverloo_k": arr(cols[2]).assign_attrs(units="1", long_name="Beverloo coefficient k "
                                                "(empty annulus, in grain diameters)"),
        "beverloo_k_err": arr(cols[3]).assign_attrs(units="1", long_name="standard error of k"),
        "beverloo_n": arr(cols[4], int).assign_attrs(units="1", long_name="D values fitted"),
        "beverloo_note": arr(cols[5], str).assign_attrs(long_name="fit status"),
    }, attrs={"model": "W = C * 0.6 * density * sqrt(g) * (D - k * 2R)**2.5",
              "grains.radius": radius, "grains.density": density, "g": GRAVITY})


# --------------------------------------------------------------------------- pooling
def pool(raw: xr.Dataset, dim: str = "replica") -> xr.Dataset:
    """Pool a grid dimension (e.g. replicas) into the ``block`` dimension.

    Sums and counts with a ``block`` dimension are stacked (dim, block) -> block, so every
    replica's blocks become batches of one longer run; other numeric variables with `dim`
    (``discharged_mass``, ``task_done``, ...) are averaged over it.  Non-numeric variables
    with `dim` (``task_name``: each replica is a different task) are dropped, since no one
    value stands for the pooled point.  Derived variables are dropped too (run
    :func:`derive` again).  Returns `raw` unchanged when `dim` is absent.
    """
    if dim not in raw.dims:
        return raw
    out = {}
    for name, var in raw.data_vars.items():
        if name in DERIVED_VARIABLES:
            continue
        if dim not in var.dims:
            out[name] = var
        elif var.dtype.kind not in "biufc":
            continue
        elif BLOCK in var.dims:
            st = var.stack(_pooled=(dim, BLOCK)).drop_vars(["_pooled", dim, BLOCK])
            st = st.rename({"_pooled": BLOCK}).transpose(*[d for d in var.dims if d != dim])
            out[name] = st.assign_coords({BLOCK: np.arange(st.sizes[BLOCK])})
        else:
            out[name] = var.mean(dim, keep_attrs=True)
    coords = {k: v for k, v in raw.coords.items() if dim not in v.dims and k != BLOCK}
    return xr.Dataset(out, coords=coords, attrs=dict(raw.attrs))


# --------------------------------------------------------------------------- everything
def derive(raw: xr.Dataset, rho_min=None, rho_max=None) -> xr.Dataset:
    """Add the user-facing variables (docs/design.md, docs/dataset.md) to a raw dataset or cube.

    Parameters
    ----------
    raw : xarray.Dataset
        Per-task dataset or cube with the variables of ``docs/dataset.md`` and any grid
        dimensions.  Missing parts are skipped (no field -> no ``speed_field``, ...).
    rho_min, rho_max : float or xarray.DataArray, optional
        Window for I_MF and the exponents (m); default :func:`default_window`.

    Returns
    -------
    xarray.Dataset
        `raw` plus ``v_center``, ``v_wall``, ``*_err``, ``n_center``, ``n_wall`` and
        ``I_LMF`` (grid..., rho); ``speed_field``, ``n_field`` (grid..., r, z);
        ``fit_rho_min``, ``fit_rho_max``, ``I_MF``, ``I_MF_err``, ``mass_flow``,
        ``exponent_center``, ``exponent_wall`` (+ ``_err``), ``flow_rate``,
        ``flow_rate_err``, ``flow_stopped_at`` (grid...).
    """
    out = raw.drop_vars([v for v in DERIVED_VARIABLES if v in raw.data_vars])
    parts = []
    if all(has_raw(raw, b) or f"v_{b}" in raw for b in BANDS):
        lo, hi = resolve_window(raw, rho_min, rho_max)
        parts += [profiles(raw), window_dataset(lo, hi), mass_flow_index(raw, lo, hi),
                  exponents(raw, lo, hi), ilmf_window_ends(raw, lo, hi)]
    parts.append(wall_friction(raw))
    if has_raw(raw, "field"):
        parts.append(speed_field(raw))
    parts += [flow_rate(raw), flow_stop(raw)]
    for part in parts:
        out = out.assign({k: v for k, v in part.data_vars.items()})
    return out


# --------------------------------------------------------------------------- notation
def format_value_err(value: float, err: float) -> str:
    """Value with its standard error in the concise notation of the paper.

    The error keeps two significant digits when its leading digit is 1, else one; the value
    is rounded to the same decimal place: ``format_value_err(1.8683, 0.0031) == "1.868(3)"``,
    ``format_value_err(0.7134, 0.12) == "0.71(12)"``, ``format_value_err(123.4, 16) ==
    "123(16)"``, ``format_value_err(1234, 56) == "1230(60)"``.  A NaN error gives the value
    with 4 significant digits, a zero error (or one below 1e-10 of the value, round-off) the
    value with 6; a NaN value gives ``"nan"``.
    """
    if value is None or not np.isfinite(value):
        return "nan"
    if err is None or not np.isfinite(err):
        return f"{value:.4g}"
    if err < 0:
        raise ValueError(f"negative error {err!r}")
    if err == 0 or err <= 1e-10 * abs(value):  # exact (or round-off) errors
        return f"{value:.6g}"
    decimals = _error_decimals(err)
    rounded = round(err, decimals)
    if _error_decimals(rounded) != decimals:  # e.g. 0.0096 -> 0.010 -> two digits
        decimals = _error_decimals(rounded)
        rounded = round(err, decimals)
    if decimals > 0:
        return f"{value:.{decimals}f}({int(round(rounded * 10 ** decimals))})"
    scale = 10 ** (-decimals)
    return f"{int(round(value / scale) * scale)}({int(round(rounded))})"


def _error_decimals(err: float) -> int:
    """Decimal place to round to: 2 significant digits if the leading digit is 1, else 1."""
    exponent = math.floor(math.log10(err))
    leading = int(err / 10 ** exponent + 1e-9)
    return -exponent + (1 if leading == 1 else 0)
