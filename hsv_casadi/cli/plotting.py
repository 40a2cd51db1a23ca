"""The ``--plot FILE.png`` option of the commands that draw a figure beside their output.

The figures' modules (:mod:`hsv_casadi.plots`, the code of the optional ``plot`` extra) are
imported when a figure is drawn, like matplotlib itself, so that a command that draws nothing
(and ``--help``) does not load them.
"""

from __future__ import annotations

import argparse

from hsv_casadi.analysis import classify_modes, modal_analysis, paper_coordinates
from hsv_casadi.analysis.zeros import Zeros
from hsv_casadi.linearize import LinearModel
from hsv_casadi.plots.figures import check_png, save_png


def check_plot(args: argparse.Namespace) -> None:
    """Refuse a --plot path that cannot be written, before any work (exit 2)."""
    if getattr(args, "plot", None) is not None:
        check_png(args.plot)


def save_modes_plot(path: str, lin: LinearModel, title: str, *, zeros: Zeros | None = None,
                    dtau1: float | None = None) -> None:
    """The pole map and one eigenvector bar chart per mode (like Fig. 6) of ``lin``; with ``dtau1``,
    ``lin`` is first put in the paper's coordinates (dtau1 eta, dtau1 eta_dot)."""
    from hsv_casadi.plots.modes import modes_figure  # the plot extra

    if dtau1 is not None:
        lin = paper_coordinates(lin, dtau1)
    save_png(modes_figure(classify_modes(lin), modal_analysis(lin)[0].display_units, title=title, zeros=zeros), path)


def save_zeros_plot(path: str, lin: LinearModel, zeros: Zeros, title: str) -> None:
    """The pole-zero map of one channel."""
    from hsv_casadi.plots.modes import zeros_figure  # the plot extra

    save_png(zeros_figure(classify_modes(lin), zeros, title=title), path)


__all__ = ["check_plot", "save_modes_plot", "save_zeros_plot"]
