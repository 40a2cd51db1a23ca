"""Sweep grids: ranges with units, the sweep specification and its points.

A range is ``start:stop:step`` (stop included when it falls on the grid, to 1e-9 of a step)
or a comma list; every value may carry a unit suffix as everywhere on the command line
(docs/conventions.md §3): ``--altitude 60kft:110kft:2kft``, ``--flight-path 0deg,2deg``.

:class:`SweepSpec` is everything that defines a sweep's answer (the case, the grid, the trim
specification or the fixed operating point); its :meth:`~SweepSpec.key` names its
checkpoints. The grid's points are enumerated in C order over :meth:`SweepSpec.dims`.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hsv_casadi.atmosphere import check_altitude
from hsv_casadi.errors import Arg, InputError
from hsv_casadi.model.limits import variable_bounds
from hsv_casadi.names import FORCE_SCALES, SWEEP_OBJECTIVES, VEHICLE_PARAMETERS
from hsv_casadi.parameters import Vehicle, case_hash, vehicle_with
from hsv_casadi.units import parse_quantity

#: The force scales a sweep may vary (the end of the model's p; the vehicle parameters are in p too).
P_PARAMETERS = FORCE_SCALES
#: Vehicle parameters a sweep may vary: name -> (dataclass field path, dimension, default unit).
#: Fixed-mode operating-point axes: name -> (dimension, default unit).
POINT_AXES: dict[str, tuple[str | None, str]] = {
    "alpha": ("angle", "deg"), "delta": ("angle", "deg"), "A_D": (None, "-"), "T0": ("temperature", "R"),
    "eta": (None, "-"),
}
#: Internal unit of every coordinate a sweep can have.
COORD_UNITS: dict[str, str] = {
    "mach": "1", "altitude": "ft", "flight_path": "rad", "alpha": "rad", "delta": "rad", "A_D": "1", "T0": "R",
    "eta": "1", "k_aero": "1", "k_thrust": "1", "k_exhaust": "1",
    **{k: ("1" if v[2] == "-" else v[2]) for k, v in VEHICLE_PARAMETERS.items()},
}
MAX_POINTS = 5_000_000
#: What a trim sweep may fix (one of them; the level trim's unknowns) and its objectives.
FIXABLE = ("alpha", "delta", "A_D", "T0", "eta")
OBJECTIVES = SWEEP_OBJECTIVES
#: The operating point's entries, as a message names them all.
_POINT = tuple(Arg("point", name, form="bare") for name in POINT_AXES)


def _value(text: str, dimension: str | None, unit: str, what: str) -> float:
    text = text.strip()
    if dimension is None:
        try:
            value = float(text)
        except ValueError:
            raise InputError(f"{what}: cannot read {text!r} as a number") from None
        if not math.isfinite(value):
            raise InputError(f"{what}: {text!r} is not a finite number")
        return value
    return parse_quantity(text, dimension, unit, what=what)


def parse_range(text: str, dimension: str | None, unit: str, *, what: str) -> tuple[float, ...]:
    """``start:stop:step`` (stop included) or ``a,b,c``, each value with an optional unit; internal units."""
    text = str(text).strip()
    if not text:
        raise InputError(f"{what}: empty range")
    if ":" in text:
        parts = text.split(":")
        if len(parts) != 3:
            raise InputError(f"{what} {text!r}: a range is start:stop:step")
        start, stop, step = (_value(p, dimension, unit, what) for p in parts)
        if not step > 0:
            raise InputError(f"{what} {text!r}: the step must be positive")
        if stop < start:
            raise InputError(f"{what} {text!r}: stop is below start")
        steps = (stop - start) / step  # inf for a step too small to count
        n = math.floor(steps + 1e-9) + 1 if steps < MAX_POINTS else MAX_POINTS + 1
        if n > MAX_POINTS:
            raise InputError(f"{what} {text!r}: {steps + 1:.3g} values is too many (at most {MAX_POINTS})")
        values = tuple(float(start + i * step) for i in range(n))
    else:
        values = tuple(_value(p, dimension, unit, what) for p in text.split(","))
    if len(set(values)) != len(values):
        raise InputError(f"{what} {text!r}: repeated values")
    return values


def _with_units(axes: Mapping[str, tuple[float, ...]]) -> dict[str, list[float]]:
    """Axes as JSON with the internal unit in each name (``T0_R``, ``alpha_rad``, ``A_D``)."""
    return {(k if COORD_UNITS[k] == "1" else f"{k}_{COORD_UNITS[k]}"): list(v) for k, v in axes.items()}


@dataclass(frozen=True)
class SweepSpec:
    """A sweep, internal units. ``mode`` is ``trim`` or ``fixed``.

    trim: ``fix`` holds at most one of alpha, delta, A_D, T0, eta (:data:`FIXABLE`) with its
    value or values (then a dimension of the grid): the square trim; with none fixed the
    ``objective`` (``min-control`` or ``min-fuel``) chooses. fixed: ``point`` holds the
    operating-point axes (alpha, delta, A_D, T0, eta); each is one value or several (then a
    dimension). A fixed or operating-point axis is a coordinate of the result, not a variable.
    """

    vehicle: Vehicle
    case: str
    mach: tuple[float, ...]
    altitude: tuple[float, ...]
    flight_path: tuple[float, ...] = (0.0,)
    params: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    mode: str = "trim"
    fix: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    objective: str = "min-control"
    point: Mapping[str, tuple[float, ...]] = field(default_factory=dict)
    chunk: int = 500
    #: ``full``: every point the batched path leaves goes to ``hsv.trim`` (IPOPT and the
    #: physical diagnosis, the same status and reason as a single trim); ``quick``: those
    #: points are recorded as ``untrimmed`` without IPOPT (fast maps of the trimmable region)
    diagnosis: str = "full"

    def __post_init__(self) -> None:
        if self.mode not in ("trim", "fixed"):
            raise InputError(f"mode {self.mode!r}: use trim or fixed", argument="mode")
        for name in self.params:
            if name not in P_PARAMETERS and name not in VEHICLE_PARAMETERS:
                raise InputError(f"{{0}}: unknown; use {', '.join((*P_PARAMETERS, *VEHICLE_PARAMETERS))}",
                                 Arg("params", name))
        if self.mode == "trim" and self.point:
            raise InputError("the operating point ({0}, {1}, {2}, {3}, {4}) is for {5}; {6} solves for it",
                             *_POINT, Arg("mode", value="fixed"), Arg("mode", value="trim"), argument="point", key=None)
        if self.mode == "fixed" and self.fix:
            raise InputError("{0} is for {1}; in {2} the operating point ({3}, {4}, {5}, {6}, {7}) sets it",
                             Arg("fix", next(iter(self.fix)), form="entry"), Arg("mode", value="trim"),
                             Arg("mode", value="fixed"), *_POINT)
        if self.diagnosis not in ("full", "quick"):
            raise InputError("{0}: use 'full' or 'quick'", Arg("diagnosis", value=self.diagnosis))
        if self.objective not in OBJECTIVES:
            raise InputError(f"{{0}}: use {' or '.join(OBJECTIVES)}", Arg("objective", value=self.objective))
        for name in self.fix:
            if name not in FIXABLE:
                raise InputError(f"{{0}}: a sweep's level trim fixes one of {', '.join(FIXABLE)}"
                                 + ("; h and u are the grid's altitude and Mach number" if name in ("h", "u") else ""),
                                 Arg("fix", name, form="entry"))
        if len(self.fix) > 1:
            raise InputError(f"fix: {' and '.join(self.fix)} both fixed, but a level trim has one degree of "
                             "freedom (five unknowns, four force conditions); fix one of them", argument="fix")
        object.__setattr__(self, "params", dict(self.params))
        object.__setattr__(self, "point", {k: tuple(float(x) for x in np.atleast_1d(v)) for k, v in self.point.items()})
        object.__setattr__(self, "fix", {k: tuple(float(x) for x in np.atleast_1d(v)) for k, v in self.fix.items()})
        for name in ("mach", "altitude", "flight_path"):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))
        for m in self.mach:
            if not 1.0 <= m <= 30.0:
                raise InputError(f"--mach {m:g}: a sweep covers hypersonic Mach numbers in [1, 30]",
                                 argument="mach")
        for h in self.altitude:
            check_altitude(h)
        for g in self.flight_path:
            if not abs(g) < math.pi / 2:
                raise InputError(f"--flight-path {math.degrees(g):g} deg: must be within (-90, 90) deg",
                                 argument="flight_path")
        for name, values in self.params.items():
            if not all(math.isfinite(float(v)) and float(v) > 0.0 for v in values):
                raise InputError(f"{{0}} = {', '.join(f'{float(v):g}' for v in values)}: "
                                 f"{'a force scale factor' if name in P_PARAMETERS else 'a vehicle parameter'} "
                                 "must be positive and finite", Arg("params", name))
        limits = {"alpha": (-math.pi / 2, math.pi / 2, False), "delta": (-math.pi / 2, math.pi / 2, False),
                  "A_D": (0.0, 1.0, False), "T0": (0.0, math.inf, True), "eta": (-math.inf, math.inf, False)}
        for name, values in self.point.items():  # fixed values: the trim limits, below
            if name not in limits:
                raise InputError("{0}: unknown; the operating point is alpha, delta, A_D, T0, eta", Arg("point", name))
            lo, hi, closed = limits[name]
            if not values:
                raise InputError("{0}: no value", Arg("point", name))
            for v in values:
                inside = (lo <= v < hi) if closed else (lo < v < hi)
                if not (math.isfinite(v) and inside):
                    shown = f"{math.degrees(v):g} deg" if name in ("alpha", "delta") else f"{v:g}"
                    raise InputError(f"{{0}} = {shown}: outside its range "
                                     + {"alpha": "(-90, 90) deg", "delta": "(-90, 90) deg", "A_D": "(0, 1)",
                                        "T0": "[0, inf) R", "eta": "(finite)"}[name], Arg("point", name))
        bounds = variable_bounds(self.vehicle.limits, atmosphere=True)
        for name, values in self.fix.items():
            lo, hi = bounds[name]
            if not values:
                raise InputError("{0}: no value", Arg("fix", name))
            for v in values:
                if not lo <= v <= hi:
                    angle = name in ("alpha", "delta")
                    unit = " deg" if angle else (" R" if name == "T0" else "")
                    conv = math.degrees if angle else float
                    raise InputError(f"{{0}} = {conv(v):g}{unit} is outside the trim limits "
                                     f"[{conv(lo):g}, {conv(hi):g}]{unit}", Arg("fix", name))
        if self.size > MAX_POINTS:
            raise InputError(f"the grid has {self.size} points; at most {MAX_POINTS}")
        if not self.chunk >= 1:
            raise InputError("chunk must be positive", argument="chunk")

    @property
    def fixed(self) -> str | None:
        """The name of the unknown a trim sweep holds (its values an axis), or None (an objective)."""
        return next(iter(self.fix), None)

    # -- the grid -----------------------------------------------------------------------
    def point_values(self) -> dict[str, tuple[float, ...]]:
        """The fixed-mode operating-point axes with the case's nominal values where not given."""
        nom = self.vehicle.nominal
        base: dict[str, tuple[float, ...]] = {
            "alpha": (nom.alpha,), "delta": (nom.controls.delta,), "A_D": (nom.controls.A_D,),
            "T0": (nom.controls.T0,), "eta": (nom.eta,)}
        base.update(self.point)
        return base

    def axes(self) -> dict[str, tuple[float, ...]]:
        """Every axis, dimensions and single values: mach, altitude, flight_path, the parameters,
        then (fixed mode) the operating-point axes; vehicle parameters first so that the points
        of one vehicle are contiguous."""
        out: dict[str, tuple[float, ...]] = {}
        for name in VEHICLE_PARAMETERS:
            if name in self.params:
                out[name] = self.params[name]
        out["mach"] = self.mach
        out["altitude"] = self.altitude
        out["flight_path"] = self.flight_path
        for name in P_PARAMETERS:
            if name in self.params:
                out[name] = self.params[name]
        if self.mode == "fixed":
            out.update(self.point_values())
        else:
            out.update(self.fix)
        return out

    def dims(self) -> tuple[str, ...]:
        """The dimensions of the result: mach, altitude and every axis with more than one value."""
        return tuple(k for k, v in self.axes().items() if len(v) > 1 or k in ("mach", "altitude"))

    @property
    def shape(self) -> tuple[int, ...]:
        ax = self.axes()
        return tuple(len(ax[d]) for d in self.dims())

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def columns(self, index: np.ndarray) -> dict[str, np.ndarray]:
        """The value of every axis at flat point indices (C order over :meth:`dims`)."""
        ax = self.axes()
        dims = self.dims()
        subs = np.unravel_index(np.asarray(index, dtype=np.int64), self.shape) if len(index) else \
            tuple(np.zeros(0, dtype=np.int64) for _ in dims)
        out = {}
        for name, values in ax.items():
            arr = np.asarray(values, dtype=float)
            out[name] = arr[subs[dims.index(name)]] if name in dims else np.full(len(index), arr[0])
        return out

    def grid_coordinates(self, index: np.ndarray) -> np.ndarray:
        """Normalised grid coordinates (each dimension's index over its length), for neighbours."""
        subs = np.unravel_index(np.asarray(index, dtype=np.int64), self.shape)
        return np.column_stack([s / max(n - 1, 1) for s, n in zip(subs, self.shape, strict=True)]) if len(index) else \
            np.zeros((0, len(self.shape)))

    def chunks(self) -> list[tuple[int, int]]:
        """[start, stop) of each chunk of flat indices: a fixed size, never across two vehicles."""
        per_vehicle = self.size // self.n_vehicles
        out = []
        for v in range(self.n_vehicles):
            base = v * per_vehicle
            for s in range(0, per_vehicle, self.chunk):
                out.append((base + s, base + min(per_vehicle, s + self.chunk)))
        return out

    @property
    def n_vehicles(self) -> int:
        return int(np.prod([len(v) for k, v in self.params.items() if k in VEHICLE_PARAMETERS] or [1]))

    def vehicle_at(self, values: Mapping[str, float]) -> Vehicle:
        """The case's vehicle with the swept vehicle parameters set (internal units)."""
        return vehicle_with(self.vehicle, dict(values))

    # -- identity -----------------------------------------------------------------------
    def description(self) -> dict[str, Any]:
        """The specification as plain JSON (internal units), stored in the output's attributes."""
        return {
            "case": self.case, "mode": self.mode, "mach": list(self.mach), "altitude_ft": list(self.altitude),
            "flight_path_rad": list(self.flight_path), "params": {k: list(v) for k, v in self.params.items()},
            "fix": _with_units(self.fix), "objective": None if self.fix or self.mode == "fixed" else self.objective,
            "point": _with_units(self.point), "chunk": self.chunk,
            "diagnosis": self.diagnosis,
        }

    def key(self) -> str:
        """A hash of the specification and the case's contents (names the checkpoints)."""
        h = hashlib.sha256(json.dumps(self.description(), sort_keys=True).encode())
        h.update(case_hash(self.vehicle).encode())
        return h.hexdigest()[:16]


__all__ = [
    "COORD_UNITS",
    "FIXABLE",
    "OBJECTIVES",
    "POINT_AXES",
    "P_PARAMETERS",
    "VEHICLE_PARAMETERS",
    "SweepSpec",
    "case_hash",
    "parse_range",
]
