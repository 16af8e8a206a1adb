"""The paper's contact model: parameters, validation and derived constants.

Grain–grain contacts use :class:`ContactModel`; grain–wall contacts use the same law with the
parameters of :class:`WallContact`, each of which defaults to the grains' value (the paper: "the
other material parameters are equal to those of collisions between grains").
"""
from __future__ import annotations

from dataclasses import dataclass, asdict, field
import math

import numpy as np

from .kernels.contact import REGIMES, SPRING_RULES

#: the parameters a wall may override, in the order of the kernels' parameter array
WALL_LAW = ("E", "A", "kt", "gamma_t", "mu_s", "mu_d")

_EXPECTED = {"E": ("> 0 Pa", lambda v: v > 0), "A": (">= 0 s", lambda v: v >= 0),
             "kt": (">= 0 N/m", lambda v: v >= 0), "gamma_t": (">= 0 kg/s", lambda v: v >= 0),
             "mu_s": (">= 0", lambda v: v >= 0), "mu_d": (">= 0", lambda v: v >= 0)}


def _check_number(owner, name, value, expected, ok):
    if isinstance(value, bool) or not (isinstance(value, (int, float)) and math.isfinite(value)
                                       and ok(value)):
        raise ValueError(f"{owner}.{name} = {value!r}: expected a number {expected}")


def _check_positive_or_inf(name, value, expected):
    """A WallContact field that is a number > 0, ``inf`` included (not NaN, not a bool)."""
    if isinstance(value, bool) or not (isinstance(value, (int, float)) and value > 0
                                       and not math.isnan(value)):
        raise ValueError(f"WallContact.{name} = {value!r}: expected a number {expected}")


@dataclass(frozen=True)
class WallContact:
    """Grain–wall contact parameters; ``None`` means "the grains' value" (the paper's choice).

    Parameters
    ----------
    E : float or None
        Elastic coefficient of the wall material, Pa; ``E_eff = (1/E_grain + 1/E)^-1``.
    A : float or None
        Normal damping constant of wall contacts, s.
    kt, gamma_t : float or None
        Tangential spring stiffness (N m-1) and damping (kg s-1) of wall contacts.
    mu_s, mu_d : float or None
        Static and dynamic grain–wall friction coefficients (dimensionless).
    spring_memory : float
        Memory time T of the wall contacts' tangential spring, s. ``inf`` (default) is the
        paper's stated law: the spring lasts as long as the contact. A finite T makes it leak,
        ``d zeta/dt = v_t - zeta / T``, integrated exactly over each step (with v_t held
        constant): ``zeta <- zeta e^(-dt/T) + v_t T (1 - e^(-dt/T))``. A diagnostic option of the
        fidelity investigation (a wall whose spring history is lost now and then), never a
        default.
    spring : str or None
        The spring rule of grain–wall contacts, one of ``"plane"``, ``"slip_line"``,
        ``"slip_aligned"`` (:func:`sim.kernels.contact.tangential_force`); ``None``: the
        grains' rule (:attr:`ContactModel.spring`).
    spring_length : float
        Slip length l after which a grain–wall spring is forgotten, m: the spring is reset to
        zero each time its contact point has slid l along the wall since the spring began
        (the path integral of |v_t| dt; :func:`sim.kernels.contact.wall_spring_path`). What a
        faceted wall that keeps spring history per facet gives, with l the facet size.
        ``inf`` (default) is the paper's law. An option, never a default.
    """

    E: float | None = None
    A: float | None = None
    kt: float | None = None
    gamma_t: float | None = None
    mu_s: float | None = None
    mu_d: float | None = None
    spring_memory: float = math.inf
    spring: str | None = None
    spring_length: float = math.inf

    def __post_init__(self):
        for name in WALL_LAW:
            value = getattr(self, name)
            if value is not None:
                _check_number("WallContact", name, value, *_EXPECTED[name])
        _check_positive_or_inf("spring_memory", self.spring_memory,
                                "> 0 s (inf: no leak, the paper's law)")
        if self.spring is not None and self.spring not in SPRING_RULES:
            raise ValueError(f"WallContact.spring = {self.spring!r}: expected one of "
                             f"{', '.join(SPRING_RULES)} (or None: the grains' rule)")
        _check_positive_or_inf("spring_length", self.spring_length,
                                "> 0 m (inf: never forgotten, the paper's law)")


