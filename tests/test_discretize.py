"""Discrete models: the RK4 step of the nonlinear graph against solve_ivp and against the exact
zero-order hold of the linearisation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hsv_casadi as hsv
from hsv_casadi.mpc import check_sample_time, discretize, discretize_linear
from hsv_casadi.mpc.discretize import RK4_STABILITY


@pytest.fixture(scope="module")
def setup(paper_atm_model):
    model = paper_atm_model  # the session's model (conftest.py): its trims and compiled tools shared
    tp = hsv.trim(model, hsv.FlightCondition.from_mach_altitude(8.0, 85e3))
    return model, tp


def test_a_trim_is_a_fixed_point(setup):
    model, tp = setup
    F = discretize(model, 0.02).F
    x_next = np.asarray(F(tp.x, tp.u, tp.p)).ravel()
    assert np.all(np.abs(x_next - tp.x) <= 1e-9 * np.maximum(1.0, np.abs(tp.x)))


def test_rk4_step_matches_solve_ivp(setup):
    model, tp = setup
    x0 = np.array(tp.x)
    x0[2] += np.radians(0.5)
    x0[4] += 0.01
    dt = 0.02
    F = discretize(model, dt, substeps=2).F
    x_rk4 = np.asarray(F(x0, tp.u, tp.p)).ravel()

    def rhs(_t, x):
        return np.asarray(model.f(x, tp.u, tp.p)).ravel()

    ref = solve_ivp(rhs, (0.0, dt), x0, method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
    # the error of two RK4 substeps is below 1e-4 of each state's change over the step
    # (the elastic mode, omega h = 0.17, dominates), and round-off for the slow states
    change = np.abs(ref - x0)
    assert np.all(np.abs(x_rk4 - ref) <= 1e-4 * change + 1e-12 * np.abs(ref))


def test_rk4_jacobian_converges_to_the_exact_zero_order_hold(setup):
    """A_d, B_d of the RK4 step differ from expm of the linear model by O(dt^4) per step."""
    model, tp = setup
    lin = hsv.linearize(model, tp)
    zoh = discretize_linear(lin, 0.02)
    errors = []
    for k in (1, 2, 4):
        A_d, B_d, _ = (np.asarray(v) for v in discretize(model, 0.02, substeps=k).F_jac(tp.x, tp.u, tp.p))
        errors.append(max(np.max(np.abs(A_d - zoh.A_d)) / np.max(np.abs(zoh.A_d)),
                          np.max(np.abs(B_d - zoh.B_d)) / np.max(np.abs(zoh.B_d))))
    assert errors[0] < 5e-4
    assert errors[1] < errors[0] / 8 and errors[2] < errors[1] / 8  # fourth order: 16x per halving


@pytest.mark.parametrize("substeps", [1, 2])
def test_rk4_jacobians_by_stage_sensitivities_are_the_expressions_jacobian(setup, substeps):
    """F_jac's A_d, B_d (the stages' forward sensitivities, rk4_jacobians) against CasADi's
    Jacobian of the unrolled RK4 expression and against central differences of F, at off-trim
    states: 1e-12 of the largest entry (round-off), and 1e-4 of each column's largest (the
    differences' round-off: an 85,000-ft altitude differenced over steps down to 1e-7)."""
    import casadi as ca

    from hsv_casadi.mpc.discretize import rk4

    model, tp = setup
    f = model.f
    x, u, p = (ca.SX.sym(n, f.size1_in(i)) for i, n in enumerate("xup"))
    xk = rk4(f, x, u, p, 0.02, substeps)
    expression = ca.Function("J", [x, u, p], [ca.jacobian(xk, x), ca.jacobian(xk, u)])
    disc = discretize(model, 0.02, substeps=substeps)
    rng = np.random.default_rng(substeps)
    scale_x = np.array([50.0, 5.0, np.radians(0.5), np.radians(0.5), 0.01, 0.01, 0.1])
    for _ in range(3):
        x0 = np.asarray(tp.x) + scale_x * rng.standard_normal(7)
        u0 = np.asarray(tp.u) * (1.0 + 0.01 * rng.standard_normal(3))
        A_d, B_d, x_next = (np.asarray(v) for v in disc.F_jac(x0, u0, tp.p))
        A_e, B_e = (np.asarray(v) for v in expression(x0, u0, tp.p))
        np.testing.assert_array_equal(x_next.ravel(), np.asarray(disc.F(x0, u0, tp.p)).ravel())
        for mine, theirs in ((A_d, A_e), (B_d, B_e)):
            np.testing.assert_allclose(mine, theirs, rtol=0.0, atol=1e-12 * np.abs(theirs).max())
        step = np.concatenate([scale_x, np.abs(u0)]) * 1e-5
        z0 = np.concatenate([x0, u0])

        def F(z):
            return np.asarray(disc.F(z[:7], z[7:], tp.p)).ravel()

        fd = np.column_stack([(F(z0 + dz) - F(z0 - dz)) / (2.0 * dz[i]) for i, dz in enumerate(np.diag(step))])
        J = np.hstack([A_d, B_d])
        assert np.all(np.abs(J - fd) <= 1e-4 * np.abs(J).max(axis=0)[None, :]), np.abs(J - fd).max(axis=0)


