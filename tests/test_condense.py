"""Condensing (hsv_casadi.mpc.condense) against the quantities it stands for, written out here:
the prediction against stepping the model, the Hessian by its cost-to-go recursion against
Gam' Qbar Gam + Rbar formed whole, the gradient against Gam' Qbar e."""

from __future__ import annotations

import numpy as np
import pytest

from hsv_casadi.mpc.condense import gradient, hessian, predict, weighted

N, n, m = 12, 5, 2


def _model(rng, constant):
    if constant:
        A = np.broadcast_to(np.eye(n) + 0.1 * rng.standard_normal((n, n)), (N, n, n))
        B = np.broadcast_to(rng.standard_normal((n, m)), (N, n, m))
    else:
        A = np.eye(n) + 0.1 * rng.standard_normal((N, n, n))
        B = rng.standard_normal((N, n, m))
    return A, B, rng.standard_normal((N, n))


def _symmetric(rng):
    M = rng.standard_normal((n, n))
    return M @ M.T + np.eye(n)


@pytest.mark.parametrize("constant", [False, True])
def test_the_prediction_is_the_model_stepped(constant):
    rng = np.random.default_rng(4)
    A, B, d = _model(rng, constant)
    x0, U = rng.standard_normal(n), rng.standard_normal((N, m))
    pred = predict(A, B, d)
    x = x0.copy()
    for k in range(N + 1):
        np.testing.assert_allclose(pred.Phi[k] @ x0 + pred.Gam[k] @ U.reshape(-1) + pred.phi[k], x,
                                   rtol=1e-12, atol=1e-12, err_msg=str(k))
        if k < N:
            x = A[k] @ x + B[k] @ U[k] + d[k]


@pytest.mark.parametrize("constant", [False, True])
def test_the_hessian_by_its_recursion_is_the_whole_product(constant):
    rng = np.random.default_rng(5)
    A, B, d = _model(rng, constant)
    Q, Q_N, r = _symmetric(rng), _symmetric(rng), rng.uniform(0.5, 2.0, m)
    pred = predict(A, B, d)
    Qbar = np.zeros((N * n, N * n))
    for k in range(N):
        Qbar[k * n:(k + 1) * n, k * n:(k + 1) * n] = Q if k < N - 1 else Q_N
    G = pred.Gam[1:].reshape(N * n, N * m)
    whole = G.T @ Qbar @ G + np.diag(np.tile(r, N))
    H = hessian(pred.Gam, A, B, Q, Q_N, r)
    np.testing.assert_allclose(H, whole, rtol=1e-12, atol=1e-12 * np.abs(whole).max())
    assert np.array_equal(H, H.T)
    e = rng.standard_normal((N, n))
    np.testing.assert_allclose(gradient(pred.Gam, Q, Q_N, e), G.T @ Qbar @ e.reshape(-1), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(weighted(pred.Gam, Q, Q_N), Qbar @ G, rtol=1e-13, atol=1e-13)
