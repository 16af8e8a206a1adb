"""Tables of a study: exponents, I_MF with the regime, flow rates, Beverloo fits.

:func:`write_tables` writes each table as CSV (plain ``value`` and ``value_err`` columns,
full precision) and Markdown (values in the paper's notation ``1.868(3)``), atomically.

The tables are along the cube's profile coordinate (:mod:`workflow.analysis.coordinate`): a
cone's window columns are ``fit_rho_min``, ``fit_rho_max``, a silo's ``fit_height_min``,
``fit_height_max``, as in its cube, and the notes name the coordinate. A silo has no exponents
table (no power law of the height) and two of its own (``silo``, ``janssen``), a draining
silo a third (``draining``). Tables are reporting, not analysis: they format what
:mod:`workflow.analysis` computes.
"""

from __future__ import annotations

import csv
import io
import itertools
from pathlib import Path

import numpy as np
import xarray as xr

from sim.atomic import write_text_atomic
from .. import analysis
from ..analysis import design_chart, draining, funnel, literature
from ..analysis.coordinate import PROFILE_DIMS
from ..analysis.regime import Regime, regime_label
from ..analysis.window import window_names

__all__ = ["write_tables", "table_rows"]

_UNITS = {"D": "R", "alpha": "deg", "flow_rate": "kg/s",
          **{n: "m" for dim in PROFILE_DIMS.values() for n in window_names(dim)[:2]}}


def _prepared(cube: xr.Dataset) -> xr.Dataset:
    """The cube with derived variables (recomputed from raw sums when present)."""
    if analysis.has_raw(cube, "center") or "I_MF" not in cube:
        return analysis.derive(cube)
    return cube


def _grid_points(ds: xr.Dataset, dims: list[str]):
    """Yield (labels dict, isel dict) for every point of the grid `dims`."""
    values = [ds[d].values if d in ds.coords else np.arange(ds.sizes[d]) for d in dims]
    for idx in itertools.product(*[range(len(v)) for v in values]):
        labels = {d: _plain(values[i][j]) for i, (d, j) in enumerate(zip(dims, idx))}
        yield labels, dict(zip(dims, idx))


def _plain(x):
    """numpy scalar -> Python scalar (float, int or str)."""
    return x.item() if hasattr(x, "item") else x


def table_rows(ds: xr.Dataset, variables: list[str], dims: list[str] | None = None
               ) -> list[dict]:
    """One dict per grid point: grid labels then `variables` (Python scalars).

    Parameters
    ----------
    ds : xarray.Dataset
        Variables with (a subset of) the grid dimensions.
    variables : list of str
        Names to read; missing ones are skipped.
    dims : list of str, optional
        Grid dimensions to iterate (default: all grid dims of the variables).
    """
    present = [v for v in variables if v in ds]
    if dims is None:
        dims = [d for d in analysis.grid_dims(ds[present]) if d in ds.dims] if present else []
    # each variable's values once, its grid dimensions first (an isel per point and variable
    # cost ~2 ms: most of the tables' time on a large study); at a grid point a variable
    # gives its first value along the dimensions that are not iterated
    arrays = {}
    for v in present:
        grid = [d for d in ds[v].dims if d in dims]
        rest = [d for d in ds[v].dims if d not in dims]
        arrays[v] = (grid, ds[v].transpose(*grid, *rest).values)
    rows = []
    for labels, where in _grid_points(ds, dims):
        row = dict(labels)
        for v, (grid, values) in arrays.items():
            x = values[tuple(where[d] for d in grid)]
            row[v] = _plain(x if np.ndim(x) == 0 else np.ravel(x)[0])
        rows.append(row)
    return rows


def _header(name: str) -> str:
    unit = _UNITS.get(name)
    return f"{name} ({unit})" if unit else name


