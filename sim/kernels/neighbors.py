"""Neighbour search in O(N): cell list, spatial sorting and a Verlet half list with a skin.

The half list holds, for each grain i, the grains j > i whose centres are closer than
``R_i + R_j + h_i + h_j``, with each grain's half skin ``h_i`` (``Work.hskin``) set at the
rebuild; it is valid while no grain has moved more than its ``h_i`` since it was built (a pair
then cannot have closed the gap ``h_i + h_j``). By default every ``h_i = skin/2``; with a
look-ahead time (``look``, s) a fast grain gets ``h_i = |v_i| look``, up to what the cells
allow (:func:`half_skins`), so that the few fast grains (those falling below the orifice) no
longer force a rebuild every few steps. Every rebuild also sorts the grains by cell (memory
locality): all per-grain arrays are permuted and the contact histories are carried over to
the new slots, so a contact keeps its spring through any number of rebuilds.

The kernels take the engine's containers (:mod:`sim.state`: Grains, Contacts, Walls, Work,
Status), whose docstrings describe every array.

The list is stored in compressed rows (``Contacts.nbs``: the entries of row p are
``nbs[p]:nbs[p+1]``), so it takes the memory of its entries, not of its longest row. A rebuild
writes the rows of T equal blocks into T sections of the arrays (``Work.nbsec``), on T threads
in the parallel build, then packs the sections together.

Fixed-size arrays never drop anything: when the list (``Contacts.nb``, E entries, or one of its
sections) or the contact buffer (``Work.cb_*``) is too small, the kernel stops before writing
past the end, sets ``status[ST_CODE]`` and the size it needs, and Python grows the array and
resumes.

Status array layout (int64): the ``ST_*`` indices of :mod:`sim.kernels.status`.
"""
from __future__ import annotations


import numpy as np
from numba import njit, prange

from .blocks import block_rows
from .status import (ERR_LOST_CONTACT, OK, OVERFLOW_BUFFER, OVERFLOW_NEIGHBORS, ST_BUFFERED,
                     ST_CODE, ST_I, ST_J, ST_NEED_K, ST_NEED_M, ST_REBUILDS, with_margin)
from .wallgeom import wall_distance


@njit(cache=True)
def max_cells_grid(pos, n, cutoff, max_cells, grid):
    """Fill ``grid = [x0, y0, z0, cell, nx, ny, nz]`` for the bounding box of ``pos[:n]``.

    Cells are cubes of side ``>= cutoff`` (m); the side grows when the box would need more than
    ``max_cells`` cells, which keeps memory bounded when a few grains fly far away.
    """
    lo0 = hi0 = pos[0, 0]
    lo1 = hi1 = pos[0, 1]
    lo2 = hi2 = pos[0, 2]
    for i in range(1, n):
        x = pos[i, 0]
        y = pos[i, 1]
        z = pos[i, 2]
        lo0 = min(lo0, x)
        hi0 = max(hi0, x)
        lo1 = min(lo1, y)
        hi1 = max(hi1, y)
        lo2 = min(lo2, z)
        hi2 = max(hi2, z)
    cell = cutoff
    while True:
        nx = int((hi0 - lo0) / cell) + 1
        ny = int((hi1 - lo1) / cell) + 1
        nz = int((hi2 - lo2) / cell) + 1
        if nx * ny * nz <= max_cells:
            break
        cell *= 1.26
    grid[0] = lo0
    grid[1] = lo1
    grid[2] = lo2
    grid[3] = cell
    grid[4] = nx
    grid[5] = ny
    grid[6] = nz


@njit(cache=True, inline="always")
def _cell_index(x, y, z, grid):
    cell = grid[3]
    cx = int((x - grid[0]) / cell)
    cy = int((y - grid[1]) / cell)
    cz = int((z - grid[2]) / cell)
    return (cz * int(grid[5]) + cy) * int(grid[4]) + cx


