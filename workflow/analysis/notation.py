"""Values with their standard errors in the paper's concise notation, ``1.868(3)``."""
from __future__ import annotations

import math

import numpy as np


def format_value_err(value: float, err: float) -> str:
    """Value with its standard error in the concise notation of the paper.

    The error keeps two significant digits when its leading digit is 1, else one; the value
    is rounded to the same decimal place: ``format_value_err(1.8683, 0.0031) == "1.868(3)"``,
    ``format_value_err(0.7134, 0.12) == "0.71(12)"``, ``format_value_err(123.4, 16) ==
    "123(16)"``, ``format_value_err(1234, 56) == "1230(60)"``.  A NaN error gives the value
    with 4 significant digits, a zero error (or one below 1e-10 of the value, round-off) the
    value with 6; a NaN value gives ``"nan"``.
    """
    if value is None or not np.isfinite(value):
        return "nan"
    if err is None or not np.isfinite(err):
        return f"{value:.4g}"
    if err < 0:
        raise ValueError(f"negative error {err!r}")
    if err == 0 or err <= 1e-10 * abs(value):  # exact (or round-off) errors
        return f"{value:.6g}"
    decimals = _error_decimals(err)
    rounded = round(err, decimals)
    if _error_decimals(rounded) != decimals:  # e.g. 0.0096 -> 0.010 -> two digits
        decimals = _error_decimals(rounded)
        rounded = round(err, decimals)
    if decimals > 0:
        return f"{value:.{decimals}f}({int(round(rounded * 10 ** decimals))})"
    scale = 10 ** (-decimals)
    return f"{int(round(value / scale) * scale)}({int(round(rounded))})"


def _error_decimals(err: float) -> int:
    """Decimal place to round to: 2 significant digits if the leading digit is 1, else 1."""
    exponent = math.floor(math.log10(err))
    leading = int(err / 10 ** exponent + 1e-9)
    return -exponent + (1 if leading == 1 else 0)
