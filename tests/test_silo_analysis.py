"""A silo's task file, its analysis along the height, and its tables.

The silo's profile coordinate is the height above the orifice plane; the analysis works along
it (:func:`workflow.analysis.coordinate.profile_dim`), with no renaming. Checked
here against geometry and hand computations: the density regions' volumes, the window's start
at the orifice plane, the silo's variables from a short run, and the study's tables.
"""
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

from sim.hopper import HopperConfig, HopperRun
from workflow import analysis
from workflow.analysis import density
from workflow.analysis.window import WINDOW_SKIP_BINS
from workflow.run.task import result_to_dataset
from workflow.run.taskfile import check_task_file
from workflow.study.study import load_study

ROOT = Path(__file__).resolve().parents[1]
R = 0.005


@pytest.fixture(scope="module")
def silo_run():
    """A 600-grain flat-bottomed silo, settled 0.1 s and discharged 0.1 s."""
    cfg = HopperConfig(n_grains=600, shape="silo", silo_diameter=16 * R, orifice_diameter=7 * R,
                       alpha_deg=0.0, dt=2.5e-5, integrator="implicit",
                       dashpot_tolerance=1e-6, settle_time=0.1, duration=0.1,
                       average_start=0.02, n_blocks=2, lattice_spacing=2.5 * R,
                       reinsert_interval=0.02)
    res = HopperRun(cfg).run()
    params = {"hopper.shape": "silo", "hopper.silo_diameter": 16.0, "hopper.D": 7.0,
              "hopper.alpha": 0.0, "grains.radius": R, "grains.count": 600,
              "grains.density": 8000.0, "grains.polydispersity": 0.05, "protocol.dt": 2.5e-5,
              "protocol.sample_interval": 0.005, "protocol.average_start": 0.02,
              "protocol.duration": 0.1, "bins.blocks": 2, "bins.band_width": 2.0,
              "contact.mu_s": 0.8, "wall.mu_s": 0.8}
    return cfg, res, result_to_dataset(res, params, name="silo-test")


def test_a_silo_task_file_is_along_the_height(silo_run):
    cfg, res, ds = silo_run
    assert "height" in ds.dims and "rho" not in ds.dims
    assert "r_frac" in ds.dims and "phi_frac" not in ds.dims
    assert list(ds["component"].values) == ["z", "r", "theta"]
    np.testing.assert_allclose(ds["height_bnds"].values[:, 0], res.rho_edges[:-1])
    assert ds["height"].attrs["bounds"] == "height_bnds"
    # the settled bed's wall forces are those of the run, and its surface is above the orifice
    np.testing.assert_array_equal(ds["settled_wall_fn"].values, res.settled_wall_fn)
    assert cfg.z_orifice < float(ds["settled_top"]) < res.cone_height
    assert ds.attrs["silo_radius_m"] == pytest.approx(8 * R)


def test_the_silo_binning_counts_every_grain_above_the_orifice_once(silo_run):
    """The centre and wall bands and the grid see what the positions say (one snapshot)."""
    cfg, res, _ = silo_run
    from sim.kernels.binning import VelocityAccumulators
    from sim.kernels.binning_silo import accumulate_sample_silo
    rng = np.random.default_rng(1)
    n = 4000
    r = cfg.silo_radius * np.sqrt(rng.uniform(size=n))
    th = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(-0.02, 0.3, n)
    pos = np.stack([r * np.cos(th), r * np.sin(th), z], axis=1)
    vel = rng.normal(size=(n, 3))
    nh, nr, nz, ncol = 40, 10, 40, 10
    acc = VelocityAccumulators.zeros(1, nh, nr, nz, ncol)
    accumulate_sample_silo(pos, vel, 0, cfg.z_orifice, cfg.tan_alpha, cfg.silo_radius,
                           cfg.band_width, 0.01, 0.01, *acc)
    h = z - cfg.z_orifice
    inside = (h >= 0) & (h < nh * 0.01)
    assert acc.grid_n.sum() == inside.sum()
    assert acc.center_n.sum() == (inside & (r < cfg.band_width)).sum()
    assert acc.wall_n.sum() == (inside & (cfg.silo_radius - r < cfg.band_width)).sum()
    col = np.minimum((ncol * r / cfg.silo_radius).astype(int), ncol - 1)
    np.testing.assert_array_equal(acc.grid_n[0].sum(axis=0),
                                  np.bincount(col[inside], minlength=ncol))
    # components in the cylindrical frame: the vertical one is v_z
    k = (h[inside] / 0.01).astype(int)
    np.testing.assert_allclose(acc.grid_sum_v[0, :, :, 0].sum(axis=1),
                               np.bincount(k, weights=vel[inside, 2], minlength=nh))


