"""The screening of the readings of the paper's tangential law (docs/fidelity/screening.md):
per reading and case, the paper's quantities, and which of the paper's statements each
reading meets.

    python benchmarks/screening.py studies/screening/*.toml [--output /work/screen]
                                   [--write docs/fidelity] [--keep docs/fidelity/screening.csv]

It reads the task files of each screening study (a partial study is fine: tasks not yet run
are left out), derives the paper's quantities with :mod:`workflow.analysis` (the paper's
(rho, phi) grid profiles and the modulus of the mean velocity) and prints Markdown;
``--write`` writes ``screening.md`` and ``screening.csv`` there (atomically). ``--keep CSV``
keeps the rows of an earlier ``screening.csv`` whose task files are no longer at hand (a task
measured on another machine): a row derived now replaces the kept row of the same task.

Per task: the centre and wall exponents, I_MF over the default window and over a window that
starts at the orifice rim (the paper warns that I_MF depends on the window), I_LMF near the
orifice and at the top of the window (the mean of the first and of the last three bins; the
error is the spread of the time blocks), the flow rate, and the wall exponent over the two
halves of the averaging window. Errors are batch means over the time blocks.

The statements (the paper's, at alpha = 60 deg; :data:`STATEMENTS`), in the order of how
firmly it states them:

1. I_LMF rises up the window from about 0.8 towards 1 at D = 8R: the low end within 0.7-0.9,
   the top end at least 0.9 and above the low end by more than 0.1;
2. I_LMF is flat near 0.65 at D = 24R: |top - low| < 0.1, both ends within 0.55-0.75;
3. the wall exponents lie within 1.82-2.23 (the paper's 1.87-2.18 with its errors);
4. the wall exponent is larger at D = 24R than at D = 8R, by more than twice the error of the
   difference (the paper's largest, 2.176(5), is D = 24R at 60 deg);
5. the centre exponent is about 2 (within 1.8-2.2) at both;
6. I_MF is about 0.75: within 0.71-0.77 at both (default window).

Where a reading has run at D = 8R at all three wall angles, a second table says whether the
angles' I_LMF curves are the same, as the paper finds (:func:`angle_verdicts`).
"""
from __future__ import annotations

import argparse
import csv
import io
import itertools
import math
import sys
from pathlib import Path

import numpy as np

from sim.atomic import write_text_atomic
from workflow import analysis
from workflow.analysis.convergence import block_series, halves
from workflow.data.cube import CubeError, merge_tasks
from workflow.study.study import load_study

PROFILE = "grid"                    # the paper's (rho, phi) grid profiles


def reading_of(params: dict) -> str:
    """A task's reading of the tangential law, in words, from its parameters."""
    spring = params.get("contact.spring", "plane")
    wall = params.get("wall.spring", spring)
    parts = []
    if spring != "plane":
        parts.append(f"spring = {spring}" + ("" if wall == spring else f", wall {wall}"))
    elif wall != "plane":
        parts.append(f"wall spring = {wall}")
    if params.get("contact.regime", "hysteretic") != "hysteretic":
        parts.append(f"regime = {params['contact.regime']}")
    length = float(params.get("wall.spring_length", math.inf))
    if math.isfinite(length):
        parts.append(f"spring_length = {length:g} R")
    return "; ".join(parts) if parts else "paper's stated law"


def _sel(da, point):
    """``da`` at the grid point, over the dimensions it has."""
    return da.sel({k: v for k, v in point.items() if k in da.dims})


def _value(ds, name):
    return float(ds[name]) if name in ds else np.nan


def _block_err(series) -> float:
    """Standard error of the mean of a per-block series."""
    v = np.asarray(series, float)
    v = v[np.isfinite(v)]
    return float(np.std(v, ddof=1) / math.sqrt(v.size)) if v.size > 1 else np.nan


