"""The small part of Markdown that hopperflow's tables use, as HTML: headings (``#`` to
``####``), pipe tables, paragraphs and inline code; everything else is escaped text.

The tables of ``hopper analyze`` (``tables/*.md``) are written by
:mod:`workflow.report.tables` in exactly this subset, so a report can show them as they are,
without a Markdown library.
"""
from __future__ import annotations

import html
import re

__all__ = ["to_html"]

_CODE = re.compile(r"`([^`]+)`")


def _inline(text: str) -> str:
    """Escape ``text`` and render its inline code spans."""
    return _CODE.sub(lambda m: f"<code>{m.group(1)}</code>", html.escape(text, quote=False))


def _cells(line: str) -> list[str]:
    return [c.strip() for c in line.strip().strip("|").split("|")]


def _table(lines: list[str]) -> str:
    """A pipe table (header, separator, rows) as an HTML table."""
    head = _cells(lines[0])
    rows = [_cells(x) for x in lines[2:]] if len(lines) > 1 and set(lines[1]) <= set("|-: ") \
        else [_cells(x) for x in lines[1:]]
    out = ["<table>", "<thead><tr>" + "".join(f"<th>{_inline(c)}</th>" for c in head)
           + "</tr></thead>", "<tbody>"]
    out += ["<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in rows]
    return "\n".join(out + ["</tbody>", "</table>"])


def to_html(text: str, heading_offset: int = 0) -> str:
    """The Markdown ``text`` as an HTML fragment; headings move down ``heading_offset``
    levels (at most ``<h6>``)."""
    blocks, para, table = [], [], []

    def flush():
        if para:
            blocks.append("<p>" + _inline(" ".join(para)) + "</p>")
            para.clear()
        if table:
            blocks.append(_table(table))
            table.clear()

    for line in text.splitlines():
        stripped = line.strip()
        if stripped.startswith("|"):
            if para:
                flush()
            table.append(stripped)
            continue
        if table:
            flush()
        m = re.match(r"^(#{1,6})\s+(.*)$", stripped)
        if m:
            flush()
            level = min(6, len(m.group(1)) + heading_offset)
            blocks.append(f"<h{level}>{_inline(m.group(2))}</h{level}>")
        elif not stripped:
            flush()
        else:
            para.append(stripped)
    flush()
    return "\n".join(blocks)
