"""Which time steps the collision tests validate, per integrator and dashpot time A.

A time step is *stable* long before it is *accurate*: the implicit integrator is stable at
any step as far as the dashpots go, but it is first order in them, so a collision's
restitution drifts as the step grows, the most where ``c dt/m_eff`` is of order one
(A ~ 1e-3 s for the paper's grains). This module states, from the head-on collision tests
(``tests/test_validity.py``), the largest step of each integrator that reproduces the
independent solve_ivp reference (:mod:`sim.reference`) within the tolerances below, for each
dashpot time A the tests cover. :func:`step_warning` turns that into a sentence for
``hopper plan`` and the task files.

The tolerances (:data:`E_N_TOL_ABS`, :data:`E_N_TOL_REL`, :data:`CONTACT_TIME_TOL`): the
coefficient of restitution e_n within 0.005 absolute or 3 % of itself, whichever is larger
(a rebound speed within half a percent of the impact speed, or 3 % of the rebound), and the
contact time within 8 %, at impact speeds of 0.1 and 1 m/s (:data:`COLLISION_SPEEDS`), for
two of the paper's grains (R = 5 mm, 8000 kg m-3, E = 1e8 Pa).

The steps tried are :data:`CANDIDATE_STEPS`; :data:`VALIDATED_STEPS` holds, for each tested A,
the largest candidate that passes, and the tests check both that it passes and that the next
candidate does not (so the table is the tests' result, not a guess). Between two tested A the
smaller of their steps counts (the error peaks in between); beyond the tested A nothing is
validated. Where the largest candidate passes, the table holds it: the true limit may be
larger.

Collision accuracy is necessary, not sufficient: in a dense bed the contacts are stiffer than
in a two-grain collision, and the explicit schemes' stability limit set by the dashpot
(``c dt/m_eff`` of order one; docs/physics.md) is tighter than this table for them (Gear needs
1e-6 s and Verlet 5e-6 s on the paper's bed). A step beyond that limit does not pass
silently: the run stops with the engine's NaN or overlap diagnosis.
"""
from __future__ import annotations

import bisect

__all__ = ["CANDIDATE_STEPS", "COLLISION_SPEEDS", "CONTACT_TIME_TOL", "E_N_TOL_ABS",
           "E_N_TOL_REL", "TESTED_GRAINS", "VALIDATED_STEPS", "step_warning", "validated_step"]

#: impact speeds of the collision tests, m s-1
COLLISION_SPEEDS = (0.1, 1.0)
#: e_n within max(E_N_TOL_ABS, E_N_TOL_REL * e_n) of the reference
E_N_TOL_ABS = 0.005
E_N_TOL_REL = 0.03
#: contact time within this fraction of the reference's
CONTACT_TIME_TOL = 0.08

#: the grains of the collision tests: Young's modulus (Pa), radius (m), density (kg m-3)
TESTED_GRAINS = {"E": 1e8, "radius": 0.005, "density": 8000.0}

#: the steps the tests try, s, per integrator (ascending)
CANDIDATE_STEPS = {
    "gear4": (1e-6, 2e-6, 5e-6, 1e-5),
    "verlet": (5e-6, 1e-5, 2e-5, 4e-5, 8e-5),
    "implicit": (1e-5, 2.5e-5, 5e-5, 1e-4, 2e-4),
}

#: integrator -> ((A in s, largest validated step in s), ...), A ascending
VALIDATED_STEPS = {
    "gear4": ((0.0, 1e-5), (1e-4, 1e-5), (1e-3, 1e-5), (1e-2, 2e-6)),
    "verlet": ((0.0, 8e-5), (1e-4, 4e-5), (1e-3, 4e-5), (1e-2, 1e-5)),
    "implicit": ((0.0, 1e-4), (1e-4, 5e-5), (1e-3, 1e-5), (1e-2, 5e-5)),
}


def validated_step(integrator: str, A: float) -> float | None:
    """The largest step (s) the collision tests validate for ``integrator`` at dashpot time
    ``A`` (s): the table's step at a tested A, the smaller of the two neighbours' between
    tested values, ``None`` beyond the tested range (or for an unknown integrator)."""
    table = VALIDATED_STEPS.get(integrator)
    if table is None or A < 0:
        return None
    times = [a for a, _ in table]
    k = bisect.bisect_left(times, A)
    if k < len(times) and times[k] == A:
        return table[k][1]
    if k == 0 or k == len(times):
        return None
    return min(table[k - 1][1], table[k][1])


def step_warning(integrator: str, dt: float, A: float, **grains: float) -> str | None:
    """``None`` when the collision tests validate ``dt`` (s) for ``integrator`` at dashpot
    time ``A`` (s); otherwise a sentence saying why not and which step would be valid.

    ``grains`` may give ``E`` (Pa), ``radius`` (m) and ``density`` (kg m-3): grains other than
    the tested ones (:data:`TESTED_GRAINS`, within 1e-6 relative) are not covered, since the
    dashpot's ``c dt/m_eff`` and the contact time depend on them."""
    other = [f"{k} = {v:g}" for k, v in grains.items()
             if abs(v - TESTED_GRAINS[k]) > 1e-6 * abs(TESTED_GRAINS[k])]
    if other:
        tested = ", ".join(f"{k} = {v:g}" for k, v in TESTED_GRAINS.items())
        return (f"the collision tests use other grains ({tested}; here {', '.join(other)}): "
                f"dt = {dt:g} s is not validated for these")
    limit = validated_step(integrator, A)
    if limit is None:
        tested = VALIDATED_STEPS.get(integrator, ())
        span = (f"{tested[0][0]:g}-{tested[-1][0]:g} s" if tested else "none")
        return (f"no collision test covers {integrator} at A = {A:g} s (tested A: {span}); "
                f"dt = {dt:g} s is not validated")
    if dt <= limit * (1 + 1e-9):
        return None
    return (f"{integrator} at dt = {dt:g} s is outside what the collision tests validate for "
            f"A = {A:g} s (e_n within {E_N_TOL_REL:.0%} or {E_N_TOL_ABS:g}, contact time "
            f"within {CONTACT_TIME_TOL:.0%}, at {', '.join(f'{v:g}' for v in COLLISION_SPEEDS)}"
            f" m/s); a valid step: dt <= {limit:g} s")
