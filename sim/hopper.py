"""The paper's experiment: fill a conical hopper, settle, open, discharge with reinsertion,
and accumulate binned velocity fields and the discharged mass (paper, section 2).

One :class:`HopperRun` is one task: a pure function of its :class:`HopperConfig` (seed
included). It checkpoints its whole state atomically at a wall-clock interval and resumes
from the checkpoint bit for bit (:mod:`sim.checkpoint`); where reinserted grains go is the
pure function :func:`sim.reinsertion.reinsert_positions`. It knows nothing of studies, dask
or NetCDF: the result is a :class:`HopperResult` of plain arrays.

Timeline (steps of ``dt``)::

    0 ........ settle ........ | open lid | ...... flow (duration) ...... end
                                  every reinsert_interval: reinsert grains below z_o - 2R
                                  every sample_interval: discharged mass, grains inside;
                                  from average_start on: binned velocity sums
"""
from __future__ import annotations

import json
import math
import os
import time as _time
from dataclasses import dataclass

import numpy as np

from .checkpoint import read_state, write_state
from .hopper_config import MIN_LATTICE_SPACING, HopperConfig  # noqa: F401 (public here too)
from .errors import SimulationError
from .hopper_setup import bin_edges, hopper_geometry, hopper_walls, lattice_fill
from .reinsertion import NO_REINSERTION, ReinsertionError, parking_slots, reinsert_positions
from .simulation import Simulation
from .stress import STRESS_COMPONENTS, contact_stress_profile, slice_volumes
from .kernels.binning import (ALONG_HEIGHT, ALONG_RHO, VelocityAccumulators,
                              WallContactAccumulators, accumulate_sample,
                              accumulate_wall_contacts)
from .kernels.binning_silo import accumulate_sample_silo

#: time series recorded at every snapshot (and at the opening)
SERIES = ("time", "discharged_mass", "n_inside", "discharged_count", "reinserted_count")


