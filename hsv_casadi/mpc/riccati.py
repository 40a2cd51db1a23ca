"""The tracking MPCs' QP by the Riccati recursion in generated C, its working set held as equalities.

The QP of :meth:`hsv_casadi.mpc.tracking._Tracking.solve_affine` is

    min  sum_{k=1}^{N} 1/2 (a_k - a_t,k)' Q_k (a_k - a_t,k) + sum_{k=0}^{N-1} 1/2 (u_k - u_t)' R (u_k - u_t)
    s.t. a_{k+1} = A_k a_k + B_k u_k + d_k  (a_0 given),
         the linearised margins, state and input bounds,

with Q_k = Q for k < N, Q_N at the last node, R = diag(r) (docs/mpc.md). With some of its
inequalities held as equalities, at most ``SLOTS`` on a node, C_k a_k + D_k u_k = e_k (a margin
on node k, an input bound, or a state bound on node k + 1 written through the model on node k), it
is solved by the backward recursion of the cost-to-go V_k(a) = 1/2 a' P_k a + p_k' a: with
H_uu = R + B' P B, H_ua = B' P A, h_u = B' (P d + p) - R u_t and S_k the diagonal 0/1 mask of the
slots in use, the stage's KKT system

    [ H_uu    D' S   ] [ K_k   kff_k ]     [ H_ua   h_u    ]
    [ S D   -(I - S) ] [ Km_k  km_k  ] = - [ S C   -S e    ]

gives u_k = K_k a_k + kff_k and the equalities' multipliers mu_k = Km_k a_k + km_k (zero for unused
slots), and the cost-to-go follows by substitution,

    P_k = Q_k + K' R K + Acl' P Acl,  p_k = q_k + K' R (kff - u_t) + Acl' (P (B kff + d) + p),

Acl = A + B K, P_N = Q_N, p_N = q_N = -Q_N a_t,N; then the forward pass. O(N (n + m)^3) flops
against the condensing's O(N^2 n m^2) and a dense Cholesky factorisation of the (N m)^2 Hessian,
whatever the number of active rows. Without equalities it is the unconstrained minimiser.

:class:`RiccatiQP` runs the dual active set of :mod:`hsv_casadi.mpc.qp` on it: each working set's
equality-constrained QP is one call of the compiled recursion (:func:`riccati_function`), whose
outputs are the inputs, the states, every row of the QP and the multipliers. Most samples of a
maneuver have no active row, and then the first call, the unconstrained minimiser, is the
solution; on the envelope transit the combustor's margin is held at up to every node of the
horizon, which the dense solver paid for by condensing at every sample. A working set the
recursion cannot hold (more active rows on a node than ``SLOTS``, rows with D_k = 0, or rows
dependent on their node though not over the horizon, which the regularised stage system holds only
approximately: a held row off its bound by more than ``HELD``) raises
:class:`numpy.linalg.LinAlgError`, and the controller condenses
(:mod:`hsv_casadi.mpc.condense`) and solves that QP densely. One Function per horizon and
dimensions (SX stages of the backward and forward pass, called N times from MX), compiled once
(:func:`hsv_casadi.codegen.compiled`).
"""

from __future__ import annotations

import functools

import casadi as ca
import numpy as np

from hsv_casadi.codegen import BufferedCall, compiled
from hsv_casadi.mpc.qp import DualActiveSet, QPResult, signed_rows

#: the equalities a node holds at most (m = 3 inputs: at most three independent rows in u_k)
SLOTS = 3
#: how closely a working set's QP holds its rows (scaled units) for the stages to have held them
HELD = 1e-7
#: relative regularisation of the stage's Schur complement's diagonal (:class:`~hsv_casadi.mpc.qp.DenseQP`'s is
#: relative to its mean)
REGULARISATION = 1e-12


def _solve_upper_t(R: ca.SX, b: ca.SX) -> ca.SX:
    """y with R' y = b (R upper triangular, m x m; b m x k), by forward substitution."""
    rows: list[ca.SX] = []
    for i in range(R.shape[0]):
        acc = b[i, :]
        for j in range(i):
            acc = acc - R[j, i] * rows[j]
        rows.append(acc / R[i, i])
    return ca.vertcat(*rows)


def _solve_upper(R: ca.SX, b: ca.SX) -> ca.SX:
    """y with R y = b (R upper triangular, m x m; b m x k), by back substitution."""
    m = R.shape[0]
    rows: list[ca.SX] = [ca.SX()] * m
    for i in range(m - 1, -1, -1):
        acc = b[i, :]
        for j in range(i + 1, m):
            acc = acc - R[i, j] * rows[j]
        rows[i] = acc / R[i, i]
    return ca.vertcat(*rows)


