"""Checkpoint files: a run's state dict of named arrays in one ``.npz`` file, written
atomically (:func:`sim.atomic.atomic_write`) and read back bit for bit.

The state dict is :meth:`sim.hopper.HopperRun.state_dict` (which says what the arrays are);
this module knows none of them, and nothing of the run: it works on the dict alone.
"""
from __future__ import annotations

import os

import numpy as np

from .atomic import atomic_write

__all__ = ["write_state", "read_state"]


def write_state(state: dict[str, np.ndarray], path: str | os.PathLike) -> None:
    """Write the named arrays ``state`` to ``path`` atomically, one ``.npz`` entry each.

    Parameters
    ----------
    state : dict of str to numpy.ndarray
        The arrays (any shapes and dtypes that ``.npz`` stores without pickling).
    path : path-like
        The checkpoint file. On a failed write it keeps its previous content and no
        temporary file is left; the error propagates.
    """
    with atomic_write(path) as fh:
        np.savez(fh, **state)


def read_state(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The named arrays of the checkpoint file ``path``, as :func:`write_state` wrote them
    (no pickled objects are read)."""
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}
