"""benchmarks/compare_lammps.py without LAMMPS: a discharge window with fewer than 3 samples
has no rate, and the report (printed and stored in the JSON) says "–" instead of crashing."""
import pytest

import compare_lammps
import peer_profiles


@pytest.fixture(scope="module")
def cl():
    return compare_lammps


def test_rate_needs_three_samples(cl):
    t, m = [0.0, 0.1, 0.2, 0.3], [0.0, 0.1, 0.2, 0.3]
    assert cl.discharge_rate(t, m, 0.0) == pytest.approx(1.0)
    assert cl.discharge_rate(t, m, 0.25) is None            # --rate-from past most samples
    assert cl.fmt_rate(None) == "–" and cl.fmt_rate(1.23456) == "1.2346"


def test_report_with_a_missing_rate(cl):
    out = {"grains": 1000, "machine": {"cpu": "test", "cores": 2}, "load_before": None,
           "load_after": None, "lammps_version": 0, "hopperflow_version": "0", "repeats": 0,
           "steps": 1, "engines": [], "flow_time": 0.01, "rate_from": 0.5,
           "discharge": {"gear4": {"rate": None, "grains_window": 0.0, "wall_s": 1.0},
                         "granular": {"rate": 0.5, "grains_window": 3.0, "wall_s": 2.0}}}
    text = cl.report(out)
    assert "| hopperflow gear4 | – |" in text and "| LAMMPS granular | 0.5000 |" in text


# --------------------------------------------------------------------------- velocity profiles
# The script's path (run_engine -> ProfileSampler -> accumulate_sample -> profile_dataset ->
# workflow.analysis.derive) against the same snapshots binned here with numpy into a
# hand-built task-shaped dataset and given to workflow.analysis.derive directly.
import numpy as np                                           # noqa: E402
import xarray as xr                                          # noqa: E402

from workflow import analysis                                # noqa: E402

DT = 1e-6
T_START, T_END = 0.01, 0.06
N_FAKE = 3000
HEIGHT = 0.2


class FakeCase:
    def __init__(self):
        from workflow.run.bench import standard_config
        self.cfg = standard_config(N_FAKE)
        self.n = N_FAKE
        self.z_o = self.cfg.z_orifice
        self.height = HEIGHT
        rng = np.random.default_rng(7)
        # grains in (and a few outside) the cone, some below the orifice plane
        z = rng.uniform(self.z_o - 0.01, HEIGHT, N_FAKE)
        r = rng.uniform(0, 1.05, N_FAKE) ** 0.5 * z / self.cfg.tan_alpha
        th = rng.uniform(0, 2 * np.pi, N_FAKE)
        self.pos0 = np.column_stack([r * np.cos(th), r * np.sin(th), z])
        self.rad = np.full(N_FAKE, self.cfg.radius)


def fake_snapshot(case, step):
    """Positions sinking at 0.05 m/s; velocities: a radial sink v ~ rho^-2, slower near the
    wall, with noise that changes from snapshot to snapshot."""
    t = step * DT
    pos = case.pos0 - np.array([0.0, 0.0, 0.05 * t])
    rho = np.linalg.norm(pos, axis=1)
    phi_frac = np.arctan2(np.hypot(pos[:, 0], pos[:, 1]), pos[:, 2]) / case.cfg.phi_wall
    speed = 2e-4 / rho ** 2 * (1.0 - 0.6 * np.clip(phi_frac, 0, 1))
    rng = np.random.default_rng(step)
    vel = -speed[:, None] * pos / rho[:, None] + rng.normal(scale=0.02, size=pos.shape)
    return pos, vel


class FakeEngine:
    def __init__(self, case, *args, **kwargs):
        self.case, self.step, self.opened = case, 0, False

    def run(self, n):
        self.step += int(n) if self.opened else 0

    def open(self):
        self.opened = True

    def position(self):
        return fake_snapshot(self.case, self.step)[0]

    def velocity(self):
        return fake_snapshot(self.case, self.step)[1]

    def z(self):
        return self.position()[:, 2]

    def mass(self):
        return np.full(self.case.n, 4e-3)

    def pair_contacts(self):
        return 0

    def close(self):
        pass


