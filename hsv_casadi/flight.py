"""Flight conditions: where the vehicle flies, resolved to altitude, speed and freestream.

A condition is given as (Mach, altitude), (velocity, altitude) or (Mach, dynamic pressure)
-- constant-q paths are how air-breathers fly -- with the US 1976 atmosphere, or as a
freestream set directly (M, P, T, V), as the paper does. With the atmosphere the speed is
V = M a(h) with the atmosphere's own speed of sound (gamma_air = 1.4), while the vehicle's
gas dynamics keep the case's gamma (docs/conventions.md); the dynamic pressure here is the
flight-mechanics q = rho V^2 / 2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from hsv_casadi.atmosphere import GAMMA_AIR, H_MAX_FT, H_MIN_FT, R_AIR, check_altitude, us1976
from hsv_casadi.errors import InputError, PhysicsError
from hsv_casadi.parameters import Freestream


class FreestreamMode(StrEnum):
    """Where a model, or a flight condition, takes its freestream from (docs/conventions.md).

    ``FIXED``: P_inf, T_inf and a_inf are parameters of the graph, as in the paper (Table 5,
    Fig. 6); altitude does not enter f. ``ATMOSPHERE``: h is a state and the US 1976
    atmosphere inside the graph gives P_inf(h), T_inf(h), a_inf(h), so df/dh is exact.
    A ``StrEnum``, so ``FreestreamMode.FIXED == "fixed"``.
    """

    FIXED = "fixed"
    ATMOSPHERE = "atmosphere"


@dataclass(frozen=True)
class FlightCondition:
    """A resolved flight condition (internal units).

    ``source`` is ``"atmosphere"`` (P, T, rho, a from US 1976 at ``altitude``) or ``"fixed"``
    (the freestream set directly; ``altitude`` is then informational and f ignores it).
    """

    mach: float  #: M_inf [-]
    altitude: float  #: geometric altitude h [ft]
    velocity: float  #: V_inf [ft/s]
    pressure: float  #: P_inf [psf]
    temperature: float  #: T_inf [R]
    density: float  #: rho_inf [slug/ft^3] (fixed freestream: P / (R_air T))
    speed_of_sound: float  #: a_inf [ft/s]
    source: FreestreamMode = FreestreamMode.ATMOSPHERE

    @property
    def dynamic_pressure(self) -> float:
        """q = rho V^2 / 2 [psf]."""
        return 0.5 * self.density * self.velocity**2

    def describe(self) -> str:
        """``M = 8, h = 85,000 ft``; a freestream set directly has no altitude in the physics."""
        if self.source == "fixed":
            return f"M = {self.mach:.6g}" + (f" (stated altitude {self.altitude:,.0f} ft, not used)"
                                               if self.altitude else "")
        return f"M = {self.mach:.6g}, h = {self.altitude:,.0f} ft"

    def freestream(self) -> Freestream:
        return Freestream(self.mach, self.pressure, self.temperature, self.velocity)

    @classmethod
    def from_mach_altitude(cls, mach: float, altitude: float) -> FlightCondition:
        _check_mach(mach)
        check_altitude(altitude)
        T, P, rho, a = us1976(altitude)
        return cls(mach, altitude, mach * a, P, T, rho, a)

    @classmethod
    def from_velocity_altitude(cls, velocity: float, altitude: float) -> FlightCondition:
        if not (math.isfinite(velocity) and velocity > 0.0):
            raise InputError(f"velocity V = {velocity!r} ft/s: must be a positive finite speed", argument="velocity")
        check_altitude(altitude)
        T, P, rho, a = us1976(altitude)
        _check_mach(velocity / a)
        return cls(velocity / a, altitude, velocity, P, T, rho, a)

    @classmethod
    def from_mach_dynamic_pressure(cls, mach: float, dynamic_pressure: float) -> FlightCondition:
        """The altitude at which rho V^2 / 2 = q at this Mach (q = gamma_air P M^2 / 2, monotone in h)."""
        _check_mach(mach)
        q = dynamic_pressure
        if not (math.isfinite(q) and q > 0.0):
            raise InputError(f"dynamic pressure q = {q!r} psf: must be a positive finite pressure",
                             argument="dynamic_pressure")

        def excess(h: float) -> float:
            return 0.5 * GAMMA_AIR * us1976(h)[1] * mach**2 / q - 1.0

        lo, hi = excess(H_MIN_FT), excess(H_MAX_FT)
        if not lo >= 0.0 >= hi:
            q_lo = 0.5 * GAMMA_AIR * us1976(H_MAX_FT)[1] * mach**2
            q_hi = 0.5 * GAMMA_AIR * us1976(H_MIN_FT)[1] * mach**2
            raise InputError(
                f"dynamic pressure q = {q:g} psf at M = {mach:g} is not reached between 0 and 86 km "
                f"(the atmosphere gives {q_lo:.4g} to {q_hi:.4g} psf at this Mach)", argument="dynamic_pressure")
        from scipy.optimize import brentq  # imported when needed: scipy is slow to import

        h = brentq(excess, H_MIN_FT, H_MAX_FT, xtol=1e-9, rtol=4 * np.finfo(float).eps)
        return cls.from_mach_altitude(mach, h)

    @classmethod
    def from_freestream_values(cls, mach: float, pressure: float, temperature: float, velocity: float | None = None,
                               altitude: float | None = None) -> FlightCondition:
        """A freestream set directly; without ``velocity`` V = M sqrt(gamma_air R_air T)."""
        check_mach(mach)
        for name, value, unit, lo, hi in (("pressure", pressure, "psf", 1e-4, 1e4),
                                          ("temperature", temperature, "R", 50.0, 2000.0)):
            if not (math.isfinite(value) and lo <= value <= hi):
                raise InputError(f"free-stream {name} = {value!r} {unit}: outside [{lo:g}, {hi:g}] {unit}",
                                 argument=name)
        if velocity is None:
            velocity = mach * math.sqrt(GAMMA_AIR * R_AIR * temperature)
        check_mach(velocity / math.sqrt(GAMMA_AIR * R_AIR * temperature), what="Mach number from velocity")
        return cls.from_freestream(Freestream(mach, pressure, temperature, velocity),
                                   altitude=0.0 if altitude is None else altitude)

    @classmethod
    def from_freestream(cls, freestream: Freestream, altitude: float = 0.0, R_air: float | None = None
                        ) -> FlightCondition:
        """The freestream set directly (the paper's way): a = V/M, as in docs/model/00-summary.md §8."""
        R = R_AIR if R_air is None else R_air
        rho = freestream.pressure / (R * freestream.temperature)
        return cls(freestream.mach, altitude, freestream.velocity, freestream.pressure, freestream.temperature,
                   rho, freestream.speed_of_sound, source=FreestreamMode.FIXED)


#: Largest free-stream Mach number accepted: beyond it the input is taken as a unit slip.
MACH_MAX = 40.0


def check_mach(mach: float, what: str = "Mach number M") -> None:
    """Bad input (exit 2) unless 0 < M <= MACH_MAX; no answer (exit 1) for subsonic M < 1."""
    if not (math.isfinite(mach) and 0.0 < mach <= MACH_MAX):
        raise InputError(f"{what} = {mach!r}: the Mach number must be positive and at most {MACH_MAX:g}", argument=what)
    if mach < 1.0:
        raise PhysicsError(f"{what} = {mach:g}: the Mach number is subsonic, and the SCRAMjet and Newtonian "
                           "models need hypersonic flow", limit="mach")


_check_mach = check_mach
