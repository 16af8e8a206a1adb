"""Exceptions raised by the DEM engine."""


class SimulationError(RuntimeError):
    """A run went wrong (NaN, an excessive overlap, a lost contact, ...).

    The message names the step, the simulated time, the grains and the values involved.
    Attributes ``step``, ``time``, ``grains`` and ``value`` carry the same facts for programs.
    """

    def __init__(self, message, step=None, time=None, grains=(), value=None):
        super().__init__(message)
        self.step = step
        self.time = time
        self.grains = tuple(grains)
        self.value = value
