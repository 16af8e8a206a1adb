"""The flow regimes, one enumeration for the cube, the tables and the figures.

The cube's ``mass_flow`` flag (from the classic index I_MF, :func:`.indices.mass_flow_flag`)
takes :attr:`Regime.MASS_FLOW`, :attr:`Regime.FUNNEL_FLOW` and :attr:`Regime.UNDETERMINED`;
the regime read from the I_LMF(rho) profile (:func:`.design_chart.ilmf_regime`) also
:attr:`Regime.FUNNEL_FLOW_PRECURSOR`. The codes are those of the cube's flag (CF
``flag_values``), the labels the words the tables print.
"""
from __future__ import annotations

from enum import IntEnum

import numpy as np

__all__ = ["Regime", "regime_label", "flag_attributes", "MASS_FLOW_REGIMES", "ILMF_REGIMES"]


class Regime(IntEnum):
    """A flow regime and its code (int8 in the cube)."""

    UNDETERMINED = -1           #: no value to judge by (no window, too few bins)
    FUNNEL_FLOW = 0             #: part of the bed at rest near the wall
    MASS_FLOW = 1               #: the whole bed moves
    FUNNEL_FLOW_PRECURSOR = 2   #: (I_LMF only) no stagnant wall, but a wall that lags the axis

    @property
    def label(self) -> str:
        """The words of the tables: ``"mass flow"``, ``"funnel-flow precursor"``, ..."""
        return _LABELS[self]


_LABELS = {Regime.UNDETERMINED: "undetermined", Regime.FUNNEL_FLOW: "funnel flow",
           Regime.MASS_FLOW: "mass flow", Regime.FUNNEL_FLOW_PRECURSOR: "funnel-flow precursor"}

#: the regimes of the ``mass_flow`` flag (I_MF) and of the I_LMF rule
MASS_FLOW_REGIMES = (Regime.UNDETERMINED, Regime.FUNNEL_FLOW, Regime.MASS_FLOW)
ILMF_REGIMES = tuple(Regime)


def regime_label(code) -> str:
    """The label of a regime code (int, numpy integer or :class:`Regime`); ``"undetermined"``
    for a code that is none."""
    try:
        return Regime(int(code)).label
    except ValueError:
        return Regime.UNDETERMINED.label


def flag_attributes(regimes=MASS_FLOW_REGIMES) -> dict:
    """CF flag attributes of a variable holding the codes of ``regimes``: ``flag_values``
    (int8, sorted) and ``flag_meanings`` (the labels with ``_`` for spaces)."""
    ordered = sorted(regimes)
    return {"flag_values": np.array([int(r) for r in ordered], dtype=np.int8),
            "flag_meanings": " ".join(r.label.replace(" ", "_") for r in ordered)}
