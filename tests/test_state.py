"""The engine's state containers (sim.state): the legend, checkpoints through an .npz (with the
keys of earlier versions), growth inside the containers, and the statistics view."""
import io
import re

import numpy as np
import pytest

import sim
from sim import state as st

R = 0.005


def _pile(integrator="gear4", threads=1, dt=1e-6, **options):
    """A dense block of 125 grains on a plane, thrown about (contacts from the start);
    ``options`` go to :class:`sim.Simulation`."""
    rng = np.random.default_rng(4)
    g = np.arange(5) * 2.02 * R                   # a dense block: contacts from the start
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    pos += rng.uniform(-0.03 * R, 0.03 * R, pos.shape)
    pos[:, 2] += 1.1 * R
    rad = R * rng.uniform(0.95, 1.05, len(pos))
    vel = rng.normal(0.0, 0.2, pos.shape)
    return sim.Simulation(pos, rad, sim.ContactModel(max_overlap=0.5), velocity=vel,
                          walls=[sim.Plane()],
                          dt=dt, integrator=integrator, skin=0.1 * R, threads=threads,
                          **options)


def _same(a, b):
    return (np.array_equal(a.position, b.position) and np.array_equal(a.velocity, b.velocity)
            and np.array_equal(a.angular_velocity, b.angular_velocity)
            and np.array_equal(a.contacts(), b.contacts()))


@pytest.mark.parametrize("box", [st.Grains, st.Contacts, st.Walls, st.Work, st.Status])
def test_every_field_has_a_legend_entry(box):
    """Each container's docstring names every field with its shape and dtype."""
    doc = box.__doc__
    for name in box._fields:
        assert re.search(rf"^    (\w+, )*{name}\b[\w, ]* : \(", doc, re.M), (box, name)


def test_checkpoint_through_npz_continues_bit_for_bit_and_reads_old_keys():
    a = _pile()
    a.run(8000)
    d = a.state_dict()
    assert "t0" not in d and {"tq", "rq", "gp", "ids", "hist", "hst", "whist", "wst",
                              "status", "track", "chunk", "step"} <= set(d)
    d["t0"] = 0.0                                  # what earlier versions wrote
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in d.items()})
    buf.seek(0)
    with np.load(buf) as z:
        loaded = {k: z[k] for k in z.files}        # scalars come back as 0-d arrays
    b = _pile()
    b.load_state_dict(loaded)
    assert b.step == a.step and b.time == a.time
    a.run(4000)
    b.run(4000)
    assert a.n_contacts[0] > 20 and _same(a, b)
    loaded["t0"] = np.array(0.5)
    with pytest.raises(ValueError, match="t0"):
        _pile().load_state_dict(loaded)


def test_checkpoint_without_wall_impulses_loads():
    """Checkpoints written before ``Walls.wlam`` was checkpointed still continue bit for bit
    (an explicit integrator's wlam has no columns)."""
    a = _pile("verlet")
    a.run(2000)
    d = a.state_dict()
    assert "wlam" in d and d["wlam"].shape[1] == 0
    del d["wlam"]
    b = _pile("verlet")
    b.load_state_dict(d)
    a.run(2000)
    b.run(2000)
    assert a.n_contacts[0] > 20 and _same(a, b)


def _fixed_width(d):
    """A state dict in the fixed-width list layout of earlier versions: ``nb``, ``hist``,
    ``hst``, ``lam`` (N, K, ...) with row lengths ``nbc`` instead of compressed rows."""
    nbs = d.pop("nbs")
    nbc = np.diff(nbs)
    k = int(nbc.max()) + 2
    n = len(nbc)
    for name in ("nb", "hist", "hst", "lam"):
        a = d[name]
        if name == "lam" and a.size == 0:
            d[name] = np.zeros((n, 0))
            continue
        wide = np.zeros((n, k) + a.shape[1:], dtype=a.dtype)
        for p in range(n):
            wide[p, :nbc[p]] = a[nbs[p]:nbs[p + 1]]
        d[name] = wide
    d["nbc"] = nbc.astype(np.int32)
    return d


@pytest.mark.parametrize("integrator", ["gear4", "implicit"])
def test_checkpoint_of_the_fixed_width_list_continues_bit_for_bit(integrator):
    """Checkpoints written before the list was stored in compressed rows load into the new
    layout entry for entry (springs, states and the implicit integrator's impulses)."""
    dt = 1e-6 if integrator == "gear4" else 1e-5
    a = _pile(integrator, dt=dt)
    a.run(3000)
    d = _fixed_width(a.state_dict())
    assert d["nb"].ndim == 2 and (d["hst"] != 0).sum() == a.n_contacts[0] > 20
    b = _pile(integrator, dt=dt)
    b.load_state_dict(d)
    ca, cb = a.state.contacts, b.state.contacts
    assert np.array_equal(ca.nbs, cb.nbs)
    used = ca.nbs[-1]
    for name in ("nb", "hist", "hst", "lam"):
        assert np.array_equal(getattr(ca, name)[:used], getattr(cb, name)[:used]), name
    a.run(3000)
    b.run(3000)
    assert _same(a, b)


def test_buffer_growth_inside_the_container_changes_nothing():
    """A contact buffer of one row overflows at the next rebuild; run() replaces it in the
    Work container and the trajectory is the same bit for bit."""
    a = _pile()
    b = _pile()
    a.run(3000)
    b.run(3000)
    b.state.grow_buffer(1)
    b._needs_rebuild = True
    a._needs_rebuild = True
    a.run(3000)
    b.run(3000)
    assert b.stats().buffer_rows > 1 and a.stats().rebuilds == b.stats().rebuilds
    assert a.n_contacts[0] > 20 and _same(a, b)


def test_stats_view():
    s = _pile()
    s.run(2000)
    k = s.stats()
    assert isinstance(k, st.EngineStats)
    assert (k.pair_contacts, k.wall_contacts) == s.n_contacts
    assert k.list_capacity == s.state.contacts.nb.shape[0] >= k.list_entries
    assert k.list_entries == s.state.contacts.nbs[-1] >= k.pair_contacts > 0
    # two row chunks by default: each has its spill rows for the forces on a later chunk
    assert k.rebuilds >= 1 and k.spill_rows == s.state.work.spf.shape[1] >= 64
    assert k.nbytes == s.state_nbytes() > s.n * 100
