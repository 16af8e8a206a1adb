"""Velocity profiles of the peer engines, binned and analysed by hopperflow's own code (issue 9).

Every engine's velocities are binned during the discharge with
:func:`sim.kernels.binning.accumulate_sample` (the kernel of :class:`sim.hopper.HopperRun`:
the same bins, bands, (rho, phi) grid and time blocks), the sums become a dataset shaped like a
task file (:func:`workflow.run.task.result_to_dataset`) and :func:`workflow.analysis.derive` turns
it into v_c(rho), v_w(rho), I_LMF(rho), I_MF, the exponents and the discharge rate W, under
both profile definitions (``profile`` = "grid", the paper's, and "band"). Nothing here bins or
fits on its own: this module only feeds the engines' snapshots to that code, compares the
results and draws them.
"""
from __future__ import annotations

import math

import numpy as np
import xarray as xr

from sim.hopper import HopperResult, bin_edges
from sim.kernels.binning import VelocityAccumulators, accumulate_sample
from workflow import analysis
from workflow.analysis.compare import compare_bins
from workflow.run.task import result_to_dataset

SAMPLE_INTERVAL = 0.005        #: s between velocity snapshots (the paper's, HopperConfig's)
QUANTITIES = ("v_center", "v_wall", "I_LMF")
SUMMARY = ("exponent_center", "exponent_wall", "I_MF", "I_LMF_low", "I_LMF_top", "flow_rate")


