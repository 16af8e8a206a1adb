"""One task: study parameters → :class:`sim.hopper.HopperRun` → a self-describing NetCDF file.

The task parameters are the flat dotted-key dict of docs/dataset.md (lengths of the study file
in units of the mean radius R, angles in degrees); here they become SI for the engine, and the
result becomes a CF-1.10 dataset with sums and counts (so blocks, replicas and runs recombine
exactly), the discharge clock, every parameter and the provenance.
"""
from __future__ import annotations

import datetime as _dt
import platform
import subprocess
from pathlib import Path

import numba
import numpy as np
import xarray as xr

import sim
from sim.hopper import HopperConfig, HopperRun, HopperResult
from sim.stress import STRESS_COMPONENTS
from sim.validity import step_warning

from ..study import schema
from ..study.shapes import SILO_DIMS
from ..atomic import write_netcdf
from .layout import task_files

COMPONENTS = ["rho", "phi", "theta"]


#: the task parameters :func:`step_warnings` depends on (through :func:`config_from_params`)
STEP_PARAMETERS = ("protocol.integrator", "protocol.dt", "contact.A", "contact.E", "wall.A",
                   "wall.E", "grains.radius", "grains.density")


def step_warnings(cfg: HopperConfig) -> list[str]:
    """What the collision tests say of a task's time step (:func:`sim.validity.step_warning`),
    for its grain–grain dashpot (``contact.A``) and its grain–wall one (``wall.A``, as
    resolved), from its SI configuration (:func:`config_from_params`): one sentence per
    problem, none when the step is validated."""
    model = cfg.model
    grains = {"radius": cfg.radius, "density": cfg.density}
    out = []
    for label, A, E in (("contact", model.A, model.E),
                        ("wall", model.wall_value("A"), model.wall_value("E"))):
        text = step_warning(cfg.integrator, cfg.dt, A, E=E, **grains)
        if text and text not in out:
            out.append(f"wall.A: {text}" if label == "wall" else text)
    return out


def config_from_params(params: dict) -> HopperConfig:
    """The engine's SI configuration from a task's parameters.

    Every task-parameter field of the schema names its place in the configuration
    (:attr:`workflow.study.schema.Field.engine`); its value (:func:`~workflow.study.schema.
    task_value`: a field the task leaves out takes its default, an unset wall field the
    ``[contact]`` value) is converted to the field's type, and a length in units of the mean
    radius R (``unit == "R"``) is multiplied by ``grains.radius`` (m)."""
    radius = float(schema.task_value(params, "grains.radius"))
    top: dict = {}
    model: dict = {}
    wall: dict = {}
    for f in schema.FIELDS:
        if f.engine is None:
            continue
        value = f.type(schema.task_value(params, f.name))
        if f.unit == "R":
            value = value * radius
        if f.engine.startswith("model.wall."):
            wall[f.engine.removeprefix("model.wall.")] = value
        elif f.engine.startswith("model."):
            model[f.engine.removeprefix("model.")] = value
        else:
            top[f.engine] = value
    return HopperConfig(model=sim.ContactModel(wall=sim.WallContact(**wall), **model), **top)


def describe_threads(log) -> str:
    """The engine's threads over a run, as the task file records them: ``"1"`` when it ran on
    one count throughout, else each count from the simulated time it began, e.g.
    ``"1 from t = 0 s; 2 from t = 3.2 s"`` (:attr:`sim.hopper.HopperResult.thread_log`),
    ending in ``"(unknown before)"`` when the log starts after t = 0 (a run resumed from a
    checkpoint older than the log); ``"unknown"`` without a log."""
    if not log:
        return "unknown"
    if len(log) == 1 and log[0][0] == 0:
        return str(int(log[0][1]))
    text = "; ".join(f"{int(n)} from t = {t:.6g} s" for t, n in log)
    return text + (" (unknown before)" if log[0][0] > 0 else "")


