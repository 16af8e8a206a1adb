"""Many-grain checks: momentum conservation, the neighbour search against an O(N^2) search at
every step, history carried across rebuilds, array growth, and the run guards."""
import numpy as np
import pytest

import sim
from sim.kernels.neighbors import brute_force_contacts

R = 0.005


def dense_cluster(n_side=7, spacing=2.02, p=0.05, seed=0, speed=0.2):
    """A cubic block of polydisperse grains with small overlaps and random velocities."""
    rng = np.random.default_rng(seed)
    g = np.arange(n_side) * spacing * R
    pos = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    pos += rng.uniform(-0.03 * R, 0.03 * R, pos.shape)
    rad = R * rng.uniform(1 - p, 1 + p, len(pos))
    vel = rng.normal(0.0, speed, pos.shape)
    omg = rng.normal(0.0, speed / R, pos.shape)
    return pos, rad, vel, omg


def _sorted_pairs(pairs):
    pairs = np.asarray(pairs).reshape(-1, 2)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))]


def _step_and_reference(s):
    """Run ``s`` one step; return the O(N^2) contacts at the positions its forces were
    evaluated at: the reported ones for Verlet and the implicit scheme, Gear's predicted ones
    (q0 + q1 + q2 + q3 + q4 of the state before the step) for Gear."""
    if s.integrator == "gear4":
        q = s.state.grains.tq
        evaluated = np.empty_like(q[0])
        evaluated[s.state.grains.ids] = q[0] + q[1] + q[2] + q[3] + q[4]
        s.run(1)
    else:
        s.run(1)
        evaluated = s.position
    return _sorted_pairs(brute_force_contacts(evaluated, s.radius))


def _linear_momentum(s):
    return (s.mass[:, None] * s.velocity).sum(axis=0)


def _angular_momentum(s):
    m = s.mass
    inertia = 0.4 * m * s.radius ** 2
    return (np.cross(s.position, m[:, None] * s.velocity).sum(axis=0)
            + (inertia[:, None] * s.angular_velocity).sum(axis=0))


@pytest.mark.parametrize("integrator", ["gear4", "verlet"])
def test_momentum_conserved_without_walls_and_gravity(integrator):
    pos, rad, vel, omg = dense_cluster()
    model = sim.ContactModel(max_overlap=0.5)
    s = sim.Simulation(pos, rad, model, velocity=vel, angular_velocity=omg, gravity=(0, 0, 0),
                       dt=1e-6, integrator=integrator)
    p0, l0 = _linear_momentum(s), _angular_momentum(s)
    scale_p = np.sum(s.mass * np.linalg.norm(s.velocity, axis=1))
    s.run(3000)
    assert s.n_contacts[0] > len(pos)            # a dense cluster: many live contacts
    assert np.allclose(_linear_momentum(s), p0, atol=1e-12 * scale_p)
    scale_l = scale_p * 10 * R * 7
    assert np.allclose(_angular_momentum(s), l0, atol=1e-9 * scale_l)


def test_neighbour_search_finds_exactly_the_brute_force_contacts_every_step():
    """Verlet evaluates the forces at the positions it reports, so s.contacts() must equal an
    O(N^2) search on s.position after every step; the list starts too small and must grow."""
    pos, rad, vel, omg = dense_cluster(speed=2.0)
    s = sim.Simulation(pos, rad, sim.ContactModel(max_overlap=0.5), velocity=vel,
                       angular_velocity=omg, gravity=(0, 0, 0), dt=2e-6, integrator="verlet",
                       skin=0.1 * R)
    s.state.grow_neighbors(1)        # force the overflow/growth path
    s._needs_rebuild = True
    n_checked = 0
    for _ in range(300):
        s.run(1)
        ref = _sorted_pairs(brute_force_contacts(s.position, s.radius))
        got = s.contacts()
        assert got.shape == ref.shape and np.array_equal(got, ref)
        n_checked += len(ref)
    stats = s.stats()
    assert stats.list_capacity > 1 and s.state.contacts.nb.shape[0] == stats.list_capacity
    assert stats.rebuilds > 3         # several rebuilds happened
    assert n_checked > 300 * len(pos)


def _half_list_reference(pos, rad, skin):
    """Slow NumPy reference of the neighbour list: row p holds, in ascending slot order, every
    q > p with |x_p - x_q| < R_p + R_q + skin."""
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
    near = d < rad[:, None] + rad[None, :] + skin
    return [np.flatnonzero(near[p, p + 1:]) + p + 1 for p in range(len(pos))]


