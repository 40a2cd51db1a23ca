"""Checks of individual model kernels behind claims in their docstrings."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from hsv_casadi import analytic
from hsv_casadi.model import aero
from hsv_casadi.model.nozzle import SERIES_SWITCH, plume_functions
from hsv_casadi.statespace import nonlinear_state_space

DEG = math.pi / 180


@pytest.mark.parametrize("P", [1.0, 1.0 + 1e-9, 0.96, 0.9499999, 0.9500001, 1.0499999, 1.0500001, 1.2, 13.93254, 80.0])
def test_plume_functions_match_the_reference_across_the_series_switch(P):
    F, J = (float(v) for v in plume_functions(P))
    ref = analytic.plume_functions(P)
    assert pytest.approx(ref.F, rel=2e-13) == F and pytest.approx(ref.J, rel=2e-13) == J


def test_plume_function_derivatives_are_continuous_and_exact():
    """AD of the switched graph gives I_P = dF/dP and L_P = dJ/dP on both sides of the switch."""
    P = ca.SX.sym("P")
    F, J = plume_functions(P)
    d = ca.Function("d", [P], [ca.jacobian(F, P), ca.jacobian(J, P)])
    for value in (1.0, 1.0 - SERIES_SWITCH * (1 - 1e-9), 1.0 + SERIES_SWITCH * (1 + 1e-9), 3.0, 13.93254):
        dF, dJ = (float(v) for v in d(value))
        ref = analytic.plume_functions(value)
        assert dF == pytest.approx(ref.I_P, rel=1e-11) and dJ == pytest.approx(ref.L_P, rel=1e-10)


def test_forebody_quadrature_reaches_round_off_with_pitch_rate(paper_vehicle):
    """16 Gauss-Legendre nodes against 64 at large q and eta_dot, where theta_L varies along s1."""
    v = paper_vehicle
    args = (8.0, 7820.45, -2 * DEG, 0.2, 0.5, 2.0, 30 * DEG, 44.95, v.geometry, v.elastic, v.gas)
    coarse = np.array([float(x) for x in aero.region1_loads(*args)])
    saved = aero.FOREBODY_QUADRATURE_NODES
    try:
        aero.FOREBODY_QUADRATURE_NODES = 64
        fine = np.array([float(x) for x in aero.region1_loads(*args)])
    finally:
        aero.FOREBODY_QUADRATURE_NODES = saved
    np.testing.assert_allclose(coarse, fine, rtol=1e-13)
    nominal = np.array([float(x) for x in aero.region1_loads(*args[:3], 0.0, 0.0, 0.0, *args[6:])])
    assert np.max(np.abs(coarse - nominal) / np.abs(nominal)) > 1e-4  # q, eta, eta_dot do change the loads


def test_alpha_column_of_the_exact_jacobian(paper_model, paper_vehicle, paper_derivatives):
    """statespace.py: at constant body-axis u, alpha changes the Mach number by M tan(alpha0), so the
    q_dot row's alpha entry is (M_alpha + M tan(alpha0) M_M) / Iyy."""
    exact = nonlinear_state_space(paper_model, paper_vehicle.nominal)
    S = paper_derivatives.stability_matrix()
    alpha0, mach = paper_vehicle.nominal.alpha, paper_vehicle.nominal.freestream.mach
    expected = (S[2, 1] + mach * math.tan(alpha0) * S[2, 0]) / paper_vehicle.mass.Iyy
    assert exact.A[4, 2] == pytest.approx(expected, rel=1e-10)
