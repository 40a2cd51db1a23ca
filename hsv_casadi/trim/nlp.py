"""The trim NLP and its helper Functions, built once per model.

Decision vector: all states and controls w (:mod:`hsv_casadi.trim.layout`), scaled with
the model's variable scales (w = s * w_hat). A fixed variable has equal bounds (IPOPT turns
it into a parameter), so fixing or freeing one needs no rebuild. Equality rows are the
conditions of :mod:`hsv_casadi.trim.spec` in the scaled, dimensionless form of
docs/conventions.md (u_dot/g, V alpha_dot/g, q_dot Iyy/(m g L), eta_ddot/omega1^2,
eta_dot/omega1, theta_dot V/g; speed and h_dot relative to V); a released condition gets
infinite bounds. Inequalities are the model's own validity margins (its ``constraints``
Function, without the altitude rows: the trim fixes h), each divided by its scale; the
actuator limits are bounds. Flight condition, targets, nominal controls, objective weights
and the model parameters p are NLP parameters: one solver, many solves.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np
import numpy.typing as npt

from hsv_casadi.codegen import compiled_many, enabled, is_cached
from hsv_casadi.model.limits import FIXED_FREESTREAM_CONSTRAINTS, variable_scales
from hsv_casadi.model.vehicle import CHECKS, CONTROLS, VehicleModel
from hsv_casadi.trim.layout import N_W, ParameterLayout, split_w
from hsv_casadi.trim.spec import CONDITIONS, VARIABLES

#: The model margins the trim keeps >= 0 (h is fixed, so not the altitude's).
TRIM_CONSTRAINTS = FIXED_FREESTREAM_CONSTRAINTS


def trim_rows(model: VehicleModel) -> tuple[list[int], np.ndarray]:
    """The rows of :data:`TRIM_CONSTRAINTS` in the model's ``constraints`` and their scales (a
    trim's inequalities are those rows over their scales)."""
    rows = [model.constraint_names.index(n) for n in TRIM_CONSTRAINTS]
    return rows, np.array([model.constraint_scales[i] for i in rows])


#: Scales of the min-control objective (delta [rad], A_D, T0 [R]): the controls' variable scales.
CONTROL_SCALES = variable_scales(CONTROLS)
IPOPT_OPTIONS: dict[str, Any] = {
    "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-12,
    "ipopt.constr_viol_tol": 1e-12, "ipopt.acceptable_tol": 1e-9, "ipopt.acceptable_iter": 5,
    "ipopt.max_iter": 100, "ipopt.mu_strategy": "adaptive",
}