@pytest.mark.parametrize("max_cells", [None, 27])
def test_neighbour_list_rows_equal_a_numpy_reference_entry_for_entry(max_cells):
    """The list the rebuild writes, row by row in slot order, against the O(N^2) reference;
    with the default grid (cells of the cutoff, 2.4R) and with 3 x 3 x 3 cells of 4.8R
    (max_cells = 27: every grain in an edge cell of the grid on some side)."""
    pos, rad, vel, omg = dense_cluster(speed=2.0, seed=4)
    skin = 0.3 * R
    s = sim.Simulation(pos, rad, sim.ContactModel(max_overlap=0.5), velocity=vel,
                       angular_velocity=omg, gravity=(0, 0, 0), dt=2e-6, integrator="verlet",
                       skin=skin)
    st = s.state
    if max_cells is not None:
        st.max_cells = max_cells
        st.work = st.work._replace(cell_start=np.zeros(max_cells + 2, dtype=np.int64))
    for _ in range(3):
        s.run(40)
        s._rebuild_now()
        assert max_cells is None or st.work.grid[3] > s.cutoff
        slot_pos, slot_rad = st.grains.tq[0], st.grains.gp[:, 0]
        nbs, nb = st.contacts.nbs, st.contacts.nb
        ref = _half_list_reference(slot_pos, slot_rad, skin)
        for p, want in enumerate(ref):
            assert np.array_equal(nb[nbs[p]:nbs[p + 1]], want), p
        assert nbs[len(pos)] == sum(len(r) for r in ref) > 2 * len(pos)


def _half_skin_reference(vel, rad, skin, look, cell):
    """NumPy reference of the per-grain half skins: min(h_max, max(skin/2, |v| look)) with
    h_max = max(skin/2, (cell - 2 R_max)/2)."""
    h_max = max(0.5 * skin, 0.5 * (cell - 2.0 * rad.max()))
    return np.minimum(h_max, np.maximum(0.5 * skin, np.linalg.norm(vel, axis=1) * look))


def test_per_grain_half_skins_and_rows_equal_a_numpy_reference():
    """With a look-ahead (``skin_lookahead``) each grain's half skin follows its speed within
    the room of the cells (3 x 3 x 3 cells of ~6R here), and row p holds every q > p closer
    than R_p + R_q + h_p + h_q, entry for entry; the wall candidates use R + 2 h."""
    pos, rad, vel, omg = dense_cluster(speed=2.0, seed=6)
    pos[:, 2] += 1.1 * R
    skin = 0.1 * R
    s = sim.Simulation(pos, rad, sim.ContactModel(max_overlap=0.5), velocity=vel,
                       angular_velocity=omg, gravity=(0, 0, 0), dt=2e-6, integrator="verlet",
                       skin=skin, skin_lookahead=400, walls=[sim.Plane()])
    st = s.state
    st.max_cells = 27
    for _ in range(3):
        s.run(40)
        s._rebuild_now()
        slot_pos, slot_rad = st.grains.tq[0], st.grains.gp[:, 0]
        h = _half_skin_reference(st.grains.tq[1], slot_rad, skin, 400 * s.dt, st.work.grid[3])
        assert np.allclose(st.work.hskin, h, rtol=1e-14, atol=0)
        assert (h > 0.5 * skin).mean() > 0.5 and h.max() <= 0.5 * (st.work.grid[3]
                                                                     - 2 * slot_rad.max())
        d = np.linalg.norm(slot_pos[:, None, :] - slot_pos[None, :, :], axis=-1)
        near = d < slot_rad[:, None] + slot_rad[None, :] + h[:, None] + h[None, :]
        nbs, nb = st.contacts.nbs, st.contacts.nb
        for p in range(len(pos)):
            assert np.array_equal(nb[nbs[p]:nbs[p + 1]], np.flatnonzero(near[p, p + 1:]) + p + 1)
        wall_near = slot_pos[:, 2] < slot_rad + 2 * h        # the plane z = 0
        assert np.array_equal(st.walls.wnear[:, 0].astype(bool), wall_near)