@njit(cache=True, inline="always")
def _gather_rows(a, order, scratch, lo, hi):
    """scratch[p, :] <- a[order[p], :] for the rows p in lo:hi."""
    for p in range(lo, hi):
        q = order[p]
        for c in range(a.shape[1]):
            scratch[p, c] = a[q, c]


@njit(cache=True, inline="always")
def _copy_rows(a, scratch, lo, hi):
    for p in range(lo, hi):
        for c in range(a.shape[1]):
            a[p, c] = scratch[p, c]


@njit(cache=True)
def _permute_rows(a, order, scratch):
    """a[p, :] <- a[order[p], :] for a 2-D float array (scratch has at least as many columns)."""
    _gather_rows(a, order, scratch, 0, a.shape[0])
    _copy_rows(a, scratch, 0, a.shape[0])


@njit(cache=True)
def _permute_int(a, order, iscratch):
    n = a.shape[0]
    for p in range(n):
        iscratch[p] = a[order[p]]
    for p in range(n):
        a[p] = iscratch[p]


@njit(cache=True)
def _permute_int_rows(a, order, iscratch):
    n, m = a.shape
    for c in range(m):
        for p in range(n):
            iscratch[p] = a[order[p], c]
        for p in range(n):
            a[p, c] = iscratch[p]


@njit(cache=True, parallel=True)
def _permute_rows_parallel(a, order, scratch, nblock):
    """:func:`_permute_rows` in ``nblock`` equal blocks of rows on Numba's threads."""
    n = a.shape[0]
    for b in prange(nblock):
        lo, hi = block_rows(b, nblock, n)
        _gather_rows(a, order, scratch, lo, hi)
    for b in prange(nblock):
        lo, hi = block_rows(b, nblock, n)
        _copy_rows(a, scratch, lo, hi)


@njit(cache=True, inline="always")
def _permute(a, order, scratch, nblock):
    if nblock > 1:
        _permute_rows_parallel(a, order, scratch, nblock)
    else:
        _permute_rows(a, order, scratch)


@njit(cache=True)
def _permute_grains(grains, walls, work, parallel):
    """Every per-grain array into the new slot order ``work.order`` (the float arrays on
    Numba's threads with ``parallel``; the few integer ones serially)."""
    tq, rq, whist, wlam = grains.tq, grains.rq, walls.whist, walls.wlam
    order, scratch, iscratch = work.order, work.scratch, work.iscratch
    nblock = work.chunk.shape[0] if parallel else 1
    for v in range(tq.shape[0]):
        _permute(tq[v], order, scratch, nblock)
        _permute(rq[v], order, scratch, nblock)
    _permute(grains.gp, order, scratch, nblock)
    for w in range(whist.shape[1]):
        _permute(whist[:, w, :3], order, scratch, nblock)
        if whist.shape[2] > 3:          # the slip path of [wall] spring_length
            _permute(whist[:, w, 3:], order, scratch, nblock)
    for w in range(wlam.shape[1]):
        _permute(wlam[:, w:w + 1], order, scratch, nblock)
    _permute_int_rows(walls.wst, order, iscratch)
    _permute_int(grains.ids, order, iscratch)
    _permute_int(work.cell_of, order, iscratch)


