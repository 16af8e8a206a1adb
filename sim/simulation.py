"""The thin Python API around the kernels: validation, the step loop's growth protocol,
diagnostics. The engine's arrays, their allocation, growth and checkpoint dict are in
:mod:`sim.state`.

Grains live in *slots* that are re-sorted by cell at every neighbour-list rebuild;
``state.grains.ids[p]`` is the original index of the grain in slot p. Every public array is
returned in the original order, so callers never see the sorting.
"""
from __future__ import annotations

import math

import numba
import numpy as np

from .errors import SimulationError
from .model import ContactModel
from .walls import AxisymmetricWall, pack_walls, Wall
from .kernels import neighbors as nbk, status as kstatus
from .kernels.status import with_margin
from .kernels.stepper import run_steps, GEAR, IMPLICIT, VERLET
from .kernels.dashlist import dashpot_list_need
from .kernels.dissipation import TOL_V, TOL_V_RANGE
from .kernels.forces import forces_of, partition
from .kernels.pairstats import pair_contact_forces
from .kernels.wallstats import wall_contact_forces, wall_contact_state
from .state import EngineState, list_rows

#: integrator names → (kernel method, number of stored values)
INTEGRATORS = {"gear4": (GEAR, 5), "verlet": (VERLET, 3), "implicit": (IMPLICIT, 3)}
GEAR_C = (19.0 / 90.0, 3.0 / 4.0, 1.0, 1.0 / 2.0, 1.0 / 12.0)
#: row chunks of an engine by default (``Simulation(chunks=)``): 2, so that a run on one
#: thread and the same run on two give the same numbers (a study's idle-core moves)
DEFAULT_CHUNKS = 2
#: the most row chunks an engine may have
MAX_CHUNKS = 256
#: steps a fast grain's half skin should last at its speed (``Simulation(skin_lookahead=)``)
DEFAULT_SKIN_LOOKAHEAD = 40


