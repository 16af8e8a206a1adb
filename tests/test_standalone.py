"""The repository stands alone: no tracked file outside tests/ refers to files that a clone
does not have (the steering folder beside the project and the two reference files in it; their
names are assembled below, so that this guard does not itself name them).

What the project relies on of those lives in docs/physics.md and docs/design.md.  Absolute
paths under a root mount of the same name (the README's example of a cluster's shared file
system for the outputs) are not references to that folder and are allowed.
"""
import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PHYSICS_REF, DESIGN_REF = "PHYSICS" + ".md", "DESIGN" + ".md"
FORBIDDEN_NAMES = (PHYSICS_REF, DESIGN_REF)
FOLDER = "sha" + "red/"
#: a path-like token that contains the folder name: the characters around it up to a separator
SHARED_TOKEN = re.compile(r"[^\s`'\"()\[\]<>{},;]*" + FOLDER + r"[^\s`'\"()\[\]<>{},;]*")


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
        if not token.startswith("/" + FOLDER):
            found.append(token)
    return found


def test_the_detector_sees_what_it_must():
    seeds, ref = FOLDER + "seeds", "../" + FOLDER + "reference/x.md"
    assert outside_references(f"see the paper in `{seeds}`") == [seeds]
    assert outside_references(f"(names fixed by {DESIGN_REF})") == [DESIGN_REF]
    assert outside_references(f"{PHYSICS_REF} shows") == [PHYSICS_REF]
    assert outside_references(f"open {ref}") == [ref]
    work = "/work/" + FOLDER + DESIGN_REF
    assert outside_references(f"cat {work}") == [DESIGN_REF, work]
    assert outside_references(f"--output /{FOLDER}outputs, a shared file system") == []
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
