"""The contact stress of a bed at rest (:mod:`sim.stress`) against cases with exact answers.

* A column of equal grains at rest on a frictionless floor: the force at each contact is the
  weight of the grains above it, so a bin that holds m contacts 2R apart (its edges halfway
  between them) has sigma_zz = rho_b g d exactly, d the depth of its middle below the top
  and rho_b = m_grain / (A 2R) the column's mass per volume (synthetic contacts, and the
  engine's own forces after the column has come to rest).
* Any bed at rest: the vertical virial of all contacts is the grains' potential energy,
  sum_c F_z l_z + sum_walls F_z z_c = sum_i m_i g z_i (each grain's contact forces carry its
  weight), whatever the walls' friction: the settled silo's recorded stress sums to it.
"""
import math

import numpy as np
import pytest

import sim
from sim.hopper import HopperConfig, HopperRun
from sim.stress import STRESS_COMPONENTS, contact_stress_profile, slice_volumes

R = 0.005
G = 10.0
ZZ = STRESS_COMPONENTS.index("zz")


def _column_contacts(n, mass, radius=R):
    """The contacts of an ideal column of n grains (centres at R + 2R k) on a floor at z = 0:
    force on the upper grain, branch, contact point; the floor first."""
    force = [[0.0, 0.0, n * mass * G]]
    branch = [[0.0, 0.0, radius]]
    point = [[0.0, 0.0, 0.0]]
    for k in range(n - 1):                      # grain k below, k + 1 above
        force.append([0.0, 0.0, (n - k - 1) * mass * G])
        branch.append([0.0, 0.0, 2 * radius])
        point.append([0.0, 0.0, 2 * radius * (k + 1)])
    return np.array(force), np.array(branch), np.array(point)


def test_a_column_on_a_frictionless_floor_gives_the_hydrostatic_stress():
    n, m, area, per_bin = 20, 4.0e-3, 3.0e-4, 3
    f, b, x = _column_contacts(n, m)
    # grain contacts at 2R k (k >= 1); each bin's edges halfway between contacts
    edges = 2 * R * (np.arange(0, n, per_bin) + 0.5)
    vol = area * np.diff(edges)
    prof = contact_stress_profile(f, b, x, edges, vol)
    rho_b = m / (area * 2 * R)
    depth = 2 * R * n - 0.5 * (edges[:-1] + edges[1:])
    np.testing.assert_allclose(prof.stress[:, ZZ], rho_b * G * depth, rtol=1e-12)
    assert np.all(prof.contacts == per_bin)
    np.testing.assert_allclose(prof.stress[:, 1:], 0.0, atol=1e-12)   # no horizontal force


def test_the_frame_is_cylindrical_and_the_tensor_symmetric():
    # one contact on the x axis pushing radially, one on the y axis with a shear pair
    f = np.array([[3.0, 0.0, 0.0], [0.0, 2.0, 1.0]])
    b = np.array([[0.5, 0.0, 0.0], [0.0, 0.0, 4.0]])
    x = np.array([[1.0, 0.0, 0.5], [0.0, 2.0, 0.5]])
    prof = contact_stress_profile(f, b, x, [0.0, 1.0], [2.0])
    zz, rr, tt, rz = prof.stress[0]
    assert zz == pytest.approx(1.0 * 4.0 / 2.0)
    assert rr == pytest.approx(3.0 * 0.5 / 2.0)           # e_r = e_y at the second point
    assert tt == pytest.approx(0.0)
    assert rz == pytest.approx(0.5 * (2.0 * 4.0) / 2.0)   # (F_r l_z + F_z l_r) / 2


def test_bad_input_is_named():
    f, b, x = _column_contacts(3, 1e-3)
    with pytest.raises(ValueError, match="branch"):
        contact_stress_profile(f, b[:2], x, [0.0, 1.0], [1.0])
    with pytest.raises(ValueError, match="volume"):
        contact_stress_profile(f, b, x, [0.0, 1.0], [0.0])
    with pytest.raises(ValueError, match="z_edges"):
        contact_stress_profile(f, b, x, [1.0, 0.0], [1.0])


