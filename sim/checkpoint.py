"""Checkpoints of a :class:`sim.hopper.HopperRun`: its whole state in one ``.npz`` file,
written atomically (:func:`sim.atomic.atomic_write`), read back bit for bit.

File format (unchanged): ``sim__<key>`` the engine's :meth:`sim.Simulation.state_dict`,
``acc__<key>`` the velocity and wall-contact accumulators, ``above`` (N,) bool (grain centre
above the orifice plane), ``meta`` a JSON string (the configuration's fingerprint, the random
generator's state, the discharge counters, the time series and the wall time so far).
"""
from __future__ import annotations

import json
import os
from typing import TYPE_CHECKING

import numpy as np

from .atomic import atomic_write

if TYPE_CHECKING:                       # sim.hopper imports this module
    from .hopper import HopperRun

__all__ = ["save_checkpoint", "load_checkpoint"]


def save_checkpoint(run: "HopperRun", path: str | os.PathLike, wall_s: float = 0.0) -> None:
    """Write the whole state of ``run`` to ``path`` atomically.

    Parameters
    ----------
    run : HopperRun
    path : path-like
        The checkpoint file (its folder must exist).  On a failed write it keeps its previous
        content and no temporary file is left; the error propagates.
    wall_s : float
        Wall seconds of this session of the run, added to those before it, s.
    """
    state = {f"sim__{k}": np.asarray(v) for k, v in run.sim.state_dict().items()}
    state.update({f"acc__{k}": v for k, v in {**run.acc, **run.wall_acc}.items()})
    meta = {
        "fingerprint": run.cfg.fingerprint(),
        "rng": run.rng.bit_generator.state,
        "opened": run.opened,
        "discharged": run.discharged,
        "crossed": run.crossed,
        "n_reinserted": run.n_reinserted,
        "ke_open": run.ke_open,
        "series": run.series,
        "wall_time": run.wall_time_before + wall_s,
    }
    state["meta"] = np.array(json.dumps(meta))
    state["above"] = run.above
    with atomic_write(path) as fh:
        np.savez(fh, **state)


def load_checkpoint(run: "HopperRun", path: str | os.PathLike) -> None:
    """Restore the state of ``run`` (built from the same configuration) from ``path``.

    Raises
    ------
    ValueError
        The checkpoint belongs to other parameters (its fingerprint differs).
    """
    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        if meta["fingerprint"] != run.cfg.fingerprint():
            raise ValueError(f"checkpoint {path} belongs to other parameters; remove it "
                             f"or run with the parameters it was made with")
        # scalars come back as 0-d arrays, which Simulation.load_state_dict accepts
        run.sim.load_state_dict({k[5:]: z[k] for k in z.files if k.startswith("sim__")})
        for acc in (run.acc, run.wall_acc):
            for k in acc:
                acc[k] = np.array(z[f"acc__{k}"])
        run.above = np.array(z["above"])
    run.rng.bit_generator.state = meta["rng"]
    run.opened = meta["opened"]
    run.discharged = meta["discharged"]
    run.crossed = meta["crossed"]
    run.n_reinserted = meta["n_reinserted"]
    run.ke_open = meta["ke_open"]
    run.series = meta["series"]
    run.wall_time_before = meta["wall_time"]
