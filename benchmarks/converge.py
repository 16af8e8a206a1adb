"""Convergence of the paper's physics at a larger time step (Verlet, or the implicit
integrator) against the paper's scheme (Gear, dt = 1e-6 s).

Usage::

    python benchmarks/converge.py [--study studies/demo.toml] [--D 8] [--alpha 60]
                                  [--grains 3000] [--duration 0.8] [--dts 5e-6,1e-5]
                                  [--integrator verlet|implicit|gear4] [--seed S]
                                  [--seeds S1,S2,...]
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

``--seeds S1,S2,...`` runs the reference and every candidate once per seed
(``DIR/<integrator>_<dt>_seed<S>[_tol<TOL>].nc`` with ``--runs-dir``: one file per run), pools
each scheme's runs (:func:`pool_runs`: their sums concatenated along ``replica`` and pooled by
``workflow.analysis.pool``, so the seeds' time blocks become the batches of one longer run) and
compares the pooled runs with the same statistics as one run; a second table gives each seed's
W, I_MF and exponents, their mean with the standard error from the seed-to-seed scatter
(:func:`seed_spread`) next to the pooled block error, and Welch's p-value of the per-seed values
against Gear's. The runs are shared out as with one seed: ``--seeds 1,2 --integrator gear4
--dts 1e-6 --no-reference`` runs only the Gear runs of seeds 1 and 2, ``--seeds 3 --integrator
implicit --dts 2.5e-5 --no-reference`` only the candidates of seed 3, and a last call with every
seed compares them from the files.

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
from scipy.stats import chi2, norm, ttest_ind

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


def _candidate(params, integrator, seed=None, tol=None):
    """The parameters of a candidate run and its label in the tables.

    Parameters
    ----------
    params : dict
        The task's parameters (the reference's).
    integrator : str
        The candidate scheme.
    seed : int, optional
        Its seed, when not the task's.
    tol : float, optional
        Its ``protocol.dashpot_tolerance`` (m/s), when not the default.

    Returns
    -------
    dict, str
        The parameters with ``seed`` and the tolerance set, and e.g. ``"implicit (tol 1e-06)"``.
    """
    cand = params if seed is None else dict(params, seed=seed)
    label = integrator + ("" if seed is None else f" (seed {seed})")
    if tol is not None:
        cand = dict(cand, **{"protocol.dashpot_tolerance": tol})
        label += f" (tol {tol:g})"
    return cand, label


#: the verdict's rule: a scheme passes when none of its p-values against the reference (W, I_MF
#: on both profiles, the four chi^2) is below this
PASS_P = 0.01
#: the seed table's quantities: W, then I_MF and the exponents per profile definition
SEED_QUANTITIES = ("I_MF", "exponent_center", "exponent_wall")


def _seed_runs(params, integrator, dt, seeds, runs_dir, tol=None):
    """The runs of one scheme at ``dt`` (s), one per seed, each through :func:`_cached_run`
    (its own file in ``runs_dir``, when given). Returns [(derived dataset, wall time in s)]."""
    out = []
    for seed in seeds:
        cand, _ = _candidate(params, integrator, seed, tol)
        ds, wall = _cached_run(cand, integrator, dt,
                               _run_path(runs_dir, integrator, dt, seed, tol))
        print(f"[converge] {integrator} {dt:g} seed {seed}: {wall:.0f} s", file=sys.stderr,
              flush=True)
        out.append((ds, wall))
    return out


def pool_runs(runs):
    """Several realisations of one scheme as one run.

    The raw sums and counts are concatenated along ``replica`` and pooled with
    :func:`workflow.analysis.pool`: every run's time blocks become batches of one longer run
    (the profiles are sum over all blocks of ``sum_v`` / sum of ``n``, an exact recombination,
    and the batch-means errors run over all the blocks; the realisations are independent, so
    their blocks are at least as independent as the blocks of one run), and the discharged mass
    is averaged over the runs (W is the mean of the runs' W; its batch-means error is that of
    the mean series, cut into as many batches as the pooled run has blocks, each a run's block
    over the number of runs long). Then everything is derived again, over the pooled run's
    default window.

    Parameters
    ----------
    runs : sequence of xarray.Dataset
        Raw or derived datasets of single runs with the same bins, blocks and sample times.

    Returns
    -------
    xarray.Dataset
        The derived pooled run (its ``block`` dimension the runs' blocks end to end). The final
        grain state (variables on ``grain``) is left out.

    Raises
    ------
    ValueError
        When the runs' bins or sample times differ.
    """
    raws = [ds.drop_vars([v for v in ds.data_vars
                          if v in analysis.DERIVED_VARIABLES or "grain" in ds[v].dims])
            for ds in runs]
    cube = xr.concat(raws, dim="replica", join="exact", coords="minimal", compat="override",
                     combine_attrs="drop_conflicts")
    return analysis.derive(analysis.pool(cube, "replica"))


def _seed_quantities(ds):
    """{key: (value, block error)} of one derived run: ``flow_rate`` (kg/s), and ``"<q> <profile>"``
    for q in :data:`SEED_QUANTITIES` (I_MF, the exponents: 1) and each profile definition."""
    out = {"flow_rate": (float(ds.flow_rate), float(ds.flow_rate_err))}
    for prof in ds["profile"].values:
        d = ds.sel(profile=prof)
        out.update({f"{q} {prof}": (float(d[q]), float(d[q + "_err"])) for q in SEED_QUANTITIES})
    return out


def seed_spread(runs, pooled, reference=None):
    """The spread of one scheme's realisations, next to its pooled run.

    Parameters
    ----------
    runs : sequence of xarray.Dataset
        The derived single runs, one per seed (n of them).
    pooled : xarray.Dataset
        Their pooled run (:func:`pool_runs`).
    reference : dict, optional
        The reference's :func:`seed_spread`, for the p-values.

    Returns
    -------
    dict
        Per quantity (``flow_rate`` in kg/s, ``"I_MF grid"``, ``"exponent_center band"``, ... in
        1): ``values`` and ``errors`` (each seed's, with its batch-means error, in the order of
        `runs`), ``mean``, ``scatter_err`` (the standard error of the mean from the
        seed-to-seed scatter, std(ddof=1) / sqrt(n); NaN for n < 2), ``mean_err`` (the same
        mean's error from the seeds' own errors, sqrt(sum err**2) / n: what the scatter should
        be if each seed's error were right), ``pooled`` and ``pooled_err`` (the pooled run's
        value and batch-means error); with `reference` also ``p_block`` (two-sided p of pooled
        minus the reference's pooled, the block errors taken as independent and Gaussian) and
        ``p_welch`` (Welch's t-test of the per-seed values against the reference's; NaN with
        fewer than two seeds on either side).
    """
    per_seed = [_seed_quantities(ds) for ds in runs]
    out = {}
    for key, (value, err) in _seed_quantities(pooled).items():
        vals, errs = (np.array([q[key][i] for q in per_seed]) for i in (0, 1))
        n = vals.size
        row = {"values": vals.tolist(), "errors": errs.tolist(), "mean": float(vals.mean()),
               "scatter_err": float(vals.std(ddof=1) / math.sqrt(n)) if n > 1 else math.nan,
               "mean_err": float(np.sqrt(np.sum(errs ** 2)) / n),
               "pooled": value, "pooled_err": err}
        if reference is not None:
            ref = reference[key]
            row["p_block"] = _p_differ(value, err, ref["pooled"], ref["pooled_err"])
            row["p_welch"] = (float(ttest_ind(vals, ref["values"], equal_var=False).pvalue)
                              if n > 1 and len(ref["values"]) > 1 else math.nan)
        out[key] = row
    return out


def smallest_p(row):
    """The smallest p-value of a row of :func:`_compare` against its reference, over W, I_MF on
    each profile definition and the centre and wall chi^2 of each: (p, what), e.g.
    ``(0.04, "W")`` or ``(0.2, "band centre chi2")``."""
    ps = [(row["flow_rate_p"], "W")]
    for prof, values in row["profiles"].items():
        ps.append((values["I_MF_p"], f"I_MF {prof}"))
        ps += [(c["chi2_p"], f"{prof} {band} chi2")
               for band, c in row["profiles_vs_gear"][prof].items()]
    return min(ps, key=lambda t: t[0] if t[0] == t[0] else math.inf)


def _main_seeds(a, params, dts, seeds, results):
    """``--seeds``: every scheme run once per seed, pooled (:func:`pool_runs`) and compared
    (:func:`_compare`), then the seed table (:func:`seed_spread`) and the verdicts; with
    ``--no-reference`` only the candidates' runs. Adds ``seeds``, and per row of
    ``results["runs"]`` the ``seed_walls_s``, the ``spread``, ``smallest_p`` (with
    ``smallest_p_of``) and ``verdict``, and writes ``--json``."""
    results["seeds"] = seeds
    tol = a.dashpot_tolerance
    label = _candidate(params, a.integrator, None, tol)[1]
    cands = [(dt, _seed_runs(params, a.integrator, dt, seeds, a.runs_dir, tol)) for dt in dts]
    if a.no_reference:
        for dt, runs in cands:
            for seed, (ds, w) in zip(seeds, runs):
                print(f"| {label} | {dt:g} | seed {seed} | {w:.0f} s | "
                      f"W {float(ds.flow_rate):.4g} kg/s |")
        return
    ref_runs = _seed_runs(params, "gear4", 1e-6, seeds, a.runs_dir)
    schemes = [("gear4", 1e-6, ref_runs)] + [(label, dt, runs) for dt, runs in cands]
    pooled = [pool_runs([ds for ds, _ in runs]) for _, _, runs in schemes]
    print(f"### Pooled over seeds {', '.join(map(str, seeds))} (wall: the seeds' total)\n")
    _compare(results, [(name, dt, ds, sum(w for _, w in runs))
                       for (name, dt, runs), ds in zip(schemes, pooled)], pooled[0])
    ref_spread = seed_spread([ds for ds, _ in ref_runs], pooled[0])
    print("\n### Seed by seed: their mean with the error from their scatter and from their own "
          "errors, the pooled run with its block error, p against Gear by the block errors and "
          "by Welch's t-test of the seeds\n")
    print("| integrator | dt (s) | quantity | per seed | mean (scatter) | mean (seeds' errors) | "
          "pooled (blocks) | p: blocks | p: Welch |")
    print("|---|---|---|---|---|---|---|---|---|")
    f = analysis.format_value_err
    for row, (name, dt, runs), ds in zip(results["runs"], schemes, pooled):
        first = name == "gear4"
        spread = ref_spread if first else seed_spread([d for d, _ in runs], ds, ref_spread)
        row.update(seed_walls_s=[w for _, w in runs], spread=spread)
        if not first:
            row["smallest_p"], row["smallest_p_of"] = smallest_p(row)
            row["verdict"] = "passes" if row["smallest_p"] >= PASS_P else "fails"
        for key, q in spread.items():
            ps = ("—", "—") if first else (_fmt_p(q["p_block"]), _fmt_p(q["p_welch"]))
            print(f"| {name} | {dt:g} | {key} | {', '.join(f'{v:.3f}' for v in q['values'])} | "
                  f"{f(q['mean'], q['scatter_err'])} | {f(q['mean'], q['mean_err'])} | "
                  f"{f(q['pooled'], q['pooled_err'])} | "
                  f"{ps[0]} | {ps[1]} |")
    print()
    for row in results["runs"][1:]:
        print(f"{row['integrator']} {row['dt']:g} s: smallest p {_fmt_p(row['smallest_p'])} "
              f"({row['smallest_p_of']}): {row['verdict']} (the rule: every p >= {PASS_P:g})")
    if a.json:
        write_text_atomic(a.json, json.dumps(results, indent=1, default=float))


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
    ap.add_argument("--seeds", default=None,
                    help="comma-separated seeds: the reference and every candidate run once "
                         "per seed, each scheme's runs pooled and the pooled runs compared, "
                         "with the seed-to-seed spread")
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
    seeds = [int(x) for x in a.seeds.split(",") if x.strip()] if a.seeds else []
    if seeds and (a.seed is not None or a.reference or a.versus_default_tolerance):
        ap.error("--seeds replaces --seed and --reference, and does not take "
                 "--versus-default-tolerance")
    if seeds and a.integrator == "gear4" and not a.no_reference:
        ap.error("--seeds with --integrator gear4 only runs the reference (--no-reference)")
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
    if seeds:
        _main_seeds(a, params, dts, seeds, results)
        return 0
    if a.integrator == "gear4" and a.seed is None and dts:
        raise SystemExit("--integrator gear4 is the reference itself: give --seed for another "
                         "realisation")
    cand, label = _candidate(params, a.integrator, a.seed, a.dashpot_tolerance)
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