@dataclass(frozen=True)
class ContactModel:
    """Viscoelastic Hertz normal force + Cundall–Strack tangential spring (paper, eqs. 2–6).

    Parameters
    ----------
    E : float
        Elastic coefficient of each body, Pa. ``E_eff = (1/E_i + 1/E_j)^-1`` = E/2 for two
        bodies of this material (grain–grain and, by default, grain–wall). Default 1e8 Pa.
    A : float
        Normal damping constant, s (``f_n = E_eff sqrt(R_eff) sqrt(xi) (xi + A dxi/dt)``).
        Default 0.01 s.
    kt : float
        Tangential spring stiffness, N m-1. Default 100.
    gamma_t : float
        Tangential damping constant, kg s-1. Default 0.1.
    mu_s, mu_d : float
        Static and dynamic friction coefficients (dimensionless), ``mu_d <= mu_s``.
        Defaults 0.8 and 0.6.
    max_overlap : float
        Guard: a contact whose overlap exceeds ``max_overlap * R_eff`` stops the run with a
        :class:`~sim.errors.SimulationError` (dimensionless). Default 0.25.
    spring : str
        The tangential spring rule (:func:`sim.kernels.contact.tangential_force`):
        ``"plane"`` (default; the spring is turned into the tangent plane and integrated with
        v_t for the contact's whole life), ``"slip_line"`` (it keeps only its component along
        the current slip, then integrates) or ``"slip_aligned"`` (it keeps its length and takes
        the slip's direction): readings of the paper's "zeta and v_t are parallel to each
        other". Sets the walls' rule too unless :attr:`WallContact.spring` is given.
    regime : str
        The static/dynamic logic: ``"hysteretic"`` (default; a sliding contact slides on while
        ``|f0| > mu_d f_n``) or ``"eq6"`` (the paper's eq. 6 as printed: static whenever
        ``|f0| <= mu_s f_n``), for grain–grain and grain–wall contacts.
    wall : WallContact
        The grain–wall parameters; every one left ``None`` takes the grains' value.
    """

    E: float = 1.0e8
    A: float = 0.01
    kt: float = 100.0
    gamma_t: float = 0.1
    mu_s: float = 0.8
    mu_d: float = 0.6
    max_overlap: float = 0.25
    wall: WallContact = field(default_factory=WallContact)
    spring: str = "plane"
    regime: str = "hysteretic"

    def __post_init__(self):
        for name in WALL_LAW:
            _check_number("ContactModel", name, getattr(self, name), *_EXPECTED[name])
        if self.mu_d > self.mu_s:
            raise ValueError(f"ContactModel.mu_d = {self.mu_d!r}: expected a number between 0 "
                             f"and mu_s = {self.mu_s!r}")
        _check_number("ContactModel", "max_overlap", self.max_overlap, "in (0, 1)",
                      lambda v: 0 < v < 1)
        if not isinstance(self.wall, WallContact):
            raise TypeError("ContactModel.wall: expected a sim.WallContact")
        if self.spring not in SPRING_RULES:
            raise ValueError(f"ContactModel.spring = {self.spring!r}: expected one of "
                             f"{', '.join(SPRING_RULES)}")
        if self.regime not in REGIMES:
            raise ValueError(f"ContactModel.regime = {self.regime!r}: expected one of "
                             f"{', '.join(REGIMES)}")
        w_s, w_d = self.wall_value("mu_s"), self.wall_value("mu_d")
        if w_d > w_s:
            raise ValueError(f"wall mu_d = {w_d!r}: expected a number between 0 and the wall's "
                             f"mu_s = {w_s!r} (a wall value left unset is the grains')")

    def wall_value(self, name: str) -> float:
        """The grain–wall value of parameter ``name`` (one of :data:`WALL_LAW`)."""
        v = getattr(self.wall, name)
        return getattr(self, name) if v is None else v

    @property
    def wall_spring(self) -> str:
        """The spring rule of grain–wall contacts (the wall's, else the grains')."""
        return self.spring if self.wall.spring is None else self.wall.spring

    @property
    def E_eff(self) -> float:
        """Effective elastic coefficient of two grains of this material, Pa."""
        return 0.5 * self.E

    @property
    def E_eff_wall(self) -> float:
        """Effective elastic coefficient of a grain against the wall, Pa:
        ``(1/E + 1/E_wall)^-1`` (E/2 when the wall is of the grains' material)."""
        Ew = self.wall_value("E")
        return 0.5 * self.E if Ew == self.E else 1.0 / (1.0 / self.E + 1.0 / Ew)

    def wall_spring_step(self, dt: float) -> tuple[float, float]:
        """(decay, effective dt) of one step of the wall spring (see :class:`WallContact`):
        ``zeta <- decay * zeta + v_t * dt_eff`` with ``decay = e^(-dt/T)`` and
        ``dt_eff = T (1 - decay)``; exactly (1, dt) for the paper's infinite memory."""
        T = self.wall.spring_memory
        if math.isinf(T):
            return 1.0, dt
        decay = math.exp(-dt / T)
        return decay, -T * math.expm1(-dt / T)

    def as_array(self, dt: float = 0.0, split: bool = False) -> np.ndarray:
        """Pack the parameters for the kernels (layout in :mod:`sim.kernels.contact`), shape
        (20,); ``dt`` (s) sets the per-step constants of the wall spring's memory; ``split``
        marks the "implicit" integrator (elastic normal force in the force kernels, the dashpot
        solved implicitly by :mod:`sim.kernels.dissipation`)."""
        decay, dt_w = self.wall_spring_step(dt)
        return np.array([self.E_eff, self.E_eff_wall, self.A, self.kt, self.gamma_t,
                         self.mu_s, self.mu_d, self.max_overlap,
                         self.wall_value("A"), self.wall_value("kt"),
                         self.wall_value("gamma_t"), self.wall_value("mu_s"),
                         self.wall_value("mu_d"), decay, dt_w, 1.0 if split else 0.0,
                         SPRING_RULES.index(self.spring), SPRING_RULES.index(self.wall_spring),
                         REGIMES.index(self.regime), self.wall.spring_length],
                        dtype=np.float64)

    def to_dict(self) -> dict:
        return asdict(self)
