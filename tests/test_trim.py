"""Trim with IPOPT: convergence on the model's own residual, the envelope, modes, warm starts."""

from __future__ import annotations

import ast
import dataclasses
import inspect
import math

import numpy as np
import pytest
from conftest import ENVELOPE
from scipy.integrate import solve_ivp

from hsv_casadi import analytic
from hsv_casadi.atmosphere import AtmosphereError
from hsv_casadi.errors import InputError, PhysicsError
from hsv_casadi.flight import FlightCondition
from hsv_casadi.linearize import linearize
from hsv_casadi.model import build_model
from hsv_casadi.sweep import chunk, dataset, runner
from hsv_casadi.sweep import diagnosis as sweep_diagnosis
from hsv_casadi.sweep import report as sweep_report
from hsv_casadi.trim import RESIDUAL_TOLERANCE, Trimmer, TrimStatus, diagnosis, margin_names, result, trim, validity
from hsv_casadi.trim.nlp import TRIM_CONSTRAINTS
from hsv_casadi.trim.spec import steady_spec

DEG = math.pi / 180
FAILURE_KINDS = {TrimStatus.COMBUSTOR_CHOKED, TrimStatus.EXHAUST_OVER_EXPANDED, TrimStatus.DIFFUSER_UNSTART,
                 TrimStatus.CONTROL_LIMIT, TrimStatus.LIMIT}


def test_trim_status_has_one_spelling_each():
    values = [m.value for m in TrimStatus]
    assert len(set(values)) == len(values) and all(v == v.lower() and " " not in v for v in values)
    assert TrimStatus.CONVERGED == "converged" and TrimStatus("diffuser-unstart") is TrimStatus.DIFFUSER_UNSTART
    with pytest.raises(ValueError):
        TrimStatus("inlet-unstarted")  # the old second spelling of the diffuser/inlet unstarting


@pytest.mark.parametrize("module", [diagnosis, result, validity, chunk, sweep_diagnosis, sweep_report, runner, dataset])
def test_statuses_come_from_trim_status(module):
    """No module that sets or compares a status spells one as a string literal: every status
    comes from TrimStatus (a literal would slip past a renamed member). Dictionary keys are
    names of counts (a sweep's summary ``{"converged": n}``), not statuses."""
    statuses = {m.value for m in TrimStatus}
    tree = ast.parse(inspect.getsource(module))
    keys = {id(k) for node in ast.walk(tree) if isinstance(node, ast.Dict) for k in node.keys if k is not None}
    literals = [node.value for node in ast.walk(tree) if isinstance(node, ast.Constant) and id(node) not in keys
                and isinstance(node.value, str) and node.value in statuses]
    assert literals == [], literals


def _imports(module) -> set[str]:
    tree = ast.parse(inspect.getsource(module))
    found = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    return found | {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}


def test_the_diagnosis_does_not_import_the_result_it_feeds():
    """result imports diagnosis (to classify a point), so diagnosis must not import result, even
    for typing: the trim's modules import only the stages before them."""
    assert "hsv_casadi.trim.diagnosis" in _imports(result)
    assert not {"hsv_casadi.trim.result", "hsv_casadi.trim.solve", "hsv_casadi.trim"} & _imports(diagnosis)
    assert "hsv_casadi" not in _imports(diagnosis) | _imports(result) | _imports(validity)


def test_validity_check_kinds_are_trim_statuses():
    assert set(validity.NO_VALID_WORDS) == set(validity.PRIORITY)
    assert all(isinstance(kind, TrimStatus) for kind, _ in validity.NO_VALID_WORDS.values())


def test_envelope_statuses_are_trim_statuses(envelope):
    for tp in envelope.values():
        assert isinstance(tp.status, TrimStatus) and (tp.status is TrimStatus.CONVERGED) == tp.converged


@pytest.fixture(scope="module")
def atm_model(paper_atm_model):
    return paper_atm_model


