"""The engine's state: five named containers of arrays, their allocation, growth and checkpoint.

Every array the kernels read or write belongs to exactly one of these NamedTuples (Numba
accepts them as kernel arguments; the kernels read their fields by name). Each class
docstring is the legend of its fields: meaning, unit, dtype and shape. Shapes use

* N: grains; V: stored integrator values (5 for Gear, 3 for Verlet);
* E: neighbour-list entries allowed (grows); W: walls; P: wall parameters
  (:func:`sim.walls.pack_walls`);
* M: contact-buffer rows (grows); C: cells allowed (``max_cells``);
* T: row chunks (fixed for a run, whatever its threads: :class:`sim.Simulation` ``chunks``);
  S: spill rows per chunk (grows).

Grains live in *slots* that are re-sorted by cell at every neighbour-list rebuild: every
per-grain array is in slot order, and ``Grains.ids[p]`` is the original index of the grain in
slot p.

A fixed-size array never drops anything: a kernel that would write past its end stops, sets
an ``OVERFLOW_*`` code and the size it needs in ``Status.status`` (see
:mod:`sim.kernels.neighbors`), and :class:`EngineState` replaces the array by a larger one
(``NamedTuple._replace``) before the kernel is called again.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .kernels import status as kstatus
from .kernels.neighbors import even_sections
from .kernels.status import with_margin
from .kernels.dashlist import DP_COLUMNS
from .kernels.forces import CW_SIZE


class Grains(NamedTuple):
    """Per-grain state, slot order.

    Fields
    ------
    tq : (V, N, 3) float64
        Translational integrator state. Gear: scaled derivatives ``tq[k] = dt^k/k! d^k x/dt^k``
        (m), so ``tq[0]`` is the position (m), ``tq[1] = dt v``, ``tq[2] = dt^2/2 a``. Verlet:
        ``tq[0]`` position (m), ``tq[1]`` velocity (m s-1), ``tq[2]`` acceleration (m s-2).
    rq : (V, N, 3) float64
        Rotational state, the same scheme on a rotation vector (rad): Gear ``rq[1] = dt omega``,
        Verlet ``rq[1] = omega`` (rad s-1), ``rq[2] = d omega/dt`` (rad s-2). ``rq[0]`` has no
        physical use for spheres.
    gp : (N, 3) float64
        Grain constants ``[radius (m), 1/mass (kg-1), 1/moment of inertia (kg-1 m-2)]``; the
        last is 0 for grains whose rotation is locked.
    ids : (N,) int64
        Original index of the grain in each slot.
    xref : (N, 3) float64
        Positions at the last neighbour-list rebuild, m (the skin criterion).
    f : (N, 3) float64
        Contact force on each grain at the last evaluation, N (gravity excluded).
    tau : (N, 3) float64
        Contact torque on each grain at the last evaluation, N m.
    """
    tq: np.ndarray
    rq: np.ndarray
    gp: np.ndarray
    ids: np.ndarray
    xref: np.ndarray
    f: np.ndarray
    tau: np.ndarray


class Contacts(NamedTuple):
    """The Verlet half list and the grain–grain contact springs, slot order, in compressed
    rows (CSR): the entries of row p are ``nbs[p]:nbs[p + 1]``.

    Row p holds the grains q > p closer than ``R_p + R_q + skin`` at the last rebuild; a pair's
    spring lives in the row of its lower slot. The rows are packed, so the arrays hold the
    list's entries plus a margin, whatever the longest row (E: entry capacity, grows on
    overflow).

    Fields
    ------
    nbs : (N + 1,) int64
        Row starts: the entries of row p are ``nbs[p]:nbs[p + 1]``; ``nbs[N]`` is the number of
        entries.
    nb : (E,) int32
        Neighbour slot of each entry.
    hist : (E, 3) float64
        Tangential spring ``zeta`` of the entry's pair, m (paper eq. 4); 0 without contact.
    hst : (E,) int8
        State of that contact: 0 no contact, 1 sticking, 2 sliding
        (:data:`sim.kernels.contact.NO_CONTACT`, ``STICKING``, ``SLIDING``).
    lam : (E,) float64, or (0,) for the explicit integrators
        The "implicit" integrator's normal dashpot impulse of the pair over the last step, N s
        (:mod:`sim.kernels.dissipation`): the next solve's warm start, carried through
        rebuilds with the spring and checkpointed (0 without contact).
    """
    nbs: np.ndarray
    nb: np.ndarray
    hist: np.ndarray
    hst: np.ndarray
    lam: np.ndarray


class Walls(NamedTuple):
    """The walls and the grain–wall contacts.

    Fields
    ------
    wkind : (W,) int64
        Geometry code of each wall (:mod:`sim.kernels.wallgeom`).
    wpar : (W, P) float64
        Geometry parameters of each wall (m, or unit vectors; :func:`sim.walls.pack_walls`).
    wact : (W,) int8
        1 for an active wall, 0 for a switched-off one (an opened lid).
    wnear : (N, W) int8
        1 where the grain was within ``R + skin`` of the wall at the last rebuild (or in
        contact with it): only these pairs are evaluated.
    whist : (N, W, 3) or (N, W, 4) float64
        Tangential spring of each grain–wall contact, m; with ``[wall] spring_length`` (the
        model's finite ``WallContact.spring_length``) a fourth column holds the path its
        contact point has slid since the spring began, m
        (:func:`sim.kernels.contact.wall_spring_path`).
    wst : (N, W) int8
        State of each grain–wall contact: 0 none, 1 sticking, 2 sliding.
    wlam : (N, W) float64, or (N, 0) for the explicit integrators
        The implicit integrator's grain–wall dashpot impulses over the last step, N s (as
        ``Contacts.lam``).
    """
    wkind: np.ndarray
    wpar: np.ndarray
    wact: np.ndarray
    wnear: np.ndarray
    whist: np.ndarray
    wst: np.ndarray
    wlam: np.ndarray


class Work(NamedTuple):
    """Work arrays of the rebuild and of the threaded force kernels (no physical state, except
    ``grid`` and ``chunk``, which a bit-exact resume needs).

    Fields
    ------
    grid : (7,) float64
        Cell grid of the last rebuild, ``[x0, y0, z0 (m), cell side (m), nx, ny, nz]``.
    cell_start : (C + 2,) int64
        After a rebuild the grains of cell c are the slots ``cell_start[c+1]:cell_start[c+2]``.
    cell_of : (N,) int64
        Cell of each slot.
    order : (N,) int64
        Sorting permutation of the last rebuild: new slot p <- old slot ``order[p]``.
    new_of_old : (N,) int64
        Its inverse.
    scratch : (N, 3) float64
        Scratch rows of the permutation (floating-point arrays).
    iscratch : (N,) int64
        Scratch row: of the permutation (integer arrays), then the rows' lengths during a
        build, then their costs during a partition.
    cb_i, cb_j : (M,) int32
        Contact buffer: the slots of each live contact, carried through a rebuild.
    cb_z : (M, 4) float64
        Its spring (m), and its dashpot impulse (N s; the implicit integrator's warm start).
    cb_s : (M,) int8
        Its state (as ``Contacts.hst``).
    dp_ij : (D, 3) int32
        The implicit integrator's compact contact list, one row per live contact of the step:
        ``[i, j (a grain) or -1 - w (wall w), slot k of row i or w]``; D (grown on overflow)
        bounds every slot and wall candidate (:func:`sim.kernels.dashlist.dashpot_list_need`);
        no rows for the explicit integrators.
    dp_f : (D, 7) float64
        Its geometry and impulses (columns ``DP_*`` of :mod:`sim.kernels.dashlist`).
    dp_sec : (T, 4) int64
        Each chunk's part of that list: ``[first row, rows, internal entries, crossing entries]``.
    dp_rows : (D,) int32
        The dashpot solve's worklists: the list rows a pass visits
        (:func:`sim.kernels.dissipation.solve_list`).
    dp_chg : (N,) float64
        Each grain's speed change in a pass of the dashpot solve, m s-1 (``(0,)`` for the
        explicit integrators).
    spf, spt : (T, S, 3) float64
        Spill buffers of each chunk: force (N) and torque (N m) on rows of later chunks.
    chunk : (T, 3) int64
        Row chunks of the kernels, ``[lo, hi, spill rows]``, balanced at every rebuild
        (:func:`sim.kernels.forces.partition`).
    cw_i : (T, CW_SIZE) int64
        Per-chunk results: ``[code, grain i, grain j or wall, pair contacts, wall contacts, ...]``
        (``CW_*`` in :mod:`sim.kernels.forces`).
    cw_f : (T, CW_SIZE) float64
        Per-chunk values: the error's overlap and radius (m), then the integrators' maxima
        ``[.., .., max |x - x_ref|^2 (m2), max speed^2 (scaled), bad row]``.
    nbsec : (T, 2) int64
        Sections of the list's arrays in which the T equal row blocks of a rebuild write their
        entries, ``[first entry, entries allowed]``, before they are packed
        (:func:`sim.kernels.neighbors.build_and_scatter`); laid out again on overflow.
    hskin : (N,) float64
        Each slot's half skin at the last rebuild, m: the list holds the pairs closer than
        ``R_i + R_j + h_i + h_j`` and stays valid while every grain is within its ``h_i`` of
        ``grains.xref`` (:func:`sim.kernels.neighbors.half_skins`; a checkpoint holds it).
    """
    grid: np.ndarray
    cell_start: np.ndarray
    cell_of: np.ndarray
    order: np.ndarray
    new_of_old: np.ndarray
    scratch: np.ndarray
    iscratch: np.ndarray
    cb_i: np.ndarray
    cb_j: np.ndarray
    cb_z: np.ndarray
    cb_s: np.ndarray
    dp_ij: np.ndarray
    dp_f: np.ndarray
    dp_sec: np.ndarray
    dp_rows: np.ndarray
    dp_chg: np.ndarray
    spf: np.ndarray
    spt: np.ndarray
    chunk: np.ndarray
    cw_i: np.ndarray
    cw_f: np.ndarray
    nbsec: np.ndarray
    hskin: np.ndarray


class Status(NamedTuple):
    """What the kernels report back to Python, and the rebuild criterion.

    Fields
    ------
    status : (STATUS_SIZE,) int64
        Codes, counters and sizes at the ``ST_*`` indices of :mod:`sim.kernels.status`:
        the result code (``OK``, ``OVERFLOW_*``, ``ERR_*``), the step it happened at, the
        grains and wall involved, the sizes an overflow needs (E, M, S), the rebuild count,
        the buffered contacts, the contacts at the last force evaluation and whether the
        stored Gear or Verlet state is already predicted (drifted).
    errval : (4,) float64
        Values of an error: the overlap (m) and the radius it is measured against (m).
    track : (4,) float64
        ``[max |x - x_ref|^2 (m2), max speed^2 (m2 s-2), non-finite row or -1, sweeps]`` after
        the last step: the rebuild criterion ``sqrt(track[0]) + ahead sqrt(track[1]) dt >
        skin/2`` (:mod:`sim.kernels.stepper`); ``sweeps`` is the most Gauss–Seidel passes
        (full sweeps and worklists) one dashpot solve of the implicit integrator needed since
        Python last reset it (0 for the explicit integrators).
    """
    status: np.ndarray
    errval: np.ndarray
    track: np.ndarray


#: the fields a checkpoint holds, by container (everything else is rebuilt or constant)
CHECKPOINT = {
    "grains": Grains._fields,
    "contacts": Contacts._fields,
    "walls": ("wact", "wnear", "whist", "wst", "wlam"),
    "work": ("grid", "chunk", "hskin"),
    "status": ("status", "track"),
}
#: checkpoint fields that older checkpoints lack (their arrays then keep their zeros)
OPTIONAL = ("wlam", "hskin")


@dataclass(frozen=True)
class EngineStats:
    """A small public view of the engine's bookkeeping (:meth:`sim.Simulation.stats`).

    Attributes
    ----------
    rebuilds : int
        Neighbour-list rebuilds so far (the initial one included).
    list_entries : int
        Entries of the neighbour list (pairs within the cutoff plus skin at the last rebuild).
    list_capacity : int
        Entries the list's arrays hold, E (grows on overflow).
    buffer_rows : int
        Rows of the contact buffer, M.
    spill_rows : int
        Spill rows per chunk, S (0 for a serial engine).
    pair_contacts, wall_contacts : int
        Grain–grain and grain–wall contacts at the last force evaluation.
    nbytes : int
        Bytes held by the engine's arrays.
    dashpot_sweeps : int
        Implicit integrator: the most Gauss–Seidel sweeps one dashpot solve needed since the
        start or the last ``stats(reset=True)`` (0 for the explicit integrators).
    """
    rebuilds: int
    list_entries: int
    list_capacity: int
    buffer_rows: int
    spill_rows: int
    pair_contacts: int
    wall_contacts: int
    nbytes: int
    dashpot_sweeps: int = 0


class EngineState:
    """The five containers of one simulation; allocation, growth and the checkpoint dict.

    Parameters
    ----------
    tq, rq : (V, N, 3) float64
        Initial integrator states (become ``grains.tq``, ``grains.rq``).
    gp : (N, 3) float64
        Grain constants (``grains.gp``).
    pos : (N, 3) float64
        Initial positions, m (the first ``grains.xref``).
    wkind, wpar : (W,) int64, (W, P) float64
        Packed walls (:func:`sim.walls.pack_walls`).
    chunks : int
        Row chunks T of the kernels.
    entries : int, optional
        Initial entries of the neighbour list, E (default 4 N + 64; grown on overflow).
    dashpots : bool
        Allocate the implicit integrator's impulse work space (``contacts.lam``,
        ``walls.wlam``); without it they have no columns.
    wall_path : bool
        Give ``walls.whist`` its fourth column, the slip path of a wall spring that is
        forgotten after a slip length.

    Attributes
    ----------
    grains : Grains
    contacts : Contacts
    walls : Walls
    work : Work
    status : Status
        The containers; growth replaces a container by a copy with a new array
        (``_replace``), so hold the container, not its fields, across a run.
    max_cells : int
        Most cells of the rebuild grid, C.
    """

    def __init__(self, tq, rq, gp, pos, wkind, wpar, chunks, entries=None, dashpots=False,
                 wall_path=False):
        n = gp.shape[0]
        nw = wkind.shape[0]
        self.n = n
        self.dashpots = bool(dashpots)      # the implicit integrator's impulse work space
        self.chunks = chunks
        self.max_cells = max(2 * n, 4096)
        self.grains = Grains(tq=tq, rq=rq, gp=gp, ids=np.arange(n, dtype=np.int64),
                             xref=pos.copy(), f=np.zeros((n, 3)), tau=np.zeros((n, 3)))
        e = 4 * n + 64 if entries is None else int(entries)     # list entries (grows)
        self.contacts = self._new_contacts(e)
        self.walls = Walls(wkind=wkind, wpar=wpar, wact=np.ones(nw, dtype=np.int8),
                           wnear=np.zeros((n, nw), dtype=np.int8),
                           whist=np.zeros((n, nw, 4 if wall_path else 3)),
                           wst=np.zeros((n, nw), dtype=np.int8),
                           wlam=np.zeros((n, nw if self.dashpots else 0)))
        chunk = np.zeros((chunks, 3), dtype=np.int64)
        chunk[:, 0] = np.arange(chunks) * n // chunks
        chunk[:, 1] = np.arange(1, chunks + 1) * n // chunks
        m = 2 * n + 64
        d = 4 * n + 64 if self.dashpots else 0      # the compact dashpot list (grows)
        rows = 0 if chunks == 1 else max(64, n // (4 * chunks))
        self.work = Work(grid=np.zeros(7), cell_start=np.zeros(self.max_cells + 2, dtype=np.int64),
                         cell_of=np.zeros(n, dtype=np.int64), order=np.zeros(n, dtype=np.int64),
                         new_of_old=np.zeros(n, dtype=np.int64), scratch=np.zeros((n, 3)),
                         iscratch=np.zeros(n, dtype=np.int64),
                         cb_i=np.zeros(m, dtype=np.int32), cb_j=np.zeros(m, dtype=np.int32),
                         cb_z=np.zeros((m, 4)), cb_s=np.zeros(m, dtype=np.int8),
                         dp_ij=np.zeros((d, 3), dtype=np.int32), dp_f=np.zeros((d, DP_COLUMNS)),
                         dp_sec=np.zeros((chunks, 4), dtype=np.int64),
                         dp_rows=np.zeros(d, dtype=np.int32),
                         dp_chg=np.zeros(n if self.dashpots else 0),
                         spf=np.zeros((chunks, rows, 3)), spt=np.zeros((chunks, rows, 3)),
                         chunk=chunk, cw_i=np.zeros((chunks, CW_SIZE), dtype=np.int64),
                         cw_f=np.zeros((chunks, CW_SIZE)),
                         nbsec=np.zeros((chunks, 2), dtype=np.int64), hskin=np.zeros(n))
        even_sections(self.work.nbsec, e)
        self.status = Status(status=np.zeros(kstatus.STATUS_SIZE, dtype=np.int64),
                             errval=np.zeros(4), track=np.zeros(4))

    def containers(self):
        """``(grains, contacts, walls, work, status)``, the kernels' arguments."""
        return self.grains, self.contacts, self.walls, self.work, self.status

    # ------------------------------------------------------------------ growth
    def _new_contacts(self, e):
        n = self.n
        return Contacts(nbs=np.zeros(n + 1, dtype=np.int64), nb=np.zeros(e, dtype=np.int32),
                        hist=np.zeros((e, 3)), hst=np.zeros(e, dtype=np.int8),
                        lam=np.zeros(e if self.dashpots else 0))

    def grow_neighbors(self, e):
        """New, empty neighbour list of ``e`` entries (the caller rebuilds it; the live springs
        are in the contact buffer). The build sections that an overflow laid out are kept
        where they fit, else spread evenly."""
        e = int(e)
        self.contacts = self._new_contacts(e)
        sec = self.work.nbsec
        if sec[-1, 0] + sec[-1, 1] > e:
            even_sections(sec, e)

    def grow_buffer(self, m):
        """A contact buffer of ``m`` rows (its content is not kept: it is filled afresh)."""
        m = int(m)
        self.work = self.work._replace(cb_i=np.zeros(m, dtype=np.int32),
                                       cb_j=np.zeros(m, dtype=np.int32), cb_z=np.zeros((m, 4)),
                                       cb_s=np.zeros(m, dtype=np.int8))

    def grow_dashpot_list(self, d):
        """A compact dashpot list of ``d`` rows (filled afresh at every solve)."""
        d = int(d)
        self.work = self.work._replace(dp_ij=np.zeros((d, 3), dtype=np.int32),
                                       dp_f=np.zeros((d, DP_COLUMNS)),
                                       dp_rows=np.zeros(d, dtype=np.int32))

    def grow_spill(self, rows):
        """Spill buffers of ``rows`` rows per chunk (zeroed by the force kernel every step)."""
        rows = int(rows)
        self.work = self.work._replace(spf=np.zeros((self.chunks, rows, 3)),
                                       spt=np.zeros((self.chunks, rows, 3)))

    # ------------------------------------------------------------------ views
    def nbytes(self):
        """Bytes held by the engine's arrays."""
        return int(sum(a.nbytes for box in self.containers() for a in box))

    def stats(self, reset=False):
        """An :class:`EngineStats`; ``reset`` restarts its ``dashpot_sweeps`` count."""
        st = self.status.status
        out = EngineStats(rebuilds=int(st[kstatus.ST_REBUILDS]),
                          list_entries=int(self.contacts.nbs[-1]),
                          list_capacity=int(self.contacts.nb.shape[0]),
                          buffer_rows=int(self.work.cb_i.shape[0]),
                          spill_rows=int(self.work.spf.shape[1]),
                          pair_contacts=int(st[kstatus.ST_PAIR_CONTACTS]),
                          wall_contacts=int(st[kstatus.ST_WALL_CONTACTS]),
                          nbytes=self.nbytes(),
                          dashpot_sweeps=int(self.status.track[3]))
        if reset:
            self.status.track[3] = 0.0
        return out

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self):
        """Copies of the :data:`CHECKPOINT` fields, keyed by field name."""
        d = {}
        for box, names in CHECKPOINT.items():
            arrays = getattr(self, box)
            for name in names:
                d[name] = getattr(arrays, name).copy()
        return d

    def load_state_dict(self, d):
        """Replace the :data:`CHECKPOINT` fields by copies of ``d[name]`` (dtypes kept);
        ``chunk`` only when ``d`` has one of the same shape (the same number of chunks), the
        :data:`OPTIONAL` ones only when ``d`` has them. Returns whether ``chunk`` was taken."""
        g, w = self.grains, self.walls
        if np.shape(d["tq"]) != g.tq.shape or np.shape(d["gp"]) != g.gp.shape:
            raise ValueError("checkpoint does not match this simulation's size/integrator")
        if np.shape(d["whist"]) != w.whist.shape:
            raise ValueError("checkpoint does not match this simulation's walls")
        if "nbc" in d:
            d = packed_rows(d)
        if (np.size(d["lam"]) > 0) != self.dashpots:
            raise ValueError("checkpoint does not match this simulation's integrator "
                             "(implicit against explicit)")
        chunk = d.get("chunk")
        same_chunks = chunk is not None and np.shape(chunk) == self.work.chunk.shape
        for box, names in CHECKPOINT.items():
            arrays = getattr(self, box)
            new = {name: np.array(d[name], dtype=getattr(arrays, name).dtype, copy=True)
                   for name in names if (name != "chunk" or same_chunks)
                   and (name in d or name not in OPTIONAL)}
            setattr(self, box, arrays._replace(**new))
        even_sections(self.work.nbsec, self.contacts.nb.shape[0])
        return same_chunks


