"""A simulation's time history as an ``xarray.Dataset``, and its files (docs/simulate.md).

One coordinate, ``time`` [s] (t = 0, dt, ..., K dt). Variables, each with a CF ``units``
attribute (internal units; ``1`` for dimensionless):

* the states by name: ``h``, ``body_speed`` (the state the paper calls u), ``alpha``, ``theta``,
  ``q``, ``eta``, ``eta_dot``; the inputs: ``delta``, ``A_D``, ``T0`` (at t_k: the input applied
  from t_k on; at the last sample, the one held into it);
* the references ``h_ref``, ``V_ref`` (the start trim's where not commanded), ``gamma_ref`` when
  commanded;
* the outputs ``V``, ``mach``, ``qbar``, ``nz``, ``gamma`` (:data:`~hsv_casadi.simulate.plant.OUTPUTS`);
* every limit of the plant as ``margin_<name>`` (>= 0 held; :mod:`hsv_casadi.simulate.plant`);
* ``step_time`` [s], the controller's wall time per sample, and ``status``, its status ("ok",
  the solver's failure words, ``held`` at the last sample, ``not-simulated`` after a stop).

Global attributes: the case, the controller's name, the maneuver (``maneuver`` its name,
``maneuver_spec`` as JSON), the plant's parameters by name (``model.p_names``: its
vehicle parameters ``mass`` ... ``m_bar`` and force scales ``k_aero``, ``k_thrust``,
``k_exhaust``), ``dt``, ``substeps``, ``valid`` ("yes" or "no"), the first violation
(``violation_time`` [s], ``violation_margin``, ``violation_value``; NaN and "" for a valid
run), the wall time and the package versions. Files: :func:`write` (``.nc``, ``.csv``,
``.npz``, ``.mat``), atomic, through the sweep's writer.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import casadi
import numpy as np

from hsv_casadi.errors import InputError
from hsv_casadi.maneuver import Maneuver
from hsv_casadi.model.vehicle import CONTROL_UNITS, CONTROLS, STATE_UNITS, STATES
from hsv_casadi.output.atomic import check_target
from hsv_casadi.simulate.plant import OUTPUTS, PlantFunctions
from hsv_casadi.sweep import dataset as sweep_dataset
from hsv_casadi.version import __version__

if TYPE_CHECKING:
    import xarray as xr

#: The status of the samples after a run stopped.
NOT_SIMULATED = "not-simulated"
#: The file formats of :func:`write`.
SUFFIXES = (".nc", ".csv", ".npz", ".mat")
#: The Dataset's name of each state (the body-axis speed is never called u on a result).
STATE_VARIABLES = tuple("body_speed" if s == "u" else s for s in STATES)
_LONG_NAMES = {"h": "altitude", "body_speed": "body-axis speed u", "alpha": "angle of attack",
               "theta": "pitch attitude", "q": "pitch rate", "eta": "elastic generalized coordinate",
               "eta_dot": "elastic generalized rate", "delta": "control-surface deflection",
               "A_D": "diffuser area ratio", "T0": "combustor total-temperature rise"}
_REFERENCE_UNITS = {"h": "ft", "V": "ft/s", "gamma": "rad"}


def _cf(unit: str) -> str:
    return "1" if unit == "-" else unit


@dataclass(frozen=True, eq=False)
class Run:
    """The arrays of one run (K + 1 samples each), as :func:`~hsv_casadi.simulate.simulate` made them."""

    maneuver: Maneuver
    times: np.ndarray
    x: np.ndarray  #: (K + 1) x 7
    u: np.ndarray  #: (K + 1) x 3
    outputs: np.ndarray  #: (K + 1) x 5, the order of OUTPUTS
    limits: np.ndarray  #: (K + 1) x len(plant.limit_names)
    references: dict[str, np.ndarray]
    step_time: np.ndarray
    status: np.ndarray
    p: np.ndarray
    p_names: tuple[str, ...]
    plant: PlantFunctions
    controller: str
    violation: tuple[float, str, float] | None
    wall_time: float
    case: str


def history(run: Run) -> xr.Dataset:
    """The Dataset of a run (see the module docstring)."""
    import xarray as xr

    dims = ("time",)
    variables: dict[str, Any] = {}
    for j, (name, unit) in enumerate(zip(STATE_VARIABLES, STATE_UNITS, strict=True)):
        variables[name] = (dims, run.x[:, j], {"units": _cf(unit), "long_name": _LONG_NAMES[name]})
    for j, (name, unit) in enumerate(zip(CONTROLS, CONTROL_UNITS, strict=True)):
        variables[name] = (dims, run.u[:, j], {"units": _cf(unit), "long_name": _LONG_NAMES[name]})
    for name, values in run.references.items():
        variables[f"{name}_ref"] = (dims, np.asarray(values, dtype=float),
                                    {"units": _REFERENCE_UNITS[name], "long_name": f"{name} reference"})
    for j, (name, (unit, long)) in enumerate(OUTPUTS.items()):
        variables[name] = (dims, run.outputs[:, j], {"units": unit, "long_name": long})
    for j, (name, unit, definition) in enumerate(zip(run.plant.limit_names, run.plant.limit_units,
                                                     run.plant.limit_definitions, strict=True)):
        variables[f"margin_{name}"] = (dims, run.limits[:, j], {"units": unit,
                                                                "long_name": f"{definition} (>= 0 where it holds)"})
    variables["step_time"] = (dims, run.step_time, {"units": "s", "long_name": "the controller's wall time per sample"})
    variables["status"] = (dims, np.asarray(run.status, dtype=str),
                           {"long_name": "the controller's status (ok, or the solver's failure words)"})
    m = run.maneuver
    t_v, name_v, value_v = run.violation if run.violation is not None else (math.nan, "", math.nan)
    attrs: dict[str, Any] = {
        "title": f"hsv_casadi simulation of {m.name} ({run.controller})",
        "Conventions": "CF-1.8",
        "case": run.case,
        "controller": run.controller,
        "maneuver": m.name,
        "maneuver_spec": json.dumps(m.describe(), sort_keys=True),
        **{name: float(v) for name, v in zip(run.p_names, run.p, strict=True)},
        "dt": float(m.dt),
        "substeps": int(m.substeps),
        "valid": "no" if run.violation is not None else "yes",
        "violation_time": float(t_v),
        "violation_margin": name_v,
        "violation_value": float(value_v),
        "wall_time": float(run.wall_time),
        "hsv_casadi_version": __version__,
        "casadi_version": casadi.CasadiMeta.version(),
        "state_units": ", ".join(f"{s} [{u}]" for s, u in zip(STATE_VARIABLES, STATE_UNITS, strict=True)),
        "control_units": ", ".join(f"{s} [{u}]" for s, u in zip(CONTROLS, CONTROL_UNITS, strict=True)),
    }
    coords = {"time": ("time", np.asarray(run.times, dtype=float), {"units": "s", "long_name": "time"})}
    return xr.Dataset(variables, coords=coords, attrs=attrs)


def violation_text(ds: xr.Dataset) -> str:
    """One line: where the run left the valid region ("" for a valid run)."""
    if ds.attrs.get("valid") != "no":
        return ""
    name, value, t = ds.attrs["violation_margin"], ds.attrs["violation_value"], ds.attrs["violation_time"]
    if name == "state":
        return f"the plant's state is not finite at t = {t:g} s"
    unit = ds[f"margin_{name}"].attrs.get("units", "")
    return f"the plant left the valid region at t = {t:g} s: {name} = {value:.6g}{' ' + unit if unit != '1' else ''}"


def check_output(path: str | Path, what: str = "--output") -> Path:
    """Refuse (bad input) a path a history cannot be written to, before any work."""
    p = check_target(path, what=what)
    if p.suffix.lower() not in SUFFIXES:
        raise InputError(f"{what} {p}: unknown suffix {p.suffix!r}; a simulation writes {', '.join(SUFFIXES)}",
                         argument="output")
    sweep_dataset.require_extra(p.suffix.lower())
    return p


def write(ds: xr.Dataset, path: str | Path) -> Path:
    """Write the history atomically; the format follows the suffix (.nc, .csv with a units row,
    .npz, .mat), as a sweep's (:func:`hsv_casadi.sweep.dataset.write`)."""
    check_output(path)
    return sweep_dataset.write(ds, path)


__all__ = ["NOT_SIMULATED", "STATE_VARIABLES", "SUFFIXES", "Run", "check_output", "history", "violation_text",
           "write"]
