"""The readings of the paper's tangential law (``[contact] spring``, ``[contact] regime``,
``[wall] spring``, ``[wall] spring_length``) against plain NumPy references.

A sphere pressed on a plane (grain–wall) or on a fixed sphere (grain–grain) is driven with a
prescribed tangential velocity whose direction turns (a circle, then a reversal); both bodies
are so heavy (density 1e15 kg m-3) that the contact forces change their velocities by less
than 1e-11 relative over a run, so the drive is the prescribed one to that accuracy. The
reference integrates each rule's equation step by step from the engine's own geometry (its
normal and v_t after each step); the engine's spring and force must agree with it to 1e-9 of
their scale, in the static regime (mu_s = mu_d = 100) and in the sliding one (mu_s = 1e-4,
mu_d = 5e-5: the spring reaches the Coulomb limit after about 3.5 um of slip).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import sim
from sim.state import list_rows
from sim.kernels.contact import (SLIDING, STICKING, tangential_force, tangential_force_rule,
                                 wall_spring_path)

R = 0.005                   # m
DENSITY = 1e15              # kg m-3: the drive is not changed by the contact forces
OVERLAP = 1e-4              # m (f_n = 3.5 N on the plane)
V = 1e-3                    # m s-1, the drive's speed
DT = 1e-5                   # s
SEGMENT = 200               # steps of one direction of the drive
KT, GT = 100.0, 0.1
STATIC = dict(mu_s=100.0, mu_d=100.0)
SLIDE = dict(mu_s=1e-4, mu_d=5e-5)
RULES = ("plane", "slip_line", "slip_aligned")


def _drive_directions():
    """Unit directions in the x-y plane: 16 steps around a circle, then a reversal."""
    angles = list(np.linspace(0.0, 2 * math.pi, 16, endpoint=False))
    return [np.array([math.cos(a), math.sin(a), 0.0]) for a in angles] + \
        [np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])]


# ------------------------------------------------------------------ the NumPy reference
def reference_step(n, vt, z, state, fn, kt, mu_s, mu_d, rule, regime, dt=DT, gt=GT):
    """One step of the rule's equation written out (docs/physics.md): the spring turned into
    the tangent plane with its length kept, integrated by the rule, the trial force, the
    regime's Coulomb test and Luding's rescale."""
    p = z - np.dot(z, n) * n
    if np.dot(p, p) > 0.0:
        p = p * math.sqrt(np.dot(z, z) / np.dot(p, p))
    speed = np.linalg.norm(vt)
    if rule == "plane" or speed == 0.0:
        p = p + vt * dt
    else:
        t = vt / speed
        if rule == "slip_line":
            p = np.dot(p, t) * t + vt * dt
        else:
            p = np.linalg.norm(p + vt * dt) * t
    f0 = -kt * p - gt * vt
    mu = mu_d if (state == SLIDING and regime == "hysteretic") else mu_s
    if np.linalg.norm(f0) > mu * fn:
        ft = mu_d * fn * f0 / np.linalg.norm(f0)
        return ft, -(ft + gt * vt) / kt, SLIDING
    return f0, p, STICKING


def _normal_force(E_eff, r_eff, xi):
    """The elastic Hertz force (A = 0 in these tests), N."""
    return E_eff * math.sqrt(r_eff) * xi ** 1.5


# ------------------------------------------------------------------ engine fixtures
def _wall_setup(model, integrator, threads=1):
    s = sim.Simulation([[0.0, 0.0, R - OVERLAP]], [R], model, density=DENSITY,
                       velocity=[[V, 0.0, 0.0]], walls=[sim.Plane()], gravity=(0, 0, 0),
                       dt=DT, integrator=integrator, rotation=False, threads=threads)
    return s


def _pair_setup(model, integrator, threads=1):
    d = 2 * R - OVERLAP
    return sim.Simulation([[0.0, 0.0, 0.0], [0.0, 0.0, d]], [R, R], model, density=DENSITY,
                          velocity=[[0.0, 0.0, 0.0], [V, 0.0, 0.0]], gravity=(0, 0, 0),
                          dt=DT, integrator=integrator, rotation=False, threads=threads)


def _set_velocity(s, k, v):
    """Prescribe grain k's velocity (m s-1) in the engine's stored state."""
    g = s.state.grains
    slot = int(np.flatnonzero(g.ids == k)[0])
    g.tq[1, slot] = v * s._vunit


def _spring(s, pair):
    """The engine's stored spring of the one contact as grain 1 (the driven one) sees it, m
    (3,): a pair's spring lives in the row of its lower slot, and is the other grain's
    spring with the sign turned."""
    if pair:
        c = s.state.contacts
        used = int(c.nbs[-1])
        live = np.flatnonzero(c.hst[:used] != 0)
        assert live.size == 1
        owner = s.state.grains.ids[list_rows(c)[live[0]]]
        sign = 1.0 if owner == 1 else -1.0
        return sign * c.hist[live[0]], int(c.hst[live[0]])
    return s.state.walls.whist[0, 0, :3].copy(), int(s.state.walls.wst[0, 0])


def _drive(model, integrator, pair, rule_of_contact, regime, threads=1):
    """Drive the contact, stepping the engine and the reference side by side; returns the
    largest spring and force errors relative to their scales, and the regimes seen."""
    s = (_pair_setup if pair else _wall_setup)(model, integrator, threads)
    k = 1 if pair else 0
    E_eff = model.E_eff if pair else model.E_eff_wall
    r_eff = R / 2 if pair else R
    mu_s, mu_d = (model.mu_s, model.mu_d) if pair else (model.wall_value("mu_s"),
                                                        model.wall_value("mu_d"))
    z = np.zeros(3)
    state = 0
    err_z = err_f = 0.0
    scale_z = scale_f = 0.0
    seen = set()
    for direction in _drive_directions():
        _set_velocity(s, k, V * direction)
        for _ in range(SEGMENT):
            s.run(1)
            x = s.position
            v = s.velocity
            if pair:
                dx = x[1] - x[0]
                dist = np.linalg.norm(dx)
                n = dx / dist
                xi = 2 * R - dist
                vr = v[1] - v[0]
            else:
                n = np.array([0.0, 0.0, 1.0])
                xi = R - x[0, 2]
                vr = v[0]
            vt = vr - np.dot(vr, n) * n
            fn = _normal_force(E_eff, r_eff, xi)
            ft, z, state = reference_step(n, vt, z, state, fn, KT, mu_s, mu_d,
                                          rule_of_contact, regime)
            seen.add(state)
            z_eng, st_eng = _spring(s, pair)
            f_eng = s.force[k] - np.dot(s.force[k], n) * n
            assert st_eng == state
            err_z = max(err_z, float(np.max(np.abs(z_eng - z))))
            err_f = max(err_f, float(np.max(np.abs(f_eng - ft))))
            scale_z = max(scale_z, float(np.linalg.norm(z)))
            scale_f = max(scale_f, float(np.linalg.norm(ft)))
    return err_z / scale_z, err_f / scale_f, seen


def _model(rule, regime, friction, pair, wall_only=False):
    if pair:
        return sim.ContactModel(A=0.0, kt=KT, gamma_t=GT, spring=rule, regime=regime,
                                **friction)
    wall = dict(spring=rule) if wall_only else {}
    return sim.ContactModel(A=0.0, kt=KT, gamma_t=GT, spring="plane" if wall_only else rule,
                            regime=regime, wall=sim.WallContact(**wall), **friction)


# ------------------------------------------------------------------ tests
@pytest.mark.slow
@pytest.mark.parametrize("pair", [False, True], ids=["wall", "pair"])
@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("friction", [STATIC, SLIDE], ids=["static", "sliding"])
def test_each_rule_follows_its_equation_on_a_turning_drive(rule, friction, pair):
    """Spring and force of the engine against the reference, for every rule, in the static
    and the sliding regime, grain–wall and grain–grain (verlet)."""
    ez, ef, seen = _drive(_model(rule, "hysteretic", friction, pair), "verlet", pair, rule,
                          "hysteretic")
    assert ez < 1e-9 and ef < 1e-9
    assert seen == ({STICKING} if friction is STATIC else {STICKING, SLIDING})


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["gear4", "implicit"])
@pytest.mark.parametrize("threads", [1, 2])
def test_rules_work_with_every_integrator_and_two_threads(integrator, threads):
    """slip_line at the wall and slip_aligned between grains, sliding, under Gear and the
    implicit scheme, serial and on 2 engine threads: the same agreement."""
    ez, ef, _ = _drive(_model("slip_line", "hysteretic", SLIDE, False), integrator, False,
                       "slip_line", "hysteretic", threads)
    assert ez < 1e-9 and ef < 1e-9
    ez, ef, _ = _drive(_model("slip_aligned", "hysteretic", SLIDE, True), integrator, True,
                       "slip_aligned", "hysteretic", threads)
    assert ez < 1e-9 and ef < 1e-9


@pytest.mark.slow
def test_eq6_retests_a_sliding_contact_against_mu_s():
    """eq6 against its reference; and it is another law than the hysteretic one on the same
    drive: the contact sticks again each step its trial force falls below mu_s f_n."""
    ez, ef, seen = _drive(_model("plane", "eq6", SLIDE, False), "verlet", False, "plane", "eq6")
    assert ez < 1e-9 and ef < 1e-9 and seen == {STICKING, SLIDING}


@pytest.mark.slow
def test_wall_rule_alone_leaves_the_grain_pairs_on_the_plane_rule():
    """[wall] spring = slip_line with [contact] spring = plane: the wall contact follows
    slip_line; ContactModel.wall_spring says so."""
    model = _model("slip_line", "hysteretic", SLIDE, False, wall_only=True)
    assert model.spring == "plane" and model.wall_spring == "slip_line"
    ez, ef, _ = _drive(model, "verlet", False, "slip_line", "hysteretic")
    assert ez < 1e-9 and ef < 1e-9


def test_the_rules_differ_where_the_slip_turns():
    """On a reversal the three rules give three springs (the test can tell them apart), and
    the options' kernel under the plane rule is the default kernel (to round-off)."""
    n = np.array([0.0, 0.0, 1.0])
    z = np.array([2e-6, 1e-6, 0.0])
    vt = np.array([-1e-3, 0.0, 0.0])
    springs = {}
    for code, rule in enumerate(RULES):
        out = tangential_force_rule(*n, *vt, *z, STICKING, 1.0, DT, KT, GT, 0.8, 0.6, code, 0)
        springs[rule] = np.array(out[3:6])
        _, ref, _ = reference_step(n, vt, z, STICKING, 1.0, KT, 0.8, 0.6, rule, "hysteretic")
        np.testing.assert_allclose(springs[rule], ref, rtol=0, atol=1e-20)
    np.testing.assert_allclose(
        tangential_force_rule(*n, *vt, *z, STICKING, 1.0, DT, KT, GT, 0.8, 0.6, 0, 0),
        tangential_force(*n, *vt, *z, STICKING, 1.0, DT, KT, GT, 0.8, 0.6), rtol=1e-15)
    np.testing.assert_allclose(springs["slip_line"], [2e-6 - 1e-8, 0.0, 0.0], atol=1e-20)
    np.testing.assert_allclose(springs["slip_aligned"],
                               [-math.hypot(2e-6 - 1e-8, 1e-6), 0.0, 0.0], atol=1e-20)
    assert np.linalg.norm(springs["plane"] - springs["slip_line"]) > 5e-7


