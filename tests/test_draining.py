"""The flow rate against the fill height of a draining silo (workflow.analysis.draining) on a
synthetic drain with a known law: W = W_inf while the bed is deeper than h_c, then falling
linearly with the fill height."""
import math

import numpy as np
import pytest

from workflow.analysis.draining import departure_height, drain_curve

RS, RHO_B, W_INF = 0.075, 4900.0, 4.0
AREA = math.pi * RS ** 2
H0 = 0.5                 # m: the fill at the opening
H_C = 0.18               # m: below this W falls as h / H_C


def synthetic_drain(dt=0.005, noise=0.0, seed=0):
    """Integrate dM/dt = -W(h(M)) with M = rho_b A h; the discharged mass sampled every dt."""
    rng = np.random.default_rng(seed)
    t, h, out = 0.0, H0, []
    times = []
    total = RHO_B * AREA * H0
    while h > 0.03 and t < 30:
        times.append(t)
        out.append(total - RHO_B * AREA * h)
        W = W_INF * min(1.0, h / H_C)
        h -= W * dt / (RHO_B * AREA)
        t += dt
    m = np.array(out) + noise * rng.standard_normal(len(out))
    return np.array(times), m, total


def test_the_curve_follows_the_synthetic_law():
    t, m, total = synthetic_drain()
    c = drain_curve(t, m, total, RHO_B, RS)
    deep = c.h_fill > H_C + 0.02
    assert np.allclose(c.W[deep], W_INF, rtol=1e-6)
    shallow = c.h_fill < H_C - 0.02
    assert np.allclose(c.W[shallow], W_INF * c.h_fill[shallow] / H_C, rtol=0.02)
    # the fill height is the mass inside over rho_b A: H0 at the start
    assert c.h_fill[0] == pytest.approx(H0 - W_INF * 0.1 / (RHO_B * AREA), rel=1e-6)


def test_the_departure_is_found_near_the_known_height():
    t, m, total = synthetic_drain(noise=0.002, seed=1)
    c = drain_curve(t, m, total, RHO_B, RS)
    dep = departure_height(c, 2 * RS, plateau_diameters=1.5)
    assert dep.note == "ok"
    assert dep.plateau == pytest.approx(W_INF, rel=0.01)
    # W falls below the plateau by 3 sigma within a few cm under H_C
    assert H_C - 0.05 < dep.height <= H_C + 0.01


def test_a_drain_that_never_departs_says_so():
    t, m, total = synthetic_drain()
    keep = m < 0.3 * total                   # only the deep part of the drain
    c = drain_curve(t[keep], m[keep], total, RHO_B, RS)
    dep = departure_height(c, 2 * RS, plateau_diameters=1.5)
    assert dep.note == "never departs" and math.isnan(dep.height)


def test_too_shallow_a_bed_has_no_plateau():
    t, m, total = synthetic_drain()
    c = drain_curve(t, m, total, RHO_B, RS)
    dep = departure_height(c, 2 * RS, plateau_diameters=10.0)
    assert math.isnan(dep.plateau) and dep.note.startswith("needs >= 2 windows")


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="bulk_density"):
        drain_curve([0.0, 1.0], [0.0, 1.0], 1.0, 0.0, RS)
