"""Friction checks of docs/physics.md: a sliding sphere ends rolling at 5/7 v0; a locked block on
a slowly tilted incline holds below atan(mu_s) and slips above it."""
import math

import pytest

import sim
from helpers.twobody import MASS, R

G = 10.0


def _resting_overlap(model):
    """Static overlap of a grain resting on a wall of the same material under gravity, m:
    m g = E_eff sqrt(R) xi^(3/2)."""
    return (MASS * G / (model.E_eff * math.sqrt(R))) ** (2.0 / 3.0)


def test_sliding_sphere_ends_rolling_at_five_sevenths():
    model = sim.ContactModel()
    v0 = 1.0
    z0 = R - _resting_overlap(model)
    s = sim.Simulation([[0.0, 0.0, z0]], [R], model, velocity=[[v0, 0.0, 0.0]],
                       walls=[sim.Plane()], gravity=(0, 0, -G), dt=1e-6)
    t_roll = 2 * v0 / (7 * model.mu_d * G)       # sliding with mu_d throughout
    slip_end = None
    chunk = 200
    while s.time < 4.0 * t_roll:                  # let the stuck spring ring down
        s.run(chunk)
        if slip_end is None and s.state.walls.wst[0, 0] == 1:   # the wall contact sticks (STICKING)
            slip_end = s.time
    assert s.velocity[0, 0] == pytest.approx(5.0 / 7.0 * v0, rel=1e-2)
    assert s.angular_velocity[0, 1] * R == pytest.approx(5.0 / 7.0 * v0, rel=1e-2)
    # the contact slid with mu_d (not mu_s, not a saw-tooth between them) until rolling
    assert slip_end == pytest.approx(t_roll, rel=3e-2)


def _tilt_until_slip(model, theta_end_deg, rate_deg_per_s=30.0, chunk=500):
    """Tilt gravity slowly from 0 (a fresh spring) and return the angle where the locked block
    starts to slide (deg), or None if it held up to theta_end_deg."""
    z0 = R - _resting_overlap(model)
    s = sim.Simulation([[0.0, 0.0, z0]], [R], model, walls=[sim.Plane()],
                       gravity=(0, 0, -G), dt=1e-6, rotation=False)
    s.run(20000)                                  # settle the normal oscillation
    theta = 0.0
    while theta < theta_end_deg:
        theta = min(theta_end_deg, theta + rate_deg_per_s * chunk * s.dt)
        th = math.radians(theta)
        s.gravity[:] = (G * math.sin(th), 0.0, -G * math.cos(th))
        s.run(chunk)
        if s.velocity[0, 0] > 0.005:   # m/s: sliding (the stuck spring creeps at ~3e-4 m/s)
            return theta
    return None


@pytest.mark.slow
def test_locked_block_slips_at_atan_mu_s():
    model = sim.ContactModel()
    critical = math.degrees(math.atan(model.mu_s))        # 38.66 deg
    assert _tilt_until_slip(model, critical - 1.0) is None
    slip = _tilt_until_slip(model, critical + 4.0)
    assert slip is not None
    assert slip == pytest.approx(critical, abs=1.0)


def test_free_sphere_on_incline_rolls_with_five_sevenths_g_sin():
    model = sim.ContactModel()
    theta = math.radians(20.0)
    z0 = R - _resting_overlap(model) * math.cos(theta) ** (2 / 3)
    s = sim.Simulation([[0.0, 0.0, z0]], [R], model, walls=[sim.Plane()],
                       gravity=(G * math.sin(theta), 0.0, -G * math.cos(theta)), dt=1e-6)
    s.run(20000)
    v1, t1 = s.velocity[0, 0], s.time
    s.run(50000)
    accel = (s.velocity[0, 0] - v1) / (s.time - t1)
    assert accel == pytest.approx(5.0 / 7.0 * G * math.sin(theta), rel=1e-2)
