"""The tracking controllers: one interface, four kinds, altitude and speed references, hard limits."""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pytest

import hsv_casadi as hsv
from hsv_casadi import mpc
from hsv_casadi.mpc.ocp import stage_function
from hsv_casadi.mpc.qp import DenseQP
from hsv_casadi.mpc.riccati import SLOTS, RiccatiQP
from hsv_casadi.mpc.tracking import flight_speed


@dataclass(frozen=True)
class _Point:
    x: np.ndarray
    u: np.ndarray
    A: np.ndarray
    B: np.ndarray
    margins: np.ndarray


class StandInSchedule:
    """The interface of hsv_casadi.schedule.Schedule (``at``, ``function``) from a few trims,
    interpolated linearly over Mach x altitude: for these tests only."""

    variables = ("mach", "altitude")

    def __init__(self, model, machs, altitudes):
        self.mach, self.altitude = np.asarray(machs, float), np.asarray(altitudes, float)
        rows = []
        for h in self.altitude:
            for m in self.mach:
                tp = hsv.trim(model, hsv.FlightCondition.from_mach_altitude(float(m), float(h)))
                hsv.require_converged(tp)
                lin = hsv.linearize(model, tp)
                g = np.asarray(model.constraints(tp.x, tp.u, tp.p)).ravel()
                rows.append(np.concatenate([tp.x, tp.u, np.ravel(lin.A, order="F"), np.ravel(lin.B, order="F"), g]))
        data = np.array(rows)  # Mach varies fastest, as casadi.interpolant wants
        s = ca.MX.sym("s", 2)
        v = ca.interpolant("schedule", "linear", [self.mach, self.altitude], data.T.ravel(order="F"))(s)
        inside = ca.logic_and(ca.logic_and(s[0] >= self.mach[0], s[0] <= self.mach[-1]),
                              ca.logic_and(s[1] >= self.altitude[0], s[1] <= self.altitude[-1]))
        self.function = ca.Function("schedule", [s], [v[:7], v[7:10], ca.reshape(v[10:59], 7, 7),
                                                      ca.reshape(v[59:80], 7, 3), v[80:], inside],
                                    ["s"], ["x_trim", "u_trim", "A", "B", "margins", "valid"])

    def at(self, mach, altitude):
        for name, value, grid in (("mach", mach, self.mach), ("altitude", altitude, self.altitude)):
            if not grid[0] <= value <= grid[-1]:
                raise hsv.InputError(f"{name} = {value:g} is outside the schedule's grid", argument=name)
        x, u, A, B, g, _ = (np.asarray(v, float) for v in self.function([mach, altitude]))
        return _Point(x.ravel(), u.ravel(), A, B, g.ravel())


@pytest.fixture(scope="module")
def setup(paper_atm_model):
    model = paper_atm_model  # the session's model (conftest.py): its trims and compiled tools shared
    tp = hsv.trim(model, hsv.FlightCondition.from_mach_altitude(8.0, 85e3))
    schedule = StandInSchedule(model, [7.9, 8.0, 8.1], [84e3, 85e3, 86e3])
    return model, tp, schedule


def _maneuver(tp, dh=200.0, dV=20.0, T=2.0):
    """Cosine-shaped references over T s, with their rates (fed forward)."""
    h0, V0 = tp.x[0], flight_speed(tp.x)

    def reference(t):
        r = min(max(t / T, 0.0), 1.0)
        s = 0.5 - 0.5 * math.cos(math.pi * r)
        ds = 0.5 * math.pi / T * math.sin(math.pi * r) if 0.0 < r < 1.0 else 0.0
        return {"h": h0 + dh * s, "V": V0 + dV * s, "h_dot": dh * ds, "V_dot": dV * ds}

    return reference


