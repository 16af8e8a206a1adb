"""``hopper bench``: engine throughput on the standard hopper case.

The case: the alpha = 60 deg, D = 8R hopper with the paper's grains and contact law, N grains
(default 20000). The timed part uses the paper's model with the chosen integrator and step
(default: the paper's Gear scheme at dt = 1e-6 s; ``--integrator``, ``--dt``, and for the
implicit integrator ``--dashpot-tolerance``):

1. *settled*: the bed at rest on the closed lid;
2. *flowing*: right after the lid is removed (the first 2000 steps after opening untimed).

Each phase is timed ``--repeats`` times for ``--steps`` steps; the medians are reported in
particle-steps per second (grains x steps / wall second). Numba compilation (or loading its
cache) is timed separately, before anything else. The result is added to
``<output>/.bench.json`` for ``hopper plan``, one entry per integrator and step (and dashpot
tolerance; :mod:`workflow.run.benchrecord`): a bench of another integrator or step keeps the
others.

Settling the bed with the paper's protocol (a sparse lattice, 0.5 s at dt = 1e-6 s) would take
far longer than the benchmark itself, so the bed is settled once with a documented cheaper
protocol and cached in ``~/.cache/hopperflow`` (or ``$HOPPERFLOW_CACHE``): a dense lattice
(spacing 2.31 R), velocity Verlet at dt = 5e-6 s with the paper's contact law, 0.2 s.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np

import sim
from sim.hopper import HopperConfig, hopper_walls, lattice_fill
from sim import DASHPOT_TOLERANCE_RANGE as TOL_V_RANGE, DEFAULT_DASHPOT_TOLERANCE as TOL_V

from sim.atomic import atomic_write
from .benchrecord import DEFAULT_DT, DEFAULT_INTEGRATOR, describe_key, save_entry

R = 0.005
SETTLE_DT = 5e-6
SETTLE_TIME = 0.2
SETTLE_SPACING = 2.2 * 1.05          # in R: a dense lattice, little free fall


def cache_dir() -> Path:
    d = Path(os.environ.get("HOPPERFLOW_CACHE", Path.home() / ".cache" / "hopperflow"))
    d.mkdir(parents=True, exist_ok=True)
    return d


def standard_config(n_grains: int) -> HopperConfig:
    return HopperConfig(n_grains=n_grains, orifice_diameter=8 * R, alpha_deg=60.0,
                        lattice_spacing=SETTLE_SPACING * R, seed=12345)


def settled_bed(n_grains: int, log=print):
    """Positions (N, 3), radii (N,) and cone height of the settled standard bed (cached)."""
    cfg = standard_config(n_grains)
    key = hashlib.sha256(json.dumps([cfg.fingerprint(), SETTLE_DT, SETTLE_TIME, sim.__version__],
                                    sort_keys=True).encode()).hexdigest()[:12]
    path = cache_dir() / f"bench-bed-{n_grains}-{key}.npz"
    if path.exists():
        with np.load(path) as z:
            return z["position"], z["radius"], float(z["height"]), True
    pos, height = lattice_fill(cfg)
    rng = np.random.default_rng(cfg.seed)
    rad = R * rng.uniform(1 - cfg.polydispersity, 1 + cfg.polydispersity, n_grains)
    cone, lid = hopper_walls(cfg, height)
    s = sim.Simulation(pos, rad, cfg.model, walls=[cone, lid], dt=SETTLE_DT,
                       integrator="verlet")
    t0 = time.perf_counter()
    log(f"settling the bench bed once ({n_grains} grains, {SETTLE_TIME} s of velocity Verlet "
        f"at dt = {SETTLE_DT:g} s; cached in {path.parent}) ...")
    steps = int(round(SETTLE_TIME / SETTLE_DT))
    for k in range(10):
        s.run(steps // 10)
        log(f"  settle {100 * (k + 1) // 10:3d} %  kinetic energy {s.kinetic_energy():.3g} J  "
            f"({time.perf_counter() - t0:.0f} s)")
    with atomic_write(path) as fh:
        np.savez(fh, position=s.position, radius=s.radius, height=height)
    return s.position, s.radius, height, False


def compile_time() -> float:
    """Seconds to compile (or load from cache) the kernels, measured on a tiny system."""
    t0 = time.perf_counter()
    for integ in sim.INTEGRATORS:
        s = sim.Simulation([[0, 0, 0.006], [0.0101, 0, 0.006]], [R, R], sim.ContactModel(),
                           walls=[sim.Plane(), sim.Disk(z=0.0, radius=0.1)], integrator=integ)
        s.run(2)
    return time.perf_counter() - t0


def _time_phase(s, steps, repeats):
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        s.run(steps)
        rates.append(s.n * steps / (time.perf_counter() - t0))
    return rates


def bench_simulation(pos, rad, height, n_grains, threads=1, integrator=DEFAULT_INTEGRATOR,
                     dt=DEFAULT_DT, dashpot_tolerance=TOL_V, chunks=None, skin_lookahead=None):
    """The engine on the settled standard bed (:func:`settled_bed`), lid closed."""
    cfg = standard_config(n_grains)
    cone, lid = hopper_walls(cfg, height)
    return sim.Simulation(pos, rad, cfg.model, walls=[cone, lid], dt=dt, integrator=integrator,
                          threads=threads, dashpot_tolerance=dashpot_tolerance, chunks=chunks,
                          skin_lookahead=skin_lookahead)


def _phases(pos, rad, height, n_grains, steps, repeats, threads, integrator=DEFAULT_INTEGRATOR,
            dt=DEFAULT_DT, dashpot_tolerance=TOL_V):
    """Time the settled and the flowing phase; returns (settled rates, flowing rates, settled
    (pair, wall) contacts, neighbour-list rebuilds while flowing was timed, sim)."""
    s = bench_simulation(pos, rad, height, n_grains, threads, integrator, dt, dashpot_tolerance)
    lid = s.walls[1]
    s.run(200)                                            # warm-up
    settled = _time_phase(s, steps, repeats)
    contacts_settled = s.n_contacts
    s.set_wall_active(lid, False)
    s.run(2000)
    s.stats(reset=True)
    rebuilds0 = s.stats().rebuilds
    flowing = _time_phase(s, steps, repeats)
    flowing_rebuilds = s.stats().rebuilds - rebuilds0
    return settled, flowing, contacts_settled, flowing_rebuilds, s


def run_bench(n_grains=20000, steps=1000, repeats=5, threads=1, log=print,
              integrator=DEFAULT_INTEGRATOR, dt=DEFAULT_DT, dashpot_tolerance=TOL_V) -> dict:
    """Run the benchmark and return its figures (see the module docstring). With
    ``threads`` > 1 the serial engine is timed in the same run, for the speed-up.
    ``dashpot_tolerance`` (m/s) is the implicit integrator's (``protocol.dashpot_tolerance``);
    an implicit result records it."""
    t_compile = compile_time()
    pos, rad, height, cached = settled_bed(n_grains, log=log)
    settled, flowing, contacts_settled, flowing_rebuilds, s = _phases(
        pos, rad, height, n_grains, steps, repeats, threads, integrator, dt, dashpot_tolerance)
    pairs, walls = s.n_contacts
    stats = s.stats()
    extra = {}
    if threads > 1:
        s1, f1, _, _, _ = _phases(pos, rad, height, n_grains, steps, repeats, 1, integrator, dt,
                                  dashpot_tolerance)
        extra = {"serial_particle_steps_per_s": statistics.median(f1),
                 "serial_settled_particle_steps_per_s": statistics.median(s1),
                 "threads_speedup": statistics.median(flowing) / statistics.median(f1),
                 "threads_speedup_settled": statistics.median(settled) / statistics.median(s1)}
    return {
        "particle_steps_per_s": statistics.median(flowing),
        "settled_particle_steps_per_s": statistics.median(settled),
        "flowing_runs": flowing,
        "settled_runs": settled,
        "grains": n_grains,
        "steps": steps,
        "repeats": repeats,
        "integrator": integrator,
        "threads": threads,
        "chunks": s.chunks,
        "dt": dt,
        **({"dashpot_tolerance": dashpot_tolerance} if integrator == "implicit" else {}),
        "simulated_s_per_wall_s": statistics.median(flowing) * dt / n_grains,
        "dashpot_sweeps_max": stats.dashpot_sweeps,
        "contacts_per_grain": (2 * pairs + walls) / n_grains,
        "contacts_per_grain_settled": (2 * contacts_settled[0] + contacts_settled[1]) / n_grains,
        "list_entries_per_grain": stats.list_entries / n_grains,
        "list_capacity_per_grain": stats.list_capacity / n_grains,
        "rebuilds": stats.rebuilds,
        "flowing_rebuilds": flowing_rebuilds,
        "flowing_steps_per_rebuild": (steps * repeats / flowing_rebuilds if flowing_rebuilds
                                      else None),
        "compile_s": t_compile,
        "bed_from_cache": cached,
        "engine_bytes_per_grain": stats.nbytes / n_grains,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "hopperflow_version": sim.__version__,
        **extra,
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="hopper bench", description=__doc__.split("\n")[0])
    p.add_argument("--grains", type=int, default=20000, help="number of grains (default 20000)")
    p.add_argument("--steps", type=int, default=1000, help="steps per timed repetition")
    p.add_argument("--repeats", type=int, default=5, help="timed repetitions per phase")
    p.add_argument("--threads", type=int, default=1,
                   help="engine threads; with more than 1 the serial engine is timed too and "
                        "the speed-up printed (default 1)")
    p.add_argument("--integrator", default=DEFAULT_INTEGRATOR, choices=sorted(sim.INTEGRATORS),
                   help=f"time integrator (default {DEFAULT_INTEGRATOR}, the paper's)")
    p.add_argument("--dt", type=float, default=DEFAULT_DT,
                   help=f"time step, s (default {DEFAULT_DT:g})")
    p.add_argument("--dashpot-tolerance", type=float, default=None,
                   help=f"implicit only: the dashpot solve's tolerance, m/s "
                        f"(protocol.dashpot_tolerance; default {TOL_V:g})")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--output", default="outputs",
                   help="folder whose .bench.json gets this result for `hopper plan`, one "
                        "entry per integrator and step (and dashpot tolerance; default "
                        "outputs)")
    a = p.parse_args(argv)
    if a.grains < 100:
        p.error("--grains: expected at least 100")
    if a.steps < 1 or a.repeats < 1:
        p.error("--steps and --repeats: expected >= 1")
    if not (a.dt > 0 and a.dt < 1e-3):
        p.error(f"--dt: expected a step in s between 0 and 1e-3, got {a.dt!r}")
    if a.dashpot_tolerance is not None:
        if a.integrator != "implicit":
            p.error("--dashpot-tolerance: only the implicit integrator has a dashpot solve")
        lo, hi = TOL_V_RANGE
        if not lo <= a.dashpot_tolerance <= hi:
            p.error(f"--dashpot-tolerance: expected {lo:g} to {hi:g} m/s, "
                    f"got {a.dashpot_tolerance!r}")
    tol = TOL_V if a.dashpot_tolerance is None else a.dashpot_tolerance
    import numba
    if not 1 <= a.threads <= numba.config.NUMBA_NUM_THREADS:
        p.error(f"--threads: expected 1 to {numba.config.NUMBA_NUM_THREADS}")
    log = (lambda *x: print(*x, file=sys.stderr)) if a.json else print
    res = run_bench(a.grains, a.steps, a.repeats, a.threads, log=log, integrator=a.integrator,
                    dt=a.dt, dashpot_tolerance=tol)
    out = Path(a.output)
    saved = save_entry(out, res, log=log) if out.is_dir() else None
    if a.json:
        print(json.dumps(res))
    else:
        print(f"hopper bench: alpha = 60 deg, D = 8R, {res['grains']} grains, paper model, "
              f"{describe_key(a.integrator, a.dt, tol)}, {a.threads} thread(s)")
        print(f"  flowing  {res['particle_steps_per_s'] / 1e6:8.2f} M particle-steps/s "
              f"(median of {a.repeats} x {a.steps} steps), "
              f"{res['simulated_s_per_wall_s'] * 3600:.2f} simulated s per wall hour")
        if a.integrator == "implicit":
            print(f"  dashpot solve: at most {res['dashpot_sweeps_max']} Gauss–Seidel sweeps "
                  f"per step while flowing")
        print(f"  settled  {res['settled_particle_steps_per_s'] / 1e6:8.2f} M particle-steps/s")
        if res["flowing_rebuilds"]:
            print(f"  neighbour list rebuilt every {res['flowing_steps_per_rebuild']:.0f} steps "
                  "while flowing (a task file's flow_steps_per_rebuild: the same in its flow)")
        print(f"  contacts per grain {res['contacts_per_grain']:.2f} (settled "
              f"{res['contacts_per_grain_settled']:.2f}), compile/cache load "
              f"{res['compile_s']:.1f} s, engine memory "
              f"{res['engine_bytes_per_grain']:.0f} B/grain, peak RSS "
              f"{res['peak_rss_mb']:.0f} MB")
        if a.threads > 1:
            print(f"  serial   {res['serial_particle_steps_per_s'] / 1e6:8.2f} M particle-steps/s"
                  f"  -> speed-up x{res['threads_speedup']:.2f} flowing, "
                  f"x{res['threads_speedup_settled']:.2f} settled")
    if saved:
        log(f"[hopper] saved as the {describe_key(a.integrator, a.dt, tol)} entry of "
            f"{saved[0]} ({saved[1]} entr{'ies' if saved[1] != 1 else 'y'}; `hopper plan` uses "
            f"the one of each study's integrator and step)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