def _backward_stage(n: int, m: int, slots: int) -> ca.Function:
    """(P, p, A, B, d, Q_k, q_k, r, u_t, C, D, e, s) -> (P_k, p_k, K_k, kff_k, Km_k, km_k): one
    step of the recursion with the equalities C a + D u = e of the slots s (0/1); without slots
    (P, p, A, B, d, Q_k, q_k, r, u_t) -> (P_k, p_k, K_k, kff_k), the unconstrained recursion."""
    P, p = ca.SX.sym("P", n, n), ca.SX.sym("p", n)
    A, B, d = ca.SX.sym("A", n, n), ca.SX.sym("B", n, m), ca.SX.sym("d", n)
    Qk, qk, r, ut = ca.SX.sym("Q_k", n, n), ca.SX.sym("q_k", n), ca.SX.sym("r", m), ca.SX.sym("u_t", m)
    C, D, e, s = ca.SX.sym("C", slots, n), ca.SX.sym("D", slots, m), ca.SX.sym("e", slots), ca.SX.sym("s", slots)
    PB, PA = P @ B, P @ A
    w = P @ d + p
    Hua = B.T @ PA
    # the KKT system by its Schur complement: with H_uu = R' R (Cholesky), [Y_h, Y_D] =
    # H_uu^-1 [H_ua h_u, D' S], W = S D Y_D + I - S (the unused slots' rows: mu = 0) + eps S
    R = ca.chol(ca.diag(r) + B.T @ PB)
    Sd = D * ca.repmat(s, 1, m)  # S D
    Y = _solve_upper(R, _solve_upper_t(R, ca.horzcat(Hua, B.T @ w - r * ut, Sd.T)))
    Yh, YD = Y[:, :n + 1], Y[:, n + 1:]
    if not slots:
        K, kff = -Yh[:, :n], -Yh[:, n]
        Pk, pk = Qk + A.T @ PA + Hua.T @ K, qk + A.T @ w + Hua.T @ kff
        return ca.Function("riccati_back", [P, p, A, B, d, Qk, qk, r, ut], ca.cse([0.5 * (Pk + Pk.T), pk, K, kff]))
    # regularised as the dense solver's system is (qp.DenseQP): dependent rows (a margin that only
    # A_D sets and A_D's bound on one node) get finite multipliers, so the active set steps on
    W = Sd @ YD
    W = W + ca.diag(1.0 - s + REGULARISATION * s * ca.diag(W))
    Mu = ca.solve(W, -Sd @ Yh + ca.horzcat(C * ca.repmat(s, 1, n), -(s * e)))  # [Km, km]
    sol = -Yh - YD @ Mu  # [K, kff]
    K, kff, Km, km = sol[:, :n], sol[:, n], Mu[:, :n], Mu[:, n]
    # the cost-to-go of u = K a + kff: H_uu K + H_ua = -D' S Km and H_uu kff + h_u = -D' S km
    DSmu = Sd.T @ Mu
    Pk = Qk + A.T @ PA + Hua.T @ K - K.T @ DSmu[:, :n]
    pk = qk + A.T @ w + Hua.T @ kff - K.T @ DSmu[:, n]
    return ca.Function("riccati_back", [P, p, A, B, d, Qk, qk, r, ut, C, D, e, s],
                       ca.cse([0.5 * (Pk + Pk.T), pk, K, kff, Km, km]))


def _forward_stage(n: int, m: int, slots: int) -> ca.Function:
    """(a, A, B, d, K, kff, Km, km) -> (u, a_next, mu); without slots (a, A, B, d, K, kff) -> (u, a_next)."""
    a, A, B, d = ca.SX.sym("a", n), ca.SX.sym("A", n, n), ca.SX.sym("B", n, m), ca.SX.sym("d", n)
    K, kff = ca.SX.sym("K", m, n), ca.SX.sym("kff", m)
    Km, km = ca.SX.sym("Km", slots, n), ca.SX.sym("km", slots)
    u = K @ a + kff
    if not slots:
        return ca.Function("riccati_forward", [a, A, B, d, K, kff], [u, A @ a + B @ u + d])
    return ca.Function("riccati_forward", [a, A, B, d, K, kff, Km, km], [u, A @ a + B @ u + d, Km @ a + km])


