"""The MPC API: forms for the tools, outputs, scaling, the QP solver and the controllers."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.linalg import solve_discrete_are

import hsv_casadi as hsv
from hsv_casadi import mpc
from hsv_casadi.mpc.discretize import RK4_STABILITY
from hsv_casadi.mpc.qp import DenseQP


@pytest.fixture(scope="module")
def setup(paper_atm_model):
    model = paper_atm_model  # the session's model (conftest.py): its trims and compiled tools shared
    tp = hsv.trim(model, hsv.FlightCondition.from_mach_altitude(8.0, 85e3))
    return model, tp


def _perturbed(tp, d_alpha=0.01, d_q=0.02):
    x = np.array(tp.x)
    x[2] += d_alpha
    x[4] += d_q
    return x


def test_acados_fields_are_the_model(setup):
    model, tp = setup
    a = mpc.acados_model(model)
    assert set(a.as_dict()) == {"name", "x", "u", "p", "xdot", "f_expl_expr", "f_impl_expr", "con_h_expr"}
    x = _perturbed(tp)
    fe = ca.Function("fe", [a.x, a.u, a.p], [a.f_expl_expr, a.con_h_expr])
    fi = ca.Function("fi", [a.xdot, a.x, a.u, a.p], [a.f_impl_expr])
    xdot, h = (np.asarray(v).ravel() for v in fe(x, tp.u, tp.p))
    assert np.array_equal(xdot, np.asarray(model.f(x, tp.u, tp.p)).ravel())
    assert np.array_equal(h, np.asarray(model.constraints(x, tp.u, tp.p)).ravel())
    assert np.all(np.asarray(fi(xdot, x, tp.u, tp.p)) == 0.0)
    assert a.state_names == hsv.STATES and a.constraint_names == model.constraint_names
    assert [a.x[i].name() for i in range(7)] == list(hsv.STATES)


def test_dompc_model_has_our_rhs(setup):
    model, tp = setup
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # do-mpc: its optional PyTorch part; casadi's numpy-mode notice
        pytest.importorskip("do_mpc")
        m = mpc.dompc_model(model)
    x = _perturbed(tp)
    rhs = ca.Function("rhs", [m.x, m.u], [m._rhs])  # do-mpc keeps the stacked rhs here
    got = np.asarray(rhs(x, tp.u)).ravel()
    assert np.allclose(got, np.asarray(model.f(x, tp.u, tp.p)).ravel(), rtol=1e-14, atol=0)
    assert list(m.x.keys())[:7] == list(hsv.STATES)


def test_rhs_function_is_f_for_opti(setup):
    model, tp = setup
    opti = ca.Opti()
    X = opti.variable(7, 2)
    f = mpc.rhs_function(model)
    opti.subject_to(X[:, 1] == X[:, 0] + 0.01 * f(X[:, 0], tp.u, tp.p))
    assert f is model.f


def test_outputs(setup):
    model, tp = setup
    fns = mpc.output_functions(model)
    assert set(fns) == set(mpc.OUTPUT_UNITS)
    x = _perturbed(tp)
    u, p = tp.u, tp.p
    assert float(fns["alpha"](x, u, p)) == x[2] and float(fns["q"](x, u, p)) == x[4]
    out = model.outputs(x=x, u=u, p=p)
    assert float(fns["mach"](x, u, p)) == float(out["mach"])
    assert float(fns["thrust"](x, u, p)) == float(out["thrust_lbf_per_ft"])
    assert float(fns["dynamic_pressure"](x, u, p)) == float(out["q_inf"])
    assert np.array_equal(np.asarray(fns["margins"](x, u, p)), np.asarray(model.constraints(x, u, p)))
    # level flight: the body-normal load factor is cos(theta); a station ahead adds q_dot x_s / g
    n0 = float(fns["load_factor"](tp.x, u, p))
    assert n0 == pytest.approx(math.cos(tp.x[3]), rel=1e-9)
    q_dot = float(model.f(x, u, p)[4])
    n_nose = float(mpc.output_functions(model, station_ft=60.0)["load_factor"](x, u, p))
    assert n_nose - float(fns["load_factor"](x, u, p)) == pytest.approx(q_dot * 60.0 / 32.2, rel=1e-9)
    y = mpc.output_function(model)
    assert y.size1_out(0) == 6 + len(model.constraint_names)
    with pytest.raises(hsv.InputError, match="unknown output"):
        mpc.output_function(model, ("alpha", "lift"))


def test_scaling(setup):
    model, tp = setup
    sc = mpc.scaling(model, tp.x, tp.u)
    x = _perturbed(tp)
    xh, uh = sc.scale_x(x), sc.scale_u(tp.u * 1.01)
    assert np.allclose(sc.unscale_x(xh), x, rtol=1e-15) and np.allclose(sc.unscale_u(uh), tp.u * 1.01)
    got = np.asarray(sc.f_hat(xh, uh, tp.p)).ravel() * sc.s_x
    ref = np.asarray(model.f(x, tp.u * 1.01, tp.p)).ravel()
    assert np.allclose(got, ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))
    lin = hsv.linearize(model, tp)
    A_hat, _ = sc.scale_linear(lin.A, lin.B)
    # the unscaled A mixes ft, ft/s, rad and R: its condition number drops by more than 1e5
    assert np.linalg.cond(A_hat) < 1e-5 * np.linalg.cond(lin.A)
    with pytest.raises(hsv.InputError):
        mpc.scaling(model, tp.x[:3], tp.u)


def test_a_finished_step_shares_its_plan_and_copies_its_new_input():
    """MPCStep.finished: the wall time, and the input and status where given, set on a new step;
    the plan's read-only arrays shared, the new input a read-only copy, the step itself unchanged."""
    plan_x, plan_u = np.ones((3, 7)), np.full((2, 3), 2.0)
    step = mpc.MPCStep(np.array([0.1, 0.2, 2000.0]), 0.0, 3, 1, plan_x, plan_u)
    u = np.array([0.1, 0.2, 1900.0])
    done = step.finished(1.5e-4, u=u, status="ok; guarded: combustor_unchoked")
    u[2] = 0.0
    assert done.u.tolist() == [0.1, 0.2, 1900.0] and not done.u.flags.writeable
    assert done.predicted_x is step.predicted_x and done.predicted_u is step.predicted_u
    assert (done.solve_time, done.status, done.iterations, done.active) == (1.5e-4, "ok; guarded: combustor_unchoked",
                                                                           3, 1)
    assert step.solve_time == 0.0 and step.status == "ok" and step.u.tolist() == [0.1, 0.2, 2000.0]
    timed = step.finished(2e-4)
    assert timed.u is step.u and timed.status == "ok" and timed.solve_time == 2e-4
    with pytest.raises(AttributeError):
        done.u = u  # frozen like every step


