"""Numbers that a generator writes and a page repeats agree: each block of a page between
``<!-- name:begin -->`` and ``<!-- name:end -->`` holds what its generator wrote (a page is
edited by hand around the block, never inside it).

- README.md's ``perf`` block is docs/performance.md's (benchmarks/perf_table.py writes both);
- docs/fidelity/screening.md's ``screening`` block is docs/fidelity/screening-table.md
  (benchmarks/screening.py --write);
- docs/paper-study/README.md's ``paper-study`` block stands in docs/paper-study/comparison.md
  (benchmarks/paper_study.py --write).
"""
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def block(page: Path, name: str) -> str:
    text = page.read_text(encoding="utf-8")
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    assert text.count(begin) == 1 and text.count(end) == 1, f"{page}: one {name} block"
    return text[text.index(begin) + len(begin):text.index(end)].strip()


@pytest.mark.parametrize("page, name, source, whole", [
    ("README.md", "perf", "docs/performance.md", False),
    ("docs/fidelity/screening.md", "screening", "docs/fidelity/screening-table.md", True),
    ("docs/paper-study/README.md", "paper-study", "docs/paper-study/comparison.md", None),
])
def test_a_generated_block_holds_what_its_generator_wrote(page, name, source, whole):
    got = block(ROOT / page, name)
    assert got, f"{page}: the {name} block is empty"
    src = (ROOT / source).read_text(encoding="utf-8")
    if whole is None:                  # the block is a part of the generator's page
        assert got in src, f"{page}'s {name} block is not in {source}: regenerate it"
    elif whole:                        # the block is the generator's whole file
        assert got == src.strip(), f"{page}'s {name} block differs from {source}"
    else:                              # the same block in two pages
        assert got == block(ROOT / source, name), f"{page} and {source} differ"


def test_a_changed_number_is_caught(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("intro\n<!-- x:begin -->\n| a | 1.23(4) |\n<!-- x:end -->\n")
    assert block(page, "x") == "| a | 1.23(4) |"
    assert block(page, "x") != "| a | 1.24(4) |"
