"""A maneuver: where it starts, what it commands, how long and at what sample time.

A :class:`Maneuver` starts from the trim at Mach ``mach`` and ``altitude`` (or ``dynamic_pressure``,
the US 1976 altitude of that q-bar at that Mach), optionally with a flight-path angle, a trim
objective and a perturbation of the trimmed state, and commands reference signals
(:mod:`hsv_casadi.maneuver.signals`) for the altitude ``h``, the flight speed ``V`` and the
flight-path angle ``gamma`` over ``duration`` [s], sampled every ``dt`` [s] (the plant integrates
each sample by ``substeps`` RK4 steps). A signal not commanded is held at the start trim's
value. Internal units throughout (ft, s, rad).

The references are checked against the case's limits when the maneuver is made: the altitude
within the atmosphere's range (the model's altitude floor and ceiling), the Mach number
V / a(h) within the model's range (supersonic, at most ``MACH_MAX``), |gamma| below 90 deg.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from hsv_casadi.atmosphere import H_MAX_FT, H_MIN_FT, us1976
from hsv_casadi.case_file import DEFAULT_CASE
from hsv_casadi.errors import InputError
from hsv_casadi.flight import MACH_MAX, FlightCondition
from hsv_casadi.maneuver.signals import SIGNALS, ConstantDynamicPressure, Reference, Signal
from hsv_casadi.model.vehicle import STATES
from hsv_casadi.names import STEP_SHAPES, TRIM_OBJECTIVES
from hsv_casadi.parameters import Vehicle
from hsv_casadi.trim import TrimSpec, steady_spec
from hsv_casadi.units import from_internal

#: The trim objectives a maneuver may ask for (as steady_spec takes them).
OBJECTIVES = TRIM_OBJECTIVES


@dataclass(frozen=True)
class Maneuver:
    """A maneuver from a trim (see the module docstring); internal units."""

    name: str
    mach: float
    altitude: float | None = None  #: [ft]
    dynamic_pressure: float | None = None  #: [psf], instead of the altitude
    references: tuple[Reference, ...] = ()
    duration: float = 60.0  #: [s]
    dt: float = 0.02  #: the sample time [s]
    substeps: int = 4  #: RK4 steps of the plant per sample
    case: str = DEFAULT_CASE  #: the vehicle's case file (name or path)
    flight_path: float = 0.0  #: the start trim's flight-path angle [rad]
    objective: str | None = None  #: the start trim's objective (None: steady_spec's default)
    perturbation: tuple[tuple[str, float], ...] = field(default=())  #: (state, change) added to the trim
    description: str = ""

    def __post_init__(self) -> None:
        if (self.altitude is None) == (self.dynamic_pressure is None):
            raise InputError("a maneuver starts at mach with altitude or with dynamic_pressure (one of them)",
                             argument="altitude")
        for name in ("duration", "dt"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise InputError(f"{name} = {value!r} s: a positive finite number of seconds", argument=name)
        if not (isinstance(self.substeps, int) and not isinstance(self.substeps, bool) and self.substeps >= 1):
            raise InputError(f"substeps = {self.substeps!r}: a whole number >= 1", argument="substeps")
        if self.samples < 1:
            raise InputError(f"duration = {self.duration:g} s is shorter than one sample (dt = {self.dt:g} s)",
                             argument="duration")
        if self.objective is not None and self.objective not in OBJECTIVES:
            raise InputError(f"objective = {self.objective!r}: use {', '.join(OBJECTIVES)}", argument="objective")
        seen: set[str] = set()
        for ref in self.references:
            if ref.name in seen:
                raise InputError(f"reference {ref.name} given twice", argument=ref.name)
            seen.add(ref.name)
        names = [name for name, _ in self.perturbation]
        for name, value in self.perturbation:
            if names.count(name) > 1:
                raise InputError(f"perturbation {name} given twice; give it once", argument="perturbation", key=name)
            if name not in STATES:
                raise InputError(f"perturbation {name!r}: not a state; the states are {', '.join(STATES)}",
                                 argument="perturbation", key=name)
            if not math.isfinite(value):
                raise InputError(f"perturbation {name} = {value!r}: not a finite number", argument="perturbation",
                                 key=name)
        condition = self.condition()  # the start is in the atmosphere and the Mach range
        for ref in self.references:
            if isinstance(ref, Signal):
                start = {"h": condition.altitude, "V": condition.velocity, "gamma": self.flight_path}[ref.name]
                if not math.isclose(ref.initial, start, rel_tol=1e-9, abs_tol=1e-9):
                    raise InputError(f"reference {ref.name} starts at {ref.initial!r}, not at the start trim's "
                                     f"{start!r}", argument=ref.name)
            elif abs(ref.initial - condition.altitude) > 1.0:  # the constant-q altitude: its table is within 0.2 ft
                raise InputError(f"reference h: {ref.dynamic_pressure:g} psf at the V reference's start is "
                                 f"{ref.initial:.0f} ft, not the start's {condition.altitude:.0f} ft", argument="h")
        self._check_limits()

    # -- the start ---------------------------------------------------------------------------

    def condition(self) -> FlightCondition:
        """The start's flight condition (level speed V = M a(h), US 1976 atmosphere)."""
        if self.altitude is not None:
            return FlightCondition.from_mach_altitude(self.mach, self.altitude)
        assert self.dynamic_pressure is not None
        return FlightCondition.from_mach_dynamic_pressure(self.mach, self.dynamic_pressure)

    def trim_spec(self, vehicle: Vehicle) -> TrimSpec:
        """The start trim's specification: steady flight at the maneuver's flight-path angle."""
        return steady_spec(vehicle, self.condition(), flight_path=self.flight_path, objective=self.objective)

    def initial_state(self, x_trim: npt.ArrayLike) -> np.ndarray:
        """The trimmed state with the maneuver's perturbation added. A perturbation of alpha keeps
        the flight speed V = u / cos(alpha) (a gust turns the flow, it does not slow the vehicle),
        unless the perturbation sets u itself."""
        x = np.array(x_trim, dtype=float).ravel()
        a, u = STATES.index("alpha"), STATES.index("u")
        speed = x[u] / np.cos(x[a])
        given = dict(self.perturbation)
        for name, value in self.perturbation:
            x[STATES.index(name)] += value
        if "alpha" in given and "u" not in given:
            x[u] = speed * np.cos(x[a])
        return x

    # -- the references ----------------------------------------------------------------------

    @property
    def samples(self) -> int:
        """K, the number of samples: the run covers t = 0, dt, ..., K dt."""
        return round(self.duration / self.dt)

    def times(self) -> np.ndarray:
        """The sample times [s], K + 1 of them."""
        return np.arange(self.samples + 1) * self.dt

    def commanded(self) -> tuple[str, ...]:
        """The names of the signals the maneuver commands, in the order h, V, gamma."""
        given = {r.name for r in self.references}
        return tuple(n for n in SIGNALS if n in given)

    def reference(self, t: float) -> dict[str, float]:
        """The references at time ``t`` [s]: ``{"h": ft, "V": ft/s}`` (the trim's where not
        commanded), and ``"gamma"`` [rad] when the maneuver commands it."""
        return {k: float(v[0]) for k, v in self.references_at(np.array([float(t)])).items()}

    def references_at(self, times: npt.ArrayLike) -> dict[str, np.ndarray]:
        """The references at every time of ``times`` [s], as :meth:`reference` names them."""
        t = np.asarray(times, dtype=float)
        condition = self.condition()
        by_name = {r.name: r for r in self.references}
        out = {"h": np.full(t.shape, condition.altitude), "V": np.full(t.shape, condition.velocity)}
        if "gamma" in by_name:
            out["gamma"] = np.full(t.shape, self.flight_path)
        for name, ref in by_name.items():
            out[name] = np.asarray(ref(t), dtype=float)
        return out

    def command(self, t: float) -> dict[str, float]:
        """What a controller follows at time ``t`` [s]: :meth:`reference` with the rates of the h
        and V references (``h_dot`` [ft/s], ``V_dot`` [ft/s^2]), as ``hsv.simulate`` gives it."""
        rates = self.reference_rates_at(np.array([float(t)]))
        return {**self.reference(t), **{k: float(v[0]) for k, v in rates.items()}}

    def reference_rates_at(self, times: npt.ArrayLike) -> dict[str, np.ndarray]:
        """The rates of the h and V references at ``times`` [s]: ``{"h_dot": ft/s, "V_dot": ft/s^2}``
        (0 where not commanded): what a controller feeds forward to follow a ramp without lag."""
        t = np.asarray(times, dtype=float)
        by_name = {r.name: r for r in self.references}
        return {f"{n}_dot": (np.asarray(by_name[n].slope(t), dtype=float) if n in by_name else np.zeros(t.shape))
                for n in ("h", "V")}

    @property
    def settle_time(self) -> float:
        """When the last reference has (nearly) reached its final value [s] (0: nothing commanded)."""
        return max((r.settle_time for r in self.references), default=0.0)

    def _check_limits(self) -> None:
        """Every reference within the case's limits at every sample and at its final value, reached
        or not within the duration (InputError naming the signal)."""
        t = np.append(self.times(), math.inf)
        refs = self.references_at(t)
        h, V = refs["h"], refs["V"]
        for name in self.commanded():
            values = refs[name]
            if name == "h":
                bad = (h < H_MIN_FT) | (h > H_MAX_FT)
                what = f"outside the atmosphere's 0 to {H_MAX_FT:.0f} ft (the model's altitude floor and ceiling)"
            elif name == "V":
                a = np.asarray(us1976(np.clip(h, H_MIN_FT, H_MAX_FT))[3], dtype=float)
                mach = V / a
                bad = ~((mach >= 1.0) & (mach <= MACH_MAX))
                what = f"a Mach number outside the model's 1 to {MACH_MAX:g}"
            else:
                bad = ~(np.abs(values) < 0.5 * math.pi)
                what = "outside (-90, 90) deg"
            if np.any(bad):
                k = int(np.argmax(bad))
                unit = SIGNALS[name]
                shown = f"{from_internal(values[k], 'deg', 'angle'):.6g} deg" if name == "gamma" \
                    else f"{values[k]:.6g} {unit}"
                if name == "V":
                    shown += f" (Mach {V[k] / a[k]:.4g} at h = {h[k]:.0f} ft)"
                when = f"at t = {t[k]:g} s" if math.isfinite(t[k]) else "as its final value"
                raise InputError(f"reference {name} reaches {shown} {when}, {what}", argument=name)

    def describe(self) -> dict[str, Any]:
        """The maneuver as plain data (for a Dataset's attributes), internal units."""
        out: dict[str, Any] = {"name": self.name, "case": self.case, "mach": self.mach,
                               "duration_s": self.duration, "dt_s": self.dt, "substeps": self.substeps,
                               "flight_path_rad": self.flight_path}
        if self.altitude is not None:
            out["altitude_ft"] = self.altitude
        else:
            out["dynamic_pressure_psf"] = self.dynamic_pressure
        if self.objective is not None:
            out["objective"] = self.objective
        if self.perturbation:
            out["perturbation"] = dict(self.perturbation)
        out["references"] = {r.name: r.describe() for r in self.references}
        return out


