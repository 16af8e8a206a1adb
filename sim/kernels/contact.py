"""Stateless contact-law kernels: one expression per model, shared by every caller.

Conventions (shared by grain–grain and grain–wall contacts)
-----------------------------------------------------------
* ``n`` is the unit normal pointing from the partner (grain j, or the wall) to grain i.
* ``xi`` is the overlap, m (``xi = R_i + R_j - |x_i - x_j|`` or ``R_i - dist(x_i, wall)``).
* ``vc`` is the velocity of grain i's surface relative to the partner's surface at the contact
  point, m s-1: ``vc = v_i - v_j - (a_i w_i + a_j w_j) x n`` with the lever arms a (m) from the
  centres to the contact point (wall: ``v_j = w_j = 0``); see :mod:`sim.kernels.forces`.
  Its tangential part is ``v_t = vc - n (n . vc) = v_r - n (n . v_r) - (a_i w_i + a_j w_j) x n``
  with ``v_r = v_i - v_j`` (the rotation's part is tangential already), and its normal part
  ``n . vc = n . v_r = -dxi/dt``.
* The forces returned act on grain i; the partner gets the opposite force.

Model index of the parameter array ``mp`` (see :meth:`sim.ContactModel.as_array`):
``[E_eff_pair, E_eff_wall, A, kt, gamma_t, mu_s, mu_d, max_overlap,`` (grain–grain, shared)
``A_w, kt_w, gamma_t_w, mu_s_w, mu_d_w, decay_w, dt_w,`` (grain–wall: the law's parameters, then
the wall spring's memory per step: ``zeta <- decay_w zeta + v_t dt_w``; 1 and dt for the paper's
law) ``split,`` (1 with the "implicit" integrator: the force kernels apply only the elastic
part of the normal force and :mod:`sim.kernels.dissipation` solves the dashpot implicitly; 0 for
the explicit schemes) ``rule, rule_w, regime, slip_length_w]`` (the readings of the paper's
tangential law, all 0, 0, 0, inf for the default: the spring rule of grain–grain and
grain–wall contacts, ``SPRING_PLANE``, ``SPRING_SLIP_LINE`` or ``SPRING_SLIP_ALIGNED``; the
regime logic, ``REGIME_HYSTERETIC`` or ``REGIME_EQ6``; the slip length in m after which a
grain–wall spring is forgotten, see :func:`wall_spring_path`).
"""
from __future__ import annotations

import math

from numba import njit

(MP_E_PAIR, MP_E_WALL, MP_A, MP_KT, MP_GT, MP_MUS, MP_MUD, MP_MAXOV,
 MP_W_A, MP_W_KT, MP_W_GT, MP_W_MUS, MP_W_MUD, MP_W_DECAY, MP_W_DT, MP_SPLIT,
 MP_RULE, MP_W_RULE, MP_REGIME, MP_W_SLIP) = range(20)
MP_SIZE = 20

#: spring rules (``mp[MP_RULE]``, ``mp[MP_W_RULE]``; :func:`tangential_force`): the spring
#: turned into the tangent plane (the default), kept along the slip line, or aligned with
#: the slip
SPRING_PLANE = 0
SPRING_SLIP_LINE = 1
SPRING_SLIP_ALIGNED = 2
#: their names in a study file (``[contact] spring``, ``[wall] spring``), by code
SPRING_RULES = ("plane", "slip_line", "slip_aligned")
#: regime logic (``mp[MP_REGIME]``): hysteretic (a sliding contact is tested against mu_d,
#: the default) or the paper's eq. 6 as printed (every contact tested against mu_s)
REGIME_HYSTERETIC = 0
REGIME_EQ6 = 1
REGIMES = ("hysteretic", "eq6")

#: fast-math flags of the kernels that evaluate these laws (:mod:`sim.kernels.forces`,
#: :mod:`sim.kernels.dissipation`): no 'nnan'/'ninf', so the NaN guards stay exact
FASTMATH = {'nsz', 'arcp', 'contract', 'afn', 'reassoc'}

#: largest e = (z.n)^2/|z|^2 for which the spring's rotation uses its series
#: (:func:`tangential_force`; remainder 5e^3/16 < 4e-16)
ROTATION_SERIES_MAX = 1e-5

#: contact-slot state codes (int8)
NO_CONTACT = 0
STICKING = 1
SLIDING = 2