def test_stand_in_schedule_is_the_trim_at_its_nodes(setup):
    model, tp, schedule = setup
    pt = schedule.at(8.0, 85e3)
    assert np.allclose(pt.x, tp.x, rtol=1e-9, atol=1e-12) and np.allclose(pt.u, tp.u, rtol=1e-9)
    assert np.allclose(pt.A, hsv.linearize(model, tp).A, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("kind", mpc.controllers.KINDS)
def test_every_kind_holds_the_trim_and_has_the_interface(setup, kind):
    model, tp, schedule = setup
    c = mpc.controller(kind, model, tp, schedule=schedule, settings=mpc.TrackingSettings(horizon=20))
    assert isinstance(c, mpc.TrackingController) and c.name == kind and c.dt == 0.02
    for _ in range(3):
        step = c.step(tp.x)
    assert step.status == "ok" and step.solve_time > 0.0
    assert np.allclose(step.u, tp.u, rtol=1e-6, atol=1e-8 * np.abs(tp.u).max())


@pytest.mark.parametrize("kind", mpc.controllers.KINDS)
def test_every_kind_follows_a_climb_and_acceleration(setup, kind):
    """+20 ft and +2 ft/s over 6 s on the nonlinear plant with k_aero = 0.9 (controller nominal):
    the errors stay of the command's size while the tail-controlled vehicle starts the climb
    (its altitude first drops), then fall below 20 % (h) and 15 % (V) of it within 14 s more (the
    integrals take out the mismatch); the MPCs keep every validity margin >= 0."""
    model, tp, schedule = setup
    c = mpc.controller(kind, model, tp, schedule=schedule, settings=mpc.TrackingSettings(horizon=25))
    dh, dV = 20.0, 2.0
    reference = _maneuver(tp, dh, dV, T=6.0)
    run = mpc.closed_loop(model, c, tp.x, 20.0, params={"k_aero": 0.9}, reference=reference)
    h_ref = np.array([reference(t)["h"] for t in run.t])
    V_ref = np.array([reference(t)["V"] for t in run.t])
    e_h = run.state("h") - h_ref
    e_V = run.x[:, 1] / np.cos(run.x[:, 2]) - V_ref
    assert np.abs(e_h).max() < 1.25 * dh and np.abs(e_V).max() < 2.5 * dV, (kind, e_h.max(), e_V.max())
    assert np.abs(e_h[-25:]).max() < 0.2 * dh and np.abs(e_V[-25:]).max() < 0.15 * dV, (kind, e_h[-1], e_V[-1])
    if kind != "lqr":
        assert run.margins.min() >= 0.0
    lo = np.array([model.bounds[n][0] for n in hsv.CONTROLS])
    hi = np.array([model.bounds[n][1] for n in hsv.CONTROLS])
    tol = 1e-8 * np.array([model.variable_scales[n] for n in hsv.CONTROLS])  # the QP's tolerance, scaled
    assert np.all(run.u >= lo - tol) and np.all(run.u <= hi + tol)


def test_integral_action_removes_the_offset_of_a_plant_mismatch(setup):
    """At a constant reference the linear MPC on a plant with k_thrust = 1.1 ends on it: the
    integrals of the h and V errors, not the model, carry the vehicle there."""
    model, tp, _ = setup
    c = mpc.controller("mpc", model, tp, settings=mpc.TrackingSettings(horizon=25))
    run = mpc.closed_loop(model, c, tp.x, 20.0, params={"k_thrust": 1.1})
    V = run.x[:, 1] / np.cos(run.x[:, 2])
    assert abs(run.state("h")[-1] - tp.x[0]) < 2.0 and abs(V[-1] - flight_speed(tp.x)) < 0.2
    assert abs(V[-1] - flight_speed(tp.x)) < 0.5 * np.abs(V - flight_speed(tp.x)).max()


def test_bad_input_is_named(setup):
    model, tp, _ = setup
    with pytest.raises(hsv.InputError) as err:
        mpc.controller("pid", model, tp)  # type: ignore[arg-type]
    assert err.value.argument == "kind"
    with pytest.raises(hsv.InputError) as err:
        mpc.controller("lpv-mpc", model, tp)
    assert err.value.argument == "schedule"
    c = mpc.controller("mpc", model, tp, settings=mpc.TrackingSettings(horizon=5))
    with pytest.raises(hsv.InputError, match="'alpha' cannot be commanded") as err:
        c.step(tp.x, {"alpha": 0.02})
    assert err.value.argument == "reference"
    with pytest.raises(hsv.InputError) as err:
        mpc.TrackingSettings(Q={"h_integral": -1.0})
    assert err.value.argument == "Q"
    with pytest.raises(hsv.InputError) as err:
        mpc.controller("mpc", model, tp, settings=mpc.MPCSettings())  # type: ignore[arg-type]
    assert err.value.argument == "settings"


def test_references_are_completed_scaled_and_checked(setup):
    """A reference is completed (missing h, V: the trim's; rates 0; gamma the climb h_dot asks
    for, or the trim's) and scaled by the outputs' scales; a value that is not finite in any signal
    is refused by name, before anything is solved."""
    model, tp, _ = setup
    c = mpc.controller("mpc", model, tp, settings=mpc.TrackingSettings(horizon=5))
    h0, V0, g0 = c.y0
    ref_hat, full = c.reference_hat({"h": h0 + 100.0, "h_dot": 12.0})
    assert full == {"h": h0 + 100.0, "V": V0, "h_dot": 12.0, "V_dot": 0.0, "gamma": math.asin(12.0 / V0)}
    np.testing.assert_array_equal(ref_hat, (np.array([h0 + 100.0, V0, math.asin(12.0 / V0)]) - c.y0) / c.s_y)
    assert c.reference_hat(None)[1]["gamma"] == g0 and not c.reference_hat({})[0].any()
    for name in ("h", "V", "gamma", "h_dot", "V_dot"):
        for bad in (math.nan, math.inf, -math.inf):
            with pytest.raises(hsv.InputError, match="every value must be finite") as err:
                c.step(tp.x, {name: bad})
            assert err.value.argument == "reference"


def test_a_qp_without_solution_falls_back_on_the_plan_and_says_so(setup):
    """A QP stopped before it converges (one active-set iteration allowed, a 3 deg alpha
    perturbation): the step does not raise; it applies the trim's input without a plan, the
    next input of the last plan with one."""
    model, tp, _ = setup
    c = mpc.controller("mpc", model, tp, settings=mpc.TrackingSettings(horizon=10))
    x = np.array(tp.x)
    x[2] += math.radians(3.0)
    c.qp.max_iter = 1
    step = c.step(x)
    assert step.status != "ok" and "did not converge" in step.status
    assert np.array_equal(step.u, tp.u)
    c.reset()
    c.qp.max_iter = None
    plan = c.step(tp.x, {"h": tp.x[0] + 50.0})
    assert plan.status == "ok"
    c.qp.max_iter = 1
    step = c.step(x)
    assert "did not converge" in step.status
    assert np.array_equal(step.u, plan.predicted_u[1]) and np.array_equal(step.predicted_u[:-1], plan.predicted_u[1:])


@pytest.mark.parametrize("case", ["free", "constrained"])
def test_the_linear_mpcs_precomputed_maps_give_its_condensed_qp(setup, case):
    """The linear MPC computes its QP's gradient, bounds, unconstrained minimiser and predicted
    states by maps fixed at construction: they give the QP the general affine path condenses
    from the same model (the integrals' offset and the reference's rates as the model's d_k, the
    target moving at its rates), with the same solution: 1e-9 in the scaled inputs and states.
    Near the trim with a reference offset the unconstrained minimiser is the solution (one
    iteration); 3 deg of alpha away, rows are active."""
    from hsv_casadi.mpc.tracking import N_A, N_U, N_X, _margin_linearisation

    model, tp, _ = setup
    c = mpc.controller("mpc", model, tp, settings=mpc.TrackingSettings(horizon=15))
    N, dt = c.horizon, c.dt
    x = np.array(tp.x)
    if case == "free":
        x[0] += 5.0
        ref = {"h": tp.x[0] + 20.0, "V": flight_speed(tp.x) + 2.0, "h_dot": 5.0, "V_dot": 0.5}
    else:
        x[2] += math.radians(3.0)
        ref = {"h": tp.x[0] + 50.0}
    c.z = np.array([0.02, -0.01])
    ref_hat, full = c.reference_hat(ref)
    step = c._step(x, ref_hat, full)
    assert (step.iterations, step.active) == (1, 0) if case == "free" else step.active > 0
    # the same QP, assembled as the LPV MPC and the NMPC assemble theirs
    A, B = c.augment(c.A_trim, c.B_trim, c.C)
    Q, Q_N = c.weights(c.C), c.lqr(c.A_trim, c.B_trim, c.C)[1]
    x_t, u_t, xdot_t = c.target(full, ref_hat, x)
    # the target, from its definition: the rates and output errors it meets, by hand
    sc = c.scaling
    x_hat = sc.scale_x(x)
    y = np.array([x[0], x[1] / math.cos(x[2]), x[3] - x[2]])
    y_trim = np.array([tp.x[0], flight_speed(tp.x), tp.x[3] - tp.x[2]])
    s_y = np.array([sc.s_x[0], sc.s_x[1], sc.s_x[2]])
    rates = np.zeros(N_X)
    rates[0] = full["h_dot"] / sc.s_x[0]
    rates[1] = full["V_dot"] * math.cos(tp.x[2]) / sc.s_x[1]
    rhs = np.concatenate([rates, ref_hat - (y - y_trim) / s_y + c.C_trim @ x_hat])
    np.testing.assert_allclose(c.trim_target_rhs(full, ref_hat, x, x_hat), rhs, rtol=1e-12, atol=1e-12)
    # ... in least squares (the altitude rate is the flight-path angle's: rank n_x + 2 of n_x + 3 rows)
    Ac, Bc = sc.scale_linear(c.linear_model.A, c.linear_model.B)
    M = np.block([[Ac, Bc], [c.C_trim, np.zeros((3, N_U))]])
    r = M @ np.concatenate([x_t, u_t]) - rhs
    assert np.abs(r).max() <= 1e-3 * np.abs(rhs).max()
    assert np.abs(M.T @ r).max() <= 1e-10 * np.abs(M).max() * np.abs(rhs).max()
    w = c.output_rows(x)[1][:2] - ref_hat[:2]
    v = -c.reference_rates_hat(full)
    d = np.zeros((N, N_A))
    d[:, N_X:] = dt * (w[None, :] + dt * np.arange(N)[:, None] * v[None, :])
    a_t = np.zeros((N, N_A))
    a_t[:, :N_X] = x_t + dt * np.arange(1, N + 1)[:, None] * xdot_t
    c0, Cx, Cu = _margin_linearisation(c.margins_hat, c.p, np.zeros(N_X), np.zeros(N_U))
    nm = c0.size
    cq = c.condensed_qp(np.concatenate([c.scaling.scale_x(x), c.z]), np.broadcast_to(A, (N, N_A, N_A)),
                        np.broadcast_to(B, (N, N_A, N_U)), d, Q, Q_N, a_t, u_t, np.tile(c0, (N, 1)),
                        np.broadcast_to(Cx, (N, nm, N_X)), np.broadcast_to(Cu, (N, nm, N_U)))
    g, lo, hi = c.qp_data(c.theta(x, ref_hat, full))
    scale = np.abs(cq.g).max()
    np.testing.assert_allclose(g, cq.g, rtol=0.0, atol=1e-12 * scale)
    np.testing.assert_allclose(c.G, cq.G, rtol=0.0, atol=1e-12 * np.abs(cq.G).max())
    finite = np.isfinite(cq.ub)
    assert np.array_equal(np.isfinite(hi), finite)
    np.testing.assert_allclose(lo, cq.lb, rtol=0.0, atol=1e-12 * np.abs(cq.lb).max())
    np.testing.assert_allclose(hi[finite], cq.ub[finite], rtol=0.0, atol=1e-12 * np.abs(cq.ub[finite]).max())
    res = DenseQP(cq.H).solve(cq.g, cq.lb, cq.ub, G=cq.G, warm=False)
    assert bool(res.active) == (case == "constrained")
    np.testing.assert_allclose(c.scaling.scale_u(step.predicted_u.T).T, res.z.reshape(N, N_U), rtol=0.0, atol=1e-9)
    X = (cq.free + cq.Gam @ res.z)[:, :N_X]
    np.testing.assert_allclose(c.scaling.scale_x(step.predicted_x.T).T, X, rtol=0.0, atol=1e-9)


def test_old_controllers_report_ok(setup):
    model, tp, _ = setup
    assert mpc.ocp(model, tp, horizon=5, method="linear").step(tp.x).status == "ok"


@pytest.mark.parametrize("margin, control, moved", [("combustor_unchoked", "T0", +300.0),
                                                     ("diffuser_started", "A_D", None)])
def test_the_input_guard_restores_a_short_margin_exactly_and_no_further(setup, margin, control, moved):
    """An input that would choke the combustor (T0 too high) or unstart the diffuser (A_D too
    small) at the measured state comes back to 0.01 of that margin by the exact model, the
    other inputs untouched; an input inside every margin passes unchanged."""
    from hsv_casadi.mpc.tracking import GUARD_CUSHION

    model, tp, _ = setup
    c = mpc.controller("mpc", model, tp, settings=mpc.TrackingSettings(horizon=5))
    x, u = np.array(tp.x), np.array(tp.u)
    assert np.array_equal(c.guard(x, u)[0], u) and c.guard(x, u)[1] == []
    j, row = hsv.CONTROLS.index(control), model.constraint_names.index(margin)

    def exact(v):
        return float(np.asarray(model.constraints(x, v, tp.p)).ravel()[row])

    bad = u.copy()
    if moved is None:  # the diffuser: A_D below the unstart value (at Mach 8 below its bound, too)
        bad[j] = 0.5 * u[j]
        while exact(bad) >= 0.0:
            bad[j] *= 0.5
    else:  # the combustor: T0 above the choking value (at Mach 8 above its bound, too)
        while exact(bad) >= 0.0:
            bad[j] += moved
    out, names = c.guard(x, bad)
    assert names[0] == margin and set(names) <= {"diffuser_started", "combustor_unchoked"}
    assert GUARD_CUSHION <= exact(out) <= GUARD_CUSHION + 1e-5
    for other in names[1:]:  # restoring the diffuser can leave the combustor short: then T0 comes down,
        # to the cushion or, where even no heat leaves it short (M2 just above 1), to T0's bound
        assert other == "combustor_unchoked"
        assert exact_margin(model, x, out, tp.p, other) >= GUARD_CUSHION or out[2] == model.bounds["T0"][0]
    assert out[0] == bad[0]  # delta sets neither
    if names == [margin]:
        assert np.array_equal(np.delete(out, j), np.delete(bad, j))
    assert (out[j] < bad[j]) if moved is not None else (out[j] > bad[j])


def exact_margin(model, x, u, p, name):
    return float(np.asarray(model.constraints(x, u, p)).ravel()[model.constraint_names.index(name)])


def _recorded_qps(c, model, tp):
    """The arguments of every ``solve_affine`` of c over 0.5 s of a steep climb (200 ft in 2 s,
    k_aero = 0.9 in the plant), and the controller's own ``solve_affine``."""
    seen = []
    solve = c.solve_affine

    def recording(*args):
        seen.append(args)
        return solve(*args)

    c.solve_affine = recording
    mpc.closed_loop(model, c, tp.x, 0.5, params={"k_aero": 0.9}, reference=_maneuver(tp, 200.0, 20.0, T=2.0))
    return seen, solve


def _dense(c, solve, args, active=()):
    """``solve`` (solve_affine)'s QP condensed and solved by the dense dual active set, warm from ``active``."""
    riccati, c._riccati = c._riccati, None
    try:
        warm = DenseQP(np.eye(1))
        warm.active = tuple(active)
        return solve(*args[:-1], warm)
    finally:
        c._riccati = riccati


def test_the_nmpcs_stages_are_traced_once_per_case_trim_and_horizon(setup, paper_vehicle, monkeypatch):
    """A second NMPC on the same trim and horizon, on this model or on one built afresh from the
    case, takes the stages already traced (0.7 s each); another horizon traces its own."""
    model, tp, _ = setup
    traced: list[int] = []
    real = mpc.tracking.tracking_stages

    def counted(sc, margins_hat, dt, horizon):
        traced.append(horizon)
        return real(sc, margins_hat, dt, horizon)

    monkeypatch.setattr(mpc.tracking, "tracking_stages", counted)
    from hsv_casadi.model import shared

    monkeypatch.setattr(shared, "_GRAPHS", type(shared._GRAPHS)())  # none traced yet in this process
    fresh = hsv.build_model(paper_vehicle, freestream="atmosphere")
    settings = mpc.TrackingSettings(horizon=25)  # the horizons of the other tests: their C is compiled
    first = mpc.controller("nmpc", model, tp, settings=settings)
    again = mpc.controller("nmpc", fresh, tp, settings=settings)
    mpc.controller("nmpc", model, tp, settings=mpc.TrackingSettings(horizon=20))
    assert traced == [25, 20]
    x = np.asarray(tp.x) + np.array([0.0, 1.0, 0.002, 0.0, 0.001, 0.0, 0.0])
    assert np.array_equal(first.step(x).u, again.step(x).u)


def test_the_nmpcs_compiled_stages_are_the_rk4_stages_augmented(setup):
    """The NMPC's model over the horizon comes from one compiled call in the layout its QP takes
    (tracking_stages): node by node it is stage_function's RK4 step, Jacobians and margins (CasADi's
    virtual machine), augmented with the integrals' rows, d and c0 the offsets of the affine model
    about the guess: 1e-12 of each entry's scale, at a random guess off the trim."""
    model, tp, _ = setup
    c = mpc.controller("nmpc", model, tp, settings=mpc.TrackingSettings(horizon=25))
    N, nm = c.horizon, len(c.margin_names)
    rng = np.random.default_rng(3)
    xbar, ubar, e = rng.normal(0.0, 0.3, (N, 7)), rng.normal(0.0, 0.3, (N, 3)), rng.normal(0.0, 1e-3, (N, 2))
    C, _ = c.output_rows(np.asarray(tp.x))
    A, B, d, c0, Cx, Cu = c.stages(xbar.T, ubar.T, c.p, C[:2], e.T)
    stage = stage_function(c.scaling, c.margins_hat, c.dt)
    for k in range(N):
        A_k, B_k, xn, g, Gx, Gu = (np.asarray(v, float) for v in stage(xbar[k], ubar[k], c.p))
        Aa, Ba = c.augment(A_k, B_k, C)
        expected = (Aa, Ba, np.concatenate([xn.ravel() - A_k @ xbar[k] - B_k @ ubar[k], e[k]]),
                    g.ravel() - Gx @ xbar[k] - Gu @ ubar[k], Gx, Gu)
        got = (A.reshape(N, 9, 9)[k], B.reshape(N, 9, 3)[k], d.reshape(N, 9)[k], c0.reshape(N, nm)[k],
               Cx.reshape(N, nm, 7)[k], Cu.reshape(N, nm, 3)[k])
        for name, value, want in zip(("A", "B", "d", "c0", "C_x", "C_u"), got, expected, strict=True):
            np.testing.assert_allclose(value, want, rtol=0.0, atol=1e-12 * max(1.0, np.abs(want).max()),
                                       err_msg=f"node {k}: {name}")


@pytest.mark.parametrize("kind", ["lpv-mpc", "nmpc"])
def test_the_riccati_qp_is_the_condensed_qp(setup, kind):
    """The MPCs whose model changes every sample solve their QP by the dual active set on the
    Riccati recursion, each working set held as equalities of the stages
    (hsv_casadi.mpc.riccati.RiccatiQP): on the QPs of a steep climb, with and without active rows,
    from a cold start and warm from the last working set, it has the dense condensed QP's working
    set and solution: 1e-7 in the scaled inputs and states (1e-9 where nothing is active; where rows
    are nearly dependent, a margin only A_D sets and A_D's bound on one node, both solvers'
    regularisation of 1e-12 moves the solution by up to about 1e-8)."""
    model, tp, schedule = setup
    c = mpc.controller(kind, model, tp, schedule=schedule, settings=mpc.TrackingSettings(horizon=25))
    seen, solve = _recorded_qps(c, model, tp)
    assert len(seen) == 25
    constrained = free = condensed = 0
    last: tuple[int, ...] = ()
    rq = c._riccati
    for args in seen:
        U, X, _, res = _dense(c, solve, args)
        assert res.max_violation <= 1e-6  # the dense solver holds them (G z recomputed at its solution)
        crowded = res.active and np.bincount(rq.stage[np.abs(res.active) - 1]).max() > SLOTS
        for warm in ((), last):
            rq.active = warm
            U1, X1, qp1, res1 = solve(*args[:-1], rq)
            # the Riccati QP, or the condensed one where a working set on the way crowds a node (the
            # NMPC's last QPs: delta's and A_D's bounds, the combustor's and the plume's margins)
            assert isinstance(qp1, DenseQP if crowded else (RiccatiQP, DenseQP))
            condensed += isinstance(qp1, DenseQP)
            assert sorted(res1.active) == sorted(res.active)
            tol = 1e-7 if res.active else 1e-9
            np.testing.assert_allclose(U1, U, rtol=0.0, atol=tol)
            np.testing.assert_allclose(X1, X, rtol=0.0, atol=tol)
            constrained += bool(res.active) and isinstance(qp1, RiccatiQP)
            free += not res.active and isinstance(qp1, RiccatiQP)
        last = res.active
    # 200 ft in 2 s: active rows and none, on the Riccati path; the LPV MPC's QPs all on it
    assert constrained >= 20 and free >= 8 and (condensed == 0 if kind == "lpv-mpc" else condensed <= 20)


@pytest.mark.parametrize("tightened", ["alpha", "T0"])
def test_the_riccati_qp_holds_state_and_input_bounds_as_the_condensed_qp(setup, tightened):
    """A state bound (held on the node before through the model) and an input bound in the working
    set: alpha's upper bound, or T0's, moved to just below the climb's own; the Riccati QP's
    solution is the condensed QP's (1e-6: alpha's row on the last node is held through delta's
    small effect on it in one sample, the least well conditioned row there is)."""
    model, tp, schedule = setup
    c = mpc.controller("lpv-mpc", model, tp, schedule=schedule, settings=mpc.TrackingSettings(horizon=25))
    seen, solve = _recorded_qps(c, model, tp)
    args = seen[-1]
    U, X, _, _ = _dense(c, solve, args)
    N, nm = c.horizon, len(c.margin_names)
    if tightened == "alpha":
        j = c.bounded_state_indices.index(mpc.tracking.STATES.index("alpha"))
        c.x_hi = c.x_hi.copy()
        c.x_hi[j] = float(np.max(X[1:, mpc.tracking.STATES.index("alpha")])) - 0.02
    else:
        c.u_hi = c.u_hi.copy()
        c.u_hi[2] = float(np.max(U[:, 2])) - 0.02
    c._riccati = c.riccati_qp()
    U2, X2, _, res2 = _dense(c, solve, args)
    states = [a for a in res2.active if N * nm <= abs(a) - 1 < N * (nm + len(c.x_lo))]
    assert bool(states) == (tightened == "alpha")
    assert len(res2.active) >= 3
    U1, X1, qp1, res1 = solve(*args[:-1], None)
    assert isinstance(qp1, RiccatiQP) and sorted(res1.active) == sorted(res2.active)
    np.testing.assert_allclose(U1, U2, rtol=0.0, atol=1e-6)
    np.testing.assert_allclose(X1, X2, rtol=0.0, atol=1e-6)


def test_a_working_set_of_several_state_rows_has_the_condensed_qps_multipliers(setup):
    """The working set of the climb's last QP with the bounds of alpha and q held on several nodes
    (each through the model on the node before) and T0's: the QP the stages solve has the
    multipliers of the condensed QP's for the same working set (1e-6 relative), its rows on their
    bounds (1e-7), whatever the set's optimality."""
    model, tp, schedule = setup
    c = mpc.controller("lpv-mpc", model, tp, schedule=schedule, settings=mpc.TrackingSettings(horizon=25))
    seen, solve = _recorded_qps(c, model, tp)
    args = seen[-1]
    N, nm, ns = c.horizon, len(c.margin_names), len(c.bounded_state_indices)
    _, X, _, _ = _dense(c, solve, args)
    ia, iq = (mpc.tracking.STATES.index(n) for n in ("alpha", "q"))
    c.x_hi, c.x_lo = c.x_hi.copy(), c.x_lo.copy()
    c.x_hi[c.bounded_state_indices.index(ia)] = float(X[8, ia])  # alpha's upper bound
    c.x_lo[c.bounded_state_indices.index(iq)] = float(X[15, iq]) - 1.0  # q's lower bound
    signed = [N * nm + (k - 1) * ns + c.bounded_state_indices.index(ia) + 1 for k in (9, 12, 20)]
    signed += [-(N * nm + (k - 1) * ns + c.bounded_state_indices.index(iq) + 1) for k in (5, 16)]
    signed += [N * (nm + ns) + 3 * 10 + 2 + 1]  # T0's upper bound on node 10
    rq = c.riccati_qp()
    rq.load(*c.riccati_inputs(*args[:-1]))  # the stages of this QP
    lam = rq._multipliers(signed)
    rq._check_held(signed, rq._rows_at(signed, lam))
    cq = c.condensed_qp(*args[:-1])
    dense = DenseQP(cq.H)
    with contextlib.suppress(hsv.PhysicsError):  # its unconstrained minimiser and bounds, solved or not
        dense.solve(cq.g, cq.lb, cq.ub, G=cq.G)
    np.testing.assert_allclose(lam, dense._multipliers(signed), rtol=1e-6, atol=1e-9)


def test_a_working_set_the_riccati_recursion_cannot_hold_goes_to_the_condensed_qp(setup):
    """More active rows on one node than it holds (SLOTS, one per input): the recursion says so
    (LinAlgError) and the step condenses its QP and solves it densely. The NMPC's last QP of the
    steep climb (without a schedule: its targets about the design trim) passes through a working
    set with four on a node on its way from a cold start (delta's and A_D's bounds, the
    combustor's and the plume's margins), though its solution has three at most."""
    model, tp, _ = setup
    c = mpc.controller("nmpc", model, tp, settings=mpc.TrackingSettings(horizon=25))
    seen, solve = _recorded_qps(c, model, tp)
    args = seen[-1]
    U, X, _, res = _dense(c, solve, args)
    rq = c._riccati
    assert np.bincount(rq.stage[np.abs(res.active) - 1]).max() == SLOTS
    rq.active = ()
    U1, X1, qp1, res1 = solve(*args[:-1], rq)
    assert isinstance(qp1, DenseQP) and sorted(res1.active) == sorted(res.active)
    np.testing.assert_allclose(U1, U, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(X1, X, rtol=0.0, atol=1e-9)
    assert len(c.margin_names) > SLOTS
    four = [-(j + 1) for j in range(SLOTS + 1)]  # margins 0..SLOTS on node 0
    with pytest.raises(np.linalg.LinAlgError, match=f"more than {SLOTS} rows of the working set on one node"):
        rq._multipliers(four)
    # after a dense QP whose working set crowds a node, the next goes dense without trying the stages
    assert rq.crowded(tuple(four)) and not rq.crowded(res.active)
    tried = []
    rq_solve, rq.solve = rq.solve, lambda *a, **k: tried.append(1) or rq_solve(*a, **k)
    last = DenseQP(np.eye(1))
    last.active = tuple(four)
    U2, _, qp2, _ = solve(*args[:-1], last)
    assert not tried and isinstance(qp2, DenseQP)
    np.testing.assert_allclose(U2, U, rtol=0.0, atol=1e-9)
    solve(*args[:-1], qp2)  # its working set fits the stages again: they are tried
    assert tried


def test_rows_dependent_on_their_node_only_go_to_the_condensed_qp(setup):
    """A margin that only A_D sets on node 3 (but that the state there moves too) with A_D's bound
    on that node: dependent in u_3, though earlier inputs can hold both. The stages cannot (their
    regularised system holds a compromise); the recursion says so (LinAlgError, a held row off its
    bound) instead of returning it, and the step goes to the condensed QP."""
    model, tp, schedule = setup
    c = mpc.controller("lpv-mpc", model, tp, schedule=schedule, settings=mpc.TrackingSettings(horizon=25))
    seen, _ = _recorded_qps(c, model, tp)
    a0, A, B, d, Q, Q_N, a_t, u_t, c0, Cx, Cu, _ = seen[-1]
    Cu = Cu.copy()
    Cu[3, 0] = [0.0, 1.0, 0.0]
    rq = c._riccati
    nm, n_states = len(c.margin_names), len(c.bounded_state_indices)
    input_row = c.horizon * (nm + n_states) + 3 * 3 + 1  # A_D on node 3
    pair = [-(3 * nm + 1), -(input_row + 1)]
    rq.load(*c.riccati_inputs(a0, A, B, d, Q, Q_N, a_t, u_t, c0, Cx, Cu))  # the stages of this QP
    rq._multipliers(pair)  # the pair's QP on the stages
    with pytest.raises(np.linalg.LinAlgError, match="hold the working set's rows only to"):
        rq._check_held(pair, rq._rows_at(pair, np.zeros(2)))


@pytest.mark.parametrize("solver", ["riccati", "dense"])
def test_a_qp_without_a_solution_says_so_instead_of_returning_a_plan_that_breaks_it(setup, solver):
    """Every margin of the nodes 0.05 short of its back-off at the current state, which the inputs
    cannot make up at node 0: the Riccati and the dense solver raise (the step would hold and say
    why) rather than return a plan whose rows are broken (the dense one returned one broken by
    0.13 before)."""
    model, tp, schedule = setup
    c = mpc.controller("lpv-mpc", model, tp, schedule=schedule, settings=mpc.TrackingSettings(horizon=25))
    seen, _ = _recorded_qps(c, model, tp)
    a0, A, B, d, Q, Q_N, a_t, u_t, c0, Cx, Cu, _ = seen[-1]
    squeezed = c0 - (c0 + np.einsum("kij,j->ki", Cx, a0[:7])) + c.settings.margin_backoff + 0.05
    if solver == "riccati":  # no plan from the stages either: no solution, or a working set they cannot hold
        with pytest.raises((hsv.PhysicsError, np.linalg.LinAlgError), match=r"no solution|singular|hold"):
            c._riccati.solve(*c.riccati_inputs(a0, A, B, d, Q, Q_N, a_t, u_t, squeezed, Cx, Cu))
    else:
        c._riccati = None
    with pytest.raises(hsv.PhysicsError, match="no solution within its constraints"):  # the condensed QP too
        c.solve_affine(a0, A, B, d, Q, Q_N, a_t, u_t, squeezed, Cx, Cu, None)


def test_a_qp_of_a_state_that_is_not_finite_says_so(setup):
    """A NaN in the measured state (a plant that left the model's domain): the step holds and says
    why (PhysicsError, "not finite") instead of a NumPy error or a plan of NaNs."""
    model, tp, schedule = setup
    c = mpc.controller("lpv-mpc", model, tp, schedule=schedule, settings=mpc.TrackingSettings(horizon=25))
    seen, solve = _recorded_qps(c, model, tp)
    a0, *rest = seen[-1]
    bad = a0.copy()
    bad[2] = np.nan
    with pytest.raises(hsv.PhysicsError, match="state is not finite"):
        solve(bad, *rest)
    # an infinite entry of the model, and of the margins (the one sum checked first, then each part)
    A, B, d, Q, Q_N, a_t, u_t, c0, Cx, Cu, qp = rest
    A_inf = np.array(A)
    A_inf[3, 1, 2] = np.inf
    with pytest.raises(hsv.PhysicsError, match="model is not finite"):
        solve(a0, A_inf, B, d, Q, Q_N, a_t, u_t, c0, Cx, Cu, qp)
    Cu_inf = np.array(Cu)
    Cu_inf[0, 0, 0] = -np.inf
    with pytest.raises(hsv.PhysicsError, match="margins is not finite"):
        solve(a0, A, B, d, Q, Q_N, a_t, u_t, c0, Cx, Cu_inf, qp)