def test_the_density_regions_of_a_flat_silo_are_annuli():
    """Flat bottom: column fractions f of R_s, so a region f0 <= f < f1 of a height bin dh
    has the volume pi R_s^2 (f1^2 - f0^2) dh, the wall's cut to where a grain centre can be,
    a grain radius from the cylinder: pi ((R_s - R)^2 - (f0 R_s)^2) dh."""
    rs, dh, ncol = 0.1, 0.01, 10
    h = (np.arange(5) + 0.5) * dh
    frac = np.linspace(0, 1, ncol + 1)
    ds = xr.Dataset(
        {"height_bnds": (("height", "nv"), np.stack([h - dh / 2, h + dh / 2], axis=1)),
         "r_frac_bnds": (("r_frac", "nv"), np.stack([frac[:-1], frac[1:]], axis=1))},
        coords={"height": h, "r_frac": 0.5 * (frac[:-1] + frac[1:])},
        attrs={"hopper.shape": "silo", "hopper.D": 8.0, "hopper.alpha": 0.0,
               "hopper.silo_diameter": 2 * rs / R, "grains.radius": R,
               "grains.polydispersity": 0.0})    # the wall's cut is then one radius R
    vol = density.region_volumes(ds)
    k = density.DENSITY_COLUMNS
    np.testing.assert_allclose(vol["center"].values, math.pi * rs ** 2 * frac[k] ** 2 * dh,
                               rtol=1e-12)
    np.testing.assert_allclose(vol["wall"].values,
                               math.pi * ((rs - R) ** 2 - (rs * frac[-1 - k]) ** 2) * dh,
                               rtol=1e-12)


def test_the_conical_bottom_regions_follow_the_cone_then_the_cylinder():
    """alpha = 45 deg: r_w = z below z_c = R_s, R_s above; the whole width's volume of a bin
    where a grain centre can be is the integral of pi r_c(z)^2, r_c = min(z - sqrt(2) R,
    R_s - R) (a grain radius normal to the cone, and from the cylinder; here exact to the
    midpoint rule's error)."""
    rs, dh = 0.1, 0.02
    d = 8 * R
    z_o = d / 2
    edges = np.arange(0, 0.2 + dh, dh)
    h = 0.5 * (edges[:-1] + edges[1:])
    ds = xr.Dataset({"height_bnds": (("height", "nv"),
                                     np.stack([edges[:-1], edges[1:]], axis=1))},
                    coords={"height": h},
                    attrs={"hopper.shape": "silo", "hopper.D": 8.0, "hopper.alpha": 45.0,
                           "hopper.silo_diameter": 2 * rs / R, "grains.radius": R,
                           "grains.polydispersity": 0.0,  # the walls' cut: one radius R
                           "bins.band_width": 1e6})     # bands wider than the silo: all of it

    top = rs - R

    def exact(z0, z1):            # integral of pi min(z - sqrt(2) R, R_s - R)^2 dz
        def prim(z):
            u = z - math.sqrt(2) * R
            return math.pi * (u ** 3 / 3 if u <= top else top ** 3 / 3 + top ** 2 * (u - top))
        return prim(z1) - prim(z0)
    want = [exact(z_o + a, z_o + b) for a, b in zip(edges[:-1], edges[1:])]
    got = density.region_volumes(ds)["center"].values
    np.testing.assert_allclose(got, want, rtol=2e-3)


def test_the_silo_analysis_starts_at_the_orifice_plane(silo_run):
    _, res, ds = silo_run
    out = analysis.derive(ds)
    assert "height" in out["I_LMF"].dims
    assert "fit_height_min" in out and "fit_rho_min" not in out
    width = float(np.diff(res.rho_edges)[0])
    assert float(out["fit_height_min"]) == pytest.approx(WINDOW_SKIP_BINS * width)
    for name in ("stagnant_fraction", "stagnant_angle", "transition_height",
                 "janssen_length", "wall_stress_settled", "settled_bulk_density"):
        assert name in out, name
    # the settled wall stress is the forces over the cylinder's area, bin by bin
    stress = out["wall_stress_settled"].values
    np.testing.assert_allclose(stress, res.settled_wall_fn / (2 * math.pi * 8 * R * width))
    # nothing of the cone's names: every variable along the height, the window named after it
    assert not {"rho", "phi_frac", "fit_rho_max", "dense_rho_max"} & set(out.variables)
    assert all("rho" not in v.dims for v in out.variables.values())
    assert "fit_height_max" in out and "dense_height_max" in out
    assert out["height"].attrs["bounds"] == "height_bnds"


