"""The tracking controllers: one interface, four kinds, altitude and speed references, hard limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pytest

import hsv_casadi as hsv
from hsv_casadi import mpc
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
def setup(paper_vehicle):
    model = hsv.build_model(paper_vehicle, freestream="atmosphere")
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


@pytest.mark.parametrize("kind", ["lpv-mpc", "nmpc"])
def test_the_unconstrained_riccati_solution_is_the_qps_where_it_breaks_no_constraint(setup, kind):
    """The MPCs whose model changes every sample solve their QP's unconstrained problem by the
    Riccati recursion (hsv_casadi.mpc.riccati) and keep it where it breaks no constraint: there it
    equals the condensed QP's solution by the dense dual active set (to 1e-9 in the scaled inputs
    and states), and it is taken exactly where that solution has an empty working set; elsewhere the
    dense solver holds the constraints the unconstrained minimiser breaks."""
    model, tp, schedule = setup
    c = mpc.controller(kind, model, tp, schedule=schedule, settings=mpc.TrackingSettings(horizon=25))
    seen, solve = _recorded_qps(c, model, tp)
    assert len(seen) == 25
    riccati = c._riccati
    fast_steps = 0
    for args in seen:
        c._riccati = riccati
        fast = c._unconstrained(*args[:-1])
        c._riccati = None  # the condensed QP, as without the fast path
        U, X, _qp, res = solve(*args[:-1], None)
        assert (fast is None) == bool(res.active), res.active  # the fast path exactly where nothing is active
        assert res.max_violation <= 1e-6  # the dense solver holds them (G z recomputed at its solution)
        if fast is not None:
            fast_steps += 1
            assert fast[3].iterations == 0
            np.testing.assert_allclose(fast[0], U, rtol=0.0, atol=1e-9)
            np.testing.assert_allclose(fast[1], X, rtol=0.0, atol=1e-9)
    assert 0 < fast_steps < len(seen)  # 200 ft in 2 s: both paths are taken


def test_a_qp_without_a_solution_says_so_instead_of_returning_a_plan_that_breaks_it(setup):
    """Every margin of the nodes 0.05 short of its back-off at the current state, which the inputs
    cannot make up at node 0: the dense solver raises (the step would hold and say why) rather than
    return a plan whose rows are broken (it returned one broken by 0.13 before)."""
    model, tp, schedule = setup
    c = mpc.controller("lpv-mpc", model, tp, schedule=schedule, settings=mpc.TrackingSettings(horizon=25))
    seen, _ = _recorded_qps(c, model, tp)
    a0, A, B, d, Q, Q_N, a_t, u_t, c0, Cx, Cu, _ = seen[-1]
    squeezed = c0 - (c0 + np.einsum("kij,j->ki", Cx, a0[:7])) + c.settings.margin_backoff + 0.05
    c._riccati = None
    with pytest.raises(hsv.PhysicsError, match="no solution within its constraints"):
        c.solve_affine(a0, A, B, d, Q, Q_N, a_t, u_t, squeezed, Cx, Cu, None)
