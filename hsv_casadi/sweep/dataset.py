"""The sweep's result as an ``xarray.Dataset`` and its files (docs/conventions.md §8).

Dimensions: ``mach``, ``altitude``, any swept parameter, then ``state``, ``control``,
``part`` (aero, thrust, exhaust) and ``eigen`` (the seven eigenvalues in the documented
order). Every variable is named without units and carries a CF-style ``units`` attribute
(internal units: ft, s, rad, R; ``1`` for dimensionless); the case, its hash, the
specification and the package versions are global attributes. Writers, each atomic
(:func:`hsv_casadi.output.atomic.write_atomic`): ``.nc`` (NetCDF4 through netCDF4-python,
the netCDF-C library in its wheel: :data:`NETCDF`), ``.npz``, ``.mat`` and ``.csv`` in long format (one row per point).
"""

from __future__ import annotations

import contextlib
import csv
import errno
import importlib.metadata
import importlib.util
import itertools
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import casadi
import numpy as np
from scipy.io import savemat

from hsv_casadi.errors import InputError
from hsv_casadi.model.vehicle import CONTROL_UNITS, CONTROLS, PARTS, STATE_UNITS, STATES
from hsv_casadi.output.atomic import check_target, write_atomic
from hsv_casadi.sweep.evaluate import DERIVATIVE_NAMES, DERIVATIVE_UNITS
from hsv_casadi.sweep.grid import COORD_UNITS, SweepSpec, case_hash
from hsv_casadi.trim.result import margin_info
from hsv_casadi.trim.status import TrimStatus
from hsv_casadi.version import __version__

if TYPE_CHECKING:
    import xarray as xr

SUFFIXES = (".nc", ".npz", ".mat", ".csv")

#: Scalar variables per point: name -> (units, long name).
SCALARS: dict[str, tuple[str, str]] = {
    "alpha": ("rad", "angle of attack"),
    "theta": ("rad", "pitch attitude"),
    "delta": ("rad", "control-surface deflection"),
    "A_D": ("1", "diffuser area ratio"),
    "T0": ("R", "combustor total-temperature rise"),
    "eta": ("1", "elastic generalized coordinate"),
    "residual": ("1", "max-norm of the scaled trim residual from f (docs/conventions.md section 4)"),
    "time_to_double": ("s", "ln 2 / largest positive real part of an eigenvalue (inf: none grows)"),
    "short_period_frequency": ("rad/s", "short-period (pitch class) pair frequency sqrt(|s1 s2|), as hsv-casadi modes"),
    "short_period_damping": ("1", "short-period damping ratio (NaN for a real pair of opposite signs)"),
    "elastic_frequency": ("rad/s", "elastic-mode pair frequency sqrt(|s1 s2|), as hsv-casadi modes"),
    "elastic_damping": ("1", "elastic-mode damping ratio"),
    "phugoid_frequency": ("rad/s", "phugoid (height class) pair frequency sqrt(|s1 s2|), as hsv-casadi modes"),
    "phugoid_damping": ("1", "phugoid damping ratio"),
}
_CF = {"-": "1", "ft*lb/ft": "ft*lbf/ft", "lb/ft": "lbf/ft"}


def _cf(unit: str) -> str:
    return _CF.get(unit, unit).replace("lb/", "lbf/").replace("(lb", "(lbf").replace("lbff", "lbf")


#: How every ``.nc`` file of the package is written and read: netCDF4-python (xarray's
#: ``netcdf4`` engine), complex values (the eigenvalues) as the compound type {r, i} that h5netcdf
#: writes and reads too. It writes a sweep's 80 variables in about a tenth of h5netcdf's time
#: (0.1 s against 0.7 s for a small sweep) and reads it in a fifth; the files are the same to both.
#: Written to the temporary file itself: netCDF-C's in-memory files list the variables in
#: alphabetical order, not in the Dataset's, and on a full disk it raises where h5py crashed.
NETCDF: dict[str, Any] = {"engine": "netcdf4", "auto_complex": True}


