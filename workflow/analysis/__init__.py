"""Analysis of hopper-discharge datasets: profiles, indices, power-law fits, flow rates.

Pure functions on :mod:`xarray` objects (numpy / scipy only).  Every function accepts either a
*raw* dataset (the sums and counts of ``docs/dataset.md``: ``center_n``, ``center_sum_v``,
``wall_n``, ``wall_sum_v``, ``field_n``, ``field_sum_v``, ``discharged_mass``) or a dataset on
which :func:`derive` already ran, with any number of extra grid dimensions (``D``, ``alpha``,
``replica``, ``contact.mu_s`` ...).  Raw variables are used when present, so that windows and
errors are recomputed exactly from the sums.

Conventions (docs/analysis.md):

* Two definitions of the profiles, side by side along a dimension ``profile``:
  ``"grid"`` (the paper's, the default in tables and figures): the (rho, phi) grid of
  ``grid_n`` / ``grid_sum_v``, each cell averaged with its neighbouring cells (3 x 3, cells
  beyond the grid count as empty); v_c(rho) is the axis column (phi column 0), v_w(rho) the
  wall column (the last); ``"band"``: the fixed-width centre and wall bands (``center_*``,
  ``wall_*``). A dataset without the grid sums has the band definition only.
* v_c(rho), v_w(rho): modulus of the time-averaged velocity vector, mean component = sum over
  blocks of ``sum_v`` / sum over blocks of ``n`` (the paper's "modulus of the average
  velocity"); :func:`mean_speed_view` gives the mean speed <|v|> instead.
* Errors of time averages: batch means over the ``block`` dimension (the modulus per block,
  SE = std(ddof=1) / sqrt(number of blocks with data); NaN with fewer than 2 such blocks).
* The profile coordinate is data (:mod:`.coordinate`): ``rho`` (m, from the cone's vertex)
  for a cone, ``height`` (m, above the orifice plane) for a silo, with the grid's columns
  ``phi_frac`` or ``r_frac``; every function works along :func:`profile_dim` of its dataset,
  and the variables that carry the coordinate are named after it (``fit_rho_min``,
  ``fit_height_min``, ...). Below, "rho" stands for either.
* Flow regimes: one enumeration, :class:`Regime` (:mod:`.regime`), for the ``mass_flow``
  flag, the I_LMF regime, the tables and the figures.
* Default rho window (for I_MF and the exponents), see :func:`default_window`:
  ``rho_min = rho_o + 3 * bin width`` with ``rho_o = (D R / 2) / cos(alpha)`` the distance from
  the vertex to the orifice rim, ``rho_max`` = the lower of ``0.8 * (largest rho where both
  bands have data in at least half of the blocks)`` and the top of the dense bed (the solid
  fraction of :func:`solid_fraction` above half its dense value); none (NaN, with the reason in
  ``window_note``) for a dilute bed or fewer than 4 bins.  Every function takes ``rho_min`` /
  ``rho_max`` (m) to override.
"""

# The modules, one job each (what the sections of one module were): coordinate (the shape and
# the profile coordinate of a dataset), regime (the flow regimes), params (the grid, the
# task parameters, bins), speeds (band and grid speed profiles, I_LMF), field (the (r, z)
# speed map), density (the solid fraction along rho), window (the rho window), indices (I_MF,
# I_LMF at the window's ends), powerlaw (the exponents), wall (the wall-contact diagnostic),
# flowrate (flow rate, clog, Beverloo), pooling (replicas into blocks), derived (derive:
# everything at once), notation (1.868(3)), compare (z-scores of two profiles); a silo's
# own: funnel (the stagnant zone), janssen (Janssen's fit), bed_stress (Janssen's factors
# from the contact stress), silo (all of them per case), draining (W against the fill
# height), literature (published ranges); and on top of them convergence, design_chart.
from __future__ import annotations

from .coordinate import column_dim, is_silo, profile_dim, shape
from .regime import Regime, regime_label
from .params import (BANDS, BLOCK, COMPONENT, INTERNAL_DIMS, PROFILE, PROFILES, SCHEMA,
                     UnknownParameter, bin_width, grid_dims, neighbour_sum, orifice_distance,
                     parameter, schema_default)
from .speeds import (band_profile, block_speed, grid_column_sums, has_raw, local_mass_flow_index,
                     mean_speed_view, profile_definitions, profiles)
from .field import speed_field
from .density import grain_volume, region_volumes, snapshots, solid_fraction
from .window import (COVERAGE_FRACTION, DENSE_FRACTION, DENSE_REFERENCE_PART,
                     DILUTE_SOLID_FRACTION, MIN_WINDOW_BINS, WINDOW_SKIP_BINS, WINDOW_TOP_FRACTION,
                     default_window, in_window, resolve_window, window_names)
from .indices import (MASS_FLOW_FLAGS, MASS_FLOW_THRESHOLD, ilmf_window_ends, imf_window_scan,
                      mass_flow_flag, mass_flow_index, window_ends)
from .powerlaw import exponents, fit_power_law
from .wall import wall_friction
from .flowrate import (BULK_FRACTION, CLOG_TIME, DEFAULT_FLOW_BLOCKS, GRAVITY,
                       beverloo_fit, beverloo_rate, clog_time, fit_flow_rate, flow_rate, flow_stop)
from .pooling import pool
from .derived import DERIVED_VARIABLES, derive
from .notation import format_value_err

__all__ = [
    "BLOCK", "COMPONENT", "BANDS", "PROFILE", "PROFILES", "INTERNAL_DIMS",
    "BULK_FRACTION", "GRAVITY", "MASS_FLOW_THRESHOLD", "WINDOW_SKIP_BINS",
    "WINDOW_TOP_FRACTION", "COVERAGE_FRACTION", "DENSE_FRACTION", "DENSE_REFERENCE_PART",
    "DILUTE_SOLID_FRACTION", "MIN_WINDOW_BINS", "DEFAULT_FLOW_BLOCKS", "CLOG_TIME",
    "MASS_FLOW_FLAGS", "DERIVED_VARIABLES", "Regime", "regime_label", "shape", "is_silo",
    "profile_dim", "column_dim", "grid_dims", "parameter", "schema_default", "SCHEMA",
    "UnknownParameter",
    "orifice_distance",
    "bin_width", "has_raw", "grid_column_sums", "profile_definitions", "mean_speed_view",
    "block_speed", "band_profile", "profiles", "local_mass_flow_index", "neighbour_sum",
    "speed_field", "grain_volume", "region_volumes", "snapshots", "solid_fraction",
    "default_window", "resolve_window", "in_window", "window_names",
    "mass_flow_flag", "mass_flow_index", "imf_window_scan", "fit_power_law", "exponents",
    "window_ends", "ilmf_window_ends", "wall_friction", "fit_flow_rate", "flow_rate", "clog_time",
    "flow_stop", "beverloo_rate", "beverloo_fit", "pool", "derive", "format_value_err"
]
