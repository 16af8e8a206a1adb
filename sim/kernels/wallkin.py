"""The kinematics of a grain–wall contact, written once for the force pass
(:mod:`sim.kernels.forces`) and the wall-contact diagnostic (:mod:`sim.kernels.wallstats`).

Conventions of :mod:`sim.kernels.contact`: the wall is a body at rest, ``n`` the unit normal
from the wall to the grain, the contact point on the wall surface at the lever arm ``a`` (m)
from the grain's centre (``a = R - xi = dist``, the centre's distance from the wall), so the
velocity of the grain's surface there is ``vc = v - a w x n``. Its normal part is ``n . vc =
n . v = -dxi/dt`` (``w x n`` is tangential) and its tangential part ``v_t = v - (n . v) n - a w
x n``: the velocity that drives the tangential spring (paper eq. 4).

A wall is a body at rest, but for a vertical cylinder that slides along itself:
:func:`wall_sliding` takes its velocity out of the tangential part.

The helpers are inlined into their callers (``inline="always"``), which compile them with
their own flags (the force pass's ``fastmath``): the same arithmetic, in the same order, as the
lines they replace.
"""
from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always")
def grain_motion(vel, omega, vscale, i):
    """The velocity and angular velocity of grain (slot) ``i`` in SI units.

    Parameters
    ----------
    vel, omega : (N, 3) float64
        The engine's velocity and angular-velocity columns (``grains.tq[1]``,
        ``grains.rq[1]``), in m s-1 and rad s-1 once multiplied by ``vscale``.
    vscale : float
        Their scale: 1/dt (s-1) for Gear's scaled derivatives, 1 for the other integrators.
    i : int
        The slot.

    Returns
    -------
    (vx, vy, vz, wx, wy, wz) : tuple of float
        The velocity (m s-1) and the angular velocity (rad s-1).
    """
    return (vel[i, 0] * vscale, vel[i, 1] * vscale, vel[i, 2] * vscale,
            omega[i, 0] * vscale, omega[i, 1] * vscale, omega[i, 2] * vscale)


@njit(cache=True, inline="always")
def wall_contact_velocity(vx, vy, vz, wx, wy, wz, nx, ny, nz, a):
    """The normal and tangential parts of a grain's velocity at its contact point with a wall.

    Parameters
    ----------
    vx, vy, vz : float
        The grain's velocity, m s-1.
    wx, wy, wz : float
        Its angular velocity, rad s-1.
    nx, ny, nz : float
        The unit normal from the wall to the grain's centre, 1.
    a : float
        The lever arm from the centre to the contact point on the wall, m (the centre's
        distance from the wall, ``R - xi``).

    Returns
    -------
    (vn, vtx, vty, vtz) : tuple of float
        ``vn = n . v`` (m s-1; the overlap rate is ``dxi/dt = -vn``) and the tangential
        velocity ``v_t = v - vn n - a w x n`` of the contact point (m s-1).
    """
    vn = vx * nx + vy * ny + vz * nz
    vtx = vx - vn * nx - a * (wy * nz - wz * ny)
    vty = vy - vn * ny - a * (wz * nx - wx * nz)
    vtz = vz - vn * nz - a * (wx * ny - wy * nx)
    return vn, vtx, vty, vtz


@njit(cache=True, inline="always")
def wall_sliding(vtz, wall_vz):
    """The tangential velocity's z part relative to a wall that slides along z at ``wall_vz``
    (m s-1, ``wpar[w, 7]``; only a vertical cylinder, whose normals are horizontal, so that
    the whole of its velocity is tangential): ``vtz - wall_vz``. A wall at rest keeps ``vtz``
    untouched, bit for bit (no subtraction for the compiler to fuse into ``vtz``'s own)."""
    if wall_vz != 0.0:
        return vtz - wall_vz
    return vtz
