"""The step-validity table (sim.validity) is what the head-on collision tests find.

For every integrator and tested dashpot time A, the table's step must reproduce the solve_ivp
reference (e_n and contact time, at 0.1 and 1 m/s) within the stated tolerances, and the next
larger candidate step must not: so the table is neither optimistic nor needlessly strict.
"""
import math

import pytest

import sim
from sim.errors import SimulationError
from sim.validity import (CANDIDATE_STEPS, COLLISION_SPEEDS, CONTACT_TIME_TOL, E_N_TOL_ABS,
                          E_N_TOL_REL, VALIDATED_STEPS, step_warning, validated_step)
from helpers.twobody import MASS, R, collide, pair, pair_relative, reference_restitution

K_PAIR = 1e8 / 2 * math.sqrt(R / 2)      # E_eff sqrt(R_eff) of two equal grains, N m-3/2


def _collision_passes(integrator, A, dt):
    """Whether a head-on collision at every test speed is within the tolerances."""
    for v0 in COLLISION_SPEEDS:
        s = pair(v0, sim.ContactModel(A=A), integrator=integrator, dt=dt)
        try:
            steps, vrel = collide(s, pair_relative, max_steps=200_000)
        except (SimulationError, AssertionError):
            return False
        e_ref, t_ref = reference_restitution(MASS / 2, K_PAIR, A, v0)
        e_sim = vrel / v0
        if abs(e_sim - e_ref) > max(E_N_TOL_ABS, E_N_TOL_REL * e_ref):
            return False
        if abs(steps * dt / t_ref - 1.0) > CONTACT_TIME_TOL:
            return False
    return True


CASES = [(integrator, A, dt) for integrator, table in VALIDATED_STEPS.items()
         for A, dt in table]


@pytest.mark.parametrize("integrator,A,dt", CASES)
def test_validated_step_passes_and_the_next_does_not(integrator, A, dt):
    assert _collision_passes(integrator, A, dt)
    steps = CANDIDATE_STEPS[integrator]
    k = steps.index(dt)
    if k + 1 < len(steps):
        assert not _collision_passes(integrator, A, steps[k + 1])


def test_between_tested_dashpot_times_the_smaller_step_counts():
    assert validated_step("implicit", 1e-2) == 5e-5
    assert validated_step("implicit", 3e-3) == min(5e-5, 1e-5)
    assert validated_step("implicit", 0.1) is None          # beyond the tested range
    assert validated_step("leapfrog", 1e-2) is None


def test_warning_for_A_1e3_at_the_old_preset_step_and_not_for_the_preset():
    text = step_warning("implicit", 2.5e-5, 1e-3)
    assert text is not None and "dt <= 1e-05 s" in text
    assert step_warning("implicit", 2.5e-5, 1e-2) is None
    assert step_warning("gear4", 1e-6, 1e-2) is None
    assert "no collision test covers" in step_warning("implicit", 2.5e-5, 0.05)
    assert step_warning("implicit", 2.5e-5, 1e-2, E=1e8, radius=0.005, density=8000.0) is None
    assert "other grains" in step_warning("implicit", 2.5e-5, 1e-2, E=1e9)


def _study(tmp_path, text):
    from workflow import load_study
    path = tmp_path / "s.toml"
    path.write_text(text)
    return load_study(path)


def test_plan_warns_for_A_1e3_at_2_5e5_and_not_for_the_preset(tmp_path):
    from workflow import format_plan, load_study
    from workflow.run.task import config_from_params, step_warnings
    preset = load_study("studies/paper-fast.toml")
    assert all(step_warnings(config_from_params(t.params)) == [] for t in preset.tasks())
    assert "warning:" not in format_plan(preset, tmp_path)
    bad = _study(tmp_path, 'name = "bad"\n[grid]\nD = [8]\n[grains]\ncount = 500\n'
                           '[contact]\nA = 1e-3\n[protocol]\nintegrator = "implicit"\n'
                           'dt = 2.5e-5\n')
    (warning,) = step_warnings(config_from_params(bad.tasks()[0].params))   # one sentence
    assert "A = 0.001 s" in warning and "dt <= 1e-05 s" in warning
    assert f"warning: {warning}" in format_plan(bad, tmp_path)