def rows_for(study_path: str, output: str) -> list[dict]:
    """One row per finished task of a screening study."""
    study = load_study(study_path)
    try:
        raw = merge_tasks(study, output)
    except CubeError:                  # no task of this study has finished yet
        return []
    if "task_done" not in raw:
        return []
    tasks = {t.name: t for t in study.tasks()}
    dims = [d for d in study.dims if d != "replica"]
    derived = analysis.derive(raw)
    rho_o = analysis.orifice_distance(raw)
    rows = []
    for combo in itertools.product(*[raw[d].values for d in dims]):
        point = dict(zip(dims, combo))
        if not bool(raw["task_done"].sel(point).all()):
            continue
        one = raw.sel(point)
        d = derived.sel(point).sel(profile=PROFILE)
        lo, hi = float(d["fit_rho_min"]), float(d["fit_rho_max"])
        name = str(raw["task_name"].sel(point).values)
        params = tasks[name].params if name in tasks else {}
        at_orifice = analysis.derive(one, float(_sel(rho_o, point)), hi).sel(profile=PROFILE)
        series = block_series(one, lo, hi).sel(profile=PROFILE)
        first, second, (t0, t_mid, t_end) = halves(one, lo, hi)
        rows.append({
            "study": study.name, "task": name, "reading": reading_of(params),
            "D": float(one["D"]) if "D" in one.coords else float(params.get("hopper.D")),
            "alpha": float(one["alpha"]) if "alpha" in one.coords else
            float(params.get("hopper.alpha")),
            "rho_min": lo, "rho_max": hi, "rho_orifice": float(_sel(rho_o, point)),
            "n_center": _value(d, "exponent_center"),
            "n_center_err": _value(d, "exponent_center_err"),
            "n_wall": _value(d, "exponent_wall"), "n_wall_err": _value(d, "exponent_wall_err"),
            "I_MF": _value(d, "I_MF"), "I_MF_err": _value(d, "I_MF_err"),
            "I_MF_orifice": _value(at_orifice, "I_MF"),
            "I_MF_orifice_err": _value(at_orifice, "I_MF_err"),
            "I_LMF_low": _value(d, "I_LMF_low"),
            "I_LMF_low_err": _block_err(series["I_LMF_low_block"].values),
            "I_LMF_top": _value(d, "I_LMF_top"),
            "I_LMF_top_err": _block_err(series["I_LMF_top_block"].values),
            "W": _value(d, "flow_rate"), "W_err": _value(d, "flow_rate_err"),
            "n_wall_first": float(first.sel(profile=PROFILE)["exponent_wall"]),
            "n_wall_second": float(second.sel(profile=PROFILE)["exponent_wall"]),
            "halves_s": f"{t0:g}-{t_mid:g} | {t_mid:g}-{t_end:g}",
            "flow_stopped_at": _value(d, "flow_stopped_at"),
        })
    return rows


def kept_rows(path: Path) -> list[dict]:
    """The rows of an earlier ``screening.csv``, numbers parsed back to float."""
    text = {"study", "task", "reading", "halves_s"}
    with open(path, newline="") as f:
        return [{k: (v if k in text else float(v)) for k, v in row.items()}
                for row in csv.DictReader(f)]


def merge_rows(kept: list[dict], derived: list[dict]) -> list[dict]:
    """``kept`` rows whose task is not in ``derived``, then ``derived``."""
    fresh = {(r["study"], r["task"]) for r in derived}
    return [r for r in kept if (r["study"], r["task"]) not in fresh] + derived


def _err(row, name):
    """The error of ``row[name]`` (0 where it has none)."""
    e = row.get(f"{name}_err", 0.0)
    return float(e) if np.isfinite(e) else 0.0


def _within(v, lo, hi):
    return bool(np.isfinite(v) and lo <= v <= hi)


#: (number, short text, test on the D = 8R and D = 24R rows of one reading)
STATEMENTS = (
    (1, "I_LMF rises from ≈ 0.8 towards 1 at 8R",
     lambda a, b: _within(a["I_LMF_low"], 0.7, 0.9) and a["I_LMF_top"] >= 0.9
     and a["I_LMF_top"] - a["I_LMF_low"] > 0.1),
    (2, "I_LMF flat near 0.65 at 24R",
     lambda a, b: abs(b["I_LMF_top"] - b["I_LMF_low"]) < 0.1
     and _within(b["I_LMF_low"], 0.55, 0.75) and _within(b["I_LMF_top"], 0.55, 0.75)),
    (3, "wall exponents within 1.82–2.23",
     lambda a, b: _within(a["n_wall"], 1.82, 2.23) and _within(b["n_wall"], 1.82, 2.23)),
    (4, "wall exponent larger at 24R than at 8R (by 2σ)",
     lambda a, b: b["n_wall"] - a["n_wall"]
     > 2 * math.hypot(_err(a, "n_wall"), _err(b, "n_wall"))),
    (5, "centre exponents ≈ 2 (1.8–2.2)",
     lambda a, b: _within(a["n_center"], 1.8, 2.2) and _within(b["n_center"], 1.8, 2.2)),
    (6, "I_MF within 0.71–0.77 (default window)",
     lambda a, b: _within(a["I_MF"], 0.71, 0.77) and _within(b["I_MF"], 0.71, 0.77)),
)


def verdicts(rows: list[dict]) -> list[dict]:
    """Per reading with both D = 8R and 24R at 60 deg: which statements it meets."""
    by = {}
    for r in rows:
        if r["alpha"] == 60.0:
            by.setdefault(r["reading"], {})[r["D"]] = r
    out = []
    for reading, cases in by.items():
        if 8.0 in cases and 24.0 in cases:
            met = {n: bool(test(cases[8.0], cases[24.0])) for n, _, test in STATEMENTS}
            out.append({"reading": reading, **{f"S{n}": met[n] for n in met},
                        "met": sum(met.values())})
    return out