@njit(cache=True)
def prepare_rebuild(grains, contacts, walls, work, stat, cutoff, max_cells, parallel):
    """First half of a rebuild: buffer the live contacts, sort the grains by cell, permute.

    Parameters
    ----------
    grains, contacts, walls, work, stat : Grains, Contacts, Walls, Work, Status
        The engine's containers (:mod:`sim.state`, where every field is described). Read:
        ``contacts`` (the current list) and the positions ``grains.tq[0]``. Permuted into the
        new slot order: every array of ``grains`` and ``walls.whist``, ``walls.wst``,
        ``walls.wlam``. Written: ``work.grid``, ``work.cell_start``, ``work.cell_of`` (the
        cells after return), ``work.order``, ``work.new_of_old`` and the contact buffer
        ``work.cb_*``, which after return holds the live contacts in the *new* numbering.
    cutoff : float
        Smallest cell side, m (``2 R_max + skin``).
    max_cells : int
        Most cells of the grid (C); the cell side grows beyond ``cutoff`` to stay within it.
    parallel : bool
        Permute the grains' float arrays on Numba's threads.

    Returns
    -------
    int
        ``OK`` or ``OVERFLOW_BUFFER`` (nothing was changed then; ``status[ST_NEED_M]`` says
        how many contacts must fit).
    """
    nbs, nb, hist, hst, lam = contacts.nbs, contacts.nb, contacts.hist, contacts.hst, contacts.lam
    carry_lam = lam.shape[0] > 0
    grid, cell_start, cell_of = work.grid, work.cell_start, work.cell_of
    order, new_of_old = work.order, work.new_of_old
    cb_i, cb_j, cb_z, cb_s = work.cb_i, work.cb_j, work.cb_z, work.cb_s
    status = stat.status
    n = grains.gp.shape[0]
    # 1. buffer the live contacts (old numbering)
    m = 0
    cap = cb_i.shape[0]
    for e in range(nbs[n]):
        if hst[e] != 0:
            m += 1
    if m > cap:
        status[ST_CODE] = OVERFLOW_BUFFER
        status[ST_NEED_M] = m
        return OVERFLOW_BUFFER
    m = 0
    for i in range(n):
        for e in range(nbs[i], nbs[i + 1]):
            if hst[e] != 0:
                cb_i[m] = i
                cb_j[m] = nb[e]
                cb_z[m, 0] = hist[e, 0]
                cb_z[m, 1] = hist[e, 1]
                cb_z[m, 2] = hist[e, 2]
                cb_z[m, 3] = lam[e] if carry_lam else 0.0
                cb_s[m] = hst[e]
                m += 1
    status[ST_BUFFERED] = m
    # 2. cells of the current positions, counting sort
    pos = grains.tq[0]
    max_cells_grid(pos, n, cutoff, max_cells, grid)
    ncell = int(grid[4]) * int(grid[5]) * int(grid[6])
    # after this block the grains of cell c are the slots cell_start[c+1]:cell_start[c+2]
    for c in range(ncell + 2):
        cell_start[c] = 0
    for i in range(n):
        c = _cell_index(pos[i, 0], pos[i, 1], pos[i, 2], grid)
        cell_of[i] = c
        cell_start[c + 1] += 1
    for c in range(1, ncell + 1):
        cell_start[c] += cell_start[c - 1]          # cell_start[c+1] = end of cell c
    for i in range(n - 1, -1, -1):                  # stable within a cell
        c = cell_of[i]
        cell_start[c + 1] -= 1                      # ends up at the start of cell c
        order[cell_start[c + 1]] = i                # slot <- old index
    cell_start[ncell + 1] = n
    for p in range(n):
        new_of_old[order[p]] = p
    # 3. permute every per-grain array
    _permute_grains(grains, walls, work, parallel)
    # 4. renumber the buffered contacts
    for q in range(m):
        a = new_of_old[cb_i[q]]
        b = new_of_old[cb_j[q]]
        cb_i[q] = a
        cb_j[q] = b
    status[ST_REBUILDS] += 1
    return OK


@njit(cache=True)
def half_skins(gp, vel, inv_vunit, look, skin, cell, hskin):
    """Each grain's half skin for the list about to be built, m, into ``hskin`` (N,):

        h_i = min(h_max, max(skin/2, |v_i| look)),   h_max = max(skin/2, (cell - 2 R_max)/2)

    so that a pair's reach ``R_i + R_j + h_i + h_j`` never exceeds the cell side ``cell`` (m)
    and the 27-cell stencil still finds it. ``vel`` (N, 3) is the stored velocity (m s-1 times
    ``1/inv_vunit``: Gear stores ``dt v``); ``look`` (s) is the time a grain's skin should last
    at its current speed, 0 for the uniform ``skin/2``."""
    n = gp.shape[0]
    half = 0.5 * skin
    if look <= 0.0:
        for i in range(n):
            hskin[i] = half
        return
    rmax = 0.0
    for i in range(n):
        rmax = max(rmax, gp[i, 0])
    hmax = max(half, 0.5 * (cell - 2.0 * rmax))
    for i in range(n):
        v = np.sqrt(vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1] + vel[i, 2] * vel[i, 2])
        hskin[i] = min(hmax, max(half, v * inv_vunit * look))


