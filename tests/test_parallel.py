"""Threads inside one task: the parallel kernels against the serial ones (no races)."""
import numba
import numpy as np
import pytest

import sim
from sim.state import list_rows
from test_cluster import R, dense_cluster

THREADS = min(2, numba.config.NUMBA_NUM_THREADS)


def _pile(threads, integrator, chunks=None):
    pos, rad, vel, omg = dense_cluster(n_side=9, spacing=2.05, speed=0.3, seed=5)
    pos[:, 2] += 1.1 * R
    return sim.Simulation(pos, rad, sim.ContactModel(max_overlap=0.5), velocity=vel,
                          angular_velocity=omg, walls=[sim.Plane()], dt=1e-6,
                          integrator=integrator, threads=threads, skin=0.1 * R,
                          chunks=chunks)


@pytest.mark.skipif(THREADS < 2, reason="needs 2 Numba threads")
@pytest.mark.parametrize("integrator", [pytest.param("gear4", marks=pytest.mark.slow), "verlet"])
def test_parallel_kernels_match_serial(integrator):
    serial = _pile(1, integrator, chunks=1)          # the serial kernels
    par = _pile(THREADS, integrator, chunks=THREADS)
    scale = np.abs(serial.force).max() + 1e-30
    for _ in range(5):
        serial.run(400)
        par.run(400)
        assert serial.n_contacts == par.n_contacts
        assert np.allclose(par.force, serial.force, rtol=0, atol=1e-9 * scale)
        assert np.allclose(par.position, serial.position, rtol=0, atol=1e-12)
        assert np.allclose(par.velocity, serial.velocity, rtol=0, atol=1e-9)
    assert serial.n_contacts[0] > 500           # a dense pile: many pairs across chunks
    assert par.state.work.chunk[0, 2] > 0                  # pairs did reach into the next chunk
    # the springs are the same contact by contact
    assert np.array_equal(serial.contacts(), par.contacts())


@pytest.mark.skipif(THREADS < 2, reason="needs 2 Numba threads")
@pytest.mark.parametrize("integrator", ["verlet", "implicit"])
def test_the_chunks_fix_the_numbers_whatever_the_threads(integrator):
    """Two chunks on one thread and on two: the same trajectory, bit for bit (the chunks fix
    every sum's order and the dashpot solve's sweep; the threads only run them)."""
    one, two = _pile(1, integrator, chunks=2), _pile(2, integrator, chunks=2)
    for _ in range(3):
        one.run(300)
        two.run(300)
        assert np.array_equal(one.position, two.position)
        assert np.array_equal(one.velocity, two.velocity)
        assert np.array_equal(one.force, two.force)
    two.set_threads(1)
    one.set_threads(2)                               # and swapped half-way
    one.run(300)
    two.run(300)
    assert np.array_equal(one.position, two.position)
    assert np.array_equal(one.contacts(), two.contacts())
    assert one.state.work.chunk[0, 2] > 0            # pairs did reach into the next chunk


def test_chunks_are_validated():
    with pytest.raises(ValueError, match="chunks"):
        sim.Simulation([[0, 0, 0]], [R], chunks=0)
    with pytest.raises(ValueError, match="chunks"):
        sim.Simulation([[0, 0, 0]], [R], chunks=2.0)
    s = sim.Simulation([[0, 0, 0]], [R])
    assert s.chunks == sim.simulation.DEFAULT_CHUNKS and s.threads == 1
    if THREADS >= 2:
        with pytest.raises(ValueError, match="exceeds chunks"):
            sim.Simulation([[0, 0, 0]], [R], threads=2, chunks=1)
        with pytest.raises(ValueError, match="exceeds chunks"):
            sim.Simulation([[0, 0, 0]], [R], chunks=1).set_threads(2)


def test_threads_are_validated():
    with pytest.raises(ValueError, match="threads"):
        sim.Simulation([[0, 0, 0]], [R], threads=0)
    with pytest.raises(ValueError, match="threads"):
        sim.Simulation([[0, 0, 0]], [R], threads=numba.config.NUMBA_NUM_THREADS + 1)


