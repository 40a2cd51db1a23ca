"""Trim as a nonlinear program solved by IPOPT, built once per model.

Decision vector: all states and controls w = [h, u, alpha, theta, q, eta, eta_dot, delta,
A_D, T0], scaled (w = s * w_hat). A fixed variable has equal bounds (IPOPT turns it into a
parameter), so fixing or freeing one needs no rebuild. Equality rows are the conditions of
:mod:`hsv_casadi.trim_spec` in the scaled, dimensionless form of CONVENTIONS.md
(u_dot/g, V alpha_dot/g, q_dot Iyy/(m g L), eta_ddot/omega1^2, eta_dot/omega1,
theta_dot V/g; speed and h_dot relative to V); a released condition gets infinite bounds.
Inequalities keep the point where the model is valid, with the case's margins:

* diffuser started with a supersonic exit, M2 >= 1 + eps:  A_D A(M1) >= A(1 + eps);
* combustor not thermally choked, M3 >= 1 + eps:           c <= G(1 + eps);
* under-expanded plume:                                    Pe/P_inf >= 1 + eps;
* Newtonian fore-body:                                     theta_L >= theta_L,min;

and the actuator limits are bounds. Flight condition, targets, nominal controls, objective
weights and the model parameters p are NLP parameters: one solver, many solves.

After IPOPT a few minimum-norm Gauss-Newton steps on the active conditions polish the point
to round-off; a warm start on a square problem tries those Newton steps first and falls back
to IPOPT. Convergence is judged on the residual of f evaluated from the model itself.
"""

from __future__ import annotations

import math
import time
import weakref
from dataclasses import dataclass, field, replace
from functools import cached_property

import casadi as ca
import numpy as np

from hsv_casadi.errors import InputError, PhysicsError
from hsv_casadi.flight import FlightCondition
from hsv_casadi.linearize import LinearModel, jacobian_model
from hsv_casadi.model.gasdynamics import area_ratio, rayleigh_choke_value, rayleigh_G
from hsv_casadi.model.vehicle import CHECKS, LOADS, STATIONS, VehicleModel, build_model
from hsv_casadi.parameters import Vehicle
from hsv_casadi.trim_spec import (
    CONDITIONS,
    VARIABLES,
    TrimSpec,
    describe_fixed,
    steady_spec,
    validate,
    variable_ranges,
)

#: Max-norm of the scaled model residual below which a trim is converged (CONVENTIONS.md).
RESIDUAL_TOLERANCE = 1e-9
INEQUALITIES = ("diffuser", "combustor", "plume", "forebody", "control_surface")
#: Variable scales of the scaled NLP (w = s * w_hat).
SCALES = np.array([1e4, 1e3, 0.1, 0.1, 0.01, 1.0, 1.0, 0.1, 0.1, 1e3])
#: Scales of the min-control objective (delta [rad], A_D, T0 [R]).
CONTROL_SCALES = np.array([0.1, 0.1, 1e3])
_IPOPT = {
    "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes", "ipopt.tol": 1e-12,
    "ipopt.constr_viol_tol": 1e-12, "ipopt.acceptable_tol": 1e-9, "ipopt.acceptable_iter": 5,
    "ipopt.max_iter": 100, "ipopt.mu_strategy": "adaptive",
}


@dataclass(frozen=True)
class WarmData:
    """What a warm start from a trim can reuse: multipliers of the conditions and the Hessian of
    the Lagrangian in the scaled variables ``scales`` (a chord matrix; refreshed when it fails)."""

    scales: np.ndarray
    multipliers: np.ndarray | None
    hessian: np.ndarray | None