@dataclass
class HopperResult:
    """Accumulated fields and time series of one hopper task (plain numpy arrays).

    Shapes: B = n_blocks, NRHO radial bins, NR x NZ field cells, NPHI polar-angle columns,
    3 components (rho, phi, theta), NT samples of the discharge clock, N grains.
    """

    config: HopperConfig
    rho_edges: np.ndarray          # (NRHO + 1,) m
    r_edges: np.ndarray            # (NR + 1,) m
    z_edges: np.ndarray            # (NZ + 1,) m
    center_n: np.ndarray           # (B, NRHO)
    center_sum_v: np.ndarray       # (B, NRHO, 3) m s-1
    center_sum_v2: np.ndarray      # (B, NRHO, 3) m2 s-2
    wall_n: np.ndarray
    wall_sum_v: np.ndarray
    wall_sum_v2: np.ndarray
    field_n: np.ndarray            # (B, NR, NZ)
    field_sum_v: np.ndarray        # (B, NR, NZ, 3) m s-1
    time: np.ndarray               # (NT,) s since the orifice opened
    discharged_mass: np.ndarray    # (NT,) kg, cumulative
    n_inside: np.ndarray           # (NT,)
    center_sum_speed: np.ndarray = None   # (B, NRHO) m s-1, sum of |v|
    wall_sum_speed: np.ndarray = None     # (B, NRHO) m s-1
    phi_edges: np.ndarray = None          # (NPHI + 1,) rad
    grid_n: np.ndarray = None             # (B, NRHO, NPHI)
    grid_sum_v: np.ndarray = None         # (B, NRHO, NPHI, 3) m s-1
    grid_sum_speed: np.ndarray = None     # (B, NRHO, NPHI) m s-1
    wallc_n: np.ndarray = None            # (B, NRHO) grain–cone contacts
    wallc_sum_ratio: np.ndarray = None    # (B, NRHO) sum of |F_t|/f_n
    wallc_sliding: np.ndarray = None      # (B, NRHO) sliding contacts
    wallc_sum_fn: np.ndarray = None       # (B, NRHO) N, sum of f_n
    #: silo only: the normal forces of the grain–cylinder contacts of the settled bed at the
    #: opening, binned along the height above the orifice plane (the rho bins' edges)
    settled_wall_fn: np.ndarray = None    # (NRHO,) N, sum of f_n
    settled_wall_contacts: np.ndarray = None  # (NRHO,) contacts
    settled_top: float = float("nan")     # m, height of the settled bed's surface
    #: silo only: the vertical force the settled bed puts on its floor at the opening, the
    #: bottom and the closed orifice's lid together, N: sum over their contacts of f_n n_z
    #: (the floor's normal is vertical on a flat bottom; on a cone the normal's vertical
    #: part); the apparent mass of Janssen's experiment is it over g
    settled_bottom_load: float = float("nan")
    #: silo only, at the opening, along the height bins: the grain–cylinder contacts' friction,
    #: the sum of the vertical components F_t,z of their tangential forces on the grains (N,
    #: positive up: the wall carries the bed) and the sum of |F_t| (N)
    settled_wall_ft_z: np.ndarray = None  # (NRHO,) N
    settled_wall_ft: np.ndarray = None    # (NRHO,) N
    #: silo only, at the opening: the bed's mean contact stress per height bin
    #: (sim.stress.contact_stress_profile; components sim.stress.STRESS_COMPONENTS, Pa,
    #: compression positive) and the contacts it sums
    settled_stress: np.ndarray = None     # (NRHO, 4) Pa
    settled_stress_contacts: np.ndarray = None  # (NRHO,) contacts
    final_position: np.ndarray = None     # (N, 3) m, at the end of the run
    final_velocity: np.ndarray = None     # (N, 3) m s-1
    grain_radius: np.ndarray = None       # (N,) m
    discharged_count: np.ndarray = None   # (NT,) net grains that crossed the orifice plane
    reinserted_count: np.ndarray = None   # (NT,) grains reinserted so far
    n_reinserted: int = 0
    #: per phase ("settle", "flow") of the steps this process ran (since the resume, for a
    #: resumed task): {"steps", "wall_s" (protocol included), "engine_s" (inside
    #: Simulation.run), "rebuilds" (neighbour-list rebuilds)}
    phase_timing: dict = None
    kinetic_energy_at_opening: float = 0.0
    cone_height: float = 0.0
    wall_time: float = 0.0
    particle_steps_per_s: float = 0.0
    steps: int = 0
    resumed: bool = False
    #: the engine's threads over the run: ``[[t, threads], ...]``, t the simulated time (s
    #: since the run began, settling included) from which it ran on that many threads; one
    #: entry when the count never changed (checkpoints and resumes included)
    thread_log: list = None
    #: the neighbour list's skin (m) and look-ahead (steps; :class:`sim.Simulation`)
    skin: float = float("nan")
    skin_lookahead: int = 0


# -------------------------------------------------------------------- the run