@pytest.mark.parametrize("integrator", ["verlet", "implicit", "gear4"])
def test_per_grain_skins_keep_every_contact_with_fewer_rebuilds(integrator):
    """A loose cluster (gaps of 0.6R) of grains at about 1 m/s, a dozen at 5 m/s: with the
    look-ahead the list must still hold every contact at every step (the forces' contacts
    equal an O(N^2) search on the evaluated positions: Verlet and the implicit scheme evaluate
    at the positions they report, Gear at its predicted ones) while the grains close their
    gaps and collide, and be rebuilt less often than with skin/2 alone."""
    pos, rad, vel, omg = dense_cluster(spacing=2.6, speed=0.6, seed=8)
    rng = np.random.default_rng(8)
    fast = rng.choice(len(pos), 12, replace=False)
    vel[fast] *= 5.0 / np.linalg.norm(vel[fast], axis=1)[:, None]
    rebuilds, checked = {}, 0
    for look in (0, 400):
        s = sim.Simulation(pos, rad, sim.ContactModel(max_overlap=0.5), velocity=vel,
                           angular_velocity=omg, gravity=(0, 0, 0), dt=2e-6,
                           integrator=integrator, skin=0.1 * R, skin_lookahead=look)
        s.state.max_cells = 64          # cells of ~18 mm: room for half skins up to 3.5 mm
        s._needs_rebuild = True
        for _ in range(3000):
            ref = _step_and_reference(s)
            assert np.array_equal(s.contacts(), ref)
            checked += len(ref)
        rebuilds[look] = s.stats().rebuilds
    assert checked > 2000                       # the grains did collide
    assert rebuilds[400] <= 0.5 * rebuilds[0], rebuilds


@pytest.mark.parametrize("integrator", ["verlet", "implicit", "gear4"])
@pytest.mark.parametrize("look", [0, 400])
def test_head_on_pair_just_outside_the_list_is_found_at_first_touch(integrator, look):
    """Two grains at 1 m/s towards each other, their gap 5 % wider than h_1 + h_2 (not in the
    list): the list must be rebuilt before they touch and the contact be there at the first
    step it exists (a rebuild test only 1.5 times too lax misses it). A third grain far away
    makes the cells wide enough for the look-ahead's half skins (0.8 mm; skin/2 = 0.25 mm)."""
    skin, dt, v = 0.1 * R, 2e-6, 1.0
    h = 0.5 * skin if look == 0 else v * look * dt
    gap = 2.0 * h * 1.05
    pos = np.array([[0.0, 0.0, 0.0], [2 * R + gap, 0.0, 0.0], [0.1, 0.0, 0.0]])
    vel = np.array([[v, 0.0, 0.0], [-v, 0.0, 0.0], [0.0, 0.0, 0.0]])
    s = sim.Simulation(pos, np.full(3, R), sim.ContactModel(max_overlap=0.5), velocity=vel,
                       gravity=(0, 0, 0), dt=dt, integrator=integrator, skin=skin,
                       skin_lookahead=look)
    s.state.max_cells = 2
    s._needs_rebuild = True
    s.run(1)
    assert np.allclose(np.sort(s.state.work.hskin)[1:], h, rtol=1e-9)
    first = None
    for step in range(1, int(1.5 * gap / (2 * v * dt))):
        ref = _step_and_reference(s)
        assert np.array_equal(s.contacts(), ref), step
        if first is None and len(ref):
            first = step
    assert first is not None and first > 0.9 * gap / (2 * v * dt)


def test_half_skins_never_exceed_the_room_of_the_cells():
    """Cells of exactly the cutoff (2 R_max + skin) leave no room: every half skin is skin/2
    however fast the grain; wider cells let the fast grains have up to (cell - 2 R_max)/2;
    Gear's stored dt v is converted by inv_vunit."""
    from sim.kernels.neighbors import half_skins
    gp = np.array([[R, 1.0, 1.0], [1.05 * R, 1.0, 1.0], [0.95 * R, 1.0, 1.0]])
    vel = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 0.6, 0.8]])      # 0, 10, 1 m/s
    skin, look = 0.2 * R, 1e-3
    h = np.empty(3)
    half_skins(gp, vel, 1.0, look, skin, 2 * 1.05 * R + skin, h)
    assert np.all(h == 0.5 * skin)
    cell = 2 * 1.05 * R + 6 * skin
    half_skins(gp, vel, 1.0, look, skin, cell, h)
    assert np.allclose(h, [0.5 * skin, 0.5 * (cell - 2 * 1.05 * R), 1e-3], rtol=1e-12)
    dt = 1e-6
    half_skins(gp, vel * dt, 1.0 / dt, look, skin, cell, h)           # Gear's scaled storage
    assert np.allclose(h, [0.5 * skin, 0.5 * (cell - 2 * 1.05 * R), 1e-3], rtol=1e-9)
    half_skins(gp, vel, 1.0, 0.0, skin, cell, h)                       # no look-ahead
    assert np.all(h == 0.5 * skin)


