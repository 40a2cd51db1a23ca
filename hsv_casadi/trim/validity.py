"""Does a valid point exist? The deterministic check behind the "no valid operating point" diagnosis.

Where the feasibility phase cannot hold the validity constraints, the best point a solver
stops at says nothing reliable: IPOPT's last iterate at its iteration limit, or the batched
interior-point method's, depend on where each stopped. This check answers the question on
its own terms, identically for :func:`hsv_casadi.trim` and the sweep (the same SX Function,
evaluated on its own or mapped and compiled):

    max  t   over (z, t)   s.t.   c_k(z) - t >= 0 (the validity rows of a stage, scaled),
                                  z within its bounds,

z = (alpha, delta, A_D, eta), + T0 when it is free, with theta = alpha + gamma, q = 0,
eta_dot = 0 and u = V cos(alpha) (the speed of the condition). t* is the largest smallest
scaled validity margin any admissible point has: t* < 0 means no point holds those rows.
The stages follow the engine's chain (``STAGES``): the inlet supersonic, then started, the
combustor unchoked, the plume under-expanded, then the rest (fore-body, control surface). With
every row (the last stage) t* < 0 means no valid point exists; the first stage whose t* < 0
names the limit that cannot be held once the ones before it are (a stage of several rows: its
rows that bind at the optimum, positive multiplier). Where that is the inlet (the first two
stages) the single trim's inlet diagnosis stands (:func:`decide` says nothing).
It is solved by a primal-dual interior-point method (slacks, exact Hessian made positive
definite by a modified LDL^T, mu = 0.1 s^T lam / m, fraction to the boundary) with
``CHECK_STEPS`` iterations unrolled, from the fixed starts ``CHECK_STARTS``; the result of the
converged start with the largest t* is the answer (:func:`decide`). A start whose run does
not converge proves nothing, and the check then says nothing (the old diagnosis stands).

The problem is not convex, so t* is the best local optimum from those starts: a "proof" as far
as that optimum is the global one (benchmarks/README.md, bench_sweep.py, shows how far that
held on its grid). It is the same
deterministic computation in both paths, so they agree by construction either way. hsv.trim
runs it only with T0 fixed and q = 0, where its own feasibility phase does not succeed
(:meth:`hsv_casadi.trim.solve.Trimmer._no_valid`); the sweep where its batched one does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from hsv_casadi.flight import FlightCondition
from hsv_casadi.model.limits import variable_bounds, variable_scales
from hsv_casadi.model.vehicle import VehicleModel
from hsv_casadi.parameters import Vehicle
from hsv_casadi.trim.nlp import TRIM_CONSTRAINTS, trim_rows
from hsv_casadi.trim.spec import TrimSpec, describe_fixed
from hsv_casadi.trim.status import TrimStatus

#: Unrolled interior-point iterations of the check.
CHECK_STEPS = 25
#: Fixed starts: (alpha [rad], delta [rad], A_D, eta), and T0 [R] when it is free.
CHECK_STARTS = ((-0.12, 0.41, 0.45, 0.9), (-0.035, 0.52, 0.2, 0.5), (0.0, 0.3, 0.7, 0.5))
CHECK_T0 = 1500.0
#: Per-point inputs: V [ft/s], h [ft], gamma [rad], T0 [R] (used when fixed), then one flag per
#: validity row (1: in the problem), then the model's p.
CHECK_INPUTS = ("V", "h", "gamma", "T0")
#: The stages of the check: the rows each adds (:data:`TRIM_CONSTRAINTS` names).
STAGES = (("inlet_supersonic",), ("diffuser_started",), ("combustor_unchoked",), ("plume_underexpanded",),
          ("forebody_compression", "forebody_below_normal", "control_surface_compression"))
#: The stages whose failure the single trim's own inlet diagnosis explains.
INLET_STAGES = 2
#: The scaled margin an excluded row stands in with.
EXCLUDED = 10.0
#: Convergence of a run (scaled KKT residual, complementarity), the t* below which no valid
#: point exists, and the multiplier above which a row binds (the multipliers of the rows sum to 1).
CHECK_KKT = 1e-8
CHECK_COMPL = 1e-9
NO_VALID = -1e-6
BINDING = 1e-3
TAU = 0.995
MU_FLOOR = 1e-15

#: The order in which a binding limit is named (the engine's dominant physics first).
PRIORITY = ("inlet_supersonic", "diffuser_started", "combustor_unchoked", "plume_underexpanded",
            "forebody_compression", "forebody_below_normal", "control_surface_compression")
#: Failure kind and physical words of each limit that cannot be held.
NO_VALID_WORDS: dict[str, tuple[TrimStatus, str]] = {
    "inlet_supersonic": (TrimStatus.INLET_SUBSONIC, "the engine-inlet flow is subsonic"),
    "diffuser_started": (TrimStatus.DIFFUSER_UNSTART, "the diffuser unstarts"),
    "combustor_unchoked": (TrimStatus.COMBUSTOR_CHOKED, "the combustor chokes"),
    "plume_underexpanded": (TrimStatus.EXHAUST_OVER_EXPANDED, "the exhaust is over-expanded"),
    "forebody_compression": (TrimStatus.LIMIT,
                             "the fore-body flow deflection is below its Newtonian compression limit"),
    "forebody_below_normal": (TrimStatus.LIMIT, "the fore-body flow deflection exceeds 90 deg"),
    "control_surface_compression": (TrimStatus.LIMIT,
                                    "the control surface sees no compression (alpha + delta <= 0)"),
}


def modified_solve(M: ca.SX, b: ca.SX, n: int) -> ca.SX:
    """M^-1 b with M replaced by a positive definite matrix: LDL^T with every pivot d_j taken as
    max(|d_j|, 1e-10 (1 + |M_jj|)) (relative to its own row: the barrier terms of active
    constraints make some diagonal entries huge), unrolled for an n x n M."""
    L = [[ca.SX(0.0)] * n for _ in range(n)]
    d: list[Any] = [ca.SX(0.0)] * n
    for j in range(n):
        dj = M[j, j] - sum((L[j][k] ** 2 * d[k] for k in range(j)), ca.SX(0.0))
        d[j] = ca.fmax(ca.fabs(dj), 1e-10 * (1.0 + ca.fabs(M[j, j])))
        for i in range(j + 1, n):
            L[i][j] = (M[i, j] - sum((L[i][k] * L[j][k] * d[k] for k in range(j)), ca.SX(0.0))) / d[j]
    y: list[Any] = [ca.SX(0.0)] * n
    for i in range(n):
        y[i] = b[i] - sum((L[i][k] * y[k] for k in range(i)), ca.SX(0.0))
    x: list[Any] = [ca.SX(0.0)] * n
    for i in reversed(range(n)):
        x[i] = y[i] / d[i] - sum((L[k][i] * x[k] for k in range(i + 1, n)), ca.SX(0.0))
    return ca.vertcat(*x)


def max_step(v: ca.SX, dv: ca.SX) -> ca.SX:
    """The largest step in (0, 1] keeping v + t dv >= (1 - TAU) v (v > 0)."""
    ratio = ca.if_else(dv < 0, -TAU * v / ca.fmin(dv, -1e-300), 1.0)
    return ca.fmin(1.0, ca.mmin(ratio))


def interior_point_start(eval_fn: ca.Function, y: Any, c: Any, m: int) -> tuple[Any, Any, Any]:
    """The slacks, multipliers and barrier parameter :func:`interior_point` starts from at y:
    s = max(g(y), 0.01), mu = 0.1, lam = mu / s."""
    g0, _G0, _gl0, _H0 = eval_fn(y, ca.DM.zeros(m), c)
    s = ca.fmax(g0, 1e-2)
    mu = ca.SX(0.1)
    return s, mu / s, mu


def interior_point_steps(eval_fn: ca.Function, y: Any, s: Any, lm: Any, mu: Any, c: Any, m: int, n: int,
                         steps: int) -> tuple[Any, Any, Any, Any]:
    """``steps`` iterations of :func:`interior_point` from the full iterate (y, s, lam, mu):
    the next (y, s, lam, mu). Iterations split over several calls give the same iterates."""
    for _ in range(steps):
        gk, Gk, gLk, Hk = eval_fn(y, lm, c)
        sigma = lm / s
        rp = gk - s
        M = Hk + Gk.T @ (Gk * ca.repmat(sigma, 1, n))
        rhs = -gLk + Gk.T @ ((mu - lm * rp) / s - lm)
        dy = modified_solve(M, rhs, n)
        ds = Gk @ dy + rp
        dl = (mu - s * lm - lm * ds) / s
        tp = ca.fmin(max_step(s, ds), 1.0 / (ca.mmax(ca.fabs(dy)) + 1e-300))
        td = max_step(lm, dl)
        y = y + tp * dy
        s = s + tp * ds
        lm = lm + td * dl
        mu = ca.fmax(MU_FLOOR, 0.1 * ca.dot(s, lm) / m)
    return y, s, lm, mu


def interior_point(eval_fn: ca.Function, y: Any, c: Any, m: int, n: int, steps: int) -> tuple[Any, Any]:
    """``steps`` unrolled primal-dual interior-point iterations for min f s.t. g(y) >= 0 from y.

    ``eval_fn(y, lam, c) -> (g, dg/dy, grad_y L, hess_y L)`` with L = f - lam^T g; m rows of g,
    n unknowns. Slacks start at max(g, 0.01), multipliers at mu/s with mu = 0.1; each step solves
    the condensed Newton system (:func:`modified_solve`), keeps s and lam positive by the
    fraction-to-the-boundary rule (:func:`max_step`) and sets mu to a tenth of the mean
    complementarity. Returns the last (y, lam). Shared by the validity check and the sweep's
    batched feasibility phase (which runs it in blocks: :func:`interior_point_start`,
    :func:`interior_point_steps`).
    """
    s, lm, mu = interior_point_start(eval_fn, y, c, m)
    y, s, lm, _mu = interior_point_steps(eval_fn, y, s, lm, mu, c, m, n, steps)
    return y, lm


def names_of(square: bool) -> tuple[str, ...]:
    """The check's unknowns (without t), in order."""
    return ("alpha", "delta", "A_D", "eta") if square else ("alpha", "delta", "A_D", "T0", "eta")


