"""The model's parameter vector p from parameters given by name (``params={"k_aero": 0.9}``).

The names are the model's own, ``model.p_names``: the vehicle parameters (mass, Iyy, x_cg,
omega, zeta, m_bar), the force scales (k_aero, k_thrust, k_exhaust) and, for a fixed-freestream
model, P_inf, T_inf and a_inf first (docs/conventions.md). A name not in the model is bad input,
named in the error; so is a vehicle parameter outside the range a case file allows.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from hsv_casadi.errors import InputError
from hsv_casadi.model.vehicle import VehicleModel
from hsv_casadi.names import VEHICLE_PARAMETERS
from hsv_casadi.parameters import vehicle_parameter_problem


def parameter_vector(model: VehicleModel, params: Mapping[str, float] | None = None,
                     base: npt.ArrayLike | None = None) -> np.ndarray:
    """``p`` of ``model`` with the entries named in ``params`` set, the others from ``base``.

    ``base`` defaults to ``model.default_p()``: the case's vehicle parameters, 1 for the force
    scales and the case's nominal freestream (fixed mode). A vehicle parameter must lie where a
    case file may put it (:mod:`hsv_casadi.parameters`); every other value must be a positive
    finite number.
    """
    p = np.array(model.default_p() if base is None else base, dtype=float).ravel()
    if p.size != len(model.p_names):
        raise InputError(f"p: {len(model.p_names)} entries expected ({', '.join(model.p_names)}), got {p.size}",
                         argument="p")
    for name, value in (params or {}).items():
        if name not in model.p_names:
            raise InputError(f"params[{name!r}]: unknown parameter; this model's are {', '.join(model.p_names)}",
                             argument="params", key=str(name))
        v = float(value) if isinstance(value, numbers.Real) and not isinstance(value, bool) else math.nan
        if name in VEHICLE_PARAMETERS and math.isfinite(v):
            problem = vehicle_parameter_problem(model.vehicle, name, v)
            if problem is not None:  # its own range, or another field's that depends on it
                other, reason = problem
                why = reason if other is None else f"with it the case's {other} = {reason}"
                raise InputError(f"params[{name!r}] = {value!r}: {why}", argument="params", key=str(name))
        elif not (math.isfinite(v) and v > 0.0):
            raise InputError(f"params[{name!r}] = {value!r}: must be a positive finite number", argument="params",
                             key=str(name))
        p[model.p_names.index(name)] = v
    return p