def numpy_reference(case, steps):
    """The task-shaped raw dataset of the same snapshots, binned with numpy."""
    cfg = case.cfg
    from sim.hopper import bin_edges
    rho_edges = bin_edges(cfg, case.height)[0]
    nrho, nphi, B = len(rho_edges) - 1, cfg.phi_cells, cfg.n_blocks
    dphi = cfg.phi_wall / nphi
    c_n, w_n = np.zeros((B, nrho)), np.zeros((B, nrho))
    c_s, w_s = np.zeros((B, nrho, 3)), np.zeros((B, nrho, 3))
    g_n, g_s = np.zeros((B, nrho, nphi)), np.zeros((B, nrho, nphi, 3))
    start, end = round(T_START / DT), round(T_END / DT)
    for step in steps:
        pos, vel = fake_snapshot(case, step)
        block = min(B - 1, (step - start) * B // (end - start))
        x, y, z = pos.T
        r, rho = np.hypot(x, y), np.linalg.norm(pos, axis=1)
        wall = (z / cfg.tan_alpha - r) * np.sin(np.arctan(cfg.tan_alpha))
        ok = (z >= cfg.z_orifice) & (wall >= 0)
        k = (rho / cfg.radial_bin).astype(int)
        ok &= k < nrho
        phi, th = np.arctan2(r, z), np.arctan2(y, x)
        e_rho = pos / rho[:, None]
        e_phi = np.column_stack([np.cos(phi) * np.cos(th), np.cos(phi) * np.sin(th), -np.sin(phi)])
        e_th = np.column_stack([-np.sin(th), np.cos(th), np.zeros_like(th)])
        comp = np.column_stack([(vel * e).sum(1) for e in (e_rho, e_phi, e_th)])
        m = np.minimum((phi / dphi).astype(int), nphi - 1)
        for sel, n, s in ((ok & (r < cfg.band_width), c_n, c_s),
                          (ok & (wall < cfg.band_width), w_n, w_s)):
            np.add.at(n, (block, k[sel]), 1.0)
            np.add.at(s, (block, k[sel]), comp[sel])
        np.add.at(g_n, (block, k[ok], m[ok]), 1.0)
        np.add.at(g_s, (block, k[ok], m[ok]), comp[ok])
    phi_edges = np.linspace(0, 1, nphi + 1)
    bounds = lambda e: np.stack([e[:-1], e[1:]], axis=1)      # noqa: E731
    return xr.Dataset(
        {"center_n": (("block", "rho"), c_n), "wall_n": (("block", "rho"), w_n),
         "center_sum_v": (("block", "rho", "component"), c_s),
         "wall_sum_v": (("block", "rho", "component"), w_s),
         "grid_n": (("block", "rho", "phi_frac"), g_n),
         "grid_sum_v": (("block", "rho", "phi_frac", "component"), g_s),
         "rho_bnds": (("rho", "nv"), bounds(rho_edges)),
         "phi_frac_bnds": (("phi_frac", "nv"), bounds(phi_edges))},
        coords={"block": np.arange(B), "rho": 0.5 * (rho_edges[1:] + rho_edges[:-1]),
                "phi_frac": 0.5 * (phi_edges[1:] + phi_edges[:-1]),
                "component": ["rho", "phi", "theta"]},
        attrs={"hopper.D": 8.0, "hopper.alpha": 60.0, "grains.radius": cfg.radius,
               "protocol.average_start": T_START})


@pytest.fixture(scope="module")
def script_run(cl):
    pp = peer_profiles
    case = FakeCase()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(cl, "HopperflowEngine", FakeEngine)
        res = cl.run_engine("gear4", case, None, "/nonexistent", 1000, 0, T_END, 1000,
                            lambda *x: None, (T_START, T_END))
    ds = pp.profile_dataset(res["profiles"], res["series_t"], res["series_m"],
                            res["series_n"], case.rad, *res["final"], engine="gear4")
    return pp, case, res, ds


def test_profiles_sampled_every_0005_s_in_the_window(script_run):
    pp, case, res, ds = script_run
    assert res["profiles"].snapshots == 11                    # 0.010, 0.015, ..., 0.060 s
    assert set(analysis.profile_definitions(ds)) == {"grid", "band"}
    for key in ("hopper.D", "hopper.alpha", "grains.radius", "protocol.average_start"):
        assert key in ds.attrs
    assert ds.attrs["protocol.average_start"] == T_START
    assert (ds["center_n"].sum("rho") > 0).all()              # every block has data


def test_script_profiles_match_workflow_analysis(script_run):
    pp, case, res, ds = script_run
    steps = [round(t / DT) for t in np.arange(T_START, T_END + 1e-9, 0.005)]
    ref = numpy_reference(case, steps)
    ref["discharged_mass"] = ("time", np.asarray(res["series_m"]))
    ref = ref.assign_coords(time=np.asarray(res["series_t"]))
    derived, window = pp.derive_all({"gear4": ds})
    want = analysis.derive(ref, *window)
    got = derived["gear4"]
    for v in ("v_center", "v_center_err", "v_wall", "v_wall_err", "I_LMF", "I_LMF_err"):
        a, b = got[v].transpose("profile", "rho"), want[v].transpose("profile", "rho")
        np.testing.assert_allclose(a.values, b.values, rtol=1e-9, equal_nan=True, err_msg=v)
    assert int(np.isfinite(got["v_center"].sel(profile="grid")).sum()) > 10
    for v in ("exponent_center", "exponent_wall", "I_MF", "I_LMF_low", "I_LMF_top",
              "flow_rate"):
        np.testing.assert_allclose(got[v].values, want[v].values, rtol=1e-9, err_msg=v)
    assert np.all(got["exponent_center"].values > 1)         # the synthetic v ~ rho^-2
    rows = pp.summary_rows(derived)
    assert {(r["engine"], r["profile"]) for r in rows} == {("gear4", "grid"), ("gear4", "band")}
    grid = next(r for r in rows if r["profile"] == "grid")
    assert grid["I_MF"] == pytest.approx(float(want["I_MF"].sel(profile="grid")))


def test_bin_comparison_and_figure(script_run, tmp_path):
    pp, case, res, ds = script_run
    faster = ds.copy()
    for k in ("center_sum_v", "wall_sum_v", "grid_sum_v"):
        faster[k] = ds[k] * 1.1
    derived, window = pp.derive_all({"gear4": ds, "granular": faster})
    comp = pp.bin_comparison(derived, "gear4", "granular", window)
    assert set(comp) == {"grid", "band"}
    vc = comp["grid"]["quantities"]["v_center"]
    assert vc["bins"] > 0 and vc["mean_ratio"] == pytest.approx(1.1)
    assert comp["grid"]["quantities"]["I_LMF"]["max_abs_z"] == pytest.approx(0.0, abs=1e-9)
    text = pp.report(derived, {"gear4": "hf", "granular": "lm"}, window, {"lm vs hf": comp})
    assert "| hf | grid |" in text and "| lm | band |" in text
    png = pp.figure(derived, {}, window, tmp_path / "v.png")
    assert png.exists() and png.stat().st_size > 1000
