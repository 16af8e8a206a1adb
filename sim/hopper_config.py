"""The configuration of one hopper task (:class:`HopperConfig`, all in SI) and the rules it
checks; :mod:`sim.hopper` runs it."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, asdict

import numpy as np

from .model import ContactModel
from .reinsertion import REINSERTION_RULES
from .simulation import DEFAULT_CHUNKS, INTEGRATORS, MAX_CHUNKS
from .kernels.dissipation import TOL_V, TOL_V_RANGE

#: smallest spacing of the initial lattice, in units of the largest grain radius: the largest
#: grains start 5 % of their diameter apart (one rule, used by the study schema too)
MIN_LATTICE_SPACING = 2.1
#: parameters added after tasks had been run, with their defaults: left out of
#: :meth:`HopperConfig.to_dict` (and so of the checkpoint fingerprint) while they hold them
ADDED_LATER = {"dashpot_tolerance": TOL_V, "shape": "cone", "silo_diameter": 0.0,
               "floor_drop": 0.0, "floor_drop_time": 0.2, "chunks": DEFAULT_CHUNKS}
#: the vessel shapes: the paper's conical hopper, and a cylinder over a conical or flat bottom
SHAPES = ("cone", "silo")
#: a silo is wider than its orifice by at least this many of the largest grain diameters, and
#: at least this many wide (one rule, used by the study schema too)
SILO_MARGIN_GRAINS = 2
SILO_MIN_GRAINS = 4


def min_silo_diameter(orifice_diameter: float, grain_diameter: float) -> float:
    """The narrowest silo for an orifice, in the unit of its arguments: the orifice plus
    :data:`SILO_MARGIN_GRAINS` of the largest grain diameter, and at least
    :data:`SILO_MIN_GRAINS` of them."""
    return max(orifice_diameter + SILO_MARGIN_GRAINS * grain_diameter,
               SILO_MIN_GRAINS * grain_diameter)

def wall_radius(z, tan_alpha, silo_radius=math.inf):
    """Radius of the side wall at height ``z`` above the cone vertex (m; scalar or array), m.

    ``r_w(z) = min(z / tan(alpha), R_s)``: the cone's ``z / tan(alpha)`` exactly when
    ``R_s`` is infinite (the paper's hopper), ``R_s`` for the flat bottom (``tan(alpha) = 0``).
    """
    if tan_alpha == 0.0:
        return np.full(np.shape(z), silo_radius) if np.ndim(z) else silo_radius
    return np.minimum(np.divide(z, tan_alpha), silo_radius)


@dataclass(frozen=True)
class HopperConfig:
    """Every parameter of one hopper task, SI units.

    Attributes
    ----------
    n_grains : int
        Number of grains (paper: 20000).
    radius : float
        Mean grain radius R, m (paper: 0.005).
    polydispersity : float
        Radii uniform in R [1 - p, 1 + p] (paper: 0.05).
    density : float
        Grain density, kg m-3 (paper: 8000).
    orifice_diameter : float
        D, m (paper: 6R .. 24R).
    alpha_deg : float
        Wall angle from the horizontal, degrees (paper: 45, 60, 75). For a silo, the angle of
        its conical bottom; 0 is the flat bottom.
    shape : str
        "cone" (the paper's hopper: a cone from the orifice up) or "silo" (a vertical cylinder
        of diameter ``silo_diameter`` over a conical bottom of angle ``alpha_deg`` ending at
        the orifice; ``alpha_deg = 0`` is the flat-bottomed silo).
    silo_diameter : float
        Diameter of the silo's cylinder, m ("silo" only; 0 for the cone).
    model : ContactModel
        Contact law parameters (paper defaults).
    dt : float
        Time step, s (paper: 1e-6).
    integrator : str
        "gear4" (paper), "verlet" or "implicit" (see :class:`sim.Simulation`).
    dashpot_tolerance : float
        "implicit" only: the dashpot solve's stopping tolerance, m s-1 (default 1e-7; see
        :class:`sim.Simulation`).
    chunks : int
        Row chunks of the engine's kernels (default 2; see :class:`sim.Simulation`): they fix
        the order of every sum, so the run's numbers are the same on any number of threads up
        to ``chunks``; runs with other ``chunks`` differ by round-off.
    lattice_spacing : float
        Spacing of the initial cubic lattice, m (paper: 3R to 4R).
    settle_time : float
        Time with the orifice closed, s (paper: 0.5).
    floor_drop : float
        Flat-bottomed silo only: how far the floor (the bottom and the closed lid), with the
        bed on it, goes down relative to the cylinder over the last ``floor_drop_time`` of
        the settling, at constant speed, m (default 0: at rest). The bed rubs along the
        cylinder and mobilises the wall friction as Janssen's theory assumes (the moving
        bottom of Vanel and Clément's silo experiments). The run does it in the floor's
        frame: the cylinder slides up along itself (:meth:`sim.Simulation.set_wall_velocity`),
        so no geometry moves; the settled bed is recorded at the opening, while it slides.
    floor_drop_time : float
        The time over which the floor is lowered, s (default 0.2; at most ``settle_time``).
    duration : float
        Flow time after opening, s (paper: 5 to 10).
    reinsert_interval : float
        Period of reinsertion, s (paper: 0.1).
    sample_interval : float
        Period of snapshots, s (paper: 0.005).
    reinsertion : str
        "uniform" (paper: random positions uniformly over the top surface of the material),
        "lowest" (the lowest of 8 random positions: fills the lowest parts first) or "off"
        (none: the bed drains; discharged grains are parked beside the vessel,
        :func:`sim.reinsertion.parking_slots`).
    average_start : float
        Start of the averaging window after opening, s.
    cell_size, radial_bin, band_width : float
        Field cell side, radial bin width, width of the centre and wall bands, m.
    phi_cells : int
        Polar-angle columns of the paper's (rho, phi) grid from the axis to the wall.
    n_blocks : int
        Time blocks of the averaging window (batch-means errors).
    gravity : float
        Gravitational acceleration along -z, m s-2 (paper: 10).
    initial_speed : float
        Scale of the small random initial velocities, m s-1.
    seed : int
        Seed of the task's random generator.
    """

    n_grains: int = 20000
    radius: float = 0.005
    polydispersity: float = 0.05
    density: float = 8000.0
    orifice_diameter: float = 0.04
    alpha_deg: float = 60.0
    shape: str = "cone"
    silo_diameter: float = 0.0
    model: ContactModel = field(default_factory=ContactModel)
    dt: float = 1e-6
    integrator: str = "gear4"
    dashpot_tolerance: float = TOL_V
    chunks: int = DEFAULT_CHUNKS
    lattice_spacing: float = 0.0175
    settle_time: float = 0.5
    floor_drop: float = 0.0
    floor_drop_time: float = 0.2
    duration: float = 10.0
    reinsert_interval: float = 0.1
    sample_interval: float = 0.005
    reinsertion: str = "uniform"
    average_start: float = 1.0
    cell_size: float = 0.01
    radial_bin: float = 0.01
    band_width: float = 0.01
    phi_cells: int = 10
    n_blocks: int = 10
    gravity: float = 10.0
    initial_speed: float = 0.01
    seed: int = 0

    def __post_init__(self):
        p = self.polydispersity
        rmax = self.radius * (1 + p)
        checks = [
            ("n_grains", isinstance(self.n_grains, (int, np.integer)) and self.n_grains >= 1,
             "an integer >= 1"),
            ("radius", self.radius > 0, "> 0 m"),
            ("polydispersity", 0 <= p < 0.5, "in [0, 0.5)"),
            ("density", self.density > 0, "> 0 kg m-3"),
            ("shape", self.shape in SHAPES, f"one of {list(SHAPES)}"),
            ("alpha_deg", (0 <= self.alpha_deg < 90) if self.shape == "silo"
             else (0 < self.alpha_deg < 90),
             "in [0, 90) degrees for a silo (0: flat bottom)" if self.shape == "silo"
             else "in (0, 90) degrees"),
            ("silo_diameter",
             self.silo_diameter >= min_silo_diameter(self.orifice_diameter, 2 * rmax)
             if self.shape == "silo" else self.silo_diameter == 0,
             f">= the orifice diameter + {SILO_MARGIN_GRAINS} largest grain diameters "
             f"({self.orifice_diameter + SILO_MARGIN_GRAINS * 2 * rmax:g} m) and >= "
             f"{SILO_MIN_GRAINS} grain diameters ({SILO_MIN_GRAINS * 2 * rmax:g} m) for a silo"
             if self.shape == "silo"
             else "0 (a silo diameter is given only with shape = 'silo')"),
            ("orifice_diameter", self.orifice_diameter > 2 * rmax,
             f"> the largest grain diameter {2 * rmax:g} m"),
            ("dt", self.dt > 0, "> 0 s"),
            ("integrator", self.integrator in INTEGRATORS, f"one of {sorted(INTEGRATORS)}"),
            ("dashpot_tolerance", TOL_V_RANGE[0] <= self.dashpot_tolerance <= TOL_V_RANGE[1],
             "from {:g} to {:g} m s-1".format(*TOL_V_RANGE)),
            ("chunks", isinstance(self.chunks, (int, np.integer))
             and not isinstance(self.chunks, bool) and 1 <= self.chunks <= MAX_CHUNKS,
             f"an integer from 1 to {MAX_CHUNKS}"),
            ("lattice_spacing", self.lattice_spacing >= MIN_LATTICE_SPACING * rmax,
             f">= {MIN_LATTICE_SPACING:g} x the largest radius "
             f"({MIN_LATTICE_SPACING * rmax:g} m)"),
            ("settle_time", self.settle_time >= 0, ">= 0 s"),
            ("floor_drop", self.floor_drop == 0 or (
                self.floor_drop > 0 and math.isfinite(self.floor_drop)
                and self.shape == "silo" and self.alpha_deg == 0),
             ">= 0 m, and > 0 only for a flat-bottomed silo (shape 'silo', alpha 0)"),
            ("floor_drop_time", 0 < self.floor_drop_time and (
                self.floor_drop == 0 or self.floor_drop_time <= self.settle_time),
             "> 0 s and, with a floor drop, <= settle_time"),
            ("duration", self.duration > 0, "> 0 s"),
            ("reinsert_interval", self.reinsert_interval > 0, "> 0 s"),
            ("sample_interval", 0 < self.sample_interval <= self.duration,
             "> 0 s and <= duration"),
            ("average_start", 0 <= self.average_start < self.duration, "in [0, duration) s"),
            ("cell_size", self.cell_size > 0, "> 0 m"),
            ("radial_bin", self.radial_bin > 0, "> 0 m"),
            ("band_width", self.band_width > 0, "> 0 m"),
            ("phi_cells", isinstance(self.phi_cells, (int, np.integer)) and self.phi_cells >= 1,
             "an integer >= 1"),
            ("reinsertion", self.reinsertion in REINSERTION_RULES,
             f"one of {list(REINSERTION_RULES)}"),
            # one block is a valid run for the engine; the study schema asks for >= 2
            # because its batch-means errors need two
            ("n_blocks", isinstance(self.n_blocks, (int, np.integer)) and self.n_blocks >= 1,
             "an integer >= 1"),
            ("gravity", self.gravity > 0, "> 0 m s-2"),
            ("initial_speed", self.initial_speed >= 0, ">= 0 m s-1"),
        ]
        for name, ok, expected in checks:
            if not ok:
                raise ValueError(f"HopperConfig.{name} = {getattr(self, name)!r}: "
                                 f"expected {expected}")
        if not isinstance(self.model, ContactModel):
            raise TypeError("HopperConfig.model: expected a sim.ContactModel")

    # ---------------------------------------------------------------- derived geometry
    @property
    def tan_alpha(self):
        return math.tan(math.radians(self.alpha_deg))

    @property
    def z_orifice(self):
        """Height of the orifice plane above the cone vertex, m: z_o = (D/2) tan(alpha)."""
        return 0.5 * self.orifice_diameter * self.tan_alpha

    @property
    def is_silo(self):
        return self.shape == "silo"

    @property
    def silo_radius(self):
        """Radius of the silo's cylinder, m; infinite for the cone (no cylinder)."""
        return 0.5 * self.silo_diameter if self.is_silo else math.inf

    @property
    def z_cylinder(self):
        """Height where the bottom meets the cylinder, m: ``R_s tan(alpha)`` (0 for the flat
        bottom); infinite for the cone."""
        return self.silo_radius * self.tan_alpha if self.is_silo else math.inf

    def wall_radius(self, z):
        """Radius of the side wall at height ``z`` (m, scalar or array), m: ``z / tan(alpha)``
        on the cone, ``min(z / tan(alpha), R_s)`` in a silo (``R_s`` for the flat bottom)."""
        return wall_radius(z, self.tan_alpha, self.silo_radius)

    @property
    def phi_wall(self):
        """Polar angle of the wall from the axis, rad: phi_w = 90 deg - alpha."""
        return math.radians(90.0 - self.alpha_deg)

    @property
    def r_max(self):
        """Largest grain radius, m."""
        return self.radius * (1.0 + self.polydispersity)

    def steps(self, seconds):
        """Number of time steps in ``seconds`` (rounded), >= 1 for a positive interval."""
        return max(1, int(round(seconds / self.dt))) if seconds > 0 else 0

    def to_dict(self):
        """Every parameter, except those added later that still hold their default
        (:data:`ADDED_LATER`): a checkpoint written before they existed stays valid."""
        d = asdict(self)
        d["model"] = self.model.to_dict()
        for name, default in ADDED_LATER.items():
            if d[name] == default:
                del d[name]
        return d

    def fingerprint(self):
        """A string that changes with any parameter (checkpoints check it)."""
        return json.dumps(self.to_dict(), sort_keys=True)
