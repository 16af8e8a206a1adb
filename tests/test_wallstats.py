"""The grain–cone contact diagnostic behind the README's wall argument: the kernel
(sim.kernels.wallstats, through Simulation.wall_contacts) against a NumPy recomputation on a few
grains at a cone, its binning along rho against numpy.histogram, and
workflow.analysis.wall_friction on a synthetic cube with a known sticking fraction."""
import numpy as np
import pytest
import xarray as xr

import sim
from sim.kernels.binning import (ALONG_RHO, WallContactAccumulators,
                                 accumulate_wall_contacts)
from sim.kernels.contact import SLIDING, STICKING
from helpers.synthetic import add_wall_contacts, make_raw
from workflow.analysis import wall_friction

R = 0.005
ALPHA = 60.0
#: the wall's own law: a low Coulomb limit, so that the fast grains slide
WALL = sim.WallContact(kt=200.0, gamma_t=0.1, mu_s=0.3, mu_d=0.2, A=1e-4)
#: (height z, m; azimuth, deg; overlap, m; speed along the wall, m s-1), one grain each
GRAINS = [(0.05, 0.0, 4e-5, 0.3), (0.07, 72.0, 2e-5, 12.0), (0.09, 144.0, 6e-5, -0.5),
          (0.11, 216.0, 3e-5, -15.0), (0.13, 288.0, 5e-5, 0.05)]


def _cone_pile(integrator):
    """Five grains pressed onto the cone, sliding along it at their own speeds and spinning,
    and one grain on the axis touching nothing; a few steps give every contact its spring."""
    ta, sa, ca = np.tan(np.radians(ALPHA)), np.sin(np.radians(ALPHA)), np.cos(np.radians(ALPHA))
    pos, vel = [], []
    for z, azimuth, overlap, speed in GRAINS:
        r = (z * ca - (R - overlap)) / sa          # centre at R - overlap from the wall
        e_r = np.array([np.cos(np.radians(azimuth)), np.sin(np.radians(azimuth)), 0.0])
        pos.append(r * e_r + [0.0, 0.0, z])
        up_the_wall = ca * e_r + [0.0, 0.0, sa]
        vel.append(speed * up_the_wall - 0.01 * (ca * np.array([0, 0, 1.0]) - sa * e_r))
    pos.append([0.0, 0.0, 0.1])
    vel.append([0.0, 0.0, 0.0])
    omega = np.random.default_rng(3).uniform(-200.0, 200.0, (len(pos), 3))
    cone = sim.Cone(alpha_deg=ALPHA, orifice_diameter=0.02, height=0.3)
    dt = 2.5e-6 if integrator == "implicit" else 1e-6
    s = sim.Simulation(pos, [R], sim.ContactModel(wall=WALL), velocity=vel,
                       angular_velocity=omega, walls=[cone], gravity=(0, 0, 0), dt=dt,
                       integrator=integrator)
    s.run(20)
    assert cone.z_orifice < 0.05 and ta > 0
    return s, cone


def _numpy_wall_state(s):
    """(f_n, |F_t|, sliding) of each grain's contact with the cone (wall 0), from the grains'
    state and springs, by the cone's geometry in (r, z): the wall line r = z / tan(alpha),
    its inward normal (-sin alpha, cos alpha)."""
    a = np.radians(ALPHA)
    x, v, w = s.position, s.velocity, s.angular_velocity
    ids = s.state.grains.ids
    zeta = np.empty((s.n, 3))
    zeta[ids] = s.state.walls.whist[:, 0, :]
    state = np.empty(s.n, dtype=np.int8)
    state[ids] = s.state.walls.wst[:, 0]
    r = np.hypot(x[:, 0], x[:, 1])
    e_r = np.stack([x[:, 0] / np.maximum(r, 1e-300), x[:, 1] / np.maximum(r, 1e-300),
                    np.zeros(s.n)], axis=1)
    n = -np.sin(a) * e_r + np.cos(a) * np.array([0.0, 0.0, 1.0])
    dist = x[:, 2] * np.cos(a) - r * np.sin(a)
    overlap = s.radius - dist
    vc = v - dist[:, None] * np.cross(w, n)                 # contact point on the wall
    vcn = np.einsum("ij,ij->i", vc, n)
    vt = vc - vcn[:, None] * n
    model = s.model
    fn = model.E_eff_wall * np.sqrt(s.radius * np.maximum(overlap, 0.0)) * (
        overlap - model.wall_value("A") * vcn)              # dxi/dt = -n . v
    ft = np.linalg.norm(-model.wall_value("kt") * zeta - model.wall_value("gamma_t") * vt,
                        axis=1)
    touching = (state != 0) & (overlap > 0)
    return (np.where(touching, np.maximum(fn, 0.0), 0.0), np.where(touching, ft, 0.0),
            touching & (state == SLIDING))


