"""Building a schedule from trim sweeps (docs/schedule.md).

Mach x altitude: one :func:`hsv_casadi.sweep.run_spec` over the grid. Mach x dynamic
pressure: per Mach number, the altitude of each dynamic pressure from the US 1976 atmosphere
(:meth:`~hsv_casadi.flight.FlightCondition.from_mach_dynamic_pressure`), one sweep of those
altitudes per Mach number (each Mach's altitudes differ, so the points are not a product
grid), stacked over (mach, dynamic_pressure) with the altitude as a variable.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hsv_casadi.errors import InputError
from hsv_casadi.parameters import Vehicle
from hsv_casadi.schedule.interpolation import check_method
from hsv_casadi.schedule.result import Schedule
from hsv_casadi.schedule.variables import MACH_ALTITUDE, MACH_DYNAMIC_PRESSURE, altitudes_for_dynamic_pressure
from hsv_casadi.sweep import dataset as sweep_dataset
from hsv_casadi.sweep import make_spec, run_spec

if TYPE_CHECKING:
    import xarray as xr

#: The default grid (docs/schedule.md, "Choosing the spacing"): Mach 5 to 12 by 0.25, and
#: 60,000 to 110,000 ft by 2,000 ft (or 1,000 to 2,000 psf by 100 psf).
DEFAULT_MACH = tuple(5.0 + 0.25 * i for i in range(29))
DEFAULT_ALTITUDE = tuple(60_000.0 + 2_000.0 * i for i in range(26))
DEFAULT_DYNAMIC_PRESSURE = tuple(1_000.0 + 100.0 * i for i in range(11))


def _axis(values: float | Iterable[float], name: str) -> tuple[float, ...]:
    """Node values, increasing, finite, without repeats (bad input naming ``name``)."""
    try:
        arr = np.atleast_1d(np.asarray(values, dtype=float)).ravel()
    except (TypeError, ValueError):
        raise InputError(f"{name} = {values!r}: not a number or a list of numbers", argument=name) from None
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name} = {values!r}: not finite", argument=name)
    if len(np.unique(arr)) != len(arr):
        raise InputError(f"{name}: repeated values", argument=name)
    if len(arr) < 2:
        raise InputError(f"{name}: {len(arr)} node(s); a schedule needs at least 2 per variable", argument=name)
    return tuple(float(v) for v in np.sort(arr))


def schedule(case: str | Vehicle = "chavez_schmidt_1994", *, mach: float | Iterable[float] = DEFAULT_MACH,
             altitude: float | Iterable[float] | None = None,
             dynamic_pressure: float | Iterable[float] | None = None, method: str = "linear",
             flight_path: float = 0.0, params: Mapping[str, float] | None = None,
             fix: Mapping[str, float] | None = None, objective: str | None = None, diagnosis: str = "full",
             workers: int | None = None, output: str | None = None,
             progress: Callable[[int], None] | None = None) -> Schedule:
    """Trims and Jacobians over Mach x altitude [ft] or Mach x dynamic pressure [psf], as a
    :class:`~hsv_casadi.schedule.result.Schedule` of CasADi interpolants.

    Give ``altitude`` or ``dynamic_pressure`` (neither: :data:`DEFAULT_ALTITUDE`); ``method``
    ``"linear"`` (default) or ``"bspline"`` (docs/schedule.md says why linear). The trim
    options (``flight_path`` [rad], ``params`` such as ``{"k_aero": 0.9}``, ``fix``,
    ``objective``, ``diagnosis``) are :func:`hsv_casadi.sweep`'s, one value each; ``workers``
    its local processes. ``output`` (``.nc``) writes the schedule atomically
    (:meth:`Schedule.save`). ``progress`` receives the number of points finished.
    """
    if altitude is not None and dynamic_pressure is not None:
        raise InputError("give altitude or dynamic_pressure, not both", argument="dynamic_pressure")
    variables = MACH_DYNAMIC_PRESSURE if dynamic_pressure is not None else MACH_ALTITUDE
    machs = _axis(mach, "mach")
    second = _axis(dynamic_pressure if dynamic_pressure is not None else
                   (DEFAULT_ALTITUDE if altitude is None else altitude), variables[1])
    check_method(method, (np.asarray(machs), np.asarray(second)), variables)
    for name, mapping in (("params", params), ("fix", fix)):
        for key, value in (mapping or {}).items():
            if np.size(value) != 1:
                raise InputError(f"{name}[{key!r}]: a schedule takes one value (it is over {' x '.join(variables)})",
                                 argument=name, key=key)
    if np.size(flight_path) != 1:
        raise InputError("flight_path: a schedule takes one value", argument="flight_path")
    if output is not None:
        if Path(output).suffix.lower() != ".nc":
            raise InputError(f"--output {output}: a schedule is saved as NetCDF (.nc)", argument="output")
        sweep_dataset.require_extra(".nc")
        sweep_dataset.check_output(output)
    options = {"flight_path": flight_path, "params": params, "fix": fix, "objective": objective,
               "diagnosis": diagnosis}
    if variables == MACH_ALTITUDE:
        spec = make_spec(case, mach=machs, altitude=second, **options)  # type: ignore[arg-type]
        ds = run_spec(spec, workers=workers, progress=progress)
    else:
        ds = _dynamic_pressure_sweeps(case, machs, second, options, workers, progress)
    result = Schedule.from_dataset(ds, variables, method)
    if output is not None:
        result.save(output)
    return result


def _dynamic_pressure_sweeps(case: str | Vehicle, machs: tuple[float, ...], pressures: tuple[float, ...],
                             options: Mapping[str, object], workers: int | None,
                             progress: Callable[[int], None] | None) -> xr.Dataset:
    """One sweep per Mach number at the altitudes of ``pressures``, stacked over (mach, dynamic_pressure)."""
    import xarray as xr

    columns = []
    altitudes = [altitudes_for_dynamic_pressure(m, pressures) for m in machs]  # all refused before any trim
    for m, h in zip(machs, altitudes, strict=True):
        spec = make_spec(case, mach=[m], altitude=h, **options)  # type: ignore[arg-type]
        ds = run_spec(spec, workers=workers, progress=progress).isel(mach=0)
        ds = ds.rename({"altitude": "dynamic_pressure"}).assign_coords(
            dynamic_pressure=("dynamic_pressure", np.asarray(pressures), {"units": "psf"}))
        ds["altitude"] = ("dynamic_pressure", np.asarray(h), {"units": "ft", "long_name": "altitude of the "
                                                                  "dynamic pressure at this Mach (US 1976)"})
        columns.append(ds)
    out = xr.concat(columns, dim="mach", data_vars="all", coords="different", compat="equals",
                    combine_attrs="override")
    out = out.transpose("mach", "dynamic_pressure", ...)
    description = json.loads(str(out.attrs["spec"]))
    description.update(mach=list(machs), dynamic_pressure_psf=list(pressures))
    description.pop("altitude_ft", None)
    out.attrs.pop("spec_key", None)  # the key of one Mach's sweep, not of this grid
    out.attrs.update(spec=json.dumps(description, sort_keys=True), points=int(len(machs) * len(pressures)),
                     converged=int(np.sum(np.asarray(out["status"].values, dtype=str) == "converged")))
    return out


__all__ = ["DEFAULT_ALTITUDE", "DEFAULT_DYNAMIC_PRESSURE", "DEFAULT_MACH", "schedule"]