def test_a_discretisation_is_built_once_per_sample_time_method_and_substeps(setup):
    model, tp = setup
    d = discretize(model, 0.02)
    assert discretize(model, 0.02) is d and discretize(model, 0.02, "rk4", 1) is d
    others = [discretize(model, 0.01), discretize(model, 0.02, "euler"), discretize(model, 0.02, substeps=2)]
    assert all(o is not d for o in others) and len({id(o) for o in others}) == 3
    assert [(o.dt, o.method, o.substeps) for o in others] == [(0.01, "rk4", 1), (0.02, "euler", 1), (0.02, "rk4", 2)]
    x = np.asarray(tp.x) + np.array([0.0, 0.0, 0.01, 0.0, 0.02, 0.0, 0.0])  # off the trim: the steps differ
    steps = [np.asarray(o.F(x, tp.u, tp.p)).ravel() for o in (d, *others)]
    assert min(np.abs(a - steps[0]).max() for a in steps[1:]) > 1e-6  # each its own step


def test_bad_sample_times_are_refused(setup):
    model, tp = setup
    with pytest.raises(hsv.InputError, match="sample time"):
        discretize(model, 0.0)
    with pytest.raises(hsv.InputError, match="substeps"):
        discretize(model, 0.02, substeps=0)
    with pytest.raises(hsv.InputError, match="rk4"):
        discretize(model, 0.02, method="rk45")  # type: ignore[arg-type]
    with pytest.raises(hsv.InputError, match="sample time"):
        discretize_linear(hsv.linearize(model, tp), float("nan"))


def test_sample_time_check(setup):
    """RK4 is refused a step longer than 2.785 / |lambda_max| of the linear model at an operating point."""
    model, tp = setup
    lin = hsv.linearize(model, tp)
    fastest = float(np.max(np.abs(np.linalg.eigvals(lin.A))))
    assert fastest == pytest.approx(16.9, rel=1e-2)  # the elastic mode at the Mach 8 trim
    limit = RK4_STABILITY / fastest
    check_sample_time(lin, 0.99 * limit)
    check_sample_time(lin.A, 0.99 * limit)
    check_sample_time(lin, 1.98 * limit, substeps=2)
    for system, dt, substeps in ((lin, 1.01 * limit, 1), (lin.A, 1.01 * limit, 1), (lin, 2.02 * limit, 2)):
        with pytest.raises(hsv.InputError, match="unstable above") as err:
            check_sample_time(system, dt, substeps)
        assert err.value.argument == "dt"
    for dt, substeps, argument in ((-0.02, 1, "dt"), (math.nan, 1, "dt"), (0.02, 0, "substeps")):
        with pytest.raises(hsv.InputError) as err:
            check_sample_time(lin, dt, substeps)
        assert err.value.argument == argument