def _row_major(v: ca.MX, rows: int, cols: int) -> ca.MX:
    """The (rows x cols) matrix of a C-ordered (row-major) block of numbers, as NumPy lays it out."""
    return ca.reshape(v, cols, rows).T


@functools.lru_cache(maxsize=16)  # one graph per dimensions, not one per controller built
def riccati_function(N: int, n: int, m: int, n_margins: int, n_model: int, bounded: tuple[int, ...],
                     slots: int = SLOTS) -> ca.Function:
    """The minimiser of the QP of the module docstring with the given equalities, its rows and
    multipliers.

    Inputs, NumPy's C order flattened: ``A`` (N, n, n), ``B`` (N, n, m), ``d`` (N, n), ``a0`` (n),
    ``Q``, ``Q_N`` (n, n), ``r`` (m), ``a_t`` (N, n) (nodes 1..N), ``u_t`` (m), the margins
    ``c0`` (N, n_margins), ``Cx`` (N, n_margins, n_model) on the first ``n_model`` states, ``Cu``
    (N, n_margins, m) (their bounds, and those of the states ``bounded`` and the inputs, are
    :class:`RiccatiQP`'s); the equalities ``C`` (N, slots, n), ``D`` (N, slots, m),
    ``e`` and the mask ``s`` (N, slots) (all zero: the unconstrained minimiser; ``slots=0``: the
    unconstrained minimiser's Function, without these inputs and ``mu``, 20 % cheaper). Outputs: ``U``
    (N, m), ``X`` (N + 1, n), ``rows``, every row of the QP (the condensed QP's order: the margins on the
    nodes 0..N-1, the bounded states on 1..N, the inputs on 0..N-1) and ``mu`` (N, slots), the
    equalities' multipliers (the gradient of the cost is -D' mu in u_k).
    """
    names = ("A", "B", "d", "a0", "Q", "Q_N", "r", "a_t", "u_t", "c0", "Cx", "Cu", "C", "D", "e", "s")
    sizes = (N * n * n, N * n * m, N * n, n, n * n, n * n, m, N * n, m, N * n_margins, N * n_margins * n_model,
             N * n_margins * m, N * slots * n, N * slots * m, N * slots, N * slots)
    args = [ca.MX.sym(name, size) for name, size in zip(names, sizes, strict=True)]
    A, B, d, a0, Q, QN, r, at, ut, c0, Cx, Cu, Ce, De, ee, se = args
    Ak = [_row_major(A[k * n * n:(k + 1) * n * n], n, n) for k in range(N)]
    Bk = [_row_major(B[k * n * m:(k + 1) * n * m], n, m) for k in range(N)]
    dk = [d[k * n:(k + 1) * n] for k in range(N)]
    atk = [at[k * n:(k + 1) * n] for k in range(N)]  # the target of node k + 1
    Qm, QNm = _row_major(Q, n, n), _row_major(QN, n, n)
    back, fwd = _backward_stage(n, m, slots), _forward_stage(n, m, slots)
    P, p = QNm, -QNm @ atk[N - 1]
    gains: list[list[ca.MX]] = [[]] * N
    zero_Q, zero_q = ca.MX(n, n), ca.MX(n, 1)
    for k in range(N - 1, -1, -1):
        Qk, qk = (Qm, -Qm @ atk[k - 1]) if k else (zero_Q, zero_q)  # a_0 is given: not weighed
        equalities = (_row_major(Ce[k * slots * n:(k + 1) * slots * n], slots, n),
                      _row_major(De[k * slots * m:(k + 1) * slots * m], slots, m),
                      ee[k * slots:(k + 1) * slots], se[k * slots:(k + 1) * slots]) if slots else ()
        P, p, *gain = back(P, p, Ak[k], Bk[k], dk[k], Qk, qk, r, ut, *equalities)
        gains[k] = gain
    a, U, X, MU, C = a0, [], [a0], [], []
    for k in range(N):
        u, a_next, *mu = fwd(a, Ak[k], Bk[k], dk[k], *gains[k])
        if n_margins:
            Cx_k = _row_major(Cx[k * n_margins * n_model:(k + 1) * n_margins * n_model], n_margins, n_model)
            Cu_k = _row_major(Cu[k * n_margins * m:(k + 1) * n_margins * m], n_margins, m)
            c = c0[k * n_margins:(k + 1) * n_margins] + Cx_k @ a[:n_model] + Cu_k @ u
            C.append(c)
        U.append(u)
        X.append(a_next)
        MU += mu
        a = a_next
    states = [x[list(bounded)] for x in X[1:]] if bounded else []
    outputs = [ca.vec(ca.horzcat(*U)), ca.vec(ca.horzcat(*X)), ca.vertcat(*C, *states, *U)]
    n_in = len(names) if slots else len(names) - 4
    return ca.Function(f"riccati_N{N}_n{n}_m{m}_c{n_margins}_s{slots}", args[:n_in],
                       outputs + ([ca.vertcat(*MU)] if slots else []), list(names[:n_in]),
                       ["U", "X", "rows", "mu"][:len(outputs) + bool(slots)])


