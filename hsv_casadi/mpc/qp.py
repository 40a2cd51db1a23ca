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


class DualActiveSet:
    """The dual active-set iteration of the module docstring.

    A subclass solves a working set's equality-constrained QP: its multipliers
    (:meth:`_multipliers`, >= 0 at the optimum) and every row there (:meth:`_rows_at`, called
    for the working set whose multipliers were computed last, or an empty one: the unconstrained
    minimiser's rows). The iteration, the warm start and the final check are here, shared by the
    dense Cholesky factor of a condensed QP (:class:`DenseQP`) and the Riccati recursion over an
    MPC's stages (:class:`hsv_casadi.mpc.riccati.RiccatiQP`).
    """

    def __init__(self, n: int, *, tol: float = TOLERANCE, max_iter: int | None = None) -> None:
        self.n = n
        self.tol = tol
        self.max_iter = max_iter
        self.active: tuple[int, ...] = ()

    def _multipliers(self, signed: list[int]) -> np.ndarray:
        raise NotImplementedError

    def _rows_at(self, signed: list[int], lam: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def _warm_start(self, lb: np.ndarray, ub: np.ndarray) -> list[int]:
        """The rows of the last working set that this QP has (a finite bound on that side)."""
        return [a for a in self.active if _admissible(a, lb, ub)]

    def _working_set(self, lb: np.ndarray, ub: np.ndarray, warm: bool) -> tuple[list[int], np.ndarray, int]:
        """The optimal working set (signed), its multipliers and the iterations taken."""
        signed = self._warm_start(lb, ub) if warm else []
        lam = np.zeros(0)
        max_iter = self.max_iter or 4 * (self.n + lb.size)
        it = 0
        if signed:
            lam, signed = self._warm_multipliers(signed)
        while True:
            it += 1
            if it > max_iter:
                raise PhysicsError(f"the MPC's QP did not converge in {max_iter} active-set iterations",
                                   limit="qp iterations")
            Gz = self._rows_at(signed, lam)
            viol_up = Gz - ub
            viol_lo = lb - Gz
            if signed:  # the working set holds as equalities
                held = np.abs(np.array(signed)) - 1
                viol_up[held] = viol_lo[held] = -np.inf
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
                target = self._multipliers(signed)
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
        return signed, lam, it

    def _checked(self, Gz: np.ndarray, lb: np.ndarray, ub: np.ndarray, it: int) -> float:
        """The largest violation of the rows ``Gz`` at the solution; raises beyond :data:`ACCEPTED_VIOLATION`."""
        violation = max(float(np.maximum(Gz - ub, lb - Gz).max()), 0.0) if Gz.size else 0.0  # NaN stays NaN
        if not violation <= ACCEPTED_VIOLATION:  # an infeasible QP: the working set's systems broke down
            self.active = ()
            raise PhysicsError(f"the MPC's QP has no solution within its constraints (a row broken by "
                               f"{violation:.3g} after {it} active-set iterations)", limit="qp feasibility")
        return violation

    def _warm_multipliers(self, signed: list[int]) -> tuple[np.ndarray, list[int]]:
        """Multipliers of the previous working set, dropping rows until all are >= 0 (dual feasible)."""
        while signed:
            lam = self._multipliers(signed)
            if np.all(lam >= 0.0):
                return lam, signed
            signed = [a for a, v in zip(signed, lam, strict=True) if v >= 0.0]
        return np.zeros(0), []


def _signs(signed: list[int]) -> np.ndarray:
    return np.array([1.0 if a > 0 else -1.0 for a in signed])


def signed_rows(signed: list[int] | tuple[int, ...], lb: np.ndarray, ub: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rows of a signed working set, their signs (+1 upper, -1 lower) and the bound each holds."""
    a = np.asarray(signed, dtype=int)
    rows = np.abs(a) - 1
    return rows, np.where(a > 0, 1.0, -1.0), np.where(a > 0, ub[rows], lb[rows])


class DenseQP(DualActiveSet):
    """The QP of one Hessian; ``solve(g, lb, ub, G)`` for any gradient and bounds.

    ``H`` is factored once here (``L L' = H``); ``V = L^-1 G'`` too when ``G`` is given
    at construction (constant constraints), otherwise per solve for the working set only.
    """

    def __init__(self, H: np.ndarray, G: np.ndarray | None = None, *, tol: float = TOLERANCE,
                 max_iter: int | None = None) -> None:
        H = np.asarray(H, dtype=float)
        super().__init__(H.shape[0], tol=tol, max_iter=max_iter)
        self.L = np.linalg.cholesky(0.5 * (H + H.T))
        self.G = None if G is None else np.asarray(G, dtype=float)
        self.V = None if self.G is None else solve_triangular(self.L, self.G.T, lower=True)
        #: G H^-1 G' for constant constraints: the working set's systems and G z without products by G
        self.M = None if self.V is None else self.V.T @ self.V
        #: H^-1 and G H^-1 for constant constraints: the minimiser and its rows by products alone
        self.Hinv = None if self.G is None else cho_solve((self.L, True), np.eye(self.n))
        self.GHinv = None if self.G is None else self.G @ self.Hinv
        # the constraint matrix, the rows at the unconstrained minimiser and the bounds of the solve under way
        self._rows: np.ndarray | None = None
        self._Gz0 = self._lb = self._ub = np.zeros(0)

    def solve(self, g: np.ndarray, lb: np.ndarray, ub: np.ndarray, G: np.ndarray | None = None,
              warm: bool = True) -> QPResult:
        G = self.G if G is None else G
        if G is None:
            raise ValueError("DenseQP.solve: no constraint matrix")
        self._rows = G
        g = np.asarray(g, dtype=float)
        if self._constant():  # the unconstrained minimiser and its rows
            assert self.Hinv is not None and self.GHinv is not None
            z0, self._Gz0 = -(self.Hinv @ g), -(self.GHinv @ g)
        else:
            z0 = solve_triangular(self.L.T, solve_triangular(self.L, -g, lower=True), lower=False)
            self._Gz0 = G @ z0
        self._lb, self._ub = lb, ub
        signed, lam, it = self._working_set(lb, ub, warm)
        z = z0 if not signed else z0 - self._hinv_gt(signed, lam)
        return QPResult(z, self.active, it, self._checked(G @ z, lb, ub, it))

    def _constant(self) -> bool:
        return self.M is not None and self._rows is self.G

    def _signed_v(self, signed: list[int]) -> np.ndarray:
        rows = [abs(a) - 1 for a in signed]
        assert self._rows is not None
        if self._constant():
            assert self.V is not None
            V = self.V[:, rows]
        else:
            V = solve_triangular(self.L, self._rows[rows].T, lower=True)
        return V * _signs(signed)[None, :]

    def _rows_at(self, signed: list[int], lam: np.ndarray) -> np.ndarray:
        """G z at z = z0 - H^-1 G_W' (sigma lam)."""
        if not signed:
            return self._Gz0.copy()
        if self._constant():
            assert self.M is not None
            return self._Gz0 - self.M[:, [abs(a) - 1 for a in signed]] @ (_signs(signed) * lam)
        assert self._rows is not None
        return self._Gz0 - self._rows @ self._hinv_gt(signed, lam)

    def _multipliers(self, signed: list[int]) -> np.ndarray:
        M = self._gram(signed)
        M[np.diag_indices_from(M)] += 1e-12 * max(1.0, float(np.trace(M)) / len(signed))
        return cho_solve(cho_factor(M), self._rhs(signed))

    def _rhs(self, signed: list[int]) -> np.ndarray:
        # for an active upper row: G_i z = ub_i; lower: G_i z = lb_i, with its sign flipped so that
        # every multiplier of the working set is >= 0 at the optimum
        rows, sigma, bound = signed_rows(signed, self._lb, self._ub)
        return sigma * (self._Gz0[rows] - bound)

    def _gram(self, signed: list[int]) -> np.ndarray:
        """``sigma G_W H^-1 G_W' sigma``, the working set's system (a fresh array)."""
        if not self._constant():
            V = self._signed_v(signed)
            return V.T @ V
        assert self.M is not None
        rows, sigma = [abs(a) - 1 for a in signed], _signs(signed)
        return self.M[np.ix_(rows, rows)] * np.outer(sigma, sigma)

    def _hinv_gt(self, signed: list[int], lam: np.ndarray) -> np.ndarray:
        """H^-1 G_W' lam (signed rows), by the Cholesky factor (or H^-1 G' for constant rows)."""
        if self._constant():
            assert self.GHinv is not None
            return self.GHinv[[abs(a) - 1 for a in signed]].T @ (_signs(signed) * lam)
        return solve_triangular(self.L.T, self._signed_v(signed) @ lam, lower=False)


def _admissible(a: int, lb: np.ndarray, ub: np.ndarray) -> bool:
    i = abs(a) - 1
    return i < lb.size and bool(np.isfinite(ub[i] if a > 0 else lb[i]))