def check_function(model: VehicleModel, square: bool, steps: int = CHECK_STEPS) -> ca.Function:
    """``validity_check(z0, c) -> (w, t, lam, kkt, compl)``: the max-min margin problem from the
    unscaled start z0 (:func:`names_of`); c = (V [ft/s], h [ft], gamma [rad], T0 [R], flags, p...)
    (:func:`point_inputs`).
    w = the unscaled optimum (same order), t its smallest scaled validity margin, lam the
    multipliers of the validity rows (order of TRIM_CONSTRAINTS), kkt the max-norm of the
    Lagrangian's gradient, compl the largest s * lam."""
    v = model.vehicle
    n_p = model.f.size1_in(2)
    names = names_of(square)
    scales = variable_scales(names)
    n = len(names)
    rows, scales_g = trim_rows(model)
    n_v = len(rows)
    g_scales = ca.DM(scales_g)
    bounds = variable_bounds(v.limits, atmosphere=False)
    lo = np.array([bounds[nm][0] for nm in names]) / scales
    hi = np.array([bounds[nm][1] for nm in names]) / scales
    bscale = np.array([model.variable_scales[nm] for nm in names]) / scales

    c = ca.SX.sym("c", len(CHECK_INPUTS) + n_v + n_p)
    V, h, gamma, T0 = c[0], c[1], c[2], c[3]
    flags = c[len(CHECK_INPUTS):len(CHECK_INPUTS) + n_v]
    p = c[len(CHECK_INPUTS) + n_v:]
    y = ca.SX.sym("y", n + 1)
    zs, t = y[:n], y[n]
    w = zs * ca.DM(scales)
    val = dict(zip(names, ca.vertsplit(w), strict=True))
    alpha = val["alpha"]
    x = ca.vertcat(h, V * ca.cos(alpha), alpha, alpha + gamma, 0.0, val["eta"], 0.0)
    u = ca.vertcat(val["delta"], val["A_D"], T0 if square else val["T0"])
    g_valid = flags * (model.constraints(x, u, p)[rows] / g_scales) + (1.0 - flags) * EXCLUDED
    g = ca.vertcat(g_valid - t, (zs - ca.DM(lo)) / ca.DM(bscale), (ca.DM(hi) - zs) / ca.DM(bscale))
    m = g.numel()
    f = -t
    lam = ca.SX.sym("lam", m)
    G = ca.jacobian(g, y)
    grad_L = ca.gradient(f, y) - G.T @ lam
    H = ca.hessian(f - ca.dot(lam, g), y)[0]
    eval_fn = ca.Function("check_eval", [y, lam, c], ca.cse([g, G, grad_L, H]))
    valid_fn = ca.Function("check_valid", [y, c], [g_valid])

    z0 = ca.SX.sym("z0", n)
    margin = 0.01 * (hi - lo)
    z = ca.fmin(ca.fmax(z0 / ca.DM(scales), ca.DM(lo + margin)), ca.DM(hi - margin))
    gv0 = valid_fn(ca.vertcat(z, 0.0), c)
    yk = ca.vertcat(z, ca.mmin(gv0) - 0.1)  # every validity row 0.1 inside: strictly feasible
    yk, lm = interior_point(eval_fn, yk, c, m, n + 1, steps)
    g_end, _G, gL_end, _H = eval_fn(yk, lm, c)
    gv_end = valid_fn(yk, c)
    kkt = ca.mmax(ca.fabs(gL_end))
    compl = ca.mmax(ca.fabs(g_end * lm))
    return ca.Function(f"validity_check_{'square' if square else 'free'}_{steps}", [z0, c],
                       [yk[:n] * ca.DM(scales), ca.mmin(gv_end), lm[:n_v], kkt, compl],
                       ["z0", "c"], ["w", "t", "lam", "kkt", "compl"])


