"""Newton paths of the trim: square solves, and Newton on the optimality conditions.

They settle most trims without IPOPT (about a millisecond saved each) and are accepted only
where they are provably the answer IPOPT would give: conditions at round-off, inside every
bound and constraint, and for an objective at a strict minimum of the equality-constrained
problem. Anything else returns None and IPOPT solves from the same start.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from hsv_casadi.trim.layout import W
from hsv_casadi.trim.nlp import TrimFunctions
from hsv_casadi.trim.spec import CONDITIONS, VARIABLES, TrimSpec


@dataclass(frozen=True)
class WarmData:
    """What a warm start from a trim can reuse: multipliers of the conditions and the Hessian of
    the Lagrangian in the scaled variables ``scales`` (a chord matrix; refreshed when it fails)."""

    scales: np.ndarray
    multipliers: np.ndarray | None
    hessian: np.ndarray | None


class NewtonResult(NamedTuple):
    """A settled Newton path: the scaled point, the steps taken, what a warm start can reuse."""

    w_hat: np.ndarray
    steps: int
    warm: WarmData | None


def newton(fns: TrimFunctions, w_hat: np.ndarray, P: np.ndarray, spec: TrimSpec, lo_hat: np.ndarray,
           hi_hat: np.ndarray, steps: int, require: bool = True) -> NewtonResult | None:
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
        cond, ineq, jac = (np.asarray(v) for v in fns.newton_system(w, P))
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
    return NewtonResult(best, best_k, None) if (inside and ok) else None

def cold_newton(fns: TrimFunctions, w0: np.ndarray, P: np.ndarray, spec: TrimSpec, lo: np.ndarray,
                hi: np.ndarray) -> NewtonResult | None:
    """Newton without IPOPT from a cold start, where it is safe; None otherwise.

    A square problem is Newton on its conditions. With one free degree and T0 free, T0 is
    held at its starting value for a square Newton solve, and Newton on the optimality
    conditions then runs from that trim (accepted only at a strict minimum with no
    constraint active, as for a warm start).
    """
    s = fns.scales
    if spec.degrees_of_freedom == 0:
        return newton(fns, w0 / s, P, spec, lo / s, hi / s, steps=15)
    if spec.degrees_of_freedom != 1 or "T0" in spec.fixed:
        return None
    held = replace(spec, fixed={**spec.fixed, "T0": float(w0[W["T0"]])})
    square = newton(fns, w0 / s, P, held, lo / s, hi / s, steps=15)
    if square is None:
        return None
    optimum = kkt_newton(fns, square.w_hat, P, spec, lo / s, hi / s, steps=12)
    return None if optimum is None else optimum._replace(steps=square.steps + optimum.steps)

def kkt_newton(fns: TrimFunctions, w_hat: np.ndarray, P: np.ndarray, spec: TrimSpec, lo_hat: np.ndarray,
               hi_hat: np.ndarray, steps: int, warm: WarmData | None = None) -> NewtonResult | None:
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
    usable = warm is not None and np.array_equal(warm.scales, fns.scales)
    H = warm.hessian if usable and warm is not None else None
    if usable and warm is not None and warm.multipliers is not None:
        lam = warm.multipliers.copy()
    else:
        lam = np.zeros(len(CONDITIONS))
        gJ, _, _, jac = (np.asarray(v) for v in fns.kkt_gradient(w, lam, P))  # at lam = 0: grad J
        lam[rows] = -np.linalg.lstsq(jac[np.ix_(rows, cols)].T, gJ.ravel()[cols], rcond=None)[0]
    lam[[i for i in range(len(CONDITIONS)) if i not in rows]] = 0.0
    Hc = None if H is None else H[np.ix_(cols, cols)]
    F_norm = np.inf
    for k in range(steps + 1):
        if Hc is None:
            gL, cond, ineq, jac, H = (np.asarray(v) for v in fns.kkt_system(w, lam, P))
            Hc = H[np.ix_(cols, cols)]
        else:
            gL, cond, ineq, jac = (np.asarray(v) for v in fns.kkt_gradient(w, lam, P))
        F = np.concatenate([gL.ravel()[cols], cond.ravel()[rows]])
        Jg = jac[np.ix_(rows, cols)]
        done = np.max(np.abs(F[n:])) <= 1e-13 and np.max(np.abs(F[:n])) <= 1e-11
        if done or k == steps or not np.all(np.isfinite(F)):
            break
        if np.max(np.abs(F)) > 0.1 * F_norm:
            H = np.asarray(fns.kkt_system(w, lam, P)[4])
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
    return NewtonResult(w, k, WarmData(fns.scales.copy(), lam.copy(), H))

