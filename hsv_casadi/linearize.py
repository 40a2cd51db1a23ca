"""Exact linear models from algorithmic Jacobians of the nonlinear graph.

``jacobian_model(model, x, u, p)`` evaluates A = df/dx and B = df/du of ``f(x, u, p)``
(one Function built once per model, no finite differences) and keeps the signal names
and units, so that a user can read ``A[state("q"), state("alpha")]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np

from hsv_casadi.model.vehicle import CONTROL_UNITS, CONTROLS, STATE_UNITS, STATES, VehicleModel


@dataclass(frozen=True)
class LinearModel:
    """x_dot = A x + B u (perturbations), with named signals. C = I, D = 0."""

    A: np.ndarray
    B: np.ndarray
    states: tuple[str, ...] = STATES
    state_units: tuple[str, ...] = STATE_UNITS
    controls: tuple[str, ...] = CONTROLS
    control_units: tuple[str, ...] = CONTROL_UNITS
    description: str = ""

    @property
    def C(self) -> np.ndarray:
        return np.eye(len(self.states))

    @property
    def D(self) -> np.ndarray:
        return np.zeros((len(self.states), len(self.controls)))

    def eigenvalues(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)

    def to_control(self, name: str = "hsv"):
        """A python-control ``StateSpace`` with the signal names kept (needs the ``control`` extra)."""
        try:
            import control
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("python-control is needed: pip install 'hsv-casadi[control]'") from exc
        return control.ss(self.A, self.B, self.C, self.D, states=list(self.states), inputs=list(self.controls),
                          outputs=list(self.states), name=name)

    def state(self, name: str) -> int:
        return self.states.index(name)

    def control(self, name: str) -> int:
        return self.controls.index(name)


@cache
def _jacobian_function(f: ca.Function) -> ca.Function:
    x, u, p = (ca.SX.sym(n, f.size1_in(i)) for i, n in enumerate(("x", "u", "p")))
    xdot = f(x, u, p)
    return ca.Function("f_jac", [x, u, p], [ca.jacobian(xdot, x), ca.jacobian(xdot, u)],
                       ["x", "u", "p"], ["A", "B"])


def jacobian_model(model: VehicleModel, x, u, p, description: str = "") -> LinearModel:
    """A = df/dx, B = df/du of the nonlinear model at (x, u, p), by algorithmic differentiation."""
    A, B = _jacobian_function(model.f)(x, u, p)
    return LinearModel(np.asarray(A, dtype=float), np.asarray(B, dtype=float), description=description)
