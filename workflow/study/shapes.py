"""The hopper shapes a study may have and the names of their bins (no engine imported here).

A cone's profiles are along ``rho`` (m, from the cone's vertex) with the grid's columns
``phi_frac``; a silo's along ``height`` (m, above the orifice plane) with columns ``r_frac``.
The engine bins in the cone's names; a silo's task file renames them (:data:`SILO_DIMS`,
:mod:`workflow.run.task`). :mod:`workflow.analysis.coordinate` asks a dataset which shape it
is.
"""
from __future__ import annotations

__all__ = ["CONE", "SILO", "SHAPE_KEY", "PROFILE_DIMS", "COLUMN_DIMS", "SILO_DIMS"]

CONE, SILO = "cone", "silo"
#: the study's field (and the task files' attribute) that holds the shape
SHAPE_KEY = "hopper.shape"
#: shape -> the profile coordinate (m): the distance from the cone's vertex, the height above
#: a silo's orifice plane
PROFILE_DIMS = {CONE: "rho", SILO: "height"}
#: shape -> the grid's columns (1): fractions of the wall's polar angle, of the side wall's
#: radius
COLUMN_DIMS = {CONE: "phi_frac", SILO: "r_frac"}
#: the engine's names of a task's bins (the cone's) -> a silo's task file's
SILO_DIMS = {"rho": "height", "rho_bnds": "height_bnds", "phi_frac": "r_frac",
             "phi_frac_bnds": "r_frac_bnds"}