def test_an_owning_step_freezes_the_arrays_it_is_handed_without_copying():
    """MPCStep.owning: the caller's fresh arrays become the step's, read-only where they are;
    anything but float64 is refused (``__init__`` would have converted it)."""
    u, plan_x, plan_u = np.array([0.1, 0.2, 2000.0]), np.ones((3, 7)), np.full((2, 3), 2.0)
    step = mpc.MPCStep.owning(u, 4, 2, plan_x, plan_u)
    assert step.u is u and step.predicted_x is plan_x and step.predicted_u is plan_u
    assert not (u.flags.writeable or plan_x.flags.writeable or plan_u.flags.writeable)
    assert (step.solve_time, step.iterations, step.active, step.status) == (0.0, 4, 2, "ok")
    assert step.finished(1e-4).solve_time == 1e-4
    with pytest.raises(TypeError, match="predicted_u is int64"):
        mpc.MPCStep.owning(np.zeros(3), 1, 0, np.ones((3, 7)), np.ones((2, 3), dtype=np.int64))


def test_dense_qp_matches_qpoases():
    rng = np.random.default_rng(3)
    for _ in range(20):
        n, m = int(rng.integers(2, 30)), int(rng.integers(1, 40))
        M = rng.standard_normal((n, n))
        H = M @ M.T + 0.1 * np.eye(n)
        G = np.vstack([np.eye(n), rng.standard_normal((m, n))])
        g = 3 * rng.standard_normal(n)
        lb, ub = -rng.random(n + m), rng.random(n + m)
        lb[rng.random(n + m) < 0.3] = -np.inf
        res = DenseQP(H, G).solve(g, lb, ub)
        S = ca.conic("S", "qpoases", {"h": ca.DM(H).sparsity(), "a": ca.DM(G).sparsity()}, {"printLevel": "none"})
        ref = np.asarray(S(h=H, g=g, a=G, lba=lb, uba=ub)["x"]).ravel()

        def cost(z, H=H, g=g):
            return 0.5 * z @ H @ z + g @ z

        assert cost(res.z) == pytest.approx(cost(ref), rel=1e-7, abs=1e-9)
        assert res.max_violation <= 1e-8