@njit(cache=True)
def list_expired(pos, vel, inv_vunit, xref, hskin, ahead_dt):
    """Whether some grain may have moved more than its half skin by the step's force
    evaluation: ``|x_i - xref_i| + ahead_dt |v_i| > h_i`` for some i (``ahead_dt`` in s; the
    arrays as in :func:`half_skins`). Stops at the first such grain."""
    for i in range(pos.shape[0]):
        dx = pos[i, 0] - xref[i, 0]
        dy = pos[i, 1] - xref[i, 1]
        dz = pos[i, 2] - xref[i, 2]
        v2 = vel[i, 0] * vel[i, 0] + vel[i, 1] * vel[i, 1] + vel[i, 2] * vel[i, 2]
        if np.sqrt(dx * dx + dy * dy + dz * dz) + ahead_dt * inv_vunit * np.sqrt(v2) > hskin[i]:
            return True
    return False


@njit(cache=True)
def even_sections(nbsec, capacity):
    """Lay the T = ``nbsec.shape[0]`` build sections evenly over a list of ``capacity``
    entries: ``nbsec[b] = [first entry, entries allowed]``."""
    for b in range(nbsec.shape[0]):
        first, end = block_rows(b, nbsec.shape[0], capacity)
        nbsec[b, 0] = first
        nbsec[b, 1] = end - first


@njit(cache=True, inline="always")
def _build_rows(lo, hi, pos, gp, nbs, nb, first, allowed, grid, cell_start, hskin, counts):
    """The half-list rows lo:hi (see :func:`build_and_scatter`), written from entry ``first``
    on, at most ``allowed`` entries; ``nbs[p]`` gets row p's first entry and ``counts[p]`` its
    length (the entries past the section, or past the arrays, are counted, not written)."""
    end = min(first + allowed, nb.shape[0])
    w = first
    gx = int(grid[4])
    gy = int(grid[5])
    gz = int(grid[6])
    cell = grid[3]
    for p in range(lo, hi):
        nbs[p] = w
        xp = pos[p, 0]
        yp = pos[p, 1]
        zp = pos[p, 2]
        rp = gp[p, 0]
        hp = hskin[p]
        cx = int((xp - grid[0]) / cell)
        cy = int((yp - grid[1]) / cell)
        cz = int((zp - grid[2]) / cell)
        cnt = 0
        # The slots run cell by cell, x fastest: the three cells cx-1..cx+1 of a (dy, dz) row
        # are one slot range, and the rows before the grain's own ((dz, dy) < (0, 0)) hold
        # only q < p. So five ranges cover the half stencil, in the same order as the 27
        # cells one by one (the same list, entry for entry).
        x_lo = max(cx - 1, 0)
        x_hi = min(cx + 1, gx - 1)
        for r in range(5):
            dz = 0 if r < 2 else 1
            dy = r if r < 2 else r - 3
            z2 = cz + dz
            y2 = cy + dy
            if z2 >= gz or y2 < 0 or y2 >= gy:
                continue
            row = (z2 * gy + y2) * gx
            for q in range(max(cell_start[row + x_lo + 1], p + 1), cell_start[row + x_hi + 2]):
                ddx = xp - pos[q, 0]
                ddy = yp - pos[q, 1]
                ddz = zp - pos[q, 2]
                rc = rp + gp[q, 0] + (hp + hskin[q])
                if ddx * ddx + ddy * ddy + ddz * ddz < rc * rc:
                    if w < end:
                        nb[w] = q
                    w += 1
                    cnt += 1
        counts[p] = cnt


