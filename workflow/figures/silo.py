"""A silo's own figures (docs/silos.md): ``ilmf_height.png`` (I_LMF against the height above the
orifice, one line per case, with the transition height) and ``janssen.png`` (the settled bed's
wall stress against depth with Janssen's fit); and the silo's outline and stagnant zone that
figures 1 and 2 draw.

The datasets are those of :func:`workflow.figures.data.figure_data`: along the silo's profile
coordinate ``height`` (m above the orifice plane) on (D, alpha, ...).
"""
from __future__ import annotations

import numpy as np
import xarray as xr
from matplotlib.figure import Figure
from matplotlib import patheffects
from matplotlib.lines import Line2D

from .. import analysis
from ..analysis.funnel import (DEFAULT_STAGNANT_FRACTION, DEFAULT_TRANSITION_LEVEL,
                               stagnant_fraction)
from ..analysis.janssen import janssen_stress
from ..analysis.window import window_names
from ..analysis.coordinate import profile_dim
from ..analysis.params import silo_geometry
from ..analysis.silo import (EDGE_CLEARANCE, GRAVITY_DEFAULT, MIN_JANSSEN_CONTACTS, janssen_bins,
                             stagnant_zone)
from .style import COLUMN_WIDTH, NotDrawn, case_colors, new_figure, figure_title, profile_label


#: the stagnant zone's edge: white, outlined in black (seen on the map and on white)
EDGE = {"color": "w", "lw": 1.0, "path_effects": [patheffects.withStroke(linewidth=2.0,
                                                                        foreground="k")]}


def _at(da: xr.DataArray, sel: dict) -> float:
    """``da`` (maybe 0-d, maybe without some of the dims of ``sel``) at ``sel``, as a float."""
    sub = {k: v for k, v in sel.items() if k in da.dims}
    return float(da.sel(sub)) if sub else float(da)


def silo_sizes(ds: xr.Dataset, sel: dict) -> dict[str, float]:
    """The silo's sizes (m) at one case ``sel`` (e.g. ``{"D": 8.0, "alpha": 0.0}``): ``D``
    (the orifice), ``Rs``, ``z_o`` (the orifice plane above the bottom cone's vertex), ``z_c``
    (the bottom's edge, where the cylinder starts) and ``tan_alpha``."""
    geo = silo_geometry(ds)
    return {k: _at(geo[k], sel) for k in ("D", "Rs", "z_o", "z_c", "tan_alpha")}


def silo_wall(sizes: dict, top: float) -> tuple[np.ndarray, np.ndarray]:
    """The right-hand wall of the silo in the (r, z) plane up to ``top`` (m): the bottom from
    the orifice's rim (D/2, z_o) to the cylinder (R_s, z_c), then the cylinder; mirror r for
    the left-hand wall."""
    r = np.array([0.5 * sizes["D"], sizes["Rs"], sizes["Rs"]])
    z = np.array([sizes["z_o"], sizes["z_c"], max(top, sizes["z_c"])])
    return r, z


def draw_stagnant_zone(ax, ds: xr.Dataset, edges: dict, sel: dict, sizes: dict,
                       fraction: float = DEFAULT_STAGNANT_FRACTION) -> str:
    """Draw the stagnant zone's boundary of one case on both sides of the axis: per z row the
    inner edge r_b of the stagnant run at the wall (:func:`analysis.silo.stagnant_zone`, white
    steps) and the fitted boundary line (red, dashed) where its angle is known. Returns the
    panel's caption: the angle and the stagnant volume fraction, one per line (``""``
    without a zone)."""
    if "n_field" not in ds:
        return ""
    speed = ds["speed_field"].sel(sel).transpose("r", "z").values
    count = ds["n_field"].sel(sel).transpose("r", "z").values
    zone = stagnant_zone(speed, count, edges["r"], edges["z"], sizes["z_o"], sizes["Rs"],
                         fraction)
    if zone is None:
        return ""
    mask, filled, b = zone
    z = edges["z"]
    rows = np.nonzero(np.isfinite(b.r_b))[0]
    for sign in (1, -1):
        # the run's inner edge in each row: a vertical step per row, joined where rows touch
        for j in rows:
            ax.plot([sign * b.r_b[j]] * 2, [z[j], z[j + 1]], gid="stagnant_edge", **EDGE)
        for j0, j1 in zip(rows[:-1], rows[1:]):
            if j1 == j0 + 1:
                ax.plot(sign * np.array([b.r_b[j0], b.r_b[j1]]), [z[j1], z[j1]],
                        gid="stagnant_edge", **EDGE)
        if np.isfinite(b.angle) and b.fitted.any():
            zz = np.array([z[np.nonzero(b.fitted)[0][0]], z[np.nonzero(b.fitted)[0][-1] + 1]])
            rr = b.r_orifice + (zz - sizes["z_o"]) / np.tan(np.deg2rad(b.angle))
            ax.plot(sign * rr, zz, color="tab:red", ls="--", lw=1.2, gid="stagnant_fit")
    frac = stagnant_fraction(mask, filled, edges["r"], edges["z"])
    parts = []
    if np.isfinite(b.angle):
        parts.append("θ = " + analysis.format_value_err(b.angle, b.angle_err) + "°")
    if np.isfinite(frac):
        parts.append(f"φ$_s$ = {frac:.2f}")
    return "\n".join(parts)          # one per line: the panels of figure 2 are narrow


