"""Independent references for the contact law: the analytic elastic Hertz contact time and a
solve_ivp integration of the damped, clamped head-on two-body equation

    m_eff xi'' = -max(0, k sqrt(xi) (xi + A xi')),   k = E_eff sqrt(R_eff).

They share no code with the engine's kernels; the tests and benchmarks/converge.py compare
the engine with them.
"""
from __future__ import annotations

import math

from scipy.integrate import solve_ivp
from scipy.special import beta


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
