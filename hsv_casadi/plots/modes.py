"""Fig. 6-style figures: the pole map (with zeros) and one eigenvector bar chart per mode.

Chavez & Schmidt (1994), Fig. 6 (docs/model/04-dynamics.md §8): each mode's eigenvector is
drawn as bars of its normalised magnitude (largest component 1) over the scaled states
[dh (1000 ft), du (100 ft/s), dalpha (deg), dtheta (deg), dq (deg/s), dtau1 deta (deg),
dtau1 deta_dot (deg/s)]; the phase of each component (deg, relative to the largest) is
printed above its bar. Figures are built on matplotlib's object API (no pyplot state) and
written atomically as PNG (:mod:`hsv_casadi.plots.figures`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from hsv_casadi.analysis.modes import KIND_LABELS, ModeClassification
from hsv_casadi.analysis.zeros import Zeros
from hsv_casadi.plots.figures import new_figure

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: Marker colour of each class on the pole map.
COLOURS = {"height": "tab:blue", "pitch": "tab:red", "elastic": "tab:green", "zero": "tab:gray"}


#: Poles within this fraction of the largest |s| are drawn again, labelled, in a zoomed inset
#: (the phugoid and the structural zero sit within 0.1 rad/s of the origin, poles 16 rad/s away).
NEAR_ORIGIN = 0.05


def _markers(ax: Axes, cls: ModeClassification, zeros: Zeros | None, label: bool) -> None:
    for kind, colour in COLOURS.items():
        pts = [s for s, k in zip(cls.eigenvalues, cls.kinds, strict=True) if k == kind]
        if pts:
            ax.plot([s.real for s in pts], [s.imag for s in pts], "x", color=colour, ms=9, mew=2,
                    label=KIND_LABELS[kind] if label else None)
    if zeros is not None and len(zeros.zeros):
        z = zeros.values
        ax.plot(z.real, z.imag, "o", mfc="none", color="black", ms=8,
                label=f"zeros {zeros.channel}" if label else None)
    ax.axhline(0.0, color="0.7", lw=0.8)
    ax.axvline(0.0, color="0.7", lw=0.8)


def _annotate(ax: Axes, poles: list[complex]) -> None:
    for s in poles:
        if s.imag >= 0.0:
            ax.annotate(f"{s.real:.3g}" + (f"±j{s.imag:.3g}" if s.imag else ""), (s.real, s.imag),
                        textcoords="offset points", xytext=(4, 6), fontsize=7)


def _pole_map(ax: Axes, cls: ModeClassification, zeros: Zeros | None) -> None:
    """The poles by class (and the zeros, if given); the poles near the origin again in a zoomed
    inset, so the phugoid and the structural zero are told apart, each with its value."""
    poles = [complex(s) for s in cls.eigenvalues]
    reach = max((abs(s) for s in poles), default=1.0) or 1.0
    near = [s for s in poles if abs(s) <= NEAR_ORIGIN * reach]
    _markers(ax, cls, zeros, label=True)
    _annotate(ax, [s for s in poles if s not in near])
    if near:
        inset = ax.inset_axes((0.6, 0.1, 0.36, 0.34))  # lower right: no pole of this vehicle there
        _markers(inset, cls, zeros, label=False)
        half = 1.6 * max(max(abs(s.real), abs(s.imag)) for s in near) or 1e-3
        inset.set_xlim(-half, half)
        inset.set_ylim(-half, half)
        inset.tick_params(labelsize=6)
        inset.set_title(f"|s| < {NEAR_ORIGIN * reach:.2g} rad/s", fontsize=6)
        _annotate(inset, near)
        ax.indicate_inset_zoom(inset, edgecolor="0.5")
    ax.set_xlabel("real part [rad/s]")
    ax.set_ylabel("imaginary part [rad/s]")
    ax.set_title("poles (x) and zeros (o)" if zeros is not None and len(zeros.zeros) else "poles (x)")
    ax.legend(fontsize=7, loc="upper right")


def _bars(ax: Axes, cls: ModeClassification, index: int, labels: list[str]) -> None:
    mode = next(m for m in cls.modes if index in m.indices)
    entry = next(md for md in mode.modes if abs(md.eigenvalue - cls.eigenvalues[index]) <= 1e-9 * max(
        1.0, abs(md.eigenvalue)))
    v = entry.eigenvector
    mag = np.abs(v)
    ax.bar(range(len(v)), mag, color=COLOURS[cls.kinds[index]])
    s = entry.eigenvalue
    for i, (m_i, z) in enumerate(zip(mag, v, strict=True)):
        if m_i > 0.02:
            phase = round(math.degrees(float(np.angle(z)))) or 0  # no "-0°"
            ax.text(i, m_i + 0.03, f"{phase:d}°", ha="center", fontsize=7)
    ax.set_ylim(0.0, 1.2)
    ax.set_xticks(range(len(v)))
    ax.set_xticklabels(labels, rotation=45, ha="right", fontsize=7)
    value = f"{s.real:.4g} ± j{s.imag:.4g}" if s.imag else f"{s.real:.4g}"
    ax.set_title(f"{KIND_LABELS[cls.kinds[index]]}: s = {value} rad/s", fontsize=9)
    ax.set_ylabel("|eigenvector| (largest = 1)", fontsize=8)


def modes_figure(cls: ModeClassification, display_units: tuple[str, ...], *, title: str = "",
                 zeros: Zeros | None = None) -> Figure:
    """The pole map and one bar chart per mode (each complex pair once, each real pole once)."""
    shown = [i for i, s in enumerate(cls.eigenvalues) if s.imag >= 0.0]
    n = 1 + len(shown)
    cols = 3
    rows = math.ceil(n / cols)
    fig = new_figure(5.0 * cols, 3.8 * rows)
    labels = [f"{name} [{unit}]" for name, unit in zip(cls.state_names, display_units, strict=True)]
    ax = fig.add_subplot(rows, cols, 1)
    _pole_map(ax, cls, zeros)
    for k, i in enumerate(shown, start=2):
        _bars(fig.add_subplot(rows, cols, k), cls, i, labels)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def zeros_figure(cls: ModeClassification, zeros: Zeros, *, title: str = "") -> Figure:
    """The pole-zero map of one channel."""
    fig = new_figure(6.5, 5.0)
    ax = fig.add_subplot(1, 1, 1)
    _pole_map(ax, cls, zeros)
    rhp = [z.value for z in zeros.zeros if z.right_half_plane and not z.cancels_pole]
    if rhp:
        ax.plot([z.real for z in rhp], [z.imag for z in rhp], "o", color="tab:red", ms=4,
                label="right-half-plane zero")
        ax.legend(fontsize=7, loc="best")
    if title:
        ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


__all__ = ["COLOURS", "modes_figure", "zeros_figure"]