def require_extra(suffix: str = ".nc") -> None:
    """Refuse (one line, exit 2) a sweep when the ``sweep`` extra is missing, before any work."""
    needed = ["xarray"] + (["netCDF4"] if suffix == ".nc" else [])
    missing = [m for m in needed if importlib.util.find_spec(m) is None]
    if missing:
        raise InputError(f"sweeps need {', '.join(missing)}: pip install 'hsv-casadi[sweep]'")
    old = [f"{m} {v} (>= {'.'.join(map(str, least))} needed)" for m in needed
           if (least := _LEAST[m]) > _release(v := _version(m))]
    if old:
        raise InputError(f"sweeps need newer {', '.join(old)}: pip install -U 'hsv-casadi[sweep]'")


#: The oldest versions the .nc files need: netCDF4's complex values (auto_complex), and
#: xarray's netcdf4 engine taking them.
_LEAST = {"xarray": (2025, 10, 1), "netCDF4": (1, 7)}


def _version(module: str) -> str:
    try:
        return importlib.metadata.version(module)
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - importable, not installed
        return "0"


def _release(version: str) -> tuple[int, ...]:
    """The leading numbers of a version string ("2025.10.1rc1" -> (2025, 10, 1))."""
    out = []
    for part in version.split("."):
        digits = "".join(itertools.takewhile(str.isdigit, part))
        if not digits:
            break
        out.append(int(digits))
        if len(digits) < len(part):
            break
    return tuple(out)


def build(spec: SweepSpec, data: dict[str, np.ndarray], *, complete: bool = True) -> xr.Dataset:
    """The Dataset of a merged sweep (:func:`hsv_casadi.sweep.runner.merge`)."""
    import xarray as xr

    dims = spec.dims()
    shape = spec.shape
    axes = spec.axes()
    coords: dict[str, Any] = {}
    for d in dims:
        coords[d] = (d, np.asarray(axes[d], dtype=float), {"units": COORD_UNITS[d]})
    for name, values in axes.items():
        if name not in dims:
            coords[name] = ((), float(values[0]), {"units": COORD_UNITS[name]})
    coords["state"] = ("state", np.array(STATES), {"units": ", ".join(STATE_UNITS)})
    coords["control"] = ("control", np.array(CONTROLS), {"units": ", ".join(CONTROL_UNITS)})
    coords["part"] = ("part", np.array(PARTS))
    coords["eigen"] = ("eigen", np.arange(7))

    def grid(v: np.ndarray) -> np.ndarray:
        return np.asarray(v).reshape(*shape, *np.shape(v)[1:])

    variables: dict[str, Any] = {}
    for name, (unit, long) in SCALARS.items():
        if name in axes:  # fixed mode: the operating point is a coordinate
            continue
        variables[name] = (dims, grid(data[name]), {"units": unit, "long_name": long})
    variables["status"] = (dims, grid(np.asarray(data["status"], dtype=str)),
                           {"long_name": "converged, or the failure kind (trim); valid or invalid (fixed)"})
    variables["reason"] = (dims, grid(np.asarray(data["reason"], dtype=str)), {"long_name": "the physical reason"})
    variables["method"] = (dims, grid(np.asarray(data["method"], dtype=str)),
                           {"long_name": "how the point was settled"})
    for key in data:
        if key.startswith("margin_"):
            name = key[len("margin_"):]
            definition, unit = margin_info(name)
            variables[key] = (dims, grid(data[key]), {"units": "1" if unit == "-" else unit,
                                                      "long_name": f"{definition} (>= 0 where it holds)"})
    variables["A"] = ((*dims, "state", "state_in"), grid(data["A"]),
                      {"units": "mixed: A[i, j] in (unit of d state_i/dt)/(unit of state_j)",
                       "long_name": "df/dx, exact (rows: state derivatives, columns: state_in)"})
    variables["B"] = ((*dims, "state", "control"), grid(data["B"]),
                      {"units": "mixed: B[i, j] in (unit of d state_i/dt)/(unit of control_j)",
                       "long_name": "df/du, exact"})
    variables["eigenvalues"] = ((*dims, "eigen"), grid(data["eigenvalues"]),
                                {"units": "rad/s", "long_name": "eigenvalues of A, decreasing real then imaginary "
                                 "part (docs/conventions.md section 6)"})
    deriv = grid(data["derivatives"])
    for j, (name, unit) in enumerate(zip(DERIVATIVE_NAMES, DERIVATIVE_UNITS, strict=True)):
        variables[name] = ((*dims, "part"), deriv[..., j, :],
                           {"units": _cf(unit), "long_name": f"{name} by part (Table 5 layout, internal units)"})
    coords["state_in"] = ("state_in", np.array(STATES))
    status = np.asarray(data["status"], dtype=str)
    attrs = {
        "title": f"hsv_casadi {spec.mode} sweep of {spec.case}",
        "Conventions": "CF-1.8",
        "case": spec.case,
        "case_hash": case_hash(spec.vehicle),
        "spec": json.dumps(spec.description(), sort_keys=True),
        "spec_key": spec.key(),
        "hsv_casadi_version": __version__,
        "casadi_version": casadi.CasadiMeta.version(),
        "points": int(spec.size),
        "converged": int(np.sum(status == (TrimStatus.CONVERGED if spec.mode == "trim" else TrimStatus.VALID))),
        "complete": "yes" if complete else "no",
        "state_units": ", ".join(f"{s} [{u}]" for s, u in zip(STATES, STATE_UNITS, strict=True)),
        "control_units": ", ".join(f"{s} [{u}]" for s, u in zip(CONTROLS, CONTROL_UNITS, strict=True)),
    }
    return xr.Dataset(variables, coords=coords, attrs=attrs)


