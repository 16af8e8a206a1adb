"""Threads inside one task: the parallel kernels against the serial ones (no races)."""
import numba
import numpy as np
import pytest

import sim
from test_cluster import R, dense_cluster

THREADS = min(2, numba.config.NUMBA_NUM_THREADS)


def _pile(threads, integrator):
    pos, rad, vel, omg = dense_cluster(n_side=9, spacing=2.05, speed=0.3, seed=5)
    pos[:, 2] += 1.1 * R
    return sim.Simulation(pos, rad, sim.ContactModel(max_overlap=0.5), velocity=vel,
                          angular_velocity=omg, walls=[sim.Plane()], dt=1e-6,
                          integrator=integrator, threads=threads, skin=0.1 * R)


@pytest.mark.skipif(THREADS < 2, reason="needs 2 Numba threads")
@pytest.mark.parametrize("integrator", ["gear4", "verlet"])
def test_parallel_kernels_match_serial(integrator):
    serial = _pile(1, integrator)
    par = _pile(THREADS, integrator)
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


def test_threads_are_validated():
    with pytest.raises(ValueError, match="threads"):
        sim.Simulation([[0, 0, 0]], [R], threads=0)
    with pytest.raises(ValueError, match="threads"):
        sim.Simulation([[0, 0, 0]], [R], threads=numba.config.NUMBA_NUM_THREADS + 1)


@pytest.mark.skipif(THREADS < 2, reason="needs 2 Numba threads")
def test_parallel_rebuild_builds_the_serial_list_slot_for_slot():
    """build_and_scatter_parallel (rows and wall candidates on threads) against the serial
    build_and_scatter, on the same state: the same list, springs, states and wall flags."""
    import sim.kernels.neighbors as nbk

    a, b = _pile(THREADS, "verlet"), _pile(THREADS, "verlet")
    a.run(300)
    b.run(300)
    assert np.array_equal(a.position, b.position)          # the same state to start from
    for s, build in ((a, nbk.build_and_scatter), (b, nbk.build_and_scatter_parallel)):
        st = s.state
        assert nbk.prepare_rebuild(*st.containers(), s.cutoff, st.max_cells) == nbk.OK
        assert st.status.status[nbk.ST_BUFFERED] > 300     # live springs to carry over
        assert build(*st.containers(), s.skin) == nbk.OK
    ca, cb = a.state.contacts, b.state.contacts
    wa, wb = a.state.walls, b.state.walls
    assert np.array_equal(ca.nbc, cb.nbc)
    n = ca.nbc
    for p in range(len(n)):
        assert np.array_equal(ca.nb[p, :n[p]], cb.nb[p, :n[p]]), p
        assert np.array_equal(ca.hst[p, :n[p]], cb.hst[p, :n[p]]), p
        assert np.array_equal(ca.hist[p, :n[p]], cb.hist[p, :n[p]]), p
    assert np.array_equal(wa.wnear, wb.wnear) and wa.wnear.sum() > 0
    assert np.array_equal(a.state.grains.xref, b.state.grains.xref)
