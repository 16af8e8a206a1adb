#!/usr/bin/env python
"""hopperflow against LAMMPS on the standard hopper case (issue 6).

The same case is built in both engines and run in one go, one after the other, each on one
core (OMP_NUM_THREADS=1, one MPI rank, no Numba threads):

* the alpha = 60 deg, D = 8R hopper of ``workflow.run.bench`` with the grains of its cached settled
  bed (``workflow.run.bench.settled_bed(N)``: the same positions and radii in every engine, all at
  rest);
* the paper's contact law and parameters (E = 1e8 Pa per body, E_eff = 5e7 Pa, A = 0.01 s,
  k_t = 100 N/m, gamma_t = 0.1 kg/s, mu_s = 0.8, mu_d = 0.6), density 8000 kg/m3,
  g = 10 m/s2 along -z, dt = 1e-6 s;
* engines: hopperflow with its Gear integrator (the paper's scheme) and with velocity Verlet;
  LAMMPS ``pair_style granular`` (hertz / viscoelastic / linear_history / limit_damping) and
  LAMMPS ``pair_style gran/hertz/history``, both with ``fix nve/sphere`` (velocity Verlet), a
  ``region cone`` + ``fix wall/gran/region`` for the cone and a ``fix wall/gran`` plane for the
  lid (unfixed to open the orifice). benchmarks/README.md gives the mapping line by line and
  where the models differ;
* protocol per engine: 200 steps untimed on the closed lid, then ``--repeats`` x ``--steps``
  steps timed (*settled*); open the orifice, 2000 steps untimed, ``--repeats`` x ``--steps``
  timed (*flowing*); medians in particle-steps per second (grains x steps / wall second);
* discharge: the engines in ``--discharge`` go on to ``--flow-time`` seconds after the
  opening; the mass below the orifice plane z_o is recorded every ``--sample`` steps (no
  grain is reinserted, so it is the net mass through z_o) and the rate is the least-squares
  slope from ``--rate-from`` seconds on;
* velocity profiles (issue 9): during the discharge every engine's velocities are binned
  every 0.005 s from ``--profile-from`` to ``--flow-time`` by hopperflow's own kernel
  (``sim.kernels.binning.accumulate_sample``, the bins of ``standard_config``: radial bin and
  band width 2R, cell 2R, 10 phi columns, 10 time blocks), the sums become a task-shaped
  dataset and ``workflow.analysis.derive`` gives v_c, v_w, I_LMF, I_MF, the exponents and W
  under both profile definitions (grid, band), over one rho window for all engines; printed
  with a bin-by-bin comparison, stored in the JSON, drawn with ``--figure``
  (benchmarks/peer_profiles.py).

The engine adapters and the LAMMPS environment are in benchmarks/peers.py. ``--jobs 2`` runs
the engines in worker processes side by side (discharge only, ``--repeats 0``).

Usage: ``python benchmarks/compare_lammps.py [--grains 20000] [--flow-time 0.2] [--json F]``.
LAMMPS: ``pip install -e '.[lammps]'`` (the PyPI packages ``lammps`` and ``mpich``); the
script puts the folder of mpich's libmpi on LD_LIBRARY_PATH itself (it re-executes itself
with that environment).
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

try:                        # python -m benchmarks.compare_lammps
    from .peers import (DT, Case, HopperflowEngine, LammpsEngine, ensure_environment,
                        load_average, machine_info, open_lammps)
except ImportError:         # python benchmarks/compare_lammps.py, or imported from tests/
    from peers import (DT, Case, HopperflowEngine, LammpsEngine, ensure_environment,
                       load_average, machine_info, open_lammps)

WARMUP_STEPS = 200
FLOW_UNTIMED = 2000
ENGINES = ("gear4", "verlet", "granular", "hertz_history")
LABELS = {"gear4": "hopperflow gear4", "verlet": "hopperflow verlet",
          "granular": "LAMMPS granular", "hertz_history": "LAMMPS gran/hertz/history"}


# ----------------------------------------------------------------------------- checks
def mapping_check(case, coeffs, workdir):
    """Forces of single contacts (no gravity, first force evaluation, so the tangential
    spring is still zero) in hopperflow and in both LAMMPS styles: grain-grain at the typical
    contact radius and at twice it, grain on the lid. Each at rest (elastic normal force
    only) and with v_n = 0.05 m/s approach and v_t = 0.05 m/s slide (damped normal force,
    tangential damping). Returns rows {case, engine, Fn_elastic, Fn, Ft}."""
    import numpy as np
    R = case.R
    vn, vt = 0.05, 0.05
    rows = []
    a_p = coeffs["a_typ"]["pair"]
    a_l = coeffs["a_typ"]["lid"]
    reff = 0.5 * R
    zc = case.z_o + 0.5 * (case.height - case.z_o)          # away from the walls
    setups = []
    for label, a in (("pair, a = a_typ", a_p), ("pair, a = 2 a_typ", 2 * a_p)):
        delta = a * a / reff
        pos = np.array([[0.0, 0.0, zc], [2 * R - delta, 0.0, zc]])
        vel = np.array([[0.0, 0.0, 0.0], [-vn, vt, 0.0]])
        setups.append((label, pos, np.array([R, R]), vel, False, 1, 0, 1))
    delta = a_l * a_l / R
    pos = np.array([[0.0, 0.0, case.z_o + R - delta]])
    vel = np.array([[vt, 0.0, -vn]])
    setups.append(("grain on the lid, a = a_typ(lid)", pos, np.array([R]), vel, True, 0, 2, 0))
    for label, pos, rad, vel, walls, k, ni, ti in setups:
        sub = Case.__new__(Case)
        sub.__dict__.update(case.__dict__)
        sub.pos, sub.rad = pos, rad
        res = {}
        for moving in (False, True):
            v = vel if moving else np.zeros_like(vel)
            forces = {"hopperflow": HopperflowEngine(sub, "verlet", velocity=v, walls=walls,
                                                     gravity=False).force()}
            for style in ("granular", "hertz_history"):
                lm = LammpsEngine(sub, style, coeffs, workdir, velocity=v, walls=walls,
                                  gravity=False)
                lm.L.command("run 0 post no")
                forces[style] = lm.force()
                lm.close()
            for eng, f in forces.items():
                d = res.setdefault(eng, {"case": label, "engine": eng})
                if moving:
                    d["Fn"], d["Ft"] = float(f[k, ni]), float(f[k, ti])
                else:
                    d["Fn_elastic"] = float(f[k, ni])
        rows.extend(res.values())
    return rows


# ----------------------------------------------------------------------------- protocol
def run_engine(name, case, coeffs, workdir, steps, repeats, flow_time, sample, log,
               profile_window=None):
    """Settled and flowing timings, then (flow_time > 0) the discharge series; with
    ``profile_window = (t_start, t_end)`` the velocities are binned every 0.005 s in that
    window after the opening (``res["profiles"]``, a :class:`peer_profiles.ProfileSampler`)."""
    if workdir is None:                                      # in a worker process
        with tempfile.TemporaryDirectory(prefix="compare_lammps-") as tmp:
            return run_engine(name, case, coeffs, tmp, steps, repeats, flow_time, sample,
                              log or _log, profile_window)
    sampler = None
    if profile_window is not None and flow_time > 0:
        from peer_profiles import ProfileSampler
        sampler = ProfileSampler(case.cfg, case.height, profile_window[0],
                                 min(profile_window[1], flow_time), DT)
    if name in ("gear4", "verlet"):
        eng = HopperflowEngine(case, name)
    else:
        eng = LammpsEngine(case, name, coeffs, workdir)
    res = {"engine": name, "label": LABELS[name]}
    if isinstance(eng, LammpsEngine):
        res["lammps_commands"] = eng.commands

    def timed(n):
        t0 = time.perf_counter()
        eng.run(n)
        return case.n * n / (time.perf_counter() - t0)

    t_start = time.perf_counter()
    eng.run(WARMUP_STEPS)
    res["settled_runs"] = [timed(steps) for _ in range(repeats)]
    res["settled_pair_contacts"] = eng.pair_contacts()
    eng.open()
    mass = eng.mass()
    z_o = case.z_o
    below = eng.z() < z_o
    series_t, series_m, series_n = [0.0], [float(mass[below].sum())], [int((~below).sum())]
    since = 0

    def advance(n, time_it=False):
        nonlocal since
        rate = timed(n) if time_it else (eng.run(n) or None)
        since += n
        below = eng.z() < z_o
        series_t.append(since * DT)
        series_m.append(float(mass[below].sum()))
        series_n.append(int((~below).sum()))
        if sampler is not None and sampler.next_sample(since) == since:
            sampler.add(since, eng.position(), eng.velocity())
        return rate

    left = FLOW_UNTIMED
    while left > 0:
        k = min(sample, left)
        advance(k)
        left -= k
    res["flowing_runs"] = [advance(steps, time_it=True) for _ in range(repeats)]
    res["flowing_pair_contacts"] = eng.pair_contacts()
    res["timing_wall_s"] = time.perf_counter() - t_start
    if repeats:
        res["settled"] = statistics.median(res["settled_runs"])
        res["flowing"] = statistics.median(res["flowing_runs"])
        log(f"  {LABELS[name]:28s} settled {res['settled'] / 1e6:7.3f}  flowing "
            f"{res['flowing'] / 1e6:7.3f} M particle-steps/s  (runs: "
            + ", ".join(f"{x / 1e6:.3f}" for x in res["settled_runs"]) + " | "
            + ", ".join(f"{x / 1e6:.3f}" for x in res["flowing_runs"]) + ")")
    if flow_time > 0:
        t0 = time.perf_counter()
        total = int(round(flow_time / DT))
        last_log = t0
        if sampler is not None and sampler.start_step < since:
            raise ValueError(f"the profile window starts at {sampler.t_start} s, before the "
                             f"discharge sampling does ({since * DT} s after the opening)")
        while since < total:
            k = min(sample, total - since)
            nxt = None if sampler is None else sampler.next_sample(since + 1)
            if nxt is not None:
                k = min(k, nxt - since)
            advance(k)
            if time.perf_counter() - last_log > 60:
                last_log = time.perf_counter()
                log(f"    {LABELS[name]}: t = {since * DT:.4f} s after opening, "
                    f"{series_m[-1]:.4g} kg through z_o ({last_log - t_start:.0f} s)")
        res["discharge_wall_s"] = time.perf_counter() - t0
        res["series_t"] = series_t
        res["series_m"] = series_m
        res["series_n"] = series_n
        if sampler is not None:
            res["profiles"] = sampler
            res["final"] = (eng.position(), eng.velocity())
    eng.close()
    return res


def _log(*x):
    print(*x, flush=True)


def discharge_rate(t, m, t_from):
    import numpy as np
    t, m = np.asarray(t), np.asarray(m)
    c = t >= t_from
    if c.sum() < 3:
        return None
    slope = np.polyfit(t[c], m[c], 1)[0]
    return float(slope)


# ----------------------------------------------------------------------------- report
def fmt_m(x):
    return "–" if x is None else f"{x / 1e6:.3f}"


def fmt_rate(rate):
    """A discharge rate in kg/s; "–" when there is none (fewer than 3 samples in the window)."""
    return "–" if rate is None else f"{rate:.4f}"


def fmt_r(x, y):
    return "–" if x is None or not y else f"{x / y:.2f}"


def report(out):
    def cpg(r):
        c = [r.get("settled_pair_contacts"), r.get("flowing_pair_contacts")]
        if None in c:
            return "–"
        return f"{2 * c[0] / out['grains']:.3f} / {2 * c[1] / out['grains']:.3f}"

    lines = []
    m = out["machine"]
    lines.append(f"**hopperflow vs LAMMPS**, standard hopper (alpha = 60 deg, D = 8R), "
                 f"N = {out['grains']}, dt = {DT:g} s, one core each")
    lines.append("")
    lines.append(f"machine: {m['cpu']} ({m['cores']} cores), load average before "
                 f"{out['load_before']}, after {out['load_after']}; LAMMPS "
                 f"{out['lammps_version']}; hopperflow {out['hopperflow_version']}; "
                 f"{out['repeats']} x {out['steps']} steps per phase, medians")
    lines.append("")
    eng = {r["engine"]: r for r in out["engines"]}
    g4 = eng.get("gear4", {})
    vv = eng.get("verlet", {})
    timed = [n for n in ENGINES if n in eng and "settled" in eng[n]]
    if timed:
        lines.append("| engine | integrator | settled M p-steps/s | flowing M p-steps/s | "
                 "settled / gear4 | flowing / gear4 | settled / hf verlet | "
                     "flowing / hf verlet | pair contacts / grain |")
        lines.append("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for name in timed:
        r = eng[name]
        integ = "Gear 5-value" if name == "gear4" else "velocity Verlet"
        lines.append(
            f"| {LABELS[name]} | {integ} | {fmt_m(r['settled'])} | {fmt_m(r['flowing'])} | "
            f"{fmt_r(r['settled'], g4.get('settled'))} | "
            f"{fmt_r(r['flowing'], g4.get('flowing'))} | "
            f"{fmt_r(r['settled'], vv.get('settled'))} | "
            f"{fmt_r(r['flowing'], vv.get('flowing'))} | {cpg(r)} |")
    dis = out.get("discharge", {})
    if dis:
        lines.append("")
        ref = dis.get("gear4", {}).get("rate")
        lines.append(f"Discharge through z_o, flow time {out['flow_time']} s after opening, "
                     f"rate = slope from t = {out['rate_from']} s on:")
        lines.append("")
        lines.append("| engine | rate kg/s | grains through z_o (window) | vs gear4 | "
                     "within 15 % | wall time s |")
        lines.append("|---|---:|---:|---:|---|---:|")
        for name in ENGINES:
            if name not in dis:
                continue
            d = dis[name]
            rate = d["rate"]
            ok = ("–" if not (rate and ref) else
                  "yes" if abs(rate / ref - 1) <= 0.15 else "**no**")
            lines.append(f"| {LABELS[name]} | {fmt_rate(rate)} | "
                         f"{d['grains_window']:.0f} | {fmt_r(rate, ref)} | {ok} | "
                         f"{d['wall_s']:.0f} |")
    chk = out.get("mapping_check")
    if chk:
        lines.append("")
        lines.append("Single-contact check (first force evaluation, v_n = v_t = 0.05 m/s; "
                     "LAMMPS / hopperflow):")
        lines.append("")
        lines.append("| contact | style | F_n elastic | F_n damped | F_t damping |")
        lines.append("|---|---|---:|---:|---:|")
        by = {}
        for row in chk:
            by.setdefault(row["case"], {})[row["engine"]] = row
        for case, d in by.items():
            h = d["hopperflow"]
            for style in ("granular", "hertz_history"):
                x = d[style]
                lines.append(f"| {case} | {style} | {x['Fn_elastic'] / h['Fn_elastic']:.3f} | "
                             f"{x['Fn'] / h['Fn']:.3f} | {x['Ft'] / h['Ft']:.3f} |")
    return "\n".join(lines)


def run_engines(order, case, coeffs, workdir, a, engines, discharge, profile_window, log):
    """Run the engines one after the other, or (``a.jobs`` > 1) in worker processes side by
    side; yields (name, result) in ``order``."""
    jobs = []
    for name in order:
        reps = a.repeats if name in engines else 0
        flow = a.flow_time if name in discharge else 0.0
        jobs.append((name, (name, case, coeffs, workdir, a.steps, reps, flow, a.sample, log,
                            profile_window)))
    if a.jobs <= 1:
        for name, args in jobs:
            log(f"running {LABELS[name]} ...")
            yield name, run_engine(*args)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    with ProcessPoolExecutor(max_workers=a.jobs,
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = []
        for name, args in jobs:
            log(f"running {LABELS[name]} (in a worker process) ...")
            futures.append((name, pool.submit(run_engine, *args[:3], None, *args[4:8], None,
                                              args[9])))
        for name, fut in futures:
            yield name, fut.result()


def profiles_section(out, raws, a):
    """Derive, compare, store (JSON, NetCDF) and draw the engines' velocity profiles; returns
    the Markdown."""
    try:
        from . import peer_profiles as pp
    except ImportError:
        import peer_profiles as pp
    derived, window = pp.derive_all(raws)
    names = list(derived)
    ref = names[0]
    comparison = {f"{LABELS[b]} vs {LABELS[ref]}": pp.bin_comparison(derived, ref, b, window)
                  for b in names[1:]}
    text = pp.report(derived, LABELS, window, comparison)
    out["velocity_profiles"] = {
        "window_s": [a.profile_from, a.flow_time], "sample_interval_s": pp.SAMPLE_INTERVAL,
        "snapshots": {k: int(v.attrs["snapshots"]) for k, v in raws.items()},
        "rho_window_m": {p: list(pp.window_of(window, p)) for p in analysis_profiles(derived)},
        "summary": pp.summary_rows(derived),
        "bin_by_bin": comparison, "profiles": pp.profile_arrays(derived),
        "report_markdown": text}
    if a.figure:
        pp.figure(derived, LABELS, window, a.figure,
                  title=f"N = {out['grains']}, D = 8R, alpha = 60 deg, velocities every "
                        f"{pp.SAMPLE_INTERVAL} s over {a.profile_from}-{a.flow_time} s after "
                        "the opening")
    return text


def analysis_profiles(derived):
    from workflow.analysis import PROFILE
    return [str(p) for p in next(iter(derived.values()))[PROFILE].values]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--grains", type=int, default=20000, help="grains (default 20000)")
    p.add_argument("--steps", type=int, default=1000, help="steps per timed repetition")
    p.add_argument("--repeats", type=int, default=5, help="timed repetitions per phase")
    p.add_argument("--engines", default=",".join(ENGINES),
                   help=f"engines to time, comma-separated from {','.join(ENGINES)}")
    p.add_argument("--flow-time", type=float, default=0.2,
                   help="discharge: seconds after the opening (default 0.2; 0: no discharge)")
    p.add_argument("--discharge", default="gear4,granular",
                   help="engines that go on to --flow-time (default gear4,granular)")
    p.add_argument("--rate-from", type=float, default=None,
                   help="fit the discharge rate from this time after opening on (default "
                        "flow-time / 4)")
    p.add_argument("--sample", type=int, default=1000,
                   help="steps between discharge samples (default 1000)")
    p.add_argument("--mu", choices=("mu_d", "mu_s"), default="mu_d",
                   help="the one LAMMPS friction coefficient (default mu_d)")
    p.add_argument("--hf-mu-s", type=float, default=None,
                   help="override hopperflow's mu_s (e.g. 0.6 = mu_d: one friction "
                        "coefficient, as in LAMMPS) to isolate the friction difference")
    p.add_argument("--jitter", type=float, default=0.0,
                   help="displace every grain by a random vector of this rms size, m "
                        "(e.g. 1e-7: another realization of the same discharge, same for "
                        "every engine; default 0)")
    p.add_argument("--no-check", action="store_true", help="skip the single-contact check")
    p.add_argument("--json", metavar="FILE", help="write every figure to FILE")
    p.add_argument("--profile-from", type=float, default=0.1,
                   help="velocity profiles: bin every engine's velocities every 0.005 s from "
                        "this time after the opening to --flow-time (default 0.1 s)")
    p.add_argument("--no-profiles", action="store_true",
                   help="no velocity profiles (the discharge clock only)")
    p.add_argument("--figure", metavar="PNG",
                   help="velocity profiles: write the side-by-side figure to PNG")
    p.add_argument("--profiles-nc", metavar="DIR",
                   help="velocity profiles: write each engine's task-like dataset to "
                        "DIR/<engine>.nc (for workflow.analysis)")
    p.add_argument("--jobs", type=int, default=1,
                   help="run the engines in this many processes side by side (needs "
                        "--repeats 0: timings want a core each, alone; default 1)")
    a = p.parse_args(argv)
    engines = [e for e in a.engines.split(",") if e]
    discharge = [e for e in a.discharge.split(",") if e] if a.flow_time > 0 else []
    for e in engines + discharge:
        if e not in ENGINES:
            p.error(f"unknown engine {e!r}: expected one of {', '.join(ENGINES)}")
    if a.grains < 100 or a.steps < 1 or a.repeats < 0 or a.sample < 1:
        p.error("expected --grains >= 100, --steps >= 1, --repeats >= 0, --sample >= 1")
    if a.jobs < 1 or (a.jobs > 1 and a.repeats > 0):
        p.error("--jobs > 1 needs --repeats 0 (timings run alone, one core each)")
    profile_window = None
    if discharge and not a.no_profiles:
        untimed = FLOW_UNTIMED + a.repeats * a.steps          # steps before the discharge loop
        if a.profile_from < untimed * DT - 1e-12 or a.profile_from >= a.flow_time:
            p.error(f"--profile-from must lie in [{untimed * DT:g}, --flow-time) s (the "
                    f"timings and the untimed steps come first), or use --no-profiles")
        every = round(0.005 / DT)
        if abs(a.profile_from / DT - every * round(a.profile_from / DT / every)) > 1e-6:
            p.error("--profile-from must be a multiple of the 0.005 s sample interval")
        profile_window = (a.profile_from, a.flow_time)
    ensure_environment(__file__)
    rate_from = a.flow_time / 4 if a.rate_from is None else a.rate_from

    import sim
    log = lambda *x: print(*x, flush=True)                  # noqa: E731
    load_before = load_average()
    t_all = time.perf_counter()
    case = Case(a.grains, log)
    if a.jitter > 0:
        import numpy as np
        rng = np.random.default_rng(20240601)
        case.pos = case.pos + rng.normal(scale=a.jitter / 3 ** 0.5, size=case.pos.shape)
    if a.hf_mu_s is not None:
        import dataclasses
        case.model = dataclasses.replace(case.model, mu_s=a.hf_mu_s)
    mu = getattr(case.model, a.mu)
    coeffs = case.lammps_coefficients(mu)
    t = case.typical
    log(f"compare_lammps: {case.n} grains, cone height {case.height:.4f} m, z_o = "
        f"{case.z_o:.4f} m; typical contact radius a (median in the settled bed): pair "
        f"{t['pair_a']['median']:.3e} m (10-90 %: {t['pair_a']['p10']:.2e}.."
        f"{t['pair_a']['p90']:.2e}), cone {t['cone_a']['median']:.3e} m, lid "
        f"{coeffs['a_typ']['lid']:.3e} m; LAMMPS mu = {a.mu} = {mu}")
    L = open_lammps()
    lammps_version = L.version()
    L.close()
    # compile / load the Numba kernels before any timing
    import numpy as np
    for integ in ("gear4", "verlet"):
        sim.Simulation([[0, 0, 0.006], [0.0101, 0, 0.006]], [0.005, 0.005],
                       sim.ContactModel(), walls=[sim.Plane()], integrator=integ).run(2)
    out = {"grains": case.n, "hopperflow_model": case.model.to_dict(),
           "jitter": a.jitter, "steps": a.steps, "repeats": a.repeats, "dt": DT,
           "flow_time": a.flow_time, "rate_from": rate_from, "mu_lammps": a.mu,
           "machine": machine_info(), "lammps_version": lammps_version,
           "hopperflow_version": sim.__version__, "cone_height": case.height,
           "z_orifice": case.z_o, "typical_contacts": t, "coefficients": coeffs,
           "engines": [], "discharge": {}}
    with tempfile.TemporaryDirectory(prefix="compare_lammps-") as workdir:
        if not a.no_check:
            out["mapping_check"] = mapping_check(case, coeffs, workdir)
        order = [e for e in ENGINES
                 if (e in engines and a.repeats > 0) or e in discharge]
        raws = {}
        for name, r in run_engines(order, case, coeffs, workdir, a, engines, discharge,
                                   profile_window, log):
            out["engines"].append({k: v for k, v in r.items()
                                   if k not in ("series_t", "series_m", "series_n",
                                                "profiles", "final")})
            if "profiles" in r:
                from peer_profiles import profile_dataset
                raws[name] = profile_dataset(
                    r["profiles"], r["series_t"], r["series_m"], r["series_n"], case.rad,
                    *r["final"], engine=name, source=LABELS[name])
                if a.profiles_nc:                    # before the analysis: the sums are kept
                    from workflow.run.task import write_atomic
                    write_atomic(raws[name], Path(a.profiles_nc) / f"{name}.nc")
            if "series_t" in r:
                rate = discharge_rate(r["series_t"], r["series_m"], rate_from)
                ts, ms = np.array(r["series_t"]), np.array(r["series_m"])
                m_from = float(np.interp(rate_from, ts, ms))
                out["discharge"][name] = {
                    "rate": rate, "wall_s": r["discharge_wall_s"] + r["timing_wall_s"],
                    "mass_total": float(ms[-1]),
                    "grains_window": (float(ms[-1]) - m_from) / float(case.mass.mean()),
                    "t": r["series_t"], "m": r["series_m"]}
                log(f"  {LABELS[name]}: discharge rate {fmt_rate(rate)} kg/s, "
                    f"{ms[-1]:.4g} kg through z_o in {a.flow_time} s "
                    f"({r['discharge_wall_s']:.0f} s wall)")
    out["load_after"] = load_average()
    out["load_before"] = load_before
    out["total_wall_s"] = time.perf_counter() - t_all
    dis = out["discharge"]
    if "gear4" in dis and dis["gear4"]["rate"]:
        out["discharge_agreement"] = {
            k: v["rate"] / dis["gear4"]["rate"] for k, v in dis.items() if v["rate"]}
    text = report(out)
    if raws:
        text += "\n\n" + profiles_section(out, raws, a)
    print()
    print(text)
    print(f"\n(total {out['total_wall_s']:.0f} s)")
    out["report_markdown"] = text
    if a.json:
        from sim.atomic import write_text_atomic
        write_text_atomic(a.json, json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
