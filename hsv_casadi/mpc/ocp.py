"""Ready MPC problems about a trim: linear MPC, real-time-iteration NMPC, and IPOPT.

``ocp(model, trim_point, horizon, dt, Q, R, terminal="lqr", constraints=..., method=...)``
returns a controller whose ``step(x, reference)`` gives the control to apply now:

* ``method="linear"``: the trim's exact linearisation (``hsv.linearize``), discretised by
  zero-order hold (``discretize_linear``), condensed into a dense QP in the controls only.
  Its Hessian and constraint matrix are constant, factored once; each sample solves the QP
  by the dual active-set method of :mod:`hsv_casadi.mpc.qp`, warm-started with the
  previous working set.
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
``x_hat = (x - x_trim) / s_x``, ``u_hat = (u - u_trim) / s_u``; ``Q`` and ``R`` weight
those (dimensionless). An integral state ``z`` of the angle-of-attack error
(``z_{k+1} = z_k + dt (alpha_hat_k - alpha_hat_ref)``, weight ``Q["alpha_integral"]``)
gives offset-free tracking when the plant differs from the model (k_aero != 1).

``constraints`` names what the OCP keeps on every node besides the control bounds:
validity margins of ``model.constraints`` (``combustor_unchoked``, ``diffuser_started``, ...,
>= 0; docs/conventions.md, "Validity") and states whose ``model.bounds`` apply
(``alpha``, ``q``, ...). All constraints are hard. ``terminal="lqr"`` puts the cost-to-go
of the discrete LQR of the trim's linear model (Riccati equation) on the last node.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any, Literal

import casadi as ca
import numpy as np
from scipy.linalg import solve_discrete_are

from hsv_casadi.codegen import compiled
from hsv_casadi.errors import InputError, PhysicsError
from hsv_casadi.frozen import frozen_array
from hsv_casadi.linearize import linearize
from hsv_casadi.model.vehicle import CONTROLS, STATES, VehicleModel
from hsv_casadi.mpc.discretize import discretize_linear, rk4
from hsv_casadi.mpc.qp import DenseQP
from hsv_casadi.mpc.scaling import Scaling, scaling
from hsv_casadi.trim.result import TrimPoint

Method = Literal["linear", "rti", "ipopt"]
ALPHA = STATES.index("alpha")

#: Default weights on the scaled states (and the alpha-error integral), and on the scaled controls.
DEFAULT_Q: dict[str, float] = {"h": 0.0, "u": 1e-4, "alpha": 100.0, "theta": 0.0, "q": 1.0, "eta": 10.0,
                               "eta_dot": 1.0, "alpha_integral": 1000.0}
DEFAULT_R: dict[str, float] = {"delta": 3.0, "A_D": 30.0, "T0": 30.0}
#: States whose bounds the OCP keeps by default (the validity margins are kept too).
DEFAULT_STATE_BOUNDS = ("alpha", "q", "eta", "eta_dot")


def default_constraints(model: VehicleModel) -> tuple[str, ...]:
    """Every validity margin of the model, then the bounds of :data:`DEFAULT_STATE_BOUNDS`."""
    return (*model.constraint_names, *DEFAULT_STATE_BOUNDS)


@dataclass(frozen=True, eq=False)
class MPCStep:
    """One sample of a controller, internal units."""

    u: np.ndarray  #: the control to apply now [delta rad, A_D -, T0 R]
    solve_time: float  #: wall time of the step [s], linearisation and QP included
    iterations: int  #: QP active-set iterations (IPOPT iterations for method "ipopt")
    active: int  #: constraints active in the QP (nodes x rows)
    predicted_x: np.ndarray  #: predicted states over the horizon, (horizon + 1) x 7
    predicted_u: np.ndarray  #: planned controls, horizon x 3

    def __post_init__(self) -> None:
        for name in ("u", "predicted_x", "predicted_u"):
            object.__setattr__(self, name, frozen_array(getattr(self, name)))


_BLAS: list[Any] = []


def single_threaded_blas() -> Any:
    """A context holding BLAS to one thread (threadpoolctl, in the ``mpc`` extra), else a no-op.

    The QP data are small (150 x 400); a multi-threaded BLAS on a shared 2-core machine can
    stall such a product for 100+ ms while its threads wait for a core, the worst case a
    real-time loop cannot afford.
    """
    if not _BLAS:
        try:
            from threadpoolctl import ThreadpoolController

            _BLAS.append(ThreadpoolController())
        except ImportError:  # pragma: no cover - depends on the environment
            _BLAS.append(None)
    ctl = _BLAS[0]
    return contextlib.nullcontext() if ctl is None else ctl.limit(limits=1, user_api="blas")


def _weights(given: Any, default: Mapping[str, float], names: tuple[str, ...], what: str) -> np.ndarray:
    if given is None:
        given = default
    if isinstance(given, Mapping):
        unknown = set(given) - set(names)
        if unknown:
            raise InputError(f"{what}: unknown name {sorted(unknown)[0]!r}; the names are {', '.join(names)}")
        merged = {**default, **given}
        w = np.array([float(merged[n]) for n in names])
    else:
        w = np.asarray(given, dtype=float).ravel()
        if w.size != len(names):
            raise InputError(f"{what}: {len(names)} diagonal weights expected ({', '.join(names)}), got {w.size}")
    if not np.all(np.isfinite(w)) or np.any(w < 0.0):
        raise InputError(f"{what}: weights must be finite and >= 0")
    return w


class _Controller:
    """What every method shares: scaling, weights, constraints, the integral state."""

    method: str

    def __init__(self, model: VehicleModel, trim_point: TrimPoint, horizon: int, dt: float, Q: Any, R: Any,
                 terminal: str, constraints: tuple[str, ...] | None) -> None:
        if not (isinstance(horizon, int) and horizon >= 1):
            raise InputError(f"horizon = {horizon!r}: a whole number of samples >= 1")
        if not (math.isfinite(dt) and dt > 0.0):
            raise InputError(f"dt = {dt!r} s: the sample time must be a positive finite number of seconds")
        if terminal not in ("lqr", "none"):
            raise InputError(f"terminal = {terminal!r}: use 'lqr' or 'none'")
        if not trim_point.converged:
            raise PhysicsError(f"no converged trim to build an MPC about: {trim_point.reason}", limit="trim")
        self.model, self.trim_point, self.N, self.dt = model, trim_point, horizon, float(dt)
        self.p = np.asarray(trim_point.p, dtype=float)
        self.scaling: Scaling = scaling(model, trim_point.x, trim_point.u)
        sc = self.scaling
        self.q = _weights(Q, DEFAULT_Q, (*STATES, "alpha_integral"), "Q")
        self.r = _weights(R, DEFAULT_R, CONTROLS, "R")
        if np.any(self.r <= 0.0):
            raise InputError("R: every control weight must be > 0 (the QP needs a positive definite Hessian)")
        names = default_constraints(model) if constraints is None else tuple(constraints)
        known = (*model.constraint_names, *STATES)
        for n in names:
            if n not in known:
                raise InputError(f"constraints: unknown name {n!r}; use validity margins "
                                 f"({', '.join(model.constraint_names)}) or states ({', '.join(STATES)})")
        self.margin_rows = [model.constraint_names.index(n) for n in names if n in model.constraint_names]
        self.margin_scales = np.array([model.constraint_scales[i] for i in self.margin_rows])
        self.bounded_states = [STATES.index(n) for n in names if n in STATES]
        lo = np.array([model.bounds[STATES[i]][0] for i in self.bounded_states])
        hi = np.array([model.bounds[STATES[i]][1] for i in self.bounded_states])
        s = sc.s_x[self.bounded_states]
        self.x_lo = (lo - sc.x0[self.bounded_states]) / s
        self.x_hi = (hi - sc.x0[self.bounded_states]) / s
        ulo = np.array([model.bounds[n][0] for n in CONTROLS])
        uhi = np.array([model.bounds[n][1] for n in CONTROLS])
        self.u_lo, self.u_hi = sc.scale_u(ulo), sc.scale_u(uhi)
        self.constraint_names = names
        # the trim's linear model, scaled and discretised; the integral state appended
        lin = linearize(model, trim_point)
        zoh = discretize_linear(lin, dt)
        A, B = sc.scale_linear(zoh.A_d, zoh.B_d)
        self.A_trim, self.B_trim = self._augment(A, B)
        self.P = self._terminal_weight() if terminal == "lqr" else np.diag(self.q)
        self.terminal = terminal
        self.z = 0.0  # the integral of the alpha error (scaled), the controller's own state
        self.last: MPCStep | None = None
        single_threaded_blas()  # finds the BLAS libraries now (about 10 ms), not in the first step

    @property
    def na(self) -> int:
        return len(STATES) + 1

    def _augment(self, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = len(STATES)
        Aa = np.zeros((n + 1, n + 1))
        Aa[:n, :n] = A
        Aa[n, ALPHA] = self.dt
        Aa[n, n] = 1.0
        Ba = np.zeros((n + 1, B.shape[1]))
        Ba[:n] = B
        return Aa, Ba

    def _terminal_weight(self) -> np.ndarray:
        """The discrete-time LQR cost-to-go of the augmented trim model (Riccati equation)."""
        Q = np.diag(self.q)
        try:
            P = solve_discrete_are(self.A_trim, self.B_trim, Q, np.diag(self.r))
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise InputError(f"terminal='lqr': the Riccati equation has no stabilising solution for these "
                             f"weights ({exc}); weight the unstable and integral states, or use terminal='none'"
                             ) from None
        return 0.5 * (P + P.T)

    def _reference(self, reference: Mapping[str, float] | None) -> float:
        """The scaled alpha reference (the only tracked signal; the other states regulate to the trim)."""
        if not reference:
            return 0.0
        unknown = set(reference) - {"alpha"}
        if unknown:
            raise InputError(f"reference: only 'alpha' [rad] can be commanded, got {sorted(unknown)[0]!r}")
        return float((reference["alpha"] - self.scaling.x0[ALPHA]) / self.scaling.s_x[ALPHA])

    def reset(self) -> None:
        """Forget the integral state and the warm start."""
        self.z = 0.0
        self.last = None

    def step(self, x: Any, reference: Mapping[str, float] | None = None) -> MPCStep:
        """The control to apply now at the measured state ``x`` (internal units), tracking
        ``reference`` (``{"alpha": rad}``; default: regulate to the trim). ``solve_time`` is the
        step's whole wall time."""
        t0 = time.perf_counter()
        with single_threaded_blas():
            out = self._step(x, reference)
        self.last = replace(out, solve_time=time.perf_counter() - t0)
        return self.last

    def _step(self, x: Any, reference: Mapping[str, float] | None) -> MPCStep:
        raise NotImplementedError

    def _advance_integral(self, x_hat: np.ndarray, r_alpha: float) -> None:
        self.z += self.dt * (float(x_hat[ALPHA]) - r_alpha)