def check_output(path: str) -> Path:
    """Refuse (bad input) an output path the sweep cannot write, before any work."""
    p = check_target(path, what="--output")
    if p.suffix.lower() not in SUFFIXES:
        raise InputError(f"--output {p}: unknown suffix {p.suffix!r}; a sweep writes {', '.join(SUFFIXES)}")
    return p


def flat_columns(ds: xr.Dataset) -> dict[str, np.ndarray]:
    """One column per scalar, per matrix entry (``A_alpha_q``), per eigenvalue (real, imag) and
    per derivative part (``X_alpha_aero``): the long format, one row per point. The grid's
    coordinates come first, the single-valued ones (a fixed T0, flight path) as constant columns."""
    dims = [d for d in ds.status.dims]
    stacked = ds.stack(point=dims)
    cols: dict[str, np.ndarray] = {}
    n = stacked.sizes["point"]
    for d in dims:
        cols[d] = stacked[d].values
    for name, coord in ds.coords.items():
        if coord.ndim == 0 and coord.dtype.kind == "f":
            cols[str(name)] = np.full(n, float(coord))
    for name, var in stacked.data_vars.items():
        values = var.transpose("point", ...).values
        if values.ndim == 1:
            cols[str(name)] = values
        elif name in ("A", "B"):
            rows, cols_names = var.dims[0], var.dims[1]
            for i, a in enumerate(ds[rows].values):
                for j, b in enumerate(ds[cols_names].values):
                    cols[f"{name}_{a}_{b}"] = values[:, i, j]
        elif name == "eigenvalues":
            for i in range(values.shape[1]):
                cols[f"eigenvalue_{i}_real"] = values[:, i].real
                cols[f"eigenvalue_{i}_imag"] = values[:, i].imag
        else:  # derivatives by part
            for j, part in enumerate(ds["part"].values):
                cols[f"{name}_{part}"] = values[:, j]
    return cols


def column_units(ds: xr.Dataset, names: list[str]) -> list[str]:
    """The unit of each long-format column (the units row of a sweep's CSV); '' for text."""
    out = []
    for name in names:
        if name in ds.variables:
            out.append(str(ds[name].attrs.get("units", "")))
            continue
        base = name.split("_")[0] if name.startswith(("A_", "B_")) else name.rsplit("_", 1)[0]
        if name.startswith("eigenvalue_"):
            base = "eigenvalues"
        unit = str(ds[base].attrs.get("units", "")) if base in ds.variables else ""
        if base in ("A", "B"):
            unit = _entry_unit(ds, base, name)
        out.append(unit)
    return out


def _entry_unit(ds: xr.Dataset, base: str, name: str) -> str:
    """The unit of one entry A_<row>_<col> or B_<row>_<col>: (unit of d row/dt) / (unit of col)."""
    rest = name[len(base) + 1:]
    units = dict(zip((*STATES, *CONTROLS), (*STATE_UNITS, *CONTROL_UNITS), strict=True))
    for row in sorted(STATES, key=len, reverse=True):
        if rest.startswith(row + "_") and rest[len(row) + 1:] in units:
            col = rest[len(row) + 1:]
            num = {"ft": "ft/s", "ft/s": "ft/s^2", "rad": "rad/s", "rad/s": "rad/s^2", "-": "1/s",
                   "1/s": "1/s^2"}[units[row]]
            return f"({num})/({units[col]})" if units[col] not in ("-",) else num
    return str(ds[base].attrs.get("units", ""))


