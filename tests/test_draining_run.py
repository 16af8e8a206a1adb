"""A draining run (``reinsertion = "off"``) with the real engine: nothing comes back, every
discharged grain ends parked at rest beside the vessel, touching nothing, and the discharge
counts it once (sim.reinsertion.parking_slots)."""
import numpy as np
import pytest

from sim.hopper import HopperConfig, HopperRun
from sim.reinsertion import PARKING_SPACING, parking_slots

R = 0.005

pytestmark = pytest.mark.slow           # a small silo drained with the real engine


def test_parking_slots_are_apart_below_the_orifice_and_beside_the_vessel():
    cfg = HopperConfig(n_grains=300, radius=R, orifice_diameter=8 * R, alpha_deg=0.0,
                       shape="silo", silo_diameter=16 * R, reinsertion="off")
    run = HopperRun(cfg)
    slots = parking_slots(1000, run.geometry)
    d = np.linalg.norm(slots[:, None, :] - slots[None, :, :], axis=2)
    np.fill_diagonal(d, np.inf)
    assert d.min() == pytest.approx(PARKING_SPACING * cfg.r_max)
    assert np.all(slots[:, 2] <= cfg.z_orifice - 4 * cfg.r_max + 1e-12)
    assert np.all(np.hypot(slots[:, 0], slots[:, 1]) >= cfg.silo_radius + 4 * cfg.r_max)


def test_a_drained_silo_parks_its_grains_once_and_for_all():
    cfg = HopperConfig(n_grains=300, radius=R, orifice_diameter=8 * R, alpha_deg=0.0,
                       shape="silo", silo_diameter=16 * R, lattice_spacing=2.4 * R,
                       dt=5e-6, integrator="verlet", settle_time=0.25, duration=0.6,
                       reinsert_interval=0.05, sample_interval=0.01, average_start=0.0,
                       n_blocks=2, seed=5, reinsertion="off")
    run = HopperRun(cfg)
    res = run.run()
    inside = res.n_inside
    assert inside[0] == cfg.n_grains and inside[-1] < 0.8 * cfg.n_grains   # it drained
    assert np.all(np.diff(inside) <= 0)                   # nothing ever came back
    assert res.n_reinserted == 0 and np.all(res.reinserted_count == 0)
    x = run.sim.position
    below = x[:, 2] < cfg.z_orifice
    assert res.discharged_count[-1] == below.sum() == cfg.n_grains - inside[-1]
    mass = run.sim.mass
    assert res.discharged_mass[-1] == pytest.approx(mass[below].sum(), rel=1e-12)
    # the parked grains (beside the vessel; the others below are still falling from the
    # orifice) touch nothing: no grain-grain contact and no wall contact
    parked = np.flatnonzero(np.hypot(x[:, 0], x[:, 1]) > cfg.silo_radius + 3 * cfg.r_max)
    assert parked.size > 0.5 * below.sum()
    pairs = run.sim.contacts()
    assert not np.isin(pairs, parked).any()
    for wall in (run.cone, run.lid, run.cylinder):
        fn, _, _ = run.sim.wall_contacts(wall)
        assert np.all(fn[parked] == 0.0)