@dataclass(frozen=True)
class TrimPoint:
    """A trim result. Internal units; ``x`` = [h, u, alpha, theta, q, eta, eta_dot], ``u`` = [delta, A_D, T0]."""

    condition: FlightCondition
    spec: TrimSpec
    x: np.ndarray
    u: np.ndarray
    p: np.ndarray  #: model parameters used (freestream in fixed mode, then k_aero, k_thrust, k_exhaust)
    freestream_mode: str
    mach: float  #: M_inf at the solution
    dynamic_pressure: float  #: the model's q_inf = gamma M^2 P / 2 (vehicle gamma) [psf]
    stations: dict[str, float]
    xdot: np.ndarray  #: f(x, u, p) at the point: [h_dot, u_dot, alpha_dot, theta_dot, q_dot, eta_dot, eta_ddot]
    thrust: float  #: engine thrust Th [lb/ft]
    loads: dict[str, np.ndarray]  #: aero, thrust, exhaust, total: [X, Z, M, Q]
    margins: dict[str, float]  #: >= 0 where the constraint holds; MARGIN_DEFINITIONS, bounds in deg, -, R
    residual: dict[str, float]  #: scaled residual of each targeted condition, from f itself
    residual_norm: float  #: max-norm of ``residual``
    converged: bool
    status: str  #: "converged" or the failure kind
    message: str
    active_constraints: tuple[str, ...]
    solver_status: str
    iterations: int
    wall_time: float  #: [s]
    method: str  #: "newton", "ipopt", "newton (warm)", "ipopt (warm)", "ipopt (feasibility)", ...
    objective_value: float = float("nan")
    notes: tuple[str, ...] = field(default=())
    #: solver state a later warm start reuses (multipliers, Hessian); not part of the result
    warm_data: WarmData | None = field(default=None, compare=False, repr=False)

    def value(self, name: str) -> float:
        """A state or control by name (internal units); ``value("u")`` is the body-axis speed."""
        i = VARIABLES.index(name)
        return float(self.x[i] if i < 7 else self.u[i - 7])

    # named access; the body-axis speed is value("u") since the field u holds the controls
    h = property(lambda self: self.value("h"), doc="altitude [ft]")
    alpha = property(lambda self: self.value("alpha"), doc="angle of attack [rad]")
    theta = property(lambda self: self.value("theta"), doc="pitch attitude [rad]")
    q = property(lambda self: self.value("q"), doc="pitch rate [rad/s]")
    eta = property(lambda self: self.value("eta"), doc="elastic coordinate [rad-like]")
    eta_dot = property(lambda self: self.value("eta_dot"), doc="elastic rate [1/s]")
    delta = property(lambda self: self.value("delta"), doc="control-surface deflection [rad]")
    A_D = property(lambda self: self.value("A_D"), doc="diffuser area ratio [-]")
    T0 = property(lambda self: self.value("T0"), doc="combustor total-temperature rise [R]")

    @property
    def w(self) -> np.ndarray:
        return np.concatenate([self.x, self.u])


class _Flat:
    """A Function whose outputs come back as numpy arrays through one dense vector.

    Converting each casadi output to numpy costs about as much as evaluating a small one; one
    concatenated output and numpy views keep the Newton loops' overhead down.
    """

    def __init__(self, fn: ca.Function) -> None:
        args = [ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(fn.n_in())]
        outs = fn(*args)
        outs = outs if isinstance(outs, (list, tuple)) else [outs]
        self.shapes = [(fn.size1_out(i), fn.size2_out(i)) for i in range(fn.n_out())]
        self.names = fn.name_out()
        self.fn = fn
        self.flat = ca.Function(fn.name() + "_flat", args, [ca.vertcat(*(ca.vec(ca.densify(o)) for o in outs))])

    def __call__(self, *args) -> list[np.ndarray]:
        v = np.asarray(self.flat(*args)).ravel()
        out, k = [], 0
        for r, c in self.shapes:
            out.append(v[k:k + r * c].reshape((r, c), order="F"))
            k += r * c
        return out

    def name_out(self) -> list[str]:
        return self.names


