"""Plain fixed-width text tables for the terminal (``hopper plan``, the run summary)."""
from __future__ import annotations

__all__ = ["format_table"]


def format_table(header: list[str], rows: list[list[str]]) -> str:
    """``header`` and ``rows`` (lists of cells) as left-aligned columns two spaces apart, with
    a rule of dashes under the header; trailing blanks are stripped."""
    w = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(header)]
    line = lambda cells: "  ".join(c.ljust(w[i]) for i, c in enumerate(cells)).rstrip()  # noqa: E731
    return "\n".join([line(header), line(["-" * x for x in w])] + [line(r) for r in rows])
