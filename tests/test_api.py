"""The public API: names, freestream modes, the model's constraints, bounds and scales, and
linear models that carry their operating point (docs/conventions.md)."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

import hsv_casadi as hsv
from hsv_casadi import analytic
from hsv_casadi.analysis import sensitivity
from hsv_casadi.linearize import linearize
from hsv_casadi.model.limits import CONSTRAINTS, FIXED_FREESTREAM_CONSTRAINTS, VARIABLE_SCALES, variable_scales
from hsv_casadi.names import FORCE_SCALES, VEHICLE_PARAMETERS
from hsv_casadi.sweep import grid as sweep_grid
from hsv_casadi.trim import batched
from hsv_casadi.trim.nlp import CONTROL_SCALES


@pytest.fixture(scope="module")
def atm_model(paper_atm_model):
    return paper_atm_model  # the session's model (conftest.py)


@pytest.fixture(scope="module")
def level(atm_model):
    tp = hsv.trim(atm_model, hsv.FlightCondition.from_mach_altitude(8.0, 85e3))
    assert tp.converged
    return tp


def test_every_public_name_resolves():
    for name in hsv.__all__:
        assert getattr(hsv, name) is not None, name
    assert callable(hsv.trim) and callable(hsv.linearize)  # the functions, not the modules of the same name


def test_linearize_lives_in_linearize_module():
    assert linearize is hsv.linearize


def test_the_obvious_first_call_trims(atm_model, level):
    """build_model's default freestream is the atmosphere, so the obvious first lines just work."""
    model = hsv.build_model(hsv.load_case("chavez_schmidt_1994"))
    assert model.freestream_mode is hsv.FreestreamMode.ATMOSPHERE
    tp = hsv.trim(model, hsv.FlightCondition.from_mach_altitude(8, 85e3))
    assert tp.converged and tp.status is hsv.TrimStatus.CONVERGED, tp.reason
    assert tp.same_as(level)
    assert hsv.linearize(model, tp).same_as(hsv.linearize(atm_model, level))


def test_fixed_freestream_is_one_argument_away(paper_vehicle):
    fixed = hsv.build_model(paper_vehicle, freestream="fixed")
    assert fixed.freestream_mode is hsv.FreestreamMode.FIXED
    assert fixed.p_names == ("P_inf", "T_inf", "a_inf", *VEHICLE_PARAMETERS, *FORCE_SCALES)
    assert hsv.build_model(paper_vehicle, freestream=hsv.FreestreamMode.FIXED).p_names == fixed.p_names


def test_force_scales_are_named_once(atm_model, paper_vehicle):
    """The force scales end every model's p under one set of names; the sweep and the
    sensitivity analysis use the same tuple."""
    assert FORCE_SCALES == ("k_aero", "k_thrust", "k_exhaust")
    assert atm_model.p_names == (*VEHICLE_PARAMETERS, *FORCE_SCALES)
    assert sweep_grid.P_PARAMETERS is FORCE_SCALES and sensitivity.FORCE_SCALES is FORCE_SCALES
    v = paper_vehicle
    case = [v.mass.mass, v.mass.Iyy, v.geometry.x_cg, v.elastic.omega, v.elastic.zeta, v.elastic.m_bar]
    np.testing.assert_array_equal(atm_model.default_p(force_scales=(0.9, 1.1, 1.2)), [*case, 0.9, 1.1, 1.2])
    fixed = hsv.build_model(paper_vehicle, freestream="fixed")
    fs = paper_vehicle.nominal.freestream
    np.testing.assert_array_equal(fixed.default_p(force_scales=(0.9, 1.0, 1.0)),
                                  [fs.pressure, fs.temperature, fs.speed_of_sound, *case, 0.9, 1.0, 1.0])
    with pytest.raises(TypeError):
        atm_model.default_p(scales=(1.0, 1.0, 1.0))  # the old keyword is gone


