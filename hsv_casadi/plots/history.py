"""Time histories of a simulation (the ``--plot`` of ``hsv-casadi simulate``): signals against their
references and limits, margins against zero.

Ten panels over time: the altitude and the flight speed with their references; alpha, eta,
delta, A_D and T0 with their bounds (recovered from the ``margin_<name>_min`` /
``margin_<name>_max`` of the Dataset: bound = value -/+ margin); the Mach number and the
dynamic pressure; the dimensionless validity margins and the angular ones (deg), each against
its limit, zero, on a symmetric-log scale (linear within 0.1 and 1 deg of zero), so that a small
margin is not flattened by a large one. A run that left the valid region has a dashed line at the violation and says
where in the title. matplotlib is the optional ``plot`` extra (:func:`~hsv_casadi.plots.figures.new_figure`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hsv_casadi.plots.figures import new_figure, save_image

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.figure import Figure

DEG = 180.0 / math.pi
#: (variable, label, factor to the plotted unit)
_BOUNDED = (("alpha", "alpha [deg]", DEG), ("eta", "eta [-]", 1.0), ("delta", "delta [deg]", DEG),
            ("A_D", "A_D [-]", 1.0), ("T0", "T0 [R]", 1.0))


def _bounds(ds: xr.Dataset, name: str, factor: float, ax: Any) -> None:
    for side, sign in (("min", -1.0), ("max", 1.0)):  # margin_min = value - lower, margin_max = upper - value
        margin = f"margin_{name}_{side}"
        if margin in ds:
            bound = ds[name].values + sign * ds[margin].values
            finite = bound[np.isfinite(bound)]
            if finite.size:
                ax.axhline(float(np.median(finite)) * factor, color="tab:red", lw=0.8, ls=":",
                           label=f"{name} {side}")


def history_figure(ds: xr.Dataset, title: str | None = None) -> Figure:
    """The figure of a simulation's Dataset (see the module docstring)."""
    fig = new_figure(11.0, 14.0)
    axes = fig.subplots(5, 2, sharex=True)
    t = ds.time.values
    ax = axes[0, 0]
    ax.plot(t, ds.h.values, label="h")
    ax.plot(t, ds.h_ref.values, "k--", lw=0.9, label="h_ref")
    ax.set_ylabel("altitude [ft]")
    ax = axes[0, 1]
    ax.plot(t, ds.V.values, label="V")
    ax.plot(t, ds.V_ref.values, "k--", lw=0.9, label="V_ref")
    ax.set_ylabel("flight speed [ft/s]")
    for ax, (name, label, factor) in zip(axes.flat[2:7], _BOUNDED, strict=True):
        ax.plot(t, ds[name].values * factor, label=name)
        _bounds(ds, name, factor, ax)
        ax.set_ylabel(label)
    ax = axes[3, 1]
    ax.plot(t, ds.qbar.values, color="tab:green", label="qbar")
    ax.set_ylabel("dynamic pressure [psf]")
    twin = ax.twinx()
    twin.plot(t, ds.mach.values, color="tab:purple", lw=0.9, label="mach")
    twin.set_ylabel("Mach")
    margins = [str(v) for v in ds.data_vars if str(v).startswith("margin_")]
    validity = [m for m in margins if not m.endswith(("_min", "_max"))]
    for ax, unit, factor, label in ((axes[4, 0], "1", 1.0, "validity margins [-]"),
                                    (axes[4, 1], "rad", DEG, "validity margins [deg]")):
        for m in validity:
            if ds[m].attrs.get("units") == unit:
                ax.plot(t, ds[m].values * factor, lw=0.9, label=m.removeprefix("margin_"))
        ax.axhline(0.0, color="tab:red", lw=1.0, label="limit")
        # symmetric log: a margin of 0.02 (the combustor's near Mach 10) stays readable beside one of 30
        ax.set_yscale("symlog", linthresh=0.1 if unit == "1" else 1.0)
        ax.set_ylabel(label + " (symlog)")
        ax.legend(fontsize=6, ncol=2, loc="best")
    for ax in axes.flat[:4]:
        ax.legend(fontsize=7, loc="best")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    violated = ds.attrs.get("valid") == "no"
    if violated and math.isfinite(float(ds.attrs.get("violation_time", math.nan))):
        for ax in axes.flat:
            ax.axvline(float(ds.attrs["violation_time"]), color="tab:red", ls="--", lw=0.8)
    heading = title or f"{ds.attrs.get('maneuver', '')}: {ds.attrs.get('controller', '')}"
    scales = ", ".join(f"{k} = {ds.attrs[k]:g}" for k in ("k_aero", "k_thrust", "k_exhaust") if k in ds.attrs)
    status = (f"left the valid region at t = {ds.attrs['violation_time']:g} s ({ds.attrs['violation_margin']})"
              if violated else "stayed valid")
    fig.suptitle(f"{heading}\nplant {scales}; {status}", fontsize=10)
    fig.tight_layout()
    return fig


def plot_history(ds: xr.Dataset, path: str | Path, title: str | None = None) -> Path:
    """Draw :func:`history_figure` to ``path`` (.png, .pdf, .svg), atomically."""
    return save_image(history_figure(ds, title), path, what="--plot")


__all__ = ["history_figure", "plot_history"]
