"""Every user-facing variable of a raw dataset or cube at once (:func:`derive`)."""
from __future__ import annotations

import xarray as xr

from .coordinate import is_silo, profile_dim
from .density import solid_fraction
from .field import speed_field
from .flowrate import flow_rate, flow_stop
from .indices import ilmf_window_ends, mass_flow_index
from .params import BANDS
from .powerlaw import exponents
from .silo import SILO_VARIABLES, silo_variables
from .speeds import has_raw, profiles
from .wall import wall_friction
from .window import WINDOW_VARIABLES, window_names, window_variables

#: the variables :func:`derive` adds, of either shape (a cone's ``fit_rho_min``, a silo's
#: ``fit_height_min``, ...: :data:`~.window.WINDOW_VARIABLES`)
DERIVED_VARIABLES = (
    "v_center", "v_center_err", "n_center", "v_wall", "v_wall_err", "n_wall",
    "I_LMF", "I_LMF_err", "speed_field", "n_field",
    "I_MF", "I_MF_err", "mass_flow", "exponent_center", "exponent_center_err",
    "exponent_wall", "exponent_wall_err", "flow_rate", "flow_rate_err", "I_LMF_low",
    "I_LMF_top", "wall_mobilised_friction", "wall_sliding_fraction", "wall_contacts",
    "flow_stopped_at", "solid_fraction_center", "solid_fraction_wall",
) + WINDOW_VARIABLES + SILO_VARIABLES


def derive(raw: xr.Dataset, rho_min=None, rho_max=None) -> xr.Dataset:
    """Add the user-facing variables (docs/design.md, docs/dataset.md) to a raw dataset or cube.

    Parameters
    ----------
    raw : xarray.Dataset
        Per-task dataset or cube with the variables of ``docs/dataset.md`` and any grid
        dimensions.  Missing parts are skipped (no field -> no ``speed_field``, ...).
    rho_min, rho_max : float or xarray.DataArray, optional
        Window for I_MF and the exponents (m along the profile coordinate); default
        :func:`default_window`.

    Returns
    -------
    xarray.Dataset
        `raw` plus, along its profile coordinate (:func:`~.coordinate.profile_dim`, written
        ``rho`` here: a silo's ``height``), ``v_center``, ``v_wall``, ``*_err``,
        ``n_center``, ``n_wall`` and ``I_LMF`` (grid..., rho); ``speed_field``, ``n_field``
        (grid..., r, z); ``fit_rho_min``, ``fit_rho_max``, ``dense_rho_max`` (m; a silo's
        ``fit_height_min``, ...), ``window_note`` (str: why a case has no default window, NaN
        values), ``I_MF``, ``I_MF_err``, ``mass_flow``, ``exponent_center``,
        ``exponent_wall`` (+ ``_err``), ``flow_rate``, ``flow_rate_err``, ``flow_stopped_at``
        (grid...); ``solid_fraction_center``, ``solid_fraction_wall`` (grid..., rho) where the
        counts give them; a silo's own variables (:data:`~.silo.SILO_VARIABLES`).
    """
    out = raw.drop_vars([v for v in DERIVED_VARIABLES if v in raw.data_vars])
    parts = []
    if all(has_raw(raw, b) or f"v_{b}" in raw for b in BANDS):
        window = window_variables(raw, rho_min, rho_max)
        names = window_names(profile_dim(raw))
        lo, hi = window[names.lo], window[names.hi]
        parts += [profiles(raw), window, mass_flow_index(raw, lo, hi),
                  exponents(raw, lo, hi), ilmf_window_ends(raw, lo, hi)]
        fraction = solid_fraction(raw)
        if fraction is not None:
            parts.append(fraction)
    parts.append(wall_friction(raw))
    if has_raw(raw, "field"):
        parts.append(speed_field(raw))
    parts += [flow_rate(raw), flow_stop(raw)]
    for part in parts:
        out = out.assign({k: v for k, v in part.data_vars.items()})
    if is_silo(raw):
        out = out.assign(silo_variables(out).data_vars)
    return out
