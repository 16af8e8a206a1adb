"""Two-body fixtures and independent references for the contact-law tests.

The references integrate the head-on equation ``m_eff xi'' = -max(0, k sqrt(xi) (xi + A xi'))``
with scipy's solve_ivp at tight tolerances; they share no code with the engine.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp
from scipy.special import beta

import sim

R = 0.005
RHO = 8000.0
MASS = RHO * 4.0 / 3.0 * math.pi * R ** 3


def hertz_contact_time(m_eff, k, v0):
    """Elastic Hertz contact time, s: t_c = 2 (xi_max/v0) int_0^1 du / sqrt(1 - u^(5/2)),
    with xi_max = (5 m_eff v0^2 / (4 k))^(2/5); the integral is (2/5) B(2/5, 1/2)."""
    xi_max = (5.0 * m_eff * v0 ** 2 / (4.0 * k)) ** 0.4
    return 2.0 * xi_max / v0 * 0.4 * beta(0.4, 0.5)


def reference_restitution(m_eff, k, A, v0):
    """e_n and contact time of the damped, clamped head-on collision by solve_ivp."""

    def rhs(t, y):
        xi, xid = y
        f = k * math.sqrt(max(xi, 0.0)) * (xi + A * xid) if xi > 0 else 0.0
        return [xid, -max(f, 0.0) / m_eff]

    def separated(t, y):
        return y[0]

    separated.terminal = True
    separated.direction = -1
    t_guess = 10 * hertz_contact_time(m_eff, k, v0) + 20 * A
    sol = solve_ivp(rhs, (0.0, t_guess), [1e-14, v0], method="LSODA", rtol=1e-10,
                    atol=1e-16, events=separated, max_step=hertz_contact_time(m_eff, k, v0) / 200)
    assert sol.status == 1, "reference collision did not end"
    return -sol.y_events[0][0][1] / v0, sol.t_events[0][0]


def pair(v0, model, integrator="gear4", dt=1e-6, radii=(R, R)):
    """Two grains approaching head-on along x at relative speed v0 (m/s), just touching."""
    r1, r2 = radii
    gap = 1e-9
    pos = [[-r1 - gap, 0.0, 0.0], [r2 + gap, 0.0, 0.0]]
    vel = [[0.5 * v0, 0.0, 0.0], [-0.5 * v0, 0.0, 0.0]]
    return sim.Simulation(pos, [r1, r2], model, velocity=vel, gravity=(0, 0, 0), dt=dt,
                          integrator=integrator)


def collide(s, relative, max_steps=2_000_000, chunk=1):
    """Run until the contact has ended; return (contact steps, final relative velocity).

    ``relative(s)`` gives the separation speed along the normal (m/s, > 0 when separating)
    and the overlap (m)."""
    steps_in_contact = 0
    touched = False
    done = 0
    while done < max_steps:
        s.run(chunk)
        done += chunk
        vrel, overlap = relative(s)
        if overlap > 0:
            touched = True
            steps_in_contact += chunk
        elif touched:
            return steps_in_contact, vrel
    raise AssertionError("collision did not end")


def pair_relative(s):
    x = s.position
    v = s.velocity
    r = s.radius
    d = x[1] - x[0]
    n = d / np.linalg.norm(d)
    return float(np.dot(v[1] - v[0], n)), float(r[0] + r[1] - np.linalg.norm(d))
