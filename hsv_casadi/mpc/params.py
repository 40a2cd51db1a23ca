"""The model's parameter vector p from parameters given by name (``params={"k_aero": 0.9}``).

The names are the model's own, ``model.p_names``: the force scales (k_aero, k_thrust,
k_exhaust) and, for a fixed-freestream model, P_inf, T_inf and a_inf before them
(docs/conventions.md). A name not in the model is bad input, named in the error.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping

import numpy as np
import numpy.typing as npt

from hsv_casadi.errors import InputError
from hsv_casadi.model.vehicle import VehicleModel


def parameter_vector(model: VehicleModel, params: Mapping[str, float] | None = None,
                     base: npt.ArrayLike | None = None) -> np.ndarray:
    """``p`` of ``model`` with the entries named in ``params`` set, the others from ``base``.

    ``base`` defaults to ``model.default_p()``: 1 for the force scales and the case's nominal
    freestream (fixed mode). Each value given must be a positive finite number.
    """
    p = np.array(model.default_p() if base is None else base, dtype=float).ravel()
    if p.size != len(model.p_names):
        raise InputError(f"p: {len(model.p_names)} entries expected ({', '.join(model.p_names)}), got {p.size}",
                         argument="p")
    for name, value in (params or {}).items():
        if name not in model.p_names:
            raise InputError(f"params[{name!r}]: unknown parameter; this model's are {', '.join(model.p_names)}",
                             argument="params")
        v = float(value) if isinstance(value, numbers.Real) and not isinstance(value, bool) else math.nan
        if not (math.isfinite(v) and v > 0.0):
            raise InputError(f"params[{name!r}] = {value!r}: must be a positive finite number", argument="params")
        p[model.p_names.index(name)] = v
    return p
