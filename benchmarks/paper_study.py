"""The paper's study beside the paper: per case of ``studies/paper-fast.toml`` (or any study
on the paper's grid), hopperflow's exponents, I_MF, I_LMF near the orifice and at the top of
the window and flow rate, next to what the paper states for that case, and the numbers behind
each trend the paper claims.

    python -m benchmarks.paper_study studies/paper-fast.toml [--output outputs]
                                          [--write docs/paper-study/comparison.md]
                                          [--against docs/paper-study/tables]

A partial study is fine: unfinished tasks are listed as such. The paper is F. G. R.
Magalhaes, A. P. F. Atman, J. G. Moreira, H. J. Herrmann, arXiv:1507.06223; what it states is
read from its text (section 3 and the captions of figures 3 and 4), summarised in
``PAPER`` below and in docs/agreement.md.
"""
from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np

from sim.atomic import write_text_atomic
from workflow.analysis.convergence import halves
from workflow.data.cube import merge_tasks
from workflow.study.study import load_study

try:                        # python -m benchmarks.paper_study
    from .fidelity import _fmt, rows_for
except ImportError:         # python benchmarks/paper_study.py, or imported from tests/
    from fidelity import _fmt, rows_for

#: the quantities of the half-window check, with their labels
HALF_QUANTITIES = (("exponent_center", "n_center", "n centre"),
                   ("exponent_wall", "n_wall", "n wall"), ("I_MF", "I_MF", "I_MF"))

#: What the paper states per (D in R, alpha in degrees). Figure 3 is alpha = 60 deg over D,
#: figure 4 is D = 8R over alpha; the other cases appear only in the range of the wall
#: exponents (1.868(3) at D = 12R, alpha = 45 deg to 2.176(5) at D = 24R, alpha = 60 deg).
PAPER = {
    (6, 60): "fig. 3: I_LMF rises from ~0.8 to ~1; I_MF 0.71-0.77 (fig. 3 range)",
    (8, 60): "figs. 3, 4: I_LMF rises from ~0.8 to ~1; I_MF 0.71-0.77 (fig. 3), "
             "0.68-0.84 (fig. 4)",
    (12, 60): "fig. 3: I_LMF rises from ~0.8 to ~1; I_MF 0.71-0.77",
    (16, 60): "fig. 3: a large gap between v_c and v_w all along rho, similar slopes; "
              "I_MF 0.71-0.77",
    (24, 60): "fig. 3: I_LMF about constant near 0.65; n wall 2.176(5) (the largest); "
              "I_MF 0.71-0.77",
    (8, 45): "fig. 4: I_LMF low near the outlet, rising to ~1; I_MF 0.68-0.84",
    (8, 75): "fig. 4: I_LMF low near the outlet, rising to ~1; I_MF 0.68-0.84",
    (12, 45): "n wall 1.868(3) (the smallest); v_c and v_w close and parallel at large rho, "
              "apart near the orifice",
}
#: The same, in the few words a summary table's cell holds.
PAPER_SHORT = {
    (6, 60): "I_LMF ≈ 0.8 → 1; I_MF 0.71–0.77",
    (8, 60): "I_LMF ≈ 0.8 → 1; I_MF 0.71–0.77",
    (12, 60): "I_LMF ≈ 0.8 → 1; I_MF 0.71–0.77",
    (16, 60): "v_c above v_w, same slopes; I_MF 0.71–0.77",
    (24, 60): "I_LMF flat ≈ 0.65; n wall 2.176(5); I_MF 0.71–0.77",
    (8, 45): "I_LMF low → ≈ 1; I_MF 0.68–0.84",
    (8, 75): "I_LMF low → ≈ 1; I_MF 0.68–0.84",
    (12, 45): "n wall 1.868(3)",
}
#: The paper's range of the wall exponents over its 15 cases, and its centre exponent.
PAPER_WALL_EXPONENTS = (1.868, 2.176)


def _case_label(r: dict) -> str:
    if np.isfinite(r.get("flow_stopped_at", np.nan)):
        return f"clogged at {r['flow_stopped_at']:.2f} s"
    return "flowing"


def comparison_rows(study_path: str, output: str) -> tuple[list[dict], list[tuple]]:
    """The grid-profile, mean-velocity rows of the finished tasks (the paper's definitions),
    and the (D, alpha) of the tasks not finished yet."""
    study = load_study(study_path)
    rows = [r for r in rows_for(study_path, output) if r["average"] == "mean velocity"]
    done = {(r["D"], r["alpha"]) for r in rows}
    coords = study.coords
    missing = [(d, a) for d in coords["D"] for a in coords["alpha"] if (d, a) not in done]
    return rows, missing