def starts(square: bool) -> np.ndarray:
    """The fixed starts of the check, unscaled, (3, 4 or 5)."""
    return np.array([s if square else (s[0], s[1], s[2], CHECK_T0, s[3]) for s in CHECK_STARTS])


@dataclass(frozen=True)
class NoValid:
    """The answer of the check at a point where no valid point exists."""

    w: np.ndarray  #: the unscaled optimum of the last stage (names_of order): the point closest to validity
    t: float  #: its smallest scaled validity margin (< 0)
    stage: int  #: the first stage that cannot be held
    binding: tuple[str, ...]  #: the limits of that stage that cannot be held, in PRIORITY order


Runs = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _best(runs: Runs) -> tuple[bool, int]:
    """(proven, which start) of one stage's runs (arrays over the starts): proven that no point
    holds the stage's rows, by the converged run with the largest t* (the first of equals);
    (False, -1) where no run converged (nothing proven)."""
    _w, t, _lam, kkt, compl = runs
    t, kkt, compl = np.ravel(t), np.ravel(kkt), np.ravel(compl)
    ok = np.isfinite(t) & (kkt <= CHECK_KKT) & (compl <= CHECK_COMPL)
    if not np.any(ok):
        return False, -1
    best = int(np.flatnonzero(ok)[np.argmax(t[ok])])
    return bool(t[best] < NO_VALID), best