@pytest.fixture(scope="module")
def trimmer(atm_model):
    return Trimmer(atm_model)


@pytest.fixture(scope="module")
def level(trimmer):
    tp = trimmer.trim(FlightCondition.from_mach_altitude(8.0, 85000.0))
    assert tp.converged, tp.reason
    return tp


def conventions_residual(model, tp) -> np.ndarray:
    """docs/conventions.md §4 scaled residual, recomputed from f itself (independent of the NLP rows)."""
    v = model.vehicle
    xdot = np.asarray(model.f(tp.x, tp.u, tp.p)).ravel()
    V = tp.condition.velocity
    g, m, Iyy, L, w1 = v.mass.g, v.mass.mass, v.mass.Iyy, v.geometry.length, v.elastic.omega
    return np.array([xdot[1] / g, V * xdot[2] / g, xdot[4] * Iyy / (m * g * L), xdot[6] / w1**2,
                     xdot[5] / w1, V * (xdot[3] - tp.q) / g])


def level_vehicle_gamma(model):
    return model.vehicle.gas.gamma


def test_level_trim_at_mach8_85kft(level, atm_model):
    assert level.status == "converged"
    assert np.max(np.abs(conventions_residual(atm_model, level))) <= RESIDUAL_TOLERANCE
    assert level.theta == pytest.approx(level.alpha, abs=1e-12)  # level: theta = alpha
    assert level.q == 0.0
    assert level.condition.velocity == pytest.approx(7847.6, abs=0.05)  # docs/model/00-summary.md §8
    assert all(level.margins[k] >= 0 for k in TRIM_CONSTRAINTS)
    # margins from the stations through the closed-form area and Rayleigh functions (analytic.py):
    # A_D A(M1) = A(M2), so the diffuser margin is A(M2)/A(1.05) - 1; c = G(M3), so 1 - G(M3)/G(1.05)
    gam = level_vehicle_gamma(atm_model)
    st = level.stations
    assert level.margins["diffuser_started"] == pytest.approx(
        analytic.area_ratio(st["M2"], gam) / analytic.area_ratio(1.05, gam) - 1.0, rel=1e-10)
    assert level.margins["combustor_unchoked"] == pytest.approx(
        1.0 - analytic.rayleigh_G(st["M3"], gam) / analytic.rayleigh_G(1.05, gam), rel=1e-10)
    assert level.margins["plume_underexpanded"] == pytest.approx(st["Pe"] / level.condition.pressure - 1.0,
                                                                 rel=1e-12)
    assert level.margins["inlet_supersonic"] == pytest.approx(st["M1"] - 1.0, rel=1e-14)
    assert level.margins["T0_max"] == pytest.approx(4000.0 - level.T0, rel=1e-14)
    assert level.margins["delta_min"] == pytest.approx(level.delta + math.radians(30.0), rel=1e-12)
    # the same keys at every trim of the model, in internal units
    assert tuple(level.margins) == margin_names(atm_model)
    assert level.stations["M3"] >= 1.05 and level.stations["M2"] >= 1.05
    assert level.stations["Pe"] > level.condition.pressure


def test_paper_freestream_trim(paper_vehicle):
    model = build_model(paper_vehicle, freestream="fixed")
    condition = FlightCondition.from_freestream(paper_vehicle.nominal.freestream, altitude=85000.0)
    tp = Trimmer(model).trim(condition)
    assert tp.converged, tp.reason
    assert np.max(np.abs(conventions_residual(model, tp))) <= RESIDUAL_TOLERANCE
    assert tp.condition.pressure == 44.95 and tp.mach == pytest.approx(8.0, rel=1e-13)


#: the physical limit each failure status names -> the margin that must be (nearly) active
STATUS_MARGIN = {TrimStatus.COMBUSTOR_CHOKED: "combustor_unchoked",
                 TrimStatus.EXHAUST_OVER_EXPANDED: "plume_underexpanded",
                 TrimStatus.DIFFUSER_UNSTART: "diffuser_started"}


