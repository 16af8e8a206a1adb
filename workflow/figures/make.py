"""Every figure of a study cube at once (:func:`make_figures`), as PNG files."""
from __future__ import annotations

from pathlib import Path
from typing import Callable

import xarray as xr
from matplotlib.figure import Figure

from .. import analysis
from ..analysis.coordinate import is_silo
from .convergence import figure_convergence, figure_wall_friction
from .data import (PAPER_ALPHA, PAPER_D, field_diameters, nearest_value, with_data, figure_data,
                   janssen_data,
                   profile_cases, silo_field_cases)
from .design_chart import figure_design_chart
from .field import figure_field, figure_silo_field
from .flow_rate import figure_flow_rate
from .profiles import series_label, figure_profiles
from .silo import figure_drain, figure_ilmf_height, figure_janssen, figure_janssen_mass
from .snapshot import figure_snapshot
from .style import NotDrawn, paper_style, save_figure


def make_figures(cube: xr.Dataset, figures_dir, figure3_alpha=None, figure4_D=None,
                 figure2_D=None, figure2_alpha=None, profile: str = analysis.PROFILES[0],
                 skipped: Callable[[str, str], None] | None = None) -> list[Path]:
    """Draw the paper's figures 1-4, the flow-rate plot, the stationarity and the wall-friction
    figures of a study cube; a silo's cube (``hopper.shape = "silo"``, profiles along
    ``height``) also ``ilmf_height.png``, ``janssen.png`` and ``janssen_mass.png``
    (:mod:`workflow.figures.silo`, every case of the study),
    its figure 2 with its walls and stagnant zone, its profiles along the height.

    Parameters
    ----------
    cube : xarray.Dataset
        Raw cube (sums and counts) or one with the derived variables.
    figures_dir : str or pathlib.Path
        Output folder, created if needed.
    figure3_alpha : float, optional
        alpha (deg) of figure 3 (default 60, else the nearest present).
    figure4_D : float, optional
        D (R) of figure 4 (default 8, else the nearest present).
    figure2_D : sequence of float, optional
        D values (R) of the panels of figure 2 (default 8, 16, 24 where present).
    figure2_alpha : float, optional
        alpha (deg) of figure 2 (default: that of figure 3).
    profile : {"grid", "band"}
        Profile definition of figures 3 and 4 (default the paper's grid).
    skipped : callable, optional
        Called as ``skipped(file name, reason)`` for every figure left out because the cube
        has no data for it, e.g. ``("design_chart.png", "the grid does not sweep ...")``, and
        for every case figures 3 and 4 leave out, e.g. ``("figure3.png (D = 24R)", "dilute:
        no dense window (...)")``.

    Returns
    -------
    list of pathlib.Path
        The PNG files written (a figure without any data to show is skipped).
    """
    out = Path(figures_dir)
    out.mkdir(parents=True, exist_ok=True)
    ds, edges, notes = figure_data(cube, profile)
    silo = is_silo(ds)
    with paper_style():
        figs, cases = _draw_all(ds, edges, notes, figure3_alpha, figure4_D, figure2_D,
                                figure2_alpha)
        figs += [("figure1", _attempt(figure_snapshot, cube)),
                 ("convergence", _attempt(figure_convergence, cube, profile)),
                 ("wall_friction", _attempt(figure_wall_friction, cube)),
                 ("design_chart", _attempt(figure_design_chart, cube))]
        if silo:
            full, full_notes = janssen_data(cube)
            figs += [("ilmf_height", _attempt(figure_ilmf_height, ds, notes)),
                     ("janssen", _attempt(figure_janssen, full, full_notes)),
                     ("janssen_mass", _attempt(figure_janssen_mass, full, full_notes)),
                     ("drain_flow", _attempt(figure_drain, full, full_notes))]
        paths = []
        for name, reason in cases:
            if skipped is not None:
                skipped(name, reason)
        for name, fig in figs:
            if isinstance(fig, NotDrawn):
                if skipped is not None:
                    skipped(f"{name}.png", str(fig))
            else:
                paths.append(save_figure(fig, out / f"{name}.png"))
        return paths


def _attempt(draw: Callable, *args) -> Figure | NotDrawn:
    """``draw(*args)``, or the :class:`NotDrawn` it raised."""
    try:
        return draw(*args)
    except NotDrawn as e:
        return e


def _profile_figure(name: str, ds, dim: str, fixed: dict, notes, cases: list) -> tuple:
    """(name, figure 3 or 4 or its :class:`NotDrawn`) over the cases of
    :func:`data.profile_cases`; appends ``("<name>.png (D = 24R)", reason)`` to ``cases`` for
    each case left out."""
    drawn, left_out = profile_cases(ds, dim, fixed)
    cases += [(f"{name}.png ({series_label(dim, v)})", r) for v, r in left_out.items()]
    return name, _attempt(figure_profiles, ds, dim, drawn, fixed, notes, left_out)


def _draw_all(ds, edges, notes, figure3_alpha, figure4_D, figure2_D, figure2_alpha):
    """The figures drawn from the derived variables, as (name, figure or NotDrawn), and the
    cases figures 3 and 4 leave out, as (name, reason)."""
    alpha3 = nearest_value(with_data(ds, "v_center", "alpha", {}), figure3_alpha, PAPER_ALPHA)
    alpha2 = nearest_value(with_data(ds, "speed_field", "alpha", {}),
                      figure2_alpha if figure2_alpha is not None else alpha3, PAPER_ALPHA)
    d4 = nearest_value(with_data(ds, "v_center", "D", {}), figure4_D, PAPER_D)
    no_profiles = NotDrawn("no task has a centre profile (v_center)")
    figs, cases = [], []
    if is_silo(ds):
        figs.append(("figure2", _attempt(figure_silo_field, ds, edges,
                                         silo_field_cases(ds, figure2_D, figure2_alpha),
                                         notes)))
    elif alpha2 is not None:
        ds2 = with_data(ds, "speed_field", "D", {"alpha": alpha2})
        figs.append(("figure2", _attempt(figure_field, ds, edges, alpha2,
                                         field_diameters(ds2, figure2_D), notes)))
    else:
        figs.append(("figure2", NotDrawn("no task has a speed field (speed_field)")))
    if alpha3 is not None:
        figs.append(_profile_figure("figure3", ds, "D", {"alpha": alpha3}, notes, cases))
    else:
        figs.append(("figure3", no_profiles))
    if d4 is not None:
        figs.append(_profile_figure("figure4", ds, "alpha", {"D": d4}, notes, cases))
    else:
        figs.append(("figure4", no_profiles))
    figs.append(("flow_rate", _attempt(figure_flow_rate, ds, notes)))
    return figs, cases
