"""Time integrators: the 5-value Gear predictor–corrector (the paper's default) and velocity
Verlet (an option with a wider stability region for the dashpot).

Gear state, scaled (Allen & Tildesley): ``q[k] = dt^k/k! d^k x/dt^k`` for k = 0..4, shape
(5, N, 3). Rotation uses the same scheme on a rotation vector whose derivative is the angular
velocity, so ``rq[1] = dt * omega`` (the rotation vector itself, ``rq[0]``, has no physical use
for spheres and is only integrated for uniformity).

Predictor (Taylor / Pascal triangle)::

    q0 += q1 + q2 + q3 + q4;  q1 += 2 q2 + 3 q3 + 4 q4;  q2 += 3 q3 + 6 q4;  q3 += 4 q4

Corrector with ``Delta = dt^2/2 * a(x_pred, v_pred) - q2_pred``: ``q[k] += c[k] * Delta`` with
``c = (c0, 3/4, 1, 1/2, 1/12)``; ``c0 = 19/90`` by default (recommended for velocity-dependent
forces), ``19/120`` in Allen & Tildesley's table for position-only forces.

Verlet state: ``q[0] = x``, ``q[1] = v``, ``q[2] = a`` (shape (3, N, 3)); kick–drift–kick with the
contact forces evaluated from x(t+dt) and the half-step velocity (as LAMMPS fix nve/sphere).
"""
from __future__ import annotations

import math

from numba import njit, prange

from .blocks import block_rows


@njit(cache=True, inline="always")
def track_row(i, d2, v2, d2max, v2max, bad):
    """The integrators' bookkeeping of one row after its update: the running largest squared
    displacement since the list was built ``d2max`` (m²) and squared speed ``v2max``
    (m² s⁻², or the scaled state's units), and the first row ``bad`` whose values are not
    finite (-1 while none). Returns the updated ``(d2max, v2max, bad)``."""
    if not (math.isfinite(d2) and math.isfinite(v2)) and bad < 0:
        bad = i
    if d2 > d2max:
        d2max = d2
    if v2 > v2max:
        v2max = v2
    return d2max, v2max, bad


@njit(cache=True)
def gear_predict(q):
    """Gear predictor on a (5, N, 3) scaled state, in place."""
    for i in range(q.shape[1]):
        _predict_row(q, i)


@njit(cache=True, parallel=True)
def gear_predict_parallel(q):
    """:func:`gear_predict` on parallel threads."""
    for i in prange(q.shape[1]):
        _predict_row(q, i)


@njit(cache=True, inline="always")
def _predict_row(q, i):
    for c in range(3):
        q1 = q[1, i, c]
        q2 = q[2, i, c]
        q3 = q[3, i, c]
        q4 = q[4, i, c]
        q[0, i, c] += q1 + q2 + q3 + q4
        q[1, i, c] = q1 + 2.0 * q2 + 3.0 * q3 + 4.0 * q4
        q[2, i, c] = q2 + 3.0 * q3 + 6.0 * q4
        q[3, i, c] = q3 + 4.0 * q4


