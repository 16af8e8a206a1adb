"""sim.Cylinder against the analytic Hertz results, as the plane, cone and lid are tested in
test_collisions.py: a grain hitting the vertical wall from inside and from outside (the wall
is two-sided), elastic and damped, and a grain pressed against it at rest.

The wall uses R_eff = the grain radius (its curvature is not part of the contact law) and
E_eff of the wall as a second body of the grains' material, so m_eff = m and
k = (E/2) sqrt(R).
"""
import math

import numpy as np
import pytest

import sim
from helpers.twobody import MASS, R, collide, hertz_contact_time, reference_restitution

E_EFF = 1e8 / 2
K = E_EFF * math.sqrt(R)
R_CYL = 0.05
Z_MID = 0.1


def _cylinder():
    return sim.Cylinder(radius=R_CYL, z_bottom=0.0, z_top=0.2)


def _case(side: str, azimuth_deg: float):
    """Wall point, unit normal pointing from the wall towards the grain, start position."""
    phi = math.radians(azimuth_deg)
    e_r = np.array([math.cos(phi), math.sin(phi), 0.0])
    wall_point = R_CYL * e_r + np.array([0.0, 0.0, Z_MID])
    n_to_grain = -e_r if side == "inside" else e_r
    return wall_point, n_to_grain, wall_point + n_to_grain * (R + 1e-9)


def _relative(point, normal):
    def rel(s):
        dist = float(np.dot(s.position[0] - point, normal))
        return float(np.dot(s.velocity[0], normal)), float(s.radius[0] - dist)
    return rel


@pytest.mark.parametrize("side,azimuth", [("inside", 0.0), ("inside", 130.0),
                                          ("outside", -40.0)])
@pytest.mark.parametrize("A,v0", [(0.0, 1.0), (0.0, 0.01), (1e-4, 1.0), (1e-2, 1.0)])
def test_grain_bounces_off_the_cylinder_wall(side, azimuth, A, v0):
    point, n, x0 = _case(side, azimuth)
    s = sim.Simulation([x0], [R], sim.ContactModel(A=A), velocity=[-v0 * n],
                       walls=[_cylinder()], gravity=(0, 0, 0), dt=1e-6)
    steps, vrel = collide(s, _relative(point, n), chunk=1 if A == 0 else 10)
    if A == 0.0:
        assert steps * s.dt == pytest.approx(hertz_contact_time(MASS, K, v0), rel=5e-3)
        assert vrel / v0 == pytest.approx(1.0, abs=1e-3)
    else:
        e_ref, _ = reference_restitution(MASS, K, A, v0)
        tol = dict(abs=5e-3) if e_ref < 0.05 else dict(rel=1e-2)
        assert vrel / v0 == pytest.approx(e_ref, **tol)
    # a normal impact stays normal: no tangential or vertical velocity appears
    v = s.velocity[0]
    assert np.linalg.norm(v - np.dot(v, n) * n) < 1e-9 * max(v0, 1.0)
    assert s.position[0, 2] == pytest.approx(Z_MID, abs=1e-12)


def test_grain_pressed_against_the_cylinder_rests_at_the_hertz_overlap():
    """Gravity g along +x presses a grain against the inside of the wall: at rest
    m g = k xi^(3/2)."""
    g = 10.0
    point, n, x0 = _case("inside", 0.0)
    s = sim.Simulation([x0], [R], sim.ContactModel(A=1e-3), walls=[_cylinder()],
                       gravity=(g, 0.0, 0.0), dt=1e-6)
    s.run(30_000)       # ~ 50 periods of the linearised contact oscillation, damping ratio ~0.6
    _, overlap = _relative(point, n)(s)
    assert overlap == pytest.approx((MASS * g / K) ** (2.0 / 3.0), rel=1e-3)
    assert np.linalg.norm(s.velocity[0]) < 1e-6


def test_cylinder_rejects_bad_geometry():
    with pytest.raises(ValueError):
        sim.Cylinder(radius=0.0)
    with pytest.raises(ValueError):
        sim.Cylinder(radius=0.1, z_bottom=1.0, z_top=0.5)
