"""The README's code works as written, on the tiny study.

- The two commands (install and run the demo; install and run the tests) are the first two
  ```bash blocks, and the test command is the one CI runs (`.ci/run`).
- The ```toml study block loads with the project's loader and is `studies/tiny.toml` (the same
  tasks, names and hashes included), as the README says.
- The ```python blocks run. Convention: a snippet works in a folder where the user has run the
  demo, so it opens `outputs/demo/cube.nc`. The test runs the tiny study (through the Python
  API, with the "From Python" snippet of docs/running.md) in a temporary folder, links
  `outputs/demo` to its output `outputs/tiny`, and runs each snippet there. The snippets of
  docs/analysis.md and docs/running.md that follow the same convention (they name
  `outputs/demo/cube.nc` or `studies/tiny.toml`) run too.
"""
from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DEMO_CUBE = "outputs/demo/cube.nc"
TINY = "studies/tiny.toml"

pytestmark = pytest.mark.slow


def code_blocks(path: Path, lang: str) -> list[str]:
    """The fenced ```lang blocks of a Markdown file, in order."""
    text = path.read_text(encoding="utf-8")
    return re.findall(rf"^```{lang}[ \t]*\n(.*?)^```[ \t]*$", text, re.M | re.S)


def runnable(path: Path) -> list[str]:
    """The python blocks of a page that follow the convention of this module."""
    return [b for b in code_blocks(path, "python") if DEMO_CUBE in b or TINY in b]


def run_snippet(code: str, where: Path, name: str) -> dict:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    old = Path.cwd()
    os.chdir(where)
    try:
        scope: dict = {"__name__": "__snippet__"}
        exec(compile(code, name, "exec"), scope)
        return scope
    finally:
        os.chdir(old)
        plt.close("all")


@pytest.fixture(scope="module")
def demo_folder(tmp_path_factory):
    """A folder laid out as after the demo: outputs/demo/ (the tiny study's output, run by
    the "From Python" snippet of docs/running.md, which writes outputs/tiny/)."""
    where = tmp_path_factory.mktemp("user")
    (where / "studies").mkdir()
    shutil.copy(ROOT / TINY, where / TINY)
    (snippet,) = [b for b in runnable(ROOT / "docs" / "running.md") if TINY in b]
    scope = run_snippet(snippet, where, "docs/running.md")
    assert scope["result"].exit_code == 0, scope["result"].summary()
    assert (where / "outputs" / "tiny" / "cube.nc").exists()
    (where / "outputs" / "demo").symlink_to("tiny", target_is_directory=True)
    return where


def test_the_two_commands_come_first_and_the_tests_are_ci_s():
    bash = [b.strip() for b in code_blocks(README, "bash")]
    assert bash[:2] == [
        "python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/hopper run "
        "studies/demo.toml",
        'python3 -m venv .venv && .venv/bin/pip install -e ".[test]" && .venv/bin/python -m '
        "pytest -q -n 2"]
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()
    assert ci[-1] == bash[1]
    text = README.read_text(encoding="utf-8")
    assert text.index(bash[0]) < text.index("```toml") < text.index("```python")


def test_the_readme_study_is_the_tiny_study(tmp_path):
    from workflow import load_study

    (block,) = code_blocks(README, "toml")
    path = tmp_path / "first.toml"
    path.write_text(block)
    study = load_study(path)
    tiny = load_study(ROOT / TINY)
    assert [t.name for t in study.tasks()] == [t.name for t in tiny.tasks()]
    assert [t.params for t in study.tasks()] == [t.params for t in tiny.tasks()]


def test_the_readme_has_one_python_snippet_and_it_follows_the_convention():
    blocks = code_blocks(README, "python")
    assert len(blocks) == 1 and runnable(README) == blocks
    assert "import workflow\n" in blocks[0] or "import workflow " in blocks[0]


def test_the_readme_snippet_runs_on_the_tiny_study(demo_folder):
    (snippet,) = runnable(README)
    scope = run_snippet(snippet, demo_folder, "README.md")
    assert set(scope["imf"]["I_MF"].dims) >= {"D", "alpha"}
    assert "I_MF" in scope["wider"] and "exponent_wall" in scope["wider"]


@pytest.mark.parametrize("page", ["docs/analysis.md"])
def test_the_docs_snippets_run_on_the_tiny_study(demo_folder, page):
    blocks = runnable(ROOT / page)
    assert blocks, f"{page} has no snippet that follows the convention"
    for i, snippet in enumerate(blocks):
        run_snippet(snippet, demo_folder, f"{page} [{i}]")


def test_the_from_python_snippet_wrote_the_tables_and_figures(demo_folder):
    tiny = demo_folder / "outputs" / "tiny"
    for name in ("exponents", "imf", "flow_rate", "beverloo"):
        assert (tiny / "tables" / f"{name}.md").exists(), name
    assert (tiny / "figures" / "figure2.png").exists()
    # the tiny study's 200-grain beds are dilute: no default window, so no figure 3
    # (tests/test_end_to_end.py)
    assert not (tiny / "figures" / "figure3.png").exists()
