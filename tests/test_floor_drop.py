"""A flat silo's floor lowered at the end of the settling (``floor_drop``): the bed slides down
the cylinder and the wall friction is mobilised, as Janssen's theory assumes.

The run does it in the floor's frame: the cylinder slides up along itself. References:
Galilean invariance (a grain sliding down a cylinder at rest feels what a grain at rest
feels against the cylinder sliding up); the vertical force balance of a bed in slow motion
(floor load + the walls' upward friction = the weight, within the bed's residual
acceleration); the Coulomb limit of a sliding wall contact (|F_t| = mu_d f_n, so the walls'
friction over their normal force approaches mu_d once every wall contact slides down the
wall).
"""
import math

import numpy as np
import pytest

import sim
from sim.hopper import HopperConfig, HopperRun
from sim.walls import Cone, Cylinder, Plane

R = 0.005
MU = 0.5

pytestmark = pytest.mark.slow           # small silos settled with the real engine


def _silo(**kw) -> HopperConfig:
    model = sim.ContactModel(wall=sim.WallContact(mu_s=MU, mu_d=MU))
    base = dict(n_grains=400, radius=R, orifice_diameter=6 * R, alpha_deg=0.0, shape="silo",
                silo_diameter=14 * R, lattice_spacing=2.4 * R, model=model, dt=5e-6,
                integrator="verlet", settle_time=0.35, duration=0.005,
                reinsert_interval=0.005, sample_interval=0.005, average_start=0.0,
                n_blocks=2, seed=11)
    return HopperConfig(**{**base, **kw})


def _weight(res):
    return float(np.sum(4.0 / 3.0 * math.pi * res.grain_radius.astype(float) ** 3)
                 * res.config.density * res.config.gravity)


def _grain_on_cylinder(v_grain, v_wall):
    """A grain pressed into a vertical cylinder (overlap 1e-5 m), gravity off, moving at
    ``v_grain`` (m/s, along z) against the cylinder sliding at ``v_wall``."""
    cyl = Cylinder(radius=0.05, z_bottom=-1.0, z_top=1.0, velocity=v_wall)
    pos = [[0.05 - R + 1e-5, 0.0, 0.0]]
    s = sim.Simulation(pos, [R], walls=[cyl], velocity=[[0.0, 0.0, v_grain]], dt=1e-6,
                       gravity=(0.0, 0.0, 0.0), integrator="verlet")
    return s, cyl


