"""The hopper of a :class:`sim.hopper.HopperConfig`: the initial lattice of grain centres, the
walls (the cone and the lid; for a silo its bottom, its cylinder and the lid), the geometry
reinsertion works in, and the edges of the bins.

Pure functions of the configuration (and of the cone's height, which the lattice decides);
:class:`sim.hopper.HopperRun` builds its run from them.
"""
from __future__ import annotations

import math
import numpy as np

from .hopper_config import HopperConfig
from .reinsertion import HopperGeometry, clear_radius
from .walls import Cone, Cylinder, Disk, SiloBottom

__all__ = ["HEADROOM", "lattice_fill", "hopper_walls", "hopper_geometry",
           "bin_edges"]

#: head room of the cone above the initial lattice, as a fraction of the lattice height
HEADROOM = 1.0


def lattice_fill(cfg: HopperConfig):
    """Centres of the initial cubic lattice inside the cone (or the silo), layer by layer from
    the orifice.

    A site is kept when the largest grain there clears the wall by 10 % of its radius:
    ``(z / tan(alpha) - r) sin(alpha) >= 1.1 R_max`` (and, in a silo,
    ``R_s - r >= 1.1 R_max``) and ``z >= z_o + 1.1 R_max``.

    Returns
    -------
    positions : (N, 3) float64, m
    height : float
        Height of the walls' top above the vertex, m: the lattice top plus one spacing plus
        ``HEADROOM`` of the lattice height (room for the surface to move during the
        discharge); for a silo at least one spacing above the bottom's edge.
    """
    a = cfg.lattice_spacing
    clear = 1.1 * cfg.r_max
    out = []
    z = cfg.z_orifice + clear
    while sum(len(layer) for layer in out) < cfg.n_grains:
        rmax = clear_radius(z, cfg.alpha_deg, clear, cfg.silo_radius)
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
    if cfg.is_silo:
        height = max(height, cfg.z_cylinder + a)
    return pos, height


def hopper_walls(cfg: HopperConfig, height: float):
    """The walls up to ``height`` (m): the cone and the lid (a disk closing the orifice),
    ``[Cone, Disk]``; for a silo its bottom, the lid and the cylinder above the bottom's
    edge, ``[SiloBottom, Disk, Cylinder]`` (the bottom's outer end and the cylinder's lower
    end are open: a grain at the edge touches each face once, never the edge as a rim)."""
    lid = Disk(z=cfg.z_orifice, radius=0.5 * cfg.orifice_diameter)
    if cfg.is_silo:
        bottom = SiloBottom(alpha_deg=cfg.alpha_deg, orifice_diameter=cfg.orifice_diameter,
                            silo_diameter=cfg.silo_diameter)
        cylinder = Cylinder(radius=cfg.silo_radius, z_bottom=cfg.z_cylinder, z_top=height,
                            open_bottom=True)
        return bottom, lid, cylinder
    cone = Cone(alpha_deg=cfg.alpha_deg, orifice_diameter=cfg.orifice_diameter, height=height)
    return cone, lid


def hopper_geometry(cfg: HopperConfig, height: float) -> HopperGeometry:
    """The cone, orifice and grain sizes of ``cfg`` with a cone of ``height`` (m), as
    :func:`sim.reinsertion.reinsert_positions` takes them."""
    return HopperGeometry(alpha_deg=cfg.alpha_deg, z_orifice=cfg.z_orifice, height=height,
                          radius=cfg.radius, r_max=cfg.r_max, silo_radius=cfg.silo_radius)


def bin_edges(cfg: HopperConfig, height: float):
    """Edges of the profile bins (rho from the vertex for the cone, the height above the
    orifice plane for a silo) and of the (r, z) field grid, m."""
    if cfg.is_silo:
        h_edges = np.arange(0.0, height - cfg.z_orifice + cfg.radial_bin, cfg.radial_bin)
        r_edges = np.arange(0.0, cfg.silo_radius + cfg.cell_size, cfg.cell_size)
        z_edges = np.arange(0.0, height + cfg.cell_size, cfg.cell_size)
        return h_edges, r_edges, z_edges
    r_top = height / cfg.tan_alpha
    rho_top = math.hypot(r_top, height)
    rho_edges = np.arange(0.0, rho_top + cfg.radial_bin, cfg.radial_bin)
    r_edges = np.arange(0.0, r_top + cfg.cell_size, cfg.cell_size)
    z_edges = np.arange(0.0, height + cfg.cell_size, cfg.cell_size)
    return rho_edges, r_edges, z_edges