def test_linear_mpc_without_active_constraints_is_the_lqr(setup):
    """With the Riccati cost-to-go on the last node, the unconstrained finite-horizon MPC is the LQR."""
    model, tp = setup
    c = mpc.ocp(model, tp, horizon=50, dt=0.02, method="linear")
    x = _perturbed(tp, 1e-4, 1e-4)
    step = c.step(x)
    assert step.active == 0
    A, B, Q, R = c.A_trim, c.B_trim, c.Q, c.R
    P = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    u_lqr = c.scaling.unscale_u(-K @ np.append(c.scaling.scale_x(x), 0.0))
    assert np.allclose(step.u, u_lqr, rtol=1e-8, atol=1e-10)
    assert step.predicted_x.shape == (51, 7) and step.predicted_u.shape == (50, 3)
    assert np.allclose(step.predicted_x[0], x)


def test_controllers_hold_the_trim(setup):
    model, tp = setup
    for method in ("linear", "rti"):
        c = mpc.ocp(model, tp, horizon=20, dt=0.02, method=method)
        for _ in range(3):
            u = c.step(tp.x).u
        assert np.allclose(u, tp.u, rtol=1e-9, atol=1e-9), method


def test_rti_agrees_with_linear_mpc_for_small_perturbations(setup):
    model, tp = setup
    x = _perturbed(tp, 1e-5, 0.0)
    u_lin = mpc.ocp(model, tp, horizon=50, dt=0.02, method="linear").step(x).u
    u_rti = mpc.ocp(model, tp, horizon=50, dt=0.02, method="rti").step(x).u
    du_lin, du_rti = u_lin - tp.u, u_rti - tp.u
    # RK4 against the exact zero-order hold, and the nonlinearity: 1e-3 of the correction
    assert np.allclose(du_rti, du_lin, rtol=0, atol=1e-3 * np.max(np.abs(du_lin / c_scale(model))) * c_scale(model))


def c_scale(model):
    return np.array([model.variable_scales[n] for n in hsv.CONTROLS])


def test_ipopt_fallback_stabilises(setup):
    model, tp = setup
    # a 5-sample horizon (the error falls to 0.20 of its start in 1 s at horizons 3, 5 and 10; each
    # sample is one IPOPT solve, whose time grows with the horizon: 1.4, 2.2 and 3.8 s)
    c = mpc.ocp(model, tp, horizon=5, dt=0.02, method="ipopt")
    tr = mpc.closed_loop(model, c, _perturbed(tp, math.radians(0.5), 0.0), 1.0)
    err = np.abs(tr.state("alpha") - tp.alpha)
    assert err[-1] < 0.3 * err[0]  # slower than the 50-sample RTI, but stable
    assert tr.margins.min() >= 0.0


def test_open_loop_diverges(setup):
    model, tp = setup
    tr = mpc.open_loop(model, _perturbed(tp, math.radians(1.0), 0.0), tp.u, 2.0, 0.02)
    assert np.abs(tr.state("alpha")[-1] - tp.alpha) > 10 * math.radians(1.0)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(horizon=st.one_of(st.integers(max_value=0), st.floats(allow_nan=True), st.just("50")),
       dt=st.one_of(st.floats(max_value=0.0), st.just(math.inf), st.just(math.nan)))
