"""Reinsertion: grains that left through the orifice go back on the top surface of the material
(paper, section 2).

A pure function of the grains' positions and radii, the hopper's geometry, the rule and a
random generator: :func:`reinsert_positions` returns which grains move and where to; it needs
no :class:`sim.Simulation` (:meth:`sim.hopper.HopperRun.reinsert` applies the result to one).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .errors import SimulationError

__all__ = ["REINSERTION_CANDIDATES", "NO_REINSERTION", "REINSERTION_RULES", "HopperGeometry",
           "clear_radius", "ReinsertionError", "reinsert_positions", "parking_slots"]

#: reinsertion rules → random candidate positions per reinserted grain (the lowest local
#: surface among them wins): "uniform" is the paper's (one random position on the top
#: surface), "lowest" fills the lowest parts of the surface first
REINSERTION_CANDIDATES = {"uniform": 1, "lowest": 8}
#: the rule that puts nothing back: the bed drains (the flow rate against the fill height);
#: a discharged grain is parked at rest in its own slot beside the vessel (:func:`parking_slots`)
NO_REINSERTION = "off"
#: every reinsertion rule
REINSERTION_RULES = (*REINSERTION_CANDIDATES, NO_REINSERTION)
#: spacing of the parking slots in largest grain radii: grains at rest there never touch
PARKING_SPACING = 2.2
#: draws of candidate positions per grain before reinsertion gives up
MAX_ATTEMPTS = 200


@dataclass(frozen=True)
class HopperGeometry:
    """The hopper as reinsertion sees it: a cone with its vertex at the origin, axis along z.

    Attributes
    ----------
    alpha_deg : float
        Wall angle from the horizontal, degrees.
    z_orifice : float
        Height of the orifice plane above the vertex, m.
    height : float
        Height of the cone's top above the vertex, m.
    radius : float
        Mean grain radius R, m: grains more than 2R below the orifice plane are reinserted.
    r_max : float
        Largest grain radius, m.
    silo_radius : float
        Radius of a silo's cylinder, m; infinite (the default) for the paper's cone.
    """

    alpha_deg: float
    z_orifice: float
    height: float
    radius: float
    r_max: float
    silo_radius: float = math.inf

    @property
    def tan_alpha(self) -> float:
        return math.tan(math.radians(self.alpha_deg))

    def inner_radius(self, z):
        """Largest radius (m) of a grain centre at height ``z`` (m, scalar or array) that
        clears the side wall by 1.1 R_max (:func:`clear_radius`)."""
        return clear_radius(z, self.alpha_deg, 1.1 * self.r_max, self.silo_radius)


def clear_radius(z, alpha_deg: float, clear: float, silo_radius: float = math.inf):
    """Largest cylindrical radius (m) at height ``z`` (m above the cone's vertex, scalar or
    array) where a grain centre clears the side wall by ``clear`` (m), measured normal to it:
    ``z / tan(alpha) - clear / sin(alpha)`` on the cone (``silo_radius`` infinite), also at
    most ``R_s - clear`` in a silo (only that for the flat bottom, ``alpha_deg = 0``). The
    initial lattice and the reinsertion both keep their grains inside it."""
    if math.isinf(silo_radius):
        a = math.radians(alpha_deg)
        return z / math.tan(a) - clear / math.sin(a)
    r = silo_radius - clear
    if alpha_deg > 0:
        a = math.radians(alpha_deg)
        r = np.minimum(r, z / math.tan(a) - clear / math.sin(a))
    return r + 0.0 * np.asarray(z)


class ReinsertionError(SimulationError):
    """No place without overlap was found for a grain: the hopper is too full.

    Attributes ``grain`` (its index), ``top`` (height of the highest grain of the bed, m) and
    ``height`` (the cone's top, m) carry the facts of the message; ``grains`` is ``(grain,)``.
    """

    def __init__(self, grain: int, top: float, height: float, n_grains: int):
        super().__init__(f"could not reinsert grain {grain} without overlap (highest grain at "
                         f"{top:.4g} m, cone top at {height:.4g} m): the hopper is too full "
                         f"for {n_grains} grains", grains=(grain,))
        self.grain, self.top, self.height = grain, top, height


def reinsert_positions(position: np.ndarray, radius: np.ndarray, geometry: HopperGeometry,
                       rule: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Where to put back every grain more than one diameter below the orifice: on the top
    surface of the material, overlapping nothing.

    Each grain goes just above the local surface (the highest grain within one diameter
    horizontally, 2.05 R_max above it) at a random position of the cross-section, drawn
    uniformly, where it fits inside the cone.  ``rule = "uniform"`` (the paper's) takes one
    such position; ``"lowest"`` takes the lowest of 8, so that the feed fills the lowest parts
    of the surface first and a uniform feed over a non-uniform outflow does not pile grains up
    at the walls while a crater deepens at the centre.  Grains are placed one after the other,
    each clear of the bed and of those placed before it.

    Parameters
    ----------
    position : (N, 3) float ndarray
        Grain centres, m (not modified).
    radius : (N,) float ndarray
        Grain radii, m.
    geometry : HopperGeometry
        The cone, the orifice and the grain sizes.
    rule : str
        ``"uniform"`` or ``"lowest"`` (the keys of :data:`REINSERTION_CANDIDATES`).
    rng : numpy.random.Generator
        The source of the random positions (advanced; the same state gives the same result).

    Returns
    -------
    index : (K,) int ndarray
        The grains to move: those with ``z < z_orifice - 2 R``, in increasing order.
    new_position : (K, 3) float ndarray
        Their new centres, m, in the order of ``index`` (``(0, 3)`` when none moves).

    Raises
    ------
    ReinsertionError
        A grain found no free place in :data:`MAX_ATTEMPTS` draws.
    KeyError
        ``rule`` is not a reinsertion rule.
    """
    x = position
    rad = radius
    g = geometry
    ncand = REINSERTION_CANDIDATES[rule]
    gone = np.flatnonzero(x[:, 2] < g.z_orifice - 2.0 * g.radius)
    if gone.size == 0:
        return gone, np.empty((0, 3))
    stay = np.ones(len(x), dtype=bool)
    stay[gone] = False
    bed = x[stay & (x[:, 2] >= g.z_orifice)]
    top = float(bed[:, 2].max()) if len(bed) else g.z_orifice
    tree = cKDTree(x[stay]) if stay.any() else None
    tree2d = cKDTree(bed[:, :2]) if len(bed) else None
    rmax = g.r_max
    placed = np.empty((0, 3))
    for i in gone:
        for _attempt in range(MAX_ATTEMPTS):
            z_ref = min(top, g.height - 3 * rmax)
            r_allowed = max(float(g.inner_radius(z_ref)), 0.0)
            rr = r_allowed * np.sqrt(rng.uniform(size=ncand))
            th = rng.uniform(0, 2 * np.pi, ncand)
            cand = np.stack([rr * np.cos(th), rr * np.sin(th)], axis=1)
            z_loc = np.full(ncand, g.z_orifice)
            if tree2d is not None:
                for c, near in enumerate(tree2d.query_ball_point(cand, 2.0 * rmax)):
                    if near:
                        z_loc[c] = bed[near, 2].max()
            if len(placed):
                d2 = ((placed[None, :, :2] - cand[:, None, :]) ** 2).sum(axis=2)
                close = d2 < (2.0 * rmax) ** 2
                z_loc = np.maximum(z_loc, np.where(close, placed[None, :, 2], -np.inf)
                                   .max(axis=1))
            # a candidate is usable if the grain fits inside the cone at its height
            pz = z_loc + 2.05 * rmax
            usable = (pz <= g.height - rmax) & (g.inner_radius(pz) >= rr)
            if not usable.any():
                continue
            best = int(np.argmin(np.where(usable, z_loc, np.inf)))
            p = np.array([cand[best, 0], cand[best, 1], pz[best]])
            if tree is not None and tree.query_ball_point(p, rad[i] + rmax * 1.001):
                continue
            if len(placed) and np.min(((placed - p) ** 2).sum(axis=1)) < (
                    rad[i] + rmax * 1.001) ** 2:
                continue
            placed = np.vstack([placed, p])
            break
        else:
            raise ReinsertionError(int(i), top, g.height, len(x))
    return gone, placed


def parking_slots(n: int, geometry: HopperGeometry) -> np.ndarray:
    """Where a draining run (``reinsertion = "off"``) keeps its discharged grains: one slot per
    grain, a cubic lattice of spacing :data:`PARKING_SPACING` R_max beside the vessel, its
    top layer 4 R_max below the orifice plane and its near side 4 R_max beyond the vessel's
    widest radius (the cone's top, or the silo's cylinder).

    A grain more than 2R below the orifice is put back in its slot at rest every reinsertion
    interval; all parked grains start each interval at rest together and fall alike, so they
    never touch one another, the walls (all above the orifice plane) or the grains still
    falling out of the orifice, which reach at most one interval's fall below it before they
    are parked. They stay below the orifice plane: discharged, outside every bin.

    Parameters
    ----------
    n : int
        Number of grains (slots), >= 1.
    geometry : HopperGeometry
        The vessel and the grain sizes.

    Returns
    -------
    ndarray, shape (n, 3)
        Slot centres, m, in grain order.
    """
    if n < 1:
        raise ValueError(f"n: expected >= 1 grains, got {n!r}")
    g = geometry
    widest = (g.silo_radius if math.isfinite(g.silo_radius)
              else g.height / g.tan_alpha)
    step = PARKING_SPACING * g.r_max
    side = int(math.ceil(n ** (1.0 / 3.0) - 1e-9))
    while side ** 3 < n:
        side += 1
    i = np.arange(n)
    ix, iy, iz = i % side, (i // side) % side, i // (side * side)
    x0 = widest + 4.0 * g.r_max
    return np.stack([x0 + step * ix, step * (iy - 0.5 * (side - 1)),
                     g.z_orifice - 4.0 * g.r_max - step * iz], axis=1)