def _local_write_lock() -> contextlib.AbstractContextManager[object]:
    """xarray takes its write lock from Dask's current scheduler: with a ``distributed`` client
    alive in the process (a sweep on a cluster, or one whose scheduler went away) that is a lock
    on the cluster, and writing a local file then needs the cluster. Writing here is local: Dask's
    synchronous scheduler for the write (nothing to do without Dask)."""
    if importlib.util.find_spec("dask") is None:
        return contextlib.nullcontext()
    import dask  # the distributed extra

    return dask.config.set(scheduler="synchronous")


def _netcdf_os_error(exc: Exception, tmp: Path, ds: xr.Dataset) -> OSError:
    """netCDF-C's failure to write ``tmp`` as the OSError it is: "NetCDF: HDF error" (or a
    "Permission denied" at creation) where the disk filled up is ENOSPC, else EIO naming it."""
    try:
        st = os.statvfs(tmp.parent)
        full = st.f_bavail * st.f_frsize < ds.nbytes + (1 << 16)
    except OSError:
        full = False
    if full:
        return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    return OSError(errno.EIO, str(exc) if "NetCDF" in str(exc) else f"NetCDF: {exc}")


def write(ds: xr.Dataset, path: str | Path) -> Path:
    """Write the Dataset atomically; the format follows the suffix."""
    p = check_output(str(path))
    suffix = p.suffix.lower()

    def dump(tmp: Path) -> None:
        if suffix == ".nc":
            with _local_write_lock():
                try:
                    ds.to_netcdf(tmp, **NETCDF)
                except (RuntimeError, PermissionError) as exc:
                    raise _netcdf_os_error(exc, tmp, ds) from exc
        elif suffix == ".csv":
            cols = flat_columns(ds)
            with open(tmp, "w", newline="") as fh:
                w = csv.writer(fh, lineterminator="\n")
                w.writerow(list(cols))
                w.writerow(column_units(ds, list(cols)))  # the second header row: every column's unit
                w.writerows(zip(*(c.tolist() for c in cols.values()), strict=True))
        else:
            arrays: dict[str, Any] = {str(name): np.asarray(v.values) for name, v in ds.variables.items()}
            arrays["units"] = np.array([f"{k}: {v.attrs.get('units', '')}" for k, v in ds.variables.items()])
            for k, v in ds.attrs.items():
                arrays[f"attr_{k}"] = np.asarray(v)
            if suffix == ".npz":
                with open(tmp, "wb") as fh:
                    np.savez(fh, **arrays)
            else:
                savemat(tmp, {k: (v.astype(object) if v.dtype.kind == "U" and v.ndim else v)
                              for k, v in arrays.items()})

    return write_atomic(p, dump, what="--output")


__all__ = ["SCALARS", "SUFFIXES", "build", "check_output", "flat_columns", "same_result", "write"]


def same_result(a: xr.Dataset, b: xr.Dataset, rtol: float = 1e-9, atol: float = 1e-12) -> list[str]:
    """The variables in which two sweeps differ (docs/conventions.md §5); empty when they are the
    same result. Strings must be equal, numbers within ``rtol`` relative or ``atol`` absolute
    (NaN equal to NaN); ``method`` (how a point was settled) is excluded, as timings are."""
    diff = []
    names = {str(n) for n in (*a.data_vars, *b.data_vars)} - {"method"}
    for name in sorted(names):
        if name not in a or name not in b:
            diff.append(name)
            continue
        x, y = np.asarray(a[name].values), np.asarray(b[name].values)
        if x.shape != y.shape:
            diff.append(name)
        elif x.dtype.kind in "OUS" or y.dtype.kind in "OUS":
            if not np.array_equal(x.astype(str), y.astype(str)):
                diff.append(name)
        elif not np.allclose(x, y, rtol=rtol, atol=atol, equal_nan=True):
            diff.append(name)
    for name in sorted({str(n) for n in (*a.coords, *b.coords)} - {"state", "state_in", "control", "part", "eigen"}):
        # the grid's coordinates: mach, altitude, any swept or fixed axis
        if name not in a.coords or name not in b.coords or \
                not np.array_equal(np.asarray(a[name].values), np.asarray(b[name].values)):
            diff.append(name)
    return diff
