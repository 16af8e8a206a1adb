"""The hopper protocol: conservation, walls hold, nothing leaves while closed, reinsertion
without overlap, binning against a NumPy reference, checkpoint/resume, the NetCDF file."""
import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

import sim
from sim.hopper import HopperConfig, HopperRun
from sim.kernels.binning import (VelocityAccumulators, WallContactAccumulators, accumulate_sample,
                                accumulate_wall_contacts)
from sim.reinsertion import reinsert_positions

R = 0.005


def small_config(**kw):
    base = dict(n_grains=300, radius=R, orifice_diameter=8 * R, alpha_deg=60.0,
                lattice_spacing=2.4 * R, settle_time=0.03, duration=0.06,
                reinsert_interval=0.01, sample_interval=0.0025, average_start=0.01,
                n_blocks=2, seed=3)
    base.update(kw)
    return HopperConfig(**base)


@pytest.fixture(scope="module")
def watched_run():
    """A short settle-and-flow run, inspected after every chunk of steps."""
    cfg = small_config()
    seen = {"settle_min_z": np.inf, "max_outside": -np.inf, "checks": 0,
            "settle_discharged": 0.0, "overlaps": [], "reinserted": 0}
    run = None

    def watch(d):
        x = run.sim.position
        z = x[:, 2]
        r = np.hypot(x[:, 0], x[:, 1])
        inside = z > cfg.z_orifice
        # signed distance of the grain surface beyond the cone wall (m), grains in the hopper
        beyond = ((r - z / cfg.tan_alpha) * math.sin(math.radians(cfg.alpha_deg))
                  + run.sim.radius)[inside & (z < run.height)]
        seen["max_outside"] = max(seen["max_outside"], float(beyond.max() / R))
        if d["phase"] == "settle":
            seen["settle_min_z"] = min(seen["settle_min_z"],
                                       float((z - run.sim.radius).min() - cfg.z_orifice))
            seen["settle_discharged"] = max(seen["settle_discharged"], d["discharged_mass"])
        seen["checks"] += 1

    run = HopperRun(cfg, progress=watch, progress_interval=0.0)
    original = run.reinsert

    def checked_reinsert():
        before = run.sim.position
        gone = np.flatnonzero(before[:, 2] < cfg.z_orifice - 2 * R)
        n = original()
        if n:
            x = run.sim.position
            rad = run.sim.radius
            tree = cKDTree(x)
            for i in gone:
                for j in tree.query_ball_point(x[i], 2.2 * R):
                    if j != i:
                        seen["overlaps"].append(rad[i] + rad[j] - np.linalg.norm(x[i] - x[j]))
            seen["reinserted"] += n
        return n

    run.reinsert = checked_reinsert
    res = run.run()
    return cfg, run, res, seen


def test_grains_are_conserved(watched_run):
    cfg, run, res, seen = watched_run
    assert run.sim.position.shape == (cfg.n_grains, 3)
    assert np.all(np.isfinite(run.sim.position))
    below = cfg.n_grains - res.n_inside
    # every grain that crossed the orifice plane is either below it now or was reinserted
    assert np.array_equal(res.discharged_count, res.reinserted_count + below)
    assert res.reinserted_count[-1] == res.n_reinserted > 0


def test_walls_and_lid_hold(watched_run):
    cfg, run, res, seen = watched_run
    assert seen["checks"] > 20
    # no grain surface gets beyond the cone wall by more than a contact overlap (impacts of
    # falling grains reach ~0.06 R; a grain passing through would reach > 1 R)
    assert seen["max_outside"] < 0.15
    # while the lid is closed no grain sinks into it by more than a contact overlap
    assert seen["settle_min_z"] > -0.05 * R


def test_nothing_leaves_before_opening_and_flow_after(watched_run):
    cfg, run, res, seen = watched_run
    assert seen["settle_discharged"] == 0.0
    assert res.n_inside[0] == cfg.n_grains            # all inside at the opening
    assert res.discharged_mass[-1] > 0
    late = res.time >= cfg.average_start
    slope = np.polyfit(res.time[late], res.discharged_mass[late], 1)[0]
    assert slope > 0


def test_reinserted_grains_never_overlap(watched_run):
    cfg, run, res, seen = watched_run
    assert seen["reinserted"] > 0
    assert max(seen["overlaps"]) < 0.0


# ---------------------------------------------------------------- binning vs NumPy