def none_valid(full: Runs) -> bool:
    """Does the last stage (every validity row) prove that no valid point exists?"""
    return _best(full)[0]


def decide(stage_runs: list[Runs]) -> NoValid | None:
    """The answer from the runs of every stage (``stage_runs[k]``: arrays over the starts): the
    first stage proven impossible, if the last one is and the ones before it are proven
    possible; None where a valid point may exist, a run did not converge, or the inlet is the
    limit (its own diagnosis stands)."""
    proven, best = _best(stage_runs[-1])
    if not proven:
        return None
    w_full, t_full = np.asarray(stage_runs[-1][0])[best], float(np.ravel(stage_runs[-1][1])[best])
    for k, runs in enumerate(stage_runs):
        fails, j = _best(runs)
        if j < 0:
            return None
        if not fails:
            continue
        if k < INLET_STAGES:
            return None
        lam = np.asarray(runs[2])[j]
        added = STAGES[k]
        binding = tuple(nm for nm in PRIORITY if nm in added and (
            len(added) == 1 or lam[TRIM_CONSTRAINTS.index(nm)] >= BINDING))
        return NoValid(w_full.copy(), t_full, k, binding) if binding else None
    return None


def stage_flags(k: int) -> np.ndarray:
    """The row flags of stage k (its rows and those of the stages before it)."""
    held = {nm for st in STAGES[:k + 1] for nm in st}
    return np.array([1.0 if nm in held else 0.0 for nm in TRIM_CONSTRAINTS])


#: What holds before each stage, in words.
HELD = ("", "", " wherever the inlet is started", " wherever the inlet is started and the combustor unchoked",
        " wherever the engine runs (inlet started, combustor unchoked, exhaust under-expanded)")


def no_valid_reason(vehicle: Vehicle, condition: FlightCondition, spec: TrimSpec, square: bool,
                    answer: NoValid) -> tuple[TrimStatus, str]:
    """(status, reason) of a point where no valid point exists: the limit that cannot be held,
    in physical words, without a number that depends on where a solver stopped."""
    kind = NO_VALID_WORDS[answer.binding[0]][0]
    words = " and ".join(NO_VALID_WORDS[b][1] for b in answer.binding)
    given = f"with the fixed {describe_fixed(vehicle, condition, spec, spec.user_fixed)} " if spec.user_fixed else ""
    free = "alpha, delta and A_D" if square else "alpha, delta, A_D and T0"
    reason = (f"no valid operating point at {condition.describe()}: {given}{words}{HELD[answer.stage]}, "
              f"for every {free} within their limits")
    return kind, reason


def point_inputs(V: float, h: float, gamma: float, T0: float, p: np.ndarray, stage: int) -> np.ndarray:
    """The check's c at one point, for one stage."""
    return np.concatenate([[V, h, gamma, T0 if math.isfinite(T0) else 0.0], stage_flags(stage),
                           np.asarray(p, dtype=float)])


__all__ = ["CHECK_STEPS", "NO_VALID_WORDS", "STAGES", "NoValid", "check_function", "decide", "max_step",
           "modified_solve", "names_of", "no_valid_reason", "none_valid", "point_inputs", "stage_flags", "starts"]