def list_rows(contacts):
    """The row (slot of the lower grain) of each used entry of the neighbour list: (nbs[N],)
    int64."""
    nbs = contacts.nbs
    return np.repeat(np.arange(nbs.shape[0] - 1), np.diff(nbs))


def packed_rows(d):
    """A checkpoint dict of the fixed-width list of earlier versions (``nb``, ``hist``,
    ``hst``, ``lam`` (N, K, ...) with row lengths ``nbc``) in compressed rows (``nbs``,
    :class:`Contacts`), the same entries in the same order, with a margin of free entries."""
    nbc = np.asarray(d["nbc"], dtype=np.int64)
    valid = np.arange(np.shape(d["nb"])[1])[None, :] < nbc[:, None]
    used = int(nbc.sum())
    cap = int(with_margin(used))

    def padded(a):
        out = np.zeros((cap,) + a.shape[1:], dtype=a.dtype)
        out[:used] = a
        return out

    out = {k: v for k, v in d.items() if k != "nbc"}
    out["nbs"] = np.concatenate([[0], np.cumsum(nbc)])
    for name in ("nb", "hist", "hst"):
        out[name] = padded(np.asarray(d[name])[valid])
    lam = np.asarray(d["lam"])
    out["lam"] = padded(lam[valid]) if lam.shape[1] > 0 else np.zeros(0)
    return out
