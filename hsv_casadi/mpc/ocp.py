"""Ready MPC problems about a trim: linear MPC, real-time-iteration NMPC, and IPOPT.

``ocp(model, trim_point, settings, method=...)`` (or ``ocp(model, trim_point, horizon=50,
dt=0.02, ...)`` with fields of :class:`~hsv_casadi.mpc.settings.MPCSettings` by name) returns a
controller whose ``step(x, reference)`` gives the input to apply now:

* ``method="linear"``: the trim's exact linearisation (``hsv.linearize``), discretised by
  zero-order hold (``discretize_linear``), condensed into a dense QP in the inputs only
  (:mod:`hsv_casadi.mpc.condense`). Its Hessian and constraint matrix are constant, factored
  once; each sample solves the QP by the dual active-set method of :mod:`hsv_casadi.mpc.qp`,
  warm-started with the previous working set.
* ``method="rti"``: nonlinear MPC by real-time iteration (Diehl et al. 2005): one
  Gauss-Newton SQP step per sample on the multiple-shooting problem of the RK4 step
  ``F(x, u, p)`` (:func:`~hsv_casadi.mpc.discretize.discretize`). The discrete Jacobians
  and the linearised validity margins at every node come from one Function mapped over the
  horizon and compiled to C (:func:`hsv_casadi.codegen.compiled`); the linearised problem
  is condensed and solved by the same QP solver; the trajectory is shifted by one sample
  to start the next (warm start).
* ``method="ipopt"``: the same multiple-shooting NLP, solved to convergence by IPOPT at
  each sample, warm-started from the shifted previous solution: the general fallback.

All three work in the scaled variables of :mod:`hsv_casadi.mpc.scaling` about the trim,
``x_hat = (x - x_trim) / s_x``, ``u_hat = (u - u_trim) / s_u``; the weights ``Q`` and ``R``
of the settings weight those (dimensionless). An integral state ``z`` of the angle-of-attack
error (``z_{k+1} = z_k + dt (alpha_hat_k - alpha_hat_ref)``, weight ``Q["alpha_integral"]``)
gives offset-free tracking when the plant differs from the model (k_aero != 1).

The settings' ``constraints`` name what the OCP keeps on every node besides the input bounds:
validity margins of ``model.constraints`` (``"margins"`` for all of them, or by name:
``combustor_unchoked``, ``diffuser_started``, ..., >= 0; docs/conventions.md, "Validity") and
states whose ``model.bounds`` apply (``alpha``, ``q``, ...). All constraints are hard.
``terminal="lqr"`` puts the cost-to-go of the discrete LQR of the trim's linear model
(Riccati equation) on the last node. The RK4-based methods refuse a sample time at which one
RK4 step cannot follow the trim's fastest mode (:func:`~hsv_casadi.mpc.discretize.check_sample_time`).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any, Literal

import casadi as ca
import numpy as np
import numpy.typing as npt
from scipy.linalg import solve_discrete_are

from hsv_casadi.codegen import compiled
from hsv_casadi.errors import InputError, PhysicsError
from hsv_casadi.frozen import frozen_array
from hsv_casadi.linearize import LinearModel, linearize
from hsv_casadi.model.vehicle import CONTROLS, STATES, VehicleModel
from hsv_casadi.mpc.blas import one_blas_thread, single_threaded_blas
from hsv_casadi.mpc.condense import (
    Prediction,
    gradient,
    hessian,
    node_rows,
    on_nodes,
    predict,
    state_rows,
    weighted,
)
from hsv_casadi.mpc.discretize import check_sample_time, discretize_linear, rk4, rk4_jacobians
from hsv_casadi.mpc.qp import DenseQP
from hsv_casadi.mpc.scaling import Scaling, scaled_margins, scaling
from hsv_casadi.mpc.settings import DEFAULT_SETTINGS, MARGINS, MPCSettings, SampledBySettings
from hsv_casadi.threads import serialized
from hsv_casadi.trim.result import TrimPoint

Method = Literal["linear", "rti", "ipopt"]
METHODS: tuple[Method, ...] = ("linear", "rti", "ipopt")
ALPHA = STATES.index("alpha")
N_X, N_U = len(STATES), len(CONTROLS)
#: the prediction's state: the model's seven, then the integral of the alpha error
N_AUG = N_X + 1


@dataclass(frozen=True, eq=False)
class MPCStep:
    """One sample of a controller, internal units."""

    u: np.ndarray  #: the input to apply now [delta rad, A_D -, T0 R]
    solve_time: float  #: wall time of the step [s], linearisation and QP included
    #: QP active-set iterations (IPOPT iterations for method "ipopt"; 0 where the tracking MPCs'
    #: unconstrained Riccati solution met every constraint, :mod:`hsv_casadi.mpc.riccati`)
    iterations: int
    active: int  #: constraints active in the QP (nodes x rows)
    predicted_x: np.ndarray  #: predicted states over the horizon, (horizon + 1) x 7
    predicted_u: np.ndarray  #: planned inputs, horizon x 3
    #: ``"ok"``, or the solver's words when it found no solution and the step fell back
    status: str = "ok"

    def __post_init__(self) -> None:
        for name in ("u", "predicted_x", "predicted_u"):
            object.__setattr__(self, name, frozen_array(getattr(self, name)))

    @classmethod
    def owning(cls, u: np.ndarray, iterations: int, active: int, predicted_x: np.ndarray, predicted_u: np.ndarray,
               status: str = "ok") -> MPCStep:
        """A step of arrays its caller made for it and hands over: made read-only where they are,
        not copied as ``__init__`` copies them; the solve time 0 until :meth:`finished`. The
        caller's contract: float64 arrays (checked) that nothing else holds or writes to, nor
        their base where they are views (not checked: the controllers pass results of arithmetic
        on the step's own temporaries)."""
        new = object.__new__(cls)
        for name, a in (("u", u), ("predicted_x", predicted_x), ("predicted_u", predicted_u)):
            if a.dtype != np.float64:
                raise TypeError(f"MPCStep.owning: {name} is {a.dtype}, not float64")
            a.setflags(write=False)
            new.__dict__[name] = a
        new.__dict__.update(solve_time=0.0, iterations=int(iterations), active=int(active), status=status)
        return new

    def finished(self, solve_time: float, u: npt.ArrayLike | None = None, status: str | None = None) -> MPCStep:
        """This step with its wall time, and the input the plant gets and its status where they
        changed (a guard moved it): its plan's arrays, read-only copies already, shared rather than
        copied again as ``dataclasses.replace`` would (a sub-millisecond step notices). It does not
        run ``__init__``: the new input is frozen here as ``__post_init__`` would."""
        new = object.__new__(type(self))
        new.__dict__.update(self.__dict__)
        new.__dict__["solve_time"] = float(solve_time)
        if u is not None:
            new.__dict__["u"] = frozen_array(u)
        if status is not None:
            new.__dict__["status"] = status
        return new


def augment(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """A, B of the scaled model (stacked over leading axes, or one pair) with the alpha-error
    integral appended as the last state: ``z_next = z + dt alpha_hat`` (less the reference,
    which enters as an offset)."""
    Aa = np.zeros((*A.shape[:-2], N_AUG, N_AUG))
    Aa[..., :N_X, :N_X] = A
    Aa[..., N_X, ALPHA] = dt
    Aa[..., N_X, N_X] = 1.0
    Ba = np.zeros((*B.shape[:-2], N_AUG, B.shape[-1]))
    Ba[..., :N_X, :] = B
    return Aa, Ba


def _stack(bounds: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Blocks of bounds b0 + b_x x_0 + b_ref ref stacked into one (b0, b_x, b_ref)."""
    b0, b_x, b_ref = zip(*bounds, strict=True)
    return np.concatenate(b0), np.vstack(b_x), np.concatenate(b_ref)


def expand_constraints(model: VehicleModel, names: tuple[str, ...]) -> tuple[str, ...]:
    """The settings' constraint names for this model: ``"margins"`` expanded, each name once."""
    known = (*model.constraint_names, *STATES)
    out: list[str] = []
    for n in names:
        if n != MARGINS and n not in known:
            raise InputError(f"constraints: unknown name {n!r}; use validity margins ({MARGINS!r} for all: "
                             f"{', '.join(model.constraint_names)}) or states ({', '.join(STATES)})",
                             argument="constraints")
        out.extend(model.constraint_names if n == MARGINS else (n,))
    return tuple(dict.fromkeys(out))


class _Controller(SampledBySettings):
    """What every method shares: settings, scaling, weights, constraints, the integral state."""

    method: Method
    settings: MPCSettings

    @serialized
    @one_blas_thread
    def __init__(self, model: VehicleModel, trim_point: TrimPoint, settings: MPCSettings = DEFAULT_SETTINGS) -> None:
        if not isinstance(settings, MPCSettings):
            raise InputError(f"settings = {settings!r}: an MPCSettings", argument="settings")
        if not trim_point.converged:
            raise PhysicsError(f"no converged trim to build an MPC about: {trim_point.reason}", limit="trim")
        self.model, self.trim_point, self.settings = model, trim_point, settings
        self.p = np.asarray(trim_point.p, dtype=float)  #: the model's parameter vector, the trim's
        self.scaling: Scaling = scaling(model, trim_point.x, trim_point.u)
        sc = self.scaling
        #: the weights as matrices: Q over the augmented state (the model's, then alpha_integral), R over the inputs
        self.Q = np.diag(settings.state_weights)
        self.R = np.diag(settings.input_weights)
        self.constraint_names = expand_constraints(model, settings.constraints)
        #: the validity margins kept, and c_hat(x_hat, u_hat, p) of them (scaled, scaled variables)
        self.margin_names = tuple(n for n in self.constraint_names if n in model.constraint_names)
        self.margins_hat = scaled_margins(model, sc, self.margin_names)
        self.bounded_state_indices = [STATES.index(n) for n in self.constraint_names if n in STATES]
        lo = np.array([model.bounds[STATES[i]][0] for i in self.bounded_state_indices])
        hi = np.array([model.bounds[STATES[i]][1] for i in self.bounded_state_indices])
        s = sc.s_x[self.bounded_state_indices]
        self.x_lo = (lo - sc.x0[self.bounded_state_indices]) / s
        self.x_hi = (hi - sc.x0[self.bounded_state_indices]) / s
        self.u_lo = sc.scale_u([model.bounds[n][0] for n in CONTROLS])
        self.u_hi = sc.scale_u([model.bounds[n][1] for n in CONTROLS])
        # the trim's linear model, scaled and discretised; the integral state appended
        self.linear_model: LinearModel = linearize(model, trim_point)
        zoh = discretize_linear(self.linear_model, self.dt)
        self.A_trim, self.B_trim = augment(*sc.scale_linear(zoh.A_d, zoh.B_d), self.dt)
        #: the weight of the last node: the LQR cost-to-go, or Q
        self.Q_terminal = self._lqr_cost_to_go() if settings.terminal == "lqr" else self.Q.copy()
        self.z = 0.0  # the integral of the alpha error (scaled), the controller's own state
        self.last: MPCStep | None = None

    def _lqr_cost_to_go(self) -> np.ndarray:
        """The discrete-time LQR cost-to-go of the augmented trim model (Riccati equation)."""
        try:
            cost_to_go = solve_discrete_are(self.A_trim, self.B_trim, self.Q, self.R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise InputError(f"terminal='lqr': the Riccati equation has no stabilising solution for these "
                             f"weights ({exc}); weight the unstable and integral states, or use terminal='none'",
                             argument="terminal") from None
        return 0.5 * (cost_to_go + cost_to_go.T)

    def _alpha_ref_hat(self, reference: Mapping[str, float] | None) -> float:
        """The scaled alpha reference (the only tracked signal; the other states regulate to the trim)."""
        if not reference:
            return 0.0
        unknown = set(reference) - {"alpha"}
        if unknown:
            raise InputError(f"reference: only 'alpha' [rad] can be commanded, got {sorted(unknown)[0]!r}",
                             argument="reference")
        return float((reference["alpha"] - self.scaling.x0[ALPHA]) / self.scaling.s_x[ALPHA])

    def reset(self) -> None:
        """Forget the integral state and the warm start."""
        self.z = 0.0
        self.last = None

    @serialized
    def step(self, x: npt.ArrayLike, reference: Mapping[str, float] | None = None) -> MPCStep:
        """The input to apply now at the measured state ``x`` (internal units), tracking
        ``reference`` (``{"alpha": rad}``; default: regulate to the trim). ``solve_time`` is the
        step's whole wall time."""
        t0 = time.perf_counter()
        with single_threaded_blas():
            out = self._step(np.asarray(x, dtype=float).ravel(), reference)
        self.last = out.finished(time.perf_counter() - t0)
        return self.last

    def _step(self, x: np.ndarray, reference: Mapping[str, float] | None) -> MPCStep:
        raise NotImplementedError

    def _advance_integral(self, x_hat: np.ndarray, alpha_ref_hat: float) -> None:
        self.z += self.dt * (float(x_hat[ALPHA]) - alpha_ref_hat)


class LinearMPC(_Controller):
    """Condensed linear MPC on the trim's zero-order-hold model (see the module docstring)."""

    method = "linear"

    @serialized
    @one_blas_thread
    def __init__(self, model: VehicleModel, trim_point: TrimPoint, settings: MPCSettings = DEFAULT_SETTINGS) -> None:
        super().__init__(model, trim_point, settings)
        N = self.horizon
        d = np.zeros(N_AUG)
        d[-1] = -self.dt  # a unit scaled alpha reference enters through the integral only
        # x_k = Phi_k x_0 + Gam_k U + phi_k ref, k = 0..N (ref: the scaled alpha reference)
        A_k, B_k = np.broadcast_to(self.A_trim, (N, N_AUG, N_AUG)), np.broadcast_to(self.B_trim, (N, N_AUG, N_U))
        pred = predict(A_k, B_k, np.broadcast_to(d, (N, N_AUG)))
        assert pred.Phi is not None
        Phi = pred.Phi
        H = hessian(pred.Gam, A_k, B_k, self.Q, self.Q_terminal, np.diag(self.R))
        W = weighted(pred.Gam, self.Q, self.Q_terminal)
        ref_unit = np.zeros((N, N_AUG))
        ref_unit[:, ALPHA] = 1.0
        self._g_x = W.T @ Phi[1:].reshape(N * N_AUG, N_AUG)
        self._g_ref = W.T @ (pred.phi[1:] - ref_unit).reshape(-1)
        # constraints lb <= G U <= ub, each bound affine in (x_0, ref): b0 + b_x x_0 + b_ref ref.
        # margins on (x_k, u_k), k = 0..N-1, linearised at the trim; state bounds on x_1..x_N; input bounds
        rows: list[np.ndarray] = []
        lo: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        hi: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        c0, Cx, Cu = self._margin_linearisation()
        nm = c0.size
        if nm:
            Cx_k, Cu_k = np.broadcast_to(Cx, (N, nm, N_X)), np.broadcast_to(Cu, (N, nm, N_U))
            rows.append(node_rows(Cx_k, Cu_k, pred.Gam))
            lo.append((np.tile(-c0, N), -on_nodes(Cx_k, Phi).reshape(N * nm, N_AUG),
                       -on_nodes(Cx_k, pred.phi).reshape(-1)))
            hi.append((np.full(N * nm, np.inf), np.zeros((N * nm, N_AUG)), np.zeros(N * nm)))
        sel = self.bounded_state_indices
        if sel:
            rows.append(state_rows(pred.Gam, sel))
            free = (-Phi[1:, sel].reshape(N * len(sel), N_AUG), -pred.phi[1:, sel].reshape(-1))
            lo.append((np.tile(self.x_lo, N), *free))
            hi.append((np.tile(self.x_hi, N), *free))
        rows.append(np.eye(N * N_U))
        constant = (np.zeros((N * N_U, N_AUG)), np.zeros(N * N_U))
        lo.append((np.tile(self.u_lo, N), *constant))
        hi.append((np.tile(self.u_hi, N), *constant))
        self.G = np.vstack(rows)
        self._lb, self._ub = _stack(lo), _stack(hi)
        self.qp = DenseQP(H, self.G)
        self._prediction: Prediction = pred

    def _margin_linearisation(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Scaled margins c0 + C_x x_hat + C_u u_hat at the trim (x_hat = 0, u_hat = 0)."""
        if not self.margin_names:
            return np.zeros(0), np.zeros((0, N_X)), np.zeros((0, N_U))
        xh = ca.SX.sym("x_hat", N_X)
        uh = ca.SX.sym("u_hat", N_U)
        c = self.margins_hat(xh, uh, ca.DM(self.p))
        jac = ca.Function("margin_jac", [xh, uh], [c, ca.jacobian(c, xh), ca.jacobian(c, uh)])
        c0, Cx, Cu = (np.asarray(v, dtype=float) for v in jac(np.zeros(N_X), np.zeros(N_U)))
        return c0.ravel(), Cx, Cu

    def _step(self, x: np.ndarray, reference: Mapping[str, float] | None) -> MPCStep:
        """The input to apply at state ``x`` (internal units), tracking ``reference`` (alpha [rad])."""
        t0 = time.perf_counter()
        ref = self._alpha_ref_hat(reference)
        x_hat = self.scaling.scale_x(x)
        xa = np.append(x_hat, self.z)
        g = self._g_x @ xa + self._g_ref * ref
        lb = self._lb[0] + self._lb[1] @ xa + self._lb[2] * ref
        ub = self._ub[0] + self._ub[1] @ xa + self._ub[2] * ref
        res = self.qp.solve(g, lb, ub)
        U = res.z.reshape(self.horizon, N_U)
        u_now = self.scaling.unscale_u(U[0])
        elapsed = time.perf_counter() - t0
        pred = self._prediction
        assert pred.Phi is not None
        X = (pred.Phi @ xa + pred.Gam @ res.z + pred.phi * ref)[:, :-1]
        self._advance_integral(x_hat, ref)
        self.last = MPCStep(u_now, elapsed, res.iterations, len(res.active),
                            self.scaling.unscale_x(X.T).T, self.scaling.unscale_u(U.T).T)
        return self.last


def stage_function(sc: Scaling, margins_hat: ca.Function, dt: float, substeps: int = 1) -> ca.Function:
    """``stage(x_hat, u_hat, p) -> (A, B, x_hat_next, c, C_x, C_u)``: one RK4 step of the scaled
    model with its Jacobians, and the scaled validity margins ``margins_hat`` (:func:`scaled_margins`)
    with theirs, at one node."""
    xh = ca.SX.sym("x_hat", N_X)
    uh = ca.SX.sym("u_hat", N_U)
    p = ca.SX.sym("p", sc.f_hat.size1_in(2))
    xk, A, B = rk4_jacobians(sc.f_hat, xh, uh, p, dt, substeps)
    c = margins_hat(xh, uh, p)
    outs = [A, B, xk, c, ca.jacobian(c, xh), ca.jacobian(c, uh)]
    return ca.Function("mpc_stage", [xh, uh, p], ca.cse(outs), ["x_hat", "u_hat", "p"],
                       ["A", "B", "x_hat_next", "c", "C_x", "C_u"])


class NonlinearMPC(_Controller):
    """Real-time-iteration NMPC on the RK4 step (see the module docstring)."""

    method = "rti"

    @serialized
    @one_blas_thread
    def __init__(self, model: VehicleModel, trim_point: TrimPoint, settings: MPCSettings = DEFAULT_SETTINGS) -> None:
        super().__init__(model, trim_point, settings)
        check_sample_time(self.linear_model, self.dt)
        stage = stage_function(self.scaling, self.margins_hat, self.dt)
        mapped = stage.map(self.horizon)
        self.stage = stage
        self.stages = compiled(mapped)
        self._xbar = np.zeros((self.horizon + 1, N_AUG))  # the guess, scaled and augmented
        self._ubar = np.zeros((self.horizon, N_U))
        self._active: tuple[int, ...] = ()

    def reset(self) -> None:
        super().reset()
        self._xbar[:] = 0.0
        self._ubar[:] = 0.0
        self._active = ()

    def _step(self, x: np.ndarray, reference: Mapping[str, float] | None) -> MPCStep:
        """One real-time iteration at state ``x`` (internal units); returns the input to apply now."""
        t0 = time.perf_counter()
        N, n, nu = self.horizon, N_X, N_U
        ref = self._alpha_ref_hat(reference)
        x_hat = self.scaling.scale_x(x)
        xbar, ubar = self._xbar, self._ubar
        xbar[0, :n] = x_hat
        xbar[0, n] = self.z
        out = self.stages(xbar[:N, :n].T, ubar.T, self.p)
        A_s, B_s, xn, c, Cx, Cu = (np.asarray(v, dtype=float) for v in out)
        A, B = augment(A_s.reshape(n, N, n).transpose(1, 0, 2), B_s.reshape(n, N, nu).transpose(1, 0, 2), self.dt)
        defect = np.empty((N, N_AUG))
        defect[:, :n] = xn.T - xbar[1:, :n]
        defect[:, n] = xbar[:N, n] + self.dt * (xbar[:N, ALPHA] - ref) - xbar[1:, n]
        # condense: dx_k = phi_k + Gam_k dU
        pred = predict(A, B, defect, initial_state=False)
        r_diag = np.diag(self.R)
        H = hessian(pred.Gam, A, B, self.Q, self.Q_terminal, r_diag)
        e = xbar[1:] + pred.phi[1:]
        e[:, ALPHA] -= ref
        g = gradient(pred.Gam, self.Q, self.Q_terminal, e) + np.tile(r_diag, N) * ubar.reshape(-1)
        # constraints
        rows, lo, hi = [], [], []
        nm = len(self.margin_names)
        if nm:
            Cx_k = Cx.reshape(nm, N, n).transpose(1, 0, 2)  # N x nm x n
            Cu_k = Cu.reshape(nm, N, nu).transpose(1, 0, 2)
            rows.append(node_rows(Cx_k, Cu_k, pred.Gam))
            lo.append(-(c.T + on_nodes(Cx_k, pred.phi)).reshape(-1))
            hi.append(np.full(N * nm, np.inf))
        sel = self.bounded_state_indices
        if sel:
            rows.append(state_rows(pred.Gam, sel))
            base = xbar[1:, sel] + pred.phi[1:, sel]
            lo.append((self.x_lo[None, :] - base).reshape(-1))
            hi.append((self.x_hi[None, :] - base).reshape(-1))
        rows.append(np.eye(N * nu))
        lo.append((self.u_lo[None, :] - ubar).reshape(-1))
        hi.append((self.u_hi[None, :] - ubar).reshape(-1))
        Gc = np.vstack(rows)
        self.qp = DenseQP(H)
        self.qp.active = self._active
        res = self.qp.solve(g, np.concatenate(lo), np.concatenate(hi), G=Gc)
        self._active = res.active
        dU = res.z.reshape(N, nu)
        ubar += dU
        xbar += pred.phi + (pred.Gam @ res.z)
        u_now = self.scaling.unscale_u(ubar[0])
        X, U = xbar[:, :n].copy(), ubar.copy()
        # shift for the next sample
        xbar[:-1] = xbar[1:].copy()
        ubar[:-1] = ubar[1:].copy()
        self._advance_integral(x_hat, ref)
        elapsed = time.perf_counter() - t0
        self.last = MPCStep(u_now, elapsed, res.iterations, len(res.active), self.scaling.unscale_x(X.T).T,
                            self.scaling.unscale_u(U.T).T)
        return self.last


class IpoptMPC(_Controller):
    """The multiple-shooting NLP solved by IPOPT at every sample, warm-started (the fallback)."""

    method = "ipopt"

    @serialized
    @one_blas_thread
    def __init__(self, model: VehicleModel, trim_point: TrimPoint, settings: MPCSettings = DEFAULT_SETTINGS, *,
                 ipopt_options: Mapping[str, Any] | None = None) -> None:
        super().__init__(model, trim_point, settings)
        check_sample_time(self.linear_model, self.dt)
        N, na, nu, n = self.horizon, N_AUG, N_U, N_X
        sc = self.scaling
        X = ca.SX.sym("X", na, N + 1)
        U = ca.SX.sym("U", nu, N)
        # the NLP's parameter: the initial state (scaled, augmented), the scaled alpha reference, the model's p
        nlp_param = ca.SX.sym("nlp_param", na + 1 + self.p.size)
        x0_hat, ref, p = nlp_param[:na], nlp_param[na], nlp_param[na + 1:]
        xs, us, ps = ca.SX.sym("x_hat", n), ca.SX.sym("u_hat", nu), ca.SX.sym("p", self.p.size)
        F_hat = ca.Function("F_hat", [xs, us, ps], [ca.cse(rk4(sc.f_hat, xs, us, ps, self.dt, 1))])
        nm = len(self.margin_names)
        J = ca.SX(0)
        g = [X[:, 0] - x0_hat]
        lbg, ubg = [np.zeros(na)], [np.zeros(na)]
        Qd = ca.DM(self.Q)
        x_ref = ca.vertcat(*[ref if i == ALPHA else 0 for i in range(na)])
        r_sqrt = ca.sqrt(ca.DM(np.diag(self.R)))
        for k in range(N):
            xk, uk = X[:n, k], U[:, k]
            nxt = ca.vertcat(F_hat(xk, uk, p), X[n, k] + self.dt * (X[ALPHA, k] - ref))
            g.append(X[:, k + 1] - nxt)
            lbg.append(np.zeros(na))
            ubg.append(np.zeros(na))
            if nm:
                g.append(self.margins_hat(xk, uk, p))
                lbg.append(np.zeros(nm))
                ubg.append(np.full(nm, np.inf))
            e = X[:, k + 1] - x_ref
            W = Qd if k < N - 1 else ca.DM(self.Q_terminal)
            J += ca.bilin(W, e, e) + ca.sumsqr(r_sqrt * uk)
        w = ca.vertcat(ca.vec(X), ca.vec(U))
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.warm_start_init_point": "yes", "ipopt.tol": 1e-8, **(ipopt_options or {})}
        self.solver = ca.nlpsol("mpc_ipopt", "ipopt", {"x": w, "p": nlp_param, "f": J, "g": ca.vertcat(*g)}, opts)
        lbx = np.full((na, N + 1), -np.inf)
        ubx = np.full((na, N + 1), np.inf)
        for j, i in enumerate(self.bounded_state_indices):
            lbx[i, 1:], ubx[i, 1:] = self.x_lo[j], self.x_hi[j]
        self._lbx = np.concatenate([lbx.T.reshape(-1), np.tile(self.u_lo, N)])
        self._ubx = np.concatenate([ubx.T.reshape(-1), np.tile(self.u_hi, N)])
        self._lbg, self._ubg = np.concatenate(lbg), np.concatenate(ubg)
        self._w = np.zeros(w.numel())
        self._lam_g = np.zeros(self._lbg.size)

    def reset(self) -> None:
        super().reset()
        self._w[:] = 0.0
        self._lam_g[:] = 0.0

    def _step(self, x: np.ndarray, reference: Mapping[str, float] | None) -> MPCStep:
        t0 = time.perf_counter()
        N, na, nu, n = self.horizon, N_AUG, N_U, N_X
        ref = self._alpha_ref_hat(reference)
        x_hat = self.scaling.scale_x(x)
        xa = np.append(x_hat, self.z)
        sol = self.solver(x0=self._w, lam_g0=self._lam_g, p=np.concatenate([xa, [ref], self.p]),
                          lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg)
        stats = self.solver.stats()
        if not stats["success"]:
            raise PhysicsError(f"the MPC's NLP has no solution at this state (IPOPT: {stats['return_status']})",
                               limit="mpc infeasible")
        w = np.asarray(sol["x"], dtype=float).ravel()
        X = w[: na * (N + 1)].reshape(N + 1, na)
        U = w[na * (N + 1):].reshape(N, nu)
        u_now = self.scaling.unscale_u(U[0])
        # shift
        Xs = np.vstack([X[1:], X[-1:]])
        Us = np.vstack([U[1:], U[-1:]])
        self._w = np.concatenate([Xs.reshape(-1), Us.reshape(-1)])
        self._lam_g = np.asarray(sol["lam_g"], dtype=float).ravel()
        self._advance_integral(x_hat, ref)
        g = np.asarray(sol["g"]).ravel()
        active = int(np.sum(np.isfinite(self._ubg) & (g <= self._lbg + 1e-7) & (self._ubg > self._lbg)))
        self.last = MPCStep(u_now, time.perf_counter() - t0, int(stats["iter_count"]), active,
                            self.scaling.unscale_x(X[:, :n].T).T, self.scaling.unscale_u(U.T).T)
        return self.last


Controller = LinearMPC | NonlinearMPC | IpoptMPC
_SETTING_NAMES = tuple(f.name for f in fields(MPCSettings))


def ocp(model: VehicleModel, trim_point: TrimPoint, settings: MPCSettings = DEFAULT_SETTINGS, *,
        method: Method = "rti", ipopt_options: Mapping[str, Any] | None = None,
        **changes: Any) -> Controller:
    """A ready MPC about ``trim_point`` (see the module docstring); ``step(x, reference)`` per sample.

    ``settings``: the problem (:class:`~hsv_casadi.mpc.settings.MPCSettings`); ``changes``:
    fields of it by name, replacing those of ``settings`` (``horizon=``, ``dt=``, ``Q=``, ``R=``,
    ``terminal=``, ``constraints=``; a weight mapping is merged with the defaults). ``method``:
    ``"linear"``, ``"rti"`` or ``"ipopt"`` (the RTI's stages run in generated C unless
    :func:`hsv_casadi.codegen.use_generated_c` is off); ``ipopt_options``: for ``method="ipopt"`` only.
    """
    if method not in METHODS:
        raise InputError(f"method = {method!r}: use 'linear', 'rti' or 'ipopt'", argument="method")
    for name in changes:
        if name not in _SETTING_NAMES:
            raise InputError(f"ocp: unknown setting {name!r}; the settings are {', '.join(_SETTING_NAMES)}",
                             argument=name)
    if not isinstance(settings, MPCSettings):
        raise InputError(f"settings = {settings!r}: an MPCSettings", argument="settings")
    if ipopt_options is not None and method != "ipopt":
        raise InputError(f"ipopt_options are for method='ipopt', not {method!r}", argument="ipopt_options")
    if changes:
        settings = replace(settings, **changes)
    if method == "linear":
        return LinearMPC(model, trim_point, settings)
    if method == "rti":
        return NonlinearMPC(model, trim_point, settings)
    return IpoptMPC(model, trim_point, settings, ipopt_options=ipopt_options)
