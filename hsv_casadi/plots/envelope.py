"""Maps of a sweep over Mach x altitude (matplotlib, the optional ``plot`` extra).

:func:`envelope_figure` draws a filled map of one variable of a sweep's Dataset; every
untrimmable area is hatched and labelled with its failure kind (the ``status`` of
:func:`hsv_casadi.trim` there). Other dimensions than Mach and altitude are shown at their
first value (the title says which). :func:`load_sweep` reads and checks a sweep file;
:func:`plot_envelope` is both, written to an image file.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hsv_casadi.analysis.modes import PAIR_FREQUENCY
from hsv_casadi.errors import InputError
from hsv_casadi.plots.figures import check_image, new_figure, save_image
from hsv_casadi.trim.status import TrimStatus

if TYPE_CHECKING:
    import xarray as xr
    from matplotlib.figure import Figure

#: --what -> (variable, label, display factor)
WHATS: dict[str, tuple[str, str, float]] = {
    "trimmable": ("status", "trimmable", 1.0),
    "alpha": ("alpha", "alpha [deg]", 180.0 / math.pi),
    "delta": ("delta", "delta [deg]", 180.0 / math.pi),
    "A_D": ("A_D", "A_D [-]", 1.0),
    "T0": ("T0", "T0 [R]", 1.0),
    "short-period": ("short_period_frequency", "short-period frequency [rad/s]", 1.0),
    "elastic": ("elastic_frequency", "elastic-mode frequency [rad/s]", 1.0),
    "time-to-double": ("time_to_double", "time to double [s]", 1.0),
}
#: Variables that are a mode's frequency, drawn with the definition the mode classifier uses.
FREQUENCIES = ("short_period_frequency", "elastic_frequency")
_HATCHES = ("//", "\\\\", "xx", "..", "++", "oo", "--", "||", "**")


def read_netcdf(source: str | Path, what: str | None = None) -> xr.Dataset:
    """A NetCDF file (a sweep's, a Monte Carlo's) read whole; a missing or unreadable file is a
    one-line InputError that starts with ``what`` (default: the path)."""
    what = str(source) if what is None else what
    try:
        import xarray as xr
    except ImportError:  # pragma: no cover - depends on the environment
        raise InputError(f"{what}: reading a NetCDF file needs xarray: pip install 'hsv-casadi[sweep]'") from None
    if not Path(source).is_file():
        raise InputError(f"{what}: no such file")
    from hsv_casadi.sweep.dataset import NETCDF  # here: importing the sweep package costs 0.5-0.9 s

    try:
        return xr.open_dataset(source, **NETCDF).load()
    except (OSError, ValueError, RuntimeError) as exc:  # netCDF-C raises RuntimeError reading bad data
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{what}: not a sweep NetCDF file ({first})") from None


def load_sweep(source: str | Path | xr.Dataset, what: str | None = None) -> xr.Dataset:
    """The Dataset of a sweep (a Dataset or the path of its .nc file), checked to have a
    ``status`` over ``mach`` and ``altitude``; every refusal is a one-line InputError that
    starts with ``what`` (default: the path)."""
    what = str(source) if what is None else what
    ds = read_netcdf(source, what) if isinstance(source, (str, Path)) else source
    if "status" not in ds or not {"mach", "altitude"} <= set(ds.status.dims):
        raise InputError(f"{what}: not a sweep over mach and altitude")
    return ds


def trimmed_mask(ds: xr.Dataset) -> np.ndarray:
    """Where the sweep trimmed (or, in fixed mode, is inside every validity limit): altitude x Mach,
    other dimensions at their first value."""
    status, good = _status(ds)
    return (status == good) | (status == "valid")


def _status(ds: xr.Dataset) -> tuple[np.ndarray, str]:
    extra = {d: 0 for d in ds.status.dims if d not in ("mach", "altitude")}
    sel = ds.isel(extra) if extra else ds
    status = sel.status.transpose("altitude", "mach").values.astype(str)
    good = "converged" if "converged" in ds.attrs.get("title", "") or np.any(status == "converged") else "valid"
    return status, good


_LIMIT_PHRASE = re.compile(r"(?:the )?([\w +()-]+?) (?:is|are) at (?:its|their) (lower|upper) limit")


def _reasons(ds: xr.Dataset) -> np.ndarray:
    """The reasons on the map's grid (altitude x mach), like :func:`_status`'s statuses."""
    extra = {d: 0 for d in ds.status.dims if d not in ("mach", "altitude")}
    sel = ds.isel(extra) if extra else ds
    if "reason" not in sel:
        return np.full(sel.status.transpose("altitude", "mach").shape, "", dtype=object)
    return sel.reason.transpose("altitude", "mach").values.astype(str)


def _limits_named(reasons: np.ndarray) -> str:
    """Which limit stops the trim at the points of status ``limit``: the most frequent "X is at
    its lower/upper limit" of their reasons (one or two), e.g. "alpha at its lower limit"."""
    counts: dict[str, int] = {}
    for reason in reasons.ravel():
        for thing, side in _LIMIT_PHRASE.findall(str(reason)):
            key = f"{thing.strip()} at its {side} limit"
            counts[key] = counts.get(key, 0) + 1
    top = sorted(counts, key=lambda k: -counts[k])[:2]
    return ", ".join(top)