@pytest.mark.parametrize(("mach", "altitude"), ENVELOPE)
def test_envelope_point_converges_or_says_why(envelope, atm_model, mach, altitude):
    """Converged: an equilibrium of f itself, every margin recomputed by the constraints Function
    and, for the diffuser and combustor, by the closed forms of analytic.py from the stations.
    Failed: the named limit is the one the closest point sits on (margin <= 1e-6)."""
    tp = envelope[(mach, altitude)]
    g_model = np.asarray(atm_model.constraints(tp.x, tp.u, tp.p)).ravel()
    for name, value in zip(atm_model.constraint_names, g_model, strict=True):
        assert tp.margins[name] == pytest.approx(value, rel=1e-12, abs=1e-12), name
    if tp.converged:
        assert np.max(np.abs(conventions_residual(atm_model, tp))) <= RESIDUAL_TOLERANCE
        assert tp.residual_norm <= RESIDUAL_TOLERANCE
        assert min(tp.margins[k] for k in TRIM_CONSTRAINTS) >= -1e-9
        gam, st = level_vehicle_gamma(atm_model), tp.stations
        assert tp.margins["diffuser_started"] == pytest.approx(
            analytic.area_ratio(st["M2"], gam) / analytic.area_ratio(1.05, gam) - 1.0, rel=1e-9, abs=1e-12)
        assert tp.margins["combustor_unchoked"] == pytest.approx(
            1.0 - analytic.rayleigh_G(st["M3"], gam) / analytic.rayleigh_G(1.05, gam), rel=1e-9, abs=1e-12)
    else:
        assert tp.status in FAILURE_KINDS, tp.reason
        assert np.max(np.abs(conventions_residual(atm_model, tp))) > RESIDUAL_TOLERANCE or \
            min(tp.margins[k] for k in TRIM_CONSTRAINTS) < -1e-9
        assert f"M = {mach:g}" in tp.reason
        if tp.status in STATUS_MARGIN:
            assert tp.margins[STATUS_MARGIN[tp.status]] <= 1e-6, (tp.status, dict(tp.margins))


def test_envelope_regions(envelope):
    """The box's physics: choking at low Mach and high altitude, over-expansion at low altitude and
    high Mach, trims in between; a regression that fails (or passes) everywhere is caught."""
    statuses = envelope
    for (m, h), tp in statuses.items():
        if h == 110e3 and m <= 7.0:
            assert tp.status == "combustor-choked", (m, h, tp.reason)
        if h == 60e3 and m >= 7.0:
            assert tp.status == "exhaust-over-expanded", (m, h, tp.reason)
        if not tp.converged:
            assert "active constraints:" in tp.reason, tp.reason
    assert sum(tp.converged for tp in statuses.values()) >= 15
    assert all(statuses[(m, h)].converged for m in (8.0, 9.0, 10.0) for h in (75e3, 90e3, 110e3))


def test_failure_with_a_fixed_control_is_named_physically(trimmer, paper_vehicle):
    """Too little heat at constant dynamic pressure: the forces cannot balance (not a solver failure)."""
    c = FlightCondition.from_mach_dynamic_pressure(10.0, 2000.0)
    tp = trimmer.trim(c, steady_spec(paper_vehicle, c, fix={"T0": 300.0}))
    assert tp.status == "no-balance", tp.reason
    assert "the forces cannot be balanced; with the fixed T0 = 300 R" in tp.reason
    assert "thrust falls short of drag" in tp.reason


def test_rates_are_reported(trimmer, paper_vehicle):
    c = FlightCondition.from_mach_altitude(8.0, 85000.0)
    tp = trimmer.trim(c, steady_spec(paper_vehicle, c, fix={"T0": 1500.0}, free=["u_dot"]))
    assert tp.converged and tp.xdot[1] > 1.0  # the released u_dot is reported, not just dropped
    with pytest.raises(InputError, match="nothing to release"):
        steady_spec(paper_vehicle, c, free=["theta_dot"])


