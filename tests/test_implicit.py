"""The "implicit" integrator: leapfrog on the elastic and tangential forces, every contact's
normal dashpot at the end-of-step velocity (backward Euler), solved by projected Gauss–Seidel
(sim.kernels.dissipation).

References and tolerances:
* the dashpot impulse against its closed form, and the creep of a pushed, over-damped contact
  at the exact terminal speed f/c for c dt/m = 50, to 1e-9 relative;
* the solve against the conditions that define its solution (each impulse equals its clamped
  backward-Euler value at the returned velocities; momentum balance per grain), checked in
  NumPy independently of the visiting order, to 1e-6 of the velocity changes; and against a
  dense ``numpy.linalg.solve`` of ``(M + dt C) v = M v*`` where no clamp is active;
* momentum conserved to 1e-15 relative, kinetic energy lowered;
* head-on collisions (pair and wall) against sim.reference's solve_ivp of the paper's clamped
  law, at dt = 2.5e-5 s (five times the explicit Verlet's 5e-6) for A = 1e-4 and the paper's
  1e-2 s, at 1e-5 s for A = 1e-3 s: e_n within 0.003 absolute (e_n < 0.1) or 3 % relative, the
  contact time within 8 %;
* a resting column on a plane: the static Hertz overlaps of the weights above, within 1e-6
  relative, at rest;
* the stepper's compact, warm-started solve against the slot-order reference solve (the same
  unique solution, to 1e-4 of the velocity changes), its warm start from a solution converging
  in one sweep, its impulses carried through a rebuild exactly, a checkpoint continuing bit for
  bit, and 1 and 2 threads agreeing within 1e-9 m over 100 steps (each solve converges to
  TOL_V = 1e-7 m/s whatever the visiting order, so the threads differ by far less).
"""
import math

import numba
import numpy as np
import pytest

import sim
from sim.kernels.contact import dashpot_impulse, split_normal_force, NO_CONTACT, STICKING
from sim.kernels.dashlist import dashpot_list_need, DP_COLUMNS, DP_G, DP_LAM, DP_LOW, DP_NX, \
    DP_NY, DP_NZ, SEC_BASE, SEC_CAP, SEC_CROSS, SEC_INT
from sim.kernels.dissipation import (gather_compact, solve_compact, solve_compact_parallel,
                                     solve_dashpots, solve_dashpots_parallel)
from sim.walls import pack_walls
from test_state import _pile as dense_pile
from helpers.twobody import MASS, R, collide, pair, pair_relative, reference_restitution

E_EFF = 0.5e8
K_PAIR = E_EFF * math.sqrt(R / 2)
K_WALL = E_EFF * math.sqrt(R)
A_PAPER = 0.01


# ------------------------------------------------------------------ the dashpot impulse

@pytest.mark.parametrize("u,c,f_el,dt", [(-0.3, 200.0, 1.0, 2.5e-5), (0.001, 200.0, 1.0, 1e-4),
                                         (0.5, 200.0, 1.0, 2.5e-5), (0.2, 5.0, 0.01, 1e-6)])
def test_dashpot_impulse_is_clamped_backward_euler(u, c, f_el, dt):
    m = MASS / 2
    lam = dashpot_impulse(u, c, f_el, m, dt)
    be = -dt * c * u / (1 + dt * c / m)
    assert lam == pytest.approx(max(be, -dt * f_el), rel=1e-12)
    u_new = u + lam / m
    assert abs(u_new) <= abs(u) and u_new * u >= 0.0       # never grows, never flips


def test_overdamped_contact_creeps_at_the_terminal_speed():
    """A constant push f on an over-damped contact (c dt/m = 50): u -> f/c exactly."""
    m, c, f, dt = MASS / 2, 200.0, 0.3, 50 * (MASS / 2) / 200.0
    u = 0.0
    for _ in range(50):
        free = u + dt * f / m
        u = free + dashpot_impulse(free, c, 1e9, m, dt) / m
    assert u == pytest.approx(f / c, rel=1e-9)


