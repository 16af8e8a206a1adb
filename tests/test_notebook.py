"""docs/examples/explore-paper-study.ipynb: committed without outputs, and run top to bottom
(nbclient, a real kernel) against a compact cube; every figure it draws comes out as a PNG."""
from __future__ import annotations

import base64
import io
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "docs" / "examples" / "explore-paper-study.ipynb"
CUBE_LINE = "CUBE = Path("


def _read():
    nbformat = pytest.importorskip("nbformat", reason="the test extra's nbformat is missing")
    return nbformat, nbformat.read(NOTEBOOK, as_version=4)


def test_the_notebook_is_committed_without_outputs():
    _, nb = _read()
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, "the notebook has no code"
    for c in code:
        assert c.outputs == [] and c.execution_count is None, c.source[:60]
    assert sum(CUBE_LINE in c.source for c in code) == 1


def _committed_cube(nb) -> Path:
    (first,) = [c for c in nb.cells if c.cell_type == "code" and CUBE_LINE in c.source]
    line = next(ln for ln in first.source.splitlines() if ln.startswith(CUBE_LINE))
    return ROOT / line.split('"')[1]


def test_the_notebook_opens_a_committed_cube():
    _, nb = _read()
    path = _committed_cube(nb)
    assert path.exists(), f"the notebook's CUBE, {path}, is not in the repository"


@pytest.mark.slow
@pytest.mark.parametrize("which", ["committed", "tiny run"])
def test_the_notebook_runs_top_to_bottom_on_a_compact_cube(which, tiny_outputs, tmp_path):
    nbformat, nb = _read()
    nbclient = pytest.importorskip("nbclient", reason="the test extra's nbclient is missing")
    import matplotlib.image as mpimg
    import xarray as xr

    from workflow.data.compact import write_compact

    if which == "tiny run":
        root, rc = tiny_outputs
        assert rc == 0
        cube = write_compact(xr.load_dataset(root / "cube.nc"), tmp_path / "tiny-compact.nc")
        (first,) = [c for c in nb.cells if c.cell_type == "code" and CUBE_LINE in c.source]
        lines = [f"CUBE = Path({str(cube)!r})" if ln.startswith(CUBE_LINE) else ln
                 for ln in first.source.splitlines()]
        first.source = "\n".join(lines)
    client = nbclient.NotebookClient(nb, timeout=600, kernel_name="python3",
                                     resources={"metadata": {"path": str(ROOT)}})
    client.execute()                      # raises CellExecutionError on the first failure
    pngs = [o["data"]["image/png"] for c in nb.cells if c.cell_type == "code"
            for o in c.outputs if o.get("output_type") == "display_data"
            and "image/png" in o.get("data", {})]
    assert len(pngs) == 3                 # profiles and I_LMF, the laws, the I_MF map
    for png in pngs:
        image = mpimg.imread(io.BytesIO(base64.b64decode(png)), format="png")
        assert image.shape[0] > 200 and image.shape[1] > 300
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.outputs)
    assert "grid points done" in text and "exponent wall" in text