@pytest.mark.skipif(THREADS < 2, reason="needs 2 Numba threads")
def test_parallel_rebuild_builds_the_serial_list_slot_for_slot():
    """build_and_scatter_parallel (rows and wall candidates on threads) against the serial
    build_and_scatter, on the same state: the same list, springs, states and wall flags, also
    after its sections overflowed and were laid out again."""
    import sim.kernels.neighbors as nbk
    import sim.kernels.status as ks

    a, b = _pile(THREADS, "verlet"), _pile(THREADS, "verlet")
    a.run(300)
    b.run(300)
    assert np.array_equal(a.position, b.position)          # the same state to start from
    look = 5000 * a.dt                  # per-grain half skins (0.3 m/s: up to 1.5 mm), in
    for s in (a, b):                    # the room that 3 x 3 x 3 cells of ~6R leave
        s.state.max_cells = 27
    for s, build in ((a, nbk.build_and_scatter), (b, nbk.build_and_scatter_parallel)):
        st = s.state
        assert nbk.prepare_rebuild(*st.containers(), s.cutoff, st.max_cells,
                                   s is b) == ks.OK
        assert st.status.status[ks.ST_BUFFERED] > 300     # live springs to carry over
        if s is b:      # sections too small: the blocks count, the sections are laid out again
            st.work.nbsec[:, 1] = 5
            assert build(*st.containers(), s.skin, look, 1.0) == ks.OVERFLOW_NEIGHBORS
            assert st.work.nbsec[1, 0] >= st.work.nbsec[0, 1] > 5
        code = build(*st.containers(), s.skin, look, 1.0)
        while code == ks.OVERFLOW_NEIGHBORS:             # the wider skins need more entries
            st.grow_neighbors(max(st.status.status[ks.ST_NEED_K], st.contacts.nb.shape[0]))
            code = build(*st.containers(), s.skin, look, 1.0)
        assert code == ks.OK
    ca, cb = a.state.contacts, b.state.contacts
    wa, wb = a.state.walls, b.state.walls
    assert np.array_equal(a.state.work.hskin, b.state.work.hskin)
    assert a.state.work.hskin.max() > 0.5 * a.skin         # some grains got more than skin/2
    assert np.array_equal(ca.nbs, cb.nbs)
    used = ca.nbs[-1]
    assert np.array_equal(ca.nb[:used], cb.nb[:used])
    assert np.array_equal(ca.hst[:used], cb.hst[:used])
    assert np.array_equal(ca.hist[:used], cb.hist[:used])
    assert np.array_equal(wa.wnear, wb.wnear) and wa.wnear.sum() > 0
    assert np.array_equal(a.state.grains.xref, b.state.grains.xref)


def _reference_cost(contacts, walls):
    """forces.partition's modelled work of each row, in NumPy: (N,) int."""
    from sim.kernels import forces as fk

    nbs, hst = contacts.nbs, contacts.hst
    rows = list_rows(contacts)
    live = np.bincount(rows[hst[:nbs[-1]] != 0], minlength=len(nbs) - 1)
    return (fk.COST_ROW + fk.COST_ENTRY * np.diff(nbs) + fk.COST_CONTACT * live
            + fk.COST_WALL * (walls.wnear != 0).sum(1))


def _reference_partition(contacts, walls, nchunk):
    """The chunk bounds and spill rows of forces.partition, from the cost model in NumPy."""
    nb, nbs = contacts.nb, contacts.nbs
    cost = _reference_cost(contacts, walls)
    before = np.concatenate([[0], np.cumsum(cost)[:-1]])    # the work of the rows before i
    bounds = [0] + [int(np.argmax(before * nchunk >= c * cost.sum())) for c in
                    range(1, nchunk)] + [len(cost)]
    spill = []
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        top = max([hi] + [int(q) + 1 for q in nb[nbs[lo]:nbs[hi]]])
        spill.append(top - hi)
    return bounds, spill


@pytest.mark.parametrize("nchunk", [2, 3])
@pytest.mark.parametrize("name", ["partition", "partition_parallel"])
def test_partition_splits_the_modelled_work_evenly(nchunk, name):
    """forces.partition (and its threaded twin) against its cost model written out in NumPy:
    the same chunk bounds and spill rows, and no chunk's modelled work more than one row's
    above the mean."""
    from sim.kernels import forces as fk
    from sim.state import EngineState

    s = _pile(1, "verlet")
    s.run(300)
    st = s.state
    work = EngineState(st.grains.tq, st.grains.rq, st.grains.gp, s.position, st.walls.wkind,
                       st.walls.wpar, nchunk).work
    most = getattr(fk, name)(st.contacts, st.walls, work)
    bounds, spill = _reference_partition(st.contacts, st.walls, nchunk)
    assert work.chunk[:, 0].tolist() == bounds[:-1]
    assert work.chunk[:, 1].tolist() == bounds[1:]
    assert work.chunk[:, 2].tolist() == spill and most == max(spill)
    cost = _reference_cost(st.contacts, st.walls)
    per_chunk = [cost[lo:hi].sum() for lo, hi in zip(bounds[:-1], bounds[1:])]
    assert max(per_chunk) - cost.sum() / nchunk <= cost.max()
    assert (st.walls.wnear != 0).sum() > 0 and s.n_contacts[0] > 300