@njit(cache=True, inline="always")
def _viscoelastic_hertz(k, xi, xi_dot, A):
    """``f_n = max(0, k (xi + A dxi/dt))``, N, with ``k = E_eff sqrt(R_eff xi)`` in N m-1: the
    paper's law (eqs. 2–3), once for :func:`normal_force` and :func:`split_normal_force`."""
    f = k * (xi + A * xi_dot)
    return f if f > 0.0 else 0.0


@njit(cache=True, inline="always")
def normal_force(E_eff, R_eff, xi, xi_dot, A):
    """Viscoelastic Hertz normal force magnitude (paper eqs. 2–3), N.

    ``f_n = max(0, E_eff * sqrt(R_eff * xi) * (xi + A * dxi/dt))``

    (``sqrt(R_eff) sqrt(xi)`` taken as one square root.) Parameters: E_eff in Pa, R_eff in m,
    xi in m (> 0), xi_dot in m s-1, A in s.
    """
    return _viscoelastic_hertz(E_eff * math.sqrt(R_eff * xi), xi, xi_dot, A)


@njit(cache=True, inline="always")
def dashpot_impulse(u_free, c, f_el, m_eff, dt):
    """The normal dashpot's impulse on grain i over one step, backward Euler, N s.

    The paper's law ``f_n = max(0, f_el - c u)`` (eqs. 2–3; ``u = (v_i - v_j) . n`` the
    separation speed, ``u = -dxi/dt``; ``f_el = E_eff sqrt(R_eff) xi^(3/2)``,
    ``c = E_eff sqrt(R_eff) A sqrt(xi)``) splits into the elastic push, applied explicitly, and
    the dashpot, taken at the end-of-step velocity: with ``u_free`` the separation speed that
    the contact would have without its own dashpot impulse ``lam``,
    ``u_new = u_free + lam/m_eff`` and ``lam = -dt c u_new``, so ::

        lam = -dt c u_free / (1 + dt c/m_eff),    clamped to lam >= -dt f_el

    (the clamp f_n >= 0: the dashpot may not pull harder than the spring pushes). The factor
    ``1/(1 + dt c/m_eff)`` lies in (0, 1] for any dt, and a constant push f creeps at the exact
    terminal speed f/c: no step limit from the dashpot.

    Parameters: u_free in m s-1, c in kg s-1 (>= 0), f_el in N (>= 0), m_eff in kg, dt in s.
    """
    lam = -dt * c * u_free / (1.0 + dt * c / m_eff)
    low = -dt * f_el
    return lam if lam > low else low


@njit(cache=True, inline="always")
def split_normal_force(E_eff, R_eff, xi, xi_dot, A):
    """Normal forces of the "implicit" integrator: ``(f_el, f_n, c)``, N, N and kg s-1.

    ``f_el = E_eff sqrt(R_eff xi) xi`` is the elastic part, applied by the force kernel; the
    dashpots ``c = E_eff sqrt(R_eff xi) A`` are solved afterwards by
    :mod:`sim.kernels.dissipation`. ``f_n`` is the paper's law (:func:`normal_force`) at the
    current rate ``xi_dot`` — the velocities of the last dashpot solve — and sets the Coulomb
    limit ``mu f_n`` of the tangential force: where the dashpot's pull exceeds the spring's push
    (a separating contact), ``f_n = 0`` and the contact exerts no friction, as under the
    paper's law. Units as in :func:`normal_force`.
    """
    k = E_eff * math.sqrt(R_eff * xi)
    return k * xi, _viscoelastic_hertz(k, xi, xi_dot, A), k * A


@njit(cache=True, inline="always")
def wall_spring_path(path, vtx, vty, vtz, dt, slip_length):
    """The slip path of a grain–wall spring after one step, and whether the spring is forgotten.

    The option ``[wall] spring_length`` = l (m): the path ``s = integral |v_t| dt`` that the
    contact point has slid along the wall since its spring began grows by ``|v_t| dt`` each
    step; when it reaches l, the old spring is forgotten (set to zero before this step's
    increment, :func:`tangential_force`) and the path starts again, ``s <- s - l floor(s/l)``.
    A faceted wall whose spring history is kept per facet forgets it so, with l the facet's
    size. ``slip_length = inf`` never resets (the paper's law).

    Parameters: path in m, the tangential velocity v_t in m s-1, dt in s, slip_length in m.

    Returns
    -------
    (path, forget) : (float, bool)
    """
    path += math.sqrt(vtx * vtx + vty * vty + vtz * vtz) * dt
    if path >= slip_length:
        return path - slip_length * math.floor(path / slip_length), True
    return path, False


