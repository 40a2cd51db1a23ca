"""Reference signals of a maneuver: steps, ramps and rate-limited first-order filters.

A :class:`Signal` commands one quantity (``"h"`` [ft], ``"V"`` [ft/s] or ``"gamma"`` [rad])
from its initial value (the start trim's) to a final one, beginning at ``start`` [s]:

* ``step``: the final value from ``start`` on;
* ``ramp``: a straight line at ``rate`` (unit of the quantity per s) until the final value;
* ``filter``: the first-order filter ``dr/dt = (final - r) / time_constant`` with its rate
  limited to ``rate``: a straight line at ``rate`` while the remaining change exceeds
  ``rate * time_constant``, then the exponential approach (closed form, continuous in value
  and slope). A filter without a rate limit is the plain first-order lag;
* ``smooth``: a ramp at ``rate`` whose rate itself ramps in and out over ``time_constant``
  (constant acceleration ``rate / time_constant``, an S-curve): continuous in value and slope,
  at the final value exactly ``|change| / rate + time_constant`` after ``start`` (sooner, without
  reaching ``rate``, when the change is smaller than ``rate * time_constant``). The shape for a
  commanded climb: the flight-path angle, and so the altitude rate, cannot jump.

:class:`ConstantDynamicPressure` commands the altitude at which the speed reference ``V_ref(t)``
gives the dynamic pressure ``q = rho(h) V^2 / 2`` (US 1976 atmosphere, docs/conventions.md):
the usual acceleration path of an air-breathing hypersonic vehicle.

Every signal is a function of time alone; ``settle_time`` says when it reaches its final
value (the filter: within 0.1 % of the change).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from typing import Literal

import numpy as np
import numpy.typing as npt

from hsv_casadi.atmosphere import H_MAX_FT, H_MIN_FT, us1976
from hsv_casadi.errors import InputError

Shape = Literal["step", "ramp", "filter", "smooth"]
SHAPES: tuple[Shape, ...] = ("step", "ramp", "filter", "smooth")
#: The signals a maneuver can command and their internal units.
SIGNALS = {"h": "ft", "V": "ft/s", "gamma": "rad"}
#: How close a filter comes to its final value when it counts as settled (fraction of the change).
SETTLED = 1e-3


@dataclass(frozen=True)
class Signal:
    """One reference signal from ``initial`` to ``final`` (internal units), from ``start`` [s]."""

    name: str  #: "h", "V" or "gamma"
    shape: Shape
    initial: float
    final: float
    start: float = 0.0  #: [s]
    rate: float = math.inf  #: the largest |dr/dt| of a ramp or filter [unit/s]
    time_constant: float = 0.0  #: the filter's [s]

    def __post_init__(self) -> None:
        if self.name not in SIGNALS:
            raise InputError(f"reference {self.name!r}: unknown; the references are {', '.join(SIGNALS)}",
                             argument=self.name)
        if self.shape not in SHAPES:
            raise InputError(f"reference {self.name}: shape {self.shape!r} unknown; use {', '.join(SHAPES)}",
                             argument=f"{self.name}.shape")
        for field, value in (("initial", self.initial), ("final", self.final), ("start", self.start)):
            if not math.isfinite(value):
                raise InputError(f"reference {self.name}: {field} = {value!r}, not a finite number",
                                 argument=f"{self.name}.{field}")
        if self.start < 0.0:
            raise InputError(f"reference {self.name}: start = {self.start:g} s is negative",
                             argument=f"{self.name}.start")
        if not self.rate > 0.0:
            raise InputError(f"reference {self.name}: rate = {self.rate!r} must be positive",
                             argument=f"{self.name}.rate")
        if self.shape in ("ramp", "smooth") and not math.isfinite(self.rate):
            raise InputError(f"reference {self.name}: a {self.shape} needs its rate", argument=f"{self.name}.rate")
        if self.shape in ("filter", "smooth") and not (math.isfinite(self.time_constant) and self.time_constant > 0.0):
            raise InputError(f"reference {self.name}: a {self.shape} needs a positive time constant, got "
                             f"{self.time_constant!r} s", argument=f"{self.name}.time_constant")

    @property
    def change(self) -> float:
        return self.final - self.initial

    def _linear_time(self) -> float:
        """How long a ramp, or a filter's rate-limited part, runs [s]."""
        band = self.rate * self.time_constant if self.shape == "filter" else 0.0
        return max(abs(self.change) - band, 0.0) / self.rate

    def _s_curve(self) -> tuple[float, float, float]:
        """A smooth signal's acceleration a, top rate r_p and duration T (ramping in for r_p / a)."""
        a, c = self.rate / self.time_constant, abs(self.change)
        r_p = min(self.rate, math.sqrt(c * a))
        return a, r_p, (c / r_p + r_p / a) if c > 0.0 else 0.0

    def __call__(self, t: npt.ArrayLike) -> np.ndarray:
        """The reference at time(s) ``t`` [s]."""
        tau = np.asarray(t, dtype=float) - self.start
        after = np.maximum(tau, 0.0)
        c, sign = abs(self.change), math.copysign(1.0, self.change)
        if self.shape == "smooth" and c > 0.0:
            a, r_p, T = self._s_curve()
            t_a = r_p / a
            s = np.minimum(after, T)
            done = np.where(s <= t_a, 0.5 * a * s**2,
                            np.where(s <= T - t_a, 0.5 * a * t_a**2 + r_p * (s - t_a), c - 0.5 * a * (T - s) ** 2))
        elif self.shape in ("step", "smooth"):
            done = np.where(tau >= 0.0, c, 0.0)
        elif self.shape == "ramp":
            done = np.minimum(self.rate * after, c)
        else:
            t1 = self._linear_time()
            band = min(c, self.rate * self.time_constant)  # the change left when the rate limit ends
            linear = self.rate * np.minimum(after, t1) if t1 > 0.0 else np.zeros_like(after)
            lag = c - band * np.exp(-np.maximum(after - t1, 0.0) / self.time_constant)
            done = np.where(after <= t1, linear, lag)
        return self.initial + sign * done

    def slope(self, t: npt.ArrayLike) -> np.ndarray:
        """dr/dt at time(s) ``t`` [unit/s]: the rate of a ramp while it runs, the filter's
        (rate-limited, then exponential) rate; 0 for a step (its jump has no finite rate)."""
        tau = np.asarray(t, dtype=float) - self.start
        after = np.maximum(tau, 0.0)
        c, sign = abs(self.change), math.copysign(1.0, self.change)
        if self.shape == "step" or c == 0.0:
            return np.zeros_like(after)
        if self.shape == "smooth":
            a, r_p, T = self._s_curve()
            t_a = r_p / a
            rate = np.where(after <= t_a, a * after, np.where(after <= T - t_a, r_p, a * np.maximum(T - after, 0.0)))
            return np.where(tau < 0.0, 0.0, sign * rate)
        t1 = self._linear_time()
        if self.shape == "ramp":
            return np.where((tau >= 0.0) & (after < t1), sign * self.rate, 0.0)
        band = min(c, self.rate * self.time_constant)
        lag = band / self.time_constant * np.exp(-np.maximum(after - t1, 0.0) / self.time_constant)
        return np.where(tau < 0.0, 0.0, sign * np.where(after < t1, self.rate, lag))

    @property
    def settle_time(self) -> float:
        """When the signal has (nearly, for a filter) reached its final value [s]."""
        if self.shape == "step" or self.change == 0.0:
            return self.start
        if self.shape == "smooth":
            return self.start + self._s_curve()[2]
        t1 = self._linear_time()
        if self.shape == "ramp":
            return self.start + t1
        band = min(abs(self.change), self.rate * self.time_constant)
        return self.start + t1 + self.time_constant * math.log(max(band / (SETTLED * abs(self.change)), 1.0))

    def describe(self) -> dict[str, object]:
        out: dict[str, object] = {"shape": self.shape, "initial": self.initial, "final": self.final,
                                  "start_s": self.start}
        if math.isfinite(self.rate):
            out["rate"] = self.rate
        if self.shape in ("filter", "smooth"):
            out["time_constant_s"] = self.time_constant
        return out


