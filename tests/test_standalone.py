"""The repository stands alone: no tracked file outside tests/ refers to files that a clone
does not have (a ``shared/`` folder beside the project, its PHYSICS.md or DESIGN.md).

What the project relies on of those lives in docs/physics.md and docs/design.md.  Absolute
paths under a root ``/shared/`` mount (the README's example of a cluster's shared file
system, ``/shared/outputs``) are not references to such a folder and are allowed.
"""
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN_NAMES = ("PHYSICS.md", "DESIGN.md")
#: a path-like token that contains "shared/": the characters around it up to a separator
SHARED_TOKEN = re.compile(r"[^\s`'\"()\[\]<>{},;]*shared/[^\s`'\"()\[\]<>{},;]*")


def _tracked_files():
    if shutil.which("git") is None:
        pytest.skip("git is not available")
    proc = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True)
    if proc.returncode != 0:
        pytest.skip(f"not a git checkout ({proc.stderr.decode(errors='replace').strip()})")
    names = [n for n in proc.stdout.decode().split("\0") if n]
    return [ROOT / n for n in names if not n.startswith("tests/") and (ROOT / n).is_file()]


def outside_references(text: str) -> list[str]:
    """The references to files outside the repository that `text` contains."""
    found = [name for name in FORBIDDEN_NAMES if name in text]
    for token in SHARED_TOKEN.findall(text):
        if not token.startswith("/shared/"):
            found.append(token)
    return found


def test_the_detector_sees_what_it_must():
    assert outside_references("see the paper in `shared/seeds`") == ["shared/seeds"]
    assert outside_references("(names fixed by DESIGN.md)") == ["DESIGN.md"]
    assert outside_references("PHYSICS.md shows") == ["PHYSICS.md"]
    assert outside_references("open ../shared/reference/x.md") == ["../shared/reference/x.md"]
    assert outside_references("cat /work/shared/DESIGN.md") == ["DESIGN.md",
                                                                 "/work/shared/DESIGN.md"]
    assert outside_references("--output /shared/outputs, a shared file system") == []
    assert outside_references("docs/design.md and docs/physics.md") == []


def test_no_tracked_file_refers_to_files_outside_the_repository():
    offenders = []
    for path in _tracked_files():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue                       # a binary file
        for lineno, line in enumerate(text.splitlines(), 1):
            for ref in outside_references(line):
                offenders.append(f"{path.relative_to(ROOT)}:{lineno}: {ref}")
    assert not offenders, "references to files outside the repository:\n" + "\n".join(offenders)