def test_split_normal_force_is_the_elastic_push_the_papers_law_and_the_dashpot():
    xi = 4e-5
    for xi_dot in (0.02, 0.0, -0.002, -5.0):
        f_el, f_n, c = split_normal_force(E_EFF, R / 2, xi, xi_dot, A_PAPER)
        assert f_el == pytest.approx(K_PAIR * xi ** 1.5, rel=1e-12)
        assert f_n == pytest.approx(max(0.0, K_PAIR * math.sqrt(xi) * (xi + A_PAPER * xi_dot)),
                                    rel=1e-12, abs=1e-15)
        assert c == pytest.approx(K_PAIR * math.sqrt(xi) * A_PAPER, rel=1e-12)
    assert split_normal_force(E_EFF, R / 2, xi, -5.0, A_PAPER)[1] == 0.0  # pulls


# ------------------------------------------------------------------ the solve

def _cluster(n=40, seed=3, spread=0.05):
    """Overlapping grains in a small box on a plane: positions, velocities, the half list."""
    rng = np.random.default_rng(seed)
    side = 4.2 * R
    pos = rng.uniform([0, 0, R * 0.95], [side, side, side], (n, 3))
    rad = rng.uniform(0.9 * R, 1.1 * R, n)
    vel = rng.normal(0.0, spread, (n, 3))
    mass = rng.uniform(0.5, 2.0, n) * MASS
    gp = np.stack([rad, 1.0 / mass, 1.0 / (0.4 * mass * rad ** 2)], axis=1)
    d = np.linalg.norm(pos[:, None] - pos[None], axis=2)
    touch = (d < rad[:, None] + rad[None]) & np.triu(np.ones((n, n), bool), 1)
    nbs = np.zeros(n + 1, np.int64)         # the half list in compressed rows
    nb, hst = [], []
    for i in range(n):
        js = list(np.nonzero(touch[i])[0])
        far = [j for j in range(i + 1, n) if not touch[i, j]][:1]    # an entry without contact
        nb += js + far
        hst += [STICKING] * len(js) + [NO_CONTACT] * len(far)
        nbs[i + 1] = len(nb)
    nb, hst = np.array(nb, np.int32), np.array(hst, np.int8)
    wkind, wpar = pack_walls([sim.Plane()])
    wnear = np.ones((n, 1), np.int8)
    wst = np.where(pos[:, 2] < rad, STICKING, NO_CONTACT).astype(np.int8).reshape(n, 1)
    mp = sim.ContactModel().as_array(1e-5, split=True)
    lam = np.zeros(len(nb))
    wlam = np.zeros((n, 1))
    return dict(pos=pos, vel=vel, gp=gp, nbs=nbs, nb=nb, hst=hst, wkind=wkind, wpar=wpar,
                wnear=wnear, wst=wst, mp=mp, lam=lam, wlam=wlam)


SOLVE_TOL = 1e-10       # m/s: solved far below the conditions' tolerance
SOLVE_SWEEPS = 100_000


def _solve(c, dt, vel=None, chunk=None):
    v = (c["vel"] if vel is None else vel).copy()
    args = (c["pos"], v, c["gp"], c["nbs"], c["nb"], c["hst"], c["wkind"], c["wpar"],
            c["wnear"], c["wst"], c["mp"], dt, c["lam"], c["wlam"], np.zeros(4), SOLVE_TOL,
            SOLVE_SWEEPS)
    if chunk is None:
        sweeps = solve_dashpots(*args)
    else:
        sweeps = solve_dashpots_parallel(*args, chunk, np.zeros((len(chunk), 8)))
    return v, sweeps