def test_ocp_refuses_bad_horizon_or_dt(setup, horizon, dt):
    model, tp = setup
    with pytest.raises(hsv.InputError):
        mpc.ocp(model, tp, horizon=horizon, dt=0.02, method="linear")
    with pytest.raises(hsv.InputError):
        mpc.ocp(model, tp, horizon=10, dt=dt, method="linear")


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.text(min_size=1, max_size=8).filter(lambda s: s not in (*hsv.STATES, "alpha_integral")),
       weight=st.one_of(st.floats(max_value=-1e-300), st.just(math.nan), st.just(math.inf)))
def test_ocp_refuses_bad_weights(setup, name, weight):
    model, tp = setup
    with pytest.raises(hsv.InputError, match="Q"):
        mpc.ocp(model, tp, horizon=5, Q={name: 1.0}, method="linear")
    with pytest.raises(hsv.InputError, match="Q"):
        mpc.ocp(model, tp, horizon=5, Q={"alpha": weight}, method="linear")
    with pytest.raises(hsv.InputError, match="R"):
        mpc.ocp(model, tp, horizon=5, R={"delta": 0.0}, method="linear")


def test_ocp_refuses_unknown_constraints_method_and_reference(setup):
    model, tp = setup
    with pytest.raises(hsv.InputError, match="constraints"):
        mpc.ocp(model, tp, horizon=5, constraints=("choked",), method="linear")
    with pytest.raises(hsv.InputError, match="method"):
        mpc.ocp(model, tp, horizon=5, method="sqp")  # type: ignore[arg-type]
    c = mpc.ocp(model, tp, horizon=5, method="linear")
    with pytest.raises(hsv.InputError, match="reference"):
        c.step(tp.x, {"q": 0.1})