def envelope_figure(ds: xr.Dataset, what: str = "trimmable") -> Figure:
    """The map of ``what`` (a key of :data:`WHATS` or ``margin:NAME``) over Mach x altitude."""
    ds = load_sweep(ds, what="sweep")
    if what.startswith("margin:"):
        var = "margin_" + what.split(":", 1)[1]
        if var not in ds:
            names = sorted(str(k)[len("margin_"):] for k in ds.data_vars if str(k).startswith("margin_"))
            raise InputError(f"--what {what}: no such margin; margins are {', '.join(names)}")
        label, factor = f"{what.split(':', 1)[1]} margin [{ds[var].attrs.get('units', '')}]", 1.0
    elif what in WHATS:
        var, label, factor = WHATS[what]
        if var in ds.coords:
            unit = str(ds[var].attrs.get("units", ""))
            how = ("a swept coordinate" if var in ds.status.dims else
                   f"fixed at {float(ds[var]):g}" + (f" {unit}" if unit not in ("", "1") else ""))
            raise InputError(f"--what {what}: {var} is {how} in this sweep, not a variable; plot a variable "
                             f"({', '.join(k for k in WHATS if WHATS[k][0] not in ds.coords)})")
        if var != "status" and var not in ds:
            raise InputError(f"--what {what}: this sweep has no {var}")
    else:
        raise InputError(f"--what {what}: use {', '.join(WHATS)} or margin:NAME")

    extra = {d: 0 for d in ds.status.dims if d not in ("mach", "altitude")}
    sel = ds.isel(extra) if extra else ds
    note = ", ".join(f"{d} = {float(ds[d].values[0]):g} {ds[d].attrs.get('units', '')}" for d in extra)
    status, good = _status(ds)
    mach = sel.mach.values
    alt_kft = sel.altitude.values / 1e3
    if var != "status":
        values = sel[var].transpose("altitude", "mach", ...).values * factor
        values = np.where(np.isfinite(values), values, np.nan)
        if not np.isfinite(values).any():
            raise InputError(f"--what {what}: {var} has no finite value in this sweep"
                             + (f" ({note})" if note else "") + "; nothing to draw")
    fig = new_figure(8, 5.5)
    ax = fig.add_subplot(1, 1, 1)
    if var == "status":
        ok = (status == good) | (status == TrimStatus.VALID)
        ax.contourf(mach, alt_kft, ok.astype(float), levels=[0.5, 1.5], colors=["#9fd89f"])
        title = ("trimmable region (green)" if good == TrimStatus.CONVERGED
                 else "region inside every validity limit (green)")
    else:
        mesh = ax.pcolormesh(mach, alt_kft, values, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=label)
        n_finite = int(np.isfinite(values).sum())
        title = label + (f" ({n_finite} of {values.size} points have a value)" if n_finite < values.size else "")
        if var in FREQUENCIES:  # the classifier's definition (also the sweep's and the modes command's)
            title += f"\nfrequency = {PAIR_FREQUENCY}"
    kinds = [k for k in np.unique(status) if k not in (good, "valid", "converged")]
    from matplotlib.patches import Patch  # the plot extra, present once new_figure has succeeded
    from scipy.ndimage import distance_transform_edt  # slow to import: kept off every CLI start (--help)
    from scipy.ndimage import label as regions

    handles = []
    big = max(4, status.size // 100)  # regions labelled in place; every kind is in the legend
    for i, kind in enumerate(kinds):
        n_kind = int(np.sum(status == kind))
        named = _limits_named(_reasons(ds)[status == kind]) if kind == TrimStatus.LIMIT else ""
        handles.append(Patch(facecolor="white", edgecolor="k", hatch=_HATCHES[i % len(_HATCHES)],
                             label=f"{kind}{': ' + named if named else ''} ({n_kind})"))
        mask = (status == kind).astype(float)
        ax.contourf(mach, alt_kft, mask, levels=[0.5, 1.5], colors="none", hatches=[_HATCHES[i % len(_HATCHES)]])
        ax.contour(mach, alt_kft, mask, levels=[0.5], colors="k", linewidths=0.6)
        labelled, n_regions = regions(mask > 0.5)
        for r in range(1, n_regions + 1):
            jj, ii = np.nonzero(labelled == r)
            if ii.size < big:
                continue
            # the region's point deepest inside it, the map's edges counting as its border (a label
            # there would cover the axis labels), the one nearest the centroid among equals
            inside = np.pad(labelled == r, 1)
            depth = distance_transform_edt(inside)[1:-1, 1:-1][jj, ii]
            k = int(np.lexsort(((ii - ii.mean()) ** 2 + (jj - jj.mean()) ** 2, -depth))[0])
            # on the map's edge the label grows inwards, so it never covers the axes and their labels
            col, row = int(ii[k]), int(jj[k])
            ha = "left" if col == 0 else "right" if col == len(mach) - 1 else "center"
            va = "bottom" if row == 0 else "top" if row == len(alt_kft) - 1 else "center"
            ax.text(float(mach[col]), float(alt_kft[row]), kind, ha=ha, va=va, fontsize=8,
                    bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})
    if handles:
        ax.legend(handles=handles, loc="upper right", fontsize=8, title="no trim (points)", title_fontsize=8,
                  framealpha=0.9)
    ax.set_xlabel("Mach [-]")
    ax.set_ylabel("altitude [kft]")
    case = str(ds.attrs.get("case", ""))
    ax.set_title((f"{case}: " if case else "") + title + (f" ({note})" if note else ""), fontsize=10)
    fig.tight_layout()
    return fig


def plot_envelope(source: str | Path | xr.Dataset, what: str, output: str | Path) -> Path:
    """Draw ``what`` of a sweep (a Dataset or the path of its .nc file) to ``output`` (atomic)."""
    out = check_image(output, what="--output")
    return save_image(envelope_figure(load_sweep(source), what), out, what="--output")


__all__ = ["FREQUENCIES", "WHATS", "envelope_figure", "load_sweep", "plot_envelope", "read_netcdf", "trimmed_mask"]
