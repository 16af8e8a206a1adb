"""One self-contained HTML page per study (``hopper report``): the study as run, the plan
and the provenance of every task, the tables and the figures, with the figures embedded (PNG
as base64 ``data:`` URIs), so that the single file opens in any browser without a server and
can be mailed to a colleague.

Everything on the page is read from the study's output folder (``study.toml``,
``tasks/*.nc``, ``cube.nc``, ``tables/*.md``, ``figures/*.png``); nothing is recomputed, so a
report of a study still running shows what is there and says what is not.
"""
from __future__ import annotations

import base64
import datetime as _dt
import html
import itertools
import os
from pathlib import Path

import xarray as xr

from sim.atomic import write_text_atomic

from ..run.layout import study_dir
from ..run.plan import plan
from ..study.study import Study, dim_name
from .markdown import to_html

__all__ = ["FIGURE_CAPTIONS", "REPORT_NAME", "build_report", "write_report"]

#: the report's file name in the study folder
REPORT_NAME = "report.html"

#: one sentence per figure of :func:`workflow.figures.make_figures`, by file stem
FIGURE_CAPTIONS = {
    "figure1": "A snapshot of the grains in the hopper during the discharge (the paper's "
               "figure 1).",
    "figure2": "The grains' mean speed in the meridional (r, z) plane over the averaging "
               "window (the paper's figure 2).",
    "figure3": "Centre and wall speed profiles v_c, v_w and I_LMF along the profile "
               "coordinate for the orifices at one wall angle (the paper's figure 3).",
    "figure4": "The same profiles for the wall angles at one orifice (the paper's figure 4).",
    "flow_rate": "The mass flow rate W against the orifice, with Beverloo's fit.",
    "convergence": "Stationarity: the exponents, I_MF and I_LMF per time block of the "
                   "averaging window.",
    "wall_friction": "The friction the wall exerts: the mobilised |F_t|/f_n of its contacts "
                     "and the fraction sliding, along the profile coordinate.",
    "design_chart": "The design chart: I_MF and the flow regime over the swept wall angle "
                    "and friction.",
    "ilmf_height": "I_LMF along the silo's height: where the wall starts to move with the "
                   "centre.",
    "janssen": "The settled bed's stresses against depth: at the wall and, where the task "
               "files have the contact stress, across the bed, with Janssen's fit and "
               "prediction.",
    "janssen_mass": "Janssen's classic curve: the mass a slice of the settled bed carries "
                    "against the mass above it, and the floor's load.",
    "drain_flow": "A draining silo's flow rate against its fill height: where it leaves "
                  "Beverloo's height-free plateau.",
}

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 72em; padding: 0 1em;
       color: #222; line-height: 1.4; }
