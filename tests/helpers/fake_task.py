"""Fake task functions for the execution tests (importable by dask workers: tests/ is put on
PYTHONPATH by conftest.py).  They follow the contract of ``workflow.run.task.run_task`` and write a
small NetCDF with the schema of docs/dataset.md, swept parameters as length-1 dimensions.

State that must survive across processes (attempt counters, checkpoints) lives in files in
the task folder.
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import xarray as xr

from workflow.atomic import write_netcdf

COMPONENTS = ["rho", "phi", "theta"]
N_RHO, N_R, N_Z, N_T = 4, 3, 3, 5       # blocks: the task's bins.blocks


def expected_value(params: dict) -> float:
    """The number the fake puts into center_sum_v[..., 0]: identifies the grid point."""
    return params["hopper.D"] * 1000.0 + params["hopper.alpha"] + params["contact.mu_s"] / 10


def make_dataset(params: dict, coords: dict | None, extra_attrs: dict | None = None
                 ) -> xr.Dataset:
    R = params["grains.radius"]
    n_rho = N_RHO + (int(params["hopper.D"]) // 2) % 3    # the bin grid depends on the geometry
    rho = R * (1.0 + 2.0 * np.arange(n_rho))
    r = R * (1.0 + 2.0 * np.arange(N_R))
    z = R * (1.0 + 2.0 * np.arange(N_Z))
    t = np.linspace(0.0, params["protocol.duration"], N_T)
    v = expected_value(params)
    n_block = int(params["bins.blocks"])
    n = np.full((n_block, n_rho), 10, dtype=np.int64)
    sv = np.zeros((n_block, n_rho, 3))
    sv[..., 0] = v
    data = {
        "center_n": (("block", "rho"), n, {"units": "1"}),
        "center_sum_v": (("block", "rho", "component"), sv, {"units": "m s-1"}),
        "center_sum_v2": (("block", "rho", "component"), sv ** 2, {"units": "m2 s-2"}),
        "wall_n": (("block", "rho"), n.copy(), {"units": "1"}),
        "wall_sum_v": (("block", "rho", "component"), sv / 2, {"units": "m s-1"}),
        "wall_sum_v2": (("block", "rho", "component"), sv ** 2 / 4, {"units": "m2 s-2"}),
        "field_n": (("block", "r", "z"), np.ones((n_block, N_R, N_Z), dtype=np.int64), {}),
        "field_sum_v": (("block", "r", "z", "component"), np.ones((n_block, N_R, N_Z, 3)), {}),
        "discharged_mass": (("time",), t * params["hopper.D"], {"units": "kg"}),
        "n_inside": (("time",), np.full(N_T, params["grains.count"], dtype=np.int64), {}),
        "rho_bnds": (("rho", "nv"), np.stack([rho - R, rho + R], -1), {"units": "m"}),
        "r_bnds": (("r", "nv"), np.stack([r - R, r + R], -1), {"units": "m"}),
        "z_bnds": (("z", "nv"), np.stack([z - R, z + R], -1), {"units": "m"}),
    }
    ds = xr.Dataset(
        {k: xr.Variable(d, a, attrs) for k, (d, a, attrs) in data.items()},
        coords={"block": np.arange(n_block),
                "rho": ("rho", rho, {"units": "m", "bounds": "rho_bnds"}),
                "r": ("r", r, {"units": "m", "bounds": "r_bnds"}),
                "z": ("z", z, {"units": "m", "bounds": "z_bnds"}),
                "component": COMPONENTS, "time": ("time", t, {"units": "s"})})
    attrs = {k: v for k, v in params.items()}
    attrs.update({"Conventions": "CF-1.10", "title": "fake task",
                  "source": "tests/helpers/fake_task.py", "history": f"{time.time()}: fake"})
    attrs.update(extra_attrs or {})
    ds.attrs.update(attrs)
    if coords:
        for dim, val in coords.items():
            ds = ds.set_coords(["rho_bnds", "r_bnds", "z_bnds"]).expand_dims({dim: [val]})
            ds = ds.reset_coords(["rho_bnds", "r_bnds", "z_bnds"])
    return ds


def _write(ds: xr.Dataset, task_dir: Path, name: str) -> Path:
    out = Path(task_dir) / f"{name}.nc"
    ds.attrs.setdefault("task", name)
    return write_netcdf(ds, out)          # the task files' own writer (atomic)


def _log_call(task_dir: Path, name: str) -> None:
    with open(Path(task_dir) / "calls.log", "a") as fh:
        fh.write(name + "\n")


def run_task(params, task_dir, name, progress=None, checkpoint_interval=600.0, threads=1,
             coords=None):
    """Succeeds at once."""
    _log_call(task_dir, name)
    total = params["protocol.settle_time"] + params["protocol.duration"]
    if progress:
        progress({"task": name, "sim_time": total / 2, "total_time": total, "phase": "flow",
                  "wall_s": 0.01})
    return _write(make_dataset(params, coords), Path(task_dir), name)


def run_task_no_coords(params, task_dir, name, progress=None, checkpoint_interval=600.0,
                       threads=1):
    """Like run_task but without the coords keyword: the file has no grid dimensions."""
    _log_call(task_dir, name)
    return _write(make_dataset(params, None), Path(task_dir), name)


def failing_task(params, task_dir, name, progress=None, checkpoint_interval=600.0, threads=1,
                 coords=None):
    """Always fails at alpha = 75 (a 'blow-up'); succeeds elsewhere."""
    _log_call(task_dir, name)
    if params["hopper.alpha"] == 75.0:
        raise RuntimeError("simulated blow-up: 3 grains left the domain at t = 0.012 s")
    return run_task(params, task_dir, name, progress, checkpoint_interval, threads, coords)


def flaky_task(params, task_dir, name, progress=None, checkpoint_interval=600.0, threads=1,
               coords=None):
    """Fails on the first attempt at alpha = 75, succeeds on the retry."""
    marker = Path(task_dir) / f"{name}.flaky"
    if params["hopper.alpha"] == 75.0 and not marker.exists():
        marker.write_text("1")
        _log_call(task_dir, name)
        raise RuntimeError("transient failure")
    return run_task(params, task_dir, name, progress, checkpoint_interval, threads, coords)


def _checkpoint_then(params, task_dir, name, coords, die):
    ckpt = Path(task_dir) / f"{name}.ckpt"
    _log_call(task_dir, name)
    if not ckpt.exists():
        tmp = ckpt.with_suffix(".ckpt.tmp")
        tmp.write_text(json.dumps({"sim_time": 0.03}))
        os.replace(tmp, ckpt)
        die()
    state = json.loads(ckpt.read_text())
    ds = make_dataset(params, coords, {"resumed_from": state["sim_time"]})
    out = _write(ds, Path(task_dir), name)
    ckpt.unlink()
    return out


def crash_task(params, task_dir, name, progress=None, checkpoint_interval=600.0, threads=1,
               coords=None):
    """First call at D = 8: writes a checkpoint, then raises; a later call resumes from it."""
    if params["hopper.D"] != 8.0:
        return run_task(params, task_dir, name, progress, checkpoint_interval, threads, coords)

    def die():
        raise RuntimeError("simulated crash after the checkpoint")
    return _checkpoint_then(params, task_dir, name, coords, die)


def killing_task(params, task_dir, name, progress=None, checkpoint_interval=600.0, threads=1,
                 coords=None):
    """First call at D = 8: writes a checkpoint, then kills its worker process."""
    if params["hopper.D"] != 8.0:
        return run_task(params, task_dir, name, progress, checkpoint_interval, threads, coords)
    return _checkpoint_then(params, task_dir, name, coords, lambda: os._exit(1))


def progress_task(params, task_dir, name, progress=None, checkpoint_interval=600.0, threads=1,
                  coords=None):
    """Sends progress, then waits (up to 30 s) for the client to acknowledge it by creating
    ``<name>.seen``; finishes only if the message arrived while the task was running."""
    _log_call(task_dir, name)
    seen = Path(task_dir) / f"{name}.seen"
    total = params["protocol.settle_time"] + params["protocol.duration"]
    t0 = time.time()
    i = 0
    while not seen.exists():
        if time.time() - t0 > 30:
            raise RuntimeError("no acknowledgement of the progress messages within 30 s")
        progress({"task": name, "sim_time": min(total, 0.001 * i), "total_time": total,
                  "phase": "flow", "wall_s": time.time() - t0})
        i += 1
        time.sleep(0.1)
    (Path(task_dir) / f"{name}.acked").write_text(str(i))
    return _write(make_dataset(params, coords), Path(task_dir), name)


def gated_task(params, task_dir, name, progress=None, checkpoint_interval=600.0, threads=1,
               coords=None):
    """Marks ``<name>.started``, then waits (up to 60 s) for the file ``go`` in the task
    folder before it succeeds: keeps a run busy while a test starts a second one."""
    _log_call(task_dir, name)
    (Path(task_dir) / f"{name}.started").touch()
    t0 = time.time()
    while not (Path(task_dir) / "go").exists():
        if time.time() - t0 > 60:
            raise RuntimeError("no 'go' within 60 s")
        time.sleep(0.05)
    return _write(make_dataset(params, coords), Path(task_dir), name)


def full_disk_task(params, task_dir, name, progress=None, checkpoint_interval=600.0, threads=1,
                   coords=None):
    """Writes its output through the real writer (``workflow.run.task.write_atomic``) onto a disk
    that fills up: the NetCDF write puts 4 kB into its file, then raises OSError(ENOSPC)."""
    import errno
    from unittest import mock

    from workflow.run.task import write_atomic

    _log_call(task_dir, name)

    def to_netcdf(self, path, *args, **kwargs):
        with open(path, "wb") as fh:
            fh.write(b"\x89HDF\r\n\x1a\n" + b"\0" * 4096)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    ds = make_dataset(params, coords, {"task": name})
    with mock.patch.object(xr.Dataset, "to_netcdf", to_netcdf):
        return write_atomic(ds, Path(task_dir) / f"{name}.nc")


def waits_for_threads_task(params, task_dir, name, progress=None, checkpoint_interval=600.0,
                           threads=1, coords=None):
    """D = 8, alpha = 75: waits (up to 30 s) until ``<name>.threads`` asks for 2 engine
    threads (the run's idle cores, once it is the last task running), records what it saw in
    ``<name>.saw``, then succeeds. The others finish at once."""
    _log_call(task_dir, name)
    if params["hopper.D"] == 8 and params["hopper.alpha"] == 75:
        path = Path(task_dir) / f"{name}.threads"
        t0 = time.time()
        while not (path.exists() and path.read_text().strip() == "2"):
            if time.time() - t0 > 30:
                raise RuntimeError("no request for 2 threads within 30 s")
            time.sleep(0.05)
        (Path(task_dir) / f"{name}.saw").write_text(path.read_text())
    return _write(make_dataset(params, coords), Path(task_dir), name)