@cache
def _log_density_table() -> tuple[np.ndarray, np.ndarray]:
    """(-ln rho, h) over the atmosphere every ~14 ft, increasing in -ln rho, for the inverse."""
    h = np.linspace(H_MIN_FT, H_MAX_FT, 20_001)
    rho = np.asarray(us1976(h)[2], dtype=float)
    return -np.log(rho), h


def altitude_of_density(rho: npt.ArrayLike) -> np.ndarray:
    """The US 1976 altitude [ft] of the density ``rho`` [slug/ft^3] (log-linear interpolation of a
    14-ft table: within 0.1 ft); outside the atmosphere's range, its end."""
    key, h = _log_density_table()
    return np.interp(-np.log(np.asarray(rho, dtype=float)), key, h)


@dataclass(frozen=True)
class ConstantDynamicPressure:
    """h_ref(t): the altitude where ``speed(t)`` gives the dynamic pressure ``q`` [psf]."""

    speed: Signal  #: the V reference it follows
    dynamic_pressure: float  #: [psf]
    name: str = "h"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dynamic_pressure) and self.dynamic_pressure > 0.0):
            raise InputError(f"reference h: dynamic_pressure = {self.dynamic_pressure!r} psf must be positive",
                             argument="h.dynamic_pressure")

    def __call__(self, t: npt.ArrayLike) -> np.ndarray:
        V = self.speed(t)
        return altitude_of_density(2.0 * self.dynamic_pressure / V**2)

    def slope(self, t: npt.ArrayLike) -> np.ndarray:
        """dh/dt [ft/s] = dh/dV (at constant q, by a central difference of 0.01 ft/s) x dV/dt."""
        V = self.speed(t)
        eps = 1e-2
        dh_dV = (altitude_of_density(2.0 * self.dynamic_pressure / (V + eps) ** 2)
                 - altitude_of_density(2.0 * self.dynamic_pressure / (V - eps) ** 2)) / (2.0 * eps)
        return dh_dV * self.speed.slope(t)

    @property
    def initial(self) -> float:
        return float(self(self.speed.start))

    @property
    def final(self) -> float:
        return float(self(self.speed.settle_time + 100.0 * max(self.speed.time_constant, 1.0)))

    @property
    def settle_time(self) -> float:
        return self.speed.settle_time

    def describe(self) -> dict[str, object]:
        return {"shape": "constant-dynamic-pressure", "dynamic_pressure_psf": self.dynamic_pressure}


Reference = Signal | ConstantDynamicPressure

__all__ = ["SHAPES", "SIGNALS", "ConstantDynamicPressure", "Reference", "Shape", "Signal", "altitude_of_density"]