def test_a_sliding_cylinder_is_a_grain_sliding_the_other_way():
    """Galilean invariance: a grain moving down at V along a cylinder at rest, and a grain at
    rest against the cylinder sliding up at V, feel the same force, spin alike, and their
    heights differ by V t, through the static and the sliding regime."""
    V = 0.05
    a, wa = _grain_on_cylinder(-V, 0.0)
    b, wb = _grain_on_cylinder(0.0, V)
    touching, ft_max = 0, 0.0
    for _ in range(40):
        fa, fb = a.wall_forces(wa), b.wall_forces(wb)
        touching += int(fa[0][0])
        ft_max = max(ft_max, abs(float(fa[3][0, 2])))
        np.testing.assert_allclose(fb[1], fa[1], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(b.angular_velocity, a.angular_velocity, rtol=1e-9,
                                   atol=1e-12)
        np.testing.assert_allclose(b.position - [0.0, 0.0, V * b.time], a.position,
                                   rtol=0, atol=1e-12)
        a.run(25)
        b.run(25)
    assert touching > 10 and ft_max > 0    # in contact, with friction, for a while


def test_only_a_cylinder_can_slide_along_itself():
    cyl = Cylinder(radius=0.05, velocity=0.1)
    s = sim.Simulation([[0.0, 0.0, 0.01]], [R], walls=[Plane(), Cone(), cyl], dt=1e-6,
                       integrator="verlet")
    assert s.state.walls.wpar[2, 7] == 0.1              # taken at construction
    for wall in s.walls[:2]:
        with pytest.raises(ValueError, match="not a vertical cylinder"):
            s.set_wall_velocity(wall, 0.1)
    s.set_wall_velocity(cyl, 0.0)
    assert s.state.walls.wpar[2, 7] == 0.0
    with pytest.raises(ValueError, match="Cylinder.velocity"):
        Cylinder(velocity=float("nan"))


def test_a_lowered_floor_mobilises_the_wall_friction():
    """Lowered by 1 R over 0.1 s, the floor takes the bed down the cylinder: the walls'
    upward friction reaches a large part of the Coulomb limit mu_d (more than half: the
    grains that roll along the wall hold less; a few per cent of it in the bed settled on a
    floor at rest), and the floor and the walls carry the weight between them (the bed is at
    rest in the floor's frame)."""
    rest = HopperRun(_silo()).run()
    moved = HopperRun(_silo(floor_drop=1.0 * R, floor_drop_time=0.1)).run()
    ratio = {}
    for name, res in (("rest", rest), ("moved", moved)):
        fn = float(np.sum(res.settled_wall_fn))
        ratio[name] = float(np.sum(res.settled_wall_ft_z)) / fn
        # the vertical force balance, the walls' friction positive up
        carried = res.settled_bottom_load + float(np.sum(res.settled_wall_ft_z))
        assert carried == pytest.approx(_weight(res), rel=0.03), name
    assert ratio["moved"] > 0.5 * MU, ratio
    assert ratio["rest"] < 0.1 * ratio["moved"], ratio
    assert moved.settled_bottom_load < rest.settled_bottom_load


def test_a_floor_drop_is_checked():
    with pytest.raises(ValueError, match="floor_drop"):
        HopperConfig(floor_drop=0.005)                        # a cone has no floor
    with pytest.raises(ValueError, match="floor_drop"):
        _silo(alpha_deg=30.0, silo_diameter=14 * R, floor_drop=0.005)
    with pytest.raises(ValueError, match="floor_drop_time"):
        _silo(floor_drop=0.005, floor_drop_time=1.0)          # longer than the settling


@pytest.mark.parametrize("text, field", [
    ("[protocol]\nfloor_drop = 1.0\n", "protocol.floor_drop"),          # a cone
    ('[hopper]\nshape = "silo"\nsilo_diameter = 30\nalpha = 30\n'
     "[protocol]\nfloor_drop = 1.0\n", "protocol.floor_drop"),           # a conical bottom
    ('[hopper]\nshape = "silo"\nsilo_diameter = 30\nalpha = 0\n'
     "[protocol]\nfloor_drop = 1.0\nfloor_drop_time = 0.9\nsettle_time = 0.5\n",
     "protocol.floor_drop_time"),
    ('[hopper]\nshape = "silo"\nsilo_diameter = 30\nalpha = 0\n'
     "[protocol]\nfloor_drop = -1.0\n", "protocol.floor_drop"),
])
def test_a_study_with_a_floor_drop_it_cannot_have_is_an_error_naming_the_field(
        tmp_path, text, field):
    from workflow.study.study import StudyError, load_study
    p = tmp_path / "s.toml"
    p.write_text('name = "s"\nseed = 1\n' + text)
    with pytest.raises(StudyError, match=field.replace(".", r"\.")):
        load_study(p)


def test_a_flat_silo_with_a_floor_drop_loads_and_keeps_its_value(tmp_path):
    from workflow.run.task import config_from_params
    from workflow.study.study import load_study
    p = tmp_path / "s.toml"
    p.write_text('name = "s"\nseed = 1\n[hopper]\nshape = "silo"\nsilo_diameter = 30\n'
                 "alpha = 0\n[protocol]\nfloor_drop = 4.0\nfloor_drop_time = 0.4\n")
    (task,) = load_study(p).tasks()
    cfg = config_from_params(task.params)
    assert cfg.floor_drop == pytest.approx(4.0 * 0.005) and cfg.floor_drop_time == 0.4
