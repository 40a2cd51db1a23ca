"""The paper's A_ss (Eqs. 73-81) beside the exact Jacobian of the nonlinear graph."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hsv_casadi.statespace import nonlinear_state_space, paper_state_space


@pytest.fixture(scope="module")
def both(paper_model, paper_vehicle, paper_derivatives):
    return (paper_state_space(paper_vehicle, paper_derivatives),
            nonlinear_state_space(paper_model, paper_vehicle.nominal))


def test_force_rows_agree_where_the_coordinates_agree(both, paper_vehicle):
    paper, exact = both
    alpha0 = paper_vehicle.nominal.alpha
    for row in (4, 6):  # q_dot and eta_ddot: no kinematic terms
        for col in (3, 4, 5, 6):  # theta, q, dtau1 eta, dtau1 eta_dot
            assert exact.A[row, col] == pytest.approx(paper.A[row, col], rel=1e-10, abs=1e-14)
        # u is the body-axis speed in the graph: dV/du = 1 / cos(alpha0)
        assert exact.A[row, 1] == pytest.approx(paper.A[row, 1] / math.cos(alpha0), rel=1e-10)
    np.testing.assert_allclose(exact.B[[4, 6]], paper.B[[4, 6]], rtol=1e-10, atol=1e-14)


def test_documented_differences(both):
    paper, exact = both
    assert np.all(exact.A[:, 0] == 0.0) and np.abs(paper.A[:, 0]).max() > 0.0  # altitude via c1 only
    assert exact.A[1, 3] == pytest.approx(-32.2 * math.cos(math.radians(-2.0)), rel=1e-12)  # -g cos(theta0)
    assert paper.A[1, 3] == -32.2
    # the same unstable short-period root within 1e-3 relative; the slow mode differs (no c1 column)
    s_paper = max(np.linalg.eigvals(paper.A).real)
    s_exact = max(np.linalg.eigvals(exact.A).real)
    assert s_exact == pytest.approx(s_paper, rel=1e-3)