@njit(cache=True, inline="always")
def tangential_force(nx, ny, nz, vtx, vty, vtz, zx, zy, zz, state, fn, dt,
                     kt, gamma_t, mu_s, mu_d):
    """Cundall–Strack spring with history, following Luding (paper eqs. 4–6).

    The stored spring ``zeta`` is first turned into the current tangent plane (its length
    kept), then integrated with the tangential velocity ``v_t = vc - n (n . vc)`` (m s-1, the
    caller's: see the module's conventions): ``zeta <- zeta + v_t dt``. The trial force is
    ``f0 = -kt zeta - gamma_t v_t``.

    Regime logic (hysteretic, docs/physics.md): a sticking contact slips when
    ``|f0| > mu_s f_n``; a sliding contact keeps sliding while ``|f0| > mu_d f_n`` and sticks
    again otherwise. While sliding the force is ``mu_d f_n f0/|f0|`` and the spring is rescaled
    to match it, ``zeta = -(F_t + gamma_t v_t)/kt``. Re-testing a sliding contact against
    ``mu_s`` would make the force saw-tooth between mu_d and mu_s.

    Returns
    -------
    (ftx, fty, ftz, zx, zy, zz, new_state)
        The tangential force on grain i (N), the new spring (m) and the slot state.
    """
    # turn the old spring into the tangent plane, keeping its length: p = z - (z.n) n, then
    # p *= sqrt(|z|^2/|p|^2) = (1 - e)^(-1/2) with e = (z.n)^2/|z|^2
    z2 = zx * zx + zy * zy + zz * zz
    inv_z2 = 1.0 / z2 if z2 > 0.0 else 0.0       # from the stored spring alone: early
    zn = zx * nx + zy * ny + zz * nz
    px = zx - zn * nx
    py = zy - zn * ny
    pz = zz - zn * nz
    e = zn * zn * inv_z2
    if e < ROTATION_SERIES_MAX:
        # the normal turns little in a step: the series 1 + e/2 + 3e^2/8, whose remainder
        # 5e^3/16 is below round-off; no division or root after n is known
        s = 1.0 + e * (0.5 + 0.375 * e)
    else:
        p2 = px * px + py * py + pz * pz
        s = math.sqrt(z2 / p2) if p2 > 0.0 else 1.0
    px *= s
    py *= s
    pz *= s
    # integrate the spring
    px += vtx * dt
    py += vty * dt
    pz += vtz * dt
    f0x = -kt * px - gamma_t * vtx
    f0y = -kt * py - gamma_t * vty
    f0z = -kt * pz - gamma_t * vtz
    f02 = f0x * f0x + f0y * f0y + f0z * f0z
    mu_fn = (mu_d if state == SLIDING else mu_s) * fn
    if f02 > mu_fn * mu_fn:         # |f0| > mu f_n (f_n >= 0): the root only when sliding
        # dynamic regime: |F_t| = mu_d f_n along f0, spring rescaled to match it
        s = mu_d * fn / math.sqrt(f02)
        ftx = f0x * s
        fty = f0y * s
        ftz = f0z * s
        if kt > 0.0:
            px = -(ftx + gamma_t * vtx) / kt
            py = -(fty + gamma_t * vty) / kt
            pz = -(ftz + gamma_t * vtz) / kt
        else:
            px = 0.0
            py = 0.0
            pz = 0.0
        return ftx, fty, ftz, px, py, pz, SLIDING
    if kt == 0.0:
        px = 0.0
        py = 0.0
        pz = 0.0
    return f0x, f0y, f0z, px, py, pz, STICKING


