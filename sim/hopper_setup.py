"""The hopper of a :class:`sim.hopper.HopperConfig`: the initial lattice of grain centres, the
cone and the lid, the geometry reinsertion works in, and the edges of the bins.

Pure functions of the configuration (and of the cone's height, which the lattice decides);
:class:`sim.hopper.HopperRun` builds its run from them.
"""
from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from .reinsertion import HopperGeometry
from .walls import Cone, Disk

if TYPE_CHECKING:                       # sim.hopper imports this module
    from .hopper import HopperConfig

__all__ = ["HEADROOM", "lattice_fill", "hopper_walls", "hopper_geometry", "bin_edges"]

#: head room of the cone above the initial lattice, as a fraction of the lattice height
HEADROOM = 1.0


def lattice_fill(cfg: HopperConfig):
    """Centres of the initial cubic lattice inside the cone, layer by layer from the orifice.

    A site is kept when the largest grain there clears the wall by 10 % of its radius:
    ``(z / tan(alpha) - r) sin(alpha) >= 1.1 R_max`` and ``z >= z_o + 1.1 R_max``.

    Returns
    -------
    positions : (N, 3) float64, m
    height : float
        Cone height, m: the lattice top plus one spacing plus ``HEADROOM`` of the lattice
        height (room for the surface to move during the discharge).
    """
    a = cfg.lattice_spacing
    clear = 1.1 * cfg.r_max
    sin_a = math.sin(math.radians(cfg.alpha_deg))
    out = []
    z = cfg.z_orifice + clear
    while sum(len(layer) for layer in out) < cfg.n_grains:
        rmax = z / cfg.tan_alpha - clear / sin_a
        if rmax >= 0:
            m = int(rmax / a)
            g = np.arange(-m, m + 1) * a
            # a small offset keeps the layers from stacking on the axis exactly
            xx, yy = np.meshgrid(g + 0.25 * a * (len(out) % 2), g)
            rr = np.hypot(xx, yy)
            keep = rr <= rmax
            layer = np.stack([xx[keep], yy[keep], np.full(keep.sum(), z)], axis=1)
            out.append(layer)
        z += a
        if z > 1e3:
            raise ValueError("lattice_fill: the hopper cannot hold the grains (z > 1 km)")
    pos = np.concatenate(out)[: cfg.n_grains]
    top = float(pos[:, 2].max())
    height = top + a + cfg.r_max + HEADROOM * (top - cfg.z_orifice)
    return pos, height


def hopper_walls(cfg: HopperConfig, height: float):
    """The cone and the lid (a disk closing the orifice): [Cone, Disk]."""
    cone = Cone(alpha_deg=cfg.alpha_deg, orifice_diameter=cfg.orifice_diameter, height=height)
    lid = Disk(z=cfg.z_orifice, radius=0.5 * cfg.orifice_diameter)
    return cone, lid


def hopper_geometry(cfg: HopperConfig, height: float) -> HopperGeometry:
    """The cone, orifice and grain sizes of ``cfg`` with a cone of ``height`` (m), as
    :func:`sim.reinsertion.reinsert_positions` takes them."""
    return HopperGeometry(alpha_deg=cfg.alpha_deg, z_orifice=cfg.z_orifice, height=height,
                          radius=cfg.radius, r_max=cfg.r_max)


def bin_edges(cfg: HopperConfig, height: float):
    """Edges of the rho bins and of the (r, z) field grid, m."""
    r_top = height / cfg.tan_alpha
    rho_top = math.hypot(r_top, height)
    rho_edges = np.arange(0.0, rho_top + cfg.radial_bin, cfg.radial_bin)
    r_edges = np.arange(0.0, r_top + cfg.cell_size, cfg.cell_size)
    z_edges = np.arange(0.0, height + cfg.cell_size, cfg.cell_size)
    return rho_edges, r_edges, z_edges