def test_mode_labels(paper_vehicle):
    c = FlightCondition.from_mach_altitude(8.0, 85000.0)
    assert steady_spec(paper_vehicle, c, load_factor=0.5).mode == "push-over"
    assert steady_spec(paper_vehicle, c, load_factor=1.5).mode == "pull-up"
    assert steady_spec(paper_vehicle, c, fix={"q": 0.001}).mode == "custom"
    assert steady_spec(paper_vehicle, c, flight_path=-0.02).mode == "descent"


def test_failure_message_names_the_fixed_values(trimmer, paper_vehicle):
    c = FlightCondition.from_mach_altitude(8.0, 85000.0)
    tp = trimmer.trim(c, steady_spec(paper_vehicle, c, fix={"theta": 0.0}))
    assert not tp.converged
    assert "with the fixed theta = 0 deg" in tp.reason


def test_envelope_has_both_physical_failure_regions(envelope):
    choked = envelope[(5.0, 110e3)]
    assert choked.status == "combustor-choked"
    assert "combustor chokes before thrust balances drag" in choked.reason
    assert "thrust falls short of drag" in choked.reason and "lift falls short of weight" in choked.reason
    over = envelope[(10.0, 60e3)]
    assert over.status == "exhaust-over-expanded"
    assert "over-expanded" in over.reason and "Pe > P_inf" in over.reason
    assert "plume_underexpanded" in over.active_constraints


def test_solve_ivp_stays_at_the_trim(level, atm_model):
    """Independent check: integrate the nonlinear model 0.5 s from the trim (unstable in pitch)."""
    f = atm_model.f

    def rhs(_t, x):
        return np.asarray(f(x, level.u, level.p)).ravel()

    sol = solve_ivp(rhs, (0.0, 0.5), level.x, method="DOP853", rtol=1e-12, atol=1e-12)
    assert sol.success
    end = sol.y[:, -1]
    dev = np.abs(end - level.x)
    assert dev[0] <= 1e-6  # h [ft]
    assert dev[1] <= 1e-6  # u [ft/s]
    assert np.degrees(dev[2]) <= 1e-6 and np.degrees(dev[3]) <= 1e-6  # alpha, theta [deg]
    assert np.degrees(dev[4]) <= 1e-6  # q [deg/s]
    assert dev[5] <= 1e-6  # eta


def _same(a, b):
    np.testing.assert_allclose(a.w, b.w, rtol=1e-9, atol=1e-12)


def test_warm_start_gives_the_cold_answer(trimmer, paper_vehicle):
    target = FlightCondition.from_mach_altitude(8.0, 85000.0)
    cold = trimmer.trim(target)
    neighbour = trimmer.trim(FlightCondition.from_mach_altitude(8.1, 86000.0))
    warm = trimmer.trim(target, warm_start=neighbour)
    assert warm.method == "newton (warm)" and warm.converged  # Newton on the optimality conditions
    _same(warm, cold)
    # a neighbour whose min-control trim is far: IPOPT from the warm point, the same answer again
    far = trimmer.trim(FlightCondition.from_mach_altitude(11.0, 100000.0))
    warm_far = trimmer.trim(target, warm_start=far)
    assert warm_far.converged
    _same(warm_far, cold)
    # square problem: Newton on the conditions first
    spec = steady_spec(paper_vehicle, target, fix={"T0": 1500.0})
    cold_sq = trimmer.trim(target, spec)
    warm_sq = trimmer.trim(target, spec, warm_start=neighbour)
    assert warm_sq.method == "newton (warm)" and warm_sq.converged
    _same(warm_sq, cold_sq)