def _reference_bins(pos, vel, z_o, alpha, band, drho, cell, nrho, nr, nz, nphi):
    """Slow, independent NumPy reference: angles by arctan2/arccos, histograms with weights."""
    x, y, z = pos.T
    r = np.hypot(x, y)
    rho = np.sqrt(x ** 2 + y ** 2 + z ** 2)
    theta = np.arctan2(y, x)
    phi = np.arccos(z / rho)
    e_rho = np.stack([np.sin(phi) * np.cos(theta), np.sin(phi) * np.sin(theta), np.cos(phi)], 1)
    e_phi = np.stack([np.cos(phi) * np.cos(theta), np.cos(phi) * np.sin(theta), -np.sin(phi)], 1)
    e_th = np.stack([-np.sin(theta), np.cos(theta), np.zeros_like(theta)], 1)
    comp = np.stack([(vel * e).sum(1) for e in (e_rho, e_phi, e_th)], 1)
    speed = np.linalg.norm(vel, axis=1)
    a = math.radians(alpha)
    wall_dist = (z / math.tan(a) - r) * math.sin(a)
    ok = (z >= z_o) & (wall_dist >= 0)
    edges = np.arange(nrho + 1) * drho
    out = {}
    for name, sel in (("center", ok & (r < band)), ("wall", ok & (wall_dist < band))):
        out[f"{name}_n"] = np.histogram(rho[sel], edges)[0]
        out[f"{name}_sv"] = np.stack([np.histogram(rho[sel], edges, weights=comp[sel, c])[0]
                                      for c in range(3)], 1)
        out[f"{name}_sv2"] = np.stack([np.histogram(rho[sel], edges,
                                                    weights=comp[sel, c] ** 2)[0]
                                       for c in range(3)], 1)
        out[f"{name}_ss"] = np.histogram(rho[sel], edges, weights=speed[sel])[0]
    re, ze = np.arange(nr + 1) * cell, np.arange(nz + 1) * cell
    out["field_n"] = np.histogram2d(r[ok], z[ok], [re, ze])[0]
    out["field_sv"] = np.stack([np.histogram2d(r[ok], z[ok], [re, ze],
                                               weights=comp[ok, c])[0] for c in range(3)], -1)
    # the paper's (rho, phi) grid: phi from the axis to the wall in nphi columns
    pe = np.linspace(0.0, math.pi / 2 - a, nphi + 1)
    out["grid_n"] = np.histogram2d(rho[ok], phi[ok], [edges, pe])[0]
    out["grid_sv"] = np.stack([np.histogram2d(rho[ok], phi[ok], [edges, pe],
                                              weights=comp[ok, c])[0] for c in range(3)], -1)
    out["grid_ss"] = np.histogram2d(rho[ok], phi[ok], [edges, pe], weights=speed[ok])[0]
    return out


def test_binning_matches_numpy_reference():
    rng = np.random.default_rng(0)
    alpha, z_o = 60.0, 0.03
    n = 20000
    z = rng.uniform(0.0, 0.4, n)
    r = rng.uniform(0, 1, n) * 0.3          # denser near the axis: the centre band fills
    th = rng.uniform(-np.pi, np.pi, n)
    pos = np.stack([r * np.cos(th), r * np.sin(th), z], 1)
    vel = rng.normal(0, 0.3, (n, 3))
    band, drho, cell = 0.01, 0.01, 0.012
    nrho, nr, nz, nphi = 45, 20, 30, 7
    acc = dict(center_n=np.zeros((2, nrho)), center_sv=np.zeros((2, nrho, 3)),
               center_sv2=np.zeros((2, nrho, 3)), center_ss=np.zeros((2, nrho)),
               wall_n=np.zeros((2, nrho)), wall_sv=np.zeros((2, nrho, 3)),
               wall_sv2=np.zeros((2, nrho, 3)), wall_ss=np.zeros((2, nrho)),
               field_n=np.zeros((2, nr, nz)), field_sv=np.zeros((2, nr, nz, 3)),
               grid_n=np.zeros((2, nrho, nphi)), grid_sv=np.zeros((2, nrho, nphi, 3)),
               grid_ss=np.zeros((2, nrho, nphi)))
    dphi = math.radians(90 - alpha) / nphi
    accumulate_sample(pos, vel, 1, z_o, math.tan(math.radians(alpha)), band, drho, cell, dphi,
                      *acc.values())
    ref = _reference_bins(pos, vel, z_o, alpha, band, drho, cell, nrho, nr, nz, nphi)
    for k, v in ref.items():
        assert np.all(acc[k][0] == 0), k                 # block 0 untouched
        assert np.allclose(acc[k][1], v, rtol=1e-10, atol=1e-12), k
    assert acc["wall_n"].sum() > 100 and acc["center_n"].sum() > 100
    assert (acc["grid_n"][1] > 0).sum() > 100            # the grid is filled, not trivially 0