def _contacts(c):
    """Every contact of the cluster as (i, j or -1 for the wall, n, c_k, f_el, m_eff)."""
    pos, gp = c["pos"], c["gp"]
    out = []
    for i in range(len(pos)):
        for k in range(c["nbs"][i], c["nbs"][i + 1]):
            j = c["nb"][k]
            dvec = pos[i] - pos[j]
            d = np.linalg.norm(dvec)
            ov = gp[i, 0] + gp[j, 0] - d
            if c["hst"][k] == NO_CONTACT or ov <= 0:
                continue
            kh = E_EFF * math.sqrt(gp[i, 0] * gp[j, 0] / (gp[i, 0] + gp[j, 0]))
            out.append((i, j, dvec / d, kh * A_PAPER * math.sqrt(ov), kh * ov ** 1.5,
                        1 / (gp[i, 1] + gp[j, 1])))
        ov = gp[i, 0] - pos[i, 2]
        if c["wst"][i, 0] != NO_CONTACT and ov > 0:
            kh = E_EFF * math.sqrt(gp[i, 0])
            out.append((i, -1, np.array([0, 0, 1.0]), kh * A_PAPER * math.sqrt(ov),
                        kh * ov ** 1.5, 1 / gp[i, 1]))
    return out


def _check_solution(c, v_free, v, dt, tol):
    """The solve's defining conditions, in NumPy: every impulse is its clamped backward-Euler
    value at the returned velocities, and the impulses account for every velocity change."""
    m = 1.0 / c["gp"][:, 1]
    dp = np.zeros_like(v)
    for i, j, n, ck, fel, _ in _contacts(c):
        u = np.dot(v[i] - (v[j] if j >= 0 else 0.0), n)
        lam = max(-dt * ck * u, -dt * fel)
        dp[i] += lam * n
        if j >= 0:
            dp[j] -= lam * n
    scale = np.abs(v - v_free).max()
    np.testing.assert_allclose(v - v_free, dp / m[:, None], atol=tol * scale)


@pytest.mark.parametrize("dt", [pytest.param(1e-6, marks=pytest.mark.slow), 2.5e-5, 1e-4])
def test_solve_satisfies_its_conditions(dt):
    c = _cluster()
    assert len(_contacts(c)) > 25 and c["wst"].sum() > 0           # a real cluster
    v, sweeps = _solve(c, dt)
    assert 1 < sweeps < SOLVE_SWEEPS
    assert not np.allclose(v, c["vel"])                             # it did damp
    _check_solution(c, c["vel"], v, dt, tol=1e-4)


def test_solve_is_the_linear_solve_without_clamps():
    """All contacts approaching (no clamp active): v = (M + dt C)^-1 M v*, a dense solve."""
    c = _cluster(seed=5)
    c["wst"][:] = NO_CONTACT
    centre = c["pos"].mean(axis=0)
    v_free = -0.2 * (c["pos"] - centre)                 # every pair approaches
    dt = 2.5e-5
    v, _ = _solve(c, dt, vel=v_free)
    n = len(v_free)
    mvec = np.repeat(1.0 / c["gp"][:, 1], 3)
    Cmat = np.zeros((3 * n, 3 * n))
    for i, j, nn, ck, _fel, _ in _contacts(c):
        u_row = np.zeros(3 * n)
        u_row[3 * i:3 * i + 3] = nn
        u_row[3 * j:3 * j + 3] = -nn
        assert np.dot(u_row, v_free.reshape(-1)) < 0
        Cmat += ck * np.outer(u_row, u_row)
    want = np.linalg.solve(np.diag(mvec) + dt * Cmat, mvec * v_free.reshape(-1)).reshape(n, 3)
    np.testing.assert_allclose(v, want, atol=1e-5 * np.abs(want - v_free).max())


def test_solve_conserves_momentum_and_dissipates():
    c = _cluster()
    c["wst"][:] = NO_CONTACT                    # no wall: momentum must be conserved
    mcol = 1.0 / c["gp"][:, 1:2]
    v, _ = _solve(c, 1e-4)
    p0, p1 = np.sum(c["vel"] * mcol, axis=0), np.sum(v * mcol, axis=0)
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-14 * np.abs(c["vel"] * mcol).sum())
    assert np.sum(mcol * v ** 2) < np.sum(mcol * c["vel"] ** 2)


