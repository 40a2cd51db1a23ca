"""Figures of a Monte Carlo: its runs by outcome or margin, and its errors (the ``plot`` command).

* ``success``: every run over two of the drawn parameters (the first two unless given), passing
  runs as dots, failing ones as crosses coloured by what failed first (the plant left the valid
  region, or a tracking criterion);
* ``margin``: the same scatter coloured by each run's smallest validity margin (a diverging scale
  about zero where some run broke a margin, else the margins' own spread);
* ``error``: histograms of the worst altitude and speed errors, throughout and from 20 s after
  settling, each with its criterion (docs/montecarlo.md).

matplotlib is the optional ``plot`` extra (:func:`~hsv_casadi.plots.figures.new_figure`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hsv_casadi.errors import InputError
from hsv_casadi.plots.figures import check_image, new_figure, save_image

if TYPE_CHECKING:
    from matplotlib.figure import Figure

WHATS = ("success", "margin", "error")
_ERRORS = (("altitude_error_ft", "worst |h - h_ref| [ft]", "altitude_error_ft"),
           ("speed_error_ft_per_s", "worst |V - V_ref| [ft/s]", "speed_error_ft_per_s"),
           ("late_altitude_error_ft", "|h - h_ref| from +20 s [ft]", "late_altitude_error_ft"),
           ("late_speed_error_ft_per_s", "|V - V_ref| from +20 s [ft/s]", "late_speed_error_ft_per_s"))


def is_montecarlo(ds: Any) -> bool:
    """A Monte Carlo's Dataset (its ``spec`` names the drawn parameters)."""
    return "spec" in ds.attrs and "run" in ds.dims


def _parameters(ds: Any, params: tuple[str, str] | None) -> tuple[str, str | None]:
    drawn = [u[0] for u in json.loads(ds.attrs["spec"])["uncertain"]]
    if params is None:
        return drawn[0], (drawn[1] if len(drawn) > 1 else None)
    for p in params:
        if p not in drawn:
            raise InputError(f"--parameters: {p!r} is not a drawn parameter of this Monte Carlo ({', '.join(drawn)})")
    return params[0], params[1]


def montecarlo_figure(ds: Any, what: str, params: tuple[str, str] | None = None) -> Figure:
    """The figure of ``what`` (:data:`WHATS`) of a Monte Carlo Dataset."""
    if what not in WHATS:
        raise InputError(f"--what {what!r}: a Monte Carlo draws {', '.join(WHATS)}")
    status = ds.status.values.astype(str)
    done = status != "not-computed"
    title = f"{ds.attrs.get('maneuver', '')} with {ds.attrs.get('controller', '')}: {int(done.sum())} runs, " \
            f"{int((status == 'pass').sum())} passed"
    if what == "error":
        fig = new_figure(10, 7)
        criteria = json.loads(ds.attrs.get("criteria", "{}"))
        axes = fig.subplots(2, 2)
        for ax, (name, label, key) in zip(axes.flat, _ERRORS, strict=True):
            v = ds[name].values[done]
            v = v[np.isfinite(v)]
            ax.hist(v, bins=min(30, max(5, v.size // 3)) if v.size else 5, color="tab:blue", alpha=0.8)
            if key in criteria:
                ax.axvline(criteria[key], color="tab:red", lw=1.2, label=f"criterion {criteria[key]:g}")
                ax.legend(fontsize=8)
            ax.set_xlabel(label)
            ax.set_ylabel("runs")
        fig.suptitle(title)
        fig.tight_layout()
        return fig
    px, py = _parameters(ds, params)
    x = ds[px].values
    y = ds[py].values if py is not None else np.zeros_like(x)
    fig = new_figure(8, 6)
    ax = fig.subplots()
    if what == "success":
        ok = done & (status == "pass")
        ax.scatter(x[ok], y[ok], s=22, c="tab:green", marker="o", label="pass")
        failed = ds.failed.values.astype(str)
        kinds = sorted({f.split(",")[0] for f in failed[done & (status == "fail")]})
        colors = dict(zip(kinds, ("tab:red", "tab:orange", "tab:purple", "tab:brown", "tab:pink"), strict=False))
        for kind in kinds:
            sel = done & (status == "fail") & np.array([f.split(",")[0] == kind for f in failed])
            label = "fail: left the valid region" if kind == "valid" else f"fail: {kind}"
            ax.scatter(x[sel], y[sel], s=40, c=colors.get(kind, "black"), marker="x", label=label)
        ax.legend(fontsize=8, loc="best")
    else:
        m = ds.smallest_margin_value.values
        sel = done & np.isfinite(m)
        if np.any(sel) and float(np.min(m[sel])) < 0.0:  # some invalid: diverging about zero
            lim = float(np.max(np.abs(m[sel])))
            sc = ax.scatter(x[sel], y[sel], c=m[sel], s=28, cmap="RdYlGn", vmin=-lim, vmax=lim)
            bar = fig.colorbar(sc, ax=ax)
            bar.ax.axhline(0.0, color="black", lw=1.0)
            bar.set_label("smallest validity margin [-] (below 0: invalid)")
        else:  # every run valid: the spread of the margins, smallest darkest
            sc = ax.scatter(x[sel], y[sel], c=m[sel], s=28, cmap="viridis")
            bar = fig.colorbar(sc, ax=ax)
            bar.set_label("smallest validity margin [-] (every run valid)")
    units = {p: ds[p].attrs.get("units", "") for p in (px, py) if p is not None}
    ax.set_xlabel(f"{px} [{units[px]}]")
    ax.set_ylabel(f"{py} [{units[py]}]" if py is not None else "")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def plot_montecarlo(ds: Any, what: str, output: str | Path, params: tuple[str, str] | None = None) -> Path:
    """Draw ``what`` of a Monte Carlo Dataset to ``output`` (.png, .pdf, .svg; atomic)."""
    out = check_image(output, what="--output")
    return save_image(montecarlo_figure(ds, what, params), out, what="--output")


__all__ = ["WHATS", "is_montecarlo", "montecarlo_figure", "plot_montecarlo"]
