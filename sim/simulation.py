"""The thin Python API around the kernels: validation, allocation, growth, diagnostics.

Grains live in *slots* that are re-sorted by cell at every neighbour-list rebuild; ``ids[p]``
is the original index of the grain in slot p. Every public array is returned in the original
order, so callers never see the sorting.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from .errors import SimulationError
from .model import ContactModel
from .walls import pack_walls, Wall
from .kernels import neighbors as nbk
from .kernels.stepper import run_steps, GEAR, IMPLICIT, VERLET
from .kernels.forces import compute_forces, partition, CW_SIZE
from .kernels.wallstats import wall_contact_state

#: integrator names → (kernel method, number of stored values)
INTEGRATORS = {"gear4": (GEAR, 5), "verlet": (VERLET, 3), "implicit": (IMPLICIT, 3)}
GEAR_C = (19.0 / 90.0, 3.0 / 4.0, 1.0, 1.0 / 2.0, 1.0 / 12.0)


def _as_vectors(name, value, n, default=0.0):
    if value is None:
        return np.full((n, 3), default, dtype=np.float64)
    a = np.array(value, dtype=np.float64)
    if a.shape != (n, 3):
        raise ValueError(f"{name}: expected shape ({n}, 3), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains non-finite values")
    return a


class Simulation:
    """A DEM simulation of spheres with the paper's contact model.

    Parameters
    ----------
    position : (N, 3) array, m
    radius : (N,) array, m (> 0)
    model : ContactModel, optional (paper defaults)
    density : float, kg m-3
    velocity, angular_velocity : (N, 3) arrays, m s-1 and rad s-1 (default zero)
    walls : list of Wall
    gravity : (3,) array, m s-2
    dt : float, s
    integrator : {"gear4", "verlet", "implicit"}
        "gear4" is the paper's fourth-order (5-value) Gear predictor–corrector; "verlet" is
        velocity Verlet (a wider stability region for the damping term; an option, not the
        paper's scheme); "implicit" is velocity Verlet on the elastic and tangential forces
        with each contact's normal dashpot integrated exactly over the step
        (:mod:`sim.kernels.dissipation`): the paper's law without the dashpot's step limit.
    skin : float, m, optional
        Verlet-list skin; default 0.2 x the mean radius.
    gear_c0 : float
        Gear corrector coefficient c0 (19/90 default; 19/120 as in Allen & Tildesley).
    rebuild_every_step : bool
        Rebuild the neighbour list every step (for tests: results must not change).
    rotation : bool
        False locks every grain's rotation (infinite moment of inertia): a sliding block.
    threads : int
        Threads of the force and integration kernels (default 1, serial). With T > 1 the grains
        are split into T chunks computed on Numba's threads without write conflicts; results
        differ from the serial run only by the order of floating-point additions.
    """

    def __init__(self, position, radius, model=None, density=8000.0, velocity=None,
                 angular_velocity=None, walls=(), gravity=(0.0, 0.0, -10.0), dt=1e-6,
                 integrator="gear4", skin=None, gear_c0=GEAR_C[0], rebuild_every_step=False, rotation=True,
                 threads=1):
        pos = np.array(position, dtype=np.float64)
        if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] < 1:
            raise ValueError(f"position: expected shape (N, 3) with N >= 1, got {pos.shape}")
        if not np.all(np.isfinite(pos)):
            raise ValueError("position: contains non-finite values")
        n = pos.shape[0]
        rad = np.array(radius, dtype=np.float64).reshape(-1)
        if rad.shape == (1,) and n > 1:
            rad = np.full(n, rad[0])
        if rad.shape != (n,) or not np.all(np.isfinite(rad)) or np.any(rad <= 0):
            raise ValueError(f"radius: expected {n} positive finite values in m")
        if not (math.isfinite(density) and density > 0):
            raise ValueError(f"density = {density!r}: expected > 0 kg m-3")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt = {dt!r}: expected > 0 s")
        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator = {integrator!r}: expected one of "
                             f"{sorted(INTEGRATORS)}")
        self.model = model if model is not None else ContactModel()
        if not isinstance(self.model, ContactModel):
            raise TypeError("model: expected a sim.ContactModel")
        self.walls = list(walls)
        for w in self.walls:
            if not isinstance(w, Wall):
                raise TypeError(f"walls: {w!r} is not a sim wall (Plane, Cone, Disk, ...)")
        grav = np.array(gravity, dtype=np.float64)
        if grav.shape != (3,) or not np.all(np.isfinite(grav)):
            raise ValueError("gravity: expected 3 finite components in m s-2")

        max_threads = numba.config.NUMBA_NUM_THREADS
        if not (isinstance(threads, (int, np.integer)) and 1 <= threads <= max_threads):
            raise ValueError(f"threads = {threads!r}: expected an integer from 1 to "
                             f"{max_threads} (this machine's Numba threads)")
        self.threads = int(threads)
        self.n = n
        self.dt = float(dt)
        self.density = float(density)
        self.integrator = integrator
        self._method, nvals = INTEGRATORS[integrator]
        self.gravity = grav
        self.skin = float(skin) if skin is not None else 0.2 * float(rad.mean())
        if not (self.skin > 0):
            raise ValueError("skin: expected > 0 m")
        self.rebuild_every_step = bool(rebuild_every_step)
        self.gc = np.array((gear_c0,) + GEAR_C[1:], dtype=np.float64)
        self.step = 0
        self.t0 = 0.0

        mass = density * 4.0 / 3.0 * np.pi * rad ** 3
        inertia = 0.4 * mass * rad ** 2          # solid sphere, I = (2/5) m R^2
        inv_inertia = 1.0 / inertia if rotation else np.zeros(n)
        self.gp = np.ascontiguousarray(np.stack([rad, 1.0 / mass, inv_inertia], axis=1))
        self.ids = np.arange(n, dtype=np.int64)
        vel = _as_vectors("velocity", velocity, n)
        omg = _as_vectors("angular_velocity", angular_velocity, n)
        self.tq = np.zeros((nvals, n, 3))
        self.rq = np.zeros((nvals, n, 3))
        self.tq[0] = pos
        # units of the stored derivatives: Gear keeps dt * v and dt^2/2 * a (scaled values),
        # Verlet keeps v and a
        self._vunit = self.dt if self._method == GEAR else 1.0     # Verlet and implicit
        self._aunit = 0.5 * self.dt * self.dt if self._method == GEAR else 1.0
        self.tq[1] = vel * self._vunit
        self.rq[1] = omg * self._vunit
        self.mp = self.model.as_array(self.dt, split=self._method == IMPLICIT)

        self.wkind, self.wpar = pack_walls(self.walls)
        nw = len(self.walls)
        self.wact = np.ones(nw, dtype=np.int8)
        self.wnear = np.zeros((n, nw), dtype=np.int8)
        self.whist = np.zeros((n, nw, 3))
        self.wst = np.zeros((n, nw), dtype=np.int8)
        self.wlam = np.zeros((n, nw))

        self.f = np.zeros((n, 3))
        self.tau = np.zeros((n, 3))
        self.xref = pos.copy()
        self._alloc_neighbors(8)
        self.max_cells = max(2 * n, 4096)
        self.grid = np.zeros(7)
        self.cell_start = np.zeros(self.max_cells + 2, dtype=np.int64)
        self.cell_of = np.zeros(n, dtype=np.int64)
        self.order = np.zeros(n, dtype=np.int64)
        self.new_of_old = np.zeros(n, dtype=np.int64)
        self.scratch = np.zeros((n, 3))
        self.iscratch = np.zeros(n, dtype=np.int64)
        self._alloc_buffer(2 * n + 64)
        self.cw_i = np.zeros((self.threads, CW_SIZE), dtype=np.int64)
        self.cw_f = np.zeros((self.threads, CW_SIZE))
        # row chunks of the kernels: [lo, hi, spill rows], balanced at every rebuild
        self.chunk = np.zeros((self.threads, 3), dtype=np.int64)
        self.chunk[:, 0] = np.arange(self.threads) * n // self.threads
        self.chunk[:, 1] = np.arange(1, self.threads + 1) * n // self.threads
        self._alloc_spill(0 if self.threads == 1 else max(64, n // (4 * self.threads)))
        self.status = np.zeros(nbk.STATUS_SIZE, dtype=np.int64)
        self.errval = np.zeros(4)
        self.track = np.zeros(4)
        self._needs_rebuild = True
        self._start()

    # ------------------------------------------------------------------ allocation
    def _alloc_neighbors(self, k):
        n = self.n
        self.nb = np.zeros((n, k), dtype=np.int32)
        self.nbc = np.zeros(n, dtype=np.int32)
        self.hist = np.zeros((n, k, 3))
        self.hst = np.zeros((n, k), dtype=np.int8)
        self.lam = np.zeros((n, k))         # dashpot impulses of the implicit solve, N s

    def _alloc_buffer(self, m):
        self.cb_i = np.zeros(m, dtype=np.int32)
        self.cb_j = np.zeros(m, dtype=np.int32)
        self.cb_z = np.zeros((m, 3))
        self.cb_s = np.zeros(m, dtype=np.int8)

    def _alloc_spill(self, rows):
        self.spf = np.zeros((self.threads, rows, 3))
        self.spt = np.zeros((self.threads, rows, 3))

    def _check_spill(self):
        need = partition(self.nb, self.nbc, self.hst, self.chunk)
        if need > self.spf.shape[1]:
            self._alloc_spill(int(need * 1.25) + 16)

    @property
    def cutoff(self):
        """Smallest cell side of the neighbour search, m."""
        return 2.0 * float(self.gp[:, 0].max()) + self.skin

    # ------------------------------------------------------------------ stepping
    def _kernel_args(self, force_rebuild):
        return (self.tq, self.rq, self.gp, self.ids, self.xref, self.f, self.tau,
                self.nb, self.nbc, self.hist, self.hst, self.wkind, self.wpar, self.wact,
                self.wnear, self.whist, self.wst, self.mp, self.gravity, self.skin,
                self.cutoff, self.max_cells, self.grid, self.cell_start, self.cell_of,
                self.order, self.new_of_old, self.scratch, self.iscratch, self.cb_i,
                self.cb_j, self.cb_z, self.cb_s, self.spf, self.spt, self.chunk,
                self.cw_i, self.cw_f, self.status, self.errval, self.track,
                force_rebuild, self.rebuild_every_step, self.threads > 1,
                bool(self.status[nbk.ST_PREDICTED]), self.lam, self.wlam)

    def _rebuild_now(self):
        """Rebuild the list at the current positions (growing arrays as needed)."""
        while True:
            code = nbk.prepare_rebuild(self.tq, self.rq, self.gp, self.ids, self.whist,
                                       self.wst, self.nb, self.nbc, self.hist, self.hst,
                                       self.cutoff, self.max_cells, self.grid,
                                       self.cell_start, self.cell_of, self.order,
                                       self.new_of_old, self.scratch, self.iscratch,
                                       self.cb_i, self.cb_j, self.cb_z, self.cb_s,
                                       self.status)
            if code == nbk.OVERFLOW_BUFFER:
                self._alloc_buffer(int(self.status[nbk.ST_NEED_M] * 1.5) + 64)
                continue
            break
        self._finish_rebuild()

    def _finish_rebuild(self):
        while True:
            code = nbk.build_and_scatter(self.tq, self.gp, self.skin, self.grid,
                                         self.cell_start, self.cell_of, self.nb, self.nbc,
                                         self.hist, self.hst, self.wkind, self.wpar,
                                         self.wact, self.wnear, self.wst, self.xref,
                                         self.cb_i, self.cb_j, self.cb_z, self.cb_s,
                                         self.status)
            if code == nbk.OVERFLOW_NEIGHBORS:
                need = int(self.status[nbk.ST_NEED_K])
                self._alloc_neighbors(max(need + 2, int(self.nb.shape[1] * 1.5)))
                continue
            if code != nbk.OK:
                self._raise(code)
            break
        self._check_spill()
        self.track[0] = 0.0
        self._needs_rebuild = False

    def _start(self):
        """Initial forces, so that the integrator starts consistently (Gear: q2 = dt^2/2 a)."""
        self._rebuild_now()
        a, alpha = self._accelerations(update_history=False)
        self.tq[2] = self._aunit * a
        self.rq[2] = self._aunit * alpha
        if self._method == GEAR:
            self.tq[3:] = 0.0
            self.rq[3:] = 0.0
        self.track[1] = float(np.max(np.sum(self.tq[1] ** 2, axis=1))) / self._vunit ** 2

    def _accelerations(self, update_history=True):
        """Accelerations (m s-2) and angular accelerations (rad s-2) in slot order, (N, 3)."""
        saved = None
        if not update_history:
            saved = (self.hist.copy(), self.hst.copy(), self.whist.copy(), self.wst.copy())
        vscale = 1.0 / self._vunit
        code = compute_forces(self.tq[0], self.tq[1], self.rq[1], vscale, self.gp, self.nb,
                              self.nbc, self.hist, self.hst, self.wkind, self.wpar, self.wact,
                              self.wnear, self.whist, self.wst, self.mp, self.dt, self.f,
                              self.tau, self.spf, self.spt, self.chunk, self.cw_i,
                              self.cw_f, self.status, self.errval)
        if saved is not None:
            self.hist[...], self.hst[...], self.whist[...], self.wst[...] = saved
        if code != nbk.OK:
            self._raise(code)
        a = self.f * self.gp[:, 1:2] + self.gravity
        alpha = self.tau * self.gp[:, 2:3]
        return a, alpha

    def run(self, n_steps):
        """Advance by ``n_steps`` time steps. Raises SimulationError when the run goes wrong."""
        n_steps = int(n_steps)
        if n_steps < 0:
            raise ValueError("n_steps: expected >= 0")
        left = n_steps
        force = self._needs_rebuild
        if self.threads > 1:
            numba.set_num_threads(self.threads)
        while left > 0:
            done = run_steps(self._method, left, self.dt, self.gc, *self._kernel_args(force))
            self.step += done
            left -= done
            force = False
            code = int(self.status[nbk.ST_CODE])
            if code == nbk.OK:
                continue
            if code == nbk.OVERFLOW_BUFFER:
                self._alloc_buffer(int(self.status[nbk.ST_NEED_M] * 1.5) + 64)
                force = True
            elif code == nbk.OVERFLOW_NEIGHBORS:
                self._finish_rebuild()
            elif code == nbk.OVERFLOW_SPILL:
                self._alloc_spill(int(self.status[nbk.ST_NEED_S] * 1.25) + 16)
            else:
                self._raise(code)
        self._needs_rebuild = False
        return self

    def _raise(self, code):
        st, ev = self.status, self.errval
        step = self.step + (int(st[nbk.ST_STEP]) if code != nbk.ERR_LOST_CONTACT else 0)
        t = self.t0 + step * self.dt
        i = int(self.ids[st[nbk.ST_I]])
        where = f"at step {step} (t = {t:.6g} s)"
        if code == nbk.ERR_NAN:
            raise SimulationError(f"non-finite position or velocity of grain {i} {where}; "
                                  f"the time step may be too large for the damping "
                                  f"(dt = {self.dt:g} s)", step, t, (i,))
        if code == nbk.ERR_OVERLAP:
            j = int(self.ids[st[nbk.ST_J]])
            raise SimulationError(
                f"overlap of grains {i} and {j} is {ev[0]:.4g} m = {ev[0] / ev[1]:.3f} R_eff "
                f"{where}, beyond the limit {self.model.max_overlap} R_eff", step, t, (i, j),
                ev[0])
        if code == nbk.ERR_WALL_OVERLAP:
            w = int(st[nbk.ST_WALL])
            raise SimulationError(
                f"overlap of grain {i} with wall {w} ({self.walls[w]!r}) is {ev[0]:.4g} m = "
                f"{ev[0] / ev[1]:.3f} R {where}, beyond the limit {self.model.max_overlap} R "
                f"(did it pass through the wall?)", step, t, (i,), ev[0])
        if code == nbk.ERR_LOST_CONTACT:
            j = int(self.ids[st[nbk.ST_J]])
            raise SimulationError(f"contact of grains {i} and {j} found no neighbour slot "
                                  f"{where} (internal error)", step, t, (i, j))
        raise SimulationError(f"kernel returned unknown status {code} {where}", step, t)

    # ------------------------------------------------------------------ views
    def _unsort(self, a):
        out = np.empty_like(a)
        out[self.ids] = a
        return out

    @property
    def time(self):
        """Simulated time, s."""
        return self.t0 + self.step * self.dt

    @property
    def position(self):
        """Grain centres, (N, 3), m."""
        return self._unsort(self.tq[0])

    @property
    def velocity(self):
        """Grain velocities, (N, 3), m s-1."""
        return self._unsort(self.tq[1] / self._vunit)

    @property
    def angular_velocity(self):
        """Angular velocities, (N, 3), rad s-1."""
        return self._unsort(self.rq[1] / self._vunit)

    @property
    def radius(self):
        """Radii, (N,), m."""
        return self._unsort(self.gp[:, 0])

    @property
    def mass(self):
        """Masses, (N,), kg."""
        return self._unsort(1.0 / self.gp[:, 1])

    @property
    def force(self):
        """Contact force on each grain at the last evaluation, (N, 3), N."""
        return self._unsort(self.f)

    def kinetic_energy(self):
        """Translational + rotational kinetic energy, J."""
        v = self.tq[1] / self._vunit
        w = self.rq[1] / self._vunit
        m = 1.0 / self.gp[:, 1]
        inertia = 0.4 * m * self.gp[:, 0] ** 2
        return float(0.5 * np.sum(m * np.sum(v * v, axis=1))
                     + 0.5 * np.sum(inertia * np.sum(w * w, axis=1)))

    def contacts(self):
        """Grain–grain pairs in contact at the last force evaluation, (P, 2) int, original
        indices with i < j."""
        k = np.arange(self.nb.shape[1])[None, :]
        live = (self.hst != 0) & (k < self.nbc[:, None])
        rows, cols = np.nonzero(live)
        a = self.ids[rows]
        b = self.ids[self.nb[rows, cols]]
        pairs = np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1)
        return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))] if len(pairs) else pairs

    @property
    def n_contacts(self):
        """(grain–grain, grain–wall) contacts at the last force evaluation."""
        return int(self.status[nbk.ST_PAIR_CONTACTS]), int(self.status[nbk.ST_WALL_CONTACTS])

    def wall_contacts(self, wall):
        """The contacts of the grains with ``wall`` (a wall or its index) at the current state.

        Returns
        -------
        fn, ft : (N,) float64
            Normal force and magnitude of the tangential force of each grain's contact with the
            wall, N (zero for grains not touching it); ``ft`` is from the stored spring,
            ``|-k_t zeta - gamma_t v_t|`` (see :mod:`sim.kernels.wallstats`).
        sliding : (N,) bool
            The contact is in the dynamic (sliding) regime.
        """
        k = self._wall_index(wall)
        out = np.zeros((self.n, 3))
        wall_contact_state(self.tq[0], self.tq[1], self.rq[1], 1.0 / self._vunit, self.gp,
                           self.ids, self.wkind, self.wpar, k, self.whist, self.wst, self.mp,
                           out)
        return out[:, 0], out[:, 1], out[:, 2] > 0.5

    def state_nbytes(self):
        """Bytes held by the per-grain state arrays (engine memory, excluding Python)."""
        arrays = [self.tq, self.rq, self.gp, self.ids, self.xref, self.f, self.tau, self.nb,
                  self.nbc, self.hist, self.hst, self.wnear, self.whist, self.wst,
                  self.cell_start, self.cell_of, self.order, self.new_of_old, self.scratch,
                  self.iscratch, self.cb_i, self.cb_j, self.cb_z, self.cb_s, self.spf,
                  self.spt]
        return int(sum(a.nbytes for a in arrays))

    # ------------------------------------------------------------------ changes
    def _wall_index(self, wall):
        if isinstance(wall, (int, np.integer)):
            if not 0 <= wall < len(self.walls):
                raise IndexError(f"wall index {wall} out of range")
            return int(wall)
        for k, w in enumerate(self.walls):
            if w is wall:
                return k
        raise ValueError(f"{wall!r} is not a wall of this simulation")

    def set_wall_active(self, wall, active):
        """Switch a wall on or off (e.g. open the orifice lid). Its contact histories are
        cleared; the neighbour list is rebuilt at the next step."""
        k = self._wall_index(wall)
        self.wact[k] = 1 if active else 0
        self.whist[:, k, :] = 0.0
        self.wst[:, k] = 0
        self.wnear[:, k] = 0
        self._needs_rebuild = True

    def place(self, indices, position, velocity=None):
        """Move grains (original indices) to new positions at the given velocity (default
        rest), without spin; their contact histories are cleared. Used for reinsertion."""
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        if idx.size == 0:
            return
        pos = _as_vectors("position", position, idx.size)
        vel = _as_vectors("velocity", velocity, idx.size)
        inv = np.empty(self.n, dtype=np.int64)
        inv[self.ids] = np.arange(self.n)
        slots = inv[idx]
        self.tq[0, slots] = pos
        self.tq[1, slots] = vel * self._vunit
        self.tq[2, slots] = self._aunit * self.gravity
        self.tq[3:, slots] = 0.0
        self.rq[:, slots] = 0.0
        self.whist[slots] = 0.0
        self.wst[slots] = 0
        moved = np.zeros(self.n, dtype=bool)
        moved[slots] = True
        k = np.arange(self.nb.shape[1])[None, :]
        touch = (moved[:, None] | moved[self.nb]) & (k < self.nbc[:, None])
        self.hst[touch] = 0
        self.hist[touch] = 0.0
        self._needs_rebuild = True
        self.track[1] = max(self.track[1], float(np.max(np.sum(vel ** 2, axis=1))))

    # ------------------------------------------------------------------ checkpoints
    _STATE = ("tq", "rq", "gp", "ids", "xref", "f", "tau", "nb", "nbc", "hist", "hst",
              "wact", "wnear", "whist", "wst", "grid", "track", "status")

    def state_dict(self):
        """Everything needed to continue the run bit for bit (a dict of arrays/scalars)."""
        d = {k: getattr(self, k).copy() for k in self._STATE}
        d["chunk"] = self.chunk.copy()
        d.update(step=self.step, t0=self.t0, needs_rebuild=self._needs_rebuild)
        return d

    def load_state_dict(self, d):
        """Restore a state from :meth:`state_dict` (same grains, walls and settings)."""
        if d["tq"].shape != self.tq.shape or d["gp"].shape != self.gp.shape:
            raise ValueError("checkpoint does not match this simulation's size/integrator")
        if d["whist"].shape != self.whist.shape:
            raise ValueError("checkpoint does not match this simulation's walls")
        for k in self._STATE:
            setattr(self, k, np.array(d[k], dtype=getattr(self, k).dtype, copy=True))
        self.step = int(d["step"])
        self.t0 = float(d["t0"])
        self._needs_rebuild = bool(d["needs_rebuild"])
        chunk = d.get("chunk")
        if chunk is not None and np.shape(chunk) == self.chunk.shape:
            self.chunk = np.array(chunk, dtype=np.int64)   # the same chunks: bit-exact resume
            if self.chunk[:, 2].max() > self.spf.shape[1]:
                self._alloc_spill(int(self.chunk[:, 2].max() * 1.25) + 16)
        else:
            self._check_spill()       # another thread count: new chunks
