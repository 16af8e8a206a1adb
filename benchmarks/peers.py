"""The peer engines of benchmarks/compare_lammps.py: the LAMMPS environment, the standard
hopper case and one adapter per engine (hopperflow, LAMMPS), all with the same small interface:
``run(n)``, ``open()``, ``z()``, ``position()``, ``velocity()``, ``mass()``, ``force()``,
``pair_contacts()``, ``close()``; arrays in the grains' original order, the cone vertex at the
origin, z up, SI units.
"""
from __future__ import annotations

import math
import os
import platform
import subprocess
import sys
from pathlib import Path

DT = 1e-6
ENV_FLAG = "_HOPPERFLOW_COMPARE_LAMMPS_ENV"
THREAD_VARS = ("OMP_NUM_THREADS", "NUMBA_NUM_THREADS", "OPENBLAS_NUM_THREADS",
               "MKL_NUM_THREADS")
INSTALL_HINT = ("install the LAMMPS extra: pip install -e '.[lammps]' "
                "(or: pip install lammps mpich)")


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


def ensure_environment(script):
    """Check that LAMMPS is installed; re-execute ``script`` (with the same arguments) with
    LD_LIBRARY_PATH (mpich's lib folder) and one thread everywhere if the current environment
    lacks them."""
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
    os.execve(sys.executable, [sys.executable, os.path.abspath(script)] + sys.argv[1:], env)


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
        from workflow.run.bench import settled_bed, standard_config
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

    def position(self):
        return self.s.position

    def velocity(self):
        return self.s.velocity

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

    def position(self):
        return self._sorted("x")

    def velocity(self):
        return self._sorted("v")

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