def test_variable_scales_have_one_definition(atm_model):
    """The model's variable scales, the trim objective's, the validity check's and the batched
    sweep's are the same numbers, from model.limits.VARIABLE_SCALES."""
    assert atm_model.variable_scales == VARIABLE_SCALES and not hasattr(atm_model, "scales")
    np.testing.assert_array_equal(CONTROL_SCALES, [atm_model.variable_scales[c] for c in hsv.CONTROLS])
    assert {n: VARIABLE_SCALES[n] for n in batched.UNKNOWNS} == batched.UNKNOWN_SCALES
    np.testing.assert_array_equal(batched.KKT_SCALES, variable_scales(batched.UNKNOWNS))


def test_evaluation_point_is_the_name_of_table5s_point(paper_vehicle):
    assert isinstance(paper_vehicle.nominal, hsv.EvaluationPoint)
    assert not hasattr(hsv, "OperatingPoint")


def test_freestream_mode_mismatch_says_what_to_build(paper_vehicle):
    fixed = hsv.build_model(paper_vehicle, freestream="fixed")
    assert fixed.freestream_mode is hsv.FreestreamMode.FIXED
    with pytest.raises(hsv.FreestreamModeError, match=r"build_model\(vehicle, freestream='atmosphere'\)"):
        hsv.trim(fixed, hsv.FlightCondition.from_mach_altitude(8.0, 85e3))
    assert issubclass(hsv.FreestreamModeError, hsv.InputError)  # the CLI maps it to exit 2
    with pytest.raises(hsv.InputError, match="use 'fixed' or 'atmosphere'"):
        hsv.build_model(paper_vehicle, freestream="standard")


def test_freestream_mode_mismatch_the_other_way(paper_vehicle, atm_model):
    cond = hsv.FlightCondition.from_freestream(paper_vehicle.nominal.freestream)
    with pytest.raises(hsv.FreestreamModeError, match=r"freestream='fixed'"):
        hsv.trim(atm_model, cond)


def test_constraints_function_names_and_signs(atm_model, paper_vehicle, level):
    """>= 0 at a valid trim; each margin from the stations by the closed forms (analytic.py)."""
    assert atm_model.constraint_names == CONSTRAINTS
    assert hsv.build_model(paper_vehicle, freestream="fixed").constraint_names == FIXED_FREESTREAM_CONSTRAINTS
    g = np.asarray(atm_model.constraints(level.x, level.u, level.p)).ravel()
    assert g.shape == (len(CONSTRAINTS),) and np.all(g >= 0.0)
    margins = dict(zip(CONSTRAINTS, g, strict=True))
    lim, gam, st = paper_vehicle.limits, paper_vehicle.gas.gamma, level.stations
    assert margins["inlet_supersonic"] == pytest.approx(st["M1"] - 1.0, rel=1e-13)
    assert margins["diffuser_started"] == pytest.approx(
        analytic.area_ratio(st["M2"], gam) / analytic.area_ratio(1.0 + lim.diffuser_margin, gam) - 1.0, rel=1e-10)
    assert margins["combustor_unchoked"] == pytest.approx(
        1.0 - analytic.rayleigh_G(st["M3"], gam) / analytic.rayleigh_G(1.0 + lim.choke_margin, gam), rel=1e-10)
    assert margins["altitude_above_floor"] == pytest.approx(85e3, rel=1e-15)
    assert margins["altitude_below_ceiling"] == pytest.approx(86e3 / 0.3048 - 85e3, rel=1e-12)
    # trim margins are the same numbers
    for name in CONSTRAINTS:
        assert level.margins[name] == pytest.approx(margins[name], rel=1e-14, abs=1e-15)


def test_constraints_go_negative_where_the_physics_stops(atm_model, level):
    """A heat addition beyond the choking limit makes combustor_unchoked < 0; alpha + delta < 0.5 deg
    makes the control-surface margin < 0 (the model itself never raises)."""
    i = {n: k for k, n in enumerate(atm_model.constraint_names)}
    u = np.array(level.u)
    u[2] = 1.2 * level.checks["T0_choke"]
    g = np.asarray(atm_model.constraints(level.x, u, level.p)).ravel()
    assert g[i["combustor_unchoked"]] < 0.0
    u = np.array(level.u)
    u[0] = -level.alpha  # alpha + delta = 0
    g = np.asarray(atm_model.constraints(level.x, u, level.p)).ravel()
    assert g[i["control_surface_compression"]] == pytest.approx(-math.radians(0.5), rel=1e-12)


