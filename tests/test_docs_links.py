"""Every relative link of the Markdown documentation resolves: README.md, CHANGELOG.md,
docs/**/*.md and benchmarks/README.md.

A link ``[text](path)`` or ``![alt](path)`` must name an existing file or folder inside the
repository, relative to the page; a ``#anchor`` (alone, or after a path to a Markdown file) must
be the GitHub slug of a heading of that page. Links with a scheme (``https:``, ``mailto:``) and
anything inside code (fenced blocks, inline code) are not checked.
"""
from __future__ import annotations

import re
import sys
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


FENCE = re.compile(r"^(```|~~~).*?^\1[^\n]*$", re.M | re.S)
INLINE_CODE = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")
HEADING = re.compile(r"^(#{1,6})[ \t]+(.+?)[ \t]*#*[ \t]*$", re.M)


def pages() -> list[Path]:
    found = [ROOT / "README.md", ROOT / "CHANGELOG.md", ROOT / "benchmarks" / "README.md"]
    found += sorted((ROOT / "docs").rglob("*.md"))
    return [p for p in found if p.exists()]


def without_fences(text: str) -> str:
    """The text with its fenced code blocks blanked out (line numbers kept)."""
    return FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), text)


def without_code(text: str) -> str:
    """The text with fenced code blocks and inline code blanked out (line numbers kept)."""
    return INLINE_CODE.sub("", without_fences(text))


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: the rendered text, lower case, without punctuation,
    spaces turned into hyphens."""
    text = re.sub(r"`([^`]*)`", r"\1", heading)                    # inline code: its text
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", text)          # links: their text
    text = re.sub(r"(\*\*|__|\*)", "", text)                        # emphasis markers
    text = text.strip().lower()
    kept = "".join(ch for ch in text
                   if ch.isalnum() or ch in " -_" or unicodedata.category(ch)[0] == "M"
                   or unicodedata.category(ch) == "Pc")
    return kept.replace(" ", "-")


def anchors(page: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for m in HEADING.finditer(without_fences(page.read_text(encoding="utf-8"))):
        base = slug(m.group(2))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def links(page: Path) -> list[tuple[int, str]]:
    text = without_code(page.read_text(encoding="utf-8"))
    return [(text.count("\n", 0, m.start()) + 1, m.group(1)) for m in LINK.finditer(text)]


def broken_links(page: Path) -> list[str]:
    bad = []
    for lineno, target in links(page):
        if SCHEME.match(target):
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        where = f"{page.relative_to(ROOT)}:{lineno}: {target}"
        try:
            dest.relative_to(ROOT)
        except ValueError:
            bad.append(f"{where} (outside the repository)")
            continue
        if not dest.exists():
            bad.append(f"{where} (no such file)")
            continue
        if anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{where} (no heading with the anchor #{anchor})")
    return bad


def test_the_slug_rule():
    assert slug("The window at D = 24R") == "the-window-at-d--24r"
    assert slug("Larger time steps (`benchmarks/converge.py`)") == \
        "larger-time-steps-benchmarksconvergepy"
    assert slug("The wall angle, the paper's law") == "the-wall-angle-the-papers-law"
    assert slug("**Bold** and [a link](x.md)") == "bold-and-a-link"
    assert slug("Velocity profiles side by side") == "velocity-profiles-side-by-side"


def test_the_checker_sees_what_it_must(tmp_path, monkeypatch):
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "b.md").write_text("# B\n\n## Some part\n\n## Part (`x.py`)\n\n"
                                            "## Some part\n\n```\n# not a heading\n```\n")
    page = tmp_path / "docs" / "a.md"
    page.write_text("# A\n\n[ok](b.md) [ok](b.md#some-part) [ok](#a) [web](https://x.org)\n"
                    "[ok](b.md#part-xpy) [ok](b.md#some-part-1)\n"
                    "[missing](c.md) [bad anchor](b.md#not-a-heading) [up](../../x.md)\n"
                    "`[in code](nothing.md)`\n```\n[in a block](nothing.md)\n```\n"
                    "[also bad](#not-a-heading)\n")
    bad = broken_links(page)
    assert [b.split(": ", 1)[1] for b in bad] == [
        "c.md (no such file)", "b.md#not-a-heading (no heading with the anchor #not-a-heading)",
        "../../x.md (outside the repository)",
        "#not-a-heading (no heading with the anchor #not-a-heading)"]


@pytest.mark.parametrize("page", pages(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_relative_link_resolves(page):
    assert not broken_links(page), "broken links:\n" + "\n".join(broken_links(page))
