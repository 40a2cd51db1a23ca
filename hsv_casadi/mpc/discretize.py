"""Discrete-time models for MPC: a step Function of the nonlinear graph, and zero-order hold.

``discretize(model, dt, method="rk4", substeps=k)`` returns a :class:`DiscreteModel` whose
``F(x, u, p) -> x_next`` integrates ``xdot = f(x, u, p)`` over ``dt`` with the control held,
by ``substeps`` explicit steps unrolled in one SX graph (so it maps, differentiates exactly
and code-generates), together with its Jacobians ``F_jac(x, u, p) -> (A_d, B_d)``.
``discretize_linear(lin, dt)`` is the exact zero-order-hold discretisation of a
:class:`~hsv_casadi.linearize.LinearModel` (block matrix exponential, ``scipy.linalg.expm``).

``check_sample_time(lin, dt, substeps)`` refuses a step an explicit RK4 step cannot take:
the step ``h = dt / substeps`` times the magnitude of the fastest eigenvalue of the linear
model must stay below 2.785, where RK4's stability region crosses the negative real axis.
It needs an operating point (``discretize`` builds the graph for any ``dt``); the export and
the RK4-based controllers (``method="rti"``, ``"ipopt"``) call it at their trim.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, TypeVar

import casadi as ca
import numpy as np
import numpy.typing as npt
from scipy.linalg import expm

from hsv_casadi.errors import InputError
from hsv_casadi.frozen import frozen_array
from hsv_casadi.linearize import LinearModel
from hsv_casadi.model.vehicle import VehicleModel

Method = Literal["rk4", "euler"]
#: what RK4 steps: CasADi symbols or a numeric matrix
Sym = TypeVar("Sym", ca.SX, ca.MX, ca.DM)
#: |lambda| h below which explicit RK4 is stable on the negative real axis (2.785...).
RK4_STABILITY = 2.785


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
        raise InputError(f"dt = {dt!r} s: the sample time must be a positive finite number of seconds",
                         argument="dt")
    if not (isinstance(substeps, int) and substeps >= 1):
        raise InputError(f"substeps = {substeps!r}: a whole number >= 1", argument="substeps")


def check_sample_time(system: LinearModel | npt.ArrayLike, dt: float, substeps: int = 1) -> None:
    """Refuse a sample time ``dt`` [s] at which ``substeps`` RK4 steps cannot follow the fastest mode.

    ``system`` is a :class:`~hsv_casadi.linearize.LinearModel` (e.g. ``hsv.linearize(model,
    trim_point)``) or its continuous-time state matrix A. Raises :class:`InputError` (argument
    ``"dt"``) when ``max |lambda(A)| dt / substeps > RK4_STABILITY``.
    """
    _check_dt(dt, substeps)
    A = system.A if isinstance(system, LinearModel) else np.asarray(system, dtype=float)
    fastest = float(np.max(np.abs(np.linalg.eigvals(A)), initial=0.0))
    if fastest * dt / substeps > RK4_STABILITY:
        raise InputError(f"dt = {dt:g} s: the fastest mode at this operating point is {fastest:.3g} rad/s, so the "
                         f"discrete model's RK4 step ({substeps} substep{'s' if substeps > 1 else ''} per sample) "
                         f"is unstable above {RK4_STABILITY * substeps / fastest:.3g} s; give a smaller dt",
                         argument="dt")


def rk4(f: ca.Function, x: Sym, u: Sym, p: Sym, dt: float, substeps: int = 1) -> Sym:
    """``substeps`` classical RK4 steps of ``xdot = f(x, u, p)`` over ``dt``, the control held."""
    h = dt / substeps
    for _ in range(substeps):
        k1 = f(x, u, p)
        k2 = f(x + 0.5 * h * k1, u, p)
        k3 = f(x + 0.5 * h * k2, u, p)
        k4 = f(x + h * k3, u, p)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def rk4_jacobians(f: ca.Function, x: ca.SX, u: ca.SX, p: ca.SX, dt: float, substeps: int = 1
                  ) -> tuple[ca.SX, ca.SX, ca.SX]:
    """:func:`rk4` and its Jacobians: ``(x_next, dx_next/dx, dx_next/du)``, by the forward
    sensitivities of the stages carried along as matrices, each stage's from ``f``'s own
    Jacobians at its point (``dk_i = J_x,i (dx_i) + (0, J_u,i)``, ``dx_i`` the stage point's).

    The same derivatives as ``ca.jacobian`` of :func:`rk4`'s expression (to round-off), in 38 %
    fewer SX instructions for the vehicle (17,305 against 27,785; about 30 % less time compiled):
    the Jacobian of ``f`` at four points and small matrix products, where differentiating the
    nested expression carries ten directions through four copies of ``f``."""
    xs, us, ps = (ca.SX.sym(n, f.size1_in(i)) for i, n in enumerate(("x", "u", "p")))
    y = f(xs, us, ps)
    f_jac = ca.Function(f"{f.name()}_jacobians", [xs, us, ps], ca.cse([y, ca.jacobian(y, xs), ca.jacobian(y, us)]))
    n, m = x.numel(), u.numel()
    h = dt / substeps
    Sx, Su = ca.SX.eye(n), ca.SX(n, m)  # d(the state)/d(x, u) at the substep's start
    for _ in range(substeps):
        k_sum, dkx_sum, dku_sum = ca.SX(n, 1), ca.SX(n, n), ca.SX(n, m)
        xi, dxi, dui = x, Sx, Su
        for weight, advance in ((1.0, 0.5), (2.0, 0.5), (2.0, 1.0), (1.0, 0.0)):
            k, Jx, Ju = f_jac(xi, u, p)
            dkx, dku = Jx @ dxi, Jx @ dui + Ju
            k_sum, dkx_sum, dku_sum = k_sum + weight * k, dkx_sum + weight * dkx, dku_sum + weight * dku
            xi, dxi, dui = x + advance * h * k, Sx + advance * h * dkx, Su + advance * h * dku
        x, Sx, Su = x + h / 6.0 * k_sum, Sx + h / 6.0 * dkx_sum, Su + h / 6.0 * dku_sum
    return x, Sx, Su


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
    """The nonlinear model stepped over ``dt`` by ``substeps`` RK4 (or explicit Euler) steps,
    built once per (dt, method, substeps) and kept on the model (building it takes about 0.1 s:
    exports, do-mpc models and tests ask for the same one again and again)."""
    _check_dt(dt, substeps)
    if method not in ("rk4", "euler"):
        raise InputError(f"method = {method!r}: use 'rk4' or 'euler'", argument="method")
    return model.derived(("discretize", float(dt), method, int(substeps)),
                         lambda: _discretize(model, float(dt), method, int(substeps)))


def _discretize(model: VehicleModel, dt: float, method: Method, substeps: int) -> DiscreteModel:
    f = model.f
    x = ca.SX.sym("x", f.size1_in(0))
    u = ca.SX.sym("u", f.size1_in(1))
    p = ca.SX.sym("p", f.size1_in(2))
    if method == "euler":
        h = dt / substeps
        xk = x
        for _ in range(substeps):
            xk = xk + h * f(xk, u, p)
        x_next = ca.cse(xk)
        jacobians = [ca.jacobian(x_next, x), ca.jacobian(x_next, u), x_next]
    else:
        x_next, A_d, B_d = rk4_jacobians(f, x, u, p, dt, substeps)
        jacobians = [A_d, B_d, x_next]
        x_next = ca.cse(rk4(f, x, u, p, dt, substeps))
    F = ca.Function("F", [x, u, p], [x_next], ["x", "u", "p"], ["x_next"])
    F_jac = ca.Function("F_jac", [x, u, p], ca.cse(jacobians), ["x", "u", "p"], ["A_d", "B_d", "x_next"])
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
