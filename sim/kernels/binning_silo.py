"""On-line binning of grain velocities in a silo (kernels): the profiles along the height.

A silo (``shape = "silo"``) is a vertical cylinder of radius ``R_s`` over a conical bottom of
angle alpha from the horizontal (alpha = 0: the flat bottom) that ends at the orifice plane
``z = z_o``; the vertex of the bottom's cone is the origin, as for the hopper. The side wall's
radius at height z is ``r_w(z) = min(z / tan(alpha), R_s)`` (``R_s`` for the flat bottom).

The accumulators are those of :mod:`sim.kernels.binning` (the same
:class:`~sim.kernels.binning.VelocityAccumulators`), with two changes of coordinate:

* the profile coordinate is the height above the orifice plane, ``h = z - z_o``, in uniform
  bins ``[0, dh, 2 dh, ...)`` (the cone's is rho, the distance from the vertex);
* the paper's grid becomes a (h, r / r_w(h)) grid: ``NCOL`` columns of equal fractions of the
  side wall's radius at that height (column 0 the axis column, column NCOL - 1 the wall
  column, which follows the wall: the cone, then the cylinder).

Bands: the centre band is ``r < band_width``; the wall band is the distance to the side wall
below ``band_width``, ``min((z / tan(alpha) - r) sin(alpha), R_s - r)`` (the distance to the
nearer face; the silo's interior is convex, so this is the distance to the wall). Velocity
components are in the cylindrical frame, in the order (z, r, theta): ``e_z`` up, ``e_r``
outward, ``e_theta`` azimuthal. Sums, not means, as for the cone.
"""
from __future__ import annotations

import math

from numba import njit

from .binning import _add_cells, _add_sample


@njit(cache=True, inline="always")
def side_wall_distance(r, z, tan_alpha, sin_alpha, r_silo):
    """Distance (m) from a point at cylindrical radius ``r`` and height ``z`` (m) to the side
    wall of the silo (the bottom's cone, then the cylinder); negative outside."""
    d = r_silo - r
    if tan_alpha > 0.0:
        dc = (z / tan_alpha - r) * sin_alpha
        if dc < d:
            d = dc
    return d


@njit(cache=True, inline="always")
def side_wall_radius(z, tan_alpha, r_silo):
    """Radius of the side wall at height ``z``, m: ``min(z / tan(alpha), R_s)``."""
    if tan_alpha > 0.0:
        rc = z / tan_alpha
        if rc < r_silo:
            return rc
    return r_silo


@njit(cache=True)
def accumulate_sample_silo(pos, vel, block, z_o, tan_alpha, r_silo, band_width, dh, cell,
                           center_n, center_sv, center_sv2, center_ss, wall_n, wall_sv,
                           wall_sv2, wall_ss, field_n, field_sv, grid_n, grid_sv, grid_ss):
    """Add one snapshot of a silo to the accumulators of time block ``block``.

    Parameters
    ----------
    pos, vel : (N, 3) float64
        Positions (m, the bottom cone's vertex at the origin) and velocities (m s-1).
    block : int
        Time block of the averaging window this snapshot belongs to.
    z_o : float
        Orifice plane height, m; grains below it are not binned.
    tan_alpha : float
        Tangent of the bottom's angle from the horizontal (0: flat bottom).
    r_silo : float
        Radius of the cylinder, m.
    band_width, dh, cell : float
        Band width, height bin width and field cell side, m.
    center_n, ..., grid_ss
        As :func:`sim.kernels.binning.accumulate_sample`, with the height bins in place of
        the rho bins and the wall-radius fractions in place of the polar-angle columns;
        components (z, r, theta).
    """
    n = pos.shape[0]
    nh = center_n.shape[1]
    ncol = grid_n.shape[2]
    sin_a = tan_alpha / math.sqrt(1.0 + tan_alpha * tan_alpha)
    for i in range(n):
        x = pos[i, 0]
        y = pos[i, 1]
        z = pos[i, 2]
        if z < z_o:
            continue
        r = math.sqrt(x * x + y * y)
        if r > 0.0:
            ct = x / r
            st = y / r
        else:
            ct = 1.0
            st = 0.0
        v0 = vel[i, 2]
        v1 = ct * vel[i, 0] + st * vel[i, 1]
        v2 = -st * vel[i, 0] + ct * vel[i, 1]
        wall_dist = side_wall_distance(r, z, tan_alpha, sin_a, r_silo)
        if wall_dist < 0.0:
            continue
        speed = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        k = int((z - z_o) / dh)
        if k < nh:
            if r < band_width:
                _add_sample(center_n, center_sv, center_sv2, center_ss, block, k, v0, v1, v2,
                            speed)
            if wall_dist < band_width:
                _add_sample(wall_n, wall_sv, wall_sv2, wall_ss, block, k, v0, v1, v2, speed)
            m = min(int(ncol * r / side_wall_radius(z, tan_alpha, r_silo)), ncol - 1)
        else:
            k = m = -1
        _add_cells(grid_n, grid_sv, grid_ss, field_n, field_sv, block, k, m, int(r / cell),
                   int(z / cell), v0, v1, v2, speed)
