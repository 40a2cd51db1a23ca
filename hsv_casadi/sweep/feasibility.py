"""The batched feasibility phase: the valid point closest to trim, for every point the batched
Newton path leaves, by a primal-dual interior-point method unrolled in SX Functions.

The problem is the feasibility NLP of :mod:`hsv_casadi.trim.nlp` (``TrimFunctions.feasibility``)
in the reduced form of :mod:`hsv_casadi.trim.batched`: theta = alpha + gamma, q = 0 and
u = V cos(alpha) hold the speed and the flight path by construction, leaving the unknowns
z = the scaled free unknowns of :mod:`hsv_casadi.trim.batched` (alpha, delta, A_D, T0, eta
without the fixed one, if any) and eta_dot. eta_dot stays an unknown,
as in the NLP: where eta is at a bound, the least squares trade the elastic rate against the
modal acceleration, and the single trim's feasibility point has eta_dot != 0,

    min  sum(r(z)^2) + 1e-10 J(z)     s.t.  c(z) >= 0,

with r the targeted scaled conditions (u_dot/g, V alpha_dot/g, q_dot Iyy/(m g L),
eta_ddot/omega1^2, eta_dot/omega1: the rows the single trim's least-squares objective targets), J its objective
(min-control or min-fuel; zero for a square trim, as in the NLP) and c the model's validity constraints
without the altitude rows, each divided by its scale, then the scaled distances to the
variable bounds (:func:`hsv_casadi.trim.spec.variable_ranges`).

Method: slacks s > 0 with c(z) - s = 0 and multipliers lam > 0; each iteration a Newton step
on the perturbed KKT system grad f - G^T lam = 0, c - s = 0, s lam = mu (the exact Hessian of
the Lagrangian, made positive definite by a modified LDL^T factorisation), mu = 0.1 s^T lam / m
(floored at 1e-15), fraction-to-the-boundary rule (tau = 0.995) separately for s and lam, the
primal step clipped to one scale unit. ``FEASIBILITY_STEPS`` iterations run in blocks of
``FEASIBILITY_BLOCK`` unrolled ones (:func:`feasibility_functions`), mapped and compiled like
the batched trims; convergence (KKT residual and complementarity small, the
constraints held) is checked outside the graph (:func:`converged`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import casadi as ca
import numpy as np

from hsv_casadi.codegen import BlockEvaluator
from hsv_casadi.flight import FlightCondition
from hsv_casadi.model.limits import variable_bounds
from hsv_casadi.model.vehicle import CHECKS, VehicleModel
from hsv_casadi.trim.batched import (
    BLOCK,
    POINT_INPUTS,
    assemble,
    evaluate_blocks,
    free_unknowns,
    objective,
    scaled_conditions,
    scales_of,
    state_of,
)
from hsv_casadi.trim.nlp import TrimFunctions, trim_rows
from hsv_casadi.trim.result import classify
from hsv_casadi.trim.spec import TrimSpec
from hsv_casadi.trim.status import TrimStatus
from hsv_casadi.trim.validity import check_function, interior_point_start, interior_point_steps, starts

#: Interior-point iterations (from a seed; from a converged neighbour), and how many are
#: unrolled in one compiled Function (both counts are multiples of it).
FEASIBILITY_STEPS = 40
FEASIBILITY_NEAR_STEPS = 25
FEASIBILITY_BLOCK = 5
#: Weight of the objective in the least-squares problem (trim/nlp.py's feasibility NLP).
OBJECTIVE_WEIGHT = 1e-10


def unknowns(fixed: str | None) -> tuple[str, ...]:
    """The unknowns of the reduced feasibility problem, in the order of z and w: the free ones
    of the batched trim (:func:`hsv_casadi.trim.batched.free_unknowns`) and eta_dot."""
    return (*free_unknowns(fixed), "eta_dot")


class FeasibilityFunctions(NamedTuple):
    """The feasibility phase in three Functions: ``start(z0, c) -> state``, ``iterate(state, c)
    -> state`` (``FEASIBILITY_BLOCK`` interior-point iterations) and ``finish(state, c) -> (w, r,
    g, lam, kkt, compl)``; state = (y, s, lam, mu), everything the next iteration needs
    (``iterate`` names its output ``next``)."""

    start: ca.Function
    iterate: ca.Function
    finish: ca.Function


def feasibility_functions(model: VehicleModel, fixed: str | None,
                          objective_name: str = "min-control") -> FeasibilityFunctions:
    """The batched feasibility phase (:class:`FeasibilityFunctions`).

    z0 = scaled start of :func:`unknowns` (``fixed`` held at c[3]; with none fixed, the
    objective ``objective_name`` weighted as in the NLP) (scales of
    :func:`hsv_casadi.trim.batched.scales_of`, 1 for eta_dot); c = (Mach, h [ft], gamma [rad],
    the fixed value, p...). Out of ``finish``: w unscaled (same order), r the five scaled
    targeted conditions (u_dot, alpha_dot, q_dot, eta_ddot, eta_dot), g the scaled
    inequalities c(z) (validity rows, then bounds), lam their multipliers, kkt the max-norm of
    grad f - G^T lam (scaled z) and compl the max of s * lam. The iterations are compiled in
    blocks of ``FEASIBILITY_BLOCK`` rather than unrolled 40 at once: the same iterates, an
    eighth of the generated C to compile.
    """
    v = model.vehicle
    n_p = model.f.size1_in(2)
    names = unknowns(fixed)
    scales = scales_of(names)
    n = len(names)
    rows, scales_g = trim_rows(model)
    g_scales = ca.DM(scales_g)
    bounds = variable_bounds(v.limits, atmosphere=False)
    lo = np.array([bounds[nm][0] for nm in names]) / scales
    hi = np.array([bounds[nm][1] for nm in names]) / scales
    bscale = np.array([model.variable_scales[nm] for nm in names]) / scales  # the NLP's scaled bound distance

    c = ca.SX.sym("c", len(POINT_INPUTS) + n_p)
    mach, h, gamma = c[0], c[1], c[2]
    p = c[len(POINT_INPUTS):]
    zs = ca.SX.sym("z", n)
    w = zs * ca.DM(scales)
    val = assemble(names, w, fixed, c[3])
    x0, V = state_of(model, mach, h, gamma, val["alpha"], val["eta"])
    x = ca.vertcat(x0[:6], val["eta_dot"])
    u = ca.vertcat(val["delta"], val["A_D"], val["T0"])
    J = ca.SX(0.0) if fixed is not None else objective(model, objective_name, u)
    xdot = model.f(x, u, p)
    # the targeted force rows of the NLP's least squares, with eta_dot's (d(eta)/dt / omega1)
    r = ca.vertcat(scaled_conditions(model, x, u, p, V), xdot[5] / p[model.p_index("omega")])
    g_valid = model.constraints(x, u, p)[rows] / g_scales
    g = ca.vertcat(g_valid, (zs - ca.DM(lo)) / ca.DM(bscale), (ca.DM(hi) - zs) / ca.DM(bscale))
    m = g.numel()
    f = ca.sumsqr(r) + OBJECTIVE_WEIGHT * J
    lam = ca.SX.sym("lam", m)
    G = ca.jacobian(g, zs)
    grad_L = ca.gradient(f, zs) - G.T @ lam
    H = ca.hessian(f - ca.dot(lam, g), zs)[0]
    eval_fn = ca.Function("feas_eval", [zs, lam, c], ca.cse([g, G, grad_L, H]))
    out_fn = ca.Function("feas_out", [zs, c], ca.cse([r, g]))

    name = {"T0": "feas_square", None: "feas_kkt"}.get(fixed, f"feas_square_{fixed}")
    name += "" if fixed is not None or objective_name == "min-control" else "_" + objective_name.replace("-", "_")
    state = ca.SX.sym("state", n + 2 * m + 1)
    y, s, lm, mu = state[:n], state[n:n + m], state[n + m:n + 2 * m], state[n + 2 * m]

    z0 = ca.SX.sym("z0", n)
    # the start pulled into the box (1% of each range inside); slacks and multipliers start positive
    margin = 0.01 * (hi - lo)
    z = ca.fmin(ca.fmax(z0, ca.DM(lo + margin)), ca.DM(hi - margin))
    s0, lm0, mu0 = interior_point_start(eval_fn, z, c, m)
    start = ca.Function(f"{name}_start", [z0, c], [ca.vertcat(z, s0, lm0, mu0)], ["z0", "c"], ["state"])
    iterate = ca.Function(f"{name}_iterate_{FEASIBILITY_BLOCK}", [state, c],
                          [ca.vertcat(*interior_point_steps(eval_fn, y, s, lm, mu, c, m, n, FEASIBILITY_BLOCK))],
                          ["state", "c"], ["next"])
    g_end, _G, gL_end, _H = eval_fn(y, lm, c)
    r_end, _g = out_fn(y, c)
    kkt = ca.mmax(ca.fabs(gL_end))
    compl = ca.mmax(ca.fabs(g_end * lm))
    finish = ca.Function(f"{name}_finish", [state, c], [y * ca.DM(scales), r_end, g_end, lm, kkt, compl],
                         ["state", "c"], ["w", "r", "g", "lam", "kkt", "compl"])
    return FeasibilityFunctions(start, iterate, finish)


#: Convergence of the interior-point result (checked outside the graph).
KKT_TOLERANCE = 1e-8
COMPLEMENTARITY_TOLERANCE = 1e-9


def converged(g: np.ndarray, kkt: np.ndarray, compl: np.ndarray) -> np.ndarray:
    """Stationary (scaled KKT residual), complementary and valid (every scaled inequality >= -1e-9)."""
    kkt, compl = kkt.ravel(), compl.ravel()
    ok = np.all(np.isfinite(g), axis=1) & np.isfinite(kkt) & np.isfinite(compl)
    return ok & (kkt <= KKT_TOLERANCE) & (compl <= COMPLEMENTARITY_TOLERANCE) & np.all(g >= -1e-9, axis=1)


@dataclass
class BatchedFeasibility:
    """The mapped, compiled feasibility Functions of one model and its mapped report Function."""

    model: VehicleModel
    fns: TrimFunctions
    _mapped: dict[str, BlockEvaluator] = field(default_factory=dict)
    _functions: dict[str, FeasibilityFunctions] = field(default_factory=dict)

    def _get(self, key: str, build: Callable[..., ca.Function]) -> BlockEvaluator:
        ev = self._mapped.get(key)
        if ev is None:
            # blocks through a FunctionBuffer over the compiled point: no numpy <-> casadi conversions
            ev = BlockEvaluator(build(), block=BLOCK, threads=1)
            self._mapped[key] = ev
        return ev

    def solve(self, w0: np.ndarray, c: np.ndarray, fixed: str | None, near: bool,
              objective_name: str = "min-control") -> list[np.ndarray]:
        """(w, r, g, lam, kkt, compl) from starts w0 (N, 5 or 6: :func:`unknowns`, unscaled)."""
        steps = FEASIBILITY_NEAR_STEPS if near else FEASIBILITY_STEPS
        obj = objective_name if fixed is None else None
        key = f"{fixed} {obj}"
        if key not in self._functions:
            self._functions[key] = feasibility_functions(self.model, fixed, obj or "min-control")
        fns = self._functions[key]
        start, iterate, finish = (self._get(f"{key} {fn.name()}", lambda fn=fn: fn) for fn in fns)
        if len(c) == 0:
            return [np.zeros((0, size)) for size in finish.out_sizes]
        state = evaluate_blocks(start, len(c), (w0 / scales_of(unknowns(fixed)), c))[0]
        for _ in range(steps // FEASIBILITY_BLOCK):
            state = evaluate_blocks(iterate, len(c), (state, c))[0]
        return evaluate_blocks(finish, len(c), (state, c))

    def check(self, c: np.ndarray, square: bool) -> list[np.ndarray]:
        """The validity check (:mod:`hsv_casadi.trim.validity`) at N points (c: its inputs, (N, k))
        from each of its fixed starts: (w, t, lam, kkt, compl), each (N, starts, ...)."""
        fn = self._get(f"check{square}", lambda: check_function(self.model, square))
        z0 = starts(square)
        n, k = len(c), len(z0)
        if n == 0:
            return [np.zeros((0, k, size)) for size in fn.out_sizes]
        out = evaluate_blocks(fn, n * k, (np.tile(z0, (n, 1)), np.repeat(c, k, axis=0)))
        return [o.reshape(n, k, -1) for o in out]

    def report(self, w_hat: np.ndarray, P: np.ndarray) -> dict[str, np.ndarray]:
        """The trim report Function (:class:`hsv_casadi.trim.nlp.TrimFunctions`) at N points:
        each output as an (N, rows * cols) array (column-major, as the FlatFunction splits it)."""
        rep = self.fns.report
        fn = self._get("report", lambda: rep.flat)
        flat = evaluate_blocks(fn, len(w_hat), (w_hat, P))[0]
        out, k = {}, 0
        for name, (r, cc) in zip(rep.names, rep.shapes, strict=True):
            out[name] = flat[:, k:k + r * cc]
            k += r * cc
        return out


def classify_points(tools_model: VehicleModel, fns: TrimFunctions, batched: BatchedFeasibility,
                    conditions: list[FlightCondition], specs: list[TrimSpec], W: np.ndarray, P: np.ndarray,
                    ) -> list[tuple[float, dict[str, float], bool, TrimStatus, str]]:
    """Status and reason of each point (unscaled trim decision vectors W (N, 10), NLP parameters
    P) with the single trim's own :func:`hsv_casadi.trim.result.classify` (and so
    :func:`hsv_casadi.trim.diagnosis.diagnose`), from one mapped call of its report Function.

    Returns, per point, (residual max-norm, margins, valid, status, message).
    """
    out = batched.report(W / fns.scales, P)
    finite = np.all(np.isfinite(np.hstack([out[k] for k in ("xdot", "stations", "total")])), axis=1)
    res = []
    for i, (cond, spec) in enumerate(zip(conditions, specs, strict=True)):
        checks = dict(zip(CHECKS, out["checks"][i], strict=True))
        _r, rnorm, margins, _active, _conv, status, message = classify(
            tools_model, cond, spec, W[i], fns.scales, out["conditions"][i], out["inequalities"][i],
            out["constraints"][i], checks, bool(finite[i]), SOLVER_STATUS)
        valid = bool(np.all(out["inequalities"][i] >= -1e-9)) and bool(finite[i])
        res.append((rnorm, margins, valid, status, message))
    return res


#: The solver status the diagnosis is given (it names it only where no physics explains a failure).
SOLVER_STATUS = "batched interior point converged"


__all__ = ["FEASIBILITY_STEPS", "SOLVER_STATUS", "BatchedFeasibility", "FeasibilityFunctions", "classify_points",
           "converged", "feasibility_functions", "unknowns"]