@njit(cache=True, inline="always")
def _wall_rows(lo, hi, pos, gp, xref, wkind, wpar, wact, wnear, wst, hskin):
    """Grain–wall candidates (within ``R + 2 h`` of an active wall, the wall's share of the
    skin included) and the displacement reference of rows lo:hi."""
    nw = wkind.shape[0]
    for p in range(lo, hi):
        for w in range(nw):
            near = 0
            if wact[w] != 0:
                d, _, _, _ = wall_distance(wkind, wpar, w, pos[p, 0], pos[p, 1], pos[p, 2])
                if d < gp[p, 0] + 2.0 * hskin[p] or wst[p, w] != 0:
                    near = 1
            wnear[p, w] = near
        xref[p, 0] = pos[p, 0]
        xref[p, 1] = pos[p, 1]
        xref[p, 2] = pos[p, 2]


@njit(cache=True, inline="always")
def _scatter_range(q0, q1, pos, gp, nbs, nb, hist, hst, lam, carry_lam, cb_i, cb_j, cb_z, cb_s):
    """Restore the springs (and impulses) of the buffered live contacts q0:q1 into their new
    entries; returns the first contact that found none and still touches, or -1. (Each
    buffered contact has its own entry: ranges of contacts can be restored in parallel.)"""
    for q in range(q0, q1):
        a = cb_i[q]
        b = cb_j[q]
        lo = min(a, b)
        hi = max(a, b)
        found = False
        for e in range(nbs[lo], nbs[lo + 1]):
            if nb[e] == hi:
                s = 1.0 if a == lo else -1.0  # the spring of (i, j) is minus that of (j, i)
                hist[e, 0] = s * cb_z[q, 0]
                hist[e, 1] = s * cb_z[q, 1]
                hist[e, 2] = s * cb_z[q, 2]
                if carry_lam:
                    lam[e] = cb_z[q, 3]         # the dashpot impulse: symmetric in (i, j)
                hst[e] = cb_s[q]
                found = True
                break
        if not found:
            ddx = pos[lo, 0] - pos[hi, 0]
            ddy = pos[lo, 1] - pos[hi, 1]
            ddz = pos[lo, 2] - pos[hi, 2]
            rc = gp[lo, 0] + gp[hi, 0]
            if ddx * ddx + ddy * ddy + ddz * ddz < rc * rc:
                return q
    return -1


@njit(cache=True, inline="always")
def _clear_entries(e0, e1, hist, hst, lam, carry_lam):
    """No contact in entries e0:e1 (the scatter then restores the live ones)."""
    for e in range(e0, e1):
        hst[e] = 0
        hist[e, 0] = 0.0
        hist[e, 1] = 0.0
        hist[e, 2] = 0.0
        if carry_lam:
            lam[e] = 0.0


@njit(cache=True, parallel=True)
def _restore_parallel(nblock, m, pos, gp, nbs, nb, hist, hst, lam, carry_lam, cb_i, cb_j,
                      cb_z, cb_s):
    """:func:`_clear_entries` of each row block's entries, then :func:`_scatter_range` of
    ``nblock`` equal ranges of the ``m`` buffered contacts, on Numba's threads; returns the
    first lost contact or -1, as the serial scatter would."""
    n = gp.shape[0]
    for b in prange(nblock):
        lo, hi = block_rows(b, nblock, n)
        _clear_entries(nbs[lo], nbs[hi], hist, hst, lam, carry_lam)
    lost = np.full(nblock, -1, dtype=np.int64)
    for b in prange(nblock):
        q0, q1 = block_rows(b, nblock, m)
        lost[b] = _scatter_range(q0, q1, pos, gp, nbs, nb, hist, hst, lam, carry_lam, cb_i,
                                 cb_j, cb_z, cb_s)
    for b in range(nblock):
        if lost[b] >= 0:
            return lost[b]
    return -1