def test_accumulators_are_in_the_kernels_argument_order():
    """``*acc`` passes the fields of the NamedTuples as the kernels' last arguments: their
    order is the kernels' (a field named ``center_sum_v`` is the argument ``center_sv``)."""
    import inspect

    def short(field):
        return (field.replace("_sum_speed", "_ss").replace("_sum_v2", "_sv2")
                .replace("_sum_v", "_sv").replace("wallc_", "wc_").replace("sum_", "")
                .replace("sliding", "slide"))

    for kind, kernel in ((VelocityAccumulators, accumulate_sample),
                         (WallContactAccumulators, accumulate_wall_contacts)):
        args = list(inspect.signature(kernel.py_func).parameters)
        assert [short(f) for f in kind._fields] == args[-len(kind._fields):], kind.__name__
    acc = VelocityAccumulators.zeros(2, 5, 3, 4, 6)
    assert acc.grid_sum_v.shape == (2, 5, 6, 3) and acc.field_n.shape == (2, 3, 4)
    assert WallContactAccumulators.zeros(2, 5).wallc_sum_fn.shape == (2, 5)


# ---------------------------------------------------------------- checkpoint and resume

class Interrupt(Exception):
    pass


def test_resume_after_interruption_equals_uninterrupted_run(tmp_path):
    cfg = small_config(n_grains=200, settle_time=0.02, duration=0.03)
    straight = HopperRun(cfg).run()

    ckpt = tmp_path / "task.ckpt"
    calls = {"n": 0}

    def stop_halfway(d):
        calls["n"] += 1
        if d["phase"] == "flow" and d["sim_time"] > cfg.settle_time + 0.5 * cfg.duration:
            raise Interrupt

    first = HopperRun(cfg, checkpoint_path=ckpt, checkpoint_interval=0.0,
                      progress=stop_halfway, progress_interval=0.0)
    with pytest.raises(Interrupt):
        first.run()
    assert ckpt.exists()
    second = HopperRun(cfg, checkpoint_path=ckpt, checkpoint_interval=0.0)
    assert second.resumed and second.sim.step > 0
    resumed = second.run()
    for k in ("center_n", "center_sum_v", "wall_n", "wall_sum_v2", "field_n", "field_sum_v",
              "time", "discharged_mass", "n_inside", "discharged_count"):
        assert np.array_equal(getattr(straight, k), getattr(resumed, k)), k
    assert straight.center_n.sum() > 0
    assert np.array_equal(HopperRun(cfg).sim.position, HopperRun(cfg).sim.position)


def test_resume_during_settling_equals_uninterrupted_run(tmp_path):
    """The settle runs in sample-interval chunks, so it checkpoints (and resumes) too."""
    cfg = small_config(n_grains=200, settle_time=0.02, duration=0.01, sample_interval=0.0025,
                       average_start=0.0)
    straight = HopperRun(cfg).run()
    ckpt = tmp_path / "task.ckpt"

    def stop_while_settling(d):
        if d["phase"] == "settle" and d["sim_time"] > 0.5 * cfg.settle_time:
            raise Interrupt

    first = HopperRun(cfg, checkpoint_path=ckpt, checkpoint_interval=0.0,
                      progress=stop_while_settling, progress_interval=0.0)
    with pytest.raises(Interrupt):
        first.run()
    second = HopperRun(cfg, checkpoint_path=ckpt, checkpoint_interval=0.0)
    assert second.resumed and 0 < second.sim.step < second.settle_steps
    resumed = second.run()
    for k in ("center_n", "center_sum_v", "field_sum_v", "time", "discharged_mass",
              "final_position", "final_velocity"):
        assert np.array_equal(getattr(straight, k), getattr(resumed, k)), k


def test_settling_reports_progress_every_sample_interval():
    """A paper-size settle takes minutes: it must report progress while it runs, not once at
    its end (it ran as one engine call before)."""
    cfg = small_config(n_grains=100, settle_time=0.02, duration=0.005, sample_interval=0.0025,
                       average_start=0.0)
    times = []
    run = HopperRun(cfg, progress=lambda d: times.append((d["phase"], d["sim_time"])),
                    progress_interval=0.0)
    run.run()
    settle = [t for ph, t in times if ph == "settle"]
    n_chunks = cfg.steps(cfg.settle_time) // cfg.steps(cfg.sample_interval)
    assert len(settle) == n_chunks              # one report per chunk
    assert np.all(np.diff(settle) > 0) and math.isclose(settle[-1], cfg.settle_time)