#: the wall angles of the paper's statement that the I_LMF curves at D = 8R are the same
ANGLES = (45.0, 60.0, 75.0)


def angle_verdicts(rows: list[dict]) -> list[dict]:
    """Per reading with D = 8R rows at all three :data:`ANGLES`: whether the three angles'
    I_LMF ends (near the orifice and at the top of the window) agree, every pair within twice
    the error of its difference (the paper: the same curves within their fluctuations)."""
    by = {}
    for r in rows:
        if r["D"] == 8.0 and r["alpha"] in ANGLES:
            by.setdefault(r["reading"], {})[r["alpha"]] = r
    out = []
    for reading, cases in by.items():
        if len(cases) < len(ANGLES):
            continue
        same = all(abs(cases[a][k] - cases[b][k])
                   <= 2 * math.hypot(_err(cases[a], k), _err(cases[b], k))
                   for k in ("I_LMF_low", "I_LMF_top")
                   for a, b in itertools.combinations(ANGLES, 2))
        out.append({"reading": reading, "cases": cases, "same": same})
    return out


def _fmt(v, e=np.nan):
    if not np.isfinite(v):
        return "–"
    return analysis.format_value_err(v, e) if np.isfinite(e) and e > 0 else f"{v:.3f}"


def markdown(rows: list[dict]) -> str:
    head = ["reading", "D", "α", "n centre", "n wall", "n wall halves", "I_MF",
            "I_MF from orifice", "I_LMF low", "I_LMF top", "W (kg/s)"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in sorted(rows, key=lambda r: (r["reading"] != "paper's stated law", r["reading"],
                                         r["alpha"], r["D"])):
        out.append("| " + " | ".join([
            r["reading"], f"{r['D']:g}", f"{r['alpha']:g}",
            _fmt(r["n_center"], r["n_center_err"]), _fmt(r["n_wall"], r["n_wall_err"]),
            f"{_fmt(r['n_wall_first'])} → {_fmt(r['n_wall_second'])}",
            _fmt(r["I_MF"], r["I_MF_err"]), _fmt(r["I_MF_orifice"], r["I_MF_orifice_err"]),
            _fmt(r["I_LMF_low"], r["I_LMF_low_err"]), _fmt(r["I_LMF_top"], r["I_LMF_top_err"]),
            _fmt(r["W"], r["W_err"])]) + " |")
    v = verdicts(rows)
    if v:
        out += ["", "Statements met (✓) at α = 60°, D = 8R and 24R:", "",
                "| reading | " + " | ".join(f"{n}. {text}" for n, text, _ in STATEMENTS)
                + " | met |", "|" + "---|" * (len(STATEMENTS) + 2)]
        for r in sorted(v, key=lambda r: -r["met"]):
            out.append("| " + " | ".join([r["reading"]] + [
                "✓" if r[f"S{n}"] else "✗" for n, _, _ in STATEMENTS] + [str(r["met"])]) + " |")
    a = angle_verdicts(rows)
    if a:
        out += ["", "The three angles at D = 8R (the paper: the same I_LMF curves within their "
                "fluctuations; ✓ when every pair of ends agrees within 2σ):", "",
                "| reading | " + " | ".join(f"I_LMF low, {x:g}°" for x in ANGLES) + " | "
                + " | ".join(f"I_LMF top, {x:g}°" for x in ANGLES) + " | the same |",
                "|" + "---|" * (2 * len(ANGLES) + 2)]
        for r in a:
            c = r["cases"]
            out.append("| " + " | ".join(
                [r["reading"]]
                + [_fmt(c[x]["I_LMF_low"], c[x]["I_LMF_low_err"]) for x in ANGLES]
                + [_fmt(c[x]["I_LMF_top"], c[x]["I_LMF_top_err"]) for x in ANGLES]
                + ["✓" if r["same"] else "✗"]) + " |")
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("studies", nargs="+")
    ap.add_argument("--output", default="outputs")
    ap.add_argument("--write", type=Path, default=None)
    ap.add_argument("--keep", type=Path, default=None,
                    help="an earlier screening.csv: its rows whose tasks are not at hand stay")
    args = ap.parse_args(argv)
    rows = [r for path in args.studies for r in rows_for(path, args.output)]
    if args.keep is not None:
        rows = merge_rows(kept_rows(args.keep), rows)
    md = markdown(rows)
    print(md)
    if args.write is not None:
        args.write.mkdir(parents=True, exist_ok=True)
        buf = io.StringIO()
        if rows:
            w = csv.DictWriter(buf, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
        write_text_atomic(args.write / "screening-table.md", md)
        write_text_atomic(args.write / "screening.csv", buf.getvalue())
    return 0


if __name__ == "__main__":
    sys.exit(main())
