"""The tracking MPCs' QP without its inequalities, by the Riccati recursion in generated C.

The QP of :meth:`hsv_casadi.mpc.tracking._Tracking.solve_affine` is

    min  sum_{k=1}^{N} 1/2 (a_k - a_t,k)' Q_k (a_k - a_t,k) + sum_{k=0}^{N-1} 1/2 (u_k - u_t)' R (u_k - u_t)
    s.t. a_{k+1} = A_k a_k + B_k u_k + d_k  (a_0 given),
         the linearised margins, state and input bounds,

with Q_k = Q for k < N, Q_N at the last node, R = diag(r) (docs/mpc.md). Without the
inequalities it is solved by the backward recursion of the cost-to-go V_k(a) = 1/2 a' P_k a +
p_k' a: with H_uu = R + B' P B, H_ua = B' P A, h_u = B' (P d + p) - R u_t,

    K_k = -H_uu^-1 H_ua,  kff_k = -H_uu^-1 h_u,
    P_k = Q_k + A' P A + H_ua' K_k,  p_k = q_k + A' (P d + p) + H_ua' kff_k,   (P_N = Q_N, p_N = q_N)

q_k = -Q_k a_t,k, then the forward pass u_k = K_k a_k + kff_k: O(N (n + m)^3) flops instead of the
condensing's O(N^2 n m^2) and a dense Cholesky factorisation. The QP is strictly convex, so where
this minimiser meets every inequality (its largest violation, an output, within the QP's tolerance)
it *is* the QP's solution, the one the dense dual active set (:mod:`hsv_casadi.mpc.qp`) returns
with an empty working set; where it does not, the controller condenses and solves the QP as before.
Most samples of a maneuver have no active constraint, so most steps take this path. One Function
per horizon and dimensions (an SX stage of the backward and of the forward pass, called N times
from MX), compiled once (:func:`hsv_casadi.codegen.compiled`).
"""

from __future__ import annotations

import functools

import casadi as ca


def _backward_stage(n: int, m: int) -> ca.Function:
    """(P, p, A, B, d, Q_k, q_k, r, u_t) -> (P_k, p_k, K_k, kff_k), one step of the recursion."""
    P, p = ca.SX.sym("P", n, n), ca.SX.sym("p", n)
    A, B, d = ca.SX.sym("A", n, n), ca.SX.sym("B", n, m), ca.SX.sym("d", n)
    Qk, qk, r, ut = ca.SX.sym("Q_k", n, n), ca.SX.sym("q_k", n), ca.SX.sym("r", m), ca.SX.sym("u_t", m)
    PB, PA = P @ B, P @ A
    s = P @ d + p
    Huu = ca.diag(r) + B.T @ PB
    Hua = B.T @ PA
    hu = B.T @ s - r * ut
    sol = -ca.solve(Huu, ca.horzcat(Hua, hu))
    K, kff = sol[:, :n], sol[:, n]
    Pk = Qk + A.T @ PA + Hua.T @ K
    pk = qk + A.T @ s + Hua.T @ kff
    return ca.Function("riccati_back", [P, p, A, B, d, Qk, qk, r, ut],
                       ca.cse([0.5 * (Pk + Pk.T), pk, K, kff]))


def _forward_stage(n: int, m: int) -> ca.Function:
    """(a, A, B, d, K, kff) -> (u, a_next)."""
    a, A, B, d = ca.SX.sym("a", n), ca.SX.sym("A", n, n), ca.SX.sym("B", n, m), ca.SX.sym("d", n)
    K, kff = ca.SX.sym("K", m, n), ca.SX.sym("kff", m)
    u = K @ a + kff
    return ca.Function("riccati_forward", [a, A, B, d, K, kff], [u, A @ a + B @ u + d])


def _row_major(v: ca.MX, rows: int, cols: int) -> ca.MX:
    """The (rows x cols) matrix of a C-ordered (row-major) block of numbers, as NumPy lays it out."""
    return ca.reshape(v, cols, rows).T