def test_model_carries_bounds_and_scales(atm_model, paper_vehicle):
    lim = paper_vehicle.limits
    assert atm_model.bounds["delta"] == (lim.delta_min, lim.delta_max)
    assert atm_model.bounds["T0"] == (0.0, lim.T0_max)
    assert atm_model.bounds["h"] == pytest.approx((0.0, 86e3 / 0.3048), rel=1e-15)
    assert set(atm_model.variable_scales) == set(hsv.STATES) | set(hsv.CONTROLS)


def test_trim_point_is_immutable_and_picklable(level):
    with pytest.raises(ValueError):
        level.x[0] = 1.0
    with pytest.raises(TypeError):
        level.margins["diffuser_started"] = 0.0  # type: ignore[index]
    with pytest.raises(TypeError):
        level.spec.fixed["T0"] = 1.0  # type: ignore[index]
    back = pickle.loads(pickle.dumps(level))
    assert back.same_as(level) and back is not level
    assert (back == level) is False and (level == level) is True  # identity, never raises
    # x and u are the state and input vectors; the body-axis speed is body_speed
    assert level.body_speed == level.value("u") == level.x[hsv.STATES.index("u")]
    assert level.u.shape == (3,) and list(level.u) == [level.delta, level.A_D, level.T0]
    assert level.status is hsv.TrimStatus.CONVERGED and level.reason == "trimmed"
    assert not hasattr(level, "controls") and not hasattr(level, "message")


def test_linear_model_carries_its_operating_point(atm_model, level):
    lin = hsv.linearize(atm_model, level)
    assert np.array_equal(lin.x0, level.x) and np.array_equal(lin.u0, level.u)
    assert np.array_equal(lin.p, level.p) and lin.p_names == atm_model.p_names
    assert np.max(np.abs(lin.xdot0)) < 1e-6  # f at the trim
    assert lin.coordinates.startswith("exact Jacobian")
    assert lin.state_names == hsv.STATES and lin.output_names == hsv.STATES
    with pytest.raises(ValueError):
        lin.A[0, 0] = 1.0
    back = pickle.loads(pickle.dumps(lin))
    assert back.same_as(lin)
    other = hsv.jacobian_model(atm_model, level.x, level.u * np.array([1.0, 1.0, 1.001]), level.p)
    assert not other.same_as(lin)


def test_linearize_refuses_an_unconverged_trim(atm_model):
    failed = hsv.trim(atm_model, hsv.FlightCondition.from_mach_altitude(5.0, 110e3))
    assert not failed.converged
    with pytest.raises(hsv.PhysicsError, match=f"status '{failed.status}'"):
        hsv.linearize(atm_model, failed)
    lin = hsv.linearize(atm_model, failed, allow_unconverged=True)
    assert np.max(np.abs(lin.xdot0)) > 1e-6  # not an equilibrium, and it says so


def test_linearize_batch_equals_looped(atm_model, level):
    rng = np.random.default_rng(7)
    X = level.x + rng.normal(scale=[10.0, 1.0, 1e-3, 1e-3, 1e-3, 1e-2, 1e-2], size=(5, 7))
    U = level.u + rng.normal(scale=[1e-3, 1e-3, 1.0], size=(5, 3))
    A, B = hsv.linearize_batch(atm_model, X, U, level.p)
    assert A.shape == (5, 7, 7) and B.shape == (5, 7, 3)
    for k in range(5):
        lin = hsv.jacobian_model(atm_model, X[k], U[k], level.p)
        np.testing.assert_array_equal(A[k], lin.A)
        np.testing.assert_array_equal(B[k], lin.B)
    with pytest.raises(hsv.InputError, match=r"X must be \(N, 7\)"):
        hsv.linearize_batch(atm_model, X[:, :6], U, level.p)


def test_eigenvalues_in_the_documented_order(atm_model, level):
    ev = hsv.linearize(atm_model, level).eigenvalues()
    assert np.all(np.diff(ev.real) <= 1e-12)
    modes = hsv.modal_analysis(hsv.linearize(atm_model, level))
    assert [m.eigenvalue.real for m in modes] == sorted((m.eigenvalue.real for m in modes), reverse=True)