def test_docs_mpc_example_runs():
    """The Python block of docs/mpc.md runs as written and settles within 0.05 deg of the command (docs/mpc.md)."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "mpc.md").read_text()
    block = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    assert len(block.strip().splitlines()) <= 10
    scope: dict = {}
    exec(compile(block.replace("print(", "_result = ("), "docs/mpc.md", "exec"), scope)
    err_deg, min_margin, median_s = scope["_result"]
    assert abs(err_deg) < 0.05 and min_margin >= 0.0 and median_s > 0.0


def test_settings_object_or_fields_by_name(setup):
    model, tp = setup
    s = mpc.MPCSettings(horizon=20, Q={"alpha": 50.0})
    x = _perturbed(tp)
    by_object = mpc.ocp(model, tp, s, method="linear")
    by_name = mpc.ocp(model, tp, horizon=20, Q={"alpha": 50.0}, method="linear")
    assert by_object.settings == by_name.settings == s and s.Q["alpha"] == 50.0 and s.Q["q"] == 1.0
    assert np.array_equal(by_object.step(x).u, by_name.step(x).u)
    # "margins" stands for every validity margin of the model, in its order
    assert by_object.constraint_names == (*model.constraint_names, "alpha", "q", "eta", "eta_dot")
    assert by_object.margin_names == model.constraint_names
    with pytest.raises(hsv.InputError, match="horizn") as err:
        mpc.ocp(model, tp, horizn=5, method="linear")
    assert err.value.argument == "horizn"
    with pytest.raises(hsv.InputError, match="ipopt_options"):
        mpc.ocp(model, tp, s, method="linear", ipopt_options={"ipopt.max_iter": 5})
    with pytest.raises(hsv.InputError, match="constraints") as err:
        mpc.MPCSettings(constraints="margins")  # type: ignore[arg-type]
    assert err.value.argument == "constraints"


def test_a_closed_loop_holds_blas_at_one_thread_once_for_all_its_steps(setup, monkeypatch):
    """closed_loop takes the BLAS hold once around its samples (each step's own hold nests in it
    and sets nothing): the libraries' thread count is set twice per library for the run (one
    thread, then the count back), not twice per step."""
    pytest.importorskip("threadpoolctl")
    from hsv_casadi.mpc import blas

    hold = blas.single_threaded_blas()
    if not isinstance(hold, blas._OneBLASThread):
        pytest.skip("no BLAS library found by threadpoolctl")
    model, tp = setup
    c = mpc.ocp(model, tp, horizon=10, method="linear")
    calls: list[int] = []
    for lib in hold._libraries:
        monkeypatch.setattr(lib, "set_num_threads", lambda n, set_=lib.set_num_threads: calls.append(n) or set_(n))
    run = mpc.closed_loop(model, c, _perturbed(tp), 0.1)
    assert len(run.solve_times) == 5
    assert calls[:len(hold._libraries)] == [1] * len(hold._libraries) and len(calls) == 2 * len(hold._libraries)


def test_plant_parameters_by_name(setup, paper_vehicle):
    model, tp = setup
    c = mpc.ocp(model, tp, horizon=10, method="linear")
    x = _perturbed(tp)
    run = mpc.closed_loop(model, c, x, 0.1, params={"k_aero": 0.9})
    case = dict(zip(model.p_names[:-3], model.default_p()[:-3], strict=True))
    assert run.params == {**case, "k_aero": 0.9, "k_thrust": 1.0, "k_exhaust": 1.0} and run.p_names == model.p_names
    c.reset()
    nominal = mpc.closed_loop(model, c, x, 0.1)
    assert nominal.params == {**case, "k_aero": 1.0, "k_thrust": 1.0, "k_exhaust": 1.0}
    assert not np.allclose(run.x[-1], nominal.x[-1], rtol=1e-9, atol=0)
    ol = mpc.open_loop(model, x, tp.u, 0.1, 0.02, params={"k_thrust": 1.1})
    p = model.default_p(force_scales=(1.0, 1.1, 1.0))
    F = mpc.discretize(model, 0.005, substeps=1).F
    x_ref = np.asarray(x, dtype=float)
    for _ in range(4):
        x_ref = np.asarray(F(x_ref, tp.u, p)).ravel()
    assert np.allclose(ol.x[1], x_ref, rtol=1e-12, atol=0)
    fixed = hsv.build_model(paper_vehicle, freestream="fixed")
    pv = mpc.parameter_vector(fixed, {"P_inf": 500.0, "k_exhaust": 0.8})
    given = [fixed.p_names.index("P_inf"), fixed.p_names.index("k_exhaust")]
    assert list(pv[given]) == [500.0, 0.8]
    assert np.array_equal(np.delete(pv, given), np.delete(fixed.default_p(), given))
    for bad in ({"k_aero": 0.0}, {"k_aero": math.nan}, {"k_aero": "0.9"}, {"P_inf": 500.0}, {"Iyy": -1e6},
                {"x_cg": 151.0}, {"zeta": math.inf}):
        with pytest.raises(hsv.InputError, match=re.escape(f"params[{next(iter(bad))!r}]")) as err:
            mpc.closed_loop(model, c, x, 0.1, params=bad)  # type: ignore[arg-type]
        assert err.value.argument == "params"


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=st.text(min_size=1, max_size=12).filter(lambda s: s not in ("k_aero", "k_thrust", "k_exhaust")))
def test_unknown_parameter_names_are_refused(setup, name):
    model, tp = setup
    assume(name not in model.p_names)  # the vehicle's parameters (mass, Iyy, ...) are known names too
    with pytest.raises(hsv.InputError, match="unknown parameter") as err:
        mpc.open_loop(model, tp.x, tp.u, 0.04, 0.02, params={name: 1.0})
    assert err.value.argument == "params" and repr(name) in str(err.value)
    with pytest.raises(hsv.InputError, match="unknown parameter"):
        mpc.parameter_vector(model, {name: 1.0})


def test_rk4_controllers_refuse_a_sample_time_rk4_cannot_follow(setup):
    """The RTI and IPOPT controllers step RK4 once per sample: dt above 2.785 / |lambda_max| is refused."""
    model, tp = setup
    limit = RK4_STABILITY / float(np.max(np.abs(np.linalg.eigvals(hsv.linearize(model, tp).A))))
    for method in ("rti", "ipopt"):
        with pytest.raises(hsv.InputError, match="unstable above") as err:
            mpc.ocp(model, tp, horizon=5, dt=1.01 * limit, method=method)
        assert err.value.argument == "dt"
