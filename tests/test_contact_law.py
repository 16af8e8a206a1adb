"""The stateless contact kernels of sim.kernels.contact against slow NumPy references.

The kernels take shortcuts that are exact to round-off (one square root for sqrt(R_eff) sqrt(xi),
the spring's rotation by its series when the normal turned little, the Coulomb test on squares);
the references here write the paper's expressions out directly.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from sim.kernels.contact import (ROTATION_SERIES_MAX, SLIDING, STICKING, normal_force,
                                 split_normal_force, tangential_force)

KT, GT, MU_S, MU_D, DT = 100.0, 0.1, 0.8, 0.6, 1e-5


def reference_tangential(n, vt, z, state, fn):
    """Luding's spring, written out: turn z into the tangent plane keeping |z|, integrate,
    trial force, hysteretic Coulomb limit (the contract of ``tangential_force``)."""
    p = z - np.dot(z, n) * n
    if np.dot(p, p) > 0.0:
        p = p * math.sqrt(np.dot(z, z) / np.dot(p, p))
    p = p + vt * DT
    f0 = -KT * p - GT * vt
    mu = MU_D if state == SLIDING else MU_S
    if np.linalg.norm(f0) > mu * fn:
        ft = MU_D * fn * f0 / np.linalg.norm(f0)
        return ft, -(ft + GT * vt) / KT, SLIDING
    return f0, p, STICKING


def _unit(v):
    return v / np.linalg.norm(v)


def _cases(rng, n_cases=400):
    """(n, v_t, z, state, f_n): springs at angles to the tangent plane from 1e-7 rad to
    nearly along n (e = (z.n)^2/|z|^2 from 1e-14 to 0.99, across the series' limit), a zero
    spring and one exactly along n."""
    for q in range(n_cases):
        n = _unit(rng.normal(size=3))
        t = _unit(np.cross(n, rng.normal(size=3)))
        vt = rng.normal(size=3) * 1e-3
        vt -= np.dot(vt, n) * n
        e = 10 ** rng.uniform(-14, math.log10(0.99))
        zlen = 10 ** rng.uniform(-8, -4)
        z = zlen * (math.sqrt(1 - e) * t + math.sqrt(e) * n * rng.choice([-1, 1]))
        if q == 0:
            z = np.zeros(3)
        elif q == 1:
            z = zlen * n
        state = (STICKING, SLIDING)[q % 2]
        fn = 10 ** rng.uniform(-6, 0)
        yield n, vt, z, state, fn


def test_tangential_force_matches_the_written_out_law_across_the_rotation_series_limit():
    """Forces, springs and states agree with the reference to 1e-12 of their scale, for every
    angle between the spring and the tangent plane (both sides of ROTATION_SERIES_MAX)."""
    rng = np.random.default_rng(7)
    n_series = 0
    for n, vt, z, state, fn in _cases(rng):
        ft_ref, z_ref, st_ref = reference_tangential(n, vt, z, state, fn)
        fx, fy, fz, zx, zy, zz, st = tangential_force(*n, *vt, *z, state, fn, DT, KT, GT,
                                                      MU_S, MU_D)
        if np.dot(z, z) > 0 and np.dot(z, n) ** 2 / np.dot(z, z) < ROTATION_SERIES_MAX:
            n_series += 1
        f_scale = max(np.linalg.norm(ft_ref), 1e-300)
        z_scale = max(np.linalg.norm(z_ref), 1e-300)
        if abs(np.linalg.norm(KT * z_ref + GT * vt) - MU_S * fn) < 1e-9 * MU_S * fn:
            continue                    # on the Coulomb limit itself: either regime is right
        assert st == st_ref
        np.testing.assert_allclose([fx, fy, fz], ft_ref, rtol=0, atol=1e-12 * f_scale)
        np.testing.assert_allclose([zx, zy, zz], z_ref, rtol=0, atol=1e-12 * z_scale)
    assert 100 < n_series < 350         # both branches were exercised


def test_turned_spring_keeps_its_length_to_round_off():
    """With v_t = 0 and no slip the spring is only turned: |z| is kept to 4e-16 relative,
    the series' remainder included, and it lies in the tangent plane."""
    rng = np.random.default_rng(11)
    for e in np.logspace(-14, -1, 40):
        n = _unit(rng.normal(size=3))
        t = _unit(np.cross(n, rng.normal(size=3)))
        z = 3e-6 * (math.sqrt(1 - e) * t + math.sqrt(e) * n)
        *_, zx, zy, zz, st = tangential_force(*n, 0.0, 0.0, 0.0, *z, STICKING, 1.0, DT, KT,
                                              GT, MU_S, MU_D)
        zt = np.array([zx, zy, zz])
        assert st == STICKING
        assert np.linalg.norm(zt) == pytest.approx(3e-6, rel=4e-16 * 8)
        assert abs(np.dot(zt, n)) < 1e-15 * 3e-6


def test_normal_forces_are_the_papers_law():
    """f_n = max(0, E_eff sqrt(R_eff) sqrt(xi) (xi + A dxi/dt)) with two roots, against the
    kernels' one root; the split's dashpot c = E_eff sqrt(R_eff) A sqrt(xi)."""
    E, reff, A = 5e7, 5e-4, 0.01
    for xi in (1e-9, 3e-6, 4e-5):
        for xi_dot in (0.1, 0.0, -1e-3, -10.0):
            ref = max(0.0, E * math.sqrt(reff) * math.sqrt(xi) * (xi + A * xi_dot))
            assert normal_force(E, reff, xi, xi_dot, A) == pytest.approx(ref, rel=1e-14,
                                                                         abs=1e-300)
            f_el, f_n, c = split_normal_force(E, reff, xi, xi_dot, A)
            assert f_n == pytest.approx(ref, rel=1e-14, abs=1e-300)
            assert f_el == pytest.approx(E * math.sqrt(reff) * xi ** 1.5, rel=1e-14)
            assert c == pytest.approx(E * math.sqrt(reff) * A * math.sqrt(xi), rel=1e-14)


def test_coincident_grains_stop_with_an_overlap_diagnosis():
    """Two grains at the same centre (d = 0, no normal): the force kernel's division is IEEE
    (error_model="numpy"), so the run stops with the overlap's diagnosis, for every scheme."""
    import sim
    from sim.errors import SimulationError
    for integrator in sim.INTEGRATORS:
        with pytest.raises(SimulationError, match="overlap of grains 0 and 1 is 0.002 m"):
            # (Gear evaluates the forces already when it starts, for its initial state)
            s = sim.Simulation([[0, 0, 0.01], [0, 0, 0.01]], [1e-3, 1e-3], sim.ContactModel(),
                               walls=[], dt=1e-6, integrator=integrator)
            s.run(2)