def test_scaling_does_not_change_the_answer(atm_model, paper_vehicle):
    """IPOPT alone (no Newton fast path), scaled and unscaled NLP: the same trim."""
    scaled = Trimmer(atm_model, newton=False)
    unscaled = Trimmer(atm_model, scaled=False, newton=False)
    for mach, h in ((8.0, 85000.0), (10.0, 100000.0)):
        condition = FlightCondition.from_mach_altitude(mach, h)
        for spec in (None, steady_spec(paper_vehicle, condition, fix={"T0": 1200.0})):
            a, b = scaled.trim(condition, spec), unscaled.trim(condition, spec)
            assert a.method == b.method == "ipopt" and a.converged and b.converged
            _same(a, b)


def test_newton_fast_paths_give_the_ipopt_answer(atm_model, trimmer, paper_vehicle):
    ipopt_only = Trimmer(atm_model, newton=False)
    for mach, h in ((8.0, 85000.0), (6.0, 70000.0), (12.0, 90000.0)):
        condition = FlightCondition.from_mach_altitude(mach, h)
        for spec in (None, steady_spec(paper_vehicle, condition, fix={"T0": 1200.0})):
            fast, slow = trimmer.trim(condition, spec), ipopt_only.trim(condition, spec)
            assert fast.method in ("newton", "newton (compiled)") and slow.method == "ipopt"
            _same(fast, slow)


def test_objectives(trimmer, paper_vehicle, level):
    c = level.condition
    fuel = trimmer.trim(c, steady_spec(paper_vehicle, c, objective="min-fuel"))
    assert fuel.converged
    # min-fuel is the least T0 of the one-parameter family of level trims: square trims at A_D
    # fixed 0.01 either side need more heat, and 0.1 % less heat than the optimum has no trim
    for dA in (-0.01, 0.01):
        side = trimmer.trim(c, steady_spec(paper_vehicle, c, fix={"A_D": fuel.A_D + dA}))
        assert side.converged and side.T0 > fuel.T0, (dA, side.T0, fuel.T0)
    starved = trimmer.trim(c, steady_spec(paper_vehicle, c, fix={"T0": fuel.T0 * (1 - 1e-3)}))
    assert not starved.converged and starved.status == "no-balance", starved.reason
    fixed = trimmer.trim(c, steady_spec(paper_vehicle, c, fix={"A_D": 0.3}))
    assert fixed.converged and fixed.A_D == 0.3 and fixed.spec.degrees_of_freedom == 0


def test_climb_and_pull_up(trimmer, paper_vehicle, atm_model):
    c = FlightCondition.from_mach_altitude(8.0, 85000.0)
    climb = trimmer.trim(c, steady_spec(paper_vehicle, c, flight_path=2 * DEG))
    assert climb.converged and climb.spec.mode == "climb"
    assert climb.theta - climb.alpha == pytest.approx(2 * DEG, rel=1e-9)
    xdot = np.asarray(atm_model.f(climb.x, climb.u, climb.p)).ravel()
    assert xdot[0] == pytest.approx(c.velocity * math.sin(2 * DEG), rel=1e-9)
    pull = trimmer.trim(c, steady_spec(paper_vehicle, c, load_factor=1.5))
    assert pull.converged and pull.spec.mode == "pull-up"
    assert pull.q == pytest.approx(32.2 * 0.5 / c.velocity, rel=1e-12)
    xdot = np.asarray(atm_model.f(pull.x, pull.u, pull.p)).ravel()
    assert xdot[3] == pytest.approx(pull.q, rel=1e-12)  # theta_dot = q
    assert np.max(np.abs(conventions_residual(atm_model, pull))) <= RESIDUAL_TOLERANCE