h1 { margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ccc; margin-top: 2em; }
nav a { margin-right: 1em; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.2em 0.5em; text-align: left; vertical-align: top; }
th { background: #f3f3f3; }
pre { background: #f7f7f7; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
figure { margin: 1.5em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.9em; color: #444; }
.note { color: #8a4b00; }
.wide { overflow-x: auto; } .wide td, .wide th { white-space: nowrap; }
.wide td.notes { white-space: normal; min-width: 20em; }
summary { cursor: pointer; }
"""

#: provenance columns of the task table: (heading, task-file attribute or parameter)
_PROVENANCE = (("integrator", "protocol.integrator"), ("dt (s)", "protocol.dt"),
               ("wall time", "wall_time_s"), ("particle-steps/s", "particle_steps_per_s"),
               ("threads", "engine_threads"),
               ("commit", "git_commit"), ("hopperflow", "code_version"),
               ("numba / numpy / xarray / python", None), ("step warning", "step_warning"))


def _e(x) -> str:
    return html.escape(str(x), quote=True)


def _duration(seconds: float) -> str:
    s = int(round(float(seconds)))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


def _task_attrs(path: Path) -> dict:
    """The global attributes of a task file, as xarray gives them (none of its data is read:
    netCDF4 opens the header alone, a tenth of the time of ``xr.open_dataset``); {} if it
    cannot be read."""
    import netCDF4

    try:
        with netCDF4.Dataset(path, "r") as nc:
            return {k: nc.getncattr(k) for k in nc.ncattrs()}
    except (OSError, ValueError, RuntimeError):
        return {}


def _cube_notes(sdir: Path) -> dict[str, list[str]]:
    """Per task name, the cube's notes: where its flow stopped (clogged) and why it has no
    window (dilute, shallow), from ``cube.nc``; {} without a cube."""
    path = sdir / "cube.nc"
    if not path.exists():
        return {}
    notes: dict[str, list[str]] = {}
    with xr.open_dataset(path) as cube:
        if "task_name" not in cube:
            return {}
        names = cube["task_name"]
        for idx in itertools.product(*[range(n) for n in names.shape]):
            point = dict(zip(names.dims, idx))
            name = str(names.isel(point).values)
            out = notes.setdefault(name, [])
            if "flow_stopped_at" in cube:
                stop = cube["flow_stopped_at"].isel({k: v for k, v in point.items()
                                                     if k in cube["flow_stopped_at"].dims})
                vals = [float(v) for v in stop.values.ravel() if v == v]
                if vals:
                    out.append(f"clogged: the flow stopped {min(vals):.3g} s after the opening")
            if "window_note" in cube:
                note = cube["window_note"].isel({k: v for k, v in point.items()
                                                 if k in cube["window_note"].dims})
                for v in {str(x) for x in note.values.ravel()}:
                    if v and v != "nan" and v not in out:
                        out.append(v)
    return notes


def _section(anchor: str, title: str, body: str) -> str:
    return f'<section id="{anchor}">\n<h2>{_e(title)}</h2>\n{body}\n</section>'


def _summary(study: Study) -> str:
    """One paragraph of what the study sweeps and how each task runs."""
    base = study.base
    grid = " × ".join(f"{dim_name(k)} = "
                      f"{', '.join(f'{v:g}' if isinstance(v, float) else str(v) for v in vals)}"
                      for k, vals in {**study.grid, **study.zip}.items())

    def value(key):
        return study.grid.get(key, study.zip.get(key)) or base.get(key)

    shape = value("hopper.shape") or "cone"

    return (f"<p><b>{study.n_tasks} task{'s' * (study.n_tasks != 1)}</b>"
            + (f" over {_e(grid)}" if grid else "")
            + (f", {study.replicas} replicas each" if study.replicas > 1 else "")
            + f"; a {_e(shape)} of {_e(value('grains.count'))} grains, "
            f"{_e(value('protocol.integrator'))} at dt = {_e(value('protocol.dt'))} s, "
            f"{_e(value('protocol.duration'))} s of flow averaged from "
            f"{_e(value('protocol.average_start'))} s.</p>")


def _manifest(study: Study, sdir: Path) -> str:
    path = sdir / "study.toml"
    text = path.read_text(encoding="utf-8") if path.exists() else study.to_toml()
    lines = text.count("\n") + 1
    return (_summary(study) + f"<details><summary>The resolved study file, every default "
            f"filled in ({lines} lines)</summary>\n<pre>{_e(text)}</pre>\n</details>")


def _tasks(study: Study, output, sdir: Path) -> str:
    rows, _ = plan(study, output)
    notes = _cube_notes(sdir)
    head = ["task", "state", "grains", "est. wall time"] + [h for h, _ in _PROVENANCE] \
        + ["notes"]
    out = ["<table>", "<thead><tr>" + "".join(f"<th>{_e(h)}</th>" for h in head)
           + "</tr></thead>", "<tbody>"]
    for r in rows:
        attrs = _task_attrs(sdir / "tasks" / f"{r.task.name}.nc") if r.state == "done" else {}
        cells = [r.task.name, r.state, int(r.task.params["grains.count"]),
                 _duration(r.wall_s)]
        for _, key in _PROVENANCE:
            if key is None:
                v = " / ".join(str(attrs.get(k, "—")) for k in
                               ("numba_version", "numpy_version", "xarray_version",
                                "python_version")) if attrs else "—"
            elif key.startswith("protocol."):
                v = r.task.params.get(key, "—")
            elif key == "wall_time_s" and key in attrs:
                v = _duration(attrs[key])
            elif key == "particle_steps_per_s" and key in attrs:
                v = f"{float(attrs[key]):.3g}"
            elif key == "git_commit" and key in attrs:
                v = str(attrs[key])[:10] + ("+dirty" if str(attrs[key]).endswith("+dirty")
                                            else "")
            else:
                v = attrs.get(key, "—") if attrs else "—"
            cells.append(v if v != "" else "none")
        task_notes = [n for n in [r.note] + notes.get(r.task.name, []) if n]
        if int(attrs.get("resumed_from_checkpoint", 0) or 0):
            task_notes.append("resumed from a checkpoint")
        cells.append("; ".join(task_notes) or "—")
        out.append("<tr>" + "".join(f"<td>{_e(c)}</td>" for c in cells[:-1])
                   + f'<td class="notes">{_e(cells[-1])}</td></tr>')
    out += ["</tbody>", "</table>"]
    out = ['<div class="wide">'] + out + ["</div>"]
    done = sum(r.state == "done" for r in rows)
    lead = (f"<p>{done} of {len(rows)} tasks done. The wall times and rates are those the task "
            "files record; the estimates those of <code>hopper plan</code>.</p>")
    return lead + "\n".join(out)


def _tables(sdir: Path) -> str:
    files = sorted((sdir / "tables").glob("*.md"))
    if not files:
        return '<p class="note">No tables yet: <code>hopper analyze</code> writes them.</p>'
    parts = []
    for f in files:
        parts.append(f'<div class="table" id="table-{_e(f.stem)}">'
                     f"<h3>{_e(f.stem)}</h3>\n"
                     f"{to_html(f.read_text(encoding='utf-8'), heading_offset=2)}</div>")
    return "\n".join(parts)


def _figures(sdir: Path) -> str:
    files = sorted((sdir / "figures").glob("*.png"))
    if not files:
        return '<p class="note">No figures yet: <code>hopper plot</code> draws them.</p>'
    parts = []
    for f in files:
        data = base64.b64encode(f.read_bytes()).decode("ascii")
        caption = FIGURE_CAPTIONS.get(f.stem, "")
        parts.append(f'<figure id="figure-{_e(f.stem)}"><img alt="{_e(f.stem)}" '
                     f'src="data:image/png;base64,{data}">'
                     f"<figcaption><b>{_e(f.name)}</b>. {_e(caption)}</figcaption></figure>")
    return "\n".join(parts)


def build_report(study: Study, output: str | os.PathLike = "outputs") -> str:
    """The report page of ``study`` (outputs under ``<output>/<name>/``) as HTML text."""
    from .. import __version__

    sdir = study_dir(study, output)
    now = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    sections = [("study", "The study as run", _manifest(study, sdir)),
                ("tasks", "Tasks: plan and provenance", _tasks(study, output, sdir)),
                ("tables", "Tables", _tables(sdir)),
                ("figures", "Figures", _figures(sdir))]
    nav = "<nav>" + "".join(f'<a href="#{a}">{_e(t)}</a>' for a, t, _ in sections) + "</nav>"
    desc = f"<p>{_e(study.description)}</p>" if study.description else ""
    body = "\n".join(_section(a, t, b) for a, t, b in sections)
    return (f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            f"<title>hopperflow report: {_e(study.name)}</title>\n<style>{_STYLE}</style>\n"
            f"</head>\n<body>\n<h1>hopperflow report: {_e(study.name)}</h1>\n{desc}\n"
            f"<p>Written {now} by hopperflow {_e(__version__)} from {_e(sdir)}.</p>\n{nav}\n"
            f"{body}\n</body>\n</html>\n")


def write_report(study: Study, output: str | os.PathLike = "outputs") -> Path:
    """Write the report to ``<output>/<name>/report.html`` (atomically); its path."""
    path = study_dir(study, output) / REPORT_NAME
    write_text_atomic(path, build_report(study, output))
    return path