class ProfileSampler:
    """The binned velocities of one engine over the window ``[t_start, t_end]`` s after the
    opening, in ``cfg.n_blocks`` time blocks, as :meth:`sim.hopper.HopperRun._sample` does.

    ``cfg`` is the case's :class:`sim.hopper.HopperConfig` (its bins: ``radial_bin``,
    ``band_width``, ``cell_size``, ``phi_cells``); ``height`` the cone height, m.
    """

    def __init__(self, cfg, height, t_start, t_end, dt, interval=SAMPLE_INTERVAL):
        self.cfg, self.height, self.dt = cfg, float(height), float(dt)
        self.t_start, self.t_end = float(t_start), float(t_end)
        self.rho_edges, self.r_edges, self.z_edges = bin_edges(cfg, height)
        self.phi_edges = np.linspace(0.0, cfg.phi_wall, cfg.phi_cells + 1)
        self.n_blocks = cfg.n_blocks
        self.acc = VelocityAccumulators.zeros(cfg.n_blocks, len(self.rho_edges) - 1,
                                              len(self.r_edges) - 1, len(self.z_edges) - 1,
                                              cfg.phi_cells)
        self.every = max(1, int(round(interval / dt)))
        self.start_step = int(round(t_start / dt))
        self.end_step = int(round(t_end / dt))
        if self.start_step % self.every:
            raise ValueError(f"profile window start {t_start} s is not a multiple of the "
                             f"sample interval {interval} s")
        if self.end_step <= self.start_step:
            raise ValueError(f"empty profile window [{t_start}, {t_end}] s")
        self.snapshots = 0

    def next_sample(self, step):
        """The first sampling step >= ``step`` (None past the window)."""
        k = max(step, self.start_step)
        k = -(-k // self.every) * self.every
        return k if k <= self.end_step else None

    def block(self, step):
        window = max(1, self.end_step - self.start_step)
        return min(self.n_blocks - 1, (step - self.start_step) * self.n_blocks // window)

    def add(self, step, pos, vel):
        """Bin one snapshot taken ``step`` steps after the opening (positions with the cone
        vertex at the origin, m; velocities, m/s)."""
        cfg = self.cfg
        accumulate_sample(np.ascontiguousarray(pos, dtype=np.float64),
                          np.ascontiguousarray(vel, dtype=np.float64), int(self.block(step)),
                          cfg.z_orifice, cfg.tan_alpha, cfg.band_width, cfg.radial_bin,
                          cfg.cell_size, cfg.phi_wall / cfg.phi_cells, *self.acc)
        self.snapshots += 1


def task_parameters(sampler) -> dict:
    """The task parameters (docs/dataset.md keys, lengths in R) the analysis reads."""
    cfg = sampler.cfg
    R = cfg.radius
    return {"grains.count": cfg.n_grains, "grains.radius": R,
            "grains.polydispersity": cfg.polydispersity, "grains.density": cfg.density,
            "hopper.D": cfg.orifice_diameter / R, "hopper.alpha": cfg.alpha_deg,
            "protocol.dt": sampler.dt, "protocol.sample_interval": sampler.every * sampler.dt,
            "protocol.average_start": sampler.t_start, "protocol.duration": sampler.t_end,
            "bins.cell_size": cfg.cell_size / R, "bins.radial_bin": cfg.radial_bin / R,
            "bins.band_width": cfg.band_width / R, "bins.phi_cells": cfg.phi_cells,
            "bins.blocks": cfg.n_blocks}


def profile_dataset(sampler, time, mass, n_inside, radius, position, velocity, engine="",
                    source="") -> xr.Dataset:
    """The engine's sums as a task-file dataset (:func:`workflow.run.task.result_to_dataset`).

    ``time``, ``mass``, ``n_inside``: the discharge clock (s after the opening, kg through
    z_o, grains above z_o); ``radius``, ``position``, ``velocity``: the grains at the end.
    The wall-contact sums (hopperflow only) are left out, so both engines give the same
    variables.
    """
    cfg = sampler.cfg
    nrho = len(sampler.rho_edges) - 1
    zeros = np.zeros((cfg.n_blocks, nrho))
    n_inside = np.asarray(n_inside, dtype=np.int64)
    res = HopperResult(
        config=cfg, rho_edges=sampler.rho_edges, r_edges=sampler.r_edges,
        z_edges=sampler.z_edges, phi_edges=sampler.phi_edges, **sampler.acc._asdict(),
        wallc_n=zeros, wallc_sum_ratio=zeros, wallc_sliding=zeros, wallc_sum_fn=zeros,
        final_position=np.asarray(position), final_velocity=np.asarray(velocity),
        grain_radius=np.asarray(radius), time=np.asarray(time, dtype=float),
        discharged_mass=np.asarray(mass, dtype=float), n_inside=n_inside,
        discharged_count=len(radius) - n_inside, reinserted_count=np.zeros_like(n_inside),
        cone_height=sampler.height)
    ds = result_to_dataset(res, task_parameters(sampler), name=engine)
    ds = ds.drop_vars([v for v in ds.data_vars if v.startswith("wallc_")])
    ds.attrs.update(title=f"compare_lammps: {engine} discharge, binned velocities",
                    source=source or engine, snapshots=sampler.snapshots)
    return ds


def common_window(raws: dict) -> tuple[xr.DataArray, xr.DataArray]:
    """One rho window for every engine: the analysis's default window of each
    (:func:`workflow.analysis.default_window`, per profile definition), intersected."""
    lo, hi = zip(*(analysis.default_window(ds) for ds in raws.values()))
    engine = "_engine"
    return (xr.concat(lo, engine, coords="minimal").max(engine),
            xr.concat(hi, engine, coords="minimal").min(engine))


def window_of(window, prof) -> tuple[float, float]:
    """The (rho_min, rho_max) of one profile definition, m."""
    return tuple(float(w.sel({analysis.PROFILE: prof}) if analysis.PROFILE in w.dims else w)
                 for w in window)


def derive_all(raws: dict, rho_min=None, rho_max=None) -> tuple[dict, tuple]:
    """:func:`workflow.analysis.derive` of every engine's dataset over one common window;
    returns (engine -> derived dataset, (rho_min, rho_max) as DataArrays)."""
    if rho_min is None or rho_max is None:
        lo, hi = common_window(raws)
        rho_min = lo if rho_min is None else rho_min
        rho_max = hi if rho_max is None else rho_max
    window = (xr.DataArray(rho_min).astype(float), xr.DataArray(rho_max).astype(float))
    return {k: analysis.derive(ds, *window) for k, ds in raws.items()}, window


def _f(x):
    x = float(x)
    return x if math.isfinite(x) else None


def summary_rows(derived: dict) -> list[dict]:
    """One row per engine and profile definition: exponents, I_MF, I_LMF at the window ends
    (:func:`workflow.analysis.ilmf_window_ends`, inside derive) and W, with errors."""
    rows = []
    for engine, d in derived.items():
        for prof in d[analysis.PROFILE].values:
            x = d.sel({analysis.PROFILE: prof})
            row = {"engine": engine, "profile": str(prof)}
            for k in SUMMARY:
                row[k] = _f(x[k])
                if f"{k}_err" in x:
                    row[f"{k}_err"] = _f(x[f"{k}_err"])
            rows.append(row)
    return rows


def bin_comparison(derived: dict, a: str, b: str, window) -> dict:
    """Bin by bin, engine ``b`` against engine ``a`` inside the rho window, per definition and
    quantity (:func:`workflow.analysis.compare.compare_bins`: z = (b - a) / sqrt(err_a^2 +
    err_b^2) over the bins where both have a value and an error; within k sigma: |z| <= k),
    with the per-bin rows."""
    da, db = derived[a], derived[b]
    out = {}
    for prof in da[analysis.PROFILE].values:
        lo, hi = window_of(window, prof)
        xa, xb = (d.sel({analysis.PROFILE: prof}) for d in (da, db))
        rho = xa["rho"].values
        inside = (rho >= lo) & (rho <= hi)
        per = {}
        rows = [{"rho": float(r)} for r in rho[inside]]
        for q in QUANTITIES:
            va, ea = xa[q].values[inside], xa[f"{q}_err"].values[inside]
            vb, eb = xb[q].values[inside], xb[f"{q}_err"].values[inside]
            c = compare_bins(vb, eb, va, ea)
            z = c["z"]
            ok = np.isfinite(z)
            per[q] = {"bins": c["bins"], "within_1sigma": c["within_1sigma"],
                      "within_2sigma": c["within_2sigma"], "chi2_per_bin": _f(c["chi2_per_bin"]),
                      "max_abs_z": _f(c["max_abs_z"]),
                      "mean_ratio": _f(np.mean(vb[ok] / va[ok])) if ok.any() else None}
            for k, row in enumerate(rows):
                row.update({f"{q}_{a}": _f(va[k]), f"{q}_{a}_err": _f(ea[k]),
                            f"{q}_{b}": _f(vb[k]), f"{q}_{b}_err": _f(eb[k]), f"{q}_z": _f(z[k])})
        out[str(prof)] = {"rho_window_m": [lo, hi], "quantities": per, "bins": rows}
    return out


def _ve(v, e):
    if v is None:
        return "–"
    return analysis.format_value_err(v, e if e is not None else float("nan"))


def report(derived: dict, labels: dict, window, comparison=None) -> str:
    """Markdown: the summary table, and per definition the bin-by-bin agreement."""
    profs = [str(p) for p in next(iter(derived.values()))[analysis.PROFILE].values]
    spans = ", ".join("{}: {:.4f}–{:.4f} m".format(p, *window_of(window, p)) for p in profs)
    lines = [f"Velocity profiles (both definitions), rho window {spans} (the same for every "
             "engine), W from the discharge clock over the averaging window; errors: batch "
             "means over the time blocks", "",
             "| engine | profile | n_c | n_w | I_MF | I_LMF near orifice | I_LMF top | "
             "W kg/s |", "|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in summary_rows(derived):
        lines.append(
            f"| {labels.get(r['engine'], r['engine'])} | {r['profile']} | "
            f"{_ve(r['exponent_center'], r.get('exponent_center_err'))} | "
            f"{_ve(r['exponent_wall'], r.get('exponent_wall_err'))} | "
            f"{_ve(r['I_MF'], r.get('I_MF_err'))} | {_ve(r['I_LMF_low'], None)} | "
            f"{_ve(r['I_LMF_top'], None)} | {_ve(r['flow_rate'], r.get('flow_rate_err'))} |")
    for pair, comp in (comparison or {}).items():
        lines += ["", f"Bin by bin, {pair} (z = difference / combined error, bins of the "
                  "window):", "", "| profile | quantity | bins | abs z <= 1 | abs z <= 2 | "
                  "mean z^2 | max abs z | mean ratio |", "|---|---|---:|---:|---:|---:|---:|---:|"]
        for prof, c in comp.items():
            for q, s in c["quantities"].items():
                def g(x, f="{:.2f}"):
                    return "–" if x is None else f.format(x)
                lines.append(f"| {prof} | {q} | {s['bins']} | {s['within_1sigma']} | "
                             f"{s['within_2sigma']} | {g(s['chi2_per_bin'])} | "
                             f"{g(s['max_abs_z'])} | {g(s['mean_ratio'], '{:.3f}')} |")
    return "\n".join(lines)


def profile_arrays(derived: dict) -> dict:
    """The profiles as lists for the JSON: engine -> profile -> quantity -> values."""
    out = {}
    for engine, d in derived.items():
        out[engine] = {}
        for prof in d[analysis.PROFILE].values:
            x = d.sel({analysis.PROFILE: prof})
            out[engine][str(prof)] = {"rho": [float(r) for r in x["rho"].values]}
            for q in QUANTITIES:
                for k in (q, f"{q}_err"):
                    out[engine][str(prof)][k] = [_f(v) for v in x[k].values]
    return out


def figure(derived: dict, labels: dict, window, path, title=""):
    """2 x 2 panels, one row per definition (grid, band): v_c (solid) and v_w (dashed) on
    log-log axes per engine, and I_LMF per engine; the rho window dotted. Written atomically
    in the house style (workflow.figures.style)."""
    from matplotlib.ticker import FormatStrFormatter, NullFormatter

    from workflow.figures import style as ps
    engines = list(derived)
    colors = dict(zip(engines, ps.case_colors(len(engines))))
    profs = [str(p) for p in next(iter(derived.values()))[analysis.PROFILE].values]
    with ps.paper_style():
        fig = ps.new_figure(2 * ps.COLUMN_WIDTH, 2.3 * len(profs) + 0.4)
        axes = fig.subplots(len(profs), 2, squeeze=False)
        for row, prof in enumerate(profs):
            ax_v, ax_i = axes[row]
            for k, (engine, d) in enumerate(derived.items()):
                x = d.sel({analysis.PROFILE: prof})
                rho = x["rho"].values
                c, lab = colors[engine], labels.get(engine, engine)
                shift = 1.0 + 0.01 * (k - 0.5 * (len(engines) - 1))   # keep the bars apart
                for q, ls, name in (("v_center", "-", "v_c"), ("v_wall", "--", "v_w")):
                    ax_v.errorbar(rho * shift, x[q].values, yerr=x[f"{q}_err"].values,
                                  color=c, ls=ls, marker="o" if q == "v_center" else "s",
                                  ms=2.5, capsize=1.5, label=f"{name}, {lab}")
                ax_i.errorbar(rho * shift, x["I_LMF"].values, yerr=x["I_LMF_err"].values,
                              color=c, marker="o", ms=2.5, capsize=1.5, label=lab)
            for ax in (ax_v, ax_i):
                for edge in window_of(window, prof):
                    ax.axvline(edge, color="0.6", ls=":", lw=0.8)
                ax.set_xlabel(r"$\rho$ (m)")
            ax_v.set_xscale("log")
            ax_v.set_yscale("log")
            lo, hi = ax_v.get_xlim()                # plain tick labels, no crowded minor ones
            ax_v.set_xticks([t for t in (0.02, 0.03, 0.05, 0.1, 0.2, 0.3, 0.5, 1.0)
                             if lo <= t <= hi])
            ax_v.xaxis.set_major_formatter(FormatStrFormatter("%g"))
            ax_v.xaxis.set_minor_formatter(NullFormatter())
            ax_v.set_xlim(lo, hi)
            ax_v.set_ylabel("v (m/s)")
            ax_i.set_ylabel(r"$I_{LMF} = v_w / v_c$")
            ax_i.set_ylim(bottom=0)
            ax_v.legend(frameon=False, fontsize=6)
            ax_i.legend(frameon=False, fontsize=6)
            what = ("grid: (rho, phi) axis / wall columns" if prof == "grid"
                    else "band: fixed-width centre / wall bands")
            ps.panel_label(ax_v, f"{'abcdefgh'[2 * row]}  {what}")
            ps.panel_label(ax_i, f"{'abcdefgh'[2 * row + 1]}  {prof}")
        if title:
            ps.figure_title(fig, title, [])
        return ps.save_figure(fig, path)
