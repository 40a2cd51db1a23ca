"""Condensing: an MPC's multiple-shooting QP as a dense QP in the stacked inputs only.

Over a horizon of N samples the prediction model is affine (time-varying in general),

    x_{k+1} = A_k x_k + B_k u_k + d_k,        k = 0, ..., N-1,

so every predicted state is affine in the initial state and the stacked inputs
U = (u_0, ..., u_{N-1}) (:func:`predict`):

    x_k = Phi_k x_0 + Gam_k U + phi_k.

The cost sum_{k=1}^{N-1} e_k' Q e_k + e_N' Q_N e_N + sum_{k=0}^{N-1} u_k' R u_k, with symmetric
Q and Q_N, diagonal R and e_k the predicted state less its reference, is then twice
1/2 U' H U + g' U plus a constant, H = Gam' Qbar Gam + Rbar with Qbar = diag(Q, ..., Q, Q_N) over
x_1..x_N. :func:`hessian` forms H without the (N n x N m) product: with the cost-to-go
P_N = Q_N, P_k = Q + A_k' P_{k+1} A_k, the block (i, j), i <= j, is Gam_{j+1}[:, i]' P_{j+1} B_j
(Gam_{j+1}'s block i, A_j ... A_{i+1} B_i, is how u_i reaches x_{j+1}; the diagonal is
B_j' P_{j+1} B_j): a few n x n products per node and one batched product, O(N^2 n m^2) flops
instead of the whole product's O(N^3 n m^2). Its gradient is
``Gam' Qbar e_free`` (:func:`gradient`; e_free the predicted errors at U = 0), or ``W' e_free``
with ``W = Qbar Gam`` (:func:`weighted`) where the map is precomputed. Constraints on the nodes,
c_k = C_x,k x_k + C_u,k u_k (the linearised validity margins), become rows in U
(:func:`node_rows`) whose offsets come from :func:`on_nodes`. The linear MPC condenses once
(A_k, B_k constant); the real-time iteration condenses the linearisation about its guess at
every sample. All arrays are NumPy, shapes as given per function.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Prediction:
    """x_k = Phi_k x_0 + Gam_k U + phi_k for k = 0..N (n states, m inputs per sample)."""

    Gam: np.ndarray  #: (N + 1, n, N m), block-lower-triangular: x_k depends on u_0..u_{k-1}
    phi: np.ndarray  #: (N + 1, n), the response to the offsets d_k
    Phi: np.ndarray | None  #: (N + 1, n, n), the response to x_0 (None when not asked for)


def predict(A: np.ndarray, B: np.ndarray, d: np.ndarray, *, initial_state: bool = True) -> Prediction:
    """The condensed prediction of ``x_{k+1} = A_k x_k + B_k u_k + d_k``.

    ``A``: (N, n, n), ``B``: (N, n, m), ``d``: (N, n) (a constant model: ``np.broadcast_to``).
    ``initial_state=False`` leaves out Phi (a real-time iteration starts from dx_0 = 0).
    """
    N, n, m = B.shape
    Gam = np.zeros((N + 1, n, N * m))
    phi = np.zeros((N + 1, n))
    Phi = None
    if initial_state:
        Phi = np.empty((N + 1, n, n))
        Phi[0] = np.eye(n)
    for k in range(N):
        Gam[k + 1, :, :k * m] = A[k] @ Gam[k, :, :k * m]
        Gam[k + 1, :, k * m:(k + 1) * m] = B[k]
        phi[k + 1] = A[k] @ phi[k] + d[k]
        if Phi is not None:
            Phi[k + 1] = A[k] @ Phi[k]
    return Prediction(Gam, phi, Phi)


def hessian(Gam: np.ndarray, A: np.ndarray, B: np.ndarray, Q: np.ndarray, Q_terminal: np.ndarray,
            r: np.ndarray) -> np.ndarray:
    """``H = Gam' Qbar Gam + Rbar`` over x_1..x_N, (N m, N m), by the cost-to-go recursion of
    the module docstring.

    ``Gam``: the prediction's (:func:`predict`) of ``A`` (N, n, n) and ``B`` (N, n, m); ``Q``: the
    stage weight (n, n), symmetric; ``Q_terminal``: Q_N (n, n), symmetric; ``r``: the diagonal of R (m).
    """
    N, n, m = B.shape
    AB = np.concatenate([A, B], axis=2)  # (N, n, n + m)
    PB = np.empty((N, n, m))  # P_{j+1} B_j
    P = Q_terminal
    for j in range(N - 1, -1, -1):
        PAB = P @ AB[j]  # P_{j+1} [A_j, B_j]
        PB[j] = PAB[:, n:]
        if j:
            P = Q + A[j].T @ PAB[:, :n]
    # column block j down to the diagonal: Gam_{j+1}' P_{j+1} B_j (Gam_{j+1} is zero past its block j)
    upper = np.matmul(Gam[1:].transpose(0, 2, 1), PB)  # (N, N m, m): [j] is column block j
    U = upper.transpose(1, 0, 2).reshape(N * m, N * m)
    H = U + U.T
    H4 = H.reshape(N, m, N, m)
    k = np.arange(N)
    D = np.matmul(B.transpose(0, 2, 1), PB)  # the diagonal blocks once: B_j' P_{j+1} B_j,
    H4[k, :, k, :] = 0.5 * (D + D.transpose(0, 2, 1))  # symmetric to the last bit, as H is
    H[np.diag_indices(N * m)] += np.tile(r, N)
    return H


def gradient(Gam: np.ndarray, Q: np.ndarray, Q_terminal: np.ndarray, e: np.ndarray) -> np.ndarray:
    """``Gam' Qbar e`` over x_1..x_N: (N m,) for errors ``e`` (N, n) on the nodes 1..N (Q, Q_N
    symmetric, (n, n))."""
    N = Gam.shape[0] - 1
    qe = np.empty_like(e)
    qe[:N - 1] = e[:N - 1] @ Q
    qe[N - 1] = Q_terminal @ e[N - 1]
    return Gam[1:].reshape(N * Gam.shape[1], -1).T @ qe.reshape(-1)


def weighted(Gam: np.ndarray, Q: np.ndarray, Q_terminal: np.ndarray) -> np.ndarray:
    """``W = Qbar Gam`` over x_1..x_N, (N n, N m): the map of :func:`gradient` (``W' e``) where
    it is applied to many e and so formed once."""
    N = Gam.shape[0] - 1
    W = np.matmul(Q, Gam[1:])
    W[N - 1] = Q_terminal @ Gam[N]
    return W.reshape(N * Gam.shape[1], -1)


def node_rows(C_x: np.ndarray, C_u: np.ndarray, Gam: np.ndarray) -> np.ndarray:
    """The rows in U of ``C_x,k x_k + C_u,k u_k`` on the nodes k = 0..N-1, stacked: (N nc, N m).

    ``C_x``: (N, nc, nx), acting on the first nx states; ``C_u``: (N, nc, m).
    """
    N, nc, nx = C_x.shape
    m = C_u.shape[2]
    G = np.matmul(C_x, Gam[:N, :nx])  # batched over k (a BLAS product; einsum does not use BLAS here)
    for k in range(N):
        G[k, :, k * m:(k + 1) * m] += C_u[k]
    return G.reshape(N * nc, N * m)


def on_nodes(C_x: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """``C_x,k Y_k`` on the nodes k = 0..N-1 of a predicted quantity ``Y`` ((N + 1, n, ...), its
    first nx states used): (N, nc, ...), e.g. the offsets of :func:`node_rows`' constraints."""
    N, _, nx = C_x.shape
    return np.einsum("kij,kj...->ki...", C_x, Y[:N, :nx])


def state_rows(Gam: np.ndarray, states: list[int]) -> np.ndarray:
    """The rows in U of the given states on x_1..x_N, stacked: (N len(states), N m)."""
    N = Gam.shape[0] - 1
    return Gam[1:, states].reshape(N * len(states), Gam.shape[2])