class Trimmer:
    """The trim NLP and its helper Functions for one model, built once."""

    def __init__(self, model: VehicleModel, *, scaled: bool = True, newton: bool = True) -> None:
        """``scaled``: the variable scaling of SCALES (else 1); ``newton``: the Newton fast paths
        before IPOPT (square problems, and optimality conditions where no constraint is active)."""
        self.model = model
        self.vehicle: Vehicle = model.vehicle
        self.scales = SCALES.copy() if scaled else np.ones(10)
        self.use_newton = newton
        self._build()

    def _build(self) -> None:
        v, model = self.vehicle, self.model
        lim, mp, el = v.limits, v.mass, v.elastic
        np_model = model.f.size1_in(2)
        w_hat = ca.SX.sym("w_hat", 10)
        w = w_hat * ca.DM(self.scales)
        x, u = w[:7], w[7:]
        P = ca.SX.sym("P", 1 + 8 + 3 + 2 + np_model)
        V_c, tgt, u_nom, weights, p = P[0], P[1:9], P[9:12], P[12:14], P[14:]
        xdot = model.f(x, u, p)
        out = model.outputs(x, u, p)
        names = model.outputs.name_out()
        o = dict(zip(names, out))
        V = o["V"]
        g_acc, L = mp.g, v.geometry.length
        rates = {
            "speed": (V - tgt[0]) / V_c,
            "h_dot": (xdot[0] - tgt[1]) / V_c,
            "u_dot": (xdot[1] - tgt[2]) / g_acc,
            "alpha_dot": V_c * (xdot[2] - tgt[3]) / g_acc,
            "theta_dot": V_c * (xdot[3] - tgt[4]) / g_acc,
            "q_dot": (xdot[4] - tgt[5]) * mp.Iyy / (mp.mass * g_acc * L),
            "eta_dot": (xdot[5] - tgt[6]) / el.omega,
            "eta_ddot": (xdot[6] - tgt[7]) / el.omega**2,
        }
        cond = ca.vertcat(*(rates[c] for c in CONDITIONS))
        chk = dict(zip(CHECKS, ca.vertsplit(o["checks"])))
        gam = v.gas.gamma
        diffuser = (chk["diffuser_start_margin"] + 1.0) / area_ratio(1.0 + lim.diffuser_margin, gam) - 1.0
        c_comb = rayleigh_choke_value(gam) * (1.0 - chk["choke_margin"])
        combustor = 1.0 - c_comb / rayleigh_G(1.0 + lim.choke_margin, gam)
        plume = chk["pressure_ratio"] - (1.0 + lim.plume_margin)
        forebody = (chk["theta_L"] - lim.theta_L_min) / 0.1
        control_surface = (chk["plate_deflection"] - lim.plate_deflection_min) / 0.1
        ineq = ca.vertcat(diffuser, combustor, plume, forebody, control_surface)
        du = (u - u_nom) / ca.DM(CONTROL_SCALES)
        J = weights[0] * ca.sumsqr(du) + weights[1] * u[2] / 1e3
        nlp = {"x": w_hat, "p": P, "f": J, "g": ca.vertcat(cond, ineq)}
        self.solver = ca.nlpsol("trim", "ipopt", nlp, _IPOPT)
        # Feasibility phase: the force conditions move into a least-squares objective (their
        # flags, 1 = targeted, are parameters) while the speed and flight path stay equalities
        # and the validity constraints stay hard. It finds a trim IPOPT's first phase missed,
        # and otherwise the valid point closest to trim, whose active constraints say why.
        flags = ca.SX.sym("flags", len(CONDITIONS) - 2)
        lsq = ca.sumsqr(flags * cond[2:]) + 1e-10 * J
        self.feasibility = ca.nlpsol(
            "trim_feasibility", "ipopt",
            {"x": w_hat, "p": ca.vertcat(P, flags), "f": lsq, "g": ca.vertcat(cond[:2], ineq)},
            {**_IPOPT, "ipopt.max_iter": 200})
        # everything a TrimPoint reports, from the model's own f and outputs, in one call
        self.report = _Flat(ca.Function("trim_report", [w_hat, P], [*out, xdot, cond, ineq, J], ["w_hat", "P"],
                                        [*names, "xdot", "conditions", "inequalities", "objective"]))
        self.newton_system = _Flat(ca.Function(
            "trim_newton_system", [w_hat, P], [cond, ineq, ca.jacobian(cond, w_hat)],
            ["w_hat", "P"], ["conditions", "inequalities", "jacobian"]))
        lam = ca.SX.sym("lam", len(CONDITIONS))
        lagrangian = J + ca.dot(lam, cond)
        grad_L = ca.gradient(lagrangian, w_hat)
        self.kkt_gradient = _Flat(ca.Function(
            "trim_kkt_gradient", [w_hat, lam, P], [grad_L, cond, ineq, ca.jacobian(cond, w_hat)],
            ["w_hat", "lam", "P"], ["grad_L", "conditions", "inequalities", "jacobian"]))
        self.kkt_system = _Flat(ca.Function(
            "trim_kkt_system", [w_hat, lam, P],
            [grad_L, cond, ineq, ca.jacobian(cond, w_hat), ca.hessian(lagrangian, w_hat)[0]],
            ["w_hat", "lam", "P"], ["grad_L", "conditions", "inequalities", "jacobian", "hess_L"]))

    # -- parameters and bounds --------------------------------------------------------------
    def _parameters(self, condition: FlightCondition, spec: TrimSpec, scales) -> np.ndarray:
        tgt = np.array([spec.targets.get(c, 0.0) for c in CONDITIONS])
        weights = {"min-control": (1.0, 0.0), "min-fuel": (0.0, 1.0), "none": (0.0, 0.0)}[spec.objective]
        if spec.degrees_of_freedom == 0:
            weights = (0.0, 0.0)
        p_model = self._model_p(condition, scales)
        nominal = self.vehicle.nominal.controls.as_list()
        return np.concatenate([[condition.velocity], tgt, nominal, weights, p_model])

    def _model_p(self, condition: FlightCondition, scales) -> np.ndarray:
        if self.model.freestream_mode == "fixed":
            if condition.source != "fixed":
                raise ValueError("a fixed-freestream model trims only a condition set by its freestream")
            return self.model.default_p(condition.pressure, condition.temperature, condition.speed_of_sound, scales)
        if condition.source != "atmosphere":
            raise ValueError("the atmosphere model trims a condition given by altitude")
        return self.model.default_p(scales=scales)

    def _bounds(self, spec: TrimSpec, condition: FlightCondition) -> tuple[np.ndarray, np.ndarray]:
        ranges = variable_ranges(self.vehicle, condition)
        lo = np.array([ranges[v][0] for v in VARIABLES])
        hi = np.array([ranges[v][1] for v in VARIABLES])
        for name, value in spec.fixed.items():
            i = VARIABLES.index(name)
            lo[i] = hi[i] = value
        return lo, hi

    def _g_bounds(self, spec: TrimSpec) -> tuple[np.ndarray, np.ndarray]:
        n = len(INEQUALITIES)
        lbg = np.concatenate([[0.0 if c in spec.targets else -np.inf for c in CONDITIONS], np.zeros(n)])
        ubg = np.concatenate([[0.0 if c in spec.targets else np.inf for c in CONDITIONS], np.full(n, np.inf)])
        return lbg, ubg

    # -- starting points --------------------------------------------------------------------
    def _starts(self, spec: TrimSpec, condition: FlightCondition, P: np.ndarray, lo, hi):
        """Starting points inside the valid region: the nominal controls pulled back from choking
        and unstart, over a few angles of attack and heat fractions."""
        nom = self.vehicle.nominal
        gamma = spec.flight_path
        for alpha0, frac in ((nom.alpha, 0.6), (0.0, 0.3), (-6 * math.pi / 180, 0.8)):
            w = np.zeros(10)
            w[0] = condition.altitude
            w[2] = alpha0
            w[3] = alpha0 + gamma
            w[7:] = nom.controls.as_list()
            for name, value in spec.fixed.items():
                w[VARIABLES.index(name)] = value
            w[3] = spec.fixed.get("theta", w[2] + gamma)
            w[1] = condition.velocity * math.cos(w[2])
            checks = self._checks(w, P)
            if "A_D" not in spec.fixed:
                w[8] = min(max(w[8], 1.5 * checks["A_D_unstart"], lo[8]), hi[8])
                checks = self._checks(w, P)
            if "T0" not in spec.fixed:
                w[9] = min(w[9], frac * max(checks["T0_choke"], 0.0), hi[9])
            yield np.clip(w, lo, hi)

    def _checks(self, w, P) -> dict[str, float]:
        out = self.model.outputs(w[:7], w[7:], P[14:])
        return dict(zip(CHECKS, np.asarray(out[self.model.outputs.name_out().index("checks")]).ravel()))

    # -- solving ----------------------------------------------------------------------------
    def trim(self, condition: FlightCondition, spec: TrimSpec | None = None, *, warm_start: TrimPoint | None = None,
             force_scales: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> TrimPoint:
        """Trim at ``condition``; ``spec`` defaults to level flight with the min-control objective.

        ``force_scales`` are the uncertainty factors (k_aero, k_thrust, k_exhaust) of the model's p.
        """
        spec = validate(self.vehicle, condition, spec) if spec is not None else steady_spec(self.vehicle, condition)
        if len(force_scales) != 3 or not all(math.isfinite(k) and k > 0.0 for k in force_scales):
            raise InputError(f"force_scales = {tuple(force_scales)!r}: three positive finite factors "
                             "(k_aero, k_thrust, k_exhaust)")
        t_start = time.perf_counter()
        P = self._parameters(condition, spec, force_scales)
        lo, hi = self._bounds(spec, condition)
        lbg, ubg = self._g_bounds(spec)
        s = self.scales
        best = None
        if warm_start is not None:
            if warm_start.freestream_mode != self.model.freestream_mode:
                raise ValueError(f"warm start is from a {warm_start.freestream_mode}-freestream trim, this "
                                 f"trimmer's model is {self.model.freestream_mode}")
            w0 = warm_start.w.copy()
            for name, value in spec.fixed.items():
                w0[VARIABLES.index(name)] = value
            w0[1] = condition.velocity * math.cos(w0[2])
            w0 = np.clip(w0, lo, hi)
            if not self.use_newton:
                w_newton = None
            elif spec.degrees_of_freedom == 0:
                w_newton = self._newton(w0 / s, P, spec, lo / s, hi / s, steps=8)
            else:
                w_newton = self._kkt_newton(w0 / s, P, spec, lo / s, hi / s, steps=8, warm=warm_start.warm_data)
            if w_newton is not None:
                return self._result(condition, spec, w_newton[0] * s, P, "Newton converged", w_newton[1], t_start,
                                    "newton (warm)", warm=w_newton[2] if len(w_newton) > 2 else None)
            starts = [w0]
            method = "ipopt (warm)"
        else:
            starts = self._starts(spec, condition, P, lo, hi)
            method = "ipopt"
        for w0 in starts:
            if warm_start is None and self.use_newton:
                w_newton = self._cold_newton(w0, P, spec, lo, hi)
                if w_newton is not None:
                    return self._result(condition, spec, w_newton[0] * s, P, "Newton converged", w_newton[1],
                                        t_start, "newton", warm=w_newton[2] if len(w_newton) > 2 else None)
            result = self._solve(w0 / s, P, spec, condition, lo, hi, lbg, ubg, t_start, method)
            if result.converged:
                return result
            if best is None or _badness(result) < _badness(best):
                best = result
        # feasibility phase from the best point: either it finds the trim (then the optimality
        # phase runs again from there) or it returns the closest valid point for the diagnosis
        flags = np.array([1.0 if c in spec.targets else 0.0 for c in CONDITIONS[2:]])
        sol = self.feasibility(x0=best.w / s, p=np.concatenate([P, flags]), lbx=lo / s, ubx=hi / s,
                               lbg=np.concatenate([lbg[:2], lbg[len(CONDITIONS):]]),
                               ubg=np.concatenate([ubg[:2], ubg[len(CONDITIONS):]]))
        w_feas = np.asarray(sol["x"]).ravel()
        stats = self.feasibility.stats()
        feasible = self._result(condition, spec, w_feas * s, P, stats["return_status"], stats["iter_count"],
                                t_start, "ipopt (feasibility)")
        if feasible.residual_norm <= 1e-6:
            result = self._solve(w_feas, P, spec, condition, lo, hi, lbg, ubg, t_start, "ipopt (after feasibility)")
            if result.converged:
                return result
            if feasible.converged:
                return feasible
        # the feasibility point honours the speed and every validity limit, so its active
        # constraints and remaining force imbalance are the physical reason there is no trim
        return feasible

    def _solve(self, w0_hat, P, spec, condition, lo, hi, lbg, ubg, t_start, method) -> TrimPoint:
        s = self.scales
        sol = self.solver(x0=w0_hat, p=P, lbx=lo / s, ubx=hi / s, lbg=lbg, ubg=ubg)
        stats = self.solver.stats()
        w_hat = np.asarray(sol["x"]).ravel()
        polished = self._newton(w_hat, P, spec, lo / s, hi / s, steps=4, require=False)
        w = (w_hat if polished is None else polished[0]) * s
        lam = np.asarray(sol["lam_g"]).ravel()[:len(CONDITIONS)]
        return self._result(condition, spec, w, P, stats["return_status"], stats["iter_count"], t_start, method,
                            warm=WarmData(s.copy(), lam, None) if np.all(np.isfinite(lam)) else None)

    def _newton(self, w_hat, P, spec: TrimSpec, lo_hat, hi_hat, steps: int, require: bool = True):
        """Minimum-norm Gauss-Newton steps on the targeted conditions over the free variables.

        One call of ``newton_system`` per step gives the conditions, the inequalities and the
        Jacobian. Returns (scaled point, steps taken), or None if it did not converge to
        round-off inside the bounds and inequality constraints (``require``) or improved nothing.
        """
        rows = [i for i, c in enumerate(CONDITIONS) if c in spec.targets]
        cols = [i for i, v in enumerate(VARIABLES) if v not in spec.fixed]
        w = np.array(w_hat, dtype=float)
        r0 = best_r = np.inf
        best = None
        for k in range(steps + 1):
            cond, ineq, jac = (np.asarray(v) for v in self.newton_system(w, P))
            res = cond.ravel()[rows]
            r = float(np.max(np.abs(res))) if rows else 0.0
            if not np.isfinite(r) or r >= best_r:
                break
            if k == 0:
                r0 = r
            best, best_r, best_ineq, best_k = w, r, ineq.ravel(), k
            if r <= 1e-14 or k == steps:
                break
            step, *_ = np.linalg.lstsq(jac[np.ix_(rows, cols)], -res, rcond=None)
            w = w.copy()
            w[cols] += step
        if best is None:
            return None
        inside = (np.all(best >= lo_hat - 1e-12) and np.all(best <= hi_hat + 1e-12)
                  and np.all(best_ineq >= -1e-12))
        ok = (best_r <= 1e-12) if require else (best_r < r0)
        return (best, best_k) if (inside and ok) else None

    def _cold_newton(self, w0, P, spec: TrimSpec, lo, hi):
        """Newton without IPOPT from a cold start, where it is safe; None otherwise.

        A square problem is Newton on its conditions. With one free degree and T0 free, T0 is
        held at its starting value for a square Newton solve, and Newton on the optimality
        conditions then runs from that trim (accepted only at a strict minimum with no
        constraint active, as for a warm start).
        """
        s = self.scales
        if spec.degrees_of_freedom == 0:
            return self._newton(w0 / s, P, spec, lo / s, hi / s, steps=15)
        if spec.degrees_of_freedom != 1 or "T0" in spec.fixed:
            return None
        held = replace(spec, fixed={**spec.fixed, "T0": float(w0[9])})
        square = self._newton(w0 / s, P, held, lo / s, hi / s, steps=15)
        if square is None:
            return None
        optimum = self._kkt_newton(square[0], P, spec, lo / s, hi / s, steps=12)
        return None if optimum is None else (optimum[0], square[1] + optimum[1], optimum[2])

    def _kkt_newton(self, w_hat, P, spec: TrimSpec, lo_hat, hi_hat, steps: int, warm: WarmData | None = None):
        """Newton on the optimality conditions of the equality-constrained problem (warm start).

        Valid where no inequality or bound is active, which is checked at the answer. The
        multipliers start from the neighbour's (``warm``) or the least-squares estimate, and the
        Hessian of the Lagrangian from the neighbour's: a chord method that re-evaluates it only
        when the residual stops falling tenfold a step. Returns (scaled optimum, steps, WarmData)
        or None (then IPOPT solves from the same start). A point is accepted only with the
        conditions at round-off, stationarity below 1e-10 and a positive definite reduced
        Hessian, so it is the minimum IPOPT finds, not another stationary point.
        """
        rows = [i for i, c in enumerate(CONDITIONS) if c in spec.targets]
        cols = [i for i, v in enumerate(VARIABLES) if v not in spec.fixed]
        n, m = len(cols), len(rows)
        w = np.array(w_hat, dtype=float)
        usable = warm is not None and np.array_equal(warm.scales, self.scales)
        H = warm.hessian if usable else None
        if usable and warm.multipliers is not None:
            lam = warm.multipliers.copy()
        else:
            lam = np.zeros(len(CONDITIONS))
            gJ, _, _, jac = (np.asarray(v) for v in self.kkt_gradient(w, lam, P))  # at lam = 0: grad J
            lam[rows] = -np.linalg.lstsq(jac[np.ix_(rows, cols)].T, gJ.ravel()[cols], rcond=None)[0]
        lam[[i for i in range(len(CONDITIONS)) if i not in rows]] = 0.0
        Hc = None if H is None else H[np.ix_(cols, cols)]
        F_norm = np.inf
        for k in range(steps + 1):
            if Hc is None:
                gL, cond, ineq, jac, H = (np.asarray(v) for v in self.kkt_system(w, lam, P))
                Hc = H[np.ix_(cols, cols)]
            else:
                gL, cond, ineq, jac = (np.asarray(v) for v in self.kkt_gradient(w, lam, P))
            F = np.concatenate([gL.ravel()[cols], cond.ravel()[rows]])
            Jg = jac[np.ix_(rows, cols)]
            done = np.max(np.abs(F[n:])) <= 1e-13 and np.max(np.abs(F[:n])) <= 1e-11
            if done or k == steps or not np.all(np.isfinite(F)):
                break
            if np.max(np.abs(F)) > 0.1 * F_norm:
                H = np.asarray(self.kkt_system(w, lam, P)[4])
                Hc = H[np.ix_(cols, cols)]
            F_norm = np.max(np.abs(F))
            K = np.block([[Hc, Jg.T], [Jg, np.zeros((m, m))]])
            try:
                d = np.linalg.solve(K, -F)
            except np.linalg.LinAlgError:
                return None
            w = w.copy()
            w[cols] += d[:n]
            lam[rows] += d[n:]
        if not (np.max(np.abs(F[n:])) <= 1e-13 and np.max(np.abs(F[:n])) <= 1e-11):
            return None
        inside = (np.all(w[cols] >= lo_hat[cols] + 1e-6) and np.all(w[cols] <= hi_hat[cols] - 1e-6)
                  and np.all(ineq.ravel() >= 1e-6))
        if not inside:
            return None
        _, sv, vt = np.linalg.svd(Jg)
        Z = vt[int(np.sum(sv > 1e-12 * sv.max())):].T
        reduced = Z.T @ Hc @ Z
        if not np.all(np.linalg.eigvalsh(0.5 * (reduced + reduced.T)) > 0):
            return None
        return w, k, WarmData(self.scales.copy(), lam.copy(), H)

    def _result(self, condition, spec, w, P, solver_status, iterations, t_start, method,
                warm: WarmData | None = None) -> TrimPoint:
        x, u = w[:7], w[7:]
        p_model = P[14:]
        out = dict(zip(self.report.name_out(), self.report(w / self.scales, P)))
        cond, ineq, J = (np.asarray(out[k]).ravel() for k in ("conditions", "inequalities", "objective"))
        residual = {c: float(cond[i]) for i, c in enumerate(CONDITIONS) if c in spec.targets}
        rnorm = float(np.max(np.abs(list(residual.values())))) if residual else 0.0  # NaN propagates
        checks = dict(zip(CHECKS, np.asarray(out["checks"]).ravel()))
        stations_v = np.asarray(out["stations"]).ravel()
        margins = self._margins(spec, w, condition, checks, stations_v)
        scaled_bounds = self._bound_activity(spec, w, condition)
        active = tuple([k for k, v in zip(INEQUALITIES, ineq) if v <= 1e-6]
                       + [k for k, v in scaled_bounds.items() if v <= 1e-6])
        finite = all(np.all(np.isfinite(np.asarray(out[k]))) for k in ("xdot", "stations", "total"))
        valid = bool(np.all(ineq >= -1e-9)) and finite
        converged = bool(np.isfinite(rnorm) and rnorm <= RESIDUAL_TOLERANCE and valid)
        status, message = ("converged", "trimmed") if converged else _diagnose(
            self.vehicle, condition, spec, residual, margins, checks, active, solver_status)
        stations = dict(zip(STATIONS, (float(s) for s in stations_v)))
        loads = {k: np.asarray(out[k], dtype=float).ravel() for k in ("aero", "thrust", "exhaust", "total")}
        return TrimPoint(
            condition=condition, spec=spec, x=np.array(x), u=np.array(u), p=np.array(p_model),
            freestream_mode=self.model.freestream_mode, mach=float(out["mach"][0, 0]),
            dynamic_pressure=float(out["q_inf"][0, 0]), stations=stations, xdot=np.asarray(out["xdot"]).ravel(),
            thrust=float(out["thrust_lbf_per_ft"][0, 0]),
            loads=loads, margins=margins, residual=residual, residual_norm=rnorm, converged=converged,
            status=status, message=message, active_constraints=active, solver_status=str(solver_status),
            iterations=int(iterations), wall_time=time.perf_counter() - t_start, method=method,
            objective_value=float(J[0]) if spec.degrees_of_freedom > 0 else float("nan"), notes=spec.notes,
            warm_data=warm)

    _BOUNDED = ("delta", "A_D", "T0", "alpha", "eta")

    def _margins(self, spec: TrimSpec, w, condition, checks, stations) -> dict[str, float]:
        """Distance to every constraint in natural units (MARGIN_DEFINITIONS, bounds in their
        display units: deg, -, R); >= 0 where it holds."""
        lim = self.vehicle.limits
        st = dict(zip(STATIONS, stations))
        out = {
            "diffuser": float(st["M2"] - (1.0 + lim.diffuser_margin)),
            "combustor": float(st["M3"] - (1.0 + lim.choke_margin)),
            "plume": float(checks["pressure_ratio"] - (1.0 + lim.plume_margin)),
            "forebody": math.degrees(checks["theta_L"] - lim.theta_L_min),
            "control_surface": math.degrees(checks["plate_deflection"] - lim.plate_deflection_min),
        }
        ranges = variable_ranges(self.vehicle, condition)
        for name in self._BOUNDED:
            if name in spec.fixed:
                continue
            lo, hi, unit = ranges[name]
            fac = 180.0 / math.pi if unit == "deg" else 1.0
            value = w[VARIABLES.index(name)]
            out[f"{name}_min"] = float((value - lo) * fac)
            out[f"{name}_max"] = float((hi - value) * fac)
        return out

    def _bound_activity(self, spec: TrimSpec, w, condition) -> dict[str, float]:
        """Distances to the bounds in the NLP's scaled variables (to judge which are active)."""
        ranges = variable_ranges(self.vehicle, condition)
        out = {}
        for name in self._BOUNDED:
            if name not in spec.fixed:
                i = VARIABLES.index(name)
                lo, hi, _ = ranges[name]
                out[f"{name}_min"] = float((w[i] - lo) / SCALES[i])
                out[f"{name}_max"] = float((hi - w[i]) / SCALES[i])
        return out


def _badness(tp: TrimPoint) -> float:
    viol = -min(0.0, *(tp.margins[k] for k in INEQUALITIES))
    return tp.residual_norm + viol


_PHYSICAL = {
    "combustor": "the combustor chokes (M3 at 1 + margin)",
    "diffuser": "the diffuser would unstart (M2 at 1 + margin)",
    "plume": "the exhaust is over-expanded (Pe/P_inf at its limit: Pe < P_inf beyond it)",
    "forebody": "the fore-body flow deflection reaches its minimum (Newtonian compression limit)",
    "delta_min": "the control surface is at its lower limit",
    "delta_max": "the control surface is at its upper limit",
    "T0_max": "the combustor heat addition T0 is at its maximum",
    "T0_min": "the combustor heat addition T0 is at zero",
    "A_D_min": "the diffuser area ratio is at its lower limit",
    "A_D_max": "the diffuser area ratio is at its upper limit",
    "alpha_min": "alpha is at its lower limit",
    "alpha_max": "alpha is at its upper limit",
    "eta_min": "the elastic deflection is at its limit",
    "eta_max": "the elastic deflection is at its limit",
    "control_surface": "the control surface reaches zero flow deflection (alpha + delta, Newtonian limit)",
}


def _imbalances(residual: dict[str, float]) -> list[str]:
    """The unbalanced equations of the best point, in physical terms (the larger ones first)."""
    words = {
        "u_dot": ("thrust exceeds drag", "thrust falls short of drag"),
        "alpha_dot": ("lift falls short of weight", "lift exceeds weight"),
        "q_dot": ("a nose-up pitching moment remains", "a nose-down pitching moment remains"),
        "eta_ddot": ("the elastic mode is not in equilibrium",) * 2,
        "eta_dot": ("the elastic mode is moving",) * 2,
        "theta_dot": ("the pitch rate misses its target",) * 2,
        "h_dot": ("the climb rate misses its target",) * 2,
        "speed": ("the speed misses the flight condition",) * 2,
    }
    big = [k for k, v in residual.items() if abs(v) > RESIDUAL_TOLERANCE]
    if not big:
        return []
    top = max(abs(residual[k]) for k in big)
    big = sorted((k for k in big if abs(residual[k]) >= 0.1 * top), key=lambda k: -abs(residual[k]))
    return [f"{words[k][0 if residual[k] > 0 else 1]} ({k} residual {residual[k]:.3g}, scaled)" for k in big]


def _diagnose(vehicle, condition, spec, residual, margins, checks, active, solver_status) -> tuple[str, str]:
    """A failure kind and a message in physical terms from the best point found (the
    feasibility phase's: the valid point closest to trim)."""
    where = condition.describe()
    violated = [k for k in INEQUALITIES if margins[k] < -1e-9]
    u_res = residual.get("u_dot", 0.0)
    drag_short = u_res < -RESIDUAL_TOLERANCE
    limiting = [k for k in (*INEQUALITIES, *(k for k in margins if k not in INEQUALITIES)) if k in active]
    imbalance = _imbalances(residual)
    if "combustor" in limiting and drag_short:
        kind = "combustor-choked"
        reason = f"the combustor chokes before thrust balances drag at {where}"
    elif "plume" in limiting or "plume" in violated:
        kind = "exhaust-over-expanded"
        reason = (f"the exhaust is over-expanded at {where} (Pe/P_inf = {checks['pressure_ratio']:.3f}; "
                  "the plume model needs Pe > P_inf)")
    elif "combustor" in limiting or "combustor" in violated:
        kind = "combustor-choked"
        reason = f"the combustor chokes at {where} before the forces balance"
    elif "diffuser" in limiting or "diffuser" in violated:
        kind = "diffuser-unstart"
        reason = f"the diffuser would unstart at {where} before the forces balance"
    elif any(k.startswith("delta") for k in limiting):
        kind = "control-limit"
        reason = f"no {spec.mode} trim within the delta limits at {where}"
    elif limiting:
        kind = "limit"
        reason = f"no {spec.mode} trim at {where}: " + "; ".join(_PHYSICAL.get(k, k) for k in limiting)
    elif imbalance:
        kind = "no-balance"
        reason = f"no {spec.mode} trim at {where}: the forces cannot be balanced"
    else:
        kind = "not-converged"
        reason = f"the solver found no {spec.mode} trim at {where} (IPOPT: {solver_status})"
    given = f"; with the fixed {describe_fixed(vehicle, condition, spec, spec.user_fixed)}" if spec.user_fixed else ""
    detail = f"; at the closest valid point {'; '.join(imbalance)}" if imbalance else ""
    act = f"; active constraints: {', '.join(limiting)}" if limiting else ""
    return kind, reason + given + detail + act


_TRIMMERS: weakref.WeakKeyDictionary[VehicleModel, Trimmer] = weakref.WeakKeyDictionary()


def trimmer_for(model: VehicleModel) -> Trimmer:
    """The Trimmer of a model (one NLP per model), kept as long as the model lives."""
    if model not in _TRIMMERS:
        _TRIMMERS[model] = Trimmer(model)
    return _TRIMMERS[model]


def trim(model: VehicleModel, condition: FlightCondition, spec: TrimSpec | None = None, *,
         warm_start: TrimPoint | None = None, force_scales: tuple[float, float, float] = (1.0, 1.0, 1.0),
         **spec_options) -> TrimPoint:
    """Trim ``model`` at ``condition``: ``spec`` or the options of :func:`steady_spec`.

    ``force_scales`` = (k_aero, k_thrust, k_exhaust) scale the load parts (uncertainty studies).
    """
    if spec is None:
        spec = steady_spec(model.vehicle, condition, **spec_options)
    elif spec_options:
        raise ValueError("give either spec or steady_spec options, not both")
    return trimmer_for(model).trim(condition, spec, warm_start=warm_start, force_scales=force_scales)


def require_converged(tp: TrimPoint) -> TrimPoint:
    """Raise PhysicsError with the reason unless the trim converged."""
    if not tp.converged:
        raise PhysicsError(tp.message, limit=tp.status)
    return tp


def linearize(model: VehicleModel, trim_point: TrimPoint) -> LinearModel:
    """A = df/dx, B = df/du at the trim point (algorithmic Jacobians), with named signals."""
    if trim_point.freestream_mode != model.freestream_mode:
        raise ValueError(f"trim point is from a {trim_point.freestream_mode}-freestream model, "
                         f"this model is {model.freestream_mode}")
    tp = trim_point
    text = (f"df/dx, df/du at the {tp.spec.mode} trim, M = {tp.mach:.4g}, h = {tp.condition.altitude:,.0f} ft "
            f"({model.freestream_mode} freestream)")
    return jacobian_model(model, tp.x, tp.u, tp.p, description=text)


@dataclass
class TrimSession:
    """Models for both freestream modes of one vehicle, built on first use."""

    vehicle: Vehicle

    @cached_property
    def atmosphere_model(self) -> VehicleModel:
        return build_model(self.vehicle, freestream="atmosphere")

    @cached_property
    def fixed_model(self) -> VehicleModel:
        return build_model(self.vehicle, freestream="fixed")

    def model_for(self, condition: FlightCondition) -> VehicleModel:
        return self.fixed_model if condition.source == "fixed" else self.atmosphere_model


__all__ = ["LOADS", "TrimPoint", "TrimSession", "Trimmer", "linearize", "require_converged", "trim", "trimmer_for"]