class LinearMPC(_Controller):
    """Condensed linear MPC on the trim's zero-order-hold model (see the module docstring)."""

    method = "linear"

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        N, na, nu = self.N, self.na, len(CONTROLS)
        A, B = self.A_trim, self.B_trim
        # x_k = Phi_k x_0 + Gam_k U + psi_k r, k = 0..N (r: the scaled alpha reference, through the integral)
        Phi = np.zeros((N + 1, na, na))
        Gam = np.zeros((N + 1, na, N * nu))
        psi = np.zeros((N + 1, na))
        d = np.zeros(na)
        d[-1] = -self.dt
        Phi[0] = np.eye(na)
        for k in range(N):
            Phi[k + 1] = A @ Phi[k]
            Gam[k + 1] = A @ Gam[k]
            Gam[k + 1, :, k * nu:(k + 1) * nu] = B
            psi[k + 1] = A @ psi[k] + d
        Qbar = np.zeros((N * na, N * na))  # diag(Q) on x_1..x_{N-1}, P on x_N
        Qbar[: (N - 1) * na, : (N - 1) * na] = np.diag(np.tile(self.q, N - 1))
        Qbar[(N - 1) * na:, (N - 1) * na:] = self.P
        G1 = Gam[1:].reshape(N * na, N * nu)
        H = G1.T @ Qbar @ G1 + np.diag(np.tile(self.r, N))
        ref_unit = np.zeros((N, na))
        ref_unit[:, ALPHA] = 1.0
        self._g_x = G1.T @ Qbar @ Phi[1:].reshape(N * na, na)
        self._g_r = G1.T @ Qbar @ (psi[1:].reshape(-1) - ref_unit.reshape(-1))
        # constraints: margins on (x_k, u_k), k = 0..N-1, linearised at the trim; state bounds on x_1..x_N
        c0, Cx, Cu = self._margin_linearisation()
        rows, lo_c, lo_x, lo_r, hi_c, hi_x, hi_r = [], [], [], [], [], [], []
        if len(c0):
            for k in range(N):
                E = np.zeros((nu, N * nu))
                E[:, k * nu:(k + 1) * nu] = np.eye(nu)
                rows.append(Cx @ Gam[k, :-1] + Cu @ E)
                lo_c.append(-c0)
                lo_x.append(-Cx @ Phi[k, :-1])
                lo_r.append(-Cx @ psi[k, :-1])
                hi_c.append(np.full(len(c0), np.inf))
                hi_x.append(np.zeros((len(c0), na)))
                hi_r.append(np.zeros(len(c0)))
        sel = self.bounded_states
        if sel:
            for k in range(1, N + 1):
                rows.append(Gam[k, sel])
                lo_c.append(self.x_lo)
                hi_c.append(self.x_hi)
                lo_x.append(-Phi[k, sel])
                hi_x.append(-Phi[k, sel])
                lo_r.append(-psi[k, sel])
                hi_r.append(-psi[k, sel])
        rows.append(np.eye(N * nu))
        lo_c.append(np.tile(self.u_lo, N))
        hi_c.append(np.tile(self.u_hi, N))
        lo_x.append(np.zeros((N * nu, na)))
        hi_x.append(np.zeros((N * nu, na)))
        lo_r.append(np.zeros(N * nu))
        hi_r.append(np.zeros(N * nu))
        self.G = np.vstack(rows)
        self._lb = (np.concatenate(lo_c), np.vstack(lo_x), np.concatenate(lo_r))
        self._ub = (np.concatenate(hi_c), np.vstack(hi_x), np.concatenate(hi_r))
        self.qp = DenseQP(H, self.G)
        self._Phi, self._Gam, self._psi = Phi, Gam, psi

    def _margin_linearisation(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Scaled margins c0 + Cx x_hat + Cu u_hat at the trim (rows divided by their scales)."""
        if not self.margin_rows:
            return np.zeros(0), np.zeros((0, len(STATES))), np.zeros((0, len(CONTROLS)))
        sc, tp = self.scaling, self.trim_point
        x = ca.SX.sym("x", len(STATES))
        u = ca.SX.sym("u", len(CONTROLS))
        g = self.model.constraints(x, u, ca.DM(self.p))[self.margin_rows]
        jac = ca.Function("margin_jac", [x, u], [g, ca.jacobian(g, x), ca.jacobian(g, u)])
        c0, Cx, Cu = (np.asarray(v, dtype=float) for v in jac(tp.x, tp.u))
        s = self.margin_scales[:, None]
        return c0.ravel() / s.ravel(), Cx * sc.s_x[None, :] / s, Cu * sc.s_u[None, :] / s

    def _step(self, x: Any, reference: Mapping[str, float] | None = None) -> MPCStep:
        """The control to apply at state ``x`` (internal units), tracking ``reference`` (alpha [rad])."""
        t0 = time.perf_counter()
        r = self._reference(reference)
        x_hat = self.scaling.scale_x(np.asarray(x, dtype=float).ravel())
        xa = np.append(x_hat, self.z)
        g = self._g_x @ xa + self._g_r * r
        lb = self._lb[0] + self._lb[1] @ xa + self._lb[2] * r
        ub = self._ub[0] + self._ub[1] @ xa + self._ub[2] * r
        res = self.qp.solve(g, lb, ub)
        nu = len(CONTROLS)
        U = res.z.reshape(self.N, nu)
        u_now = self.scaling.unscale_u(U[0])
        elapsed = time.perf_counter() - t0
        X = (self._Phi @ xa + self._Gam @ res.z + self._psi * r)[:, :-1]
        self._advance_integral(x_hat, r)
        self.last = MPCStep(u_now, elapsed, res.iterations, len(res.active),
                            self.scaling.unscale_x(X.T).T, self.scaling.unscale_u(U.T).T)
        return self.last


def stage_function(model: VehicleModel, sc: Scaling, dt: float, margin_rows: list[int],
                   margin_scales: np.ndarray, substeps: int = 1) -> ca.Function:
    """``stage(x_hat, u_hat, p) -> (A, B, x_hat_next, c, C_x, C_u)``: one RK4 step of the scaled
    model with its Jacobians, and the scaled validity margins with theirs, at one node."""
    xh = ca.SX.sym("x_hat", len(STATES))
    uh = ca.SX.sym("u_hat", len(CONTROLS))
    p = ca.SX.sym("p", model.f.size1_in(2))
    xk = rk4(sc.f_hat, xh, uh, p, dt, substeps)
    x = ca.DM(sc.x0) + ca.DM(sc.s_x) * xh
    u = ca.DM(sc.u0) + ca.DM(sc.s_u) * uh
    c = model.constraints(x, u, p)[margin_rows] / ca.DM(margin_scales) if margin_rows else ca.SX(0, 1)
    outs = [ca.jacobian(xk, xh), ca.jacobian(xk, uh), xk, c, ca.jacobian(c, xh), ca.jacobian(c, uh)]
    return ca.Function("mpc_stage", [xh, uh, p], ca.cse(outs), ["x_hat", "u_hat", "p"],
                       ["A", "B", "x_hat_next", "c", "C_x", "C_u"])


class NonlinearMPC(_Controller):
    """Real-time-iteration NMPC on the RK4 step (see the module docstring)."""

    method = "rti"

    def __init__(self, *args: Any, use_c: bool = True, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        stage = stage_function(self.model, self.scaling, self.dt, self.margin_rows, self.margin_scales)
        mapped = stage.map(self.N)
        self.stage = stage
        self.stages = compiled(mapped) if use_c else mapped
        self._xbar = np.zeros((self.N + 1, self.na))  # the guess, scaled and augmented
        self._ubar = np.zeros((self.N, len(CONTROLS)))
        self._active: tuple[int, ...] = ()

    def reset(self) -> None:
        super().reset()
        self._xbar[:] = 0.0
        self._ubar[:] = 0.0
        self._active = ()

    def _step(self, x: Any, reference: Mapping[str, float] | None = None) -> MPCStep:
        """One real-time iteration at state ``x`` (internal units); returns the control to apply now."""
        t0 = time.perf_counter()
        N, na, nu, n = self.N, self.na, len(CONTROLS), len(STATES)
        r = self._reference(reference)
        x_hat = self.scaling.scale_x(np.asarray(x, dtype=float).ravel())
        xbar, ubar = self._xbar, self._ubar
        xbar[0, :n] = x_hat
        xbar[0, n] = self.z
        out = self.stages(xbar[:N, :n].T, ubar.T, self.p)
        A_s, B_s, xn, c, Cx, Cu = (np.asarray(v, dtype=float) for v in out)
        A = np.zeros((N, na, na))
        A[:, :n, :n] = A_s.reshape(n, N, n).transpose(1, 0, 2)
        A[:, n, ALPHA] = self.dt
        A[:, n, n] = 1.0
        B = np.zeros((N, na, nu))
        B[:, :n, :] = B_s.reshape(n, N, nu).transpose(1, 0, 2)
        defect = np.empty((N, na))
        defect[:, :n] = xn.T - xbar[1:, :n]
        defect[:, n] = xbar[:N, n] + self.dt * (xbar[:N, ALPHA] - r) - xbar[1:, n]
        # condense: dx_k = phi_k + Gam_k dU
        Gam = np.zeros((N + 1, na, N * nu))
        phi = np.zeros((N + 1, na))
        for k in range(N):
            Gam[k + 1, :, :k * nu] = A[k] @ Gam[k, :, :k * nu]
            Gam[k + 1, :, k * nu:(k + 1) * nu] = B[k]
            phi[k + 1] = A[k] @ phi[k] + defect[k]
        G1 = Gam[1:].reshape(N * na, N * nu)
        W = Gam[1:].copy()
        W[:N - 1] *= self.q[None, :, None]
        W[N - 1] = self.P @ Gam[N]
        Wf = W.reshape(N * na, N * nu)
        H = G1.T @ Wf + np.diag(np.tile(self.r, N))
        e = xbar[1:] + phi[1:]
        e[:, ALPHA] -= r
        g = Wf.T @ e.reshape(-1) + np.tile(self.r, N) * ubar.reshape(-1)
        # constraints
        rows, lo, hi = [], [], []
        nm = len(self.margin_rows)
        if nm:
            Cx_k = Cx.reshape(nm, N, n).transpose(1, 0, 2)  # N x nm x n
            Cu_k = Cu.reshape(nm, N, nu).transpose(1, 0, 2)
            Gm = np.einsum("kij,kjl->kil", Cx_k, Gam[:N, :n])
            for k in range(N):
                Gm[k, :, k * nu:(k + 1) * nu] += Cu_k[k]
            rows.append(Gm.reshape(N * nm, N * nu))
            cc = c.T + np.einsum("kij,kj->ki", Cx_k, phi[:N, :n])
            lo.append(-cc.reshape(-1))
            hi.append(np.full(N * nm, np.inf))
        sel = self.bounded_states
        if sel:
            rows.append(Gam[1:, sel].reshape(N * len(sel), N * nu))
            base = (xbar[1:, sel] + phi[1:, sel])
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
        xbar += phi + (Gam @ res.z)
        u_now = self.scaling.unscale_u(ubar[0])
        X, U = xbar[:, :n].copy(), ubar.copy()
        # shift for the next sample
        xbar[:-1] = xbar[1:].copy()
        ubar[:-1] = ubar[1:].copy()
        self._advance_integral(x_hat, r)
        elapsed = time.perf_counter() - t0
        self.last = MPCStep(u_now, elapsed, res.iterations, len(res.active), self.scaling.unscale_x(X.T).T,
                            self.scaling.unscale_u(U.T).T)
        return self.last


class IpoptMPC(_Controller):
    """The multiple-shooting NLP solved by IPOPT at every sample, warm-started (the fallback)."""

    method = "ipopt"

    def __init__(self, *args: Any, ipopt_options: Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        N, na, nu, n = self.N, self.na, len(CONTROLS), len(STATES)
        sc = self.scaling
        X = ca.SX.sym("X", na, N + 1)
        U = ca.SX.sym("U", nu, N)
        par = ca.SX.sym("par", na + 1 + self.p.size)  # x0 (augmented), alpha reference, p
        x0, r, p = par[:na], par[na], par[na + 1:]
        xs, us, ps = ca.SX.sym("x_hat", n), ca.SX.sym("u_hat", nu), ca.SX.sym("p", self.p.size)
        Fs = ca.Function("F_hat", [xs, us, ps], [ca.cse(rk4(sc.f_hat, xs, us, ps, self.dt, 1))])
        xu = ca.SX.sym("x_hat", n)
        uu = ca.SX.sym("u_hat", nu)
        cfun = ca.Function("c", [xu, uu, p],
                           [self.model.constraints(ca.DM(sc.x0) + ca.DM(sc.s_x) * xu,
                                                   ca.DM(sc.u0) + ca.DM(sc.s_u) * uu, p)[self.margin_rows]
                            / ca.DM(self.margin_scales) if self.margin_rows else ca.SX(0, 1)])
        J: Any = 0
        g = [X[:, 0] - x0]
        lbg, ubg = [np.zeros(na)], [np.zeros(na)]
        Qd = ca.DM(np.diag(self.q))
        ref = ca.vertcat(*[r if i == ALPHA else 0 for i in range(na)])
        for k in range(N):
            xk, uk = X[:n, k], U[:, k]
            nxt = ca.vertcat(Fs(xk, uk, p), X[n, k] + self.dt * (X[ALPHA, k] - r))
            g.append(X[:, k + 1] - nxt)
            lbg.append(np.zeros(na))
            ubg.append(np.zeros(na))
            if self.margin_rows:
                g.append(cfun(xk, uk, p))
                lbg.append(np.zeros(len(self.margin_rows)))
                ubg.append(np.full(len(self.margin_rows), np.inf))
            e = X[:, k + 1] - ref
            W = Qd if k < N - 1 else ca.DM(self.P)
            J += ca.bilin(W, e, e) + ca.sumsqr(ca.sqrt(ca.DM(self.r)) * uk)
        w = ca.vertcat(ca.vec(X), ca.vec(U))
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.warm_start_init_point": "yes", "ipopt.tol": 1e-8, **(ipopt_options or {})}
        self.solver = ca.nlpsol("mpc_ipopt", "ipopt", {"x": w, "p": par, "f": J, "g": ca.vertcat(*g)}, opts)
        lbx = np.full((na, N + 1), -np.inf)
        ubx = np.full((na, N + 1), np.inf)
        for j, i in enumerate(self.bounded_states):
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

    def _step(self, x: Any, reference: Mapping[str, float] | None = None) -> MPCStep:
        t0 = time.perf_counter()
        N, na, nu, n = self.N, self.na, len(CONTROLS), len(STATES)
        r = self._reference(reference)
        x_hat = self.scaling.scale_x(np.asarray(x, dtype=float).ravel())
        xa = np.append(x_hat, self.z)
        sol = self.solver(x0=self._w, lam_g0=self._lam_g, p=np.concatenate([xa, [r], self.p]),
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
        self._advance_integral(x_hat, r)
        g = np.asarray(sol["g"]).ravel()
        active = int(np.sum(np.isfinite(self._ubg) & (g <= self._lbg + 1e-7) & (self._ubg > self._lbg)))
        self.last = MPCStep(u_now, time.perf_counter() - t0, int(stats["iter_count"]), active,
                            self.scaling.unscale_x(X[:, :n].T).T, self.scaling.unscale_u(U.T).T)
        return self.last


Controller = LinearMPC | NonlinearMPC | IpoptMPC


def ocp(model: VehicleModel, trim_point: TrimPoint, horizon: int = 50, dt: float = 0.02, Q: Any = None,
        R: Any = None, terminal: str = "lqr", constraints: tuple[str, ...] | None = None,
        method: Method = "rti", **options: Any) -> Controller:
    """A ready MPC about ``trim_point`` (see the module docstring); ``step(x, reference)`` per sample.

    ``Q``: weights of the scaled states and of ``alpha_integral`` (a mapping by name, merged
    with :data:`DEFAULT_Q`, or 8 numbers); ``R``: of the scaled controls (:data:`DEFAULT_R`).
    ``constraints``: names of validity margins and bounded states (default
    :func:`default_constraints`). ``method``: ``"linear"``, ``"rti"`` or ``"ipopt"``.
    """
    classes: dict[str, type[_Controller]] = {"linear": LinearMPC, "rti": NonlinearMPC, "ipopt": IpoptMPC}
    if method not in classes:
        raise InputError(f"method = {method!r}: use 'linear', 'rti' or 'ipopt'")
    ctrl = classes[method](model, trim_point, horizon, dt, Q, R, terminal, constraints, **options)
    return ctrl  # type: ignore[return-value]