@functools.lru_cache(maxsize=16)  # one graph per dimensions, not one per controller built
def riccati_function(N: int, n: int, m: int, n_margins: int, n_model: int, bounded: tuple[int, ...]) -> ca.Function:
    """The unconstrained minimiser of the QP of the module docstring and its largest violation.

    Inputs, NumPy's C order flattened: ``A`` (N, n, n), ``B`` (N, n, m), ``d`` (N, n), ``a0`` (n),
    ``Q``, ``Q_N`` (n, n), ``r`` (m), ``a_t`` (N, n) (nodes 1..N), ``u_t`` (m), the margins
    ``c0`` (N, n_margins), ``Cx`` (N, n_margins, n_model) on the first ``n_model`` states, ``Cu``
    (N, n_margins, m), held >= ``backoff``; ``x_lo``, ``x_hi`` the bounds of the states ``bounded``
    on the nodes 1..N; ``u_lo``, ``u_hi``. Outputs: ``U`` (N, m), ``X`` (N + 1, n) and
    ``violation``, the largest amount by which any inequality is broken (0 when none is).
    """
    names = ("A", "B", "d", "a0", "Q", "Q_N", "r", "a_t", "u_t", "c0", "Cx", "Cu", "backoff", "x_lo", "x_hi",
             "u_lo", "u_hi")
    sizes = (N * n * n, N * n * m, N * n, n, n * n, n * n, m, N * n, m, N * n_margins, N * n_margins * n_model,
             N * n_margins * m, 1, len(bounded), len(bounded), m, m)
    args = [ca.MX.sym(name, size) for name, size in zip(names, sizes, strict=True)]
    A, B, d, a0, Q, QN, r, at, ut, c0, Cx, Cu, backoff, x_lo, x_hi, u_lo, u_hi = args
    Ak = [_row_major(A[k * n * n:(k + 1) * n * n], n, n) for k in range(N)]
    Bk = [_row_major(B[k * n * m:(k + 1) * n * m], n, m) for k in range(N)]
    dk = [d[k * n:(k + 1) * n] for k in range(N)]
    atk = [at[k * n:(k + 1) * n] for k in range(N)]  # the target of node k + 1
    Qm, QNm = _row_major(Q, n, n), _row_major(QN, n, n)
    back, fwd = _backward_stage(n, m), _forward_stage(n, m)
    P, p = QNm, -QNm @ atk[N - 1]
    gains: list[tuple[ca.MX, ca.MX]] = [(ca.MX(), ca.MX())] * N
    zero_Q, zero_q = ca.MX(n, n), ca.MX(n, 1)
    for k in range(N - 1, -1, -1):
        Qk, qk = (Qm, -Qm @ atk[k - 1]) if k else (zero_Q, zero_q)  # a_0 is given: not weighed
        P, p, K, kff = back(P, p, Ak[k], Bk[k], dk[k], Qk, qk, r, ut)
        gains[k] = (K, kff)
    a, U, X, violations = a0, [], [a0], [ca.MX(0.0)]
    for k in range(N):
        u, a_next = fwd(a, Ak[k], Bk[k], dk[k], *gains[k])
        if n_margins:
            Cx_k = _row_major(Cx[k * n_margins * n_model:(k + 1) * n_margins * n_model], n_margins, n_model)
            Cu_k = _row_major(Cu[k * n_margins * m:(k + 1) * n_margins * m], n_margins, m)
            c = c0[k * n_margins:(k + 1) * n_margins] + Cx_k @ a[:n_model] + Cu_k @ u
            violations.append(ca.mmax(backoff - c))
        violations += [ca.mmax(u_lo - u), ca.mmax(u - u_hi)]
        if bounded:
            violations += [ca.mmax(x_lo - a_next[list(bounded)]), ca.mmax(a_next[list(bounded)] - x_hi)]
        U.append(u)
        X.append(a_next)
        a = a_next
    violation = ca.mmax(ca.vertcat(*violations))
    return ca.Function(f"riccati_N{N}_n{n}_m{m}_c{n_margins}", args,
                       [ca.vec(ca.horzcat(*U)), ca.vec(ca.horzcat(*X)), violation], list(names),
                       ["U", "X", "violation"])


__all__ = ["riccati_function"]