def test_phase_timing_counts_every_step_and_rebuild():
    cfg = small_config(n_grains=100, settle_time=0.01, duration=0.01, average_start=0.0)
    run = HopperRun(cfg)
    rebuilds0 = run.sim.stats().rebuilds
    res = run.run()
    t = res.phase_timing
    assert t["settle"]["steps"] == cfg.steps(cfg.settle_time)
    assert t["flow"]["steps"] == cfg.steps(cfg.duration)
    assert t["settle"]["rebuilds"] + t["flow"]["rebuilds"] == \
        run.sim.stats().rebuilds - rebuilds0
    for ph in t.values():
        assert 0.0 < ph["engine_s"] <= ph["wall_s"]
    assert t["settle"]["wall_s"] + t["flow"]["wall_s"] <= res.wall_time


def test_checkpoint_of_other_parameters_is_refused(tmp_path):
    cfg = small_config(n_grains=100, settle_time=0.002, duration=0.004, average_start=0.0,
                       sample_interval=0.002, reinsert_interval=0.002)
    ckpt = tmp_path / "x.ckpt"
    run = HopperRun(cfg, checkpoint_path=ckpt)
    run.save_checkpoint(ckpt)
    with pytest.raises(ValueError, match="other parameters"):
        HopperRun(small_config(n_grains=100, settle_time=0.002, duration=0.004,
                               average_start=0.0, sample_interval=0.002,
                               reinsert_interval=0.002, seed=99), checkpoint_path=ckpt)


def test_bad_config_is_rejected():
    with pytest.raises(ValueError, match="orifice_diameter"):
        small_config(orifice_diameter=1.5 * R)
    with pytest.raises(ValueError, match="average_start"):
        small_config(average_start=1.0)


def test_grain_outside_the_hopper_stops_the_task():
    cfg = small_config(n_grains=100, settle_time=0.002, duration=0.004, average_start=0.0,
                       sample_interval=0.002, reinsert_interval=0.002)
    run = HopperRun(cfg)
    z = 0.5 * run.height
    far = np.array([[z / cfg.tan_alpha + 3 * R, 0.0, z]])
    run.sim.place([0], far)
    with pytest.raises(sim.SimulationError, match="outside the hopper"):
        run.run()


# ---------------------------------------------------------------- reinsertion
# The rules themselves (placement, overlap, uniformity) are tested on the pure function in
# tests/test_reinsertion.py; here, that the run applies it.

@pytest.mark.parametrize("rule", ["uniform", "lowest"])
def test_run_applies_the_pure_reinsertion(rule):
    cfg = small_config(n_grains=100, settle_time=0.002, duration=0.004, average_start=0.0,
                       sample_interval=0.002, reinsert_interval=0.002, reinsertion=rule)
    run = HopperRun(cfg)
    x = run.sim.position
    x[:7, 2] = cfg.z_orifice - 3 * R                  # seven grains left through the orifice
    x[:7, 0] = np.arange(7) * 3 * R
    x[:7, 1] = 0.0
    run.sim.place(np.arange(7), x[:7])
    rng = np.random.default_rng()
    rng.bit_generator.state = run.rng.bit_generator.state
    index, new = reinsert_positions(run.sim.position, run.sim.radius, run.geometry, rule, rng)
    assert np.array_equal(index, np.arange(7))
    assert run.reinsert() == 7 and run.n_reinserted == 7 and run.above[:7].all()
    assert np.array_equal(run.sim.position[:7], new)
    assert run.rng.bit_generator.state == rng.bit_generator.state
    assert run.reinsert() == 0


def test_a_full_hopper_stops_the_run_with_the_time():
    cfg = small_config(n_grains=100, settle_time=0.002, duration=0.004, average_start=0.0,
                       sample_interval=0.002, reinsert_interval=0.002)
    run = HopperRun(cfg)
    run.geometry = dataclasses.replace(run.geometry, height=float(run.sim.position[:, 2].max()))
    x = run.sim.position[:1]
    x[0, 2] = cfg.z_orifice - 3 * R
    run.sim.place([0], x)
    with pytest.raises(sim.SimulationError, match=r"could not reinsert grain 0 without overlap "
                                                  r"at t = 0 s .*too full for 100 grains"):
        run.reinsert()