#: The shapes of the references the CLI's --altitude-step and --speed-step make: smooth ramps
#: (rate [unit/s], the time [s] the rate ramps in and out over), the shipped climb_and_accelerate
#: maneuver's, which bring a 2,000 ft climb and a 200 ft/s acceleration to their ends within 40 s.


def step_maneuver(mach: float, *, altitude: float | None = None, dynamic_pressure: float | None = None,
                  altitude_change: float = 0.0, speed_change: float = 0.0, start: float = 1.0,
                  perturbation: Mapping[str, float] | None = None, name: str = "steps",
                  **options: Any) -> Maneuver:
    """A maneuver commanding changes of altitude [ft] and speed [ft/s] from the trim at ``start`` [s],
    each as a smooth ramp of :data:`STEP_SHAPES`; ``options``: the other fields of
    :class:`Maneuver` (``duration``, ``dt``, ``substeps``, ``case``, ``flight_path``, ...)."""
    condition = Maneuver(name, mach, altitude, dynamic_pressure).condition()
    references: list[Reference] = []
    for signal, change, initial in (("h", altitude_change, condition.altitude),
                                    ("V", speed_change, condition.velocity)):
        if change:
            rate, tau = STEP_SHAPES[signal]
            references.append(Signal(signal, "smooth", initial, initial + change, start, rate, tau))
    return Maneuver(name, mach, altitude, dynamic_pressure, tuple(references),
                    perturbation=tuple((perturbation or {}).items()), **options)


__all__ = ["OBJECTIVES", "STEP_SHAPES", "ConstantDynamicPressure", "Maneuver", "Signal", "step_maneuver"]