@njit(cache=True, inline="always")
def _turned_into_plane(nx, ny, nz, zx, zy, zz):
    """The stored spring ``z`` (m) turned into the tangent plane of ``n``, its length kept (the
    first step of :func:`tangential_force`, written out as there)."""
    z2 = zx * zx + zy * zy + zz * zz
    inv_z2 = 1.0 / z2 if z2 > 0.0 else 0.0
    zn = zx * nx + zy * ny + zz * nz
    px = zx - zn * nx
    py = zy - zn * ny
    pz = zz - zn * nz
    e = zn * zn * inv_z2
    if e < ROTATION_SERIES_MAX:
        s = 1.0 + e * (0.5 + 0.375 * e)
    else:
        p2 = px * px + py * py + pz * pz
        s = math.sqrt(z2 / p2) if p2 > 0.0 else 1.0
    return px * s, py * s, pz * s


@njit(cache=True, fastmath=FASTMATH, error_model="numpy")
def tangential_force_rule(nx, ny, nz, vtx, vty, vtz, zx, zy, zz, state, fn, dt,
                          kt, gamma_t, mu_s, mu_d, rule, regime):
    """:func:`tangential_force` under a reading of the paper's tangential law: the spring
    ``rule`` and the ``regime`` logic (arguments as there; ``t = v_t/|v_t|``, and where
    ``v_t = 0`` every rule is the plane rule).

    Spring rules, after the spring is turned into the tangent plane (length kept):

    * ``SPRING_PLANE``: ``zeta <- zeta + v_t dt`` (the default law of :func:`tangential_force`);
    * ``SPRING_SLIP_LINE``: ``zeta <- (zeta . t) t + v_t dt``: the spring keeps only its
      component along the current slip (the paper under eq. 4: "zeta and v_t are parallel to
      each other");
    * ``SPRING_SLIP_ALIGNED``: ``zeta <- |zeta + v_t dt| t``: it keeps its length and takes the
      slip's direction.

    Regimes, with the trial force ``f0 = -kt zeta - gamma_t v_t``:

    * ``REGIME_HYSTERETIC`` (the default's): a sticking contact slips when
      ``|f0| > mu_s f_n``, a sliding one slides on while ``|f0| > mu_d f_n``;
    * ``REGIME_EQ6`` (paper eq. 6 as printed): static whenever ``|f0| <= mu_s f_n``, sliding
      otherwise, each step.

    Sliding, ``F_t = mu_d f_n f0/|f0|`` and the spring is rescaled to match it (Luding),
    ``zeta = -(F_t + gamma_t v_t)/kt``.

    A separate, not inlined kernel: the default law keeps its own compiled arithmetic (under
    fast-math flags a shared body would change it in the last bits), and only the options pay
    for a call.
    """
    px, py, pz = _turned_into_plane(nx, ny, nz, zx, zy, zz)
    v2 = vtx * vtx + vty * vty + vtz * vtz
    if rule == SPRING_PLANE or v2 == 0.0:
        px += vtx * dt
        py += vty * dt
        pz += vtz * dt
    else:
        inv = 1.0 / math.sqrt(v2)
        tx = vtx * inv
        ty = vty * inv
        tz = vtz * inv
        if rule == SPRING_SLIP_LINE:
            a = px * tx + py * ty + pz * tz
            px = a * tx + vtx * dt
            py = a * ty + vty * dt
            pz = a * tz + vtz * dt
        else:
            qx = px + vtx * dt
            qy = py + vty * dt
            qz = pz + vtz * dt
            q = math.sqrt(qx * qx + qy * qy + qz * qz)
            px = q * tx
            py = q * ty
            pz = q * tz
    f0x = -kt * px - gamma_t * vtx
    f0y = -kt * py - gamma_t * vty
    f0z = -kt * pz - gamma_t * vtz
    f02 = f0x * f0x + f0y * f0y + f0z * f0z
    mu = mu_d if (state == SLIDING and regime == REGIME_HYSTERETIC) else mu_s
    if f02 > (mu * fn) * (mu * fn):
        s = mu_d * fn / math.sqrt(f02)
        ftx = f0x * s
        fty = f0y * s
        ftz = f0z * s
        if kt > 0.0:
            return (ftx, fty, ftz, -(ftx + gamma_t * vtx) / kt, -(fty + gamma_t * vty) / kt,
                    -(ftz + gamma_t * vtz) / kt, SLIDING)
        return ftx, fty, ftz, 0.0, 0.0, 0.0, SLIDING
    if kt == 0.0:
        return f0x, f0y, f0z, 0.0, 0.0, 0.0, STICKING
    return f0x, f0y, f0z, px, py, pz, STICKING