@njit(cache=True, inline="always")
def _gear_correct_rows(lo, hi, tq, rq, f, tau, gp, grav, dt, gc, xref, then_predict):
    """Corrector of rows lo:hi, followed (``then_predict``) by the next step's predictor in
    the same pass over memory. Returns (max |x - x_ref|^2 of the stored positions, max |q1|^2,
    first non-finite row or -1)."""
    h = 0.5 * dt * dt
    c0 = gc[0]
    c1 = gc[1]
    c3 = gc[3]
    c4 = gc[4]
    d2max = 0.0
    v2max = 0.0
    bad = -1
    for i in range(lo, hi):
        im = gp[i, 1]
        ii = gp[i, 2]
        d2 = 0.0
        v2 = 0.0
        for c in range(3):
            delta = h * (f[i, c] * im + grav[c]) - tq[2, i, c]
            q0 = tq[0, i, c] + c0 * delta
            q1 = tq[1, i, c] + c1 * delta
            q2 = tq[2, i, c] + delta
            q3 = tq[3, i, c] + c3 * delta
            q4 = tq[4, i, c] + c4 * delta
            dr = h * tau[i, c] * ii - rq[2, i, c]
            w0 = rq[0, i, c] + c0 * dr
            w1 = rq[1, i, c] + c1 * dr
            w2 = rq[2, i, c] + dr
            w3 = rq[3, i, c] + c3 * dr
            w4 = rq[4, i, c] + c4 * dr
            if then_predict:           # the same expressions as gear_predict
                q0 += q1 + q2 + q3 + q4
                q1 = q1 + 2.0 * q2 + 3.0 * q3 + 4.0 * q4
                q2 = q2 + 3.0 * q3 + 6.0 * q4
                q3 = q3 + 4.0 * q4
                w0 += w1 + w2 + w3 + w4
                w1 = w1 + 2.0 * w2 + 3.0 * w3 + 4.0 * w4
                w2 = w2 + 3.0 * w3 + 6.0 * w4
                w3 = w3 + 4.0 * w4
            tq[0, i, c] = q0
            tq[1, i, c] = q1
            tq[2, i, c] = q2
            tq[3, i, c] = q3
            tq[4, i, c] = q4
            rq[0, i, c] = w0
            rq[1, i, c] = w1
            rq[2, i, c] = w2
            rq[3, i, c] = w3
            rq[4, i, c] = w4
            e = q0 - xref[i, c]
            d2 += e * e
            v2 += q1 * q1
        d2max, v2max, bad = track_row(i, d2, v2, d2max, v2max, bad)
    return d2max, v2max, bad


@njit(cache=True)
def gear_correct(tq, rq, f, tau, gp, grav, dt, gc, xref, track, then_predict=False):
    """Gear corrector for translation (a = f/m + g) and rotation (dw/dt = tau/I), in place;
    with ``then_predict`` also the next step's predictor, in the same pass.

    ``track`` (4,) receives [max squared displacement since ``xref`` (m2), max squared speed
    (m2 s-2), index of a non-finite grain or -1, 0]. Returns the non-finite index or -1.
    """
    d2max, v2max, bad = _gear_correct_rows(0, gp.shape[0], tq, rq, f, tau, gp, grav, dt, gc,
                                           xref, then_predict)
    track[0] = d2max
    track[1] = v2max / (dt * dt)
    track[2] = bad
    return bad


@njit(cache=True, parallel=True)
def gear_correct_parallel(tq, rq, f, tau, gp, grav, dt, gc, xref, track, cw_f, then_predict):
    """:func:`gear_correct` in T = ``cw_f.shape[0]`` equal blocks of rows on parallel threads
    (every row costs the same here, unlike in the force pass)."""
    nchunk = cw_f.shape[0]
    n = gp.shape[0]
    for c in prange(nchunk):
        lo, hi = block_rows(c, nchunk, n)
        d2, v2, b = _gear_correct_rows(lo, hi, tq, rq, f, tau, gp, grav, dt, gc, xref,
                                       then_predict)
        cw_f[c, 2] = d2
        cw_f[c, 3] = v2
        cw_f[c, 4] = b
    return _reduce_track(cw_f, track, 1.0 / (dt * dt))


@njit(cache=True)
def _reduce_track(cw_f, track, vscale2):
    d2max = 0.0
    v2max = 0.0
    bad = -1
    for c in range(cw_f.shape[0]):
        d2max = max(d2max, cw_f[c, 2])
        v2max = max(v2max, cw_f[c, 3])
        if bad < 0 and cw_f[c, 4] >= 0:
            bad = int(cw_f[c, 4])
    track[0] = d2max
    track[1] = v2max * vscale2
    track[2] = bad
    return bad


@njit(cache=True, inline="always")
def _verlet_first_row(tq, rq, dt, kick, i):
    for c in range(3):
        v = tq[1, i, c] + kick * tq[2, i, c]
        tq[1, i, c] = v
        tq[0, i, c] += dt * v
        rq[1, i, c] += kick * rq[2, i, c]
        rq[0, i, c] += dt * rq[1, i, c]