def test_custom_free_pitch_rate_with_a_theta_dot_target(trimmer, paper_vehicle, atm_model):
    c = FlightCondition.from_mach_altitude(8.0, 85000.0)
    spec = steady_spec(paper_vehicle, c, free=["q"], targets={"theta_dot": 0.1 * DEG})
    assert spec.mode == "custom" and "q" not in spec.fixed
    tp = trimmer.trim(c, spec)
    assert tp.converged and tp.q == pytest.approx(0.1 * DEG, rel=1e-9)
    assert np.max(np.abs(conventions_residual(atm_model, tp)[:5])) <= RESIDUAL_TOLERANCE


def test_custom_accelerating_point(trimmer, paper_vehicle, atm_model):
    c = FlightCondition.from_mach_altitude(8.0, 85000.0)
    spec = steady_spec(paper_vehicle, c, fix={"T0": 1500.0}, free=["u_dot"], objective="min-control")
    assert "u_dot" not in spec.targets
    tp = trimmer.trim(c, spec)
    assert tp.converged
    xdot = np.asarray(atm_model.f(tp.x, tp.u, tp.p)).ravel()
    assert xdot[1] > 0.1  # more heat than the level trim needs: the vehicle accelerates
    target = steady_spec(paper_vehicle, c, fix={"T0": 1500.0}, free=["u_dot"], targets={"u_dot": 0.5})
    tp = trimmer.trim(c, target)
    assert tp.converged
    assert np.asarray(atm_model.f(tp.x, tp.u, tp.p)).ravel()[1] == pytest.approx(0.5, rel=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"fix": {"T0": 2000.0, "A_D": 0.2, "delta": 20 * DEG}}, "over-determined"),
        ({"objective": "none"}, "under-determined"),
        ({"fix": {"alpha": -2 * DEG, "theta": 0.0}, "flight_path": 3 * DEG}, "inconsistent"),
        ({"fix": {"h": 1000.0}}, "set by the flight condition"),
        ({"fix": {"bogus": 1.0}}, "unknown name"),
        ({"fix": {"A_D": 1.5}}, "outside the trim limits"),
        ({"fix": {"theta": 1e308}}, "outside the trim limits"),
        ({"fix": {"q": 1e300}}, "outside"),
        ({"targets": {"speed": 5000.0}}, "neither released nor targeted"),
        ({"targets": {"h_dot": 0.0}, "flight_path": 3 * DEG}, "both set the climb rate"),
        ({"targets": {"u_dot": 1e300}}, "outside"),
        ({"fix": {"T0": 1500.0}, "objective": "min-fuel"}, "nothing left to optimize"),
        ({"fix": {"q": 0.1}, "load_factor": 2.0}, "contradicts load_factor"),
        ({"free": ["speed"]}, "neither released nor targeted"),
        ({"targets": {"theta_dot": 0.1}}, "theta_dot = q identically"),
        ({"free": ["alpha"]}, "only q"),
        ({"free": ["q"], "load_factor": 1.2}, "contradicts load_factor"),
        ({"free": ["q"], "fix": {"q": 0.0}}, "contradict each other"),
    ],
)
def test_bad_specifications_are_refused(paper_vehicle, kwargs, words):
    """Each is refused before solving, with a message that names the problem."""
    c = FlightCondition.from_mach_altitude(8.0, 85000.0)
    with pytest.raises(InputError, match=words):
        steady_spec(paper_vehicle, c, **kwargs)


def test_hand_built_specifications_are_validated(trimmer, paper_vehicle):
    """A TrimSpec given to the API directly is checked like one from steady_spec."""
    c = FlightCondition.from_mach_altitude(8.0, 85000.0)
    good = steady_spec(paper_vehicle, c)
    with pytest.raises(InputError, match="fix h at the flight condition"):
        trimmer.trim(c, dataclasses.replace(good, fixed={k: v for k, v in good.fixed.items() if k != "h"}))
    with pytest.raises(InputError, match="target the flight condition's speed"):
        trimmer.trim(c, dataclasses.replace(good, targets={**good.targets, "speed": 5000.0}))
    with pytest.raises(InputError, match="over-determined"):
        trimmer.trim(c, dataclasses.replace(good, fixed={**good.fixed, "T0": 2000.0, "A_D": 0.2, "delta": 0.3}))
    with pytest.raises(InputError, match="outside the trim limits"):
        trimmer.trim(c, dataclasses.replace(good, fixed={**good.fixed, "T0": -1.0}))