def test_wall_spring_path_resets_once_per_slip_length():
    """The path grows by |v_t| dt and wraps at l; inf never resets."""
    ell = 1e-4
    path, resets = 0.0, 0
    for _ in range(350):                       # 350 steps of 1e-6 m: 3.5 l
        path, forget = wall_spring_path(path, 6e-4, 0.0, 8e-4, 1e-3, ell)
        resets += forget
    assert resets == 3
    assert path == pytest.approx(0.5 * ell, rel=1e-9)
    assert wall_spring_path(1.0, 1.0, 0.0, 0.0, 1.0, math.inf) == (2.0, False)


@pytest.mark.slow
@pytest.mark.parametrize("friction", [STATIC, SLIDE], ids=["static", "sliding"])
def test_sphere_dragged_three_and_a_half_lengths_resets_its_spring_three_times(friction):
    """A sphere dragged 3.5 l along a plane at constant velocity (l = 1.23456e-5 m, 1234.56
    steps of the drive: no reset falls near a step's end): its wall spring drops to zero
    exactly three times, and its force is the saw-tooth of the rule (the reference: the plane
    rule with the spring zeroed each time the path passes l), sticking throughout or sliding
    before each reset."""
    ell = 1.23456e-5
    steps = int(round(3.5 * ell / (V * DT)))
    model = sim.ContactModel(A=0.0, kt=KT, gamma_t=GT, wall=sim.WallContact(spring_length=ell),
                             **friction)
    s = _wall_setup(model, "verlet")
    assert s.state.walls.whist.shape == (1, 1, 4)
    n = np.array([0.0, 0.0, 1.0])
    z = np.zeros(3)
    state, path, resets, drops, last, worst = 0, 0.0, 0, 0, 0.0, 0.0
    seen = set()
    for _ in range(steps):
        s.run(1)
        v = s.velocity[0]
        vt = v - np.dot(v, n) * n
        path += np.linalg.norm(vt) * DT
        if path >= ell:
            path -= ell
            z = np.zeros(3)
            resets += 1
        fn = _normal_force(model.E_eff_wall, R, R - s.position[0, 2])
        ft, z, state = reference_step(n, vt, z, state, fn, KT, model.wall_value("mu_s"),
                                      model.wall_value("mu_d"), "plane", "hysteretic")
        seen.add(state)
        z_eng = s.state.walls.whist[0, 0, :3]
        worst = max(worst, float(np.max(np.abs(z_eng - z))),
                    float(np.max(np.abs(s.force[0, :2] - ft[:2]))) / KT)
        size = float(np.linalg.norm(z_eng))
        drops += size < 0.1 * last
        last = size
        assert s.state.walls.whist[0, 0, 3] == pytest.approx(path, rel=1e-9, abs=1e-18)
    assert resets == 3 and drops == 3
    assert worst < 1e-9 * ell
    assert seen == ({STICKING} if friction is STATIC else {STICKING, SLIDING})