def _cases(ds: xr.Dataset, var: str) -> list[tuple[str, dict]]:
    """(legend label, selection) of every (D, alpha) case where ``var`` has data; the label
    names the swept values (both when both are swept)."""
    swept = [d for d in ("D", "alpha") if ds.sizes[d] > 1]
    out = []
    for d in ds["D"].values:
        for a in ds["alpha"].values:
            sel = {"D": float(d), "alpha": float(a)}
            if not bool(ds[var].sel(sel).notnull().any()):
                continue
            if var == "I_LMF" and "flow_stopped_at" in ds and np.isfinite(
                    float(ds["flow_stopped_at"].sel(sel))):
                continue                  # a clogged bed at rest: its I_LMF is noise
            names = {"D": f"D = {d:g}R", "alpha": f"α = {a:g}°"}
            out.append((", ".join(names[k] for k in (swept or ["D", "alpha"])), sel))
    return out


def _ilmf_series(ds: xr.Dataset, sel: dict) -> tuple[np.ndarray, np.ndarray]:
    """(height, I_LMF) of one case: the finite bins up to the top of the dense bed
    (``dense_height_max``, where known; the free surface above it shoots I_LMF up)."""
    p = ds.sel(sel)
    dim = profile_dim(ds)
    dense = window_names(dim).dense
    h, ilmf = p[dim].values.astype(float), p["I_LMF"].values.astype(float)
    ok = np.isfinite(ilmf)
    if dense in p:                                # (a NaN top cuts nothing)
        ok &= ~(h > float(p[dense]))
    return h[ok], ilmf[ok]


def figure_ilmf_height(ds: xr.Dataset, notes: list[str] = (),
                       level: float = DEFAULT_TRANSITION_LEVEL) -> Figure:
    """``ilmf_height.png``: I_LMF = v_w / v_c against the height above the orifice, one line
    per case, the transition level dashed and each case's transition height (``transition_height``)
    marked on it. Raises :class:`NotDrawn` without a local mass flow index."""
    if "I_LMF" not in ds:
        raise NotDrawn("the cube has no centre and wall profiles (I_LMF)")
    cases = [(label, sel) for label, sel in _cases(ds, "I_LMF")
             if _ilmf_series(ds, sel)[0].size]
    if not cases:
        raise NotDrawn("no case has a finite I_LMF in its dense bed")
    fig = new_figure(COLUMN_WIDTH, 3.0)
    ax = fig.subplots()
    peak = 1.0
    for color, (label, sel) in zip(case_colors(len(cases)), cases):
        h, ilmf = _ilmf_series(ds, sel)
        h_t = _at(ds["transition_height"], sel) if "transition_height" in ds else np.nan
        label += f", $h_t$ = {h_t * 100:.1f} cm" if np.isfinite(h_t) else ", $h_t$: none"
        ax.plot(h, ilmf, "-", color=color, label=label)
        if np.isfinite(h_t):
            ax.plot([h_t], [level], "o", ms=4, mfc="none", mec=color, mew=1.0)
        peak = max(peak, float(np.nanmax(ilmf)))
    ax.axhline(level, color="0.4", lw=0.8, ls="--")
    ax.set_ylim(0.0, min(1.1 * peak, 2.0) if peak > 1.0 else 1.1)
    ax.set_xlim(left=0.0)
    ax.set_xlabel(profile_label(True))
    ax.set_ylabel(r"$I_{LMF} = v_w / v_c$")
    keys = [Line2D([], [], color="0.4", lw=0.8, ls="--",
                   label=f"transition level {level:g}"),
            Line2D([], [], ls="", marker="o", ms=4, mfc="none", mec="k",
                   label="transition height $h_t$")]
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(handles + keys, labels + [k.get_label() for k in keys],
               loc="outside lower center", ncol=2, frameon=False)
    figure_title(fig, "Local mass flow index along the silo", list(notes))
    return fig


def _janssen_points(ds: xr.Dataset, sel: dict):
    """(depth (m), wall stress (Pa), in the fit (bool)) of one case's settled bed: the bins
    below the settled surface with grain–wall contacts; ``in the fit``: those with at least
    :data:`analysis.silo.MIN_JANSSEN_CONTACTS` contacts and above the cylinder's lower edge
    by :data:`analysis.silo.EDGE_CLEARANCE` radii (as Janssen's fit takes them)."""
    p = ds.sel(sel)
    sizes = silo_sizes(ds, sel)
    z = sizes["z_o"] + p[profile_dim(ds)].values.astype(float)
    depth = float(p["settled_top"]) - z
    radius = _at(silo_geometry(ds)["R"], sel)
    stress = p["wall_stress_settled"].values.astype(float)
    contacts = (p["settled_wall_contacts"].values.astype(float)
                if "settled_wall_contacts" in p else np.full(stress.shape, np.inf))
    ok = (depth > 0) & np.isfinite(stress) & (contacts > 0)
    fitted = janssen_bins(z, contacts, sizes["z_c"], radius)
    return depth[ok], stress[ok], fitted[ok]


