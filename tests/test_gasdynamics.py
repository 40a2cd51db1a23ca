"""The in-graph Mach inversions: explicit start + unrolled Newton, and the closed-form Rayleigh root."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from hsv_casadi.model.gasdynamics import (
    AREA_MACH_NEWTON_STEPS,
    AREA_MACH_WARMUP_STEPS,
    _log_area_warmup,
    area_ratio,
    rayleigh_choke_value,
    rayleigh_G,
    supersonic_mach_from_area_ratio,
    supersonic_mach_from_rayleigh,
)

GAMMAS = [1.2, 1.3, 1.4, 1.43, 5.0 / 3.0]
#: The valid range of the inversions: the trim keeps M2, M3 >= 1 + margin (0.05 by default);
#: convergence is shown down to 1.01.
ROOTS = np.concatenate([np.linspace(1.01, 1.2, 20), np.geomspace(1.2, 25.0, 60)])
#: The dense grid of the envelope: roots M in 1.01..25 x gamma in 1.2..5/3.
DENSE_GAMMAS = np.linspace(1.2, 5.0 / 3.0, 25)
DENSE_ROOTS = np.concatenate([np.linspace(1.01, 1.2, 200), np.geomspace(1.2, 25.0, 800)])
#: Instructions of one inversion at a numeric gamma (96 now; the 18-step Newton had 336) and of
#: its derivative: the graph stays lean (benchmarks/bench_graph.py measures it).
MAX_INVERSION_INSTRUCTIONS = 110
MAX_INVERSION_JACOBIAN_INSTRUCTIONS = 150


def _inverse(gamma):
    t = ca.SX.sym("t")
    M, res = supersonic_mach_from_area_ratio(t, gamma)
    return ca.Function("inv", [t], [M, res, ca.jacobian(M, t)])


@pytest.mark.parametrize("gamma", GAMMAS)
def test_area_mach_newton_reaches_machine_precision(gamma):
    inv = _inverse(gamma)
    for M_true in ROOTS:
        target = float(area_ratio(M_true, gamma))
        M, res, _ = (float(v) for v in inv(target))
        assert abs(res) <= 4e-15, (gamma, M_true, res)
        assert M > 1.0
        # the root is determined to the conditioning of A near M = 1: dM = eps A / (A' M)
        cond = target / (target * (M_true**2 - 1) / (M_true * (1 + 0.5 * (gamma - 1) * M_true**2)))
        assert pytest.approx(M_true, abs=8 * 2.2e-16 * cond + 4e-15 * M_true) == M


def _dense(gamma):
    """Values, residuals and first and second derivatives of the inversion over DENSE_ROOTS."""
    t = ca.SX.sym("t")
    M, res = supersonic_mach_from_area_ratio(t, gamma)
    dM = ca.jacobian(M, t)
    fun = ca.Function("inv", [t], [M, res, dM, ca.jacobian(dM, t)]).map(DENSE_ROOTS.size)
    return [np.asarray(v, dtype=float).ravel() for v in fun(area_ratio(DENSE_ROOTS, gamma))]


def test_area_mach_residual_over_the_dense_envelope():
    """|A(M)/target - 1| <= 4e-15 (a few ulps; INVERSION_TOLERANCE is 1e-12) on the dense grid."""
    worst = max(float(np.max(np.abs(_dense(g)[1]))) for g in DENSE_GAMMAS)
    assert worst <= 4e-15, worst


@pytest.mark.parametrize("gamma", DENSE_GAMMAS[::4])
def test_area_mach_derivatives_over_the_dense_envelope(gamma):
    """First and second derivatives are those of the implicit function theorem.

    M' = 1/A'(M), M'' = -A''(M)/A'(M)^3 with A' = A g, A'' = A (g^2 + g'),
    g = d ln A/dM = (M^2 - 1)/(M + k M^3).
    """
    M, _, d1, d2 = _dense(gamma)
    Mt, A = DENSE_ROOTS, area_ratio(DENSE_ROOTS, gamma)
    np.testing.assert_allclose(M, Mt, rtol=1e-13)
    k = 0.5 * (gamma - 1.0)
    D = Mt + k * Mt**3
    g = (Mt**2 - 1.0) / D
    dg = (2.0 * Mt * D - (Mt**2 - 1.0) * (1.0 + 3.0 * k * Mt**2)) / D**2
    A1, A2 = A * g, A * (g**2 + dg)
    np.testing.assert_allclose(d1, 1.0 / A1, rtol=1e-11)
    np.testing.assert_allclose(d2, -A2 / A1**3, rtol=1e-9)


def test_area_mach_inversion_graph_is_small():
    """The inversion and its derivative stay within a stated instruction budget."""
    t = ca.SX.sym("t")
    M, _ = supersonic_mach_from_area_ratio(t, 1.43)
    assert ca.Function("inv", [t], [M]).n_instructions() <= MAX_INVERSION_INSTRUCTIONS
    assert ca.Function("dinv", [t], [ca.jacobian(M, t)]).n_instructions() <= MAX_INVERSION_JACOBIAN_INSTRUCTIONS
    assert AREA_MACH_WARMUP_STEPS + AREA_MACH_NEWTON_STEPS <= 4


def test_area_mach_warmup_iterates_stay_supersonic():
    """From the clamped target 1 + 1e-12 up to A(25): the warm-up never reaches M = 1 (A' = 0)."""
    for gamma in (1.2, 1.43, 5.0 / 3.0):
        targets = np.concatenate([[1.0 + 1e-12, 1.0 + 1e-9], area_ratio(DENSE_ROOTS[::10], gamma)])
        for steps in range(AREA_MACH_WARMUP_STEPS + 1):
            u = np.array([float(_log_area_warmup(float(t), gamma, steps)) for t in targets])
            assert (u > 1e-6).all(), (gamma, steps)
        # two warm-up steps leave the Newton steps a relative error below 2e-6 in ln M^2
        roots = DENSE_ROOTS[::10]
        assert np.max(np.abs(u[2:] / np.log(roots**2) - 1.0)) < 2e-6


@pytest.mark.parametrize("gamma", GAMMAS)
def test_area_mach_derivative_matches_implicit_function_theorem(gamma):
    inv = _inverse(gamma)
    for M_true in ROOTS[::7]:
        target = float(area_ratio(M_true, gamma))
        M, _, dM = (float(v) for v in inv(target))
        k = 0.5 * (gamma - 1)
        dlnA = (M**2 - 1) / (M * (1 + k * M**2))
        assert dM == pytest.approx(1.0 / (target * dlnA), rel=1e-10)


def test_area_mach_without_supersonic_root_is_finite_and_flagged():
    inv = _inverse(1.43)
    M, res, dM = (float(v) for v in inv(0.8))
    assert np.isfinite([M, res, dM]).all()
    assert pytest.approx(1.0, abs=1e-4) == M
    assert abs(res) > 0.1  # the residual says the inversion failed


@pytest.mark.parametrize("gamma", GAMMAS)
def test_rayleigh_root_is_supersonic_and_exact(gamma):
    Gstar = rayleigh_choke_value(gamma)
    assert float(rayleigh_G(1.0, gamma)) == pytest.approx(Gstar, rel=1e-15)
    for M_true in np.geomspace(1.01, 10.0, 40):
        c = float(rayleigh_G(M_true, gamma))
        M = float(supersonic_mach_from_rayleigh(c, gamma))
        assert pytest.approx(M_true, rel=2e-9 / (M_true - 1.0) * 1e-3 + 1e-13) == M


def test_choked_rayleigh_is_finite_with_finite_derivative():
    c = ca.SX.sym("c")
    M = supersonic_mach_from_rayleigh(c, 1.43)
    fun = ca.Function("r", [c], [M, ca.jacobian(M, c)])
    value, deriv = (float(v) for v in fun(1.2 * rayleigh_choke_value(1.43)))
    assert np.isfinite([value, deriv]).all()
    assert value == pytest.approx(1.0, abs=1e-6)
