"""Published values to compare the silo results with: Beverloo's discharge law and Janssen's
redirection coefficient, each with its source. docs/silos.md gives the table and says which
values were checked against a source text and which are quoted from memory.

Beverloo's law (Beverloo, Leniger & van de Velde 1961), as in :func:`.flowrate.beverloo_rate`:
W = C rho_b sqrt(g) (D - k d)^(5/2), D the orifice diameter and d the grain diameter.
"""
from __future__ import annotations

import numpy as np

from .flowrate import beverloo_rate

# --- Beverloo -------------------------------------------------------------------------------
#: Discharge coefficient C (1). Beverloo, W. A., Leniger, H. A. & van de Velde, J. J. (1961),
#: "The flow of granular solids through orifices", Chem. Eng. Sci. 15, 260-269 (reference
#: confirmed); the range 0.55-0.65 as usually quoted from it, e.g. by Nedderman, R. M. (1992),
#: "Statics and Kinematics of Granular Materials", Cambridge University Press, chapter 10
#: (value from memory, not checked against either text).
BEVERLOO_C_RANGE = (0.55, 0.65)
#: Empty-annulus coefficient k (1), in grain diameters, for spheres and glass beads: 1-2, about
#: 1.5 typical (Beverloo et al. 1961; Nedderman 1992). From memory, not checked. Mankoc et al.
#: (2007), "The flow rate of granular materials through an orifice", Granular Matter 9,
#: 407-414, doi:10.1007/s10035-007-0062-2, arXiv:0707.4550 (reference confirmed; volume and
#: pages from memory), show that the fitted k depends on the range of D fitted.
BEVERLOO_K_RANGE = (1.0, 2.0)
BEVERLOO_K_TYPICAL = 1.5  #: see :data:`BEVERLOO_K_RANGE` (from memory)
#: The flow rate does not depend on the silo diameter L when L > 2.5 D and L > D + 30 d
#: (Nedderman 1992, as quoted by Mankoc et al. 2007; confirmed in Mankoc et al.'s text).
SILO_TO_ORIFICE_MIN = 2.5
SILO_MARGIN_GRAINS = 30.0
#: Bed height (in silo diameters) beyond which the bottom pressure has saturated (Janssen) and
#: the flow rate stays about constant: "close to 1.2" (Mankoc et al. 2007; confirmed).
SATURATION_HEIGHT_DIAMETERS = 1.2

# --- Janssen --------------------------------------------------------------------------------
#: Janssen's redirection coefficient K = sigma_w / sigma_v (1) for glass beads / spheres.
#: Janssen, H. A. (1895), "Versuche über Getreidedruck in Silozellen", Z. Ver. Dtsch. Ing. 39,
#: 1045-1049; English translation and history: Sperl, M. (2006), "Experiments on corn pressure
#: in silo cells - translation and comment of Janssen's paper from 1895", Granular Matter 8,
#: 59-65, arXiv:cond-mat/0511618 (the translation confirmed; journal volume and pages from
#: memory). Values for glass beads: Vanel, L. & Clément, E. (1999), "Pressure screening and
#: fluctuations at the bottom of a granular column", Eur. Phys. J. B 11, 525-533; Ovarlez, G.,
#: Fond, C. & Clément, E. (2003), "Overshoot effect in the Janssen granular column: a crucial
#: test for granular mechanics", Phys. Rev. E 67, 060302(R); DEM of spheres: Landry, J. W.,
#: Grest, G. S., Silbert, L. E. & Plimpton, S. J. (2003), "Confined granular packings:
#: structure, stress, and forces", Phys. Rev. E 67, 041303. The range 0.4-0.8 and these
#: references are from memory, not checked against the texts: treat it as an order of
#: magnitude. K depends on the filling protocol and the packing.
JANSSEN_K_RANGE = (0.4, 0.8)


def jaky_K0(friction_angle_deg):
    """Jaky's coefficient of earth pressure at rest, K0 = 1 - sin(phi) (1), an estimate of
    Janssen's K from the internal friction angle phi (deg). Jaky (1944); the formula and its
    limits: Michalowski, R. L. (2005), "Coefficient of earth pressure at rest", J. Geotech.
    Geoenviron. Eng. 131(11), 1429-1433 (reference confirmed, formula from memory)."""
    phi = np.radians(np.asarray(friction_angle_deg, dtype=float))
    if not np.all(np.isfinite(phi) & (phi >= 0) & (phi < np.pi / 2)):
        raise ValueError(f"friction_angle_deg: expected 0 <= phi < 90, got {friction_angle_deg!r}")
    k0 = 1.0 - np.sin(phi)
    return float(k0) if k0.ndim == 0 else k0


def beverloo_band(diameter_m, radius=None, density=None):
    """The discharge rates (kg s-1) Beverloo's law gives over the published coefficients:
    (low, high) = W(C_min, k_max), W(C_max, k_min) from :data:`BEVERLOO_C_RANGE` and
    :data:`BEVERLOO_K_RANGE`, with :func:`.flowrate.beverloo_rate` (the project's bulk density
    0.6 x grain density and g = 10 m s-2).

    Parameters
    ----------
    diameter_m : array_like
        Orifice diameter D (m).
    radius : float, optional
        Grain radius (m), d = 2 radius; the schema's ``grains.radius`` when not given.
    density : float, optional
        Grain density (kg m-3); the schema's ``grains.density`` when not given.
    """
    low = beverloo_rate(diameter_m, BEVERLOO_C_RANGE[0], BEVERLOO_K_RANGE[1], radius, density)
    high = beverloo_rate(diameter_m, BEVERLOO_C_RANGE[1], BEVERLOO_K_RANGE[0], radius, density)
    return low, high