def figure_janssen(ds: xr.Dataset, notes: list[str] = ()) -> Figure:
    """``janssen.png``: the settled bed's wall normal stress against the depth below its
    surface, points per case (hollow: too few contacts for the fit), the fitted Janssen curve
    sigma_inf (1 - exp(-d / lambda)) where the fit exists and the hydrostatic line rho_b g d.
    Raises :class:`NotDrawn` when no case has a wall stress below the settled surface."""
    if "wall_stress_settled" not in ds or "settled_top" not in ds:
        raise NotDrawn("the cube has no settled wall stress (settled_wall_fn, settled_top)")
    cases = [(label, sel) for label, sel in _cases(ds, "wall_stress_settled")
             if _janssen_points(ds, sel)[0].size]
    if not cases:
        raise NotDrawn("no case has grain–wall contacts below the settled surface "
                       "(settled_wall_contacts)")
    fig = new_figure(COLUMN_WIDTH, 3.2)
    ax = fig.subplots()
    deepest, densities, top, handles = 0.0, [], 0.0, []
    for color, (label, sel) in zip(case_colors(len(cases)), cases):
        depth, stress, fitted = _janssen_points(ds, sel)
        deepest = max(deepest, float(depth.max()))
        top = max(top, float(stress.max()))
        ax.plot(depth[fitted], stress[fitted], "o", ms=3, color=color)
        ax.plot(depth[~fitted], stress[~fitted], "o", ms=3, mfc="none", mec=color, mew=0.8)
        s_inf = _at(ds["janssen_sigma_inf"], sel) if "janssen_sigma_inf" in ds else np.nan
        lam = _at(ds["janssen_length"], sel) if "janssen_length" in ds else np.nan
        if np.isfinite(s_inf) and np.isfinite(lam):
            dd = np.linspace(0.0, float(depth.max()), 200)
            s_err = _at(ds["janssen_sigma_inf_err"], sel) if "janssen_sigma_inf_err" in ds \
                else np.nan
            l_err = _at(ds["janssen_length_err"], sel) if "janssen_length_err" in ds else np.nan
            label += (": σ$_∞$ = " + analysis.format_value_err(s_inf, s_err) + " Pa, λ = "
                      + analysis.format_value_err(lam * 100, l_err * 100) + " cm")
            ax.plot(dd, janssen_stress(dd, s_inf, lam), "-", color=color, gid="janssen_fit")
            handles.append(Line2D([], [], color=color, marker="o", ms=3, label=label))
        else:
            note = str(ds["janssen_note"].sel(sel).values) if "janssen_note" in ds else ""
            reason = note.split(":", 1)[0] if note else "no fit"      # the short reason
            k_lin = _at(ds["janssen_K_linear"], sel) if "janssen_K_linear" in ds else np.nan
            if np.isfinite(k_lin):
                reason += f", K = {k_lin:.2f} of σ$_w$ = K ρ$_b$ g d"
            handles.append(Line2D([], [], color=color, marker="o", ms=3, ls="",
                                  label=f"{label}: {reason}"))
        if "settled_bulk_density" in ds and np.isfinite(_at(ds["settled_bulk_density"], sel)):
            densities.append(_at(ds["settled_bulk_density"], sel))
    if densities:
        rho_b = float(np.mean(densities))
        spread = (max(densities) - min(densities)) / rho_b
        value = (f"{rho_b:.0f}" if spread < 0.01
                 else f"{min(densities):.0f}–{max(densities):.0f}")
        dd = np.array([0.0, deepest])
        handles += ax.plot(dd, rho_b * GRAVITY_DEFAULT * dd, ":", color="0.4", lw=1.0,
                           gid="hydrostatic",
                           label=f"hydrostatic ρ$_b$ g d, ρ$_b$ = {value} kg m$^{{-3}}$")
    ax.set_xlim(0.0, 1.05 * deepest)
    ax.set_ylim(0.0, 1.25 * top)                  # the hydrostatic line may leave the frame
    ax.set_xlabel("d, depth below the settled surface (m)")
    ax.set_ylabel("wall normal stress σ$_w$ (Pa)")
    handles.append(Line2D([], [], ls="", marker="o", ms=3, mfc="none", mec="k",
                          label=f"not fitted: fewer than {MIN_JANSSEN_CONTACTS} contacts, or "
                                f"within {EDGE_CLEARANCE:g} R of the cylinder's lower edge"))
    fig.legend(handles=handles, loc="outside lower center", ncol=1, frameon=False)
    figure_title(fig, "Settled bed before the opening; lines: Janssen's fit", list(notes))
    return fig
