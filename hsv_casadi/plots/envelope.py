"""Maps of a sweep over Mach x altitude (matplotlib, the optional ``plot`` extra).

:func:`plot_envelope` draws a filled map of one variable of a sweep's Dataset; every
untrimmable area is hatched and labelled with its failure kind (the ``status`` of
:func:`hsv_casadi.trim` there). Other dimensions than Mach and altitude are shown at their
first value (the title says which).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from hsv_casadi.errors import InputError
from hsv_casadi.trim.status import TrimStatus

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
_HATCHES = ("//", "\\\\", "xx", "..", "++", "oo", "--", "||", "**")


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise InputError("plotting needs matplotlib: pip install 'hsv-casadi[plot]'") from None
    return plt


def plot_envelope(source: Any, what: str, output: str | Path) -> Path:
    """Draw ``what`` of a sweep (a Dataset or the path of its .nc file) to ``output`` (atomic)."""
    import xarray as xr

    from hsv_casadi.output.atomic import check_target, write_atomic

    out = check_target(output, what="--output")
    if out.suffix.lower() not in (".png", ".pdf", ".svg"):
        raise InputError(f"--output {out}: a plot is .png, .pdf or .svg")
    if isinstance(source, (str, Path)):
        if not Path(source).is_file():
            raise InputError(f"{source}: no such file")
        try:
            ds = xr.open_dataset(source, engine="h5netcdf").load()
        except (OSError, ValueError) as exc:
            raise InputError(f"{source}: not a sweep NetCDF file ({exc})") from None
    else:
        ds = source
    if "status" not in ds or not {"mach", "altitude"} <= set(ds.status.dims):
        raise InputError(f"{source}: not a sweep over mach and altitude")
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
    status = sel.status.transpose("altitude", "mach").values.astype(str)
    mach = sel.mach.values
    alt_kft = sel.altitude.values / 1e3
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 5.5))
    good = (TrimStatus.CONVERGED if "converged" in ds.attrs.get("title", "") or np.any(status == TrimStatus.CONVERGED)
            else TrimStatus.VALID)
    if var == "status":
        ok = (status == good) | (status == TrimStatus.VALID)
        ax.contourf(mach, alt_kft, ok.astype(float), levels=[0.5, 1.5], colors=["#9fd89f"])
        title = ("trimmable region (green)" if good == TrimStatus.CONVERGED
                 else "region inside every validity limit (green)")
    else:
        values = sel[var].transpose("altitude", "mach", ...).values * factor
        values = np.where(np.isfinite(values), values, np.nan)
        mesh = ax.pcolormesh(mach, alt_kft, values, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=label)
        title = label
    kinds = [k for k in np.unique(status) if k not in (good, TrimStatus.VALID, TrimStatus.CONVERGED)]
    from matplotlib.patches import Patch

    handles = []
    big = max(4, status.size // 100)  # regions labelled in place; every kind is in the legend
    for i, kind in enumerate(kinds):
        n_kind = int(np.sum(status == kind))
        handles.append(Patch(facecolor="white", edgecolor="k", hatch=_HATCHES[i % len(_HATCHES)],
                             label=f"{kind} ({n_kind})"))
        mask = (status == kind).astype(float)
        ax.contourf(mach, alt_kft, mask, levels=[0.5, 1.5], colors="none", hatches=[_HATCHES[i % len(_HATCHES)]])
        ax.contour(mach, alt_kft, mask, levels=[0.5], colors="k", linewidths=0.6)
        from scipy.ndimage import label as regions

        labelled, n_regions = regions(mask > 0.5)
        for r in range(1, n_regions + 1):
            jj, ii = np.nonzero(labelled == r)
            if ii.size < big:
                continue
            # the region's point nearest its centroid (inside the region, even for an L shape)
            k = int(np.argmin((ii - ii.mean()) ** 2 + (jj - jj.mean()) ** 2))
            ax.text(float(mach[ii[k]]), float(alt_kft[jj[k]]), kind, ha="center", va="center", fontsize=8,
                    bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})
    if handles:
        ax.legend(handles=handles, loc="upper right", fontsize=8, title="no trim (points)", title_fontsize=8,
                  framealpha=0.9)
    ax.set_xlabel("Mach [-]")
    ax.set_ylabel("altitude [kft]")
    ax.set_title(f"{ds.attrs.get('case', '')}: {title}" + (f" ({note})" if note else ""), fontsize=10)

    def dump(tmp: Path) -> None:
        fig.savefig(tmp, dpi=120, format=out.suffix.lower().lstrip("."))

    try:
        return write_atomic(out, dump, what="--output")
    finally:
        plt.close(fig)


__all__ = ["WHATS", "plot_envelope"]