@pytest.mark.parametrize("bad", [-1, 2.5, True, "40", 10_001])
def test_skin_lookahead_is_validated(bad):
    with pytest.raises(ValueError, match="skin_lookahead.*whole number of steps"):
        sim.Simulation([[0.0, 0.0, 0.0]], [R], skin_lookahead=bad)


def test_skin_lookahead_default_and_zero():
    s = sim.Simulation([[0.0, 0.0, 0.0]], [R], velocity=[[3.0, 0.0, 0.0]])
    assert s.skin_lookahead == sim.simulation.DEFAULT_SKIN_LOOKAHEAD > 0
    flat = sim.Simulation([[0.0, 0.0, 0.0]], [R], velocity=[[3.0, 0.0, 0.0]], skin_lookahead=0)
    assert np.all(flat.state.work.hskin == 0.5 * flat.skin)


def test_gear_contacts_match_brute_force_on_predicted_positions():
    pos, rad, vel, omg = dense_cluster(speed=2.0, seed=3)
    s = sim.Simulation(pos, rad, sim.ContactModel(max_overlap=0.5), velocity=vel,
                       angular_velocity=omg, gravity=(0, 0, 0), dt=1e-6, skin=0.1 * R)
    for _ in range(100):
        ref = _step_and_reference(s)                # at Gear's predicted positions
        assert np.array_equal(s.contacts(), ref)


def test_verlet_fused_steps_match_single_steps_across_overflows(monkeypatch):
    """Within one call Verlet fuses each step's second half kick with the next step's first
    half (kick and drift). One call of 300 steps, which stops early to grow the neighbour list
    (handing back a drifted state), must give the trajectory of 300 calls of one step, which
    never fuse: a first half done twice or skipped would move the grains by v dt ~ 4e-6 m."""
    import sim.simulation as simulation
    handed_in = []                   # the `predicted` flag of every kernel call

    def counting(*args):
        handed_in.append(args[-1])
        return run_steps(*args)
    run_steps = simulation.run_steps
    monkeypatch.setattr(simulation, "run_steps", counting)
    runs = []
    for calls, steps in ((1, 300), (300, 1)):
        pos, rad, vel, omg = dense_cluster(speed=2.0, seed=5)
        s = sim.Simulation(pos, rad, sim.ContactModel(max_overlap=0.5), velocity=vel,
                           angular_velocity=omg, gravity=(0, 0, -10.0), dt=2e-6,
                           integrator="verlet", skin=0.1 * R)
        s.state.work.nbsec[:, 1] = 0     # the next rebuild overflows its sections: an early
        for _ in range(calls):           # stop in the middle of the long call
            s.run(steps)
        assert s.stats().list_capacity > 1 and s.stats().rebuilds > 3
        runs.append(s)
        if calls == 1:
            assert any(handed_in)    # the long call stopped and resumed a drifted state
    a, b = runs
    assert np.allclose(a.position, b.position, rtol=0, atol=1e-12)
    assert np.allclose(a.velocity, b.velocity, rtol=0, atol=1e-9)
    assert np.allclose(a.angular_velocity, b.angular_velocity, rtol=0, atol=1e-6)


def _settling_pile(rebuild_every_step, integrator="gear4"):
    pos, rad, vel, omg = dense_cluster(n_side=6, spacing=2.3, speed=0.05, seed=1)
    pos[:, 2] += 1.2 * R
    s = sim.Simulation(pos, rad, sim.ContactModel(), velocity=vel, angular_velocity=omg,
                       walls=[sim.Plane()], gravity=(0, 0, -10.0), dt=1e-6,
                       integrator=integrator, rebuild_every_step=rebuild_every_step,
                       skin=0.1 * R)
    return s


@pytest.mark.parametrize("integrator", ["gear4", "verlet"])
def test_rebuild_every_step_gives_the_same_trajectory(integrator):
    a = _settling_pile(False, integrator)
    b = _settling_pile(True, integrator)
    for _ in range(12):
        a.run(2500)
        b.run(2500)
    sliding = int((a.state.contacts.hst == 2).sum())
    assert a.n_contacts[0] > 50 and a.n_contacts[1] > 10       # friction history in play
    assert sliding + int((a.state.contacts.hst == 1).sum()) > 50
    assert 3 < a.stats().rebuilds < b.stats().rebuilds         # rebuild counts
    assert np.allclose(a.position, b.position, rtol=0, atol=1e-12)
    assert np.allclose(a.velocity, b.velocity, rtol=0, atol=1e-9)
    assert np.allclose(a.angular_velocity, b.angular_velocity, rtol=0, atol=1e-6)