def _git_commit() -> str:
    """The commit of the checkout this module was loaded from, with ``+dirty`` when the
    code's folders, ``sim/`` and ``workflow/``, differed from that commit; "unknown" outside a
    git checkout."""
    here = Path(__file__).resolve().parent
    root = here.parents[1]              # the checkout: workflow/run/ -> workflow/ -> root
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, timeout=5)
        commit = out.stdout.strip()
        if not commit:
            return "unknown"
        dirty = subprocess.run(["git", "diff", "--quiet", "HEAD", "--", "sim", "workflow"],
                               cwd=root, capture_output=True, timeout=5).returncode
        return commit + ("+dirty" if dirty == 1 else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


#: the code's commit, taken when the module is imported (when a worker loads the code), not
#: when a task file is written: a checkout changed during a long task must not relabel it
CODE_COMMIT = _git_commit()


def _bounds(edges):
    return np.stack([edges[:-1], edges[1:]], axis=1)


def result_to_dataset(res: HopperResult, params: dict, coords: dict | None = None,
                      name: str = "", tied: dict | None = None) -> xr.Dataset:
    """The per-task dataset of docs/dataset.md from a :class:`HopperResult`.

    ``coords`` (dimension -> value) become length-1 dimensions; ``tied`` (the task's
    ``[grid.zip]`` keys after the first: name -> ``(dimension, value)``) length-1
    coordinates along their dimension."""
    cfg = res.config
    rho_c = 0.5 * (res.rho_edges[:-1] + res.rho_edges[1:])
    r_c = 0.5 * (res.r_edges[:-1] + res.r_edges[1:])
    z_c = 0.5 * (res.z_edges[:-1] + res.z_edges[1:])
    avg = {"cell_methods": "time: sum"}
    band = {"center": "grain centre within band_width of the hopper axis",
            "wall": "grain centre within band_width of the cone wall (normal distance)"}
    data = {}
    for b, text in band.items():
        data[f"{b}_n"] = (("block", "rho"), getattr(res, f"{b}_n"),
                          {"units": "1", "long_name": f"grain-samples in the {b} band ({text})",
                           **avg})
        data[f"{b}_sum_v"] = (("block", "rho", "component"), getattr(res, f"{b}_sum_v"),
                              {"units": "m s-1", "long_name":
                               f"sum of velocity components over the {b}-band samples", **avg})
        data[f"{b}_sum_v2"] = (("block", "rho", "component"), getattr(res, f"{b}_sum_v2"),
                               {"units": "m2 s-2", "long_name":
                                f"sum of squared velocity components, {b} band", **avg})
        data[f"{b}_sum_speed"] = (("block", "rho"), getattr(res, f"{b}_sum_speed"),
                                  {"units": "m s-1", "long_name":
                                   f"sum of grain speeds |v| over the {b}-band samples", **avg})
    data["field_n"] = (("block", "r", "z"), res.field_n,
                       {"units": "1", "long_name": "grain-samples per meridional cell", **avg})
    data["field_sum_v"] = (("block", "r", "z", "component"), res.field_sum_v,
                           {"units": "m s-1", "long_name":
                            "sum of velocity components per meridional cell", **avg})
    grid = "cell of the (rho, phi) grid (paper's velocity field)"
    data["grid_n"] = (("block", "rho", "phi_frac"), res.grid_n,
                      {"units": "1", "long_name": f"grain-samples per {grid}", **avg})
    data["grid_sum_v"] = (("block", "rho", "phi_frac", "component"), res.grid_sum_v,
                          {"units": "m s-1", "long_name":
                           f"sum of velocity components per {grid}", **avg})
    data["grid_sum_speed"] = (("block", "rho", "phi_frac"), res.grid_sum_speed,
                              {"units": "m s-1", "long_name": f"sum of speeds |v| per {grid}",
                               **avg})
    wc = "grain contacts with the cone wall"
    data["wallc_n"] = (("block", "rho"), res.wallc_n,
                       {"units": "1", "long_name": f"{wc}, counted at every snapshot", **avg})
    data["wallc_sum_ratio"] = (("block", "rho"), res.wallc_sum_ratio,
                               {"units": "1", "long_name":
                                f"sum of the mobilised friction |F_t|/f_n over the {wc}", **avg})
    data["wallc_sliding"] = (("block", "rho"), res.wallc_sliding,
                             {"units": "1", "long_name": f"sliding {wc} (dynamic regime)", **avg})
    data["wallc_sum_fn"] = (("block", "rho"), res.wallc_sum_fn,
                            {"units": "N", "long_name": f"sum of the normal forces of the {wc}",
                             **avg})
    final = "at the end of the run"
    data["final_position"] = (("grain", "xyz"), res.final_position.astype(np.float32),
                              {"units": "m", "long_name": f"grain centres {final} (vertex at "
                               "the origin, z up)"})
    data["final_velocity"] = (("grain", "xyz"), res.final_velocity.astype(np.float32),
                              {"units": "m s-1", "long_name": f"grain velocities {final}"})
    data["grain_radius"] = (("grain",), res.grain_radius.astype(np.float32),
                            {"units": "m", "long_name": "grain radii"})
    data["discharged_mass"] = (("time",), res.discharged_mass,
                               {"units": "kg", "long_name":
                                "cumulative mass discharged through the orifice plane"})
    data["n_inside"] = (("time",), res.n_inside,
                        {"units": "1", "long_name": "grains above the orifice plane"})
    data["discharged_count"] = (("time",), res.discharged_count,
                                {"units": "1", "long_name":
                                 "cumulative net number of grains through the orifice plane"})
    data["reinserted_count"] = (("time",), res.reinserted_count,
                                {"units": "1", "long_name": "cumulative grains reinserted"})
    data["rho_bnds"] = (("rho", "nv"), _bounds(res.rho_edges), {"units": "m"})
    data["r_bnds"] = (("r", "nv"), _bounds(res.r_edges), {"units": "m"})
    data["z_bnds"] = (("z", "nv"), _bounds(res.z_edges), {"units": "m"})
    # fractions of the wall's angle (radius): the engine's columns are equal, so exactly
    # linspace(0, 1), the same numbers for every geometry (a division by the angle would
    # leave them a last digit apart, and the cube would not line them up)
    phi_frac_edges = res.phi_edges / res.phi_edges[-1]
    uniform = np.linspace(0.0, 1.0, len(phi_frac_edges))
    if np.allclose(phi_frac_edges, uniform, rtol=0.0, atol=1e-12):
        phi_frac_edges = uniform
    data["phi_frac_bnds"] = (("phi_frac", "nv"), _bounds(phi_frac_edges), {"units": "1"})
    phi_c = 0.5 * (phi_frac_edges[:-1] + phi_frac_edges[1:])
    ds = xr.Dataset(
        {k: xr.Variable(d, np.asarray(a), at) for k, (d, a, at) in data.items()},
        coords={
            "block": ("block", np.arange(cfg.n_blocks),
                      {"long_name": "time block of the averaging window", "units": "1"}),
            "rho": ("rho", rho_c, {"units": "m", "bounds": "rho_bnds", "long_name":
                                   "distance from the cone vertex", "axis": "X"}),
            "r": ("r", r_c, {"units": "m", "bounds": "r_bnds",
                             "long_name": "cylindrical radius"}),
            "z": ("z", z_c, {"units": "m", "bounds": "z_bnds", "positive": "up",
                             "long_name": "height above the cone vertex"}),
            "phi_frac": ("phi_frac", phi_c, {"units": "1", "bounds": "phi_frac_bnds",
                                             "long_name": "polar angle from the axis as a "
                                             "fraction of the wall's, phi / (90 deg - alpha)"}),
            "grain": ("grain", np.arange(len(res.grain_radius)),
                      {"long_name": "grain index", "units": "1"}),
            "xyz": ("xyz", ["x", "y", "z"], {"long_name": "Cartesian axis"}),
            "component": ("component", COMPONENTS,
                          {"long_name": "local spherical frame: e_rho outward from the "
                                        "vertex, e_phi along the polar angle from +z, "
                                        "e_theta azimuthal"}),
            "time": ("time", res.time, {"units": "s", "long_name":
                                        "time since the orifice opened"}),
        })
    now = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    attrs = {k: (v if not isinstance(v, bool) else int(v)) for k, v in params.items()}
    attrs.update({
        "Conventions": "CF-1.10",
        "title": f"hopperflow task {name}: conical hopper discharge, binned velocities",
        "institution": "hopperflow",
        "source": f"hopperflow {sim.__version__} DEM engine ({cfg.integrator}, dt = {cfg.dt} s)",
        "references": "F. G. R. Magalhaes, A. P. F. Atman, J. G. Moreira, H. J. Herrmann, "
                      "Analysis of the velocity field of granular hopper flow, "
                      "arXiv:1507.06223 (2015); T. Poschel, T. Schwager, Computational "
                      "Granular Dynamics (Springer, 2005)",
        "history": f"{now}: written by hopperflow workflow.run.task.run_task",
        "task": name,
        "code_version": sim.__version__,
        "git_commit": CODE_COMMIT,
        "numba_version": numba.__version__,
        "numpy_version": np.__version__,
        "xarray_version": xr.__version__,
        "python_version": platform.python_version(),
        "wall_time_s": float(res.wall_time),
        "particle_steps_per_s": float(res.particle_steps_per_s),
        "kinetic_energy_at_opening_J": float(res.kinetic_energy_at_opening),
        "n_reinserted": int(res.n_reinserted),
        "cone_height_m": float(res.cone_height),
        "z_orifice_m": float(cfg.z_orifice),
        "resumed_from_checkpoint": int(res.resumed),
        "engine_threads": describe_threads(res.thread_log),
        "engine_thread_changes": max(len(res.thread_log or []) - 1, 0),
        "engine_skin_m": float(res.skin),
        "engine_skin_lookahead_steps": int(res.skin_lookahead),
        # "" when the collision tests validate the step (sim.validity), else why not
        "step_warning": "; ".join(step_warnings(cfg)),
    })
    attrs.update(phase_timing_attrs(res.phase_timing, cfg.n_grains))
    ds.attrs.update(attrs)
    if cfg.is_silo:
        ds = _as_silo(ds, res)
    if coords:
        bnds = {b: ds[b] for b in ("rho_bnds", "r_bnds", "z_bnds", "phi_frac_bnds",
                                   "height_bnds", "r_frac_bnds") if b in ds}
        ds = ds.drop_vars(list(bnds))
        for dim, val in coords.items():
            ds = ds.expand_dims({dim: [val]})
        ds = ds.assign_coords({k: (dim, [val]) for k, (dim, val) in (tied or {}).items()
                               if dim in ds.dims})
        ds = ds.assign(bnds)            # the bounds do not grow with the grid dimensions
    return ds


SILO_COMPONENTS = ["z", "r", "theta"]


def _as_silo(ds: xr.Dataset, res: HopperResult) -> xr.Dataset:
    """A silo's task file: profiles along the height above the orifice plane (``height``),
    the grid's columns as fractions of the side wall's radius (``r_frac``): the names of
    :data:`workflow.study.shapes.SILO_DIMS`; components in the cylindrical frame, the
    settled bed's wall forces (Janssen) and the silo's geometry."""
    cfg = res.config
    ds = ds.rename(SILO_DIMS)
    ds["height"].attrs.update(bounds="height_bnds", long_name="height above the orifice plane")
    ds["r_frac"].attrs.update(bounds="r_frac_bnds", long_name=(
        "cylindrical radius as a fraction of the side wall's at that height, r / r_w(z), "
        "r_w(z) = min(z / tan(alpha), R_s)"))
    ds = ds.assign_coords(component=("component", SILO_COMPONENTS, {
        "long_name": "cylindrical frame: e_z up, e_r outward from the axis, e_theta azimuthal"}))
    ds["wall_n"].attrs["long_name"] = ("grain-samples in the wall band (grain centre within "
                                       "band_width of the side wall: the bottom's cone, then "
                                       "the cylinder)")
    for v in ("wallc_n", "wallc_sum_ratio", "wallc_sliding", "wallc_sum_fn"):
        ds[v].attrs["long_name"] = ds[v].attrs["long_name"].replace("the cone wall",
                                                                    "the side wall")
    ds["settled_wall_fn"] = xr.Variable(("height",), res.settled_wall_fn, {
        "units": "N", "long_name": "sum of the normal forces of the grain-cylinder contacts "
                                   "of the settled bed, just before the orifice opened"})
    ds["settled_wall_contacts"] = xr.Variable(("height",), res.settled_wall_contacts, {
        "units": "1", "long_name": "grain-cylinder contacts of the settled bed, just before "
                                   "the orifice opened"})
    ds["settled_bottom_load"] = xr.Variable((), float(res.settled_bottom_load), {
        "units": "N", "long_name": "vertical force of the settled bed on the silo's floor (the "
                                   "bottom and the closed orifice) just before the orifice "
                                   "opened; over g, Janssen's apparent mass"})
    if res.settled_stress is not None:
        ds = ds.assign_coords(stress_component=("stress_component", list(STRESS_COMPONENTS), {
            "long_name": "stress components in the cylindrical frame at each contact point: "
                         "zz, rr, theta-theta, rz (e_z up, e_r outward from the axis)"}))
        ds["settled_stress"] = xr.Variable(("height", "stress_component"), res.settled_stress, {
            "units": "Pa", "long_name": "mean contact stress of the settled bed per height bin "
                                        "just before the orifice opened (Love-Weber: the sum "
                                        "of F (x) l over the bin's contacts over its volume), "
                                        "compression positive"})
        ds["settled_stress_contacts"] = xr.Variable(("height",), res.settled_stress_contacts, {
            "units": "1", "long_name": "contacts (grain-grain and grain-wall) summed in "
                                       "settled_stress per height bin"})
        ds["settled_wall_ft_z"] = xr.Variable(("height",), res.settled_wall_ft_z, {
            "units": "N", "long_name": "sum of the vertical components of the tangential "
                                       "forces of the grain-cylinder contacts on the grains "
                                       "of the settled bed (positive up: the wall carries "
                                       "the bed), just before the orifice opened"})
        ds["settled_wall_ft"] = xr.Variable(("height",), res.settled_wall_ft, {
            "units": "N", "long_name": "sum of the magnitudes of the tangential forces of the "
                                       "grain-cylinder contacts of the settled bed, just "
                                       "before the orifice opened"})
    ds["settled_top"] = xr.Variable((), float(res.settled_top), {
        "units": "m", "long_name": "surface of the settled bed above the bottom cone's vertex "
                                   "(mean height of its 1 % highest grains) at the opening"})
    ds.attrs.update({
        "title": ds.attrs["title"].replace("conical hopper", "silo"),
        "silo_radius_m": float(cfg.silo_radius),
        "z_cylinder_m": float(cfg.z_cylinder),
        "silo_height_m": float(res.cone_height),
    })
    return ds


def phase_timing_attrs(timing: dict | None, n_grains: int) -> dict:
    """Task-file attributes of the engine's share of each phase's wall time (the steps this
    process ran: since the resume, for a resumed task), for comparison with ``hopper bench``:

    ``<phase>_particle_steps_per_s``
        grains x steps / wall s of the phase, protocol included;
    ``<phase>_engine_fraction``
        the share of that wall time spent inside :meth:`sim.Simulation.run` (the rest is the
        protocol: sampling, reinsertion, the inside checks, progress, checkpoints);
    ``<phase>_steps_per_rebuild``
        steps per neighbour-list rebuild; absent when the phase rebuilt no list (as
        ``hopper bench`` reports ``flowing_steps_per_rebuild`` as null).

    ``<phase>`` is ``settle`` or ``flow``; a phase that ran no steps here gives no attributes.
    """
    out = {}
    for phase, t in (timing or {}).items():
        if t["steps"] <= 0 or t["wall_s"] <= 0:
            continue
        out[f"{phase}_particle_steps_per_s"] = float(n_grains * t["steps"] / t["wall_s"])
        out[f"{phase}_engine_fraction"] = float(t["engine_s"] / t["wall_s"])
        if t["rebuilds"] > 0:
            out[f"{phase}_steps_per_rebuild"] = float(t["steps"] / t["rebuilds"])
    return out


def write_atomic(ds: xr.Dataset, path: Path) -> Path:
    """Write a task's dataset to ``path`` atomically (:func:`workflow.atomic.write_netcdf`), its
    numeric variables compressed (zlib, level 4)."""
    encoding = {v: {"zlib": True, "complevel": 4} for v in ds.data_vars
                if ds[v].dtype.kind in "fiu"}
    return write_netcdf(ds, path, engine="netcdf4", encoding=encoding)


def run_task(params: dict, task_dir, name: str, progress=None,
             checkpoint_interval: float = 600.0, threads: int = 1, coords=None,
             tied=None) -> Path:
    """Run one simulation and write ``task_dir/<name>.nc`` atomically.

    While it runs, the full state is checkpointed to ``task_dir/<name>.ckpt`` every
    ``checkpoint_interval`` wall seconds; a later call with the same parameters resumes from
    it. ``progress(dict)`` receives the engine's reports with the task name added.
    ``threads`` is the number of threads of the engine's kernels (``threads_per_task``);
    while it runs, a number in ``task_dir/<name>.threads`` (written by the run when cores
    fall idle at the end of a study) moves it onto that many (at most Numba's threads).
    ``coords`` and ``tied`` place the file on the study's grid (:func:`result_to_dataset`).
    """
    task_dir = Path(task_dir)
    task_dir.mkdir(parents=True, exist_ok=True)
    cfg = config_from_params(params)
    files = task_files(task_dir, name)
    ckpt = files["ckpt"]

    def report(d):
        if progress is not None:
            progress({"task": name, **d})

    most = min(numba.config.NUMBA_NUM_THREADS, cfg.chunks)   # (the engine's row chunks)

    def threads_request():
        """The threads the run asks for now (``<name>.threads``), or None."""
        try:
            return max(1, min(int(files["threads"].read_text()), most))
        except (OSError, ValueError):
            return None

    threads = max(1, min(int(threads), most), threads_request() or 1)
    run = HopperRun(cfg, checkpoint_path=ckpt, checkpoint_interval=checkpoint_interval,
                    progress=report, threads=threads, threads_request=threads_request)
    res = run.run()
    ds = result_to_dataset(res, params, coords, name, tied)
    out = write_atomic(ds, files["nc"])
    if ckpt.exists():
        ckpt.unlink()
    return out
