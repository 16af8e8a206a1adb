"""The compact dashpot list of the "implicit" integrator: its layout and its entries.

Once per step every live contact's dashpot gets one row of a compact list, so that the
Gauss–Seidel sweeps of :mod:`sim.kernels.dissipation` touch only those rows: no square roots,
no inactive slots, no wall geometry. The force pass writes it (:mod:`sim.kernels.forces`,
which computes the same geometry anyway); :func:`sim.kernels.dissipation.gather_compact`
writes the same list on its own, for the tests and the benchmarks.

Layout: the rows are split into the chunks of :func:`sim.kernels.forces.partition`, and chunk
c owns the rows ``dp_sec[c, SEC_BASE]`` to ``dp_sec[c, SEC_BASE] + dp_sec[c, SEC_CAP]`` of the
list (:func:`dashpot_list_need`, at every rebuild: ``SEC_CAP`` is an upper bound, its neighbour-list
entries plus its wall candidates). Its internal entries (pairs with both grains in the chunk, and
its wall contacts) fill its part from the start, ``SEC_INT`` of them; the pairs that cross
into a later chunk fill it from the end, ``SEC_CROSS`` of them. The sweeps visit the internal
entries of all chunks in parallel, then the crossing ones serially.

Arrays: ``dp_ij`` (D, 3) int32, per entry grain i, the partner (grain j >= 0, or wall w as
``-1 - w``) and the slot (the neighbour-list entry k, ``nb[k] = j``, or w); ``dp_f``
(D, DP_COLUMNS) float64, the columns below; ``dp_sec`` (T, 4) int64.
"""
from __future__ import annotations

from numba import njit

from .contact import FASTMATH

#: columns of ``dp_f``: the unit normal n (from j, or the wall, to i), ``G = dt c /
#: (1 + dt c/m_eff)`` (kg), the clamp ``-dt f_el`` (N s) and the impulse (N s). (``G/m_eff`` is
#: formed in the sweep from the inverse masses it loads anyway: a column less, 36 B a grain.)
DP_NX, DP_NY, DP_NZ, DP_G, DP_LOW, DP_LAM = range(6)
DP_COLUMNS = 6
#: columns of ``dp_sec`` (one row per chunk): the chunk's first row of the list, its rows
#: (an upper bound: its list entries and wall candidates), its internal entries (from the
#: first row on) and its crossing entries (ending at the last row)
SEC_BASE, SEC_CAP, SEC_INT, SEC_CROSS = range(4)


@njit(cache=True, inline="always")
def _chunk_slots(lo, hi, nbs, wnear):
    """Neighbour-list entries plus wall candidates of rows lo:hi: the most entries they can
    have."""
    total = nbs[hi] - nbs[lo]
    nw = wnear.shape[1]
    for i in range(lo, hi):
        for w in range(nw):
            if wnear[i, w] != 0:
                total += 1
    return total


@njit(cache=True)
def dashpot_list_need(nbs, wnear, chunk, dp_sec):
    """Lay out the compact list over the chunks (``dp_sec[:, SEC_BASE]``, ``SEC_CAP``) and
    return the rows it needs (an upper bound on the live contacts: every slot and wall
    candidate). The stepper calls it when a call starts and at every rebuild (nothing else
    changes ``nbs``, ``wnear`` or the chunks)."""
    base = 0
    for c in range(chunk.shape[0]):
        cap = _chunk_slots(chunk[c, 0], chunk[c, 1], nbs, wnear)
        dp_sec[c, SEC_BASE] = base
        dp_sec[c, SEC_CAP] = cap
        base += cap
    return base


@njit(cache=True, inline="always")
def section_start(c, dp_sec):
    """The two fill points of chunk c's part of the list: ``(first internal row, one past the
    last crossing row)``; :func:`place` moves them."""
    return dp_sec[c, SEC_BASE], dp_sec[c, SEC_BASE] + dp_sec[c, SEC_CAP]


@njit(cache=True, inline="always")
def place(crossing, e, x):
    """The list row of a new entry and the moved fill points ``(q, e, x)``: an internal entry
    at ``e`` (then ``e + 1``), a crossing one at ``x - 1``."""
    if crossing:
        return x - 1, e, x - 1
    return e, e + 1, x


@njit(cache=True, inline="always")
def section_end(c, e, x, dp_sec):
    """Record chunk c's entry counts from its final fill points."""
    dp_sec[c, SEC_INT] = e - dp_sec[c, SEC_BASE]
    dp_sec[c, SEC_CROSS] = dp_sec[c, SEC_BASE] + dp_sec[c, SEC_CAP] - x


@njit(cache=True, fastmath=FASTMATH, inline="always")
def put_entry(q, i, partner, slot, nx, ny, nz, cdt, low, m_eff, lam_q, dp_ij, dp_f):
    """Row q of the list: grain i, ``partner`` (j, or ``-1 - w`` for wall w), ``slot`` (k or
    w), the normal n, ``c dt`` (kg), the clamp ``low = -dt f_el`` (N s), the effective mass
    (kg) and the warm-start impulse (N s); ``G = c dt/(1 + c dt/m_eff)``."""
    dp_ij[q, 0] = i
    dp_ij[q, 1] = partner
    dp_ij[q, 2] = slot
    g = cdt / (1.0 + cdt / m_eff)
    dp_f[q, DP_NX] = nx
    dp_f[q, DP_NY] = ny
    dp_f[q, DP_NZ] = nz
    dp_f[q, DP_G] = g
    dp_f[q, DP_LOW] = low
    dp_f[q, DP_LAM] = lam_q
