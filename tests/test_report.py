"""``hopper report``: one self-contained HTML page per study, checked as a reader would: every
table and every figure of the study folder is on the page, each image decodes, every link
resolves inside the page, and the provenance of each task is there."""
from __future__ import annotations

import base64
import html.parser
import io
import shutil
import subprocess
from pathlib import Path

import matplotlib.image as mpimg
import matplotlib
import pytest

from helpers import fake_task
from conftest import copy_tiny_outputs
from workflow.cli import main
from workflow.report import build_report, write_report
from workflow.report.markdown import to_html
from workflow.run.execute import run_study
from workflow.study.study import load_study

matplotlib.use("Agg")
ROOT = Path(__file__).resolve().parents[1]


class Page(html.parser.HTMLParser):
    """The parts of a report a test looks at: ids, links, images, tables and their cells."""

    def __init__(self, text: str):
        super().__init__()
        self.ids, self.links, self.images, self.tables, self.cells = set(), [], [], 0, []
        self._in_td = False
        self.feed(text)

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.add(a["id"])
        if tag == "a" and "href" in a:
            self.links.append(a["href"])
        if tag == "img":
            self.images.append(a.get("src", ""))
        if tag == "table":
            self.tables += 1
        self._in_td = tag in ("td", "th")

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self._in_td = False

    def handle_data(self, data):
        if self._in_td:
            self.cells.append(data)


def check_page(text: str, sdir: Path) -> Page:
    """Every table file and figure of ``sdir`` on the page, decodable, links resolved."""
    page = Page(text)
    for md in sorted((sdir / "tables").glob("*.md")):
        assert f"table-{md.stem}" in page.ids, md.name
    pngs = sorted((sdir / "figures").glob("*.png"))
    assert len(page.images) == len(pngs)
    for src, png in zip(page.images, pngs):
        assert src.startswith("data:image/png;base64,"), src[:40]
        raw = base64.b64decode(src.split(",", 1)[1])
        assert raw == png.read_bytes()
        assert mpimg.imread(io.BytesIO(raw), format="png").ndim == 3
        assert f"figure-{png.stem}" in page.ids
    for href in page.links:
        assert href.startswith("#") and href[1:] in page.ids, href     # nothing outside
    return page


def test_markdown_tables_and_headings_become_html():
    text = "### Mass flow index\n\nWindow `rho` in m.\n\n| D | I_MF |\n|---|---|\n| 8 | 0.5 |\n"
    out = to_html(text, heading_offset=1)
    assert "<h4>Mass flow index</h4>" in out and "<code>rho</code>" in out
    assert "<th>D</th><th>I_MF</th>" in out and "<td>8</td><td>0.5</td>" in out
    assert to_html("a <b> & c") == "<p>a &lt;b&gt; &amp; c</p>"


def test_the_report_holds_manifest_tasks_tables_and_figures(tmp_path, make_study, dask_client):
    """A study run with the fake task, plus a table and a figure in its folder: the page has
    the manifest, each task's state and provenance, the table and the figure."""
    import matplotlib.pyplot as plt

    out = tmp_path / "out"
    study = load_study(make_study())
    assert run_study(study, out, client=dask_client, task_fn=fake_task.run_task,
                     stream=None).ok
    sdir = out / "t"
    (sdir / "tables").mkdir()
    (sdir / "tables" / "imf.md").write_text("### Mass flow index\n\n| D | I_MF |\n|---|---|\n"
                                            "| 8 | 0.55(1) |\n")
    (sdir / "figures").mkdir()
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    fig.savefig(sdir / "figures" / "flow_rate.png")
    plt.close(fig)
    path = write_report(study, out)
    assert path == sdir / "report.html"
    text = path.read_text()
    page = check_page(text, sdir)
    assert "0.55(1)" in page.cells and page.tables >= 2
    names = [t.name for t in study.tasks()]
    assert all(n in page.cells for n in names)
    assert page.cells.count("done") == len(names)
    assert "[grains]" in text and "count = 200" in text         # the resolved manifest
    assert "Beverloo" in text                                   # the figure's sentence


def test_a_report_of_a_study_not_run_says_what_is_missing(tmp_path, make_study):
    study = load_study(make_study())
    text = build_report(study, tmp_path / "nowhere")
    page = Page(text)
    assert page.cells.count("pending") == len(study.tasks())
    assert "No tables yet" in text and "No figures yet" in text and not page.images


@pytest.mark.slow
def test_hopper_run_writes_the_report_of_the_tiny_study(tmp_path, tiny_outputs):
    """The real engine, end to end: `hopper run` ends with report.html, and `hopper report`
    writes the same page again; every table and figure of the run is on it, with each task's
    commit, integrator and rate."""
    study = ROOT / "studies" / "tiny.toml"
    assert tiny_outputs[1] == 0
    sdir = copy_tiny_outputs(tiny_outputs, tmp_path / "out")
    out = sdir.parent
    page = check_page((sdir / "report.html").read_text(), sdir)
    assert len(page.images) >= 4 and page.tables >= 4      # tasks, exponents, imf, flow_rate
    assert "gear4" in page.cells and page.cells.count("done") == 4
    (sdir / "report.html").unlink()
    assert main(["report", str(study), "--output", str(out)]) == 0
    text = (sdir / "report.html").read_text()
    check_page(text, sdir)
    # the summary: what the study sweeps and how each task runs (the manifest is folded)
    assert ("<b>4 tasks</b> over D = 6, 8 × alpha = 60, 75; a cone of 200 grains, gear4 at "
            "dt = 1e-06 s, 0.05 s of flow averaged from 0.01 s.") in text
    assert "<details><summary>The resolved study file" in text
    assert "<td>1</td>" in text                            # each task's engine threads


@pytest.mark.slow
def test_the_report_renders_in_a_headless_browser(tmp_path, make_study):
    """A screenshot of the page in headless Chromium (where it is installed): the browser
    opens the file without a server and draws it."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("no Chromium on this machine (apt-get install chromium)")
    study = load_study(make_study())
    path = write_report(study, tmp_path / "out")
    shot = tmp_path / "report.png"
    subprocess.run([browser, "--headless", "--no-sandbox", "--disable-gpu",
                    "--disable-background-networking", "--no-first-run",
                    f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}",
                    "--window-size=1200,900", path.as_uri()], check=True, timeout=120,
                   capture_output=True)
    image = mpimg.imread(shot)
    assert image.shape[:2] == (900, 1200) and image.std() > 0.01   # not a blank page
