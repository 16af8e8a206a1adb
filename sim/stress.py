"""The stress of a granular bed from its contact forces, by height (Love–Weber), in the
cylindrical frame of an axisymmetric vessel. Pure numpy: the engine's contact forces come from
:meth:`sim.Simulation.pair_forces` and :meth:`sim.Simulation.wall_forces`.

For the grains in a volume V the mean stress, compression positive, is

    sigma_ab = (1/V) sum_c F_a l_b,

the sum over the contacts c inside V of the contact force F on a grain i times the branch
vector l from what pushes on it to its centre: ``l = x_i - x_j`` for a grain–grain contact (F
the force of j on i) and ``l = x_i - x_c`` for a grain–wall contact at the point x_c (F the
wall's force on i). A contact belongs to the height bin of its contact point. The tensor is
symmetrised (its antisymmetric part is the net torque on the grains, zero at rest) and turned
into the cylindrical frame at each contact point: e_z up, e_r outward from the axis, e_theta
= e_z x e_r. Weights play no part: the formula is the grains' virial of their contact
forces, and for grains at rest it is the stress that the slab of material carries.

A check with an exact answer (``tests/test_stress.py``): in a column of grains at rest on a
frictionless floor the force at each contact is the weight of the grains above it, and the
mean sigma_zz of a bin that holds m contacts spaced 2R apart is the weight above the bin's
middle over the cross-section, rho_b g d.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: the components stored by :func:`contact_stress_profile`, in this order
STRESS_COMPONENTS = ("zz", "rr", "tt", "rz")


class StressProfile(NamedTuple):
    """The mean contact stress per height bin (:func:`contact_stress_profile`).

    ``stress`` (NZ, 4) Pa: the components :data:`STRESS_COMPONENTS` (sigma_zz, sigma_rr,
    sigma_theta_theta, sigma_rz), compression positive; ``contacts`` (NZ,) int: the contacts
    whose points lie in each bin.
    """
    stress: np.ndarray
    contacts: np.ndarray


def _vectors(name: str, a, n: int | None = None) -> np.ndarray:
    v = np.asarray(a, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"{name}: expected shape (P, 3), got {v.shape}")
    if n is not None and v.shape[0] != n:
        raise ValueError(f"{name}: expected {n} rows, got {v.shape[0]}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: expected finite values")
    return v


def contact_stress_profile(force, branch, point, z_edges, volume) -> StressProfile:
    """Bin the contacts' virial ``F (x) l`` by the height of their contact points.

    Parameters
    ----------
    force : ndarray, shape (P, 3)
        Contact force on the grain (N).
    branch : ndarray, shape (P, 3)
        Branch vector to that grain's centre (m): ``x_i - x_j`` for a grain–grain contact,
        ``x_i - x_c`` for a grain–wall one.
    point : ndarray, shape (P, 3)
        Contact point (m); its z picks the bin, its (x, y) the cylindrical frame (a point on
        the axis takes e_r = e_x).
    z_edges : ndarray, shape (NZ + 1,)
        Bin edges in the frame of ``point``'s z (m), strictly increasing; the last bin
        includes its top edge, contacts outside are left out.
    volume : ndarray, shape (NZ,)
        Volume of each bin (m^3), > 0: the vessel's cross-section integrated over the bin.

    Returns
    -------
    StressProfile
        The mean stress per bin (Pa) and the contacts counted.
    """
    f = _vectors("force", force)
    n = f.shape[0]
    lv = _vectors("branch", branch, n)
    x = _vectors("point", point, n)
    e = np.asarray(z_edges, dtype=float)
    if e.ndim != 1 or e.size < 2 or not np.all(np.isfinite(e)) or np.any(np.diff(e) <= 0):
        raise ValueError("z_edges: expected at least 2 finite, strictly increasing edges")
    vol = np.asarray(volume, dtype=float)
    if vol.shape != (e.size - 1,) or not np.all(np.isfinite(vol) & (vol > 0)):
        raise ValueError(f"volume: expected {e.size - 1} finite values > 0")
    r = np.hypot(x[:, 0], x[:, 1])
    on_axis = r == 0.0
    er = np.zeros((n, 3))
    er[:, 0] = np.where(on_axis, 1.0, x[:, 0] / np.where(on_axis, 1.0, r))
    er[:, 1] = np.where(on_axis, 0.0, x[:, 1] / np.where(on_axis, 1.0, r))
    et = np.stack([-er[:, 1], er[:, 0], np.zeros(n)], axis=1)   # e_z x e_r
    fz, lz = f[:, 2], lv[:, 2]
    fr, lr = np.sum(f * er, axis=1), np.sum(lv * er, axis=1)
    ft, lt = np.sum(f * et, axis=1), np.sum(lv * et, axis=1)
    parts = np.stack([fz * lz, fr * lr, ft * lt, 0.5 * (fr * lz + fz * lr)], axis=1)
    k = np.searchsorted(e, x[:, 2], side="right") - 1
    k[x[:, 2] == e[-1]] = e.size - 2
    inside = (k >= 0) & (k < e.size - 1)
    nz = e.size - 1
    sums = np.zeros((nz, len(STRESS_COMPONENTS)))
    np.add.at(sums, k[inside], parts[inside])
    contacts = np.bincount(k[inside], minlength=nz)
    return StressProfile(sums / vol[:, None], contacts)


def slice_volumes(z_edges, wall_radius, intervals: int = 32) -> np.ndarray:
    """Volume of each height bin of an axisymmetric vessel, pi int r_w(z)^2 dz (m^3).

    Parameters
    ----------
    z_edges : ndarray, shape (NZ + 1,)
        Bin edges (m), strictly increasing.
    wall_radius : callable
        r_w(z) (m) for an array of z (m): the vessel's radius at that height.
    intervals : int
        Even number of Simpson intervals per bin: exact for a cone's and a cylinder's r_w^2
        (quadratic and constant in z); the one bin where a silo's bottom meets its cylinder
        is within about 1e-4 of its volume.

    Returns
    -------
    ndarray, shape (NZ,)
    """
    e = np.asarray(z_edges, dtype=float)
    if e.ndim != 1 or e.size < 2 or np.any(np.diff(e) <= 0):
        raise ValueError("z_edges: expected at least 2 strictly increasing edges")
    if intervals < 2 or intervals % 2:
        raise ValueError(f"intervals: expected an even number >= 2, got {intervals!r}")
    u = np.linspace(0.0, 1.0, intervals + 1)
    w = np.ones(intervals + 1)
    w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    z = e[:-1, None] + np.diff(e)[:, None] * u[None, :]
    r = np.asarray(wall_radius(z.ravel()), dtype=float).reshape(z.shape)
    return np.pi * (r * r) @ w / (3.0 * intervals) * np.diff(e)