def test_dropping_history_at_rebuild_would_be_detected():
    """The equivalence test above must be able to fail: clearing the springs at one rebuild
    changes the trajectory by far more than its tolerance."""
    a = _settling_pile(False)
    b = _settling_pile(False)
    a.run(10000)
    b.run(10000)
    b.state.contacts.hist[...] = 0.0
    b.state.contacts.hst[...] = 0
    a.run(10000)
    b.run(10000)
    assert np.max(np.abs(a.position - b.position)) > 1e-9


def test_overlap_guard_names_grains_and_step():
    with pytest.raises(sim.SimulationError) as err:
        sim.Simulation([[0, 0, 0], [1.4 * R, 0, 0]], [R, R], sim.ContactModel(),
                       gravity=(0, 0, 0))
    assert "grains 0 and 1" in str(err.value) and "R_eff" in str(err.value)
    # a fast grain driven through a wall
    s = sim.Simulation([[0, 0, R * 1.01]], [R], sim.ContactModel(A=0.0),
                       velocity=[[0, 0, -40.0]], walls=[sim.Plane()], gravity=(0, 0, 0))
    with pytest.raises(sim.SimulationError) as err:
        s.run(2000)
    assert "wall 0" in str(err.value) and err.value.step is not None and err.value.step > 0


def test_nan_guard():
    s = sim.Simulation([[0, 0, 0], [2.1 * R, 0, 0]], [R, R], sim.ContactModel(),
                       gravity=(0, 0, 0))
    s.state.grains.tq[1, 0, 0] = np.nan
    with pytest.raises(sim.SimulationError, match="non-finite"):
        s.run(10)


def test_input_validation():
    with pytest.raises(ValueError, match="radius"):
        sim.Simulation([[0, 0, 0]], [-1.0])
    with pytest.raises(ValueError, match="dt"):
        sim.Simulation([[0, 0, 0]], [R], dt=0.0)
    with pytest.raises(ValueError, match="integrator"):
        sim.Simulation([[0, 0, 0]], [R], integrator="rk4")
    with pytest.raises(ValueError, match="mu_d"):
        sim.ContactModel(mu_s=0.5, mu_d=0.6)
    with pytest.raises(ValueError, match="alpha"):
        sim.Cone(alpha_deg=95.0)


def test_stale_kernel_cache_is_removed(tmp_path):
    from sim.kernels import invalidate_stale_cache
    (tmp_path / "a.py").write_text("x = 1\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    (cache / "a.f-1.py311.nbi").write_text("index")
    assert invalidate_stale_cache(tmp_path)            # no stamp yet: cleaned
    (cache / "a.f-1.py311.nbc").write_text("code")
    assert not invalidate_stale_cache(tmp_path)        # same sources: kept
    assert (cache / "a.f-1.py311.nbc").exists()
    (tmp_path / "a.py").write_text("x = 2\n")          # a kernel source changed
    assert invalidate_stale_cache(tmp_path)
    assert not list(cache.glob("*.nb?"))


def test_a_stale_cache_under_numba_cache_dir_is_removed_too(tmp_path, monkeypatch):
    """With NUMBA_CACHE_DIR set, Numba keeps the kernels' cache in a folder of its own under
    it; a changed kernel source must clean that folder as well as __pycache__."""
    from numba.core import config
    from numba.core.caching import UserProvidedCacheLocator
    from sim.kernels import cache_dirs, invalidate_stale_cache
    src = tmp_path / "kernels"
    src.mkdir()
    (src / "a.py").write_text("x = 1\n")
    monkeypatch.setattr(config, "CACHE_DIR", str(tmp_path / "cache"))
    dirs = cache_dirs(src)
    numba_dir = tmp_path / "cache" / UserProvidedCacheLocator.get_suitable_cache_subpath(
        str(src / "a.py"))
    assert dirs == [src / "__pycache__", numba_dir]
    assert invalidate_stale_cache(src, numba_dir)
    (numba_dir / "a.f-1.py311.nbc").write_text("code")
    assert not invalidate_stale_cache(src, numba_dir)
    (src / "a.py").write_text("x = 2\n")
    assert invalidate_stale_cache(src, numba_dir)
    assert not list(numba_dir.glob("*.nb?"))