def test_flight_conditions():
    a = FlightCondition.from_mach_altitude(8.0, 85000.0)
    b = FlightCondition.from_velocity_altitude(a.velocity, 85000.0)
    assert b.mach == pytest.approx(8.0, rel=1e-14)
    q = FlightCondition.from_mach_dynamic_pressure(8.0, a.dynamic_pressure)
    assert q.altitude == pytest.approx(85000.0, rel=1e-9)
    assert a.dynamic_pressure == pytest.approx(0.5 * 1.4 * a.pressure * 64.0, rel=1e-12)
    with pytest.raises(AtmosphereError):
        FlightCondition.from_mach_altitude(8.0, 300000.0)
    with pytest.raises(InputError, match="positive"):
        FlightCondition.from_mach_altitude(-1.0, 85000.0)
    with pytest.raises(InputError, match="not reached"):
        FlightCondition.from_mach_dynamic_pressure(8.0, 1e7)
    with pytest.raises(InputError, match="at most 40"):
        FlightCondition.from_mach_altitude(1e200, 85000.0)
    with pytest.raises(InputError, match="at most 40"):
        FlightCondition.from_velocity_altitude(1e300, 85000.0)

    with pytest.raises(PhysicsError, match="subsonic"):
        FlightCondition.from_velocity_altitude(100.0, 0.0)


def test_linearize_at_the_trim(level, atm_model):
    lin = linearize(atm_model, level)
    assert lin.A.shape == (7, 7) and lin.B.shape == (7, 3)
    assert lin.state_names == ("h", "u", "alpha", "theta", "q", "eta", "eta_dot")
    assert lin.input_names == ("delta", "A_D", "T0") and lin.input_units == ("rad", "-", "R")
    # A and B against central finite differences of f (steps about 1e-5 of each variable),
    # column by column to 1e-6 of the column's largest entry
    f = atm_model.f
    steps = np.array([1.0, 1.0, 1e-5, 1e-5, 1e-5, 1e-4, 1e-4, 1e-5, 1e-6, 1e-2])
    w0 = np.concatenate([level.x, level.u])
    for j, dw in enumerate(steps):
        e = np.zeros(10)
        e[j] = dw
        up, dn = w0 + e, w0 - e
        fd = (np.asarray(f(up[:7], up[7:], level.p)) - np.asarray(f(dn[:7], dn[7:], level.p))).ravel() / (2 * dw)
        col = lin.A[:, j] if j < 7 else lin.B[:, j - 7]
        np.testing.assert_allclose(col, fd, rtol=0, atol=1e-6 * np.abs(fd).max(), err_msg=f"column {j}")
    assert np.abs(lin.A[1:, 0]).max() > 0  # exact altitude derivatives through the atmosphere
    eig = lin.eigenvalues()
    assert np.sum(eig.real > 1.0) == 1  # the unstable pitch/bending root remains
    fixed = build_model(atm_model.vehicle, freestream="fixed")
    with pytest.raises(ValueError, match="freestream"):
        linearize(fixed, level)


def test_python_control_export_keeps_names(level, atm_model):
    lin = linearize(atm_model, level)
    sys = lin.to_control()
    assert list(sys.state_labels) == list(lin.state_names)
    assert list(sys.input_labels) == ["delta", "A_D", "T0"]
    np.testing.assert_array_equal(sys.A, lin.A)
    np.testing.assert_allclose(np.sort_complex(sys.poles()), np.sort_complex(lin.eigenvalues()), rtol=1e-9)


