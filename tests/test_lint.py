"""The linter is part of the test command: ruff, with the rules chosen in pyproject.toml
([tool.ruff.lint]: pyflakes, pycodestyle's error-prone checks and line length, bugbear,
pylint's errors), over the whole tree."""
from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _ruff() -> list[str]:
    exe = Path(sys.executable).with_name("ruff")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("ruff")
    if found:
        return [found]
    pytest.fail("ruff is not installed: it is in the test extra (pip install -e '.[test]')")


def test_the_tree_passes_ruff():
    out = subprocess.run(_ruff() + ["check", "--output-format", "concise", "--no-cache",
                                    str(ROOT)], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr


def test_ruff_reads_the_projects_rules(tmp_path):
    """The chosen rules are in force: a file with an unused import fails the same check."""
    bad = tmp_path / "bad.py"
    bad.write_text("import os\n")
    out = subprocess.run(_ruff() + ["check", "--no-cache", "--config",
                                    str(ROOT / "pyproject.toml"), str(bad)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 1 and "F401" in out.stdout, out.stdout + out.stderr