@njit(cache=True)
def build_and_scatter(grains, contacts, walls, work, stat, skin, look, inv_vunit):
    """Second half of a rebuild: build the half list on the sorted grains, restore histories.

    Grains in a cell are contiguous after :func:`prepare_rebuild`, so each cell is the slot
    range ``cell_start[c+1]:cell_start[c+2]``. First each grain's half skin ``work.hskin``
    (:func:`half_skins`, from ``skin`` (m), the look-ahead ``look`` (s) and the stored
    velocities, ``inv_vunit`` converting them to m s-1); then a pair (p, q > p) enters row p
    when ``|x_p - x_q| < R_p + R_q + h_p + h_q``. The rows of the T equal blocks go to their
    sections ``work.nbsec``, which are then packed into compressed rows. Grain–wall
    candidates (``walls.wnear``) are those within ``R + 2 h`` of an active wall. Writes
    ``contacts``, ``walls.wnear``, ``work.hskin`` and ``grains.xref`` (containers of
    :mod:`sim.state`); ``work.iscratch`` holds the row lengths meanwhile.

    Returns ``OK``, ``OVERFLOW_NEIGHBORS`` (a section was too small: ``work.nbsec`` is laid
    out again for the entries found and ``status[ST_NEED_K]`` is the entries it needs; call
    again, with a larger list if that exceeds ``contacts.nb``) or ``ERR_LOST_CONTACT`` (a live
    contact found no entry: a bug guard that cannot trigger while the list covers the
    cutoff).
    """
    c = contacts
    pos, gp, sec, hskin = grains.tq[0], grains.gp, work.nbsec, work.hskin
    half_skins(gp, grains.tq[1], inv_vunit, look, skin, work.grid[3], hskin)
    n = gp.shape[0]
    nblock = sec.shape[0]
    for b in range(nblock):
        lo, hi = block_rows(b, nblock, n)
        _build_rows(lo, hi, pos, gp, c.nbs, c.nb, sec[b, 0], sec[b, 1], work.grid,
                    work.cell_start, hskin, work.iscratch)
    return _after_build(grains, contacts, walls, work, stat, work.iscratch, False)


@njit(cache=True)
def build_and_scatter_parallel(grains, contacts, walls, work, stat, skin, look, inv_vunit):
    """:func:`build_and_scatter` with the row blocks and the wall candidates on Numba's
    threads (each block writes only its own rows and section), and the spring restore too;
    the same list, entry for entry. The half skins and the packing stay serial."""
    c = contacts
    half_skins(grains.gp, grains.tq[1], inv_vunit, look, skin, work.grid[3], work.hskin)
    _build_list_parallel(grains.tq[0], grains.gp, c.nbs, c.nb, work.nbsec, work.grid,
                         work.cell_start, work.hskin, work.iscratch)
    return _after_build(grains, contacts, walls, work, stat, work.iscratch, True)


@njit(cache=True, parallel=True)
def _build_list_parallel(pos, gp, nbs, nb, sec, grid, cell_start, hskin, counts):
    """The rows of each build block ``b`` into its section ``sec[b]``, on Numba's threads."""
    n = gp.shape[0]
    nblock = sec.shape[0]
    for b in prange(nblock):
        lo, hi = block_rows(b, nblock, n)
        _build_rows(lo, hi, pos, gp, nbs, nb, sec[b, 0], sec[b, 1], grid, cell_start, hskin,
                    counts)


@njit(cache=True, parallel=True)
def _wall_rows_parallel(n, nblock, pos, gp, xref, wkind, wpar, wact, wnear, wst, hskin):
    """:func:`_wall_rows` over all rows in ``nblock`` equal blocks on Numba's threads."""
    for b in prange(nblock):
        lo, hi = block_rows(b, nblock, n)
        _wall_rows(lo, hi, pos, gp, xref, wkind, wpar, wact, wnear, wst, hskin)


@njit(cache=True)
def _block_entries(b, nblock, counts, n):
    lo, hi = block_rows(b, nblock, n)
    total = 0
    for p in range(lo, hi):
        total += counts[p]
    return total


