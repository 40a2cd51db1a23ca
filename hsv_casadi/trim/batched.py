"""The batched trim path: unrolled Newton steps in one SX Function, mapped over many points.

Level or climbing flight (flight-path angle gamma, q = eta_dot = 0) at a Mach number and an
altitude of the US 1976 atmosphere, in the form of :mod:`hsv_casadi.trim.nlp`. theta =
alpha + gamma and u = V cos(alpha), so the speed and the flight path hold by construction,
leaving the four force conditions r = (u_dot/g, V alpha_dot/g, q_dot Iyy/(m g L),
eta_ddot/omega1^2) (docs/conventions.md §4) in the five unknowns (alpha, delta, A_D, T0, eta)
(:data:`UNKNOWNS`):

* **One unknown fixed (square).** Any one of the five (T0 the usual one) is a per-point
  input; ``SQUARE_STEPS`` Newton steps on r in the other four, each clipped to one scale unit
  of every variable, are unrolled in the graph.
* **An objective (none fixed).** The optimality (KKT) conditions of min J(w) subject to r = 0,
  grad_w J + J_r^T lam = 0 and r = 0, nine equations in (alpha, delta, A_D, T0, eta, lam), with
  the trim NLP's objectives (:func:`objective`): ``min-control`` J = sum(((u - u_nom)/s_u)^2)
  with the scales of :data:`hsv_casadi.trim.nlp.CONTROL_SCALES`, ``min-fuel`` J = T0/1000 R.
  This is the equality-constrained problem; a point is accepted only where no bound or
  validity constraint is active and the Hessian of the Lagrangian is positive on the
  manifold (then it is the optimum IPOPT finds, as for :func:`hsv_casadi.trim.newton.kkt_newton`).

Each mapped Function is compiled to C once per graph (:func:`hsv_casadi.codegen.compiled`)
and called on whole arrays: no Python loop per point, or on one point's few starts (the single
trim's compiled path, :mod:`hsv_casadi.trim.solve`). A result is accepted where its residual is
below the tolerances here, every limit holds (:func:`within_limits`) and, for an objective, the
point is a strict minimum (:func:`strict_minimum`). A sweep's continuation across its grid
(:mod:`hsv_casadi.sweep.continuation`) calls these Functions from seeds and from converged
neighbours; its final acceptance uses the model's own f and constraints
(:mod:`hsv_casadi.sweep.evaluate`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from hsv_casadi.atmosphere import us1976
from hsv_casadi.codegen import BlockEvaluator
from hsv_casadi.model.limits import VARIABLE_SCALES
from hsv_casadi.model.shared import shared_graph
from hsv_casadi.model.vehicle import VehicleModel
from hsv_casadi.names import SWEEP_OBJECTIVES
from hsv_casadi.trim.nlp import CONTROL_SCALES, TRIM_CONSTRAINTS, trim_rows

#: Unrolled Newton steps of the square trim, and of the KKT system.
SQUARE_STEPS = 8
KKT_STEPS = 10
#: Steps from a converged neighbour's trim (a close start).
NEIGHBOUR_STEPS = 5
#: The unknowns of the level (or climbing) trim, and their scales [rad, rad, -, R, -].
UNKNOWNS = ("alpha", "delta", "A_D", "T0", "eta")
UNKNOWN_SCALES = {n: VARIABLE_SCALES[n] for n in UNKNOWNS}
#: Each unknown's column in the (N, 5) arrays of the batched trims.
UNKNOWN = {name: i for i, name in enumerate(UNKNOWNS)}
#: The objectives a batched trim solves (those of the trim NLP, hsv_casadi.trim.nlp).
OBJECTIVES = SWEEP_OBJECTIVES
#: Per-point inputs of the batched Functions: Mach [-], h [ft], gamma [rad], the fixed unknown's
#: value (internal units; unused with an objective), then the model's p.
POINT_INPUTS = ("mach", "h", "gamma", "fixed")


def free_unknowns(fixed: str | None) -> tuple[str, ...]:
    """The unknowns a batched trim solves for: :data:`UNKNOWNS` without the fixed one."""
    if fixed is not None and fixed not in UNKNOWNS:
        raise ValueError(f"fixed={fixed!r}: one of {', '.join(UNKNOWNS)}")
    return tuple(n for n in UNKNOWNS if n != fixed)


def scales_of(names: tuple[str, ...]) -> np.ndarray:
    """The scales of named unknowns (1 for any not in :data:`UNKNOWN_SCALES`, e.g. eta_dot)."""
    return np.array([UNKNOWN_SCALES.get(n, 1.0) for n in names])


#: Scales of the unknowns with T0 fixed (alpha, delta, A_D, eta) and with none fixed.
SQUARE_SCALES = scales_of(free_unknowns("T0"))
KKT_SCALES = scales_of(UNKNOWNS)


def assemble(names: tuple[str, ...], w: Any, fixed: str | None, value: Any) -> dict[str, Any]:
    """The five unknowns by name from the solved ones ``w`` (in the order ``names``) and the fixed one."""
    out = {n: w[i] for i, n in enumerate(names)}
    if fixed is not None:
        out[fixed] = value
    return out


def objective(model: VehicleModel, name: str, u: Any) -> Any:
    """The trim NLP's objective J(u) of :mod:`hsv_casadi.trim.nlp` (u = delta, A_D, T0):
    ``min-control`` sum(((u - u_nom)/s_u)^2), ``min-fuel`` T0/1000 R."""
    if name == "min-control":
        return ca.sumsqr((u - ca.DM(model.vehicle.nominal.controls.as_list())) / ca.DM(CONTROL_SCALES))
    if name == "min-fuel":
        return u[2] / 1e3
    raise ValueError(f"objective {name!r}: the batched trims solve {', '.join(OBJECTIVES)}")


def state_of(model: VehicleModel, mach: Any, h: Any, gamma: Any, alpha: Any, eta: Any) -> tuple[Any, Any]:
    """x = [h, V cos(alpha), alpha, alpha + gamma, 0, eta, 0] with V = M a(h) of US 1976."""
    _T, _P, _rho, a = us1976(h)
    V = mach * a
    return ca.vertcat(h, V * ca.cos(alpha), alpha, alpha + gamma, 0.0, eta, 0.0), V


def scaled_conditions(model: VehicleModel, x: Any, u: Any, p: Any, V: Any) -> Any:
    """(u_dot/g, V alpha_dot/g, q_dot Iyy/(m g L), eta_ddot/omega1^2): the force rows of the trim NLP
    (m, Iyy and omega1 those of p, entries of the graph)."""
    v = model.vehicle
    g = v.mass.g
    mass, Iyy, omega = (p[model.p_index(n)] for n in ("mass", "Iyy", "omega"))
    xdot = model.f(x, u, p)
    return ca.vertcat(xdot[1] / g, V * xdot[2] / g, xdot[4] * Iyy / (mass * g * v.geometry.length),
                      xdot[6] / omega**2)


def _clipped(step: Any, limit: float = 1.0) -> Any:
    """The step scaled down so that no scaled component exceeds ``limit`` (direction kept)."""
    biggest = ca.mmax(ca.fabs(step))
    return step * ca.fmin(1.0, limit / (biggest + 1e-300))


def square_function(model: VehicleModel, fixed: str = "T0", steps: int = SQUARE_STEPS,
                    name: str | None = None) -> ca.Function:
    """``trim_square(z0, c) -> (w, r, g)``: ``steps`` Newton steps on the four force conditions
    with the unknown ``fixed`` held at c[3].

    z0 = the scaled other four unknowns (:func:`free_unknowns`); c = (Mach, h [ft], gamma [rad],
    the fixed value, p...). Out: w unscaled (the same four), r the conditions, g the margins.
    """
    n_p = model.f.size1_in(2)
    names = free_unknowns(fixed)
    scales = ca.DM(scales_of(names))
    z0 = ca.SX.sym("z0", 4)
    c = ca.SX.sym("c", len(POINT_INPUTS) + n_p)
    mach, h, gamma = c[0], c[1], c[2]
    p = c[len(POINT_INPUTS):]

    def point(w: Any) -> tuple[Any, Any, Any]:
        v = assemble(names, w, fixed, c[3])
        x, V = state_of(model, mach, h, gamma, v["alpha"], v["eta"])
        return x, ca.vertcat(v["delta"], v["A_D"], v["T0"]), V

    zs = ca.SX.sym("z", 4)
    x, u, V = point(zs * scales)
    r = scaled_conditions(model, x, u, p, V)
    step_fn = ca.Function("square_step", [zs, c], ca.cse([r, ca.jacobian(r, zs)]))
    z = z0
    for _ in range(steps):
        rk, jk = step_fn(z, c)
        z = z + _clipped(-ca.solve(jk, rk))
    r_end, _ = step_fn(z, c)
    w_end = z * scales
    x_end, u_end, _ = point(w_end)
    g_end = model.constraints(x_end, u_end, p)
    # calling the SX step Function on SX arguments inlines it: one SX graph of all the steps
    return ca.Function(name or ("trim_square" if fixed == "T0" else f"trim_square_{fixed}"), [z0, c],
                       [w_end, r_end, g_end], ["z0", "c"], ["w", "r", "g"])


def kkt_function(model: VehicleModel, objective_name: str = "min-control", steps: int = KKT_STEPS) -> ca.Function:
    """``trim_kkt(w0, c) -> (w, lam, F, g, H, Jr)``: Newton on the optimality conditions of the
    objective (:func:`objective`).

    w = (alpha, delta, A_D, T0, eta) unscaled; c = (Mach, h [ft], gamma [rad], unused, p...);
    the multipliers start from the least-squares estimate at w0. F is the KKT residual at the
    end (stationarity in the scaled variables, then the four conditions).
    """
    n_p = model.f.size1_in(2)
    w0 = ca.SX.sym("w0", 5)
    c = ca.SX.sym("c", len(POINT_INPUTS) + n_p)
    mach, h, gamma = c[0], c[1], c[2]
    p = c[len(POINT_INPUTS):]
    ws = ca.SX.sym("w", 5)
    lam = ca.SX.sym("lam", 4)
    w = ws * ca.DM(KKT_SCALES)
    x, V = state_of(model, mach, h, gamma, w[0], w[4])
    u = ca.vertcat(w[1], w[2], w[3])
    r = scaled_conditions(model, x, u, p, V)
    J = objective(model, objective_name, u)
    Jr = ca.jacobian(r, ws)
    gJ = ca.gradient(J, ws)
    L = J + ca.dot(lam, r)
    gL = ca.gradient(L, ws)
    H = ca.hessian(L, ws)[0]
    F = ca.vertcat(gL, r)
    K = ca.blockcat([[H, Jr.T], [Jr, ca.SX.zeros(4, 4)]])
    lam_ls = -ca.solve(Jr @ Jr.T, Jr @ gJ)
    newton_fn = ca.Function("kkt_step", [ws, lam, c], ca.cse([F, K]))
    init_fn = ca.Function("kkt_init", [ws, c], ca.cse([lam_ls]))
    zs = w0 / ca.DM(KKT_SCALES)
    lm = init_fn(zs, c)
    for _ in range(steps):
        Fk, Kk = newton_fn(zs, lm, c)
        d = -ca.solve(Kk, Fk)
        t = ca.fmin(1.0, 1.0 / (ca.mmax(ca.fabs(d[:5])) + 1e-300))  # the w step clipped, lam along
        zs = zs + t * d[:5]
        lm = lm + t * d[5:]
    F_end, K_end = newton_fn(zs, lm, c)
    w_end = zs * ca.DM(KKT_SCALES)
    x_end, _ = state_of(model, mach, h, gamma, w_end[0], w_end[4])
    g_end = model.constraints(x_end, w_end[1:4], p)
    # the Hessian of the Lagrangian and the condition Jacobian at the end, row-major, for the
    # second-order check (a strict minimum on the constraint manifold)
    H_end, Jr_end = K_end[:5, :5], K_end[5:, :5]
    name = "trim_kkt" if objective_name == "min-control" else "trim_kkt_" + objective_name.replace("-", "_")
    return ca.Function(name, [w0, c], [w_end, lm, F_end, g_end, ca.vec(H_end.T), ca.vec(Jr_end.T)],
                       ["w0", "c"], ["w", "lam", "F", "g", "H", "Jr"])


def inequality_names(model: VehicleModel) -> tuple[str, ...]:
    """The inequalities of an objective trim, in the order of :func:`active_function`'s g: the
    trim's validity rows (:data:`hsv_casadi.trim.nlp.TRIM_CONSTRAINTS`), then each unknown's
    lower and upper bound (``alpha_min``, ``alpha_max``, ...)."""
    return (*TRIM_CONSTRAINTS, *(f"{n}_{side}" for n in UNKNOWNS for side in ("min", "max")))


def active_function(model: VehicleModel, objective_name: str = "min-control", steps: int = SQUARE_STEPS,
                    name: str | None = None) -> ca.Function:
    """``trim_active(z0, c, e) -> (w, r, g, mu)``: an objective's trim with one inequality active.

    ``steps`` Newton steps, clipped as the square ones, on the five equations
    (r(w), e . g(w)) = 0 in the five unknowns: the force conditions and the inequality that the
    one-hot ``e`` selects (:func:`inequality_names`; g scaled as the NLP's: validity rows over
    their scales, bound distances over the variables' scales). Then the multiplier mu of that
    inequality from stationarity, grad J + J_r^T lam - mu grad g_k = 0 (:func:`objective`). With
    mu > 0 and every other inequality held the point is a strict local minimum: the trims form a
    curve, and along it into the valid side J rises at the rate mu (d g_k/ds).
    z0 scaled (alpha, delta, A_D, T0, eta); c = (Mach, h [ft], gamma [rad], unused, p...).
    """
    n_p = model.f.size1_in(2)
    rows, scales_g = trim_rows(model)
    g_scales = ca.DM(scales_g)
    lo = np.array([model.bounds[nm][0] for nm in UNKNOWNS])
    hi = np.array([model.bounds[nm][1] for nm in UNKNOWNS])
    s_model = np.array([model.variable_scales[nm] for nm in UNKNOWNS])
    m = len(inequality_names(model))
    z0 = ca.SX.sym("z0", 5)
    c = ca.SX.sym("c", len(POINT_INPUTS) + n_p)
    e = ca.SX.sym("e", m)
    mach, h, gamma = c[0], c[1], c[2]
    p = c[len(POINT_INPUTS):]
    zs = ca.SX.sym("z", 5)
    w = zs * ca.DM(KKT_SCALES)
    x, V = state_of(model, mach, h, gamma, w[0], w[4])
    u = ca.vertcat(w[1], w[2], w[3])
    r = scaled_conditions(model, x, u, p, V)
    dist = [((w[j] - lo[j]) / s_model[j], (hi[j] - w[j]) / s_model[j]) for j in range(5)]
    g = ca.vertcat(model.constraints(x, u, p)[rows] / g_scales, *(d for pair in dist for d in pair))
    F = ca.vertcat(r, ca.dot(e, g))
    A = ca.jacobian(F, zs)
    step_fn = ca.Function("active_step", [zs, c, e], ca.cse([F, A]))
    gJ = ca.gradient(objective(model, objective_name, u), zs)
    mu_fn = ca.Function("active_mu", [zs, c, e], ca.cse([-ca.solve(A.T, -gJ)[4], r, g]))
    z = z0
    for _ in range(steps):
        Fk, Ak = step_fn(z, c, e)
        z = z + _clipped(-ca.solve(Ak, Fk))
    mu, r_end, g_end = mu_fn(z, c, e)
    if name is None:
        name = "trim_active_" + objective_name.replace("-", "_") + (f"_{steps}" if steps != SQUARE_STEPS else "")
    return ca.Function(name, [z0, c, e], [z * ca.DM(KKT_SCALES), r_end, g_end, mu], ["z0", "c", "e"],
                       ["w", "r", "g", "mu"])


def square_name(fixed: str, near: bool = False) -> str:
    """The name of the square trim Function with ``fixed`` held (``near``: from a neighbour)."""
    return ("trim_square" if fixed == "T0" else f"trim_square_{fixed}") + ("_near" if near else "")


@dataclass
class BatchedTrim:
    """The batched trim Functions of one model, built, mapped and compiled on first use (once
    per worker): the square Newton for each fixed unknown, the KKT Newton for each objective."""

    model: VehicleModel
    #: points per compiled call: a sweep's blocks, or a single trim's starts
    block: int = 0
    _mapped: dict[str, BlockEvaluator] = field(default_factory=dict)
    _points: dict[str, tuple[ca.Function, ca.Function]] = field(default_factory=dict)

    @classmethod
    def build(cls, model: VehicleModel) -> BatchedTrim:
        return cls(model)

    def point(self, key: str, build: Callable[[], ca.Function]) -> ca.Function:
        """The per-point Function the evaluator of ``key`` compiles (built and traced once; a
        single trim compiles it ahead, with the report, :meth:`hsv_casadi.trim.solve.Trimmer`)."""
        if key not in self._points:
            def both() -> tuple[ca.Function, ca.Function]:
                fn = build()
                return fn, BlockEvaluator.point_function(fn)

            # the same Functions for every model of the case (hsv_casadi.model.shared.shared_graph)
            self._points[key] = shared_graph(self.model, ("batched trim", key), both)
        return self._points[key][1]

    def square_point(self, fixed: str = "T0") -> ca.Function:
        """:meth:`point` of the square trim with ``fixed`` held, from a cold start."""
        name = square_name(fixed)
        return self.point(name, lambda: square_function(self.model, fixed, SQUARE_STEPS, name))

    def kkt_point(self, objective_name: str = "min-control") -> ca.Function:
        """:meth:`point` of the KKT trim of ``objective_name``."""
        return self.point(f"kkt {objective_name}", lambda: kkt_function(self.model, objective_name))

    def _call(self, key: str, build: Callable[[], ca.Function], n: int, *args: np.ndarray) -> list[np.ndarray]:
        ev = self._mapped.get(key)
        if ev is None:
            # blocks through a FunctionBuffer over the compiled point: no numpy <-> casadi conversions
            point = self.point(key, build)
            ev = BlockEvaluator(self._points[key][0], block=self.block or BLOCK, threads=1, point=point)
            self._mapped[key] = ev
        if n == 0:
            return [np.zeros((0, size)) for size in ev.out_sizes]
        return evaluate_blocks(ev, n, args)

    def solve_square(self, w0: np.ndarray, c: np.ndarray, near: bool = False, fixed: str = "T0") -> list[np.ndarray]:
        """(w, r, g) of the square Newton with ``fixed`` held at c[:, 3], from starts w0 (N, 4: the
        other unknowns, :func:`free_unknowns`) at inputs c (N, 4 + n_p); ``near``: fewer steps,
        for starts at a converged neighbour."""
        steps = NEIGHBOUR_STEPS if near else SQUARE_STEPS
        name = square_name(fixed, near)
        return self._call(name, lambda: square_function(self.model, fixed, steps, name), len(c),
                          w0 / scales_of(free_unknowns(fixed)), c)

    def solve_active(self, w0: np.ndarray, c: np.ndarray, e: np.ndarray, near: bool = False,
                     objective_name: str = "min-control") -> list[np.ndarray]:
        """(w, r, g, mu) of the objective's trim with the inequality e (N, one-hot) active, from
        starts w0 (N, 5: alpha, delta, A_D, T0, eta) (:func:`active_function`)."""
        steps = NEIGHBOUR_STEPS if near else SQUARE_STEPS
        return self._call(f"active {objective_name} {steps}",
                          lambda: active_function(self.model, objective_name, steps), len(c), w0 / KKT_SCALES, c, e)

    def solve_kkt(self, w0: np.ndarray, c: np.ndarray, objective_name: str = "min-control") -> list[np.ndarray]:
        """(w, lam, F, g, H, Jr) of Newton on the KKT conditions of ``objective_name`` from w0
        (N, 5: alpha, delta, A_D, T0, eta)."""
        return self._call(f"kkt {objective_name}", lambda: kkt_function(self.model, objective_name), len(c), w0, c)


#: Columns per call of a compiled map (the map of a fixed size is compiled once).
BLOCK = 128


def evaluate_blocks(ev: BlockEvaluator, n: int, args: tuple[np.ndarray, ...]) -> list[np.ndarray]:
    """The outputs (each (n, size)) of a per-point Function behind ``ev`` at n points whose
    inputs are the rows of ``args``."""
    return list(ev.split(ev(np.hstack([np.asarray(a, dtype=float).reshape(n, -1) for a in args]))))


#: Accepted: the scaled residual of the square Newton's conditions; of the KKT Newton's
#: conditions and of its stationarity (in the scaled unknowns).
SQUARE_TOLERANCE = 1e-11
KKT_CONDITION_TOLERANCE = 1e-13
KKT_STATIONARITY_TOLERANCE = 1e-11
#: Starting points of the first passes: (alpha [rad], delta [rad], A_D, eta); T0 [R] for the KKT.
SEEDS = ((-0.12, 0.41, 0.45, 0.9), (-0.035, 0.52, 0.2, 0.5), (0.0, 0.3, 0.7, 0.5))
SEED_T0 = 1500.0


def full_unknowns(w: np.ndarray, fixed: str | None, value: np.ndarray) -> np.ndarray:
    """(N, 5) unknowns in UNKNOWNS order from the solved ones w (:func:`free_unknowns` order)
    and the fixed unknown's ``value`` (w itself with an objective)."""
    if fixed is None:
        return w
    out = np.empty((len(w), len(UNKNOWNS)))
    out[:, [UNKNOWN[name] for name in free_unknowns(fixed)]] = w
    out[:, UNKNOWN[fixed]] = value
    return out


def within_limits(model: VehicleModel, w: np.ndarray, g: np.ndarray, fixed: str | None, strict: bool) -> np.ndarray:
    """Everything finite, every validity row of the trim and every free unknown's bound held:
    ``strict`` 1e-6 inside (scaled; a KKT point, whose inequalities must all be inactive), else
    to -1e-9 (validity rows, scaled) and -1e-12 (bounds, unscaled). w (N, 5) in UNKNOWNS order."""
    rows, g_scale = trim_rows(model)
    tol = 1e-6 if strict else -1e-12
    ok = np.all(np.isfinite(w), axis=1) & np.all(np.isfinite(g), axis=1)
    ok &= np.all(g[:, rows] / g_scale >= (1e-6 if strict else -1e-9), axis=1)
    for name in UNKNOWNS:
        if name == fixed:
            continue
        lo, hi = model.bounds[name]
        s = model.variable_scales[name] if strict else 1.0
        ok &= (w[:, UNKNOWN[name]] - lo) / s >= tol
        ok &= (hi - w[:, UNKNOWN[name]]) / s >= tol
    return ok


def strict_minimum(H: np.ndarray, Jr: np.ndarray) -> np.ndarray:
    """The Hessian of the Lagrangian (N, 25, row-major 5 x 5) positive definite on the null space
    of the condition Jacobian (N, 20, row-major 4 x 5)."""
    n = len(H)
    if n == 0:
        return np.zeros(0, dtype=bool)
    n_w = len(UNKNOWNS)
    Hm = H.reshape(n, n_w, n_w)
    Jm = Jr.reshape(n, -1, n_w)
    ok = np.all(np.isfinite(Hm.reshape(n, -1)), axis=1) & np.all(np.isfinite(Jm.reshape(n, -1)), axis=1)
    res = np.zeros(n, dtype=bool)
    if np.any(ok):
        _u, sv, vt = np.linalg.svd(Jm[ok])
        full_rank = sv[:, -1] > 1e-12 * sv[:, 0]
        z = vt[:, -1, :]  # the one null direction of a rank-4 4x5 Jacobian
        curvature = np.einsum("ni,nij,nj->n", z, Hm[ok], z)
        res[ok] = full_rank & (curvature > 0)
    return res
