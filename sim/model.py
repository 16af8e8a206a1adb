"""The paper's contact model: parameters, validation and derived constants."""
from __future__ import annotations

from dataclasses import dataclass, asdict
import math

import numpy as np


@dataclass(frozen=True)
class ContactModel:
    """Viscoelastic Hertz normal force + Cundall–Strack tangential spring (paper, eqs. 2–6).

    Parameters
    ----------
    E : float
        Elastic coefficient of each body, Pa. ``E_eff = (1/E_i + 1/E_j)^-1`` = E/2 for two
        bodies of this material (grain–grain and grain–wall alike). Default 1e8 Pa.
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
    """

    E: float = 1.0e8
    A: float = 0.01
    kt: float = 100.0
    gamma_t: float = 0.1
    mu_s: float = 0.8
    mu_d: float = 0.6
    max_overlap: float = 0.25

    def __post_init__(self):
        checks = {
            "E": (self.E > 0, "> 0 Pa"),
            "A": (self.A >= 0, ">= 0 s"),
            "kt": (self.kt >= 0, ">= 0 N/m"),
            "gamma_t": (self.gamma_t >= 0, ">= 0 kg/s"),
            "mu_s": (self.mu_s >= 0, ">= 0"),
            "mu_d": (0 <= self.mu_d <= self.mu_s, "between 0 and mu_s"),
            "max_overlap": (0 < self.max_overlap < 1, "in (0, 1)"),
        }
        for name, (ok, expected) in checks.items():
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and ok):
                raise ValueError(f"ContactModel.{name} = {value!r}: expected a number {expected}")

    @property
    def E_eff(self) -> float:
        """Effective elastic coefficient of two bodies of this material, Pa."""
        return 0.5 * self.E

    def as_array(self) -> np.ndarray:
        """Pack the parameters for the kernels (see :mod:`sim.kernels.contact`), shape (8,)."""
        return np.array([self.E_eff, self.E_eff, self.A, self.kt, self.gamma_t,
                         self.mu_s, self.mu_d, self.max_overlap], dtype=np.float64)

    def to_dict(self) -> dict:
        return asdict(self)
