"""The kernels' status array: where each code, counter and size sits, the result codes, and how
much a fixed-size array grows when a kernel reports it too small.

``Status.status`` (:class:`sim.state.Status`) is an int64 array of ``STATUS_SIZE`` entries;
``status[ST_CODE]`` is ``OK``, an ``OVERFLOW_*`` code (an array was too small: the kernel
stopped before writing past its end, set the size it needs, and Python grows the array with
:func:`with_margin` and resumes) or an ``ERR_*`` code (the run stops with a
:class:`sim.SimulationError`).
"""
from __future__ import annotations

from numba import njit

# status indices
ST_CODE, ST_STEP, ST_I, ST_J, ST_NEED_K, ST_NEED_M, ST_REBUILDS, ST_BUFFERED, \
    ST_PAIR_CONTACTS, ST_WALL_CONTACTS, ST_WALL, ST_NEED_S, ST_PREDICTED, ST_NEED_D = range(14)
STATUS_SIZE = 16

# status codes
OK = 0
OVERFLOW_NEIGHBORS = 1
OVERFLOW_BUFFER = 2
OVERFLOW_SPILL = 3
OVERFLOW_DASHPOT = 4
ERR_NAN = 10
ERR_OVERLAP = 11
ERR_LOST_CONTACT = 12
ERR_WALL_OVERLAP = 13


@njit(cache=True)
def with_margin(need):
    """The size to grow a fixed-size array to when ``need`` rows must fit: an eighth more, and
    64 (growth is rare, and a smaller array is memory saved for the whole run)."""
    return need + need // 8 + 64