def _markdown(title: str, note: str, rows: list[dict], columns: list[tuple]) -> str:
    """Markdown table; `columns` are (header, function(row) -> str)."""
    lines = [f"# {title}", "", note, "", "| " + " | ".join(h for h, _ in columns) + " |",
             "|" + "|".join("---" for _ in columns) + "|"]
    lines += ["| " + " | ".join(fn(r) for _, fn in columns) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _csv(rows: list[dict]) -> str:
    if not rows:
        return ""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    for r in rows:
        writer.writerow({k: _csv_value(v) for k, v in r.items()})
    return buf.getvalue()


def _csv_value(v):
    """Floats with 12 significant digits, NaN as an empty field."""
    if isinstance(v, float):
        return "" if np.isnan(v) else f"{v:.12g}"
    return v


def _atomic_write(path: Path, text: str) -> None:
    """Write `text` to a temporary file beside `path`, then rename it onto `path`."""
    write_text_atomic(path, text)


def _label_columns(dims: list[str]) -> list[tuple]:
    return [(_header(d), lambda r, d=d: f"{r[d]:g}" if isinstance(r[d], float) else str(r[d]))
            for d in dims]


def _pair(name: str, header: str | None = None) -> tuple:
    return (header or name, lambda r: analysis.format_value_err(r[name], r[f"{name}_err"]))


def _num(name: str, fmt: str):
    """A column function: ``r[name]`` formatted with ``fmt``, "—" where it is NaN."""
    return lambda r: fmt.format(r[name]) if np.isfinite(r[name]) else "—"


def _dash_pair(name: str, header: str) -> tuple:
    """As :func:`_pair`, with "—" for a value that is NaN."""
    return (header, lambda r: analysis.format_value_err(r[name], r[f"{name}_err"])
            if np.isfinite(r[name]) else "—")


def _table_dims(ds: xr.Dataset, var: str) -> list[str]:
    """The row dimensions of a table of `var`: the profile definition (when present) first,
    then the grid dimensions."""
    grid = analysis.grid_dims(ds[[var]])
    return ([analysis.PROFILE] if analysis.PROFILE in ds[var].dims else []) + grid


_PROFILE_NOTE = (" Profiles: grid = the paper's (rho, phi) grid (axis and wall columns, each "
                 "cell averaged with its neighbours); band = fixed-width centre and wall bands.")


def _window(ds: xr.Dataset) -> list[str]:
    """The names of the window's bounds of ``ds`` (``fit_rho_min``, ``fit_rho_max`` or a
    silo's ``fit_height_min``, ``fit_height_max``)."""
    return list(window_names(analysis.profile_dim(ds))[:2])


def _window_columns(ds: xr.Dataset) -> list[tuple]:
    return [(_header(n), lambda r, n=n: f"{r[n]:.3f}" if np.isfinite(r[n]) else "—")
            for n in _window(ds)]


def _noted(ds: xr.Dataset) -> bool:
    """Whether a case of ``ds`` has no default window (a non-empty ``window_note``)."""
    return "window_note" in ds and bool((ds["window_note"].astype(str) != "").any())


def _note_parts(ds: xr.Dataset, columns: list[tuple]) -> tuple[list[str], list[tuple], str]:
    """For a table of ``ds``: the extra variable, the value ``columns`` with a case's
    ``window_note`` in place of its numbers, and the note that says so (nothing added when
    every case has its window)."""
    if not _noted(ds):
        return [], columns, ""
    note = (" Where a case has no dense default window (docs/analysis.md, the default window), "
            "the reason stands in place of its numbers.")
    noted = [(head, lambda r, fn=fn: str(r["window_note"]) or fn(r)) for head, fn in columns]
    return ["window_note"], noted, note


def _clogged(ds: xr.Dataset) -> bool:
    """Whether any task of ``ds`` clogged (``flow_stopped_at`` finite somewhere)."""
    return "flow_stopped_at" in ds and bool(np.isfinite(ds["flow_stopped_at"].values).any())


def _missing(ds: xr.Dataset) -> bool:
    """Whether the cube of ``ds`` is partial (``task_done`` 0 somewhere)."""
    return "task_done" in ds and bool((ds["task_done"].values == 0).any())


def _flow_label(r: dict) -> str:
    if r.get("task_done", 1) == 0:
        return "not run yet"
    if np.isfinite(r.get("flow_stopped_at", np.nan)):
        return f"clogged at {r['flow_stopped_at']:.2f} s"
    return "flowing"


def _regime_of(r: dict, measured: str) -> str:
    """The regime label of a table row: ``measured`` (the label its numbers give) unless
    its task has not run yet or clogged, where there is no flow to label."""
    if r.get("task_done", 1) == 0:
        return "not run yet"
    if np.isfinite(r.get("flow_stopped_at", np.nan)):
        return "none (clogged)"
    return measured


def _ilmf_parts(ds: xr.Dataset) -> tuple[list[str], list[tuple], str]:
    """For the I_MF table of ``ds``: the variable, column and note of the regime read from
    the I_LMF(rho) profile (design_chart.ilmf_regime); nothing when ``ds`` has no raw
    sums to build the profile from."""
    if not analysis.has_raw(ds, "center"):
        return [], [], ""
    note = (" I_LMF regime: from I_LMF(rho) over the same window, funnel flow where its 3-bin "
            f"running mean drops below {design_chart.FUNNEL_ILMF}, mass flow where it ends at "
            f"or above {design_chart.MASS_ILMF} without falling, else a funnel-flow precursor "
            "(docs/analysis.md).")
    return ["ilmf_regime"], [("I_LMF regime", lambda r: r["ilmf_regime"])], note


def _clog_parts(ds: xr.Dataset) -> tuple[list[str], list[tuple], str]:
    """For a table of ``ds``: the extra variables, column and note that mark clogged tasks
    and, in a partial study, the tasks not run yet (nothing when every task ran and none
    clogged, so that a flowing study's tables keep their columns)."""
    clogged, missing = _clogged(ds), _missing(ds)
    if not (clogged or missing):
        return [], [], ""
    note = ""
    if clogged:
        note += (f" flow: 'clogged at t' where no grain left the orifice during the last "
                 f"{analysis.CLOG_TIME:g} s of the run (t: the last discharge, s after the "
                 "opening); those rows describe a bed at rest above an arch, not a discharge.")
    if missing:
        note += (" flow: 'not run yet' where the task has no output yet (a partial study: "
                 "its numbers are NaN).")
    names = (["flow_stopped_at"] if "flow_stopped_at" in ds else []) + (
        ["task_done"] if missing else [])
    return names, [("flow", _flow_label)], note


def exponents_table(ds: xr.Dataset) -> tuple[list[dict], str]:
    """Rows and Markdown of the power-law exponents (v ~ rho^-n)."""
    dim, window = analysis.profile_dim(ds), _window(ds)
    names = window + ["exponent_center", "exponent_center_err", "exponent_wall",
                      "exponent_wall_err"]
    dims = _table_dims(ds, "exponent_center")
    clog_vars, clog_cols, clog_note = _clog_parts(ds)
    note_vars, values, window_note = _note_parts(
        ds, [_pair("exponent_center", "n centre"), _pair("exponent_wall", "n wall")])
    rows = table_rows(ds, names + note_vars + clog_vars, dims)
    cols = _label_columns(dims) + _window_columns(ds) + values + clog_cols
    note = (f"Exponents n of v ~ {dim}^-n from weighted least squares on log v over the window "
            f"[{window[0]}, {window[1]}]; incompressible flow gives n = 2."
            + (_PROFILE_NOTE if analysis.PROFILE in dims else "") + window_note + clog_note)
    return rows, _markdown("Power-law exponents of the velocity profiles", note, rows, cols)


def imf_table(ds: xr.Dataset) -> tuple[list[dict], str]:
    """Rows and Markdown of the classic mass flow index with its regime label."""
    dims = _table_dims(ds, "I_MF")
    clog_vars, clog_cols, clog_note = _clog_parts(ds)
    note_vars, values, window_note = _note_parts(ds, [_pair("I_MF")])
    ilmf_vars, ilmf_cols, ilmf_note = _ilmf_parts(ds)
    if ilmf_vars:
        ds = ds.assign(ilmf_regime=design_chart.ilmf_regime(ds))
    rows = table_rows(ds, _window(ds) + ["I_MF", "I_MF_err", "mass_flow"]
                      + ilmf_vars + note_vars + clog_vars, dims)
    for r in rows:
        r["regime"] = _regime_of(r, regime_label(r.pop("mass_flow", Regime.UNDETERMINED)))
        if ilmf_vars:
            r["ilmf_regime"] = _regime_of(r, regime_label(r.pop("ilmf_regime")))
    cols = _label_columns(dims) + _window_columns(ds) + values + [
        ("I_MF regime", lambda r: r["regime"])] + ilmf_cols + clog_cols
    note = (f"I_MF = <v_wall>/<v_center>, means over the {analysis.profile_dim(ds)} bins of the "
            "window; mass flow if "
            f"I_MF >= {analysis.MASS_FLOW_THRESHOLD}, funnel flow otherwise." + ilmf_note
            + (_PROFILE_NOTE if analysis.PROFILE in dims else "") + window_note + clog_note)
    return rows, _markdown("Mass flow index", note, rows, cols)


def flow_rate_table(ds: xr.Dataset) -> tuple[list[dict], str]:
    """Rows and Markdown of the mass flow rates (kg/s)."""
    dims = analysis.grid_dims(ds[["flow_rate"]])
    clog_vars, clog_cols, clog_note = _clog_parts(ds)
    rows = table_rows(ds, ["flow_rate", "flow_rate_err"] + clog_vars, dims)
    cols = _label_columns(dims) + [_pair("flow_rate", _header("flow_rate"))] + clog_cols
    note = ("Slope of the discharged mass vs time over the averaging window; error by batch "
            "means of the slope over consecutive blocks of the series." + clog_note)
    return rows, _markdown("Mass flow rate", note, rows, cols)


def beverloo_table(ds: xr.Dataset) -> tuple[list[dict], str]:
    """Rows and Markdown of the Beverloo fits (one per grid point other than D)."""
    fit = analysis.beverloo_fit(ds)
    dims = list(fit["beverloo_C"].dims)
    names = ["beverloo_C", "beverloo_C_err", "beverloo_k", "beverloo_k_err", "beverloo_n",
             "beverloo_note"]
    rows = table_rows(fit, names, dims)
    cols = _label_columns(dims) + [_pair("beverloo_C", "C"), _pair("beverloo_k", "k"),
                                   ("D values", lambda r: str(r["beverloo_n"])),
                                   ("note", lambda r: str(r["beverloo_note"]))]
    note = ("W = C rho_b sqrt(g) (D - k d)^(5/2), rho_b = 0.6 x grain density, g = 10 m/s2, "
            "d = 2R; weighted by flow_rate_err.")
    if "beverloo_C_measured" in fit:
        for row, more in zip(rows, table_rows(fit, ["beverloo_bulk_density",
                                                    "beverloo_C_measured",
                                                    "beverloo_C_measured_err"], dims)):
            row.update(more)
        cols[-2:-2] = [("measured ρ_b (kg/m3)", _num("beverloo_bulk_density", "{:.0f}")),
                       _dash_pair("beverloo_C_measured", "C with the measured ρ_b")]
        note += (" Beside it, C with the measured bulk density (the settled beds' mean over "
                 "the orifices fitted; k is the same).")
    title = "Beverloo fit of the flow rate"
    notes = {str(r["beverloo_note"]) for r in rows}
    if len(notes) == 1 and not str(rows[0]["beverloo_note"]).startswith("ok"):
        # the same failure everywhere (a grid with fewer than 3 D values): say it once
        once = f"No fit at any of the {len(rows)} grid points: {rows[0]['beverloo_note']}."
        return rows, f"# {title}\n\n{note}\n\n{once}\n"
    return rows, _markdown(title, note, rows, cols)


def design_chart_table(cube: xr.Dataset) -> tuple[list[dict], str] | None:
    """Rows and Markdown of the design chart (None unless the grid has alpha and a wall
    friction key): I_MF with its error and window, the I_LMF regime, W."""
    if design_chart.wall_friction_key(cube) is None or "alpha" not in cube.dims \
            or not analysis.has_raw(cube, "center"):
        return None
    chart = design_chart.chart_data(cube).sel(window="default")
    dims = ["alpha", design_chart.wall_friction_key(cube)]
    tied = design_chart.tied_friction(chart, dims[1])       # [grid.zip]: a column after it
    rows = table_rows(chart, _window(cube) + ["I_MF", "I_MF_err", "ilmf_regime", "flow_rate"],
                      dims)
    for r in rows:
        r["regime"] = regime_label(r.pop("ilmf_regime"))
        if tied:
            r[tied] = _plain(chart[tied].sel({dims[1]: r[dims[1]]}).values[()])
    cols = _label_columns(dims + ([tied] if tied else [])) + _window_columns(cube) + [
        _pair("I_MF"), ("I_LMF regime", lambda r: r["regime"]),
        (_header("flow_rate"), lambda r: f"{r['flow_rate']:.3g}")]
    note = (f"I_MF over the default {analysis.profile_dim(cube)} window (paper's grid profiles); "
            "the regime is read from "
            "I_LMF(rho) over the same window: funnel flow where its 3-bin running mean drops "
            f"below {design_chart.FUNNEL_ILMF}, mass flow where it ends at or above "
            f"{design_chart.MASS_ILMF} without falling, else a funnel-flow precursor.")
    return rows, _markdown("Design chart", note, rows, cols)


def silo_table(ds: xr.Dataset) -> tuple[list[dict], str]:
    """Rows and Markdown of a silo's funnel-flow measures: the stagnant zone's fraction and
    boundary angle, the transition height of I_LMF (the paper's grid profiles), I_MF with its
    regime and the flow rate."""
    grid = analysis.grid_dims(ds[["stagnant_fraction"]])
    sel = {analysis.PROFILE: "grid"} if analysis.PROFILE in ds.dims else {}
    view = ds.sel(sel) if sel else ds
    clog_vars, clog_cols, clog_note = _clog_parts(ds)
    rows = table_rows(view, ["stagnant_fraction", "stagnant_angle", "stagnant_angle_err",
                             "transition_height", "I_MF", "I_MF_err", "mass_flow",
                             "flow_rate", "flow_rate_err"] + clog_vars, grid)
    for r in rows:
        r["regime"] = _regime_of(r, regime_label(r.pop("mass_flow", Regime.UNDETERMINED)))
        if np.isfinite(r.get("flow_stopped_at", np.nan)):
            # a bed at rest above an arch: no flow to measure, whatever its numbers say
            for name in ("stagnant_fraction", "stagnant_angle", "transition_height", "I_MF",
                         "flow_rate"):
                r[name] = np.nan

    cols = _label_columns(grid) + [
        ("stagnant fraction", _num("stagnant_fraction", "{:.3f}")),
        _dash_pair("stagnant_angle", "stagnant boundary (deg)"),
        ("transition height (m)", _num("transition_height", "{:.3f}")),
        _dash_pair("I_MF", "I_MF"), ("regime", lambda r: r["regime"]),
        _dash_pair("flow_rate", "W (kg/s)")] + clog_cols
    note = (f"Stagnant zone: cells of the (r, z) speed field slower than "
            f"{funnel.DEFAULT_STAGNANT_FRACTION:g} of the centre-line speed at their height, "
            "as a volume fraction of the filled cells, and the angle of its boundary from the "
            "horizontal (least squares over the rows up to two silo radii above the orifice). "
            f"Transition height: where I_LMF(h) first reaches {funnel.DEFAULT_TRANSITION_LEVEL:g}"
            " (the flowing channel meets the wall). I_MF over the default height window; "
            f"mass flow if I_MF >= {analysis.MASS_FLOW_THRESHOLD}. Grid profiles "
            "(docs/silos.md)." + clog_note)
    return rows, _markdown("Silo: funnel flow", note, rows, cols)


def janssen_table(ds: xr.Dataset) -> tuple[list[dict], str]:
    """Rows and Markdown of Janssen's fit to each settled silo bed's wall stress."""
    grid = analysis.grid_dims(ds[["janssen_length"]])
    rows = table_rows(ds, ["janssen_sigma_inf", "janssen_sigma_inf_err", "janssen_length",
                           "janssen_length_err", "janssen_K_length", "janssen_K_saturation",
                           "settled_bulk_density", "janssen_K_linear", "janssen_K_linear_err",
                           "janssen_note"], grid)

    cols = _label_columns(grid) + [
        _dash_pair("janssen_sigma_inf", "σ_∞ (Pa)"), _dash_pair("janssen_length", "λ (m)"),
        ("K = D_s/(4 μ_w λ)", _num("janssen_K_length", "{:.2f}")),
        ("K = σ_∞/(ρ_b g λ)", _num("janssen_K_saturation", "{:.2f}")),
        _dash_pair("janssen_K_linear", "K of σ_w = K ρ_b g d"),
        ("ρ_b (kg/m3)", _num("settled_bulk_density", "{:.0f}")),
        ("note", lambda r: str(r["janssen_note"]) or "ok")]
    stress_note = ""
    if "janssen_K_wall" in ds:                 # task files with the contact stress
        extra = ["janssen_K_wall", "janssen_K_wall_err", "janssen_K_direct",
                 "janssen_K_direct_err", "janssen_mu_mobilised", "janssen_mu_mobilised_err",
                 "janssen_ft_ratio", "janssen_length_predicted", "janssen_length_mobilised",
                 "janssen_vertical_length", "janssen_vertical_length_err"]
        for row, more in zip(rows, table_rows(ds, extra, grid)):
            row.update(more)
        cols[-1:-1] = [
            _dash_pair("janssen_K_wall", "K = σ_w/σ_zz"),
            _dash_pair("janssen_K_direct", "σ_rr/σ_zz"),
            _dash_pair("janssen_mu_mobilised", "μ_mob = ΣF_t,z/Σf_n"),
            ("Σ‖F_t‖/Σf_n", _num("janssen_ft_ratio", "{:.3f}")),
            ("λ = D_s/(4 μ_w K) (m)", _num("janssen_length_predicted", "{:.3f}")),
            ("λ = D_s/(4 μ_mob K) (m)", _num("janssen_length_mobilised", "{:.3f}")),
            _dash_pair("janssen_vertical_length", "λ of σ_zz (m)")]
        stress_note = (
            " From the contact stress (Love-Weber over every contact of a height bin, "
            "docs/silos.md): K = sigma_w / sigma_zz by its definition and sigma_rr / sigma_zz "
            "inside the bed, averaged over the fit's bins (errors: the scatter of the bins); "
            "mu_mob the vertical friction the cylinder exerts per unit normal force; the "
            "Janssen length predicted with the friction fully mobilised (mu_w) and with the "
            "measured mu_mob; and Janssen's curve fitted to sigma_zz(d).")
    lo, hi = literature.JANSSEN_K_RANGE
    note = ("Janssen's law sigma_w(d) = sigma_inf (1 - exp(-d / lambda)) fitted to the settled "
            "bed's wall normal stress (the grain-cylinder contacts just before the opening) "
            "against the depth below its surface; K from the length takes the wall friction "
            "as fully mobilised (mu_w = the wall's mu_s), K from the saturation stress does not "
            "need it; where the stress does not saturate over the bed (the fit's lambda beyond "
            "its depth), the wall friction carries little of the weight and the profile is "
            "the hydrostatic limit sigma_w = K rho_b g d, whose K is fitted through the "
            f"origin. Published K for glass beads and spheres: {lo:g} to {hi:g} "
            "(docs/silos.md)." + stress_note)
    return rows, _markdown("Silo: Janssen's law", note, rows, cols)


def draining_table(ds: xr.Dataset) -> tuple[list[dict], str]:
    """Rows and Markdown of a draining silo's flow rate against its fill height
    (:func:`workflow.analysis.draining.drain_cases`)."""
    rows = []
    for case in draining.drain_cases(ds):
        dep, curve, ds_m = case["departure"], case["curve"], case["silo_diameter"]
        rows.append({**case["sel"],
                     "fill_start_m": float(curve.h_fill[0]) if curve.h_fill.size else np.nan,
                     "silo_diameter_m": ds_m, "plateau_W": dep.plateau,
                     "plateau_W_err": dep.plateau_err, "departure_m": dep.height,
                     "departure_diameters": dep.height / ds_m, "windows": int(curve.W.size),
                     "plateau_windows": dep.n_plateau, "note": dep.note})
    grid = [k for k in (rows[0] if rows else {}) if k not in (
        "fill_start_m", "silo_diameter_m", "plateau_W", "plateau_W_err", "departure_m",
        "departure_diameters", "windows", "plateau_windows", "note")]
    cols = _label_columns(grid) + [
        ("fill at the opening (m)", _num("fill_start_m", "{:.3f}")),
        ("D_s (m)", _num("silo_diameter_m", "{:.3f}")),
        _dash_pair("plateau_W", "W plateau (kg/s)"),
        ("W departs below (m)", _num("departure_m", "{:.3f}")),
        ("… in D_s", _num("departure_diameters", "{:.2f}")),
        ("windows", lambda r: str(r["windows"])), ("note", lambda r: r["note"])]
    note = (f"The bed drains (reinsertion off). W: the slope of the discharged mass over "
            f"windows of {draining.DRAIN_WINDOW:g} s; fill height: the mass inside over the "
            "settled bulk density and the cylinder's cross-section. Plateau: the mean W of the "
            f"windows filled deeper than {draining.PLATEAU_DIAMETERS:g} silo diameters (error: "
            "their scatter); W departs where it first falls more than "
            f"{draining.DEPARTURE_SIGMAS:g} errors below the plateau for good (docs/silos.md).")
    return rows, _markdown("Silo: flow rate against the fill height", note, rows, cols)


def write_tables(cube: xr.Dataset, tables_dir) -> dict[str, str]:
    """Write exponents, imf, flow_rate and beverloo tables as ``.csv`` and ``.md``.

    Parameters
    ----------
    cube : xarray.Dataset
        The study cube (raw sums, or derived variables).
    tables_dir : str or pathlib.Path
        Folder, created if needed.  Each file is written atomically.

    Returns
    -------
    dict of str to str
        Table name (``"exponents"``, ``"imf"``, ``"flow_rate"``, ``"beverloo"``) -> Markdown.
    """
    out = Path(tables_dir)
    out.mkdir(parents=True, exist_ok=True)
    ds = _prepared(cube)
    texts = {}
    builds = (("exponents", exponents_table), ("imf", imf_table),
              ("flow_rate", flow_rate_table), ("beverloo", beverloo_table))
    if analysis.is_silo(ds):
        # a silo's profiles along the height: no power law of the height (the cone's
        # exponents); its own tables instead (analysis.silo)
        builds = builds[1:] + (("silo", silo_table), ("janssen", janssen_table))
        if draining.drains(ds):
            builds += (("draining", draining_table),)
    for name, build in builds:
        rows, md = build(ds)
        _atomic_write(out / f"{name}.csv", _csv(rows))
        _atomic_write(out / f"{name}.md", md)
        texts[name] = md
    chart = design_chart_table(cube)
    if chart is not None:
        rows, md = chart
        _atomic_write(out / "design_chart.csv", _csv(rows))
        _atomic_write(out / "design_chart.md", md)
        texts["design_chart"] = md
    return texts