class RiccatiQP(DualActiveSet):
    """The QP of :func:`riccati_function` with its inequalities, by the dual active set of
    :mod:`hsv_casadi.mpc.qp` whose working sets' equality-constrained QPs the recursion solves.

    Rows, bounds and the signed working set are the condensed QP's
    (:meth:`hsv_casadi.mpc.tracking._Tracking.condensed_qp`), in absolute values of the rows, so
    the working set carries over between this and :class:`~hsv_casadi.mpc.qp.DenseQP` (warm start).
    ``solve(...)`` takes :func:`riccati_function`'s first 12 inputs (the stages, weights, targets
    and margins) and returns the inputs (N, m), states (N + 1, n) and the :class:`QPResult`.
    """

    def __init__(self, N: int, n: int, m: int, n_margins: int, n_model: int, bounded: tuple[int, ...],
                 lb: np.ndarray, ub: np.ndarray) -> None:
        # an iteration cap of its own: a QP that cycles here (the stages' regularised systems) goes to
        # the condensed QP after 4 N m iterations (600 at horizon 50; a cold start takes up to about 240)
        super().__init__(N * m, max_iter=4 * N * m)
        self.dims = (N, n, m, n_margins, n_model, bounded)
        #: the unconstrained minimiser, and the QP of a working set held as equalities
        self.free = BufferedCall(compiled(riccati_function(N, n, m, n_margins, n_model, bounded, 0)))
        self.call = BufferedCall(compiled(riccati_function(N, n, m, n_margins, n_model, bounded, SLOTS)))
        self.lb, self.ub = np.asarray(lb, dtype=float), np.asarray(ub, dtype=float)
        kinds = [(k, 0, j) for k in range(N) for j in range(n_margins)]
        kinds += [(k, 1, j) for k in range(N) for j in range(len(bounded))]  # on node k + 1, held through stage k
        kinds += [(k, 2, j) for k in range(N) for j in range(m)]
        if self.lb.size != len(kinds) or self.ub.size != len(kinds):
            raise ValueError(f"RiccatiQP: {len(kinds)} rows ({N} nodes, {n_margins} margins, {len(bounded)} "
                             f"states), bounds of {self.lb.size} and {self.ub.size}")
        #: per row: the stage that holds it, its kind (0 margin, 1 state, 2 input), its index in the kind
        self.stage, self.kind, self.index = (np.array(v, dtype=int) for v in zip(*kinds, strict=True))
        self._args: list[np.ndarray] = []
        self._eqp: tuple[tuple[int, ...], np.ndarray, np.ndarray, np.ndarray] | None = None
        self._free: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._loaded = False

    def solve(self, *args: np.ndarray, warm: bool = True) -> tuple[np.ndarray, np.ndarray, QPResult]:
        N, n, m = self.dims[:3]
        self.load(*args)
        signed, _lam, it = self._working_set(self.lb, self.ub, warm)
        U, X, rows = self._solution(signed)
        self._check_held(signed, rows)
        return U.reshape(N, m), X.reshape(N + 1, n), QPResult(U, self.active, it,
                                                             self._checked(rows, self.lb, self.ub, it))

    def _warm_start(self, lb: np.ndarray, ub: np.ndarray) -> list[int]:
        """The last working set's rows, at most :data:`SLOTS` on a node (the first ones): a set the
        condensed QP needed more for (it came from there) starts this one as far as it fits."""
        kept, count = [], np.zeros(self.dims[0], dtype=int)
        for a in super()._warm_start(lb, ub):
            k = self.stage[abs(a) - 1]
            if count[k] < SLOTS:
                kept.append(a)
                count[k] += 1
        return kept

    def crowded(self, signed: tuple[int, ...]) -> bool:
        """Whether a working set has more rows on a node than the stages hold (:data:`SLOTS`)."""
        return bool(signed) and int(np.bincount(self.stage[np.abs(np.array(signed)) - 1]).max()) > SLOTS

    def load(self, *args: np.ndarray) -> None:
        """Take the QP's stages (:meth:`solve`'s inputs) for the working sets' QPs that follow."""
        self._args = [np.asarray(a, dtype=float) for a in args]
        self._eqp = self._free = None
        self._loaded = False  # the stages in self.call, which stay over the working sets' QPs

    def _check_held(self, signed: list[int], rows: np.ndarray) -> None:
        """LinAlgError where a row of the (final) working set is off its bound by more than :data:`HELD`.

        Rows dependent on their node but not over the horizon (a margin that only u_j sets and
        u_j's bound on one node, held through the earlier nodes): the regularised stage system
        holds a compromise that breaks one. On the iteration's way that only steers it to drop a
        row, as the dense solver's large multipliers do; in its answer only the condensed QP holds them."""
        if not signed:
            return
        held, _sigma, bound = signed_rows(signed, self.lb, self.ub)
        off = float(np.max(np.abs(rows[held] - bound)))
        if not off <= HELD:
            raise np.linalg.LinAlgError(f"the stages hold the working set's rows only to {off:.2g}")

    def _solution(self, signed: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """U, X and the rows of the working set's QP (the last one solved, or the unconstrained)."""
        if not signed:
            return self._unconstrained()
        if self._eqp is None or self._eqp[0] != tuple(signed):
            raise RuntimeError("RiccatiQP: the rows of a working set whose QP was not the last solved")
        return self._eqp[1:]

    def _unconstrained(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if self._free is None:
            U, X, rows = self.free(*self._args)
            self._free = (U, X, rows)
        return self._free

    def _rows_at(self, signed: list[int], lam: np.ndarray) -> np.ndarray:
        return self._solution(signed)[2].copy()

    def _multipliers(self, signed: list[int]) -> np.ndarray:
        """The working set's multipliers (>= 0 at the optimum), solving its equality-constrained QP."""
        N, n, m, _nm, n_model, bounded = self.dims
        A, B, d = self._args[0].reshape(N, n, n), self._args[1].reshape(N, n, m), self._args[2].reshape(N, n)
        c0, Cx, Cu = self._args[9].reshape(N, -1), self._args[10].reshape(N, -1, n_model), self._args[11]
        rows, sigma, bound = signed_rows(signed, self.lb, self.ub)
        stage, kind, index = self.stage[rows], self.kind[rows], self.index[rows]
        order = np.argsort(stage, kind="stable")
        slot = np.empty(rows.size, dtype=int)
        first = np.searchsorted(stage[order], stage[order])  # where each stage's run starts
        slot[order] = np.arange(rows.size) - first
        if rows.size and slot.max() >= SLOTS:
            raise np.linalg.LinAlgError(f"more than {SLOTS} rows of the working set on one node")
        Ce, De = np.zeros((N, SLOTS, n)), np.zeros((N, SLOTS, m))
        ee, se = np.zeros((N, SLOTS)), np.zeros((N, SLOTS))
        mg = kind == 0
        Ce[stage[mg], slot[mg], :n_model] = Cx[stage[mg], index[mg]]
        De[stage[mg], slot[mg]] = Cu.reshape(N, -1, m)[stage[mg], index[mg]]
        ee[stage[mg], slot[mg]] = bound[mg] - c0[stage[mg], index[mg]]
        st = kind == 1
        if np.any(st):
            s_idx = np.asarray(bounded, dtype=int)[index[st]]
            Ce[stage[st], slot[st]] = A[stage[st], s_idx]
            De[stage[st], slot[st]] = B[stage[st], s_idx]
            ee[stage[st], slot[st]] = bound[st] - d[stage[st], s_idx]
        ip = kind == 2
        De[stage[ip], slot[ip], index[ip]] = 1.0
        ee[stage[ip], slot[ip]] = bound[ip]
        se[stage, slot] = 1.0
        if not self._loaded:
            self.call.load(0, *self._args)
            self._loaded = True
        self.call.load(len(self._args), Ce.ravel(), De.ravel(), ee.ravel(), se.ravel())
        U, X, out_rows, mu = self.call.evaluate()
        lam = sigma * mu.reshape(N, SLOTS)[stage, slot]
        if not (np.all(np.isfinite(lam)) and np.all(np.isfinite(U))):
            raise np.linalg.LinAlgError("a singular stage system: the working set's rows are dependent in u")
        self._eqp = (tuple(signed), U, X, out_rows)
        return lam


__all__ = ["SLOTS", "RiccatiQP", "riccati_function"]