def test_the_silo_variables_on_a_synthetic_funnel(silo_run):
    """A synthetic speed field: flowing for r < r_c, at rest outside (a vertical channel):
    the stagnant fraction is the annulus' share of the filled volume."""
    _, _, ds = silo_run
    internal = analysis.derive(ds)
    r = internal["r"].values
    cells = internal["speed_field"].copy()
    r_edges = analysis.params.edges_of(internal, "r")
    rc = 0.02
    speed = np.where(r[:, None] < rc, 0.5, 0.0) * np.ones(cells.shape)
    internal["speed_field"] = cells.copy(data=speed)
    internal["n_field"] = internal["n_field"].copy(data=np.full(speed.shape, 100.0))
    from workflow.analysis.silo import silo_variables
    got = silo_variables(internal)
    rs = 8 * R
    r_out = min(r_edges[-1], rs)
    # every cell is filled above the orifice plane (z_o = 0 for the flat bottom): the
    # stagnant cells are those with r >= first edge above r_c
    edge = r_edges[np.searchsorted(r_edges, rc)]
    want = (r_edges[-1] ** 2 - edge ** 2) / r_edges[-1] ** 2
    assert float(got["stagnant_fraction"]) == pytest.approx(want, rel=1e-9)
    assert r_out > edge


@pytest.mark.slow
def test_the_tiny_silo_study_end_to_end(tmp_path):
    """hopper run / analyze on studies/tiny_silo.toml: the silo's tables hold the cube's
    values."""
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-m", "workflow.cli", "run",
                           str(ROOT / "studies" / "tiny_silo.toml"), "--output", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    tables = out / "tiny-silo" / "tables"
    for name in ("imf", "flow_rate", "silo", "janssen"):
        assert (tables / f"{name}.md").exists(), name
    assert not (tables / "exponents.md").exists()       # no power law of rho in a silo
    cube = xr.open_dataset(out / "tiny-silo" / "cube.nc")
    derived = analysis.derive(cube)
    import csv
    rows = list(csv.DictReader(open(tables / "flow_rate.csv")))
    for row in rows:
        w = float(derived["flow_rate"].sel(alpha=float(row["alpha"])))
        assert float(row["flow_rate"]) == pytest.approx(w, rel=1e-9)
    study = load_study(ROOT / "studies" / "tiny_silo.toml")
    for task in study.tasks():
        assert check_task_file(out / "tiny-silo" / "tasks" / f"{task.name}.nc", task) is None


def test_linear_K_is_the_slope_through_the_origin():
    from workflow.analysis.silo import linear_K
    d = np.linspace(0.01, 0.3, 30)
    rng = np.random.default_rng(2)
    s = 0.7 * 4800 * 10 * d * (1 + 0.05 * rng.normal(size=d.size))
    k, err = linear_K(d, s, 4800.0, 10.0)
    assert abs(k - 0.7) < 3 * err and err < 0.02
    # exact data: exact K and zero error
    k, err = linear_K(d, 0.45 * 4800 * 10 * d, 4800.0, 10.0)
    assert k == pytest.approx(0.45, rel=1e-12) and err == pytest.approx(0.0, abs=1e-12)
    assert np.isnan(linear_K(d[:1], d[:1], 4800.0)[0])


def test_janssens_fit_leaves_out_the_cylinders_lower_edge(silo_run):
    """A settled bed whose wall stress is exactly K rho_b g d, except for a dip in the bin at
    the cylinder's lower edge (z_c = 0 here): the linear K is exact, because the edge bin
    (within two radii of z_c) is left out."""
    from workflow.analysis.silo import EDGE_CLEARANCE
    _, res, ds = silo_run
    ds = ds.copy()
    h = ds["height"].values
    width = float(np.diff(res.rho_edges)[0])
    top = float(ds["settled_top"])
    depth = np.clip(top - h, 0.0, None)
    rho_b = float(analysis.derive(ds)["settled_bulk_density"])
    k_true = 0.6
    stress = k_true * rho_b * 10.0 * depth
    stress[h < EDGE_CLEARANCE * R] *= 0.5                # the edge dip
    ds["settled_wall_fn"] = ("height", stress * 2 * math.pi * 8 * R * width)
    ds["settled_wall_contacts"] = ("height", np.where(depth > 0, 50.0, 0.0))
    out = analysis.derive(ds)
    assert float(out["janssen_K_linear"]) == pytest.approx(k_true, rel=1e-9)
    assert float(out["janssen_K_linear_err"]) == pytest.approx(0.0, abs=1e-9)
    assert np.isnan(float(out["janssen_length"]))       # a straight line: nothing saturates
