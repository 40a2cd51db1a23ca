"""What every figure shares: a matplotlib Figure without pyplot state, and its atomic writing.

matplotlib is the optional ``plot`` extra; :func:`new_figure` says how to install it when it
is missing (exit code 2 on the CLI). Files are written atomically (docs/conventions.md §8).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from hsv_casadi.errors import InputError
from hsv_casadi.output.atomic import check_target, write_atomic

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: Image formats a figure can be written as (by the path's suffix).
IMAGE_SUFFIXES = (".png", ".pdf", ".svg")


def new_figure(width: float, height: float, dpi: float = 100) -> Figure:
    """A Figure with an Agg canvas (the object API: nothing global, safe in threads)."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise InputError("plots need matplotlib: pip install 'hsv-casadi[plot]'") from exc
    fig = Figure(figsize=(width, height), dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def check_png(path: str | Path, what: str = "--plot") -> Path:
    """Refuse (InputError) a plot path that is not a writable new or existing .png file."""
    p = check_target(path, what=what)
    if p.suffix.lower() != ".png":
        raise InputError(f"{what} {p}: plots are written as PNG; give a path ending in .png")
    return p


def check_image(path: str | Path, what: str = "--output") -> Path:
    """Refuse (InputError) an image path that is not writable or not .png, .pdf or .svg."""
    p = check_target(path, what=what)
    if p.suffix.lower() not in IMAGE_SUFFIXES:
        raise InputError(f"{what} {p}: a plot is .png, .pdf or .svg")
    return p


def save_png(fig: Figure, path: str | Path, what: str = "--plot") -> Path:
    """Write ``fig`` to ``path`` as PNG, atomically."""
    p = check_png(path, what)
    return write_atomic(p, lambda tmp: fig.savefig(tmp, format="png"), what=what)


def save_image(fig: Figure, path: str | Path, what: str = "--output", dpi: float = 120) -> Path:
    """Write ``fig`` to ``path`` in the format of its suffix (.png, .pdf, .svg), atomically."""
    p = check_image(path, what)
    return write_atomic(p, lambda tmp: fig.savefig(tmp, dpi=dpi, format=p.suffix.lower().lstrip(".")), what=what)


__all__ = ["IMAGE_SUFFIXES", "check_image", "check_png", "new_figure", "save_image", "save_png"]
