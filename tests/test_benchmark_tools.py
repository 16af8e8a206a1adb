"""Every tool in benchmarks/ runs as ``python -m benchmarks.<tool>`` from the repository root
(a script answers --help; the modules the scripts share just import), so that a broken import
fails here rather than in a user's hands."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOLS = sorted(p.stem for p in (ROOT / "benchmarks").glob("*.py"))


@pytest.mark.slow
@pytest.mark.parametrize("tool", TOOLS)
def test_tool_runs_as_a_module(tool):
    r = subprocess.run([sys.executable, "-m", f"benchmarks.{tool}", "--help"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    if '__name__ == "__main__"' in (ROOT / "benchmarks" / f"{tool}.py").read_text():
        assert "usage" in r.stdout.lower()          # a script; the others are its modules
