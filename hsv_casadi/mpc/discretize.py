"""Discrete-time models for MPC: a step Function of the nonlinear graph, and zero-order hold.

``discretize(model, dt, method="rk4", substeps=k)`` returns a :class:`DiscreteModel` whose
``F(x, u, p) -> x_next`` integrates ``xdot = f(x, u, p)`` over ``dt`` with the control held,
by ``substeps`` explicit steps unrolled in one SX graph (so it maps, differentiates exactly
and code-generates), together with its Jacobians ``F_jac(x, u, p) -> (A_d, B_d)``.
``discretize_linear(lin, dt)`` is the exact zero-order-hold discretisation of a
:class:`~hsv_casadi.linearize.LinearModel` (block matrix exponential, ``scipy.linalg.expm``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import casadi as ca
import numpy as np
from scipy.linalg import expm

from hsv_casadi.errors import InputError
from hsv_casadi.frozen import frozen_array
from hsv_casadi.linearize import LinearModel
from hsv_casadi.model.vehicle import VehicleModel

Method = Literal["rk4", "euler"]


@dataclass(frozen=True, eq=False)
class DiscreteModel:
    """x_next = F(x, u, p) over one sample ``dt`` [s], with its exact Jacobians."""

    F: ca.Function  #: F(x, u, p) -> x_next
    F_jac: ca.Function  #: F_jac(x, u, p) -> (A_d, B_d, x_next)
    dt: float  #: [s]
    method: str
    substeps: int


def _check_dt(dt: float, substeps: int) -> None:
    if not (math.isfinite(dt) and dt > 0.0):
        raise InputError(f"dt = {dt!r} s: the sample time must be a positive finite number of seconds")
    if not (isinstance(substeps, int) and substeps >= 1):
        raise InputError(f"substeps = {substeps!r}: a whole number >= 1")


def rk4(f: ca.Function, x: Any, u: Any, p: Any, dt: float, substeps: int = 1) -> Any:
    """``substeps`` classical RK4 steps of ``xdot = f(x, u, p)`` over ``dt``, the control held."""
    h = dt / substeps
    for _ in range(substeps):
        k1 = f(x, u, p)
        k2 = f(x + 0.5 * h * k1, u, p)
        k3 = f(x + 0.5 * h * k2, u, p)
        k4 = f(x + h * k3, u, p)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def step_function(model: VehicleModel, dt: float, substeps: int = 1) -> ca.Function:
    """The RK4 step ``F(x, u, p) -> x_next`` alone (no Jacobians), built once per dt and substeps
    and kept on the model."""
    _check_dt(dt, substeps)

    def build() -> ca.Function:
        f = model.f
        x = ca.SX.sym("x", f.size1_in(0))
        u = ca.SX.sym("u", f.size1_in(1))
        p = ca.SX.sym("p", f.size1_in(2))
        return ca.Function("F", [x, u, p], [ca.cse(rk4(f, x, u, p, dt, substeps))], ["x", "u", "p"],
                           ["x_next"])

    return model.derived(("rk4_step", float(dt), substeps), build)


def discretize(model: VehicleModel, dt: float, method: Method = "rk4", substeps: int = 1) -> DiscreteModel:
    """The nonlinear model stepped over ``dt`` by ``substeps`` RK4 (or explicit Euler) steps."""
    _check_dt(dt, substeps)
    if method not in ("rk4", "euler"):
        raise InputError(f"method = {method!r}: use 'rk4' or 'euler'")
    f = model.f
    x = ca.SX.sym("x", f.size1_in(0))
    u = ca.SX.sym("u", f.size1_in(1))
    p = ca.SX.sym("p", f.size1_in(2))
    h = dt / substeps
    xk = x
    for _ in range(substeps):
        if method == "euler":
            xk = xk + h * f(xk, u, p)
        else:
            k1 = f(xk, u, p)
            k2 = f(xk + 0.5 * h * k1, u, p)
            k3 = f(xk + 0.5 * h * k2, u, p)
            k4 = f(xk + h * k3, u, p)
            xk = xk + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    x_next = ca.cse(xk)
    F = ca.Function("F", [x, u, p], [x_next], ["x", "u", "p"], ["x_next"])
    F_jac = ca.Function("F_jac", [x, u, p], ca.cse([ca.jacobian(x_next, x), ca.jacobian(x_next, u), x_next]),
                        ["x", "u", "p"], ["A_d", "B_d", "x_next"])
    return DiscreteModel(F, F_jac, float(dt), method, substeps)


@dataclass(frozen=True, eq=False)
class DiscreteLinearModel:
    """dx_next = A_d dx + B_d du (perturbations about the linear model's operating point)."""

    A_d: np.ndarray
    B_d: np.ndarray
    dt: float  #: [s]
    continuous: LinearModel

    def __post_init__(self) -> None:
        object.__setattr__(self, "A_d", frozen_array(self.A_d))
        object.__setattr__(self, "B_d", frozen_array(self.B_d))


def discretize_linear(lin: LinearModel, dt: float) -> DiscreteLinearModel:
    """Exact zero-order hold: expm([[A, B], [0, 0]] dt) = [[A_d, B_d], [0, I]]."""
    _check_dt(dt, 1)
    n, m = lin.B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = lin.A
    M[:n, n:] = lin.B
    E = expm(M * dt)
    return DiscreteLinearModel(E[:n, :n], E[:n, n:], float(dt), lin)
