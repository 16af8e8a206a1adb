"""Convergence of the paper's physics at a larger time step (Verlet, or the implicit
integrator) against the paper's scheme (Gear, dt = 1e-6 s).

Usage::

    python benchmarks/converge.py [--study studies/demo.toml] [--D 8] [--alpha 60]
                                  [--grains 3000] [--duration 0.8] [--dts 5e-6,1e-5]
                                  [--integrator verlet|implicit|gear4] [--seed S]
                                  [--As 1e-4,1e-3,1e-2] [--skip-hopper]
                                  [--reference FILE.nc] [--json FILE]
                                  [--runs-dir DIR] [--no-reference]
                                  [--dashpot-tolerance TOL] [--versus-default-tolerance]

Three comparisons, all with the paper's contact law:

1. binary collisions (grain-grain, head-on; A from the study, or each of --As): e_n and the
   contact time at 0.01, 0.1 and 1 m/s against an independent solve_ivp integration;
2. one hopper task (the study's parameters at the chosen D and alpha, with --grains and
   --duration) run with Gear at dt = 1e-6 s and with --integrator at each larger dt: the
   discharge rate W with its batch-means error;
3. the same runs' centre and wall profiles v_c(rho), v_w(rho) inside the analysis window, for
   both profile definitions (the paper's grid, the bands): z-scores of the differences per
   bin, the bins within 2 sigma (|z| <= 2), chi^2 per bin and its p-value (the chance of a chi^2 at
   least this large if both runs sample the same profile, bins taken as independent), and
   the two-sided p-values of the flow-rate and the I_MF differences.

``--reference FILE.nc`` keeps the Gear run: read from the file when it exists (and matches
the parameters), otherwise run and written there, so that several candidates can be compared
with one reference. ``--runs-dir DIR`` does the same for every run (``DIR/<integrator>_<dt>.nc``,
the Gear run included unless ``--reference`` names its file); with ``--no-reference`` a process
runs only its candidates, so that separate processes share the runs out and a last call
compares them all from the files. ``--seed S`` runs the candidates from another seed (another
realisation of the same flow); ``--integrator gear4 --dts 1e-6 --seed S`` compares a second
realisation of the reference with the first: the spread of the statistics themselves.
``--dashpot-tolerance TOL`` (m/s, with ``--integrator implicit``) runs the candidates with
that stopping tolerance of the dashpot solve (``protocol.dashpot_tolerance``) instead of the
default 1e-7 m/s; ``--versus-default-tolerance`` then compares them with the implicit runs at
the same steps and the default tolerance (from ``--runs-dir``, or run) instead of with Gear:
whether the tolerance changes anything beyond the spread of realisations, apart from what the
scheme itself does at that step.

The runs are independent realisations (the dynamics is chaotic), so agreement means agreement
within the statistical errors, not bit for bit.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import xarray as xr
from scipy.stats import chi2, norm

import sim
from sim.hopper import HopperRun
from sim.reference import reference_restitution
from workflow import analysis
from sim.atomic import write_text_atomic
from workflow.analysis.compare import compare_bins
from workflow.atomic import write_netcdf
from workflow.run.task import config_from_params, result_to_dataset
from workflow.study.study import load_study

ROOT = Path(__file__).resolve().parents[1]


def collision(model, R, density, integrator, dt, v0):
    """e_n and contact time of two equal grains meeting head-on at relative speed v0."""
    s = sim.Simulation([[-R - 1e-9, 0, 0], [R + 1e-9, 0, 0]], [R, R], model, density=density,
                       velocity=[[v0 / 2, 0, 0], [-v0 / 2, 0, 0]], gravity=(0, 0, 0), dt=dt,
                       integrator=integrator)
    touching, steps = False, 0
    for _ in range(10_000_000):
        s.run(1)
        x = s.position
        overlap = 2 * R - (x[1, 0] - x[0, 0])
        if overlap > 0:
            touching = True
            steps += 1
        elif touching:
            v = s.velocity
            return (v[1, 0] - v[0, 0]) / v0, steps * dt
    raise RuntimeError("collision did not end")


def run_case(params, integrator, dt):
    p = dict(params, **{"protocol.integrator": integrator, "protocol.dt": dt})
    cfg = config_from_params(p)
    t0 = time.perf_counter()
    res = HopperRun(cfg).run()
    wall = time.perf_counter() - t0
    coords = {"D": p["hopper.D"], "alpha": p["hopper.alpha"]}
    ds = analysis.derive(result_to_dataset(res, p, coords))
    return ds.squeeze(), wall


def compare_profiles(ref, other):
    """v_c and v_w of ``other`` against ``ref`` bin by bin
    (:func:`workflow.analysis.compare.compare_bins`) over the reference's analysis window, per
    profile definition: ``{profile: {band: {bins, within_2sigma (the bins with |z| <= 2),
    chi2_per_bin, chi2_p, median_rel_diff}}}``."""
    out = {}
    for prof in ref["profile"].values:
        r, o = ref.sel(profile=prof), other.sel(profile=prof)
        lo, hi = float(r["fit_rho_min"]), float(r["fit_rho_max"])
        out[str(prof)] = {}
        for band in ("center", "wall"):
            names = [f"v_{band}", f"v_{band}_err"]
            mine, theirs = xr.align(r[names], o[names], join="inner")    # the common bins
            inside = ((mine.rho >= lo) & (mine.rho <= hi)).values
            a, ea = (mine[v].values[inside] for v in names)
            b, eb = (theirs[v].values[inside] for v in names)
            c = compare_bins(b, eb, a, ea)
            used = np.isfinite(c["z"])
            rel = (b[used] - a[used]) / a[used]
            n = c["bins"]
            out[str(prof)][band] = {
                "bins": n,
                "within_2sigma": c["within_2sigma"],
                "chi2_per_bin": c["chi2_per_bin"],
                # the chance of a chi^2 this large if both runs sample the same profile
                # (bins taken as independent)
                "chi2_p": float(chi2.sf(c["chi2"], n)) if n else float("nan"),
                "median_rel_diff": float(np.median(np.abs(rel))) if n else float("nan")}
    return out


def _p_differ(a, err_a, b, err_b):
    """Two-sided p-value of the difference a - b, their (batch-means) errors taken as
    independent and Gaussian."""
    return float(2 * norm.sf(abs(a - b) / math.hypot(err_a, err_b)))


def _fmt_p(p):
    """A p-value for the tables: two decimals, or two significant digits below 0.01."""
    return f"{p:.2f}" if p >= 0.01 or p != p else f"{p:.1e}"


def _cached_run(params, integrator, dt, path):
    """One hopper run of ``integrator`` at ``dt``: from ``path`` when it holds one with these
    parameters, else run (and saved to ``path`` when given). Returns (dataset, wall time in s).

    The key stored with the run is the parameters with the integrator and dt, so a file from
    another run is refused rather than silently compared."""
    key = json.dumps(dict(params, **{"protocol.integrator": integrator, "protocol.dt": dt}),
                     sort_keys=True, default=float)
    if path is not None and path.exists():
        ds = xr.load_dataset(path)
        stored = ds.attrs.get("converge_params")
        if stored == key:
            print(f"[converge] {integrator} {dt:g} from {path}", file=sys.stderr, flush=True)
            # derived again from the raw sums: the analysis of this version, not the file's
            return analysis.derive(ds), float(ds.attrs["converge_wall_s"])
        raise SystemExit(f"{path}: a run with other parameters; remove it or choose another "
                         "file")
    ds, wall = run_case(params, integrator, dt)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_netcdf(ds.assign_attrs(converge_params=key, converge_wall_s=wall), path)
    return ds, wall


def _run_path(runs_dir, integrator, dt, seed=None, tol=None):
    """Where ``--runs-dir`` keeps the run of ``integrator`` at ``dt`` (None without it); a
    candidate with a ``seed`` other than the study's, or a dashpot tolerance ``tol`` (m/s)
    other than the default, has it in its name."""
    if runs_dir is None:
        return None
    tail = ("" if seed is None else f"_seed{seed}") + ("" if tol is None else f"_tol{tol:g}")
    return Path(runs_dir) / f"{integrator}_{dt:g}{tail}.nc"


def _collisions(params, integrator, dts, As, results):
    R, rho_g = params["grains.radius"], params["grains.density"]
    base = config_from_params(params).model
    m_eff = rho_g * 4 / 3 * math.pi * R ** 3 / 2
    k = base.E_eff * math.sqrt(R / 2)
    schemes = [("gear4", 1e-6)] + [(integrator, d) for d in dts]
    for A in As:
        model = dataclasses.replace(base, A=A)
        print(f"## Binary collisions (A = {A:g} s): e_n, and contact time / reference\n")
        print("| v0 (m/s) | e_n reference | " + " | ".join(
            f"{'Gear' if i == 'gear4' else i} {d:g}" for i, d in schemes) + " |")
        print("|---" * (2 + len(schemes)) + "|")
        for v0 in (0.01, 0.1, 1.0):
            e_ref, t_ref = reference_restitution(m_eff, k, A, v0)
            row = {"A": A, "v0": v0, "e_ref": e_ref, "t_ref": t_ref}
            cells = []
            for integ, dt in schemes:
                e, tc = collision(model, R, rho_g, integ, dt, v0)
                row[f"{integ}_{dt:g}"] = {"e_n": e, "t_c": tc}
                cells.append(f"{e:.4f}, {tc / t_ref:.3f}")
            results["collisions"].append(row)
            print(f"| {v0:g} | {e_ref:.4f} | " + " | ".join(cells) + " |")
        print()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--study", default=str(ROOT / "studies" / "demo.toml"))
    ap.add_argument("--D", type=float, default=8.0, help="orifice diameter in R (default 8)")
    ap.add_argument("--alpha", type=float, default=60.0, help="wall angle, deg (default 60)")
    ap.add_argument("--grains", type=int, default=3000)
    ap.add_argument("--duration", type=float, default=0.8, help="flow time, s")
    ap.add_argument("--dts", default="5e-6,1e-5",
                    help="time steps to test, s (empty: only the Gear run)")
    ap.add_argument("--integrator", default="verlet", choices=("verlet", "implicit", "gear4"),
                    help="the scheme tested at --dts (default verlet; gear4 with --seed: a "
                         "second realisation of the reference)")
    ap.add_argument("--seed", type=int, default=None,
                    help="the candidates' seed (default: the study's, as the reference's): "
                         "another realisation of the same flow")
    ap.add_argument("--As", default=None,
                    help="dashpot times A (s) of the collision tests (default: the study's)")
    ap.add_argument("--skip-hopper", action="store_true", help="only the collisions")
    ap.add_argument("--reference", type=Path, default=None,
                    help="NetCDF file of the Gear reference run (read if present, else written)")
    ap.add_argument("--runs-dir", type=Path, default=None,
                    help="keep every hopper run here (<integrator>_<dt>.nc) and reuse it when "
                         "present, so runs made by separate processes can be compared later")
    ap.add_argument("--no-reference", action="store_true",
                    help="run (or load) only the --dts candidates, without the Gear run and "
                         "the comparison (with --runs-dir, to share the work out)")
    ap.add_argument("--dashpot-tolerance", type=float, default=None,
                    help="the candidates' protocol.dashpot_tolerance, m/s (implicit only; "
                         "default the schema's 1e-7)")
    ap.add_argument("--versus-default-tolerance", action="store_true",
                    help="with --dashpot-tolerance: compare each candidate with the implicit "
                         "run at its step and the default tolerance, not with Gear")
    ap.add_argument("--json", help="write the results to this file")
    a = ap.parse_args(argv)
    if a.dashpot_tolerance is not None and a.integrator != "implicit":
        ap.error("--dashpot-tolerance needs --integrator implicit")
    if a.versus_default_tolerance and (a.dashpot_tolerance is None or a.no_reference):
        ap.error("--versus-default-tolerance needs --dashpot-tolerance (and a comparison)")
    study = load_study(a.study)
    params = dict(study.tasks()[0].params)
    params.update({"hopper.D": a.D, "hopper.alpha": a.alpha, "grains.count": a.grains,
                   "protocol.duration": a.duration})
    params["protocol.average_start"] = min(params["protocol.average_start"], 0.5 * a.duration)
    dts = [float(x) for x in a.dts.split(",") if x.strip()]
    As = ([float(x) for x in a.As.split(",")] if a.As
          else [config_from_params(params).model.A])
    results = {"params": params, "integrator": a.integrator, "collisions": [], "runs": []}
    _collisions(params, a.integrator, dts, As, results)
    if a.skip_hopper:
        if a.json:
            write_text_atomic(a.json, json.dumps(results, indent=1, default=float))
        return 0

    print(f"## Hopper task D = {a.D:g}R, alpha = {a.alpha:g} deg, {a.grains} grains, "
          f"{a.duration} s of flow\n")
    if a.integrator == "gear4" and a.seed is None and dts:
        raise SystemExit("--integrator gear4 is the reference itself: give --seed for another "
                         "realisation")
    cand = params if a.seed is None else dict(params, seed=a.seed)
    label = a.integrator + ("" if a.seed is None else f" (seed {a.seed})")
    if a.dashpot_tolerance is not None:
        cand = dict(cand, **{"protocol.dashpot_tolerance": a.dashpot_tolerance})
        label += f" (tol {a.dashpot_tolerance:g})"
    runs = []
    for dt in dts:
        ds, w = _cached_run(cand, a.integrator, dt,
                            _run_path(a.runs_dir, a.integrator, dt, a.seed,
                                      a.dashpot_tolerance))
        runs.append((label, dt, ds, w))
        print(f"[converge] {a.integrator} {dt:g}: {w:.0f} s", file=sys.stderr, flush=True)
    if a.no_reference:
        for integ, dt, ds, w in runs:
            print(f"| {integ} | {dt:g} | {w:.0f} s | W {float(ds.flow_rate):.4g} kg/s |")
        return 0
    if a.versus_default_tolerance:
        for (_, dt, ds, w) in runs:
            ref, wall = _cached_run(params, "implicit", dt,
                                    _run_path(a.runs_dir, "implicit", dt, a.seed))
            _compare(results, [("implicit (default tolerance)", dt, ref, wall),
                               (label, dt, ds, w)], ref)
    else:
        ref_path = a.reference or _run_path(a.runs_dir, "gear4", 1e-6)
        ref, wall = _cached_run(params, "gear4", 1e-6, ref_path)
        _compare(results, [("gear4", 1e-6, ref, wall)] + runs, ref)
    if a.json:
        write_text_atomic(a.json, json.dumps(results, indent=1, default=float))
    return 0


def _compare(results, runs, ref):
    """Print the table of ``runs`` [(label, dt, dataset, wall s)] against ``ref`` and add
    their rows to ``results["runs"]``."""
    print("| integrator | dt (s) | wall (s) | W (kg/s) | W: p | profile | n_c | n_w | I_MF | "
          "I_MF: p | v_c within 2σ | v_w within 2σ | χ²/bin (c, w) | χ²: p (c, w) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    w_ref, e_ref = float(ref.flow_rate), float(ref.flow_rate_err)
    f = analysis.format_value_err
    for integ, dt, ds, w in runs:
        cmp = compare_profiles(ref, ds)
        row = {"integrator": integ, "dt": dt, "wall_s": w,
               "flow_rate": float(ds.flow_rate), "flow_rate_err": float(ds.flow_rate_err),
               "profiles": {}, "profiles_vs_gear": cmp}
        row["flow_rate_p"] = _p_differ(row["flow_rate"], row["flow_rate_err"], w_ref, e_ref)
        for prof in ds["profile"].values:
            d = ds.sel(profile=prof)
            c = cmp[str(prof)]
            row["profiles"][str(prof)] = {q: float(d[q]) for q in (
                "exponent_center", "exponent_center_err", "exponent_wall", "exponent_wall_err",
                "I_MF", "I_MF_err")}
            n_cell = {q: f(float(d[q]), float(d[q + "_err"]))
                      for q in ("exponent_center", "exponent_wall")}
            r = ref.sel(profile=prof)
            p_imf = _p_differ(float(d.I_MF), float(d.I_MF_err), float(r.I_MF),
                              float(r.I_MF_err))
            row["profiles"][str(prof)]["I_MF_p"] = p_imf
            print(f"| {integ} | {dt:g} | {w:.0f} | {f(row['flow_rate'], row['flow_rate_err'])} | "
                  f"{_fmt_p(row['flow_rate_p'])} | "
                  f"{prof} | {n_cell['exponent_center']} | {n_cell['exponent_wall']} | "
                  f"{f(float(d.I_MF), float(d.I_MF_err))} | {_fmt_p(p_imf)} | "
                  f"{c['center']['within_2sigma']} of {c['center']['bins']} | "
                  f"{c['wall']['within_2sigma']} of {c['wall']['bins']} | "
                  f"{c['center']['chi2_per_bin']:.2f}, {c['wall']['chi2_per_bin']:.2f} | "
                  f"{_fmt_p(c['center']['chi2_p'])}, {_fmt_p(c['wall']['chi2_p'])} |")
        results["runs"].append(row)


if __name__ == "__main__":
    sys.exit(main())