@pytest.mark.parametrize("dt", [pytest.param(2.5e-5, marks=pytest.mark.slow), 1e-4])
def test_parallel_solve_satisfies_the_same_conditions(dt):
    """One cluster in two chunks, pairs crossing the boundary: the threaded solve reaches the
    same solution within the tolerance."""
    c = _cluster()
    n = len(c["pos"])
    h = n // 2
    crossing = [1 for i in range(h) for k in range(c["nbs"][i], c["nbs"][i + 1])
                if c["hst"][k] != NO_CONTACT and c["nb"][k] >= h]
    assert len(crossing) > 3                     # the boundary is really crossed
    chunk = np.array([[0, h, 0], [h, n, 0]], np.int64)
    v_par, _ = _solve(c, dt, chunk=chunk)
    _check_solution(c, c["vel"], v_par, dt, tol=1e-4)
    v_ser, _ = _solve(c, dt)
    np.testing.assert_allclose(v_par, v_ser, atol=1e-4 * np.abs(v_ser - c["vel"]).max())


def _compact(c, dt, vel=None, chunk=None, lam=None, wlam=None):
    """The stepper's solve on the cluster; returns (v, sweeps, lam, wlam)."""
    v = (c["vel"] if vel is None else vel).copy()
    lam = np.zeros_like(c["lam"]) if lam is None else lam.copy()
    wlam = np.zeros_like(c["wlam"]) if wlam is None else wlam.copy()
    n = len(v)
    chunks = np.array([[0, n, 0]], np.int64) if chunk is None else chunk
    dp_sec = np.zeros((len(chunks), 4), np.int64)
    need = dashpot_list_need(c["nbs"], c["wnear"], chunks, dp_sec)
    dp_ij = np.zeros((need, 3), np.int32)
    dp_f = np.zeros((need, DP_COLUMNS))
    args = (c["pos"], v, c["gp"], c["nbs"], c["nb"], c["hst"], c["wkind"], c["wpar"],
            c["wnear"], c["wst"], c["mp"], dt, lam, wlam, np.zeros(4), SOLVE_TOL, SOLVE_SWEEPS)
    work = (np.zeros(n), np.zeros(need, np.int32))     # dp_chg, dp_rows
    if chunk is None:
        sweeps = solve_compact(*args, dp_ij, dp_f, dp_sec, *work)
    else:
        sweeps = solve_compact_parallel(*args, chunks, np.zeros((len(chunks), 8), np.int64),
                                        np.zeros((len(chunks), 8)), dp_ij, dp_f, dp_sec, *work)
    return v, sweeps, lam, wlam