@pytest.mark.parametrize("integrator", ["gear4", "verlet", "implicit"])
def test_wall_contact_state_matches_a_numpy_recomputation(integrator):
    s, cone = _cone_pile(integrator)
    fn, ft, sliding = s.wall_contacts(cone)
    fn_ref, ft_ref, sliding_ref = _numpy_wall_state(s)
    assert np.count_nonzero(fn) == len(GRAINS) and fn[-1] == 0.0 and ft[-1] == 0.0
    assert np.allclose(fn, fn_ref, rtol=1e-9, atol=0.0)
    assert np.allclose(ft, ft_ref, rtol=1e-9, atol=0.0)
    assert np.array_equal(sliding, sliding_ref)
    # the pile holds both regimes: the fast grains slide, the slow ones stick
    state = np.empty(s.n, dtype=np.int8)
    state[s.state.grains.ids] = s.state.walls.wst[:, 0]
    assert sliding[[1, 3]].all() and (state[[0, 2, 4]] == STICKING).all()


def test_wall_contact_binning_matches_numpy_histogram():
    rng = np.random.default_rng(11)
    n, nrho, drho, block = 400, 7, 0.02, 1
    pos = rng.normal(0.0, 0.06, (n, 3))
    fn = np.where(rng.random(n) < 0.7, rng.uniform(0.1, 5.0, n), 0.0)
    ft = rng.uniform(0.0, 1.0, n) * fn
    sliding = rng.random(n) < 0.3
    acc = WallContactAccumulators.zeros(3, nrho)
    accumulate_wall_contacts(pos, fn, ft, sliding, block, ALONG_RHO, 0.0, drho, *acc)
    rho = np.linalg.norm(pos, axis=1)
    edges = drho * np.arange(nrho + 1)
    on = fn > 0
    assert on.sum() > 100 and (rho[on] > edges[-1]).any()     # some fall off the top bin
    hist = lambda weights=None: np.histogram(rho[on], edges, weights=weights)[0]  # noqa: E731
    np.testing.assert_array_equal(acc.wallc_n[block], hist())
    np.testing.assert_allclose(acc.wallc_sum_ratio[block], hist(ft[on] / fn[on]), rtol=1e-12)
    np.testing.assert_array_equal(acc.wallc_sliding[block], hist(sliding[on].astype(float)))
    np.testing.assert_allclose(acc.wallc_sum_fn[block], hist(fn[on]), rtol=1e-12)
    for other in (0, 2):                                     # the other blocks stay empty
        assert not any(a[other].any() for a in acc)


def test_wall_friction_on_a_synthetic_cube_with_a_known_sticking_fraction():
    """The pooled fractions over the blocks, weighted by their contacts (1, 2, 3, 4 x the wall
    band's samples): each block's sticking fraction is off the known one by ``deviation``,
    whose weighted sum is zero (its plain mean is not)."""
    known = xr.DataArray([[0.97, 0.9], [0.8, 0.6]], dims=("D", "alpha"),
                         coords={"D": [8.0, 24.0], "alpha": [60.0, 75.0]})
    deviation = xr.DataArray([0.03, 0.0, 0.0, -0.0075], dims="block")
    raw = make_raw(D=(8.0, 24.0), alpha=(60.0, 75.0), n_blocks=4, n_rho=6,
                   rho_top=lambda D, alpha: 0.04 + 0.0 * D * alpha)
    raw = add_wall_contacts(raw, sticking=known + deviation, mobilised=0.25)
    wf = wall_friction(raw)
    assert set(wf.data_vars) == {"wall_mobilised_friction", "wall_sliding_fraction",
                                 "wall_contacts"}
    full = raw["rho"] <= 0.04
    fraction = wf["wall_sliding_fraction"].transpose("D", "alpha", "rho")
    np.testing.assert_allclose(fraction.where(full, drop=True),
                               (1.0 - known).expand_dims(rho=int(full.sum()), axis=-1),
                               rtol=1e-12)
    np.testing.assert_allclose(wf["wall_mobilised_friction"].where(full, drop=True), 0.25,
                               rtol=1e-12)
    # no contacts above the free surface: no fraction (NaN), not zero
    assert fraction.where(~full, drop=True).isnull().all()
    np.testing.assert_array_equal(wf["wall_contacts"], raw["wallc_n"].sum("block"))
    assert len(wall_friction(make_raw()).data_vars) == 0      # no wallc_*: nothing
