"""What a sweep reports at its points: the Dataset's variables from the model's own Functions.

:func:`point_report` evaluates the compiled point Function
(:class:`hsv_casadi.sweep.evaluate.PointEvaluator`) at states and controls and reads every
variable the Dataset holds there, with the numbers a trim's acceptance is judged on
(:func:`hsv_casadi.sweep.evaluate.judge`); :func:`blank` is a point with no number.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hsv_casadi.atmosphere import us1976
from hsv_casadi.model.vehicle import PARTS, VehicleModel
from hsv_casadi.sweep.evaluate import (
    DERIVATIVE_NAMES,
    MODE_CLASSES,
    PointEvaluator,
    eigenvalues,
    mode_frequencies,
    scaled_residual,
    time_to_double,
)
from hsv_casadi.sweep.layout import CONTROL, STATE
from hsv_casadi.trim.result import bound_margins, margin_names

#: The Dataset's per-point variables that are states or controls, and the other scalars.
STATE_VARIABLES = ("alpha", "theta", "eta")
CONTROL_VARIABLES = ("delta", "A_D", "T0")
SCALAR_VARIABLES = ("residual", "time_to_double", "mach_solution")


def states_at(cols: dict[str, np.ndarray], alpha: np.ndarray, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(X, V): x = [h, V cos(alpha), alpha, alpha + gamma, 0, eta, 0] and V = M a(h) (US 1976) at
    the grid's columns ``cols`` (``mach``, ``altitude``, ``flight_path``)."""
    h = cols["altitude"]
    levels, where = np.unique(h, return_inverse=True)  # a grid repeats its altitudes: each once
    V = cols["mach"] * np.asarray(us1976(levels)[3]).reshape(-1)[where.reshape(-1)]
    z = np.zeros_like(h)
    return np.column_stack([h, V * np.cos(alpha), alpha, alpha + cols["flight_path"], z, eta, z]), V


@dataclass(frozen=True, eq=False)
class PointReport:
    """The Dataset's variables at N points (``variables``, each with a leading point axis) and
    what acceptance is judged on: the scaled residual of every condition (N, 7), the model's
    validity margins g (N, n_g) and the bound margins (``alpha_min``, ... each (N,))."""

    variables: dict[str, np.ndarray]
    residual: np.ndarray
    g: np.ndarray
    bounds: dict[str, np.ndarray]


def point_report(model: VehicleModel, evaluator: PointEvaluator, X: np.ndarray, U: np.ndarray, P: np.ndarray,
                 V_target: np.ndarray, gamma: np.ndarray) -> PointReport:
    """Everything the Dataset holds at the points (X, U) with parameters P (N, n_p), from the
    model's own Functions; the residual is that of level or climbing flight at V_target and gamma."""
    ev = evaluator(X, U, P)
    residual = scaled_residual(model, ev["xdot"], ev["V"], V_target, gamma, P)
    bounds = bound_margins(model.bounds, np.hstack([X, U]))
    eig = eigenvalues(ev["A"])
    variables: dict[str, np.ndarray] = {name: X[:, STATE[name]] for name in STATE_VARIABLES}
    variables.update({name: U[:, CONTROL[name]] for name in CONTROL_VARIABLES})
    variables.update({
        "residual": np.max(np.abs(residual), axis=1), "A": ev["A"], "B": ev["B"], "eigenvalues": eig,
        "derivatives": ev["derivatives"], "time_to_double": time_to_double(eig), "mach_solution": ev["mach"],
    })
    for name, (omega, zeta) in mode_frequencies(ev["A"]).items():
        variables[f"{name}_frequency"] = omega
        variables[f"{name}_damping"] = zeta
    for i, name in enumerate(model.constraint_names):
        variables[f"margin_{name}"] = ev["g"][:, i]
    for name, v in bounds.items():
        variables[f"margin_{name}"] = v
    return PointReport(variables, residual, ev["g"], bounds)


def blank(n: int, model: VehicleModel) -> dict[str, np.ndarray]:
    """The Dataset's variables at n points with no number: NaN everywhere."""
    nx, nu = len(STATE), len(CONTROL)
    out = {name: np.full(n, np.nan) for name in (*STATE_VARIABLES, *CONTROL_VARIABLES, *SCALAR_VARIABLES)}
    out.update({"A": np.full((n, nx, nx), np.nan), "B": np.full((n, nx, nu), np.nan),
                "eigenvalues": np.full((n, nx), np.nan + 0j),
                "derivatives": np.full((n, len(DERIVATIVE_NAMES), len(PARTS)), np.nan)})
    for mode in MODE_CLASSES:
        out[f"{mode}_frequency"] = np.full(n, np.nan)
        out[f"{mode}_damping"] = np.full(n, np.nan)
    for name in margin_names(model):
        out[f"margin_{name}"] = np.full(n, np.nan)
    return out


__all__ = ["PointReport", "blank", "point_report", "states_at"]
