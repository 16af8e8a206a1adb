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
from ..analysis.bed_stress import MIN_STRESS_CONTACTS
from ..analysis.draining import drain_cases
from ..analysis.silo import (EDGE_CLEARANCE, GRAVITY_DEFAULT, MIN_JANSSEN_CONTACTS, janssen_bins,
                             wall_friction,
                             stagnant_zone)
from .style import (COLUMN_WIDTH, NotDrawn, case_colors, new_figure, figure_title, panel_label,
                    profile_label)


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


def grid_cases(ds: xr.Dataset, var: str) -> list[tuple[str, dict]]:
    """(legend label, selection) of every grid point of ``var`` (all its dims but the profile
    coordinate's) where it has data: the figures of a Janssen study show every case, whatever
    its grid sweeps (``D``, ``alpha``, ``contact.kt``, ...); the label names the swept dims
    (all of them when none is)."""
    da = ds[var]
    dims = analysis.grid_dims(da)
    swept = [d for d in dims if ds.sizes[d] > 1] or dims
    out = []
    for idx in np.ndindex(*[ds.sizes[d] for d in dims]):
        sel = {d: ds[d].values[i].item() for d, i in zip(dims, idx)}
        if not bool(da.sel(sel).notnull().any()):
            continue
        out.append((", ".join(_value_label(ds, d, sel[d]) for d in swept), sel))
    return out


def _value_label(ds: xr.Dataset, dim: str, value) -> str:
    if dim == "D":
        return f"D = {value:g}R"
    if dim == "alpha":
        return f"α = {value:g}°"
    units = ds[dim].attrs.get("units", "") if dim in ds.coords else ""
    shown = f"{value:g}" if isinstance(value, (int, float)) else str(value)
    return f"{dim} = {shown}" + (f" {units}" if units not in ("", "1") else "")


def _settled_depth(ds: xr.Dataset, sel: dict):
    """One case of the settled bed: (the case, its silo sizes, the bins' heights z above the
    vertex (m), their depth below the settled surface (m))."""
    p = ds.sel(sel)
    sizes = silo_sizes(ds, sel)
    z = sizes["z_o"] + p[profile_dim(ds)].values.astype(float)
    return p, sizes, z, float(p["settled_top"]) - z


def _janssen_points(ds: xr.Dataset, sel: dict):
    """(depth (m), wall stress (Pa), in the fit (bool)) of one case's settled bed: the bins
    below the settled surface with grain–wall contacts; ``in the fit``: those with at least
    :data:`analysis.silo.MIN_JANSSEN_CONTACTS` contacts and above the cylinder's lower edge
    by :data:`analysis.silo.EDGE_CLEARANCE` radii (as Janssen's fit takes them)."""
    p, sizes, z, depth = _settled_depth(ds, sel)
    radius = _at(silo_geometry(ds)["R"], sel)
    stress = p["wall_stress_settled"].values.astype(float)
    contacts = (p["settled_wall_contacts"].values.astype(float)
                if "settled_wall_contacts" in p else np.full(stress.shape, np.inf))
    ok = (depth > 0) & np.isfinite(stress) & (contacts > 0)
    fitted = janssen_bins(z, contacts, sizes["z_c"], radius)
    return depth[ok], stress[ok], fitted[ok]


def _vertical_points(ds: xr.Dataset, sel: dict):
    """(depth (m), sigma_zz (Pa), in the averages (bool)) of one case's settled bed: the bins
    below the settled surface with contacts; ``in the averages``: Janssen's window with at
    least :data:`analysis.bed_stress.MIN_STRESS_CONTACTS` contacts."""
    p, sizes, z, depth = _settled_depth(ds, sel)
    szz = p["vertical_stress_settled"].values.astype(float)
    contacts = p["settled_stress_contacts"].values.astype(float)
    wall = (p["settled_wall_contacts"].values.astype(float)
            if "settled_wall_contacts" in p else np.full(szz.shape, np.inf))
    ok = (depth > 0) & np.isfinite(szz) & (contacts > 0)
    used = janssen_bins(z, wall, sizes["z_c"], _at(silo_geometry(ds)["R"], sel)) & (
        contacts >= MIN_STRESS_CONTACTS)
    return depth[ok], szz[ok], used[ok]