def test_slice_volumes_of_a_cone_and_a_cylinder():
    tan_a = math.tan(math.radians(60.0))
    edges = np.array([0.0, 0.1, 0.3])
    vol = slice_volumes(edges, lambda z: z / tan_a)
    exact = math.pi / (3 * tan_a ** 2) * np.diff(edges ** 3)
    np.testing.assert_allclose(vol, exact, rtol=1e-12)
    np.testing.assert_allclose(slice_volumes(edges, lambda z: np.full_like(z, 0.2)),
                               math.pi * 0.04 * np.diff(edges), rtol=1e-12)


@pytest.mark.slow
def test_the_engine_column_at_rest_carries_its_weight():
    n = 8
    pos = np.zeros((n, 3))
    pos[:, 2] = R + 2.0 * R * np.arange(n) * 1.001      # just apart: they fall into contact
    model = sim.ContactModel(mu_s=0.0, mu_d=0.0, kt=0.0, gamma_t=0.0)
    s = sim.Simulation(pos, np.full(n, R), model, walls=[sim.Plane()], gravity=(0, 0, -G),
                       dt=2e-6, integrator="verlet")
    s.run(100_000)                                      # 0.2 s: at rest (the dashpot)
    m = float(s.mass[0])
    assert np.max(np.abs(s.velocity)) < 1e-6
    pairs, force, point = s.pair_forces()
    order = np.argsort(point[:, 2])
    assert sorted(map(sorted, pairs[order].tolist())) == [[k, k + 1] for k in range(n - 1)]
    x = s.position
    # the force on the pair's first grain: pushed away from the second, by the weight above
    up = np.sign(x[pairs[:, 0], 2] - x[pairs[:, 1], 2])
    np.testing.assert_allclose((up * force[:, 2])[order], m * G * np.arange(n - 1, 0, -1),
                               rtol=1e-6)
    np.testing.assert_allclose(force[:, :2], 0.0, atol=1e-12)
    touching, wf, fn, ft, wpoint = s.wall_forces(0)
    assert touching.tolist() == [True] + [False] * (n - 1)
    assert wf[0, 2] == pytest.approx(n * m * G, rel=1e-6)
    assert wpoint[0, 2] == pytest.approx(0.0, abs=1e-12)
    prof = contact_stress_profile(force, x[pairs[:, 0]] - x[pairs[:, 1]], point,
                                  [point[order[0], 2] - R, point[order[-1], 2] + R], [1.0])
    # every grain-grain contact: sum of (weight above) x (its branch), over the unit volume
    branch = np.abs(np.diff(x[:, 2]))
    expected = float(np.sum(m * G * np.arange(n - 1, 0, -1) * branch))
    assert prof.stress[0, ZZ] == pytest.approx(expected, rel=1e-6)


@pytest.mark.slow
def test_the_settled_silo_stress_sums_to_the_grains_potential_energy():
    """sum_bins sigma_zz V = sum_c F_z l_z = sum_i m_i g z_i - sum_walls F_z z_c, at rest."""
    cfg = HopperConfig(n_grains=400, radius=R, orifice_diameter=6 * R, alpha_deg=0.0,
                       shape="silo", silo_diameter=14 * R, lattice_spacing=2.4 * R,
                       dt=5e-6, integrator="verlet", settle_time=0.35, duration=0.005,
                       reinsert_interval=0.005, sample_interval=0.005, average_start=0.0,
                       n_blocks=2, seed=11)
    run = HopperRun(cfg)
    run.sim.run(run.settle_steps)
    profile = run._contact_stress()
    vol = slice_volumes(run.rho_edges, lambda h: cfg.wall_radius(h + cfg.z_orifice))
    virial = float(np.sum(profile.stress[:, ZZ] * vol))
    x = run.sim.position
    potential = float(np.sum(run.sim.mass * cfg.gravity * x[:, 2]))
    wall_z = 0.0
    for wall in (run.cone, run.lid, run.cylinder):
        touching, f, _, _, c = run.sim.wall_forces(wall)
        wall_z += float(np.sum(f[touching, 2] * c[touching, 2]))
    assert np.sum(profile.contacts) > 2 * cfg.n_grains          # a dense, connected bed
    assert virial == pytest.approx(potential - wall_z, rel=0.02)
    # the cylinder carries part of the weight (the paper's wall friction), never more
    touching, f, _, _, _ = run.sim.wall_forces(run.cylinder)
    carried = float(np.sum(f[touching, 2]))
    assert 0.0 <= carried < float(np.sum(run.sim.mass)) * cfg.gravity
