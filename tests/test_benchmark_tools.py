"""Every tool in benchmarks/ runs as ``python -m benchmarks.<tool>`` from the repository root
(a script answers --help; the modules the scripts share just import), so that a broken import
fails here rather than in a user's hands.

One fresh interpreter runs them all, one after the other, with ``runpy`` as ``-m`` would
(``__main__``, ``sys.argv = [tool, "--help"]``), and reports each tool's exit status and
output: the imports are paid once, not once per tool."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOLS = sorted(p.stem for p in (ROOT / "benchmarks").glob("*.py"))

RUNNER = r"""
import contextlib, io, json, runpy, sys, traceback
out = {}
for tool in sys.argv[1:]:
    buf, err = io.StringIO(), io.StringIO()
    code = 0
    sys.argv = [tool, "--help"]
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        try:
            runpy.run_module(f"benchmarks.{tool}", run_name="__main__", alter_sys=True)
        except SystemExit as e:
            code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
        except BaseException:
            code = 1
            traceback.print_exc()
    out[tool] = {"code": code, "stdout": buf.getvalue(), "stderr": err.getvalue()[-2000:]}
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def helps():
    r = subprocess.run([sys.executable, "-c", RUNNER, *TOOLS], cwd=ROOT, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.parametrize("tool", TOOLS)
def test_tool_runs_as_a_module(tool, helps):
    r = helps[tool]
    assert r["code"] == 0, r["stderr"]
    if '__name__ == "__main__"' in (ROOT / "benchmarks" / f"{tool}.py").read_text():
        assert "usage" in r["stdout"].lower()          # a script; the others are its modules