def _case_value(ds: xr.Dataset, name: str, sel: dict) -> float:
    return _at(ds[name], sel) if name in ds else np.nan


def _hydrostatic(ax, ds: xr.Dataset, cases, deepest: float, scale: float = 1.0):
    """The dotted line rho_b g d (times ``scale``) over the cases' mean bulk density, with its
    value in the label; None without a bulk density."""
    densities = [v for v in (_case_value(ds, "settled_bulk_density", sel) for _, sel in cases)
                 if np.isfinite(v)]
    if not densities:
        return None
    rho_b = float(np.mean(densities))
    spread = (max(densities) - min(densities)) / rho_b
    value = f"{rho_b:.0f}" if spread < 0.01 else f"{min(densities):.0f}–{max(densities):.0f}"
    dd = np.array([0.0, deepest])
    return ax.plot(dd, scale * rho_b * GRAVITY_DEFAULT * dd, ":", color="0.4", lw=1.0,
                   gid="hydrostatic",
                   label=f"hydrostatic ρ$_b$ g d, ρ$_b$ = {value} kg m$^{{-3}}$")[0]


def _legend_height(entries: int, ncol: int) -> float:
    """Figure height (in) for one row of axes 2.3 in tall, the title and a legend of
    ``entries`` in ``ncol`` columns below: it grows with the cases, so nothing is squeezed."""
    return 2.6 + 0.17 * -(-entries // ncol)


def figure_janssen(ds: xr.Dataset, notes: list[str] = ()) -> Figure:
    """``janssen.png``: the settled bed's stresses against the depth below its surface, every
    case of the study (:func:`grid_cases`). (a) the wall normal stress sigma_w, points per
    case (hollow: not in the fit), Janssen's fit sigma_inf (1 - exp(-d / lambda)) where it
    exists, the hydrostatic line rho_b g d; (b), where the task files have the contact stress,
    the mean vertical stress sigma_zz, its Janssen fit (solid), Janssen's prediction rho_b g
    lambda_p (1 - exp(-d / lambda_p)) with lambda_p = D_s / (4 mu_w K) and the measured K
    (dashed), the same with the measured mobilised friction mu_mob in place of mu_w where
    that length lies within the bed (dash-dotted), and the hydrostatic line; (c), with them,
    the friction the cylinder exerts per unit normal force, F_t,z / f_n, by depth, against
    the walls' mu_s and mu_d (Janssen's friction fully mobilised). The fitted values are in
    ``tables/janssen``. Raises :class:`NotDrawn` when no case has a wall stress below the
    settled surface."""
    if "wall_stress_settled" not in ds or "settled_top" not in ds:
        raise NotDrawn("the cube has no settled wall stress (settled_wall_fn, settled_top)")
    cases = [(label, sel) for label, sel in grid_cases(ds, "wall_stress_settled")
             if _janssen_points(ds, sel)[0].size]
    if not cases:
        raise NotDrawn("no case has grain–wall contacts below the settled surface "
                       "(settled_wall_contacts)")
    vertical = "vertical_stress_settled" in ds and "settled_stress_contacts" in ds
    friction = vertical and "wall_friction_mobilised" in ds
    panels = 1 + vertical + friction
    width = {1: 1.0, 2: 2.0, 3: 2.4}[panels] * COLUMN_WIDTH
    keys = 3 + 2 * vertical + friction          # the legend's line-style entries (at most)
    fig = new_figure(width, _legend_height(len(cases) + keys, 2 if vertical else 1))
    axes = fig.subplots(1, panels, squeeze=False)[0]
    colors = case_colors(len(cases))
    ax = axes[0]
    deepest, top, failed = 0.0, 0.0, []
    for color, (label, sel) in zip(colors, cases):
        depth, stress, fitted = _janssen_points(ds, sel)
        deepest = max(deepest, float(depth.max()))
        top = max(top, float(stress.max()))
        ax.plot(depth[fitted], stress[fitted], "o", ms=3, color=color)
        ax.plot(depth[~fitted], stress[~fitted], "o", ms=3, mfc="none", mec=color, mew=0.8)
        s_inf, lam = (_case_value(ds, k, sel) for k in ("janssen_sigma_inf", "janssen_length"))
        if np.isfinite(s_inf) and np.isfinite(lam):
            dd = np.linspace(0.0, float(depth.max()), 200)
            ax.plot(dd, janssen_stress(dd, s_inf, lam), "-", color=color, gid="janssen_fit")
        else:
            note = str(ds["janssen_note"].sel(sel).values) if "janssen_note" in ds else ""
            failed.append(f"{label}: {note.split(':', 1)[0] if note else 'no fit'}")
    hydro = _hydrostatic(ax, ds, cases, deepest)
    ax.set_xlim(0.0, 1.05 * deepest)
    ax.set_ylim(0.0, 1.25 * top)                  # the hydrostatic line may leave the frame
    ax.set_xlabel("d, depth below the settled surface (m)")
    ax.set_ylabel("wall normal stress σ$_w$ (Pa)")
    if vertical:
        panel_label(ax, "(a) at the wall")
        _draw_vertical(axes[1], ds, cases, colors)
    if friction:
        _draw_mobilised(axes[2], ds, cases, colors)
    handles = [Line2D([], [], color=c, marker="o", ms=3, label=label)
               for c, (label, _) in zip(colors, cases)]
    handles += [Line2D([], [], color="k", label="Janssen's fit"),
                Line2D([], [], ls="", marker="o", ms=3, mfc="none", mec="k",
                       label=f"not fitted (fewer than {MIN_JANSSEN_CONTACTS} wall contacts, "
                             f"or within {EDGE_CLEARANCE:g} R of the floor)")]
    if vertical:
        handles.append(Line2D([], [], color="k", ls="--",
                              label="Janssen's prediction, λ = D$_s$/(4 μ$_w$ K), measured K"))
        if any(np.isfinite(_case_value(ds, "janssen_length_mobilised", sel)) for _, sel in cases):
            handles.append(Line2D([], [], color="k", ls="-.", lw=1.0,
                                  label="the same with the friction mobilised, μ$_{mob}$"))
    if friction:
        handles.append(Line2D([], [], color="0.5", ls="-", lw=0.8,
                              label="(c) the wall's μ$_s$ (upper) and μ$_d$: friction fully "
                                    "mobilised"))
    if hydro is not None:
        handles.append(hydro)
    fig.legend(handles=handles, loc="outside lower center", ncol=2 if vertical else 1,
               frameon=False)
    extra = [f"no Janssen fit for {'; '.join(failed)}"] if failed else []
    figure_title(fig, "Settled bed before the opening", list(notes) + extra)
    return fig


def _draw_mobilised(ax, ds: xr.Dataset, cases, colors) -> None:
    """Panel (c) of :func:`figure_janssen`: the vertical friction the cylinder exerts per unit
    normal force, F_t,z / f_n, against the depth (the bins of Janssen's wall fit), with the
    walls' mu_s and mu_d: Janssen's theory takes the friction fully mobilised."""
    deepest = 0.0
    for color, (_, sel) in zip(colors, cases):
        p, sizes, z, depth = _settled_depth(ds, sel)
        mob = p["wall_friction_mobilised"].values.astype(float)
        contacts = p["settled_wall_contacts"].values.astype(float)
        used = janssen_bins(z, contacts, sizes["z_c"], _at(silo_geometry(ds)["R"], sel)) & (
            depth > 0) & np.isfinite(mob)
        if used.any():
            deepest = max(deepest, float(depth[used].max()))
            ax.plot(depth[used], mob[used], "o", ms=3, color=color, gid="mobilised")
    for name in ("mu_s", "mu_d"):
        for mu in np.unique(np.atleast_1d(wall_friction(ds, name).values.astype(float))):
            if np.isfinite(mu):
                ax.axhline(mu, color="0.5", ls="-", lw=0.8, gid=f"wall_{name}")
    ax.axhline(0.0, color="0.7", lw=0.6)
    ax.set_xlim(0.0, 1.05 * deepest if deepest > 0 else None)
    ax.set_ylim(min(-0.1, ax.get_ylim()[0]), 1.0)
    ax.set_xlabel("depth d (m)")
    ax.set_ylabel("wall friction mobilised F$_{t,z}$ / f$_n$")
    panel_label(ax, "(c) the wall's friction")


def _draw_vertical(ax, ds: xr.Dataset, cases, colors) -> None:
    """Panel (b) of :func:`figure_janssen`: sigma_zz(d) with its fit and Janssen's
    prediction."""
    deepest, top = 0.0, 0.0
    for color, (_, sel) in zip(colors, cases):
        depth, szz, used = _vertical_points(ds, sel)
        if not depth.size:
            continue
        deepest = max(deepest, float(depth.max()))
        top = max(top, float(szz.max()))
        ax.plot(depth[used], szz[used], "o", ms=3, color=color, gid="vertical_points")
        ax.plot(depth[~used], szz[~used], "o", ms=3, mfc="none", mec=color, mew=0.8)
        dd = np.linspace(0.0, float(depth.max()), 200)
        s_inf, lam = (_case_value(ds, k, sel) for k in ("janssen_vertical_sigma_inf",
                                                          "janssen_vertical_length"))
        if np.isfinite(s_inf) and np.isfinite(lam):
            ax.plot(dd, janssen_stress(dd, s_inf, lam), "-", color=color, gid="vertical_fit")
        lam_p = _case_value(ds, "janssen_length_predicted", sel)
        rho_b = _case_value(ds, "settled_bulk_density", sel)
        if np.isfinite(lam_p) and np.isfinite(rho_b) and lam_p > 0:
            ax.plot(dd, janssen_stress(dd, rho_b * GRAVITY_DEFAULT * lam_p, lam_p), "--",
                    color=color, lw=1.0, gid="janssen_prediction")
        # with the friction the wall mobilises (where it holds up part of the bed)
        lam_m = _case_value(ds, "janssen_length_mobilised", sel)
        if np.isfinite(lam_m) and np.isfinite(rho_b) and 0 < lam_m < float(depth.max()):
            ax.plot(dd, janssen_stress(dd, rho_b * GRAVITY_DEFAULT * lam_m, lam_m), "-.",
                    color=color, lw=1.0, gid="janssen_mobilised")
    _hydrostatic(ax, ds, cases, deepest)
    ax.set_xlim(0.0, 1.05 * max(deepest, 1e-9))
    ax.set_ylim(0.0, 1.25 * max(top, 1e-9))
    ax.set_xlabel("depth d (m)")
    ax.set_ylabel("mean vertical stress σ$_{zz}$ (Pa)")
    panel_label(ax, "(b) across the bed")


def figure_janssen_mass(ds: xr.Dataset, notes: list[str] = ()) -> Figure:
    """``janssen_mass.png``: Janssen's classic curve, the apparent mass against the filled
    mass, per case. Along the bed: the mass a slice at depth d carries, sigma_zz(d) A / g,
    against the mass above it, rho_b A d (points, A = pi R_s^2); the bottom's own load over g
    against the whole bed's mass (a star, ``apparent_mass``); Janssen's prediction M_l (1 -
    exp(-M / M_l)), M_l = rho_b A lambda_p (dashed); and the hydrostatic line, apparent =
    filled (dotted). Raises :class:`NotDrawn` without the contact stress."""
    if "vertical_stress_settled" not in ds or "settled_stress_contacts" not in ds:
        raise NotDrawn("the cube has no contact stress of the settled bed (settled_stress: "
                       "task files from before it)")
    cases = [(label, sel) for label, sel in grid_cases(ds, "vertical_stress_settled")
             if _vertical_points(ds, sel)[0].size]
    if not cases:
        raise NotDrawn("no case has contacts below the settled surface")
    fig = new_figure(COLUMN_WIDTH, _legend_height(len(cases) + 3, 1))
    ax = fig.subplots()
    heaviest = 0.0
    handles = []
    for color, (label, sel) in zip(case_colors(len(cases)), cases):
        area = np.pi * silo_sizes(ds, sel)["Rs"] ** 2
        rho_b = _case_value(ds, "settled_bulk_density", sel)
        depth, szz, used = _vertical_points(ds, sel)
        filled = rho_b * area * depth
        apparent = szz * area / GRAVITY_DEFAULT
        ax.plot(filled[used], apparent[used], "o", ms=3, color=color, gid="slice_mass")
        ax.plot(filled[~used], apparent[~used], "o", ms=3, mfc="none", mec=color, mew=0.8)
        heaviest = max(heaviest, float(np.nanmax(filled)))
        m_app, frac = (_case_value(ds, k, sel) for k in ("apparent_mass",
                                                          "apparent_mass_fraction"))
        if np.isfinite(m_app) and np.isfinite(frac) and frac > 0:
            total = m_app / frac
            ax.plot([total], [m_app], "*", ms=8, color=color, mec="k", mew=0.5,
                    gid="bottom_load")
            heaviest = max(heaviest, total)
        lam_p = _case_value(ds, "janssen_length_predicted", sel)
        if np.isfinite(lam_p) and lam_p > 0 and np.isfinite(rho_b):
            mm = np.linspace(0.0, heaviest, 200)
            m_l = rho_b * area * lam_p
            ax.plot(mm, m_l * -np.expm1(-mm / m_l), "--", color=color, lw=1.0,
                    gid="janssen_prediction")
        handles.append(Line2D([], [], color=color, marker="o", ms=3, label=label))
    ax.plot([0.0, heaviest], [0.0, heaviest], ":", color="0.4", lw=1.0, gid="hydrostatic")
    ax.set_xlim(0.0, 1.05 * heaviest)
    ax.set_ylim(0.0, 1.1 * heaviest)
    ax.set_xlabel("filled mass above the slice, ρ$_b$ A d (kg)")
    ax.set_ylabel("apparent mass, σ$_{zz}$ A / g (kg)")
    handles += [Line2D([], [], ls="", marker="*", ms=8, color="0.6", mec="k", mew=0.5,
                       label="the floor's load over g, whole bed"),
                Line2D([], [], color="k", ls="--", label="Janssen, λ = D$_s$/(4 μ$_w$ K)"),
                Line2D([], [], color="0.4", ls=":", label="apparent = filled (no wall "
                                                          "friction)")]
    fig.legend(handles=handles, loc="outside lower center", ncol=1, frameon=False)
    figure_title(fig, "Janssen's apparent mass of the settled bed (A = π R$_s^2$)", list(notes))
    return fig


def figure_drain(cube: xr.Dataset, notes: list[str] = ()) -> Figure:
    """``drain_flow.png``: a draining silo's flow rate W against its fill height in silo
    diameters, one line per case with its windows' errors, the plateau (dashed, its value in
    the legend) and the fill height where W departs from it (a circle). Raises
    :class:`NotDrawn` unless the runs drained (``reinsertion = "off"``)."""
    cases = drain_cases(cube)
    if not cases:
        raise NotDrawn("the runs did not drain (protocol.reinsertion is not \"off\")")
    fig = new_figure(COLUMN_WIDTH, _legend_height(len(cases), 1))
    ax = fig.subplots()
    labels = dict(grid_cases(cube, "discharged_mass"))
    names = {tuple(sorted(v.items())): k for k, v in labels.items()}
    for color, case in zip(case_colors(len(cases)), cases):
        c, dep, d_s = case["curve"], case["departure"], case["silo_diameter"]
        label = names.get(tuple(sorted(case["sel"].items())), "")
        x = c.h_fill / d_s
        ax.errorbar(x, c.W, yerr=c.W_err, fmt="-", color=color, lw=1.0, elinewidth=0.6,
                    gid="drain")
        if np.isfinite(dep.plateau):
            ax.axhline(dep.plateau, color=color, ls="--", lw=0.8, gid="plateau")
            label += (": " if label else "") + "plateau " + analysis.format_value_err(
                dep.plateau, dep.plateau_err) + " kg/s"
        if np.isfinite(dep.height):
            i = int(np.argmin(np.abs(c.h_fill - dep.height)))
            ax.plot([x[i]], [c.W[i]], "o", ms=5, mfc="none", mec=color, gid="departure")
            label += f", departs below {dep.height / d_s:.2f} D$_s$"
        ax.plot([], [], "-", color=color, label=label)
    ax.set_xlim(left=0.0)
    ax.set_ylim(bottom=0.0)
    ax.invert_xaxis()                          # time runs left to right: the bed drains
    ax.set_xlabel("fill height h$_{fill}$ / D$_s$ (draining →)")
    ax.set_ylabel("flow rate W (kg s$^{-1}$)")
    fig.legend(loc="outside lower center", ncol=1, frameon=False)
    figure_title(fig, "Flow rate of a draining silo against its fill height", list(notes))
    return fig