@pytest.mark.parametrize(("params", "words"), [
    ({"k_lift": 0.9}, ["params['k_lift']", "unknown parameter", "mass, Iyy, x_cg, omega, zeta, m_bar, k_aero"]),
    ({"x_cg": 200.0}, ["params['x_cg'] = 200.0", "outside the allowed range (0, 150) ft"]),
    ({"x_cg": 2.0}, ["params['x_cg'] = 2.0", "with it the case's geometry.z_cg = 11.25 ft is outside"]),
    ({"k_aero": 0.0}, ["params['k_aero'] = 0.0", "positive finite"]),
    ({"k_thrust": float("nan")}, ["params['k_thrust']", "positive finite"]),
    ({"k_exhaust": "x"}, ["params['k_exhaust']", "positive finite"]),
])
def test_force_scales_are_passed_by_name(atm_model, params, words):
    from hsv_casadi.errors import InputError
    from hsv_casadi.trim import trim

    with pytest.raises(InputError) as info:
        trim(atm_model, FlightCondition.from_mach_altitude(8.0, 85000.0), params=params)
    assert info.value.argument == "params" and info.value.key == next(iter(params))
    for word in words:
        assert word in str(info.value)


def test_vehicle_parameters_by_name_trim_the_vehicle_rebuilt_with_them(atm_model, paper_vehicle, paper_model):
    """params={"x_cg": 88, "mass": 450} trims the case's graph at that p: the trim of the vehicle
    rebuilt with them, to round-off; its p says so, and linearising it uses them."""
    from hsv_casadi.parameters import vehicle_with

    c = FlightCondition.from_mach_altitude(8.0, 85000.0)
    given = {"x_cg": 88.0, "mass": 450.0}
    tp = trim(atm_model, c, params=given)
    other = build_model(vehicle_with(paper_vehicle, given))
    rebuilt = trim(other, c)
    assert tp.converged and rebuilt.converged
    np.testing.assert_allclose(tp.w, rebuilt.w, rtol=1e-9, atol=1e-12)
    assert [tp.p[atm_model.p_index(n)] for n in given] == list(given.values())
    assert not np.allclose(tp.w, trim(atm_model, c).w, rtol=1e-6, atol=0)
    np.testing.assert_allclose(linearize(atm_model, tp).A, linearize(other, rebuilt).A, rtol=1e-7, atol=1e-9)
    with pytest.raises(InputError, match=r"params\['P_inf'\]: the trim's freestream is its flight condition's"):
        trim(paper_model, FlightCondition.from_freestream(paper_vehicle.nominal.freestream), params={"P_inf": 500.0})


def test_force_scales_change_the_trim(atm_model):
    """A 10 % thrust shortfall needs more heat to balance the same drag."""
    c = FlightCondition.from_mach_altitude(8.0, 85000.0)
    nominal = trim(atm_model, c)
    weak = trim(atm_model, c, params={"k_thrust": 0.9})
    assert nominal.converged and weak.converged
    np.testing.assert_array_equal(weak.p, atm_model.default_p(force_scales=(1.0, 0.9, 1.0)))
    assert weak.T0 > nominal.T0
    # an equilibrium of f with k_thrust = 0.9 (residual recomputed from f) ...
    assert np.max(np.abs(conventions_residual(atm_model, weak))) <= RESIDUAL_TOLERANCE
    # ... and not with the full thrust: the same state accelerates by exactly 0.1 X_T / m (Eq. 64)
    full = np.asarray(atm_model.f(weak.x, weak.u, atm_model.default_p())).ravel()
    X_T = float(np.asarray(atm_model.outputs(weak.x, weak.u, atm_model.default_p())[5]).ravel()[0])
    assert X_T > 1e3
    m = atm_model.vehicle.mass.mass
    assert full[1] - weak.xdot[1] == pytest.approx(0.1 * X_T / m, rel=1e-9)