class HopperRun:
    """One hopper task: build, settle, open, discharge, accumulate; checkpoint and resume.

    Parameters
    ----------
    cfg : HopperConfig
    checkpoint_path : path-like, optional
        Where the full state is saved (atomically) every ``checkpoint_interval`` wall
        seconds; if the file exists and matches ``cfg``, the run resumes from it.
    checkpoint_interval : float
        Wall-clock seconds between checkpoints (0: at every snapshot).
    progress : callable, optional
        Called as ``progress(dict)`` every ``progress_interval`` wall seconds with keys
        ``phase``, ``sim_time``, ``total_time``, ``wall_s``, ``n_inside``, ``discharged_mass``.
    threads : int
        Threads of the engine's kernels, at most ``cfg.chunks`` (see :class:`sim.Simulation`;
        the numbers of the run do not depend on them).
    threads_request : callable, optional
        Called as ``threads_request()`` every ``progress_interval`` wall seconds; an integer
        other than the engine's thread count moves the run onto that many threads, at most
        ``cfg.chunks`` (:meth:`set_threads`), ``None`` leaves it.
    """

    def __init__(self, cfg: HopperConfig, checkpoint_path=None, checkpoint_interval=600.0,
                 progress=None, progress_interval=2.0, skin=None, threads=1,
                 threads_request=None):
        self.cfg = cfg
        self.skin = skin
        self.threads_request = threads_request
        self.checkpoint_path = None if checkpoint_path is None else os.fspath(checkpoint_path)
        self.checkpoint_interval = float(checkpoint_interval)
        self.progress = progress
        self.progress_interval = float(progress_interval)
        self.rng = np.random.default_rng(cfg.seed)
        self.thread_log = []
        self._build(skin, threads)
        self.resumed = False
        if self.checkpoint_path and os.path.exists(self.checkpoint_path):
            self.load_checkpoint(self.checkpoint_path)
            self.resumed = True
        self._log_threads()

    # ---------------------------------------------------------------- set-up
    def _build(self, skin, threads):
        cfg = self.cfg
        pos, self.height = lattice_fill(cfg)
        n = len(pos)
        if n < cfg.n_grains:  # pragma: no cover - lattice_fill guarantees n_grains sites
            raise ValueError("lattice_fill returned too few sites")
        radius = cfg.radius * self.rng.uniform(1 - cfg.polydispersity, 1 + cfg.polydispersity,
                                               n)
        vel = self.rng.normal(0.0, cfg.initial_speed, (n, 3))
        walls = hopper_walls(cfg, self.height)
        self.cone, self.lid = walls[0], walls[1]   # the cone, or a silo's bottom; the lid
        self.cylinder = walls[2] if cfg.is_silo else None
        #: the walls the wall band and the wall-contact diagnostic see: the cone; a silo's
        #: cylinder and its conical bottom (the flat bottom is not a side wall)
        self.side_walls = ([self.cone] if not cfg.is_silo else
                           [self.cone, self.cylinder] if cfg.alpha_deg > 0 else [self.cylinder])
        self.geometry = hopper_geometry(cfg, self.height)
        #: a draining run's parking slots (reinsertion "off"), else None
        self.parking = (parking_slots(n, self.geometry) if cfg.reinsertion == NO_REINSERTION
                        else None)
        self.sim = Simulation(pos, radius, cfg.model, density=cfg.density, velocity=vel,
                              walls=list(walls), gravity=(0.0, 0.0, -cfg.gravity),
                              dt=cfg.dt, integrator=cfg.integrator, skin=skin,
                              threads=threads, chunks=cfg.chunks,
                              dashpot_tolerance=cfg.dashpot_tolerance)
        self.mass = self.sim.mass            # original order, kg
        self.rho_edges, self.r_edges, self.z_edges = bin_edges(cfg, self.height)
        B, nrho = cfg.n_blocks, len(self.rho_edges) - 1
        nr, nz = len(self.r_edges) - 1, len(self.z_edges) - 1
        nphi = cfg.phi_cells
        self.phi_edges = np.linspace(0.0, cfg.phi_wall, nphi + 1)
        self.acc = VelocityAccumulators.zeros(B, nrho, nr, nz, nphi)
        self.wall_acc = WallContactAccumulators.zeros(B, nrho)
        self.settled_wall = np.zeros((2, nrho))   # silo: [sum f_n (N), contacts] at opening
        # silo, at opening: the cylinder's friction [sum F_t,z (N), sum |F_t| (N)] and the
        # bed's contact stress (sim.stress, Pa) with its contacts per height bin
        self.settled_wall_friction = np.zeros((2, nrho))
        self.settled_stress = np.zeros((nrho, len(STRESS_COMPONENTS)))
        self.settled_stress_contacts = np.zeros(nrho)
        self.settled_top = float("nan")
        self.settled_bottom_load = float("nan")    # silo: N, on the bottom and the lid
        self.settle_steps = cfg.steps(cfg.settle_time)
        # a flat silo's floor lowered over the settling's last floor_drop_time: in the
        # floor's frame, the cylinder slides up at floor_drop / floor_drop_time
        self.drop_steps = cfg.steps(cfg.floor_drop_time) if cfg.floor_drop > 0 else 0
        self.drop_from = self.settle_steps - self.drop_steps
        self.flow_steps = cfg.steps(cfg.duration)
        self.sample_every = cfg.steps(cfg.sample_interval)
        self.reinsert_every = cfg.steps(cfg.reinsert_interval)
        self.average_from = cfg.steps(cfg.average_start)
        self.opened = False
        self.above = np.ones(n, dtype=bool)  # grain centre above the orifice plane
        self.discharged = 0.0                # kg, net through the orifice plane
        self.crossed = 0                     # grains, net through the orifice plane
        self.n_reinserted = 0
        self.ke_open = float("nan")
        self.series = {k: [] for k in SERIES}
        self.wall_time_before = 0.0

    # ---------------------------------------------------------------- helpers
    @property
    def flow_step(self):
        """Steps since the orifice opened (negative while settling)."""
        return self.sim.step - self.settle_steps

    def _check_inside(self):
        """Stop with a diagnosis when a grain is where it cannot be."""
        cfg = self.cfg
        x = self.sim.position
        r = np.hypot(x[:, 0], x[:, 1])
        z = x[:, 2]
        r_wall = cfg.wall_radius(z)          # z / tan(alpha) on the cone
        outside = (z > cfg.z_orifice + cfg.r_max) & (z < self.height) & \
            (r > r_wall + 0.5 * cfg.radius)
        if not self.opened:
            outside |= z < cfg.z_orifice - 0.5 * cfg.radius
        if outside.any():
            i = int(np.flatnonzero(outside)[0])
            raise SimulationError(
                f"grain {i} is outside the {cfg.shape if cfg.is_silo else 'hopper'} at t = "
                f"{self.sim.time:.6g} s: position "
                f"{x[i].round(5).tolist()} m, cylindrical radius {r[i]:.5g} m, the wall there "
                f"is at {r_wall[i]:.5g} m"
                + ("" if self.opened else " (the orifice is closed)"),
                self.sim.step, self.sim.time, (i,))

    def _count_crossings(self):
        """Account for the grains that crossed the orifice plane since the last call (net
        downwards): adds to ``discharged`` (kg) and ``crossed`` (grains)."""
        z = self.sim.position[:, 2]
        now_above = z >= self.cfg.z_orifice
        down = self.above & ~now_above
        up = ~self.above & now_above
        self.above = now_above
        self.discharged += float(self.mass[down].sum() - self.mass[up].sum())
        self.crossed += int(down.sum()) - int(up.sum())

    def reinsert(self):
        """Put every grain more than one diameter below the orifice back on the top surface
        of the material, at rest, overlapping nothing (paper, section 2). Returns the count.

        Where each goes is :func:`sim.reinsertion.reinsert_positions` (the rule
        ``cfg.reinsertion``, the run's random generator); a grain that finds no place stops
        the run with a :class:`sim.SimulationError`. With ``reinsertion = "off"`` nothing goes
        back: the grains are parked at rest in their slots beside the vessel
        (:func:`sim.reinsertion.parking_slots`), and the count is 0.
        """
        if self.parking is not None:
            gone = np.flatnonzero(self.sim.position[:, 2]
                                  < self.cfg.z_orifice - 2.0 * self.cfg.radius)
            self.sim.place(gone, self.parking[gone])
            return 0
        try:
            gone, placed = reinsert_positions(self.sim.position, self.sim.radius, self.geometry,
                                              self.cfg.reinsertion, self.rng)
        except ReinsertionError as e:
            raise SimulationError(
                f"could not reinsert grain {e.grain} without overlap at t = "
                f"{self.sim.time:.6g} s (highest grain at {e.top:.4g} m, cone top at "
                f"{e.height:.4g} m): the hopper is too full for {self.cfg.n_grains} grains",
                self.sim.step, self.sim.time, (e.grain,)) from None
        if gone.size == 0:
            return 0
        self.sim.place(gone, placed)
        self.above[gone] = True
        self.n_reinserted += int(gone.size)
        return int(gone.size)

    def _sample(self):
        """One snapshot: discharge clock and (inside the window) binned velocities."""
        cfg = self.cfg
        self._count_crossings()
        x = self.sim.position
        self._record(self.flow_step * cfg.dt, int((x[:, 2] >= cfg.z_orifice).sum()))
        if self.flow_step >= self.average_from:
            window = max(1, self.flow_steps - self.average_from)
            block = min(cfg.n_blocks - 1,
                        (self.flow_step - self.average_from) * cfg.n_blocks // window)
            if cfg.is_silo:
                accumulate_sample_silo(x, self.sim.velocity, int(block), cfg.z_orifice,
                                       cfg.tan_alpha, cfg.silo_radius, cfg.band_width,
                                       cfg.radial_bin, cfg.cell_size, *self.acc)
                for wall in self.side_walls:
                    fn, ft, sliding = self.sim.wall_contacts(wall)
                    accumulate_wall_contacts(x, fn, ft, sliding, int(block), ALONG_HEIGHT,
                                             cfg.z_orifice, cfg.radial_bin, *self.wall_acc)
                return
            accumulate_sample(x, self.sim.velocity, int(block), cfg.z_orifice, cfg.tan_alpha,
                              cfg.band_width, cfg.radial_bin, cfg.cell_size,
                              cfg.phi_wall / cfg.phi_cells, *self.acc)
            fn, ft, sliding = self.sim.wall_contacts(self.cone)
            accumulate_wall_contacts(x, fn, ft, sliding, int(block), ALONG_RHO, 0.0,
                                     cfg.radial_bin, *self.wall_acc)

    def _next_event(self):
        """Steps to run until the next snapshot, reinsertion, opening or the end. The settling
        phase runs in chunks of one sample interval too, so that it reports progress, checks
        the grains and checkpoints like the flow (a paper-size settle is minutes long)."""
        s = self.sim.step
        if s < self.settle_steps:
            n = min(self.settle_steps - s, self.sample_every)
            if self.drop_steps and s < self.drop_from:
                n = min(n, self.drop_from - s)  # the cylinder starts to slide there
            return n
        f = self.flow_step
        to_sample = self.sample_every - f % self.sample_every
        to_reinsert = self.reinsert_every - f % self.reinsert_every
        return min(to_sample, to_reinsert, self.flow_steps - f)

    def set_threads(self, threads: int) -> bool:
        """Move the run onto ``threads`` engine threads (at most ``cfg.chunks``: more are
        taken as that many) from its next step; the chunks stay, so the run's numbers are
        those it would have given on its first thread count, bit for bit. Returns whether
        the count changed."""
        threads = max(1, min(int(threads), self.cfg.chunks))
        if threads == self.sim.threads:
            return False
        self.sim.set_threads(threads)
        self._log_threads()
        return True

    def _log_threads(self):
        """Add ``[t, threads]`` to :attr:`thread_log` when the engine's thread count differs
        from the last one logged (t: simulated s since the run began)."""
        if not self.thread_log or self.thread_log[-1][1] != self.sim.threads:
            self.thread_log.append([round(self.sim.step * self.cfg.dt, 12), self.sim.threads])

    # ---------------------------------------------------------------- main loop
    @property
    def done(self):
        return self.opened and self.flow_step >= self.flow_steps

    def run(self):
        """Run (or continue) to the end; returns a :class:`HopperResult`."""
        t_wall0 = _time.perf_counter()
        last_ckpt = last_prog = t_wall0
        step0 = self.sim.step
        total_steps = self.settle_steps + self.flow_steps
        timing = {ph: {"steps": 0, "wall_s": 0.0, "engine_s": 0.0, "rebuilds": 0}
                  for ph in ("settle", "flow")}
        t_loop = t_wall0
        while not self.done:
            if not self.opened and self.sim.step >= self.settle_steps:
                self._open()
                continue
            phase = timing["flow" if self.opened else "settle"]
            self._set_cylinder_slide()
            n = self._next_event()
            rebuilds0 = self.sim.stats().rebuilds
            t_engine = _time.perf_counter()
            self.sim.run(n)
            phase["engine_s"] += _time.perf_counter() - t_engine
            phase["rebuilds"] += self.sim.stats().rebuilds - rebuilds0
            phase["steps"] += n
            if self.opened:
                f = self.flow_step
                if f % self.reinsert_every == 0:
                    self._count_crossings()      # before the grains are moved back up
                    self.reinsert()
                if f % self.sample_every == 0:
                    self._sample()
            self._check_inside()
            now = _time.perf_counter()
            if now - last_prog >= self.progress_interval:
                last_prog = now
                if self.progress is not None:
                    self._report("settle" if not self.opened else "flow", now - t_wall0)
                want = self.threads_request() if self.threads_request is not None else None
                if want is not None:
                    self.set_threads(want)
            if self.checkpoint_path and now - last_ckpt >= self.checkpoint_interval:
                last_ckpt = now
                self.save_checkpoint(self.checkpoint_path, now - t_wall0)
            now = _time.perf_counter()
            phase["wall_s"] += now - t_loop
            t_loop = now
        wall = _time.perf_counter() - t_wall0
        steps_done = self.sim.step - step0
        if self.progress is not None:
            self._report("done", wall)
        return self._result(wall, steps_done, total_steps, timing)

    def _record(self, t, n_inside):
        self.series["time"].append(t)
        self.series["discharged_mass"].append(self.discharged)
        self.series["n_inside"].append(n_inside)
        self.series["discharged_count"].append(self.crossed)
        self.series["reinserted_count"].append(self.n_reinserted)

    def _record_settled_wall(self):
        """Silo: the settled bed's grain–cylinder normal forces along the height, and its
        surface (the mean height of the 1 % highest grains), just before the lid opens: the
        data of Janssen's law."""
        x = self.sim.position
        self.settled_top = float(np.mean(np.sort(x[:, 2])[-max(1, len(x) // 100):]))
        fn, _, _ = self.sim.wall_contacts(self.cylinder)
        touching = fn > 0
        h = x[touching, 2] - self.cfg.z_orifice
        edges = self.rho_edges
        self.settled_wall[0] = np.histogram(h, bins=edges, weights=fn[touching])[0]
        self.settled_wall[1] = np.histogram(h, bins=edges)[0]
        # the floor: the bottom (its normal tilted by alpha from the vertical) and the lid
        # (a flat disk); the tangential forces' vertical part is left out: zero on a flat
        # floor, the floor's friction on a cone
        cos_a = math.cos(math.radians(self.cfg.alpha_deg))
        fn_bottom, _, _ = self.sim.wall_contacts(self.cone)
        fn_lid, _, _ = self.sim.wall_contacts(self.lid)
        self.settled_bottom_load = float(fn_bottom.sum() * cos_a + fn_lid.sum())
        touching, _, _, ft, _ = self.sim.wall_forces(self.cylinder)
        h_t = x[touching, 2] - self.cfg.z_orifice
        self.settled_wall_friction[0] = np.histogram(h_t, bins=edges, weights=ft[touching, 2])[0]
        self.settled_wall_friction[1] = np.histogram(
            h_t, bins=edges, weights=np.linalg.norm(ft[touching], axis=1))[0]
        profile = self._contact_stress()
        self.settled_stress = profile.stress
        self.settled_stress_contacts = profile.contacts.astype(float)

    def _contact_stress(self):
        """The bed's contact stress by height above the orifice plane, now
        (:func:`sim.stress.contact_stress_profile`: every grain–grain contact and every
        contact with a wall, over the vessel's slice volumes)."""
        x = self.sim.position
        pairs, force, point = self.sim.pair_forces()
        forces, branches, points = [force], [x[pairs[:, 0]] - x[pairs[:, 1]]], [point]
        for wall in (self.cone, self.lid, self.cylinder):
            touching, f, _, _, c = self.sim.wall_forces(wall)
            forces.append(f[touching])
            branches.append(x[touching] - c[touching])
            points.append(c[touching])
        z_o = self.cfg.z_orifice
        shifted = [p - np.array([0.0, 0.0, z_o]) for p in points]
        volume = slice_volumes(self.rho_edges, lambda h: self.cfg.wall_radius(h + z_o))
        return contact_stress_profile(np.concatenate(forces), np.concatenate(branches),
                                      np.concatenate(shifted), self.rho_edges, volume)

    def _set_cylinder_slide(self):
        """``floor_drop``: over the settling's last ``floor_drop_time`` the floor goes down by
        ``floor_drop`` relative to the cylinder, with the bed on it. The run does it in the
        floor's frame, where gravity is unchanged at a constant speed and no geometry moves:
        the cylinder slides up along itself at u = floor_drop / floor_drop_time
        (:meth:`sim.Simulation.set_wall_velocity`) and the bed, held by the floor, rubs along
        it. At rest before; the settled bed is
        recorded at the opening while it still slides (the state of slow steady motion that
        Janssen's theory describes), and the cylinder stops then."""
        if not self.drop_steps:
            return
        s = self.sim.step
        sliding = self.drop_from <= s < self.settle_steps
        u = self.cfg.floor_drop / self.cfg.floor_drop_time if sliding else 0.0
        self.sim.set_wall_velocity(self.cylinder, u)

    def _open(self):
        if self.cfg.is_silo:
            self._record_settled_wall()         # with floor_drop: while the wall still slides
        if self.drop_steps:
            self.sim.set_wall_velocity(self.cylinder, 0.0)
        self.ke_open = self.sim.kinetic_energy()
        self.sim.set_wall_active(self.lid, False)
        self.opened = True
        self.above = self.sim.position[:, 2] >= self.cfg.z_orifice
        self._record(0.0, int(self.above.sum()))

    def _report(self, phase, wall_s):
        cfg = self.cfg
        self.progress({
            "phase": phase,
            "sim_time": self.sim.time,
            "total_time": cfg.settle_time + cfg.duration,
            "wall_s": wall_s + self.wall_time_before,
            "n_inside": self.series["n_inside"][-1] if self.opened else cfg.n_grains,
            "discharged_mass": self.discharged,
            "kinetic_energy_at_opening": self.ke_open,
        })

    def _result(self, wall, steps_done, total_steps, timing=None):
        cfg = self.cfg
        pss = cfg.n_grains * steps_done / wall if wall > 0 else float("nan")
        return HopperResult(
            config=cfg, rho_edges=self.rho_edges, r_edges=self.r_edges, z_edges=self.z_edges,
            phi_edges=self.phi_edges, **self.acc._asdict(), **self.wall_acc._asdict(),
            final_position=self.sim.position, final_velocity=self.sim.velocity,
            grain_radius=self.sim.radius, skin=self.sim.skin,
            skin_lookahead=self.sim.skin_lookahead,
            time=np.array(self.series["time"]),
            discharged_mass=np.array(self.series["discharged_mass"]),
            n_inside=np.array(self.series["n_inside"], dtype=np.int64),
            discharged_count=np.array(self.series["discharged_count"], dtype=np.int64),
            reinserted_count=np.array(self.series["reinserted_count"], dtype=np.int64),
            n_reinserted=self.n_reinserted, phase_timing=timing,
            **({"settled_wall_fn": self.settled_wall[0].copy(),
                "settled_wall_contacts": self.settled_wall[1].copy(),
                "settled_top": self.settled_top,
                "settled_bottom_load": self.settled_bottom_load,
                "settled_wall_ft_z": self.settled_wall_friction[0].copy(),
                "settled_wall_ft": self.settled_wall_friction[1].copy(),
                "settled_stress": self.settled_stress.copy(),
                "settled_stress_contacts": self.settled_stress_contacts.copy()}
               if cfg.is_silo else {}),
            kinetic_energy_at_opening=self.ke_open, cone_height=self.height,
            wall_time=wall + self.wall_time_before, particle_steps_per_s=pss,
            steps=total_steps, resumed=self.resumed,
            thread_log=[list(x) for x in self.thread_log])

    # ---------------------------------------------------------------- checkpoints
    def state_dict(self, wall_s=0.0):
        """The whole state of the run as named arrays: what a checkpoint holds.

        Parameters
        ----------
        wall_s : float
            Wall seconds of this session of the run, added to those before it, s.

        Returns
        -------
        dict of str to ndarray
            ``sim__<key>`` the engine's :meth:`sim.Simulation.state_dict`; ``acc__<field>``
            the velocity and wall-contact accumulators (the fields of
            :class:`~sim.kernels.binning.VelocityAccumulators` and
            :class:`~sim.kernels.binning.WallContactAccumulators`); ``meta`` a 0-d string
            array, JSON of the configuration's fingerprint, the random generator's state, the
            discharge counters, the time series, the wall time so far (s) and the thread log
            (:attr:`HopperResult.thread_log`); ``above`` (N,) bool, the grain centres above
            the orifice plane.
        """
        state = {f"sim__{k}": np.asarray(v) for k, v in self.sim.state_dict().items()}
        state.update({f"acc__{k}": v for k, v in
                      {**self.acc._asdict(), **self.wall_acc._asdict()}.items()})
        meta = {
            "fingerprint": self.cfg.fingerprint(),
            "rng": self.rng.bit_generator.state,
            "opened": self.opened,
            "discharged": self.discharged,
            "crossed": self.crossed,
            "n_reinserted": self.n_reinserted,
            "ke_open": self.ke_open,
            "series": self.series,
            "wall_time": self.wall_time_before + wall_s,
            "threads": self.thread_log,
        }
        state["meta"] = np.array(json.dumps(meta))
        state["above"] = self.above
        if self.cfg.is_silo:
            state["settled_wall"] = self.settled_wall
            state["settled_top"] = np.array(self.settled_top)
            state["settled_bottom_load"] = np.array(self.settled_bottom_load)
            state["settled_wall_friction"] = self.settled_wall_friction
            state["settled_stress"] = self.settled_stress
            state["settled_stress_contacts"] = self.settled_stress_contacts
        return state

    def load_state_dict(self, state, source="the state"):
        """Restore the run (built from the same configuration) from a :meth:`state_dict`.

        Parameters
        ----------
        state : mapping of str to ndarray
            As :meth:`state_dict` gives it (scalars may be 0-d arrays).
        source : str
            What ``state`` was read from, for the error message.

        Raises
        ------
        ValueError
            ``state`` belongs to other parameters (its fingerprint differs); nothing is
            changed then.
        """
        meta = json.loads(str(state["meta"]))
        if meta["fingerprint"] != self.cfg.fingerprint():
            raise ValueError(f"{source} belongs to other parameters; remove it "
                             f"or run with the parameters it was made with")
        # scalars come back as 0-d arrays, which Simulation.load_state_dict accepts
        self.sim.load_state_dict({k[5:]: state[k] for k in state if k.startswith("sim__")})
        self.acc, self.wall_acc = (
            kind(*(np.array(state[f"acc__{k}"]) for k in kind._fields))
            for kind in (VelocityAccumulators, WallContactAccumulators))
        self.above = np.array(state["above"])
        if self.cfg.is_silo:
            self.settled_wall = np.array(state["settled_wall"])
            self.settled_top = float(state["settled_top"])
            # (a checkpoint older than the floor's load: unknown)
            self.settled_bottom_load = float(state.get("settled_bottom_load", np.nan))
            # (a checkpoint older than the contact stress: unknown)
            for key in ("settled_wall_friction", "settled_stress", "settled_stress_contacts"):
                old = getattr(self, key)
                setattr(self, key, np.array(state[key]) if key in state
                        else np.full_like(old, np.nan))
        self.rng.bit_generator.state = meta["rng"]
        self.opened = meta["opened"]
        self.discharged = meta["discharged"]
        self.crossed = meta["crossed"]
        self.n_reinserted = meta["n_reinserted"]
        self.ke_open = meta["ke_open"]
        self.series = meta["series"]
        self.wall_time_before = meta["wall_time"]
        # (a checkpoint written before the log existed: the threads before it are unknown)
        self.thread_log = [list(x) for x in meta.get("threads", [])]

    def save_checkpoint(self, path, wall_s=0.0):
        """Write the whole state (:meth:`state_dict`) to ``path`` atomically
        (:func:`sim.checkpoint.write_state`); ``wall_s``: wall seconds of this session of the
        run, added to those before it."""
        write_state(self.state_dict(wall_s), path)

    def load_checkpoint(self, path):
        """Restore the state from the checkpoint ``path`` (:func:`sim.checkpoint.read_state`)
        of a run of the same configuration; ValueError when its fingerprint differs."""
        self.load_state_dict(read_state(path), source=f"checkpoint {path}")