@njit(cache=True)
def _relayout(sec, counts, n, capacity):
    """Sections for the entries the blocks found (each :func:`with_margin`): returns the
    entries they need; spare capacity is shared out."""
    nblock = sec.shape[0]
    need = 0
    for b in range(nblock):
        tot = _block_entries(b, nblock, counts, n)
        sec[b, 1] = with_margin(tot)
        need += sec[b, 1]
    spare = max(0, capacity - need) // nblock
    base = 0
    for b in range(nblock):
        sec[b, 0] = base
        sec[b, 1] += spare
        base += sec[b, 1]
    return need


@njit(cache=True)
def _pack(nbs, nb, sec, counts, n):
    """Move each block's entries down to the end of the last one's (compressed rows);
    returns the entries."""
    nblock = sec.shape[0]
    packed = 0
    for b in range(nblock):
        lo, hi = block_rows(b, nblock, n)
        tot = _block_entries(b, nblock, counts, n)
        shift = sec[b, 0] - packed
        if shift > 0:
            for e in range(sec[b, 0], sec[b, 0] + tot):
                nb[e - shift] = nb[e]
            for p in range(lo, hi):
                nbs[p] -= shift
        packed += tot
    nbs[n] = packed
    return packed


@njit(cache=True)
def _after_build(grains, contacts, walls, work, stat, counts, parallel):
    """The rest of a rebuild after the rows are built: overflow check, packing, spring
    restore, wall candidates and displacement reference."""
    gp, xref = grains.gp, grains.xref
    nbs, nb, hist, hst, lam = contacts.nbs, contacts.nb, contacts.hist, contacts.hst, contacts.lam
    carry_lam = lam.shape[0] > 0
    sec = work.nbsec
    status = stat.status
    n = gp.shape[0]
    pos = grains.tq[0]
    for b in range(sec.shape[0]):
        found = _block_entries(b, sec.shape[0], counts, n)
        if found > sec[b, 1] or sec[b, 0] + found > nb.shape[0]:
            status[ST_CODE] = OVERFLOW_NEIGHBORS
            status[ST_NEED_K] = _relayout(sec, counts, n, nb.shape[0])
            return OVERFLOW_NEIGHBORS
    used = _pack(nbs, nb, sec, counts, n)
    m = status[ST_BUFFERED]
    cb_i, cb_j = work.cb_i, work.cb_j
    if parallel:
        lost = _restore_parallel(sec.shape[0], m, pos, gp, nbs, nb, hist, hst, lam, carry_lam,
                                 cb_i, cb_j, work.cb_z, work.cb_s)
    else:
        _clear_entries(0, used, hist, hst, lam, carry_lam)
        lost = _scatter_range(0, m, pos, gp, nbs, nb, hist, hst, lam, carry_lam, cb_i, cb_j,
                              work.cb_z, work.cb_s)
    if lost >= 0:
        status[ST_CODE] = ERR_LOST_CONTACT
        status[ST_I] = min(cb_i[lost], cb_j[lost])
        status[ST_J] = max(cb_i[lost], cb_j[lost])
        return ERR_LOST_CONTACT
    status[ST_BUFFERED] = 0
    if parallel:
        _wall_rows_parallel(n, sec.shape[0], pos, gp, xref, walls.wkind, walls.wpar,
                            walls.wact, walls.wnear, walls.wst, work.hskin)
    else:
        _wall_rows(0, n, pos, gp, xref, walls.wkind, walls.wpar, walls.wact, walls.wnear,
                   walls.wst, work.hskin)
    status[ST_CODE] = OK
    return OK


@njit(cache=True)
def brute_force_contacts(pos, radius):
    """All overlapping pairs (i < j) by an O(N^2) search: (P, 2) int64. A test reference."""
    n = pos.shape[0]
    out = []
    for i in range(n):
        for j in range(i + 1, n):
            d2 = 0.0
            for c in range(3):
                d = pos[i, c] - pos[j, c]
                d2 += d * d
            rs = radius[i] + radius[j]
            if d2 < rs * rs:
                out.append((i, j))
    res = np.empty((len(out), 2), dtype=np.int64)
    for k in range(len(out)):
        res[k, 0] = out[k][0]
        res[k, 1] = out[k][1]
    return res