def check_threads(threads):
    """``threads`` as an int after checking it is 1 to Numba's threads; ValueError if not."""
    max_threads = numba.config.NUMBA_NUM_THREADS
    if not (isinstance(threads, (int, np.integer)) and not isinstance(threads, bool)
            and 1 <= threads <= max_threads):
        raise ValueError(f"threads = {threads!r}: expected an integer from 1 to "
                         f"{max_threads} (this machine's Numba threads)")
    return int(threads)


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
        paper's scheme); "implicit" is leapfrog on the elastic and tangential forces with every
        contact's normal dashpot taken implicitly (backward Euler, solved by projected
        Gauss–Seidel; :mod:`sim.kernels.dissipation`): the paper's law without the dashpot's
        step limit.
    skin : float, m, optional
        Verlet-list skin; default 0.2 x the mean radius.
    skin_lookahead : int
        Steps that a fast grain's share of the skin should last at its speed at the rebuild
        (default :data:`DEFAULT_SKIN_LOOKAHEAD`; 0 gives every grain ``skin/2``): grain i gets
        the half skin ``h_i = min(h_max, max(skin/2, |v_i| dt skin_lookahead))`` within the
        room the cells leave, the list holds the pairs closer than ``R_i + R_j + h_i + h_j``,
        and it is rebuilt when a grain has moved its own ``h_i``. The list still holds every
        contact; what changes is how often it is rebuilt, and so the grains' slot order and the
        round-off of the sums.
    gear_c0 : float
        Gear corrector coefficient c0 (19/90 default; 19/120 as in Allen & Tildesley).
    rebuild_every_step : bool
        Rebuild the neighbour list every step (for tests: results must not change).
    rotation : bool
        False locks every grain's rotation (infinite moment of inertia): a sliding block.
    dashpot_tolerance : float, m s-1
        "implicit" only: the dashpot solve stops when a Gauss–Seidel sweep moves no velocity by
        more than this (default :data:`sim.kernels.dissipation.TOL_V` = 1e-7; the largest
        error of a velocity is then about a tenth of it). From 1e-12 to 1e-3.
    threads : int
        Threads of the force, solve and integration kernels (default 1), at most ``chunks``;
        :meth:`set_threads` changes it during a run. The trajectory does not depend on it.
    chunks : int, optional
        Row chunks T of the kernels (default :data:`DEFAULT_CHUNKS`, or ``threads`` where
        that is more). The grains are split into T contiguous chunks of about equal work,
        each computed by one thread at a time without write conflicts; the chunks fix the
        order of every floating-point sum and of the dashpot solve's sweep, so a run gives
        the same numbers, bit for bit, on any number of threads up to T. Runs with different
        T differ by round-off (and then, a granular flow being chaotic, grain by grain). On
        one thread the serial kernels visit the chunks in turn.

    Attributes
    ----------
    state : sim.state.EngineState
        The engine's arrays in five containers (grains, contacts, walls, work, status), each
        field described in :mod:`sim.state`. Internal: code outside ``sim`` uses the
        properties, :meth:`stats`, :meth:`state_dict` and :meth:`load_state_dict`.
    """

    def __init__(self, position, radius, model=None, density=8000.0, velocity=None,
                 angular_velocity=None, walls=(), gravity=(0.0, 0.0, -10.0), dt=1e-6,
                 integrator="gear4", skin=None, gear_c0=GEAR_C[0], rebuild_every_step=False,
                 rotation=True, threads=1, dashpot_tolerance=TOL_V, chunks=None,
                 skin_lookahead=None):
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
        lo, hi = TOL_V_RANGE
        if not (isinstance(dashpot_tolerance, (int, float))
                and not isinstance(dashpot_tolerance, bool) and lo <= dashpot_tolerance <= hi):
            raise ValueError(f"dashpot_tolerance = {dashpot_tolerance!r}: expected a speed from "
                             f"{lo:g} to {hi:g} m s-1")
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

        threads = check_threads(threads)
        self.chunks = max(DEFAULT_CHUNKS, threads) if chunks is None else chunks
        if not (isinstance(self.chunks, (int, np.integer)) and not isinstance(self.chunks, bool)
                and 1 <= self.chunks <= MAX_CHUNKS):
            raise ValueError(f"chunks = {chunks!r}: expected an integer from 1 to {MAX_CHUNKS}")
        self.chunks = int(self.chunks)
        self.set_threads(threads)
        self.n = n
        self.dt = float(dt)
        self.density = float(density)
        self.integrator = integrator
        self.dashpot_tolerance = float(dashpot_tolerance)
        self._method, nvals = INTEGRATORS[integrator]
        self.gravity = grav
        self.skin = float(skin) if skin is not None else 0.2 * float(rad.mean())
        if not (self.skin > 0):
            raise ValueError("skin: expected > 0 m")
        look = DEFAULT_SKIN_LOOKAHEAD if skin_lookahead is None else skin_lookahead
        if not (isinstance(look, (int, np.integer)) and not isinstance(look, bool)
                and 0 <= look <= 10_000):
            raise ValueError(f"skin_lookahead = {skin_lookahead!r}: expected a whole number of "
                             "steps from 0 to 10000")
        self.skin_lookahead = int(look)
        self._look = self.skin_lookahead * float(dt)       # s
        self.rebuild_every_step = bool(rebuild_every_step)
        self.gc = np.array((gear_c0,) + GEAR_C[1:], dtype=np.float64)
        self.step = 0

        mass = density * 4.0 / 3.0 * np.pi * rad ** 3
        inertia = 0.4 * mass * rad ** 2          # solid sphere, I = (2/5) m R^2
        inv_inertia = 1.0 / inertia if rotation else np.zeros(n)
        gp = np.ascontiguousarray(np.stack([rad, 1.0 / mass, inv_inertia], axis=1))
        vel = _as_vectors("velocity", velocity, n)
        omg = _as_vectors("angular_velocity", angular_velocity, n)
        tq = np.zeros((nvals, n, 3))
        rq = np.zeros((nvals, n, 3))
        tq[0] = pos
        # units of the stored derivatives: Gear keeps dt * v and dt^2/2 * a (scaled values),
        # Verlet keeps v and a
        self._vunit = self.dt if self._method == GEAR else 1.0     # Verlet and implicit
        self._aunit = 0.5 * self.dt * self.dt if self._method == GEAR else 1.0
        tq[1] = vel * self._vunit
        rq[1] = omg * self._vunit
        self.mp = self.model.as_array(self.dt, split=self._method == IMPLICIT)
        wkind, wpar = pack_walls(self.walls)
        #: the engine's arrays (:class:`sim.state.EngineState`; the fields are described there)
        self.state = EngineState(tq, rq, gp, pos, wkind, wpar, self.chunks,
                                 dashpots=self._method == IMPLICIT,
                                 wall_path=math.isfinite(self.model.wall.spring_length))
        self._needs_rebuild = True
        self._start()

    # ------------------------------------------------------------------ growth
    def _check_spill(self):
        st = self.state
        need = partition(st.contacts, st.walls, st.work)
        if need > st.work.spf.shape[1]:
            st.grow_spill(with_margin(need))
        if st.dashpots:
            self._check_dashpot_list()

    def _check_dashpot_list(self):
        st = self.state
        need = dashpot_list_need(st.contacts.nbs, st.walls.wnear, st.work.chunk, st.work.dp_sec)
        if need > st.work.dp_ij.shape[0]:
            st.grow_dashpot_list(with_margin(need))

    @property
    def cutoff(self):
        """Smallest cell side of the neighbour search, m."""
        return 2.0 * float(self.state.grains.gp[:, 0].max()) + self.skin

    # ------------------------------------------------------------------ stepping
    def _rebuild_now(self):
        """Rebuild the list at the current positions (growing arrays as needed)."""
        st = self.state
        while True:
            code = nbk.prepare_rebuild(*st.containers(), self.cutoff, st.max_cells, False)
            if code == kstatus.OVERFLOW_BUFFER:
                st.grow_buffer(with_margin(st.status.status[kstatus.ST_NEED_M]))
                continue
            break
        self._finish_rebuild()

    def _finish_rebuild(self):
        st = self.state
        while True:
            code = nbk.build_and_scatter(*st.containers(), self.skin, self._look,
                                         1.0 / self._vunit)
            if code == kstatus.OVERFLOW_NEIGHBORS:
                need = int(st.status.status[kstatus.ST_NEED_K])
                if need > st.contacts.nb.shape[0]:
                    st.grow_neighbors(need)      # its sections have their margins
                continue
            if code != kstatus.OK:
                self._raise(code)
            break
        self._check_spill()
        st.status.track[0] = 0.0
        self._needs_rebuild = False

    def _start(self):
        """Initial forces, so that the integrator starts consistently (Gear: q2 = dt^2/2 a)."""
        self._rebuild_now()
        a, alpha = self._accelerations(update_history=False)
        g = self.state.grains
        g.tq[2] = self._aunit * a
        g.rq[2] = self._aunit * alpha
        if self._method == GEAR:
            g.tq[3:] = 0.0
            g.rq[3:] = 0.0
        self.state.status.track[1] = (float(np.max(np.sum(g.tq[1] ** 2, axis=1)))
                                      / self._vunit ** 2)

    def _accelerations(self, update_history=True):
        """Accelerations (m s-2) and angular accelerations (rad s-2) in slot order, (N, 3)."""
        st = self.state
        c, w = st.contacts, st.walls
        saved = None
        if not update_history:
            saved = (c.hist.copy(), c.hst.copy(), w.whist.copy(), w.wst.copy())
        code = forces_of(*st.containers(), 1.0 / self._vunit, self.mp, self.dt, False, False)
        if saved is not None:
            c.hist[...], c.hst[...], w.whist[...], w.wst[...] = saved
        if code != kstatus.OK:
            self._raise(code)
        g = st.grains
        a = g.f * g.gp[:, 1:2] + self.gravity
        alpha = g.tau * g.gp[:, 2:3]
        return a, alpha

    def set_threads(self, threads):
        """Run the next steps on ``threads`` threads (1 to ``chunks``). Nothing else changes:
        the chunks, and so every number of the run, stay as they were."""
        threads = check_threads(threads)
        if threads > self.chunks:
            raise ValueError(f"threads = {threads} exceeds chunks = {self.chunks}: a chunk runs "
                             "on one thread at a time, so raise chunks")
        self.threads = threads

    def run(self, n_steps):
        """Advance by ``n_steps`` time steps. Raises SimulationError when the run goes wrong."""
        n_steps = int(n_steps)
        if n_steps < 0:
            raise ValueError("n_steps: expected >= 0")
        left = n_steps
        force = self._needs_rebuild
        if self.threads > 1:
            numba.set_num_threads(self.threads)
        st = self.state
        cutoff = self.cutoff
        while left > 0:
            status = st.status.status
            done = run_steps(self._method, left, self.dt, self.gc, self.mp,
                             self.dashpot_tolerance, self.gravity,
                             self.skin, self._look, cutoff, st.max_cells, *st.containers(),
                             force,
                             self.rebuild_every_step, self.threads > 1,
                             bool(status[kstatus.ST_PREDICTED]))
            self.step += done
            left -= done
            force = False
            code = int(status[kstatus.ST_CODE])
            if code == kstatus.OK:
                continue
            if code == kstatus.OVERFLOW_BUFFER:
                st.grow_buffer(with_margin(status[kstatus.ST_NEED_M]))
                force = True
            elif code == kstatus.OVERFLOW_NEIGHBORS:
                self._finish_rebuild()
            elif code == kstatus.OVERFLOW_SPILL:
                st.grow_spill(with_margin(status[kstatus.ST_NEED_S]))
            elif code == kstatus.OVERFLOW_DASHPOT:
                self._check_dashpot_list()
            else:
                self._raise(code)
        self._needs_rebuild = False
        return self

    def _raise(self, code):
        st, ev = self.state.status.status, self.state.status.errval
        ids = self.state.grains.ids
        step = self.step + (int(st[kstatus.ST_STEP]) if code != kstatus.ERR_LOST_CONTACT else 0)
        t = step * self.dt
        i = int(ids[st[kstatus.ST_I]])
        where = f"at step {step} (t = {t:.6g} s)"
        if code == kstatus.ERR_NAN:
            raise SimulationError(f"non-finite position or velocity of grain {i} {where}; "
                                  f"the time step may be too large for the damping "
                                  f"(dt = {self.dt:g} s)", step, t, (i,))
        if code == kstatus.ERR_OVERLAP:
            j = int(ids[st[kstatus.ST_J]])
            raise SimulationError(
                f"overlap of grains {i} and {j} is {ev[0]:.4g} m = {ev[0] / ev[1]:.3f} R_eff "
                f"{where}, beyond the limit {self.model.max_overlap} R_eff", step, t, (i, j),
                ev[0])
        if code == kstatus.ERR_WALL_OVERLAP:
            w = int(st[kstatus.ST_WALL])
            raise SimulationError(
                f"overlap of grain {i} with wall {w} ({self.walls[w]!r}) is {ev[0]:.4g} m = "
                f"{ev[0] / ev[1]:.3f} R {where}, beyond the limit {self.model.max_overlap} R "
                f"(did it pass through the wall?)", step, t, (i,), ev[0])
        if code == kstatus.ERR_LOST_CONTACT:
            j = int(ids[st[kstatus.ST_J]])
            raise SimulationError(f"contact of grains {i} and {j} found no neighbour slot "
                                  f"{where} (internal error)", step, t, (i, j))
        raise SimulationError(f"kernel returned unknown status {code} {where}", step, t)

    # ------------------------------------------------------------------ views
    def _unsort(self, a):
        out = np.empty_like(a)
        out[self.state.grains.ids] = a
        return out

    @property
    def time(self):
        """Simulated time, s."""
        return self.step * self.dt

    @property
    def position(self):
        """Grain centres, (N, 3), m."""
        return self._unsort(self.state.grains.tq[0])

    @property
    def velocity(self):
        """Grain velocities, (N, 3), m s-1."""
        return self._unsort(self.state.grains.tq[1] / self._vunit)

    @property
    def angular_velocity(self):
        """Angular velocities, (N, 3), rad s-1."""
        return self._unsort(self.state.grains.rq[1] / self._vunit)

    @property
    def radius(self):
        """Radii, (N,), m."""
        return self._unsort(self.state.grains.gp[:, 0])

    @property
    def mass(self):
        """Masses, (N,), kg."""
        return self._unsort(1.0 / self.state.grains.gp[:, 1])

    @property
    def force(self):
        """Contact force on each grain at the last evaluation, (N, 3), N (with the "implicit"
        integrator without the normal dashpots, which it applies as impulses afterwards)."""
        return self._unsort(self.state.grains.f)

    def kinetic_energy(self):
        """Translational + rotational kinetic energy, J."""
        g = self.state.grains
        v = g.tq[1] / self._vunit
        w = g.rq[1] / self._vunit
        m = 1.0 / g.gp[:, 1]
        inertia = 0.4 * m * g.gp[:, 0] ** 2
        return float(0.5 * np.sum(m * np.sum(v * v, axis=1))
                     + 0.5 * np.sum(inertia * np.sum(w * w, axis=1)))

    def contacts(self):
        """Grain–grain pairs in contact at the last force evaluation, (P, 2) int, original
        indices with i < j."""
        c, ids = self.state.contacts, self.state.grains.ids
        used = int(c.nbs[-1])
        live = c.hst[:used] != 0
        a = ids[list_rows(c)[live]]
        b = ids[c.nb[:used][live]]
        pairs = np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1)
        return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))] if len(pairs) else pairs

    @property
    def n_contacts(self):
        """(grain–grain, grain–wall) contacts at the last force evaluation."""
        st = self.state.status.status
        return int(st[kstatus.ST_PAIR_CONTACTS]), int(st[kstatus.ST_WALL_CONTACTS])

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
        wall_contact_state(self.state.grains, self.state.walls, k, 1.0 / self._vunit, self.mp,
                           out)
        return out[:, 0], out[:, 1], out[:, 2] > 0.5

    def pair_forces(self):
        """The grain–grain contacts at the current state with their force vectors.

        Returns
        -------
        pairs : (P, 2) int64
            Original indices (i, j) of each contact's grains.
        force : (P, 3) float64
            The contact force on grain i, N (grain j gets its opposite): the normal force from
            the overlap and its rate plus the tangential force from the stored spring
            (:mod:`sim.kernels.pairstats`).
        point : (P, 3) float64
            The contact point, m: the middle of the overlap.
        """
        used = int(self.state.contacts.nbs[-1])
        ij = np.zeros((used, 2), dtype=np.int64)
        out = np.zeros((used, 6))
        m = pair_contact_forces(self.state.grains, self.state.contacts, 1.0 / self._vunit,
                                self.mp, ij, out)
        return ij[:m], out[:m, :3], out[:m, 3:]

    def wall_forces(self, wall):
        """The contacts of the grains with ``wall`` (a wall or its index) as force vectors.

        Returns
        -------
        touching : (N,) bool
            The grain touches the wall.
        force : (N, 3) float64
            The wall's force on each grain, N: ``f_n n + F_t`` (zero where not touching).
        normal_force : (N,) float64
            f_n, N.
        tangential : (N, 3) float64
            F_t, N (:mod:`sim.kernels.wallstats`).
        point : (N, 3) float64
            The contact point on the wall, m.
        """
        k = self._wall_index(wall)
        out = np.zeros((self.n, 10))
        wall_contact_forces(self.state.grains, self.state.walls, k, 1.0 / self._vunit, self.mp,
                            out)
        fn, normal, ft, point = out[:, 0], out[:, 1:4], out[:, 4:7], out[:, 7:10]
        touching = np.any(normal != 0.0, axis=1)
        return touching, fn[:, None] * normal + ft, fn, ft, point

    def state_nbytes(self):
        """Bytes held by the engine's arrays (excluding Python objects)."""
        return self.state.nbytes()

    def stats(self, reset=False):
        """The engine's bookkeeping: rebuilds, list entries and capacity, buffer sizes, contacts,
        memory and (implicit integrator) dashpot sweeps, as a :class:`sim.state.EngineStats`;
        ``reset`` restarts the sweep count."""
        return self.state.stats(reset)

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
        w = self.state.walls
        w.wact[k] = 1 if active else 0
        w.whist[:, k, :] = 0.0
        w.wst[:, k] = 0
        w.wnear[:, k] = 0
        if self.state.dashpots:
            w.wlam[:, k] = 0.0
        self._needs_rebuild = True

    def set_wall_velocity(self, wall, vz):
        """Let a vertical cylinder slide along itself at ``vz`` (m s-1, up positive; 0: at
        rest). Its geometry does not change; the contact law sees its contacts' tangential
        velocity relative to the moving surface, ``v_t = v - vz z - (n . v) n - a w x n``
        (:mod:`sim.kernels.wallkin`; the normal part is unchanged, the cylinder's normals
        being horizontal). Every other wall is at rest, and a wall of another shape cannot
        take a velocity. The new speed enters the forces from the next step on (the stored
        accelerations are those of the old one: a lag of one step); a cylinder that slides
        from the start takes its ``velocity`` at construction (:class:`sim.Cylinder`)."""
        k = self._wall_index(wall)
        vz = float(vz)
        if not math.isfinite(vz):
            raise ValueError("set_wall_velocity: expected a finite vz in m s-1")
        w = self.walls[k]
        vertical = isinstance(w, AxisymmetricWall) and w.r0 == w.r1 > 0
        if not vertical:
            raise ValueError(f"set_wall_velocity: {w!r} is not a vertical cylinder; only a "
                             "cylinder can slide along itself")
        self.state.walls.wpar[k, 7] = vz

    def place(self, indices, position, velocity=None):
        """Move grains (original indices) to new positions at the given velocity (default
        rest), without spin; their contact histories are cleared. Used for reinsertion."""
        idx = np.asarray(indices, dtype=np.int64).reshape(-1)
        if idx.size == 0:
            return
        pos = _as_vectors("position", position, idx.size)
        vel = _as_vectors("velocity", velocity, idx.size)
        inv = np.empty(self.n, dtype=np.int64)
        g, c, w = self.state.grains, self.state.contacts, self.state.walls
        inv[g.ids] = np.arange(self.n)
        slots = inv[idx]
        g.tq[0, slots] = pos
        g.tq[1, slots] = vel * self._vunit
        g.tq[2, slots] = self._aunit * self.gravity
        g.tq[3:, slots] = 0.0
        g.rq[:, slots] = 0.0
        w.whist[slots] = 0.0
        w.wst[slots] = 0
        moved = np.zeros(self.n, dtype=bool)
        moved[slots] = True
        used = int(c.nbs[-1])
        touch = moved[list_rows(c)] | moved[c.nb[:used]]
        c.hst[:used][touch] = 0
        c.hist[:used][touch] = 0.0
        if self.state.dashpots:
            c.lam[:used][touch] = 0.0
            w.wlam[slots] = 0.0
        self._needs_rebuild = True
        track = self.state.status.track
        track[1] = max(track[1], float(np.max(np.sum(vel ** 2, axis=1))))

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self):
        """Everything needed to continue the run bit for bit: a dict of array copies (the
        fields of :data:`sim.state.CHECKPOINT`, keyed by field name) and the scalars ``step``
        and ``needs_rebuild``."""
        d = self.state.state_dict()
        d.update(step=self.step, needs_rebuild=self._needs_rebuild)
        return d

    def load_state_dict(self, d):
        """Restore a state from :meth:`state_dict` (same grains, walls and settings).

        Scalars may be 0-d arrays (as read back from an ``.npz``). A ``t0`` entry, written by
        earlier versions and always 0, is accepted when it is 0."""
        if float(d.get("t0", 0.0)) != 0.0:
            raise ValueError(f"checkpoint has t0 = {float(d['t0'])!r}: a start time other "
                             f"than 0 is not supported")
        same_chunks = self.state.load_state_dict(d)
        self.step = int(d["step"])
        self._needs_rebuild = bool(d["needs_rebuild"])
        work = self.state.work
        if same_chunks:                       # the same chunks: bit-exact resume
            most = int(work.chunk[:, 2].max())
            if most > work.spf.shape[1]:
                self.state.grow_spill(with_margin(most))
        else:
            self._check_spill()               # another thread count: new chunks
