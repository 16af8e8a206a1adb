"""The grain–wall parameters of their own ([wall], ``sim.WallContact``): they reach the wall
contacts and only them; unset they are the grains' values bit for bit; the wall spring's
finite memory against an independent solve_ivp reference."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import sim
from sim.hopper import HopperConfig, HopperRun
from helpers.twobody import MASS, R, collide, pair, pair_relative, reference_restitution

G = 10.0
E = 1e8


def _wall_relative(s):
    x, v = s.position[0], s.velocity[0]
    return float(v[2]), float(s.radius[0] - x[2])


def _resting_overlap(E_eff):
    """m g = E_eff sqrt(R) xi^(3/2), m."""
    return (MASS * G / (E_eff * math.sqrt(R))) ** (2.0 / 3.0)


@pytest.mark.parametrize("A_wall,E_wall", [(1e-4, 1e8), (1e-3, 3e8)])
def test_wall_collision_uses_the_wall_parameters(A_wall, E_wall):
    """A grain hitting a plane: e_n from solve_ivp with the wall's A and E_eff = (1/E + 1/E_w)^-1;
    the grains' own A (0.01 s, nearly perfectly inelastic) would give e_n ~ 0.002."""
    v0 = 1.0
    model = sim.ContactModel(wall=sim.WallContact(A=A_wall, E=E_wall))
    s = sim.Simulation([[0, 0, R + 1e-9]], [R], model, velocity=[[0, 0, -v0]],
                       walls=[sim.Plane()], gravity=(0, 0, 0), dt=1e-6)
    _, vrel = collide(s, _wall_relative, chunk=10)
    k = 1.0 / (1.0 / E + 1.0 / E_wall) * math.sqrt(R)
    e_ref, _ = reference_restitution(MASS, k, A_wall, v0)
    assert vrel / v0 == pytest.approx(e_ref, rel=1e-2)
    assert e_ref > 0.05            # far from the grains' A (e_n ~ 0.002): the wall's A acts