class FlatFunction:
    """A Function whose outputs come back as numpy arrays through one dense vector, evaluated
    through generated C.

    The concatenated output is evaluated through a ``casadi.FunctionBuffer`` over the compiled
    Function (:func:`hsv_casadi.codegen.compiled_many`; the VM where there is no compiler or
    generated C is off): a single trim's Newton steps and report cost a few microseconds each
    instead of the VM's hundred and more, and no casadi <-> numpy conversion. Compiling is worth it
    from the second trim of a process on (``worth_compiling``; one trim, the command line's, runs on
    the VM rather than wait seconds for the compiler) or where the library is cached already; each
    is compiled on its first call after that. :attr:`group` lists the Functions of one
    :class:`TrimFunctions`.
    """

    def __init__(self, fn: ca.Function, group: list[FlatFunction] | None = None,
                 worth_compiling: Callable[[], bool] = lambda: True) -> None:
        args = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
        outs: ca.SX | list[ca.SX] | tuple[ca.SX, ...] = fn(*args)  # a tuple when fn has several outputs
        outs = outs if isinstance(outs, (list, tuple)) else [outs]
        self.shapes = [(fn.size1_out(i), fn.size2_out(i)) for i in range(fn.n_out())]
        self.names: list[str] = fn.name_out()
        self.fn = fn
        self.flat = ca.Function(fn.name() + "_flat", args, [ca.vertcat(*(ca.vec(ca.densify(o)) for o in outs))])
        self._group = group if group is not None else []
        self._group.append(self)
        self._worth_compiling = worth_compiling
        self._ins: list[np.ndarray] = []
        self._out = np.zeros(0)
        self._eval: Any = None
        self.uses_c = False  #: evaluated through compiled C (known after the first call)
        self._lock = threading.Lock()

    @property
    def group(self) -> tuple[FlatFunction, ...]:
        """The Functions compiled together with this one."""
        return tuple(self._group)

    def _bind(self, fn: ca.Function) -> None:
        self._ins = [np.zeros(self.flat.numel_in(i)) for i in range(self.flat.n_in())]
        self._out = np.zeros(self.flat.numel_out(0))
        buffer, self._eval = fn.buffer()
        for i, a in enumerate(self._ins):
            # casadi's stub lists a size argument that its Python wrapper takes from the buffer itself
            buffer.set_arg(i, memoryview(a))  # type: ignore[call-arg, arg-type]
        buffer.set_res(0, memoryview(self._out))  # type: ignore[call-arg, arg-type]
        self._buffer = buffer  # the evaluation needs it alive
        self.uses_c = fn.class_name() == "External"


    def compile(self) -> None:
        """Bind the compiled Function now (the VM's where generated C is off or there is no compiler)."""
        with self._lock:
            if self._eval is None:
                self._bind(compiled_many([self.flat])[0])

    def __call__(self, *args: npt.ArrayLike) -> list[np.ndarray]:
        with self._lock:
            if self._eval is None and (self._worth_compiling() or is_cached(self.flat)):
                self._bind(compiled_many([self.flat])[0])
            if self._eval is None:  # on the VM, for now
                v = np.asarray(self.flat(*args), dtype=float).ravel()
            else:
                for slot, a in zip(self._ins, args, strict=True):
                    slot[:] = np.ravel(np.asarray(a, dtype=float))
                self._eval()
                v = self._out.copy()
        out, k = [], 0
        for r, c in self.shapes:
            out.append(v[k:k + r * c].reshape((r, c), order="F"))
            k += r * c
        return out

    def named(self, *args: npt.ArrayLike) -> dict[str, np.ndarray]:
        """The outputs by name."""
        return dict(zip(self.names, self(*args), strict=True))


