"""Head-on collisions against the analytic Hertz result and an independent solve_ivp reference.

Tolerances (from the engine issue): contact time within 0.5 %, elastic e_n = 1 within 1e-3;
damped e_n within 1 % (0.005 absolute where e_n < 0.05).
"""
import math

import numpy as np
import pytest

import sim
from helpers.twobody import (MASS, R, collide, hertz_contact_time, pair, pair_relative,
                     reference_restitution)

E = 1e8
E_EFF = E / 2


@pytest.mark.parametrize("v0", [0.01, 1.0])
@pytest.mark.parametrize("integrator", ["gear4", "verlet"])
def test_elastic_head_on(v0, integrator):
    model = sim.ContactModel(A=0.0)
    s = pair(v0, model, integrator=integrator)
    steps, vrel = collide(s, pair_relative)
    m_eff = MASS / 2
    k = E_EFF * math.sqrt(R / 2)
    tc = hertz_contact_time(m_eff, k, v0)
    assert steps * s.dt == pytest.approx(tc, rel=5e-3)
    assert vrel / v0 == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("A", [1e-5, 1e-4, 1e-3, 1e-2])
@pytest.mark.parametrize("v0", [0.01, 1.0])
def test_damped_head_on_restitution(A, v0):
    model = sim.ContactModel(A=A)
    s = pair(v0, model)
    _, vrel = collide(s, pair_relative, chunk=10)
    e_sim = vrel / v0
    e_ref, _ = reference_restitution(MASS / 2, E_EFF * math.sqrt(R / 2), A, v0)
    if e_ref < 0.05:
        assert e_sim == pytest.approx(e_ref, abs=5e-3)
    else:
        assert e_sim == pytest.approx(e_ref, rel=1e-2)


def test_damped_restitution_is_not_elastic():
    """Guard against a reference and an engine that both ignore A."""
    e_ref, _ = reference_restitution(MASS / 2, E_EFF * math.sqrt(R / 2), 1e-4, 1.0)
    assert 0.5 < e_ref < 0.8


# ---------------------------------------------------------------- walls: R_eff = R_i, m_eff = m

def _wall_relative(normal, point_on_wall):
    normal = np.asarray(normal, float)

    def rel(s):
        x = s.position[0]
        v = s.velocity[0]
        dist = float(np.dot(x - point_on_wall, normal))
        return float(np.dot(v, normal)), float(s.radius[0] - dist)
    return rel


def _cone_case(alpha=60.0, height_point=0.2):
    """A grain inside the cone moving along the inward wall normal towards the wall."""
    cone = sim.Cone(alpha_deg=alpha, orifice_diameter=0.04, height=0.6)
    a = math.radians(alpha)
    zc = height_point
    wall_point = np.array([zc / math.tan(a), 0.0, zc])
    # inward normal of the wall r = z / tan(alpha): (-sin a, 0, cos a)
    n_in = np.array([-math.sin(a), 0.0, math.cos(a)])
    return cone, wall_point, n_in


@pytest.mark.parametrize("A,v0", [(0.0, 1.0), (1e-4, 1.0), (1e-3, 0.01), (1e-2, 1.0)])
@pytest.mark.parametrize("wall_kind", ["plane", "cone", "lid"])
def test_wall_collision_uses_grain_radius(A, v0, wall_kind):
    model = sim.ContactModel(A=A)
    if wall_kind == "plane":
        wall, point, n_in = sim.Plane(point=(0, 0, 0), normal=(0, 0, 1)), np.zeros(3), \
            np.array([0.0, 0.0, 1.0])
    elif wall_kind == "lid":
        wall, point, n_in = sim.Disk(z=0.1, radius=0.03), np.array([0.0, 0.0, 0.1]), \
            np.array([0.0, 0.0, 1.0])
    else:
        wall, point, n_in = _cone_case()
    x0 = point + n_in * (R + 1e-9)
    s = sim.Simulation([x0], [R], model, velocity=[-v0 * n_in], walls=[wall],
                       gravity=(0, 0, 0), dt=1e-6)
    steps, vrel = collide(s, _wall_relative(n_in, point), chunk=1 if A == 0 else 10)
    k = E_EFF * math.sqrt(R)      # E_eff of grain and wall of the same material, R_eff = R
    if A == 0.0:
        assert steps * s.dt == pytest.approx(hertz_contact_time(MASS, k, v0), rel=5e-3)
        assert vrel / v0 == pytest.approx(1.0, abs=1e-3)
    else:
        e_ref, _ = reference_restitution(MASS, k, A, v0)
        tol = dict(abs=5e-3) if e_ref < 0.05 else dict(rel=1e-2)
        assert vrel / v0 == pytest.approx(e_ref, **tol)


def test_orifice_rim_contact_is_radial():
    """A grain hitting the rim of the orifice edge-on bounces back along the line to the rim."""
    cone = sim.Cone(alpha_deg=60.0, orifice_diameter=0.04, height=0.6)
    rim = np.array([0.02, 0.0, cone.z_orifice])
    n_out = np.array([0.0, 0.0, -1.0])          # approach the rim from straight below
    x0 = rim + n_out * (R + 1e-9)
    s = sim.Simulation([x0], [R], sim.ContactModel(A=0.0), velocity=[-0.5 * n_out],
                       walls=[cone], gravity=(0, 0, 0), dt=1e-6)
    steps, vrel = collide(s, _wall_relative(n_out, rim))
    assert vrel == pytest.approx(0.5, rel=2e-3)
    assert np.allclose(s.velocity[0, :2], 0.0, atol=1e-6)
