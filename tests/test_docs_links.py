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


#: a prose pointer into a page by the name of its section: ``README, "Two threads"``,
#: ``README, section Analysis``, ``docs/running.md, "Resuming"``
POINTER = re.compile(r"(?<![(\w,])(README|docs/[\w/-]+\.md)(?:\.md)?,\s*"
                     r"(?:section\s+\"?|\")([^\"\n):;]+?)(?:\"|(?=[):;.,]\s|[):;]))")


def _pointer_sources() -> list[Path]:
    out = []
    for folder in ("sim", "workflow", "benchmarks", "studies", "tests", "docs"):
        out += [p for p in sorted((ROOT / folder).rglob("*"))
                if p.suffix in (".py", ".md", ".toml") and "__pycache__" not in p.parts]
    return out + [ROOT / "README.md"]


BOLD_ITEM = re.compile(r"^\s*[-*] \*\*(.+?)\*\*", re.M)


def _headings(page: Path) -> set[str]:
    """The page's headings, and the bold terms that open its list items (a named paragraph
    such as "**Readings of the tangential law**"), in lower case."""
    text = FENCE.sub("", page.read_text(encoding="utf-8"))
    names = [m.group(2) for m in HEADING.finditer(text)] + BOLD_ITEM.findall(text)
    return {n.strip().strip("`").lower() for n in names}


def test_every_section_pointer_names_a_heading_of_its_page():
    """A comment or page that sends the reader to "README, section X" (or a docs page's "X")
    names a heading that exists there (the README's sections move; stale pointers stay)."""
    stale = []
    for src in _pointer_sources():
        if src == Path(__file__).resolve():
            continue
        for m in POINTER.finditer(src.read_text(encoding="utf-8", errors="replace")):
            page = ROOT / ("README.md" if m.group(1) == "README" else m.group(1))
            name = m.group(2).strip().strip("`").lower()
            if not page.exists() or not any(h.startswith(name) for h in _headings(page)):
                stale.append(f"{src.relative_to(ROOT)}: {m.group(0)!r}")
    assert stale == []


def test_the_pointer_pattern_finds_pointers():
    text = ('see README, "Two threads"; README, section Analysis) and '
            'docs/running.md, "Resuming". code_blocks(README, "bash") is code.')
    assert [(m.group(1), m.group(2)) for m in POINTER.finditer(text)] == [
        ("README", "Two threads"), ("README", "Analysis"), ("docs/running.md", "Resuming")]
