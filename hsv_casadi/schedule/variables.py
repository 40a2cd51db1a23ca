"""The scheduling variables: Mach and altitude, or Mach and dynamic pressure (docs/schedule.md).

A schedule is indexed by two numbers that follow the vehicle's state: the free-stream Mach
number M = V / a(h) with V = u / cos(alpha) (docs/model, Eqs. 63-66: u is the body-axis speed)
and a(h) the US 1976 speed of sound, and either the altitude h [ft] or the dynamic pressure
q = rho(h) V^2 / 2 [psf] (the atmosphere's, as :attr:`hsv_casadi.flight.FlightCondition.dynamic_pressure`;
the vehicle's gas dynamics use the case's gamma, docs/conventions.md). :func:`schedule_variable`
gives them from a state vector as numbers or as CasADi expressions, so a controller evaluates
a schedule at its current state inside a graph.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import casadi as ca
import numpy as np

from hsv_casadi.atmosphere import us1976
from hsv_casadi.errors import InputError
from hsv_casadi.flight import FlightCondition
from hsv_casadi.model.dynamics import speed_from_state

#: The two kinds of schedule: its variable names (the first is always Mach).
MACH_ALTITUDE = ("mach", "altitude")
MACH_DYNAMIC_PRESSURE = ("mach", "dynamic_pressure")
KINDS = (MACH_ALTITUDE, MACH_DYNAMIC_PRESSURE)
#: Internal unit of each scheduling variable.
UNITS = {"mach": "1", "altitude": "ft", "dynamic_pressure": "psf"}


def check_variables(variables: Sequence[str]) -> tuple[str, str]:
    """The variables as a known pair, or bad input naming ``variables``."""
    pair = tuple(str(v) for v in variables)
    if pair not in KINDS:
        raise InputError(f"variables={pair!r}: a schedule is over {' or '.join(repr(k) for k in KINDS)}",
                         argument="variables")
    return pair[0], pair[1]


def schedule_variable(x: Any, variables: Sequence[str] = MACH_ALTITUDE) -> Any:
    """The scheduling variables [M, h] or [M, q] of a state x = [h, u, alpha, theta, q, eta, eta_dot].

    ``x`` numeric (a sequence or array of 7): a numpy array of two floats (the altitude is
    checked against the atmosphere's range). ``x`` a CasADi SX or MX (7 x 1): a 2 x 1
    expression of the same kind, differentiable in x, for use inside a controller's graph.
    M = u / (cos(alpha) a(h)); q = rho(h) V^2 / 2 with the US 1976 atmosphere.
    """
    second = check_variables(variables)[1]
    symbolic = isinstance(x, (ca.SX, ca.MX))
    if symbolic:
        if x.numel() != 7:
            raise InputError(f"schedule_variable(x): x has {x.numel()} entries; a state has 7", argument="x")
        h, u_b, alpha = x[0], x[1], x[2]
    else:
        values = np.asarray(x, dtype=float).ravel()
        if values.shape != (7,):
            raise InputError(f"schedule_variable(x): x has {values.size} entries; a state has 7", argument="x")
        if not np.all(np.isfinite(values)):
            raise InputError("schedule_variable(x): x is not finite", argument="x")
        h, u_b, alpha = float(values[0]), float(values[1]), float(values[2])
    _T, _P, rho, a = us1976(h)
    V = speed_from_state(u_b, alpha)
    mach = V / a
    other = h if second == "altitude" else 0.5 * rho * V**2
    if symbolic:
        return ca.vertcat(mach, other)
    return np.array([float(mach), float(other)])


def altitudes_for_dynamic_pressure(mach: float, dynamic_pressures: Sequence[float]) -> np.ndarray:
    """The altitude [ft] of each dynamic pressure [psf] at this Mach number (US 1976;
    :meth:`~hsv_casadi.flight.FlightCondition.from_mach_dynamic_pressure`)."""
    return np.array([FlightCondition.from_mach_dynamic_pressure(float(mach), float(q)).altitude
                     for q in dynamic_pressures])


__all__ = ["KINDS", "MACH_ALTITUDE", "MACH_DYNAMIC_PRESSURE", "UNITS", "altitudes_for_dynamic_pressure",
           "check_variables", "schedule_variable"]
