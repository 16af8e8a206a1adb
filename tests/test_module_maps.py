"""The module maps say what is there: every module of sim/, sim/kernels/ and each subpackage
of workflow/ is named in the layout of docs/design.md, under its package's line, and every
workflow subpackage's module is named in its package docstring or its comment map (the
``__init__.py`` a newcomer opens first)."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _layout() -> str:
    text = (ROOT / "docs" / "design.md").read_text(encoding="utf-8")
    start = text.index("## Layout")
    block = text[start:].split("```")[1]
    return block


def _entries(block: str) -> dict[str, str]:
    """The layout's text under each package name (``sim/``, ``sim/kernels/``, ``study/``,
    ...): a line that starts with the name, and its continuation lines."""
    out, name = {}, None
    for line in block.splitlines():
        m = re.match(r"\s*([a-z_]+/(?:[a-z_]+/)?)\s+(.*)", line)
        if m and not line.startswith(" " * 10):
            name = m.group(1)
            out[name] = m.group(2)
        elif name is not None:
            out[name] += " " + line.strip()
    return out


def _modules(folder: Path) -> list[str]:
    return sorted(p.stem for p in folder.glob("*.py") if p.stem != "__init__")


PACKAGES = [("sim/", ROOT / "sim"), ("sim/kernels/", ROOT / "sim" / "kernels")] + [
    (f"{p.name}/", p) for p in sorted((ROOT / "workflow").iterdir())
    if p.is_dir() and (p / "__init__.py").exists()]


@pytest.mark.parametrize("name,folder", PACKAGES, ids=[n for n, _ in PACKAGES])
def test_design_md_names_every_module(name, folder):
    entries = _entries(_layout())
    assert name in entries, f"docs/design.md's layout has no line for {name}"
    text = entries[name]
    missing = [m for m in _modules(folder) if not re.search(rf"\b{m}\b", text)]
    assert not missing, f"docs/design.md's layout leaves out {name}: {missing}"


@pytest.mark.parametrize("folder", [p for n, p in PACKAGES if n not in ("sim/", "sim/kernels/")],
                         ids=[n for n, _ in PACKAGES if n not in ("sim/", "sim/kernels/")])
def test_each_workflow_package_names_its_modules(folder):
    text = (folder / "__init__.py").read_text(encoding="utf-8")
    missing = [m for m in _modules(folder) if not re.search(rf"\b{m}\b", text)]
    assert not missing, f"{folder.relative_to(ROOT)}/__init__.py leaves out {missing}"
