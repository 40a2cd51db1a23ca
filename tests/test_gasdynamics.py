"""The in-graph Mach inversions: unrolled Newton and the closed-form Rayleigh root."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from hsv_casadi.model.gasdynamics import (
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
