"""Durations for progress lines, plans and lock messages."""
from __future__ import annotations

import math


def format_seconds(s: float | None) -> str:
    """A duration in s as people read it: ``12.3 s``, ``4m05s``, ``2h07m``, ``3.5 d``; ``?``
    when unknown (None or not finite)."""
    if s is None or not math.isfinite(s):
        return "?"
    s = max(0.0, s)
    if s < 60:
        return f"{s:.1f} s"
    if s < 3600:
        return f"{int(s // 60)}m{int(s % 60):02d}s"
    if s < 86400 * 2:
        return f"{int(s // 3600)}h{int(s % 3600 // 60):02d}m"
    return f"{s / 86400:.1f} d"