def test_bad_rule_names_and_lengths_are_refused():
    with pytest.raises(ValueError, match="ContactModel.spring"):
        sim.ContactModel(spring="parallel")
    with pytest.raises(ValueError, match="ContactModel.regime"):
        sim.ContactModel(regime="luding")
    with pytest.raises(ValueError, match="WallContact.spring "):
        sim.WallContact(spring="slip")
    for bad in (0.0, -1e-3, math.nan, True):
        with pytest.raises(ValueError, match="WallContact.spring_length"):
            sim.WallContact(spring_length=bad)


def test_the_defaults_pack_the_stated_law():
    """The kernels' parameters of the default model: plane rules, the hysteretic regime and no
    slip length; an option changes only its own entry."""
    from sim.kernels import contact as C
    mp = sim.ContactModel().as_array(1e-5)
    assert mp.shape == (C.MP_SIZE,)
    assert (mp[C.MP_RULE], mp[C.MP_W_RULE], mp[C.MP_REGIME]) == (0, 0, 0)
    assert math.isinf(mp[C.MP_W_SLIP])
    other = sim.ContactModel(spring="slip_line", wall=sim.WallContact(spring="slip_aligned",
                                                                       spring_length=1e-3),
                             regime="eq6").as_array(1e-5)
    assert (other[C.MP_RULE], other[C.MP_W_RULE], other[C.MP_REGIME]) == (1, 2, 1)
    assert other[C.MP_W_SLIP] == 1e-3
    assert np.array_equal(np.delete(mp, [C.MP_RULE, C.MP_W_RULE, C.MP_REGIME, C.MP_W_SLIP]),
                          np.delete(other, [C.MP_RULE, C.MP_W_RULE, C.MP_REGIME, C.MP_W_SLIP]))
