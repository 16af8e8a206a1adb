"""On-line binning of grain velocities in the local spherical frame (kernels).

Frame (vertex at the origin, z up): rho = |x|, polar angle phi from +z, azimuth theta;
``e_rho = x/rho``, ``e_phi = (cos phi cos theta, cos phi sin theta, -sin phi)``,
``e_theta = (-sin theta, cos theta, 0)``. Components are stored in the order (rho, phi, theta).

Bands (grains inside the hopper, z >= z_o):

* centre band: cylindrical radius ``r < band_width``;
* wall band: distance to the cone wall, measured normal to it,
  ``(z / tan(alpha) - r) sin(alpha) < band_width``.

Both are binned along rho with uniform bins ``[0, drho, 2 drho, ...)``; the meridional field is
binned on a uniform (r, z) grid of cell ``cell`` from (0, 0), and the paper's field on a uniform
(rho, phi) grid: the same rho bins and ``NPHI`` polar-angle columns ``[0, dphi, 2 dphi, ...)``
from the axis to the wall (``dphi = phi_w / NPHI``, ``phi_w = 90 deg - alpha``; column 0 is the
axis column, column NPHI - 1 the wall column). Grains outside the ranges are skipped. Sums (not
means) are accumulated, so windows, replicas and runs recombine exactly; the speed sums
``sum |v|`` make the mean speed exact, next to the modulus of the mean velocity.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit


class VelocityAccumulators(NamedTuple):
    """The binned velocity sums and counts of one run, in the order of the 13 accumulator
    arguments of :func:`accumulate_sample` (pass ``*acc``); the field names are those of
    :class:`sim.hopper.HopperResult` and of the task files.

    Shapes: B time blocks, NRHO rho bins, NR x NZ field cells, NPHI polar-angle columns,
    3 components (rho, phi, theta).

    Fields
    ------
    center_n, wall_n : (B, NRHO) float64
        Grain-samples in the centre and the wall band, 1.
    center_sum_v, wall_sum_v : (B, NRHO, 3) float64
        Sums of the velocity components, m s-1.
    center_sum_v2, wall_sum_v2 : (B, NRHO, 3) float64
        Sums of the squared velocity components, m2 s-2.
    center_sum_speed, wall_sum_speed : (B, NRHO) float64
        Sums of the speeds |v|, m s-1.
    field_n : (B, NR, NZ) float64; field_sum_v : (B, NR, NZ, 3) float64
        Samples and velocity sums (m s-1) per meridional (r, z) cell.
    grid_n : (B, NRHO, NPHI) float64; grid_sum_v : (B, NRHO, NPHI, 3) float64;
    grid_sum_speed : (B, NRHO, NPHI) float64
        Samples, velocity sums and speed sums (m s-1) per cell of the (rho, phi) grid.
    """

    center_n: np.ndarray
    center_sum_v: np.ndarray
    center_sum_v2: np.ndarray
    center_sum_speed: np.ndarray
    wall_n: np.ndarray
    wall_sum_v: np.ndarray
    wall_sum_v2: np.ndarray
    wall_sum_speed: np.ndarray
    field_n: np.ndarray
    field_sum_v: np.ndarray
    grid_n: np.ndarray
    grid_sum_v: np.ndarray
    grid_sum_speed: np.ndarray

    @classmethod
    def zeros(cls, n_blocks: int, nrho: int, nr: int, nz: int,
              nphi: int) -> "VelocityAccumulators":
        """Zeroed accumulators of ``n_blocks`` blocks, ``nrho`` rho bins, ``nr`` x ``nz``
        field cells and ``nphi`` polar-angle columns."""
        B = n_blocks
        return cls(
            center_n=np.zeros((B, nrho)), center_sum_v=np.zeros((B, nrho, 3)),
            center_sum_v2=np.zeros((B, nrho, 3)), center_sum_speed=np.zeros((B, nrho)),
            wall_n=np.zeros((B, nrho)), wall_sum_v=np.zeros((B, nrho, 3)),
            wall_sum_v2=np.zeros((B, nrho, 3)), wall_sum_speed=np.zeros((B, nrho)),
            field_n=np.zeros((B, nr, nz)), field_sum_v=np.zeros((B, nr, nz, 3)),
            grid_n=np.zeros((B, nrho, nphi)), grid_sum_v=np.zeros((B, nrho, nphi, 3)),
            grid_sum_speed=np.zeros((B, nrho, nphi)))


class WallContactAccumulators(NamedTuple):
    """The grain–cone contacts of one run binned along rho, in the order of the 4 accumulator
    arguments of :func:`accumulate_wall_contacts` (pass ``*acc``); field names as in
    :class:`sim.hopper.HopperResult`. Each (B, NRHO) float64.

    Fields
    ------
    wallc_n : contacts, 1
    wallc_sum_ratio : sums of the mobilised friction |F_t|/f_n, 1
    wallc_sliding : sliding contacts, 1
    wallc_sum_fn : sums of the normal forces f_n, N
    """

    wallc_n: np.ndarray
    wallc_sum_ratio: np.ndarray
    wallc_sliding: np.ndarray
    wallc_sum_fn: np.ndarray

    @classmethod
    def zeros(cls, n_blocks: int, nrho: int) -> "WallContactAccumulators":
        """Zeroed accumulators of ``n_blocks`` blocks and ``nrho`` rho bins."""
        return cls(*(np.zeros((n_blocks, nrho)) for _ in cls._fields))


@njit(cache=True, inline="always")
def spherical_components(x, y, z, vx, vy, vz):
    """(rho, v_rho, v_phi, v_theta, r) of one grain, m and m s-1."""
    r = math.sqrt(x * x + y * y)
    rho = math.sqrt(r * r + z * z)
    if r > 0.0:
        ct = x / r
        st = y / r
    else:
        ct = 1.0
        st = 0.0
    if rho > 0.0:
        cp = z / rho
        sp = r / rho
        v_rho = (vx * x + vy * y + vz * z) / rho
    else:
        cp = 1.0
        sp = 0.0
        v_rho = vz
    v_phi = cp * ct * vx + cp * st * vy - sp * vz
    v_theta = -st * vx + ct * vy
    return rho, v_rho, v_phi, v_theta, r


@njit(cache=True, inline="always")
def _add_sample(n, sv, sv2, ss, block, k, v0, v1, v2, speed):
    """One grain-sample into bin k of a band: count, component sums, squared sums, speed."""
    n[block, k] += 1.0
    sv[block, k, 0] += v0
    sv[block, k, 1] += v1
    sv[block, k, 2] += v2
    sv2[block, k, 0] += v0 * v0
    sv2[block, k, 1] += v1 * v1
    sv2[block, k, 2] += v2 * v2
    ss[block, k] += speed


@njit(cache=True, inline="always")
def _add_cells(grid_n, grid_sv, grid_ss, field_n, field_sv, block, k, m, a, b, v0, v1, v2,
               speed):
    """One grain-sample into cell (k, m) of the profile grid (when ``k >= 0``) and cell
    (a, b) of the meridional field (when inside it): counts, component sums, speeds."""
    if k >= 0:
        grid_n[block, k, m] += 1.0
        grid_sv[block, k, m, 0] += v0
        grid_sv[block, k, m, 1] += v1
        grid_sv[block, k, m, 2] += v2
        grid_ss[block, k, m] += speed
    if a < field_n.shape[1] and b < field_n.shape[2]:
        field_n[block, a, b] += 1.0
        field_sv[block, a, b, 0] += v0
        field_sv[block, a, b, 1] += v1
        field_sv[block, a, b, 2] += v2


@njit(cache=True)
def accumulate_sample(pos, vel, block, z_o, tan_alpha, band_width, drho, cell, dphi,
                      center_n, center_sv, center_sv2, center_ss, wall_n, wall_sv, wall_sv2,
                      wall_ss, field_n, field_sv, grid_n, grid_sv, grid_ss):
    """Add one snapshot to the accumulators of time block ``block``.

    Parameters
    ----------
    pos, vel : (N, 3) float64
        Positions (m, vertex at the origin) and velocities (m s-1).
    block : int
        Time block of the averaging window this snapshot belongs to.
    z_o : float
        Orifice plane height, m; grains below it are not binned.
    tan_alpha : float
        Tangent of the wall angle from the horizontal.
    band_width, drho, cell : float
        Band width, radial bin width and field cell side, m.
    dphi : float
        Polar-angle width of the (rho, phi) grid's columns, rad.
    center_n, center_ss, wall_n, wall_ss : (B, NRHO) float64; center_sv, center_sv2, wall_sv,
        wall_sv2 : (B, NRHO, 3); field_n : (B, NR, NZ); field_sv : (B, NR, NZ, 3);
        grid_n, grid_ss : (B, NRHO, NPHI); grid_sv : (B, NRHO, NPHI, 3)
        Accumulated counts (1), sums of components (m s-1), sums of squared components
        (m2 s-2) and sums of speeds (m s-1).
    """
    n = pos.shape[0]
    nrho = center_n.shape[1]
    nphi = grid_n.shape[2]
    sin_a = tan_alpha / math.sqrt(1.0 + tan_alpha * tan_alpha)
    for i in range(n):
        x = pos[i, 0]
        y = pos[i, 1]
        z = pos[i, 2]
        if z < z_o:
            continue
        rho, v0, v1, v2, r = spherical_components(x, y, z, vel[i, 0], vel[i, 1], vel[i, 2])
        wall_dist = (z / tan_alpha - r) * sin_a
        if wall_dist < 0.0:
            continue
        speed = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        k = int(rho / drho)
        if k < nrho:
            if r < band_width:
                _add_sample(center_n, center_sv, center_sv2, center_ss, block, k, v0, v1, v2,
                            speed)
            if wall_dist < band_width:
                _add_sample(wall_n, wall_sv, wall_sv2, wall_ss, block, k, v0, v1, v2, speed)
            # (rho, phi) grid: phi = atan2(r, z) in [0, phi_w]; centres never pass the wall
            m = min(int(math.atan2(r, z) / dphi), nphi - 1)
        else:
            k = m = -1
        _add_cells(grid_n, grid_sv, grid_ss, field_n, field_sv, block, k, m, int(r / cell),
                   int(z / cell), v0, v1, v2, speed)


#: the coordinate :func:`accumulate_wall_contacts` bins along: a cone's distance rho from its
#: vertex, or a silo's height above the orifice plane
ALONG_RHO = 0
ALONG_HEIGHT = 1


@njit(cache=True)
def accumulate_wall_contacts(pos, fn, ft, sliding, block, along, z_o, dbin, wc_n, wc_ratio,
                             wc_slide, wc_fn):
    """Add one snapshot of the grain–wall contacts, binned along the profile coordinate: a
    cone's rho = |x| (``along`` = :data:`ALONG_RHO`, the cone's vertex at the origin) or a
    silo's height h = z - z_o above the orifice plane (:data:`ALONG_HEIGHT`; grains below the
    plane are left out). For a silo, ``fn``, ``ft``, ``sliding`` are each grain's contact with
    one piece of the side wall: call it once per piece (the bottom's cone, the cylinder), so
    that a grain at the edge touching both adds two contacts.

    Parameters
    ----------
    pos : (N, 3) float64
        Grain centres, m.
    fn, ft : (N,) float64
        Normal force and tangential force magnitude of each grain's contact with the wall, N
        (fn = 0: no contact).
    sliding : (N,) bool
        The contact slides (dynamic regime).
    block : int
        Time block of the averaging window.
    along : int
        :data:`ALONG_RHO` or :data:`ALONG_HEIGHT`.
    z_o : float
        Height of the orifice plane, m (:data:`ALONG_HEIGHT` only).
    dbin : float
        Bin width along the coordinate, m.
    wc_n, wc_ratio, wc_slide, wc_fn : (B, NBIN) float64
        Contacts, sums of the mobilised friction |F_t|/f_n, sliding contacts and sums of f_n (N).
    """
    nbin = wc_n.shape[1]
    for i in range(pos.shape[0]):
        if fn[i] <= 0.0:
            continue
        if along == ALONG_HEIGHT:
            h = pos[i, 2] - z_o
            if h < 0.0:
                continue
            k = int(h / dbin)
        else:
            x = pos[i, 0]
            y = pos[i, 1]
            z = pos[i, 2]
            k = int(math.sqrt(x * x + y * y + z * z) / dbin)
        if k >= nbin:
            continue
        wc_n[block, k] += 1.0
        wc_ratio[block, k] += ft[i] / fn[i]
        wc_fn[block, k] += fn[i]
        if sliding[i]:
            wc_slide[block, k] += 1.0
