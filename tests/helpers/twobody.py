"""Two-body fixtures and independent references for the contact-law tests.

The references (analytic Hertz, solve_ivp of the damped head-on equation) are in
:mod:`sim.reference`; they share no code with the engine.
"""
from __future__ import annotations

import math

import numpy as np
import sim
from sim.reference import hertz_contact_time, reference_restitution  # noqa: F401

R = 0.005
RHO = 8000.0
MASS = RHO * 4.0 / 3.0 * math.pi * R ** 3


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
