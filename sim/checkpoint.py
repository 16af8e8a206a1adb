"""Checkpoints of a :class:`sim.hopper.HopperRun`: its whole state in one ``.npz`` file,
written atomically (:func:`sim.atomic.atomic_write`), read back bit for bit.

The file holds the named arrays of :meth:`sim.hopper.HopperRun.state_dict` (which says what
they are), one ``.npz`` entry each; this module knows none of them.
"""
from __future__ import annotations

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
        The checkpoint file.  On a failed write it keeps its previous
        content and no temporary file is left; the error propagates.
    wall_s : float
        Wall seconds of this session of the run, added to those before it, s.
    """
    state = run.state_dict(wall_s)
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
        run.load_state_dict({k: z[k] for k in z.files}, source=f"checkpoint {path}")
