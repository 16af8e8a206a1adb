"""The house style of hopperflow's figures: journal-column sizes, 8 pt text, 200 dpi PNG written
atomically, and the object-oriented matplotlib API only (no pyplot state)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sim.atomic import atomic_path

DPI = 200
COLUMN_WIDTH = 3.4  #: in, one journal column per panel
STYLE = {"font.size": 8, "axes.labelsize": 8, "axes.titlesize": 8, "legend.fontsize": 8,
         "xtick.labelsize": 8, "ytick.labelsize": 8, "lines.linewidth": 1.2,
         "figure.titlesize": 8}


class NotDrawn(Exception):
    """A figure the cube has no data for; the message says what is missing (the figure is
    left out, and ``hopper plot`` names it with this reason)."""


def new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def figure_title(fig: Figure, main: str, notes: list[str]) -> None:
    fig.suptitle("; ".join([main, *notes]), wrap=True)


def panel_label(ax, text: str) -> None:
    ax.set_title(text, loc="left", fontweight="bold")


def case_colors(n: int):
    from matplotlib import colormaps
    cmap = colormaps["viridis"]
    return [cmap(x) for x in np.linspace(0.0, 0.85, max(n, 1))]


def save_figure(fig: Figure, path: Path) -> Path:
    """Save `fig` as PNG at 200 dpi: temporary file beside `path`, then rename."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format="png")
    return path


def paper_style():
    from matplotlib import rc_context
    return rc_context(STYLE)


def profile_label(silo: bool) -> str:
    """The axis label of the profile coordinate: rho for a cone, the height for a silo."""
    return "h, height above the orifice (m)" if silo else "ρ (m)"
