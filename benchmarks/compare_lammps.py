#!/usr/bin/env python
"""hopperflow against LAMMPS on the standard hopper case (issue 6).

The same case is built in both engines and run in one go, one after the other, each on one
core (OMP_NUM_THREADS=1, one MPI rank, no Numba threads):

* the alpha = 60 deg, D = 8R hopper of ``workflow.bench`` with the grains of its cached settled
  bed (``workflow.bench.settled_bed(N)``: the same positions and radii in every engine, all at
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
  slope from ``--rate-from`` seconds on.

Usage: ``python benchmarks/compare_lammps.py [--grains 20000] [--flow-time 0.2] [--json F]``.
LAMMPS: ``pip install -e '.[lammps]'`` (the PyPI packages ``lammps`` and ``mpich``); the
script puts the folder of mpich's libmpi on LD_LIBRARY_PATH itself (it re-executes itself
with that environment).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ENV_FLAG = "_HOPPERFLOW_COMPARE_LAMMPS_ENV"
THREAD_VARS = ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS",
               "MKL_NUM_THREADS")
INSTALL_HINT = ("install the LAMMPS extra: pip install -e '.[lammps]' "
                "(or: pip install lammps mpich)")

DT = 1e-6
WARMUP_STEPS = 200
FLOW_UNTIMED = 2000
ENGINES = ("gear4", "verlet", "granular", "hertz_history")
LABELS = {"gear4": "hopperflow gear4", "verlet": "hopperflow verlet",
          "granular": "LAMMPS granular", "hertz_history": "LAMMPS gran/hertz/history"}


# ----------------------------------------------------------------------------- environment
def _mpich_libdir():
    """Folder holding the libmpi.so.12 of the PyPI package mpich, or None."""
    try:
        from importlib import metadata
        dist = metadata.distribution("mpich")
    except Exception:
        return None
    for f in dist.files or ():
        if f.name.startswith("libmpi.so"):
            return str(Path(dist.locate_file(f)).resolve().parent)
    return None


def ensure_environment():
    """Check that LAMMPS is installed; re-execute with LD_LIBRARY_PATH (mpich's lib folder)
    and one thread everywhere if the current environment lacks them."""
    import importlib.util
    if importlib.util.find_spec("lammps") is None:
        sys.exit(f"compare_lammps: the LAMMPS Python module is not installed in "
                 f"{sys.prefix}; {INSTALL_HINT}")
    libdir = _mpich_libdir()
    if libdir is None:
        sys.exit(f"compare_lammps: the PyPI package 'mpich' (libmpi.so.12, needed by the "
                 f"PyPI build of LAMMPS) is not installed in {sys.prefix}; {INSTALL_HINT}")
    ldp = [p for p in os.environ.get("LD_LIBRARY_PATH", "").split(":") if p]
    ok = libdir in ldp and all(os.environ.get(v) == "1" for v in THREAD_VARS)
    if ok:
        return
    if os.environ.get(ENV_FLAG):
        sys.exit("compare_lammps: could not set up the environment (LD_LIBRARY_PATH, "
                 "OMP_NUM_THREADS) by re-executing; set them by hand")
    env = dict(os.environ)
    env["LD_LIBRARY_PATH"] = ":".join([libdir] + ldp)
    for v in THREAD_VARS:
        env[v] = "1"
    env[ENV_FLAG] = "1"
    sys.stdout.flush()
    os.execve(sys.executable, [sys.executable, os.path.abspath(__file__)] + sys.argv[1:], env)


def open_lammps():
    try:
        from lammps import lammps
        return lammps(cmdargs=["-nocite", "-log", "none", "-screen", "none"])
    except Exception as e:                                   # noqa: BLE001
        sys.exit(f"compare_lammps: LAMMPS does not load ({type(e).__name__}: {e}); "
                 f"{INSTALL_HINT}")


def machine_info():
    model = platform.processor() or "unknown"
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.strip().startswith("Model name"):
                model = line.split(":", 1)[1].strip()
                break
    except Exception:                                        # noqa: BLE001
        pass
    return {"cpu": model, "cores": os.cpu_count(), "python": platform.python_version()}


def load_average():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


# ----------------------------------------------------------------------------- the case
class Case:
    """The standard bench case: grains, geometry and the paper's parameters."""

    def __init__(self, n_grains, log):
        import numpy as np
        from workflow.bench import settled_bed, standard_config
        self.cfg = cfg = standard_config(n_grains)
        pos, rad, height, _cached = settled_bed(n_grains, log=log)
        self.pos = np.ascontiguousarray(pos, dtype=float)
        self.rad = np.ascontiguousarray(rad, dtype=float)
        self.height = float(height)
        self.n = len(self.rad)
        self.model = cfg.model
        self.density = cfg.density
        self.g = cfg.gravity
        self.R = cfg.radius
        self.tan_a = cfg.tan_alpha
        self.z_o = cfg.z_orifice
        self.D = cfg.orifice_diameter
        self.r_top = self.height / self.tan_a
        self.mass = self.density * 4.0 / 3.0 * math.pi * self.rad ** 3
        self.skin = 0.2 * float(self.rad.mean())            # hopperflow's default skin
        self.typical = self._typical_contacts()

    def _typical_contacts(self):
        """Contact radii a = sqrt(R_eff delta) and effective masses in the settled bed."""
        import numpy as np
        from scipy.spatial import cKDTree
        x, r, m = self.pos, self.rad, self.mass
        pairs = cKDTree(x).query_pairs(2.0 * r.max(), output_type="ndarray")
        i, j = pairs[:, 0], pairs[:, 1]
        d = np.linalg.norm(x[i] - x[j], axis=1)
        delta = r[i] + r[j] - d
        c = delta > 0
        i, j, delta = i[c], j[c], delta[c]
        reff = r[i] * r[j] / (r[i] + r[j])
        a_pair = np.sqrt(reff * delta)
        meff = m[i] * m[j] / (m[i] + m[j])
        # cone: normal distance to the line r = z / tan(alpha) in the meridional plane
        sa = math.sin(math.atan(self.tan_a))
        ca = math.cos(math.atan(self.tan_a))
        rr = np.hypot(x[:, 0], x[:, 1])
        dc = x[:, 2] * ca - rr * sa
        dcone = r - dc
        cc = dcone > 0
        dlid = r - (x[:, 2] - self.z_o)
        cl = dlid > 0
        a_cone = np.sqrt(r[cc] * dcone[cc])
        a_lid = np.sqrt(r[cl] * dlid[cl])

        def stats(a):
            if len(a) == 0:
                return {"n": 0}
            q = np.percentile(a, [10, 50, 90])
            return {"n": int(len(a)), "p10": float(q[0]), "median": float(q[1]),
                    "p90": float(q[2]), "mean": float(a.mean())}

        return {
            "pair_a": stats(a_pair), "cone_a": stats(a_cone), "lid_a": stats(a_lid),
            "pair_meff": stats(meff), "cone_m": stats(m[cc]), "lid_m": stats(m[cl]),
            "pair_delta_over_reff": stats(delta / reff),
            "contacts_per_grain": 2.0 * len(delta) / self.n,
        }

    # -------------------------------------------------------- LAMMPS coefficients
    def lammps_coefficients(self, mu):
        """The mapping of the paper's model onto both LAMMPS styles (README: line by line)."""
        E_eff, A, kt, gt = self.model.E_eff, self.model.A, self.model.kt, self.model.gamma_t
        t = self.typical
        a_p, a_c = t["pair_a"]["median"], t["cone_a"]["median"]
        a_l = t["lid_a"]["median"] if t["lid_a"]["n"] else a_c
        m_p = t["pair_meff"]["median"]
        m_c = t["cone_m"]["median"]
        m_l = t["lid_m"]["median"] if t["lid_m"]["n"] else m_c
        out = {"mu": mu, "a_typ": {"pair": a_p, "cone": a_c, "lid": a_l},
               "m_typ": {"pair": m_p, "cone": m_c, "lid": m_l}}
        for key, a, m in (("pair", a_p, m_p), ("cone", a_c, m_c), ("lid", a_l, m_l)):
            eta_n0 = E_eff * A / m                          # viscoelastic: eta = eta_n0 a m_eff
            out[key] = {
                # pair_style granular: hertz k_n / damping viscoelastic eta_n0 /
                # tangential linear_history k_t x_gammat mu
                "granular": {"kn": E_eff, "eta_n0": eta_n0, "kt": kt,
                             "x_gammat": gt / (eta_n0 * a * m), "mu": mu},
                # pair_style gran/hertz/history Kn Kt gamma_n gamma_t xmu dampflag:
                # F = a [(Kn delta - m_eff gamma_n v_n) - (Kt s + m_eff gamma_t v_t)]
                "hertz_history": {"Kn": E_eff, "Kt": kt / a, "gamma_n": eta_n0,
                                  "gamma_t": gt / (a * m), "xmu": mu, "dampflag": 1},
            }
        return out


# ----------------------------------------------------------------------------- engines
class HopperflowEngine:
    def __init__(self, case, integrator, velocity=None, walls=True, gravity=True):
        import sim
        from sim.hopper import hopper_walls
        self.case = case
        cone, lid = hopper_walls(case.cfg, case.height)
        self.lid = lid
        self.s = sim.Simulation(case.pos, case.rad, case.model, density=case.density,
                                velocity=velocity, walls=[cone, lid] if walls else [],
                                gravity=(0.0, 0.0, -case.g if gravity else 0.0), dt=DT,
                                integrator=integrator)

    def run(self, n):
        self.s.run(n)

    def open(self):
        self.s.set_wall_active(self.lid, False)

    def z(self):
        return self.s.position[:, 2]

    def mass(self):
        return self.s.mass

    def pair_contacts(self):
        return self.s.n_contacts[0]

    def force(self):
        return self.s.force

    def close(self):
        self.s = None


class LammpsEngine:
    """The case in LAMMPS (units si, atom_style sphere), one instance per engine."""

    def __init__(self, case, style, coeffs, workdir, velocity=None, angular=None,
                 walls=True, gravity=True, positions=None, radii=None):
        import numpy as np
        self.case = case
        self.L = L = open_lammps()
        self.version = L.version()
        pos = case.pos if positions is None else np.asarray(positions, float)
        rad = case.rad if radii is None else np.asarray(radii, float)
        n = len(rad)
        pad = 4.0 * case.R
        lo = [-case.r_top - pad, -case.r_top - pad, min(case.z_o, pos[:, 2].min()) - pad]
        hi = [case.r_top + pad, case.r_top + pad, max(case.height, pos[:, 2].max()) + pad]
        data = Path(workdir) / f"grains-{style}-{n}.data"
        with open(data, "w") as fh:
            fh.write("hopperflow standard bed (compare_lammps.py)\n\n")
            fh.write(f"{n} atoms\n1 atom types\n")
            for k, ax in enumerate("xyz"):
                fh.write(f"{lo[k]:.17g} {hi[k]:.17g} {ax}lo {ax}hi\n")
            fh.write("\nAtoms # sphere\n\n")
            for k in range(n):
                fh.write(f"{k + 1} 1 {2.0 * rad[k]:.17g} {case.density:.17g} "
                         f"{pos[k, 0]:.17g} {pos[k, 1]:.17g} {pos[k, 2]:.17g}\n")
            if velocity is not None or angular is not None:
                v = np.zeros((n, 3)) if velocity is None else np.asarray(velocity, float)
                w = np.zeros((n, 3)) if angular is None else np.asarray(angular, float)
                fh.write("\nVelocities\n\n")
                for k in range(n):
                    fh.write(f"{k + 1} {v[k, 0]:.17g} {v[k, 1]:.17g} {v[k, 2]:.17g} "
                             f"{w[k, 0]:.17g} {w[k, 1]:.17g} {w[k, 2]:.17g}\n")
        c = coeffs
        if style == "granular":
            def model(key):
                p = c[key]["granular"]
                return (f"hertz {p['kn']:.17g} {p['eta_n0']:.17g} damping viscoelastic "
                        f"tangential linear_history {p['kt']:.17g} {p['x_gammat']:.17g} "
                        f"{p['mu']:.17g} limit_damping")
            pair = ["pair_style granular", f"pair_coeff * * {model('pair')}"]
            cone = f"fix cone all wall/gran/region granular {model('cone')} region hopper"
            lid = f"fix lid all wall/gran granular {model('lid')} zplane {case.z_o:.17g} NULL"
        elif style == "hertz_history":
            def model(key):
                p = c[key]["hertz_history"]
                return (f"{p['Kn']:.17g} {p['Kt']:.17g} {p['gamma_n']:.17g} "
                        f"{p['gamma_t']:.17g} {p['xmu']:.17g} {p['dampflag']}")
            pair = [f"pair_style gran/hertz/history {model('pair')} limit_damping",
                    "pair_coeff * *"]
            cone = (f"fix cone all wall/gran/region hertz/history {model('cone')} "
                    f"limit_damping region hopper")
            lid = (f"fix lid all wall/gran hertz/history {model('lid')} limit_damping "
                   f"zplane {case.z_o:.17g} NULL")
        else:
            raise ValueError(style)
        cmds = [
            "units si",
            "atom_style sphere",
            "atom_modify map array",
            "boundary m m m",
            "comm_modify vel yes",
            f"read_data {data}",
            *pair,
            f"neighbor {case.skin:.17g} bin",
            "neigh_modify delay 0 every 1 check yes",
            f"timestep {DT:.17g}",
            "compute cn all contact/atom",
            "compute cns all reduce sum c_cn",
            "thermo_style custom step atoms c_cns",
            "thermo 0",
        ]
        if walls:
            cmds += [
                f"region hopper cone z 0 0 {0.5 * case.D:.17g} {case.r_top:.17g} "
                f"{case.z_o:.17g} {case.height:.17g} side in units box open 1 open 2",
                cone,
                lid,
            ]
        if gravity:
            cmds.append(f"fix grav all gravity {case.g:.17g} vector 0 0 -1")
        cmds.append("fix integrate all nve/sphere")
        self.commands = cmds
        for cmd in cmds:
            L.command(cmd)
        self._setup = True
        self.walls = walls

    def run(self, n):
        self.L.command(f"run {int(n)} pre {'yes' if self._setup else 'no'} post no")
        self._setup = False

    def open(self):
        self.L.command("unfix lid")
        self._setup = True

    def _sorted(self, name):
        import numpy as np
        ids = np.array(self.L.numpy.extract_atom("id"), copy=True)
        a = np.array(self.L.numpy.extract_atom(name), copy=True)
        return a[np.argsort(ids)]

    def z(self):
        return self._sorted("x")[:, 2]

    def mass(self):
        return self._sorted("rmass")

    def force(self):
        return self._sorted("f")

    def pair_contacts(self):
        try:
            return int(round(self.L.last_thermo()["c_cns"] / 2.0))
        except Exception:                                    # noqa: BLE001
            return None

    def close(self):
        self.L.close()
        self.L = None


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
def run_engine(name, case, coeffs, workdir, steps, repeats, flow_time, sample, log):
    """Settled and flowing timings, then (flow_time > 0) the discharge series."""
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
    series_t, series_m = [0.0], [float(mass[eng.z() < z_o].sum())]
    since = 0

    def advance(n, time_it=False):
        nonlocal since
        rate = timed(n) if time_it else (eng.run(n) or None)
        since += n
        series_t.append(since * DT)
        series_m.append(float(mass[eng.z() < z_o].sum()))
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
        while since < total:
            advance(min(sample, total - since))
            if time.perf_counter() - last_log > 60:
                last_log = time.perf_counter()
                log(f"    {LABELS[name]}: t = {since * DT:.4f} s after opening, "
                    f"{series_m[-1]:.4g} kg through z_o ({last_log - t_start:.0f} s)")
        res["discharge_wall_s"] = time.perf_counter() - t0
        res["series_t"] = series_t
        res["series_m"] = series_m
    eng.close()
    return res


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
    a = p.parse_args(argv)
    engines = [e for e in a.engines.split(",") if e]
    discharge = [e for e in a.discharge.split(",") if e] if a.flow_time > 0 else []
    for e in engines + discharge:
        if e not in ENGINES:
            p.error(f"unknown engine {e!r}: expected one of {', '.join(ENGINES)}")
    if a.grains < 100 or a.steps < 1 or a.repeats < 0 or a.sample < 1:
        p.error("expected --grains >= 100, --steps >= 1, --repeats >= 0, --sample >= 1")
    ensure_environment()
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
        for name in order:
            log(f"running {LABELS[name]} ...")
            reps = a.repeats if name in engines else 0
            r = run_engine(name, case, coeffs, workdir, a.steps, reps,
                           a.flow_time if name in discharge else 0.0, a.sample, log)
            out["engines"].append({k: v for k, v in r.items()
                                   if k not in ("series_t", "series_m")})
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
    print()
    print(text)
    print(f"\n(total {out['total_wall_s']:.0f} s)")
    out["report_markdown"] = text
    if a.json:
        from workflow.atomic import write_text_atomic
        write_text_atomic(a.json, json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
