"""Janssen's apparent mass: the settled silo's load on its floor (``settled_bottom_load``,
recorded at the opening) over g.

The reference is the vertical force balance of a bed at rest: with frictionless walls, whose
forces are horizontal, the floor carries the whole weight, so the apparent mass is the filled
mass (within the bed's residual motion); with friction the walls can carry part of it, never
more than all.
"""
import math

import numpy as np
import pytest
import xarray as xr

import sim
from sim.hopper import HopperConfig, HopperRun
from workflow.analysis.silo import apparent_mass

R = 0.005

pytestmark = pytest.mark.slow           # two small silos settled with the real engine


def _silo(**wall) -> HopperConfig:
    model = sim.ContactModel(wall=sim.WallContact(**wall))
    return HopperConfig(n_grains=400, radius=R, orifice_diameter=6 * R, alpha_deg=0.0,
                        shape="silo", silo_diameter=14 * R, lattice_spacing=2.4 * R,
                        model=model, dt=5e-6, integrator="verlet", settle_time=0.35,
                        duration=0.005, reinsert_interval=0.005, sample_interval=0.005,
                        average_start=0.0, n_blocks=2, seed=11)


def _settled(cfg):
    run = HopperRun(cfg)
    res = run.run()
    weight = float(np.sum(4.0 / 3.0 * math.pi * res.grain_radius.astype(float) ** 3)
                   * cfg.density * cfg.gravity)
    return res, weight


def test_frictionless_walls_leave_the_whole_weight_on_the_floor():
    res, weight = _settled(_silo(mu_s=0.0, mu_d=0.0, kt=0.0))
    assert res.settled_top > 10 * R                       # a bed several grains deep
    assert res.settled_bottom_load == pytest.approx(weight, rel=0.02)
    ds = xr.Dataset({"settled_bottom_load": res.settled_bottom_load,
                     "grain_radius": ("grain", res.grain_radius)},
                    attrs={"grains.density": res.config.density,
                           "grains.count": res.config.n_grains})
    frac = float(apparent_mass(ds)["apparent_mass_fraction"])
    assert frac == pytest.approx(1.0, rel=0.02)


def test_friction_can_only_take_weight_off_the_floor():
    res, weight = _settled(_silo())                       # the paper's law at the walls
    assert 0.0 < res.settled_bottom_load <= 1.02 * weight
