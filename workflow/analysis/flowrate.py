"""The discharge: the mass flow rate with its batch-means error, when a clogged discharge
stopped, and Beverloo's law fitted over the orifice diameter."""
from __future__ import annotations

import warnings

import numpy as np
import xarray as xr
from scipy import optimize

from .params import BLOCK, SCHEMA, grid_dims, parameter, schema_default

BULK_FRACTION = 0.6  #: bulk density = BULK_FRACTION * grain density (Beverloo)
GRAVITY = 10.0  #: m s-2
DEFAULT_FLOW_BLOCKS = 10  #: batches for the flow-rate error when there is no block dimension
#: s: no grain discharged during the last CLOG_TIME of a run means the flow stopped (a clog;
#: a flowing 20000-grain hopper at D = 8R loses ~500 grains per second)
CLOG_TIME = 0.5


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
    dataset has blocks (see :func:`fit_flow_rate`): its ``block`` dimension, else its
    ``bins.blocks`` (a compact cube), else :data:`DEFAULT_FLOW_BLOCKS`.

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
        blocks = ds.sizes.get(BLOCK) or int(parameter(ds, "bins.blocks", DEFAULT_FLOW_BLOCKS))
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


def beverloo_rate(diameter_m, C, k, radius=None, density=None, g=GRAVITY):
    """Beverloo's law W = C rho_b sqrt(g) (D - k d)^(5/2) (kg s-1).

    Parameters
    ----------
    diameter_m : array_like
        Orifice diameter D (m).
    C, k : float
        Discharge coefficient (1) and empty-annulus coefficient (1).
    radius : float, optional
        Grain radius R (m), d = 2 R; the schema's ``grains.radius`` when not given.
    density : float, optional
        Grain density (kg m-3); bulk density rho_b = 0.6 * density; the schema's
        ``grains.density`` when not given.
    g : float
        Gravity (m s-2).
    """
    radius = schema_default("grains.radius") if radius is None else radius
    density = schema_default("grains.density") if density is None else density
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
    :func:`flow_stop`) are left out. Where the dataset has a measured bulk density
    (``settled_bulk_density``, a silo's), also ``beverloo_bulk_density`` (its mean over
    the orifices fitted) and ``beverloo_C_measured`` (+ ``_err``): the fit with it, which has
    the same k and C scaled by 0.6 x grain density over the measured rho_b.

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
    radius = float(parameter(ds, "grains.radius", SCHEMA).mean())
    density = float(parameter(ds, "grains.density", SCHEMA).mean())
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

    out = xr.Dataset({
        "beverloo_C": arr(cols[0]).assign_attrs(units="1", long_name="Beverloo coefficient C"),
        "beverloo_C_err": arr(cols[1]).assign_attrs(units="1", long_name="standard error of C"),
        "beverloo_k": arr(cols[2]).assign_attrs(units="1", long_name="Beverloo coefficient k "
                                                "(empty annulus, in grain diameters)"),
        "beverloo_k_err": arr(cols[3]).assign_attrs(units="1", long_name="standard error of k"),
        "beverloo_n": arr(cols[4], int).assign_attrs(units="1", long_name="D values fitted"),
        "beverloo_note": arr(cols[5], str).assign_attrs(long_name="fit status"),
    }, attrs={"model": "W = C * 0.6 * density * sqrt(g) * (D - k * 2R)**2.5",
              "grains.radius": radius, "grains.density": density, "g": GRAVITY})
    if "settled_bulk_density" in ds:
        # the measured bulk density (a silo's settled bed, the mean over the orifices of a
        # series): W is proportional to C rho_b, so the fit with it has the same k and
        # C scaled by the assumed over the measured rho_b
        rho = ds["settled_bulk_density"].where(np.isfinite(W.transpose(*W.dims)))
        rho = rho.mean("D") if "D" in rho.dims else rho
        scale = BULK_FRACTION * density / rho
        out["beverloo_bulk_density"] = rho.assign_attrs(
            units="kg m-3", long_name="measured bulk density of the settled beds (mean over "
                                      "the orifices fitted)")
        out["beverloo_C_measured"] = (out["beverloo_C"] * scale).assign_attrs(
            units="1", long_name="Beverloo coefficient C with the measured bulk density")
        out["beverloo_C_measured_err"] = (out["beverloo_C_err"] * scale).assign_attrs(
            units="1", long_name="standard error of beverloo_C_measured")
    return out