class TrimFunctions:
    """The IPOPT solvers and the Functions the Newton paths and the result assembly call."""

    def __init__(self, model: VehicleModel, scales: np.ndarray) -> None:
        v = model.vehicle
        self.layout = ParameterLayout(model.f.size1_in(2))
        self.scales = scales
        rows, scales_g = trim_rows(model)
        g_scales = ca.DM(scales_g)
        lay = self.layout
        w_hat = ca.SX.sym("w_hat", N_W)
        w = w_hat * ca.DM(scales)
        x, u = split_w(w)
        P = ca.SX.sym("P", lay.size)
        V_c, tgt, u_nom, weights, p = P[lay.speed][0], P[lay.targets], P[lay.nominal], P[lay.weights], P[lay.model]
        xdot = model.f(x, u, p)
        out = model.outputs(x, u, p)
        names = model.outputs.name_out()
        o = dict(zip(names, out, strict=True))
        g_all = model.constraints(x, u, p)
        g_acc, L = v.mass.g, v.geometry.length
        mass, Iyy, omega = (p[model.p_index(n)] for n in ("mass", "Iyy", "omega"))
        target = dict(zip(CONDITIONS, ca.vertsplit(tgt), strict=True))
        rates = {
            "speed": (o["V"] - target["speed"]) / V_c,
            "h_dot": (xdot[0] - target["h_dot"]) / V_c,
            "u_dot": (xdot[1] - target["u_dot"]) / g_acc,
            "alpha_dot": V_c * (xdot[2] - target["alpha_dot"]) / g_acc,
            "theta_dot": V_c * (xdot[3] - target["theta_dot"]) / g_acc,
            "q_dot": (xdot[4] - target["q_dot"]) * Iyy / (mass * g_acc * L),
            "eta_dot": (xdot[5] - target["eta_dot"]) / omega,
            "eta_ddot": (xdot[6] - target["eta_ddot"]) / omega**2,
        }
        cond = ca.vertcat(*(rates[c] for c in CONDITIONS))
        ineq = g_all[rows] / g_scales
        du = (u - u_nom) / ca.DM(CONTROL_SCALES)
        J = weights[0] * ca.sumsqr(du) + weights[1] * u[2] / 1e3
        nlp = {"x": w_hat, "p": P, "f": J, "g": ca.vertcat(cond, ineq)}
        self.solver = ca.nlpsol("trim", "ipopt", nlp, IPOPT_OPTIONS)
        # Feasibility phase: the force conditions move into a least-squares objective (their
        # flags, 1 = targeted, are parameters) while the speed and flight path stay equalities
        # and the validity constraints stay hard. It finds a trim IPOPT's first phase missed,
        # and otherwise the valid point closest to trim, whose active constraints say why.
        flags = ca.SX.sym("flags", len(CONDITIONS) - 2)
        lsq = ca.sumsqr(flags * cond[2:]) + 1e-10 * J
        self.feasibility = ca.nlpsol(
            "trim_feasibility", "ipopt",
            {"x": w_hat, "p": ca.vertcat(P, flags), "f": lsq, "g": ca.vertcat(cond[:2], ineq)},
            {**IPOPT_OPTIONS, "ipopt.max_iter": 200})
        # everything a TrimPoint reports, from the model's own f, outputs and constraints, in one call
        #: trims done with these Functions (the Trimmer counts them): compiling pays from the second
        self.trims = 0
        group: list[FlatFunction] = []
        self.report = FlatFunction(ca.Function(
            "trim_report", [w_hat, P], [*out, xdot, g_all, cond, ineq, J], ["w_hat", "P"],
            [*names, "xdot", "constraints", "conditions", "inequalities", "objective"]), group, self.worth_compiling)
        self.newton_system = FlatFunction(ca.Function(
            "trim_newton_system", [w_hat, P], [cond, ineq, ca.jacobian(cond, w_hat)],
            ["w_hat", "P"], ["conditions", "inequalities", "jacobian"]), group, self.worth_compiling)
        lam = ca.SX.sym("lam", len(CONDITIONS))
        lagrangian = J + ca.dot(lam, cond)
        grad_L = ca.gradient(lagrangian, w_hat)
        self.kkt_gradient = FlatFunction(ca.Function(
            "trim_kkt_gradient", [w_hat, lam, P], [grad_L, cond, ineq, ca.jacobian(cond, w_hat)],
            ["w_hat", "lam", "P"], ["grad_L", "conditions", "inequalities", "jacobian"]), group, self.worth_compiling)
        self.kkt_system = FlatFunction(ca.Function(
            "trim_kkt_system", [w_hat, lam, P],
            [grad_L, cond, ineq, ca.jacobian(cond, w_hat), ca.hessian(lagrangian, w_hat)[0]],
            ["w_hat", "lam", "P"], ["grad_L", "conditions", "inequalities", "jacobian", "hess_L"]), group,
            self.worth_compiling)
        self.constraint_rows = rows

    def worth_compiling(self) -> bool:
        """Compile the helpers now: generated C is off (the VM's buffer is bound at once), or this
        is the second trim or later."""
        return not enabled() or self.trims > 1

    def checks(self, model: VehicleModel, w: np.ndarray, P: np.ndarray) -> dict[str, float]:
        """The model's validity checks at an unscaled w (for starting points), from the compiled
        report."""
        checks = self.report.named(w / self.scales, P)["checks"]
        return dict(zip(CHECKS, checks.ravel(), strict=True))


__all__ = ["CONTROL_SCALES", "IPOPT_OPTIONS", "TRIM_CONSTRAINTS", "VARIABLES", "FlatFunction", "TrimFunctions",
           "trim_rows"]