@njit(cache=True)
def verlet_first_half(tq, rq, dt, kick):
    """Kick and drift: v += a kick, w += dw/dt kick, x += v dt (in place). Velocity Verlet
    kicks by half a step (``kick = dt/2``); the "implicit" integrator only drifts
    (``kick = 0``, :mod:`sim.kernels.dissipation`)."""
    for i in range(tq.shape[1]):
        _verlet_first_row(tq, rq, dt, kick, i)


@njit(cache=True, parallel=True)
def verlet_first_half_parallel(tq, rq, dt, kick):
    """:func:`verlet_first_half` on parallel threads."""
    for i in prange(tq.shape[1]):
        _verlet_first_row(tq, rq, dt, kick, i)


@njit(cache=True, inline="always")
def _verlet_second_rows(lo, hi, tq, rq, f, tau, gp, grav, kick, xref, dt, next_kick):
    """Second half of rows lo:hi; with ``next_kick`` > 0 the next step's first half (kick by
    ``next_kick``, drift by ``dt``) follows in the same pass over memory. Returns (max
    |x - x_ref|^2 of the stored positions, max |v|^2 of the stored velocities, first
    non-finite row or -1)."""
    d2max = 0.0
    v2max = 0.0
    bad = -1
    then_drift = next_kick > 0.0
    for i in range(lo, hi):
        im = gp[i, 1]
        ii = gp[i, 2]
        d2 = 0.0
        v2 = 0.0
        for c in range(3):
            a = f[i, c] * im + grav[c]
            tq[2, i, c] = a
            v = tq[1, i, c] + kick * a
            al = tau[i, c] * ii
            rq[2, i, c] = al
            w = rq[1, i, c] + kick * al
            x = tq[0, i, c]
            if then_drift:              # the same expressions as _verlet_first_row
                v = v + next_kick * a
                x += dt * v
                w = w + next_kick * al
                rq[0, i, c] += dt * w
                tq[0, i, c] = x
            tq[1, i, c] = v
            rq[1, i, c] = w
            e = x - xref[i, c]
            d2 += e * e
            v2 += v * v
        d2max, v2max, bad = track_row(i, d2, v2, d2max, v2max, bad)
    return d2max, v2max, bad


@njit(cache=True)
def verlet_second_half(tq, rq, f, tau, gp, grav, kick, xref, track, dt=0.0, next_kick=0.0):
    """New accelerations from the forces and the kick v += a kick, w += dw/dt kick (in place):
    velocity Verlet's second half kick (``kick = dt/2``), or the "implicit" integrator's whole
    kick to the free velocities (``kick = dt``). With ``next_kick`` > 0 (Verlet: dt/2) the
    next step's first half follows in the same pass (:func:`verlet_first_half` with ``dt`` and
    ``next_kick``). ``track`` as in :func:`gear_correct`. Returns the index of a non-finite
    grain or -1."""
    d2max, v2max, bad = _verlet_second_rows(0, gp.shape[0], tq, rq, f, tau, gp, grav, kick,
                                            xref, dt, next_kick)
    track[0] = d2max
    track[1] = v2max
    track[2] = bad
    return bad


@njit(cache=True, parallel=True)
def verlet_second_half_parallel(tq, rq, f, tau, gp, grav, kick, xref, track, cw_f, dt=0.0,
                                next_kick=0.0):
    """:func:`verlet_second_half` in T = ``cw_f.shape[0]`` equal blocks of rows on parallel
    threads (as :func:`gear_correct_parallel`)."""
    nchunk = cw_f.shape[0]
    n = gp.shape[0]
    for c in prange(nchunk):
        lo, hi = block_rows(c, nchunk, n)
        d2, v2, b = _verlet_second_rows(lo, hi, tq, rq, f, tau, gp, grav, kick, xref, dt,
                                        next_kick)
        cw_f[c, 2] = d2
        cw_f[c, 3] = v2
        cw_f[c, 4] = b
    return _reduce_track(cw_f, track, 1.0)
