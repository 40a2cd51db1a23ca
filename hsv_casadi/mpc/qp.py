"""A small dense QP solver for condensed MPC problems: dual active set with warm start.

    minimise 1/2 z' H z + g' z   subject to   lb <= G z <= ub   (H positive definite)

The dual of this problem is a bound-constrained QP in the multipliers, solved by the
Lawson-Hanson active-set method (the algorithm of DAQP, Arnström et al. 2022): starting
from the unconstrained minimiser z0 = -H^-1 g, the most violated constraint is added to the
working set, a constraint whose multiplier would turn negative is dropped, until z is
feasible and every multiplier >= 0. Each iteration solves a system of the size of the
working set only, with the Cholesky factor of H computed once per problem (once per
controller for a linear MPC, whose H is constant). A typical MPC step has few active
constraints, so it costs a factorisation-free matrix-vector product and a handful of
iterations. The working set of the previous sample starts the next (warm start).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve, solve_triangular

from hsv_casadi.errors import PhysicsError

#: the largest violation of a constraint the solver accepts (scaled units of the rows)
TOLERANCE = 1e-9
#: the largest violation of a row recomputed at the returned solution (its round-off against the
#: working set's systems reaches about 3e-7 on a steep climb's QPs); beyond it the QP has no solution
#: the solver could find, and it says so (PhysicsError) instead of returning a plan that breaks a row
ACCEPTED_VIOLATION = 1e-5


@dataclass(frozen=True)
class QPResult:
    z: np.ndarray  #: the minimiser
    active: tuple[int, ...]  #: signed working set: +(i+1) upper row i active, -(i+1) lower
    iterations: int
    max_violation: float  #: largest violation of lb <= G z <= ub at z


class DenseQP:
    """The QP of one Hessian; ``solve(g, lb, ub, G)`` for any gradient and bounds.

    ``H`` is factored once here (``L L' = H``); ``V = L^-1 G'`` too when ``G`` is given
    at construction (constant constraints), otherwise per solve for the working set only.
    """

    def __init__(self, H: np.ndarray, G: np.ndarray | None = None, *, tol: float = TOLERANCE,
                 max_iter: int | None = None) -> None:
        H = np.asarray(H, dtype=float)
        self.n = H.shape[0]
        self.L = np.linalg.cholesky(0.5 * (H + H.T))
        self.G = None if G is None else np.asarray(G, dtype=float)
        self.V = None if self.G is None else solve_triangular(self.L, self.G.T, lower=True)
        #: G H^-1 G' for constant constraints: the working set's systems and G z without products by G
        self.M = None if self.V is None else self.V.T @ self.V
        self.tol = tol
        self.max_iter = max_iter
        self.active: tuple[int, ...] = ()

    def _v(self, G: np.ndarray, rows: list[int]) -> np.ndarray:
        if self.V is not None and G is self.G:
            return self.V[:, rows]
        return solve_triangular(self.L, G[rows].T, lower=True)

    def solve(self, g: np.ndarray, lb: np.ndarray, ub: np.ndarray, G: np.ndarray | None = None,
              warm: bool = True) -> QPResult:
        G = self.G if G is None else G
        if G is None:
            raise ValueError("DenseQP.solve: no constraint matrix")
        L = self.L
        # unconstrained minimiser
        w0 = solve_triangular(L, -np.asarray(g, dtype=float), lower=True)  # L w0 = -g
        z0 = solve_triangular(L.T, w0, lower=False)
        Gz0 = G @ z0
        signed: list[int] = [a for a in self.active if _admissible(a, lb, ub)] if warm else []
        lam = np.zeros(0)
        max_iter = self.max_iter or 4 * (self.n + G.shape[0])
        it = 0
        if signed:
            lam, signed = self._warm_multipliers(G, Gz0, lb, ub, signed)
        while True:
            it += 1
            if it > max_iter:
                raise PhysicsError(f"the MPC's QP did not converge in {max_iter} active-set iterations",
                                   limit="qp iterations")
            Gz = self._gz(G, Gz0, signed, lam)
            viol_up = Gz - ub
            viol_lo = lb - Gz
            for a in signed:  # the working set holds as equalities
                i = abs(a) - 1
                viol_up[i] = viol_lo[i] = -np.inf
            iu, il = int(np.argmax(viol_up)), int(np.argmax(viol_lo))
            worst = max(viol_up[iu], viol_lo[il])
            if not worst > self.tol:
                break
            signed.append(iu + 1 if viol_up[iu] >= viol_lo[il] else -(il + 1))
            lam = np.append(lam, 0.0)
            # solve for the multipliers of the working set; step back while one is negative
            while True:
                it += 1
                if it > max_iter:
                    raise PhysicsError(f"the MPC's QP did not converge in {max_iter} active-set iterations",
                                       limit="qp iterations")
                target = self._multipliers(G, Gz0, lb, ub, signed)
                if np.all(target >= 0.0):
                    lam = target
                    break
                neg = target < 0.0
                ratios = lam[neg] / (lam[neg] - target[neg])
                lam = lam + float(np.min(ratios)) * (target - lam)
                lam[np.flatnonzero(neg)[int(np.argmin(ratios))]] = 0.0  # the blocking row leaves
                keep = lam > 1e-14
                signed = [a for a, k in zip(signed, keep, strict=True) if k]
                lam = lam[keep]
                if not signed:
                    break
        self.active = tuple(signed)
        z = z0 if not signed else z0 - self._hinv_gt(G, signed, lam)
        Gz = G @ z
        violation = float(max(np.max(Gz - ub, initial=0.0), np.max(lb - Gz, initial=0.0)))
        if not violation <= ACCEPTED_VIOLATION:  # an infeasible QP: the working set's systems broke down
            self.active = ()
            raise PhysicsError(f"the MPC's QP has no solution within its constraints (a row broken by "
                               f"{violation:.3g} after {it} active-set iterations)", limit="qp feasibility")
        return QPResult(z, self.active, it, violation)

    def _rhs(self, Gz0: np.ndarray, lb: np.ndarray, ub: np.ndarray, signed: list[int]) -> np.ndarray:
        # for an active upper row: G_i z = ub_i; lower: G_i z = lb_i, with its sign flipped so that
        # every multiplier of the working set is >= 0 at the optimum
        out = np.empty(len(signed))
        for k, a in enumerate(signed):
            i = abs(a) - 1
            out[k] = (Gz0[i] - ub[i]) if a > 0 else (lb[i] - Gz0[i])
        return out

    def _signed_v(self, G: np.ndarray, signed: list[int]) -> np.ndarray:
        V = self._v(G, [abs(a) - 1 for a in signed])
        return V * np.array([1.0 if a > 0 else -1.0 for a in signed])[None, :]

    def _constant(self, G: np.ndarray) -> bool:
        return self.M is not None and G is self.G

    def _gz(self, G: np.ndarray, Gz0: np.ndarray, signed: list[int], lam: np.ndarray) -> np.ndarray:
        """G z at z = z0 - H^-1 G_W' (sigma lam)."""
        if not signed:
            return Gz0.copy()
        if self._constant(G):
            assert self.M is not None
            rows = [abs(a) - 1 for a in signed]
            sigma = np.array([1.0 if a > 0 else -1.0 for a in signed])
            return Gz0 - self.M[:, rows] @ (sigma * lam)
        return G @ (-self._hinv_gt(G, signed, lam)) + Gz0

    def _multipliers(self, G: np.ndarray, Gz0: np.ndarray, lb: np.ndarray, ub: np.ndarray,
                     signed: list[int]) -> np.ndarray:
        if self._constant(G):
            assert self.M is not None
            rows = [abs(a) - 1 for a in signed]
            sigma = np.array([1.0 if a > 0 else -1.0 for a in signed])
            M = self.M[np.ix_(rows, rows)] * np.outer(sigma, sigma)
        else:
            V = self._signed_v(G, signed)
            M = V.T @ V
        M[np.diag_indices_from(M)] += 1e-12 * max(1.0, float(np.trace(M)) / len(signed))
        return cho_solve(cho_factor(M), self._rhs(Gz0, lb, ub, signed))

    def _warm_multipliers(self, G: np.ndarray, Gz0: np.ndarray, lb: np.ndarray, ub: np.ndarray,
                          signed: list[int]) -> tuple[np.ndarray, list[int]]:
        """Multipliers of the previous working set, dropping rows until all are >= 0 (dual feasible)."""
        while signed:
            lam = self._multipliers(G, Gz0, lb, ub, signed)
            if np.all(lam >= 0.0):
                return lam, signed
            signed = [a for a, v in zip(signed, lam, strict=True) if v >= 0.0]
        return np.zeros(0), []

    def _hinv_gt(self, G: np.ndarray, signed: list[int], lam: np.ndarray) -> np.ndarray:
        """H^-1 G_W' lam (signed rows), by the Cholesky factor."""
        V = self._signed_v(G, signed)
        return solve_triangular(self.L.T, V @ lam, lower=False)


def _admissible(a: int, lb: np.ndarray, ub: np.ndarray) -> bool:
    i = abs(a) - 1
    return i < lb.size and bool(np.isfinite(ub[i] if a > 0 else lb[i]))