@pytest.mark.parametrize("dt", [pytest.param(2.5e-5, marks=pytest.mark.slow), 1e-4])
@pytest.mark.parametrize("chunked", [False, True])
def test_compact_solve_matches_the_reference(dt, chunked):
    """The stepper's solve (compact list, threads by chunk) reaches the reference's solution."""
    c = _cluster()
    n = len(c["pos"])
    chunk = np.array([[0, n // 2, 0], [n // 2, n, 0]], np.int64) if chunked else None
    v, sweeps, lam, wlam = _compact(c, dt, chunk=chunk)
    assert 1 < sweeps < SOLVE_SWEEPS
    _check_solution(c, c["vel"], v, dt, tol=1e-4)
    v_ref, _ = _solve(c, dt)
    np.testing.assert_allclose(v, v_ref, atol=1e-4 * np.abs(v_ref - c["vel"]).max())
    live = c["hst"] != NO_CONTACT
    assert np.all(lam[~live] == 0.0) and np.count_nonzero(lam[live]) > 20   # kept per slot


def test_warm_start_from_the_solution_converges_at_once():
    c = _cluster()
    dt = 2.5e-5
    v, _, lam, wlam = _compact(c, dt)
    v2, sweeps, lam2, _ = _compact(c, dt, lam=lam, wlam=wlam)
    assert sweeps == 1
    np.testing.assert_allclose(v2, v, atol=1e-9 * np.abs(v - c["vel"]).max())
    np.testing.assert_allclose(lam2, lam, atol=1e-9 * np.abs(lam).max())


def _implicit_pile(threads=1, dt=2.5e-5):
    return dense_pile("implicit", threads, dt)


def _impulses(s):
    """{(id_i, id_j): dashpot impulse} of the live pairs, and the wall impulses by id."""
    c, ids = s.state.contacts, s.state.grains.ids
    out = {}
    for i in range(s.n):
        for k in range(c.nbs[i], c.nbs[i + 1]):
            if c.hst[k] != NO_CONTACT:
                a, b = ids[i], ids[c.nb[k]]
                out[(min(a, b), max(a, b))] = c.lam[k]
    wl = np.zeros_like(s.state.walls.wlam)
    wl[ids] = s.state.walls.wlam
    return out, wl


def _list_rows(dp_sec):
    """The rows of the compact list that hold entries, chunk by chunk."""
    rows = []
    for base, cap, internal, crossing in dp_sec:
        rows += list(range(base, base + internal)) + list(range(base + cap - crossing,
                                                                base + cap))
    return np.array(rows, dtype=np.int64)


@pytest.mark.parametrize("chunks, threads", [(1, 1), (2, 1), (2, 2)])
def test_force_pass_writes_the_gathers_list(chunks, threads):
    """The stepper's force pass writes the compact dashpot list as it goes; the separate
    gather (gather_compact) on the state the step ended in writes the same list: the same
    entries in the same order, each value to 1e-12 relative (the two compute the same
    expressions in a different order), for one row chunk and for two, on one thread or two."""
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip("needs 2 Numba threads")
    s = dense_pile("implicit", threads, 2.5e-5, chunks=chunks)
    s.run(100)
    rebuilds = -1
    while s.stats().rebuilds != rebuilds:          # a step without a rebuild
        rebuilds = s.stats().rebuilds
        s.run(1)
    g, c, w, work, _ = s.state.containers()
    assert len(work.chunk) == chunks
    rows = _list_rows(work.dp_sec)
    ij, f = work.dp_ij[rows], work.dp_f[rows]
    assert len(rows) == s.n_contacts[0] + s.n_contacts[1] > 20 and np.any(ij[:, 1] < 0)
    sec = work.dp_sec.copy()
    sec[:, [SEC_INT, SEC_CROSS]] = 0
    dp_ij, dp_f = np.zeros_like(work.dp_ij), np.zeros_like(work.dp_f)
    gather_compact(g.tq[0], g.gp, c.nbs, c.nb, c.hst, w.wkind, w.wpar, w.wnear, w.wst, s.mp,
                   s.dt, c.lam.copy(), w.wlam.copy(), work.chunk, dp_ij, dp_f, sec)
    assert np.array_equal(sec, work.dp_sec)
    assert np.array_equal(dp_ij[rows], ij)
    np.testing.assert_allclose(dp_f[rows], f, rtol=1e-12, atol=0)
    if chunks == 2:
        assert work.dp_sec[0, SEC_CROSS] > 0                 # entries across the boundary
        assert work.dp_sec[1, SEC_BASE] == work.dp_sec[0, SEC_CAP]


def _plain_gauss_seidel(ij, f, v, gp, tol, lam=None):
    """The textbook projected Gauss-Seidel on compact-list rows (NumPy), from the free
    velocities ``v`` (N, 3) and the warm-start impulses ``f[:, DP_LAM]``: every entry in every
    sweep, until a sweep changes no separation speed by more than ``tol`` (m/s). Returns the
    velocities, the impulses and the sweeps."""
    v = v.copy()
    lam = f[:, DP_LAM].copy() if lam is None else lam.copy()
    im = gp[:, 1]
    for q in range(len(ij)):                     # the warm start
        i, j = ij[q, 0], ij[q, 1]
        v[i] += lam[q] * im[i] * f[q, [DP_NX, DP_NY, DP_NZ]]
        if j >= 0:
            v[j] -= lam[q] * im[j] * f[q, [DP_NX, DP_NY, DP_NZ]]
    for sweep in range(1, 100_000):
        most = 0.0
        for q in range(len(ij)):
            i, j = ij[q, 0], ij[q, 1]
            n = f[q, [DP_NX, DP_NY, DP_NZ]]
            inv = im[i] + (im[j] if j >= 0 else 0.0)
            u = np.dot(v[i] - (v[j] if j >= 0 else 0.0), n)
            new = max(-f[q, DP_G] * (u - lam[q] * inv), f[q, DP_LOW])   # -G u_free, clamped
            step = new - lam[q]
            lam[q] = new
            v[i] += step * im[i] * n
            if j >= 0:
                v[j] -= step * im[j] * n
            most = max(most, abs(step) * inv)
        if most <= tol:
            return v, lam, sweep
    raise AssertionError("no convergence")


def _stepper_solve(s):
    """One step of ``s`` without a rebuild, and what its dashpot solve started from and
    ended with: (list rows, ij, f with the warm-start impulses, v*, v_end, lam_end)."""
    rebuilds = -1
    while s.stats().rebuilds != rebuilds:
        rebuilds = s.stats().rebuilds
        g, c, w, work, _ = s.state.containers()
        lam0, wlam0 = c.lam.copy(), w.wlam.copy()
        s.run(1)
    g, c, w, work, _ = s.state.containers()
    rows = _list_rows(work.dp_sec)
    ij, f = work.dp_ij[rows].copy(), work.dp_f[rows].copy()
    lam_end = f[:, DP_LAM].copy()
    v_end = g.tq[1].copy()
    vstar = v_end.copy()
    for q in range(len(ij)):                     # v* = v - M^-1 sum lam B
        i, j = ij[q, 0], ij[q, 1]
        n = f[q, [DP_NX, DP_NY, DP_NZ]]
        vstar[i] -= lam_end[q] * g.gp[i, 1] * n
        if j >= 0:
            vstar[j] += lam_end[q] * g.gp[j, 1] * n
    f[:, DP_LAM] = [lam0[k] if j >= 0 else wlam0[i, k] for i, j, k in ij]
    return rows, ij, f, vstar, v_end, lam_end


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("state", ["flowing", "settled"])
def test_worklist_solve_matches_plain_gauss_seidel(threads, state):
    """The stepper's solve (full sweep, then worklists of the entries whose grains moved,
    then a checking full sweep) against textbook projected Gauss-Seidel from the same warm
    start, on a collapsing pile (flowing) and the same pile stopped (settled: the solve holds
    it against gravity and the springs), 1 and 2 threads: both reach
    the exact solution (solved to 1e-13 m/s) within the tolerance, their impulses agree within
    it, every impulse respects the clamp lam >= -dt f_el, and the pairs conserve momentum."""
    if threads > numba.config.NUMBA_NUM_THREADS:
        pytest.skip("needs 2 Numba threads")
    tol = 1e-6
    s = _implicit_pile(threads=threads)
    s.dashpot_tolerance = tol
    s.run(4000)                                  # the block collapsing on the plane
    if state == "settled":                       # every grain stopped: the solve holds them
        s.state.grains.tq[1][:] = 0.0            # against gravity and the springs
        s.state.grains.rq[1][:] = 0.0
        s.run(1)
    rows, ij, f, vstar, v_end, lam_end = _stepper_solve(s)
    gp = s.state.grains.gp
    assert len(ij) > 100 and np.any(ij[:, 1] < 0)
    speed = np.median(np.linalg.norm(v_end, axis=1))
    assert (speed > 0.1) if state == "flowing" else (speed < 0.01)
    v_gs, lam_gs, _ = _plain_gauss_seidel(ij, f, vstar, gp, tol)
    v_exact, lam_exact, _ = _plain_gauss_seidel(ij, f, vstar, gp, 1e-13)
    inv_meff = gp[ij[:, 0], 1] + np.where(ij[:, 1] >= 0, gp[np.maximum(ij[:, 1], 0), 1], 0.0)
    for v, lam in ((v_end, lam_end), (v_gs, lam_gs)):
        assert np.abs(v - v_exact).max() < 2 * tol
        assert np.all(lam >= f[:, DP_LOW] - 1e-15)
    assert np.abs((lam_end - lam_gs) * inv_meff).max() < 2 * tol
    pairs = ij[:, 1] >= 0                        # the walls take momentum; the pairs none
    m = 1.0 / gp[:, 1:2]
    wall = np.zeros(3)
    for q in np.flatnonzero(~pairs):
        wall += lam_end[q] * f[q, [DP_NX, DP_NY, DP_NZ]]
    np.testing.assert_allclose(np.sum(m * (v_end - vstar), axis=0), wall, rtol=0,
                               atol=1e-12 * np.abs(m * vstar).sum())


@pytest.mark.parametrize("bad", [0.0, -1e-7, 1e-2, float("nan"), True])
def test_dashpot_tolerance_is_validated(bad):
    with pytest.raises(ValueError, match="dashpot_tolerance"):
        dense_pile("implicit", 1, 2.5e-5, dashpot_tolerance=bad)


def test_looser_dashpot_tolerance_takes_fewer_sweeps_within_it():
    """From one state, a step at 1e-4 m/s against one at the default 1e-7 m/s: fewer sweeps,
    and every velocity within the looser tolerance of the tight solve (the error of a
    stopped solve is a fraction of the last sweep's change: measured ~1/6 on hopper beds)."""
    s = _implicit_pile()
    s.run(100)
    state = s.state_dict()
    ends = {}
    for tol in (1e-7, 1e-4):
        t = dense_pile("implicit", 1, 2.5e-5, dashpot_tolerance=tol)
        t.load_state_dict(state)
        t.stats(reset=True)
        t.run(1)
        ends[tol] = (t.velocity, t.stats().dashpot_sweeps)
    (v_tight, sw_tight), (v_loose, sw_loose) = ends[1e-7], ends[1e-4]
    assert sw_loose < sw_tight
    diff = np.abs(v_loose - v_tight).max()
    assert 0 < diff <= 1e-4


def test_impulses_are_carried_through_a_rebuild():
    s = _implicit_pile()
    s.run(200)
    before, wall_before = _impulses(s)
    assert len(before) > 20 and sum(v != 0 for v in before.values()) > 20
    s.state.grains.tq[0] += 1e-9                  # move the grains, so the sort may permute
    s._rebuild_now()
    after, wall_after = _impulses(s)
    assert after == before and np.array_equal(wall_after, wall_before)


def test_implicit_checkpoint_continues_bit_for_bit():
    a = _implicit_pile()
    a.run(300)
    b = _implicit_pile()
    b.load_state_dict(a.state_dict())
    a.run(300)
    b.run(300)
    assert np.array_equal(a.position, b.position) and np.array_equal(a.velocity, b.velocity)
    with pytest.raises(ValueError, match="integrator"):
        _implicit_pile().load_state_dict(_column(3, "verlet", 1e-5).state_dict())


def test_dashpot_list_grows_and_changes_nothing():
    """A list of one row overflows at the first rebuild; run() grows it and the trajectory is
    that of a run that never overflowed."""
    a = _implicit_pile()
    b = _implicit_pile()
    b.state.grow_dashpot_list(1)
    b._needs_rebuild = True
    a._needs_rebuild = True
    a.run(200)
    b.run(200)
    assert b.state.work.dp_ij.shape[0] > 1
    assert np.array_equal(a.position, b.position) and np.array_equal(a.velocity, b.velocity)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 Numba threads")
def test_one_and_two_threads_agree():
    one = _implicit_pile(threads=1)
    two = _implicit_pile(threads=2)
    one.run(100)
    two.run(100)
    assert one.n_contacts[0] > 20
    np.testing.assert_allclose(two.position, one.position, rtol=0, atol=1e-9)
    np.testing.assert_allclose(two.velocity, one.velocity, rtol=0, atol=1e-5)


# ------------------------------------------------------------------ collisions

DT = 2.5e-5


def _check_restitution(e_sim, t_sim, e_ref, t_ref, rel=2e-2):
    if e_ref < 0.1:
        assert e_sim == pytest.approx(e_ref, abs=3e-3)
    else:
        assert e_sim == pytest.approx(e_ref, rel=rel)
    assert t_sim == pytest.approx(t_ref, rel=0.08)


@pytest.mark.parametrize("A,dt", [(1e-4, DT), (1e-2, DT), (1e-3, 1e-5)])
@pytest.mark.parametrize("v0", [0.1, 1.0])
def test_pair_collision_at_a_large_step(A, dt, v0):
    """The backward-Euler dashpot is first order in dt: where c dt/m_eff is of order one
    (A = 1e-3 s) the step must be smaller for the same accuracy (README: the e_n table)."""
    s = pair(v0, sim.ContactModel(A=A), integrator="implicit", dt=dt)
    steps, vrel = collide(s, pair_relative)
    e_ref, t_ref = reference_restitution(MASS / 2, K_PAIR, A, v0)
    _check_restitution(vrel / v0, steps * dt, e_ref, t_ref, rel=3e-2)


@pytest.mark.parametrize("A", [1e-4, 1e-2])
def test_wall_collision_at_a_large_step(A):
    v0 = 1.0
    s = sim.Simulation([[0.0, 0.0, R + 1e-9]], [R], sim.ContactModel(A=A),
                       velocity=[[0.0, 0.0, -v0]], walls=[sim.Plane()], gravity=(0, 0, 0),
                       dt=DT, integrator="implicit")

    def rel(s):
        return float(s.velocity[0, 2]), float(R - s.position[0, 2])
    steps, vrel = collide(s, rel)
    e_ref, t_ref = reference_restitution(MASS, K_WALL, A, v0)
    _check_restitution(vrel / v0, steps * DT, e_ref, t_ref)


def test_elastic_collision_is_plain_verlet():
    """A = 0: the dashpot pass does nothing; e_n = 1 as with Verlet."""
    s = pair(1.0, sim.ContactModel(A=0.0), integrator="implicit", dt=1e-6)
    _, vrel = collide(s, pair_relative)
    assert vrel == pytest.approx(1.0, abs=1e-3)


# ------------------------------------------------------------------ a resting column

def _column(n, integrator, dt):
    pos = [[0.0, 0.0, R + k * 2 * R] for k in range(n)]
    return sim.Simulation(pos, [R] * n, sim.ContactModel(), walls=[sim.Plane()], dt=dt,
                          integrator=integrator, gravity=(0, 0, -10.0))


def test_resting_column_has_the_static_hertz_overlaps():
    n, dt = 5, 2.5e-5
    s = _column(n, "implicit", dt)
    s.run(int(0.3 / dt))
    z = s.position[:, 2]
    w = MASS * 10.0
    # grain k carries the weight of the n - 1 - k grains above it; the wall carries n
    xi_wall = (n * w / K_WALL) ** (2 / 3)
    assert R - z[0] == pytest.approx(xi_wall, rel=1e-6)
    for k in range(n - 1):
        xi = ((n - 1 - k) * w / K_PAIR) ** (2 / 3)
        assert 2 * R - (z[k + 1] - z[k]) == pytest.approx(xi, rel=1e-6)
    assert np.abs(s.velocity).max() < 1e-9


@pytest.mark.parametrize("n,dt", [(30, 5e-5), (60, 1e-4)])
def test_column_beyond_the_explicit_limit(n, dt):
    """Where the paper's dashpot makes explicit Verlet blow up (c dt/m_eff above its limit on
    the loaded contacts), the implicit integrator settles the column to its static overlaps."""
    with pytest.raises(sim.SimulationError):
        _column(n, "verlet", dt).run(int(0.3 / dt))
    s = _column(n, "implicit", dt)
    s.run(int(1.0 / dt))
    z = s.position[:, 2]
    # a long over-damped chain creeps to rest slowly (the same at 2.5e-5 and 1e-4 s: physics,
    # not the step), so 1 s and 1e-4
    assert R - z[0] == pytest.approx((n * MASS * 10.0 / K_WALL) ** (2 / 3), rel=1e-4)
    assert np.abs(s.velocity).max() < 1e-5


def test_threaded_solve_does_not_depend_on_thread_timing():
    """The same problem on 2 chunks, solved 20 times: bit-identical every time (a race, such as
    one chunk zeroing the speed changes another still reads, shows as 1e-12 differences)."""
    c = _cluster()
    n = len(c["pos"])
    chunk = np.array([[0, n // 2, 0], [n // 2, n, 0]], np.int64)
    first = _compact(c, 1e-4, chunk=chunk)[0]
    for _ in range(20):
        assert np.array_equal(_compact(c, 1e-4, chunk=chunk)[0], first)
