"""Equal blocks of rows: how the threaded kernels split work whose rows all cost about the
same (the force pass balances its chunks by cost instead: :func:`sim.kernels.forces.partition`).
"""
from __future__ import annotations

from numba import njit


@njit(cache=True, inline="always")
def block_rows(b, nblock, n):
    """Rows ``lo:hi`` of block b when ``n`` rows are split into ``nblock`` equal blocks."""
    return n * b // nblock, n * (b + 1) // nblock