def half_window(study_path: str, output: str, rows: list[dict]):
    """Would half the flow time have done? The two halves of the window
    (:func:`workflow.analysis.convergence.halves`, grid profiles) and their
    :func:`half_window_lines`; ``(None, None, None), []`` without a finished, flowing case."""
    if not _flowing_grid(rows):
        return (None, None, None), []
    first, second, times = halves(merge_tasks(load_study(study_path), output))
    first, second = first.sel(profile="grid"), second.sel(profile="grid")
    return (first, second, times), half_window_lines(first, second, times, rows)


def _flowing_grid(rows: list[dict]) -> dict:
    """(D, alpha) -> the grid-profile row of each case that did not clog."""
    return {(r["D"], r["alpha"]): r for r in rows if r["profile"] == "grid"
            and not np.isfinite(r.get("flow_stopped_at", np.nan))}


def half_window_lines(first, second, times: tuple[float, float, float],
                      rows: list[dict]) -> list[str]:
    """Per flowing case of ``rows``: each quantity of :data:`HALF_QUANTITIES` over the first
    half of the time blocks against the second half (``first``, ``second``: datasets of the
    quantities on D x alpha, :func:`workflow.analysis.convergence.halves`), and their
    difference in units of twice the row's (whole window's) error: for equal halves, the
    z-score of one half against the other. Markdown table lines."""
    grid = _flowing_grid(rows)
    if not grid:
        return []
    start, split, end = times
    head = ["D (R)", "α (°)"] + [f"{label}: {start:g}–{split:g} s → {split:g}–{end:g} s (z)"
                                 for _, _, label in HALF_QUANTITIES]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (d, a), r in sorted(grid.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        cells = []
        for q, key, _ in HALF_QUANTITIES:
            v1 = float(first[q].sel(D=d, alpha=a))
            v2 = float(second[q].sel(D=d, alpha=a))
            err = r[f"{key}_err"]
            if np.isfinite(err) and err > 0:
                cells.append(f"{v1:.3f} → {v2:.3f} ({(v1 - v2) / (2 * err):+.1f})")
            else:
                cells.append(f"{v1:.3f} → {v2:.3f}")
        out.append("| " + " | ".join([f"{d:g}", f"{a:g}", *cells]) + " |")
    return out


def summary_lines(rows: list[dict], second=None, times=None,
                  missing: list[tuple] = ()) -> list[str]:
    """The README's table: one line per case (grid profiles), n centre, n wall (also over the
    second half of the window when ``second`` is given), I_MF, I_LMF near the orifice and
    at the top of the window, W, and the paper's statement in brief; the (D, alpha) of
    ``missing`` as "not run yet"."""
    grid = sorted([r for r in rows if r["profile"] == "grid"]
                  + [{"D": d, "alpha": a, "profile": "grid", "missing": True}
                     for d, a in missing], key=lambda r: (r["D"], r["alpha"]))
    late = f"n wall, {times[1]:g}–{times[2]:g} s" if second is not None else None
    head = ["D, α", "flow", "n centre", "n wall", *([late] if late else []), "I_MF",
            "I_LMF near the orifice → top", "W (kg/s)", "the paper"]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    blank = ["–"] * (4 + bool(late))          # n centre ... I_LMF of a case without a flow
    for r in grid:
        stopped = r.get("flow_stopped_at", np.nan)
        if r.get("missing"):
            cells = ["not run yet", *blank, "–"]
        elif np.isfinite(stopped):
            cells = [f"clogged {stopped:.2f} s after the opening", *blank,
                     _fmt(r["W"], r["W_err"])]
        else:
            cells = ["flowing", _fmt(r["n_center"], r["n_center_err"]),
                     _fmt(r["n_wall"], r["n_wall_err"])]
            if late:
                n_late = second["exponent_wall"].sel(D=r["D"], alpha=r["alpha"])
                cells.append(f"{float(n_late):.2f}")
            cells += [_fmt(r["I_MF"], r["I_MF_err"]),
                      f"{r['I_LMF_low']:.2f} → {r['I_LMF_top']:.2f}", _fmt(r["W"], r["W_err"])]
        paper = PAPER_SHORT.get((int(r["D"]), int(r["alpha"])), "")
        out.append("| " + " | ".join([f"{r['D']:g}R, {r['alpha']:g}°", *cells, paper]) + " |")
    return out


def trends(rows: list[dict]) -> list[str]:
    """The numbers behind each trend the paper claims, from the grid-profile rows (no
    verdict: the reader, or the README, gives it)."""
    grid = _flowing_grid(rows)
    out = []
    a60 = sorted((d, r) for (d, a), r in grid.items() if a == 60)
    if a60:
        out.append("- I_LMF low → top at α = 60° (the paper: rising for D ≤ 12R, flat near "
                   "0.65 at D = 24R): " + "; ".join(
                       f"D = {d:g}R: {_fmt(r['I_LMF_low'])} → {_fmt(r['I_LMF_top'])}"
                       for d, r in a60))
        out.append("- I_MF against D at α = 60° (the paper: 0.71-0.77, the gap v_c - v_w "
                   "growing with D): " + "; ".join(
                       f"D = {d:g}R: {_fmt(r['I_MF'], r['I_MF_err'])}" for d, r in a60))
    large = [(d, r) for d, r in a60 if d >= 16]
    if large:
        out.append("- n centre against n wall at α = 60°, D ≥ 16R (the paper: v_c shifted up "
                   "from v_w, the slopes roughly the same): " + "; ".join(
                       f"D = {d:g}R: {_fmt(r['n_center'], r['n_center_err'])} against "
                       f"{_fmt(r['n_wall'], r['n_wall_err'])}" for d, r in large))
    d8 = sorted((a, r) for (d, a), r in grid.items() if d == 8)
    if d8:
        out.append("- I_MF against α at D = 8R (the paper: 0.68-0.84): " + "; ".join(
            f"α = {a:g}°: {_fmt(r['I_MF'], r['I_MF_err'])}" for a, r in d8))
        out.append("- I_LMF low → top against α at D = 8R (the paper: the three curves the "
                   "same within their fluctuations, low near the outlet, rising to ~1): "
                   + "; ".join(f"α = {a:g}°: {_fmt(r['I_LMF_low'])} → {_fmt(r['I_LMF_top'])}"
                               for a, r in d8))
    walls = [r["n_wall"] for r in grid.values() if np.isfinite(r["n_wall"])]
    if walls:
        inside = sum(PAPER_WALL_EXPONENTS[0] - 0.05 <= n <= PAPER_WALL_EXPONENTS[1] + 0.05
                     for n in walls)
        spread = (f"{walls[0]:.2f} (1 flowing case)" if len(walls) == 1 else
                  f"{min(walls):.2f}-{max(walls):.2f} over {len(walls)} flowing cases")
        out.append(f"- Wall exponents {spread} (the paper: {PAPER_WALL_EXPONENTS[0]}-"
                   f"{PAPER_WALL_EXPONENTS[1]}); {inside} within 0.05 of that range")
    return out


#: the quantities of a law-against-law comparison: (label, this study's row key, the other
#: study's table file and column)
AGAINST = (("n centre", "n_center", "exponents.csv", "exponent_center"),
           ("n wall", "n_wall", "exponents.csv", "exponent_wall"),
           ("I_MF", "I_MF", "imf.csv", "I_MF"),
           ("W (kg/s)", "W", "flow_rate.csv", "flow_rate"))


def read_tables(tables: Path) -> dict:
    """Another study's committed tables (``hopper analyze``'s exponents.csv, imf.csv and
    flow_rate.csv in ``tables``), as {(D, alpha): {column: float}} of the grid profile."""
    out: dict = {}
    for name in sorted({t for _, _, t, _ in AGAINST}):
        with open(tables / name, newline="") as fh:
            for rec in csv.DictReader(fh):
                if rec.get("profile", "grid") != "grid":
                    continue
                key = (float(rec["D"]), float(rec["alpha"]))
                vals = out.setdefault(key, {})
                for col, text in rec.items():
                    if col not in ("profile", "D", "alpha", "regime", "ilmf_regime"):
                        vals[col] = float(text) if text not in ("", "nan") else np.nan
    return out


def against_lines(rows: list[dict], other: dict) -> list[str]:
    """Per case: each quantity of :data:`AGAINST` in this study → in the other (``other``
    from :func:`read_tables`), with their difference in units of the combined error
    (z). Markdown table lines; a clogged case in either study shows only W."""
    grid = sorted((r for r in rows if r["profile"] == "grid"),
                  key=lambda r: (r["alpha"], r["D"]))
    head = ["D (R)", "α (°)"] + [f"{label}: other → this (z)" for label, *_ in AGAINST]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in grid:
        o = other.get((r["D"], r["alpha"]))
        if o is None:
            continue
        clogged = (np.isfinite(r.get("flow_stopped_at", np.nan))
                   or np.isfinite(o.get("flow_stopped_at", np.nan)))
        cells = []
        for _, key, _, col in AGAINST:
            v, e = r[key], r[f"{key}_err"]
            ov, oe = o.get(col, np.nan), o.get(f"{col}_err", np.nan)
            if clogged and key != "W" or not (np.isfinite(v) and np.isfinite(ov)):
                cells.append("–")
                continue
            z = (v - ov) / np.hypot(e, oe) if np.isfinite(e) and np.isfinite(oe) else np.nan
            cells.append(f"{_fmt(ov, oe)} → {_fmt(v, e)}"
                         + (f" ({z:+.1f})" if np.isfinite(z) else ""))
        out.append("| " + " | ".join([f"{r['D']:g}", f"{r['alpha']:g}", *cells]) + " |")
    return out


def markdown(name: str, rows: list[dict], missing: list[tuple],
             half: list[str] = (), summary: list[str] = (), against: list[str] = (),
             against_name: str = "") -> str:
    head = ["D (R)", "α (°)", "profile", "flow", "n centre", "n wall", "I_MF", "I_LMF low",
            "I_LMF top", "W (kg/s)", "the paper"]
    out = [f"### {name} beside the paper", "",
           "Mean velocity (the paper's |<v>|), the default window; I_LMF low / top: the mean "
           "of the first / last three bins of the window. Errors: batch means over the time "
           "blocks. A clogged case has no profile numbers: its averages describe a bed at rest "
           "above an arch (docs/analysis.md, \"Clogged tasks\"); W is its mean over the whole "
           "averaging window.", ""]
    if summary:
        out += ["In brief (grid profiles; the README's table):", "", *summary, "",
                "Both profile definitions:", ""]
    out += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in sorted(rows, key=lambda r: (r["alpha"], r["D"], r["profile"] != "grid")):
        paper = PAPER.get((int(r["D"]), int(r["alpha"])), "") if r["profile"] == "grid" else ""
        flow = ([_fmt(r["n_center"], r["n_center_err"]), _fmt(r["n_wall"], r["n_wall_err"]),
                 _fmt(r["I_MF"], r["I_MF_err"]), _fmt(r["I_LMF_low"]), _fmt(r["I_LMF_top"])]
                if not np.isfinite(r.get("flow_stopped_at", np.nan)) else ["–"] * 5)
        out.append("| " + " | ".join([
            f"{r['D']:g}", f"{r['alpha']:g}", r["profile"], _case_label(r), *flow,
            _fmt(r["W"], r["W_err"]), paper]) + " |")
    if missing:
        out += ["", "Not finished yet: " + ", ".join(f"D = {d:g}R α = {a:g}°"
                                                      for d, a in missing) + "."]
    t = trends(rows)
    if t:
        out += ["", "The paper's trends, in hopperflow's numbers (grid profiles, flowing "
                "cases):", "", *t]
    if half:
        out += ["", "Would half the flow time do? Each quantity over the first half of the "
                "time blocks against the second half, each half pooled, over the whole run's "
                "window; in brackets their difference in units of twice the whole window's "
                "batch-means error, which for equal halves is the z-score of one half against "
                "the other:", "", *half]
    if against:
        out += ["", f"Against {against_name} (the same cases, grid profiles, the default "
                "window): each quantity there → here, in brackets the difference in units "
                "of the two errors combined:", "", *against]
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("study")
    ap.add_argument("--output", default="outputs", help="the studies' output folder")
    ap.add_argument("--write", type=Path, default=None, help="also write the Markdown here")
    ap.add_argument("--against", type=Path, default=None, metavar="TABLES",
                    help="another study's tables folder (exponents.csv, imf.csv, "
                         "flow_rate.csv), e.g. docs/paper-study/tables: a law against a law")
    ap.add_argument("--against-name", default="the other study",
                    help="how the comparison names that study")
    args = ap.parse_args(argv)
    study = load_study(args.study)
    rows, missing = comparison_rows(args.study, args.output)
    (_, second, times), half = half_window(args.study, args.output, rows)
    against = against_lines(rows, read_tables(args.against)) if args.against else []
    md = markdown(study.name, rows, missing, half, summary_lines(rows, second, times, missing),
                  against, args.against_name)
    print(md)
    if args.write is not None:
        args.write.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(args.write, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