def test_wall_parameters_do_not_reach_grain_pairs():
    """A head-on pair of grains is the same bit for bit whatever the wall's parameters."""
    runs = []
    for wall in (sim.WallContact(), sim.WallContact(E=3e8, A=1e-4, kt=7.0, gamma_t=0.01,
                                                    mu_s=0.1, mu_d=0.05, spring_memory=1e-3)):
        s = pair(0.5, sim.ContactModel(A=1e-4, wall=wall))
        collide(s, pair_relative, chunk=10)
        runs.append((s.position.copy(), s.velocity.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


def test_sphere_slides_on_the_cone_with_the_wall_friction():
    """A sphere sliding on a plane ends rolling after t = 2 v0 / (7 mu_d g), with the wall's
    mu_d (0.2), not the grains' (0.6)."""
    model = sim.ContactModel(wall=sim.WallContact(mu_s=0.3, mu_d=0.2))
    v0 = 1.0
    s = sim.Simulation([[0.0, 0.0, R - _resting_overlap(model.E_eff_wall)]], [R], model,
                       velocity=[[v0, 0.0, 0.0]], walls=[sim.Plane()], gravity=(0, 0, -G),
                       dt=1e-6)
    t_roll = 2 * v0 / (7 * 0.2 * G)
    slip_end = None
    while s.time < 1.5 * t_roll:
        s.run(200)
        if slip_end is None and s.state.walls.wst[0, 0] == 1:
            slip_end = s.time
    assert slip_end == pytest.approx(t_roll, rel=3e-2)
    assert s.velocity[0, 0] == pytest.approx(5 / 7 * v0, rel=2e-2)


def test_locked_block_on_an_incline_slips_at_atan_of_the_wall_mu_s():
    """Rotation locked, gravity tilted slowly: holds below atan(mu_s_wall) = 16.7 deg (the
    grains' mu_s = 0.8 would hold to 38.7 deg), slips just above."""
    mu_s = 0.3
    model = sim.ContactModel(wall=sim.WallContact(mu_s=mu_s, mu_d=0.25))
    critical = math.degrees(math.atan(mu_s))

    def tilt(theta_end, rate=30.0, chunk=500):
        s = sim.Simulation([[0, 0, R - _resting_overlap(model.E_eff_wall)]], [R], model,
                           walls=[sim.Plane()], gravity=(0, 0, -G), dt=1e-6, rotation=False)
        s.run(20000)
        theta = 0.0
        while theta < theta_end:
            theta = min(theta_end, theta + rate * chunk * s.dt)
            th = math.radians(theta)
            s.gravity[:] = (G * math.sin(th), 0.0, -G * math.cos(th))
            s.run(chunk)
            if s.velocity[0, 0] > 0.005:
                return theta
        return None

    assert tilt(critical - 1.0) is None
    slip = tilt(critical + 4.0)
    assert slip == pytest.approx(critical, abs=1.0)


def test_wall_spring_memory_against_solve_ivp():
    """A locked block resting on a plane, pushed sideways (v0 = 5 mm/s), always sticking
    (mu_s = 100): m v' = -k_t zeta - gamma_t v, zeta' = v - zeta / T. The engine's exact
    per-step decay against solve_ivp, for T = 2 ms (strongly leaking) and T = inf (the paper's
    law: a damped oscillation)."""
    v0 = 0.005
    paths = []
    for T in (2e-3, math.inf):
        model = sim.ContactModel(wall=sim.WallContact(mu_s=100.0, mu_d=100.0, spring_memory=T))
        s = sim.Simulation([[0, 0, R - _resting_overlap(model.E_eff_wall)]], [R], model,
                           velocity=[[v0, 0, 0]], walls=[sim.Plane()], gravity=(0, 0, -G),
                           dt=1e-6, rotation=False, integrator="verlet")
        kt, gt = model.kt, model.gamma_t
        leak = 0.0 if math.isinf(T) else 1.0 / T

        def rhs(t, y, kt=kt, gt=gt, leak=leak):
            x, v, z = y
            return [v, (-kt * z - gt * v) / MASS, v - leak * z]

        times = np.linspace(0.002, 0.02, 10)
        ref = solve_ivp(rhs, (0, times[-1]), [0.0, v0, 0.0], t_eval=times, rtol=1e-10,
                        atol=1e-14)
        got = []
        for t in times:
            s.run(int(round(t / s.dt)) - s.step)
            got.append(s.position[0, 0])
        scale = np.max(np.abs(ref.y[0]))
        assert np.max(np.abs(np.array(got) - ref.y[0])) < 0.01 * scale, T
        paths.append(np.array(got))
    # the two laws differ far beyond that tolerance (the test can tell them apart)
    assert np.max(np.abs(paths[0] - paths[1])) > 0.2 * np.max(np.abs(paths[1]))


def test_unset_wall_values_are_the_grains_bit_for_bit():
    """A short hopper run with WallContact() and with every wall value set to the grains'
    gives the same trajectories to the last bit."""
    base = dict(n_grains=150, radius=R, orifice_diameter=8 * R, settle_time=0.01,
                duration=0.01, average_start=0.0, sample_interval=0.005,
                reinsert_interval=0.005, dt=5e-6, integrator="verlet", n_blocks=2)
    g = sim.ContactModel()
    explicit = sim.WallContact(E=g.E, A=g.A, kt=g.kt, gamma_t=g.gamma_t, mu_s=g.mu_s,
                               mu_d=g.mu_d)
    runs = [HopperRun(HopperConfig(**base, model=sim.ContactModel(wall=w))).run()
            for w in (sim.WallContact(), explicit)]
    assert np.array_equal(runs[0].final_position, runs[1].final_position)
    assert np.array_equal(runs[0].grid_sum_v, runs[1].grid_sum_v)


def test_bad_wall_values_are_refused():
    with pytest.raises(ValueError, match="wall mu_d"):
        sim.ContactModel(wall=sim.WallContact(mu_d=0.9))          # > the grains' mu_s 0.8
    with pytest.raises(ValueError, match="spring_memory"):
        sim.WallContact(spring_memory=0.0)
    with pytest.raises(ValueError, match="WallContact.A"):
        sim.WallContact(A=-1.0)
