"""The model graph is pure SX: it maps over many points and code-generates to C (docs/conventions.md §1)."""

from __future__ import annotations

import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from hsv_casadi.atmosphere import us1976
from hsv_casadi.model import build_model


@pytest.fixture(scope="module")
def atm_model(paper_vehicle):
    return build_model(paper_vehicle, freestream="atmosphere")


def _points(n):
    rng = np.random.default_rng(7)
    x = np.column_stack([rng.uniform(7e4, 1e5, n), rng.uniform(7000, 9000, n), rng.uniform(-0.1, 0.02, n),
                         rng.uniform(-0.1, 0.1, n), rng.uniform(-0.02, 0.02, n), rng.uniform(-1, 1, n),
                         rng.uniform(-0.5, 0.5, n)]).T
    u = np.column_stack([rng.uniform(0.2, 0.6, n), rng.uniform(0.12, 0.3, n), rng.uniform(0, 1500, n)]).T
    return x, u


def test_generated_c_equals_the_graph(atm_model, tmp_path):
    gcc = shutil.which("gcc") or shutil.which("cc")
    if gcc is None:
        pytest.fail("a C compiler is needed for the code-generation test (gcc is on the CI machine)")
    x, u, p = (ca.SX.sym(n, k) for n, k in (("x", 7), ("u", 3), ("p", atm_model.f.size1_in(2))))
    jac = ca.Function("f_jac", [x, u, p], [ca.jacobian(atm_model.f(x, u, p), ca.vertcat(x, u))])
    cg = ca.CodeGenerator("hsv_model.c")
    cg.add(atm_model.f)
    cg.add(jac)
    cg.generate(str(tmp_path) + "/")
    lib = tmp_path / "hsv_model.so"
    subprocess.run([gcc, "-O1", "-fPIC", "-shared", str(tmp_path / "hsv_model.c"), "-o", str(lib), "-lm"],
                   check=True, capture_output=True)
    f_c, jac_c = ca.external("f", str(lib)), ca.external("f_jac", str(lib))
    X, U = _points(20)
    P = atm_model.default_p()
    for i in range(X.shape[1]):
        np.testing.assert_allclose(np.asarray(f_c(X[:, i], U[:, i], P)), np.asarray(atm_model.f(X[:, i], U[:, i], P)),
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.asarray(jac_c(X[:, i], U[:, i], P)), np.asarray(jac(X[:, i], U[:, i], P)),
                                   rtol=1e-12, atol=1e-12)


def test_batched_equals_looped(atm_model):
    X, U = _points(50)
    P = np.tile(atm_model.default_p()[:, None], (1, 50))
    batched = np.asarray(atm_model.f.map(50)(X, U, P))
    looped = np.column_stack([np.asarray(atm_model.f(X[:, i], U[:, i], P[:, i])).ravel() for i in range(50)])
    np.testing.assert_array_equal(batched, looped)


def _xdot_by_hand(model, x, u, k):
    """Eqs. (63)-(66), (72) written out here, fed by the unscaled parts of ``forces``."""
    v = model.vehicle
    mp, el = v.mass, v.elastic
    h, ub, alpha, theta, q, eta, eta_dot = x
    T_inf, P_inf, _rho, a_inf = (float(s) for s in us1976(h))
    V = ub / np.cos(alpha)
    parts = model.forces([V / a_inf, alpha, q, eta, eta_dot], u, [P_inf, T_inf, a_inf], v.geometry.x_cg)[:3]
    aero, thrust, exhaust = (np.asarray(a).ravel() for a in parts)
    X, Z, M, Q = k[0] * aero + k[1] * thrust + k[2] * exhaust
    w = ub * np.tan(alpha)
    u_dot = X / mp.mass - mp.g * np.sin(theta) - w * q
    w_dot = Z / mp.mass + mp.g * np.cos(theta) + ub * q
    return np.array([V * np.sin(theta - alpha), u_dot, (ub * w_dot - w * u_dot) / (ub**2 + w**2), q,
                     M / mp.Iyy, eta_dot, -el.omega**2 * eta - 2 * el.zeta * el.omega * eta_dot + Q / el.m_bar])


@pytest.mark.parametrize("k", [(1.0, 1.0, 1.0), (0.9, 1.0, 1.0), (1.0, 0.9, 1.0), (1.0, 1.0, 0.9), (0.9, 1.1, 1.3)])
def test_f_scales_each_part_of_the_loads(atm_model, k):
    """f with (k_aero, k_thrust, k_exhaust) = f rebuilt by hand from the parts of ``forces``."""
    X, U = _points(5)
    for i in range(X.shape[1]):
        x, u = X[:, i], U[:, i]
        p = [*atm_model.default_p()[:-3], *k]
        np.testing.assert_allclose(np.asarray(atm_model.f(x, u, p)).ravel(), _xdot_by_hand(atm_model, x, u, k),
                                   rtol=1e-11, atol=1e-11)


def test_each_scale_factor_moves_f(atm_model):
    """A 10 % change of each factor moves u_dot by 0.1 X_part/m exactly (Eq. 64): f does use it."""
    X, U = _points(1)
    x, u = X[:, 0], U[:, 0]
    p0 = atm_model.default_p()
    base = np.asarray(atm_model.f(x, u, p0)).ravel()
    parts = atm_model.outputs(x, u, p0)[4:7]
    m = atm_model.vehicle.mass.mass
    for j in range(3):
        k = p0.copy()
        k[len(k) - 3 + j] = 0.9
        X_part = float(np.asarray(parts[j]).ravel()[0])
        assert abs(X_part) > 10.0
        moved = np.asarray(atm_model.f(x, u, k)).ravel()
        assert base[1] - moved[1] == pytest.approx(0.1 * X_part / m, rel=1e-9), j


def test_force_scale_factors_scale_each_part(atm_model):
    """p's k_aero, k_thrust, k_exhaust multiply their own part of the loads and nothing else."""
    X, U = _points(1)
    x, u = X[:, 0], U[:, 0]
    names = atm_model.outputs.name_out()
    base = dict(zip(names, atm_model.outputs(x, u, atm_model.default_p()), strict=True))
    scaled = dict(zip(names, atm_model.outputs(x, u, atm_model.default_p(force_scales=(0.9, 1.1, 1.3))),
                      strict=True))
    for part, k in (("aero", 0.9), ("thrust", 1.1), ("exhaust", 1.3)):
        np.testing.assert_allclose(np.asarray(scaled[part]), k * np.asarray(base[part]), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(scaled["total"]),
                               sum(np.asarray(scaled[p]) for p in ("aero", "thrust", "exhaust")), rtol=1e-13)


def test_single_trim_helpers_run_on_generated_c_and_agree_with_the_vm(paper_atm_model):
    """The single trim's Newton and report Functions evaluate through compiled C (from a Trimmer's
    second trim on, or at once when their library is cached) and give the VM's trims: the same
    point to 1e-12, square and min-control."""
    from hsv_casadi import codegen
    from hsv_casadi.flight import FlightCondition
    from hsv_casadi.trim import Trimmer, steady_spec

    condition = FlightCondition.from_mach_altitude(8.0, 85_000.0)
    specs = [steady_spec(paper_atm_model.vehicle, condition),
             steady_spec(paper_atm_model.vehicle, condition, fix={"T0": 700.0})]
    fast = Trimmer(paper_atm_model)
    with codegen.use_generated_c(False):
        slow = Trimmer(paper_atm_model)
        for t in (fast, slow):  # the Newton path in Python (the compiled unrolled trims are tested elsewhere)
            t.compiled_form = lambda spec, condition: None  # type: ignore[method-assign]
        on_vm = [slow.trim(condition, spec) for spec in specs]
    for _ in range(2):  # each helper is called again after the first trim, whatever the cache holds
        compiled = [fast.trim(condition, spec) for spec in specs]
    helpers = (fast.fns.report, fast.fns.newton_system, fast.fns.kkt_gradient, fast.fns.kkt_system)
    if codegen.find_compiler() is not None:
        assert all(h.uses_c for h in helpers)
    assert not any(h.uses_c for h in (slow.fns.report, slow.fns.newton_system))
    for a, b in zip(compiled, on_vm, strict=True):
        assert a.converged and b.converged and a.method == b.method == "newton"
        np.testing.assert_allclose(a.w, b.w, rtol=1e-12, atol=1e-12)
        assert a.residual_norm <= 1e-12


def test_single_trims_take_the_compiled_path_and_give_the_newton_answer(paper_atm_model):
    """From a process's second trim on, level and climbing trims, square (T0, A_D or eta fixed) and
    with either objective, come from the compiled unrolled trims of trim.batched and equal the
    Python Newton path's (1e-11 scaled); a pull-up or a released condition takes the Python path."""
    from hsv_casadi.flight import FlightCondition
    from hsv_casadi.trim import Trimmer, steady_spec

    fast, slow = Trimmer(paper_atm_model), Trimmer(paper_atm_model)
    slow.compiled_form = lambda spec, condition: None  # type: ignore[method-assign]
    v = paper_atm_model.vehicle
    first = fast.trim(FlightCondition.from_mach_altitude(8.0, 85_000.0))  # a process's first trim: compiled only
    assert first.converged and first.method in ("newton", "newton (compiled)")  # if its library is cached
    for mach, h in ((8.0, 85_000.0), (6.0, 70_000.0), (10.0, 95_000.0)):
        c = FlightCondition.from_mach_altitude(mach, h)
        for spec in (steady_spec(v, c), steady_spec(v, c, objective="min-fuel"), steady_spec(v, c, fix={"T0": 1200.0}),
                     steady_spec(v, c, fix={"A_D": 0.25}), steady_spec(v, c, fix={"eta": 0.5}),
                     steady_spec(v, c, flight_path=np.radians(1.0))):
            a, b = fast.trim(c, spec), slow.trim(c, spec)
            assert a.converged == b.converged, (mach, h, spec.fixed, a.reason, b.reason)
            if a.converged:
                assert a.method == "newton (compiled)", (mach, h, dict(spec.fixed), a.method)
                np.testing.assert_allclose(np.asarray(a.w) / fast.scales, np.asarray(b.w) / slow.scales, atol=1e-11)
    c = FlightCondition.from_mach_altitude(8.0, 85_000.0)
    assert fast.compiled_form(steady_spec(v, c, load_factor=1.5), c) is None
    assert fast.compiled_form(steady_spec(v, c, free=["u_dot"], fix={"T0": 1500.0}), c) is None
    assert fast.compiled_form(steady_spec(v, c, fix={"T0": 1500.0, "A_D": 0.3}, free=["u_dot"]), c) is None


def test_a_buffered_call_equals_the_plain_call(atm_model):
    """codegen.BufferedCall: the same numbers as calling the Function, for the model's f (compiled),
    a sparse Jacobian (through the dense wrapper), a mapped Function given one shared column, and
    an empty output; its results are copies; a wrong-sized argument names the input."""
    from hsv_casadi.codegen import BufferedCall, compiled

    rng = np.random.default_rng(3)
    X, U = _points(4)
    x0, u0, p0 = X[:, 0], U[:, 0], atm_model.default_p()
    f = compiled(atm_model.f)
    call = BufferedCall(f)
    first = call(x0, u0, p0)[0]
    np.testing.assert_array_equal(first, np.asarray(f(x0, u0, p0)).ravel())
    x1 = np.asarray(x0) * (1.0 + 1e-3 * rng.standard_normal(len(x0)))
    second = call(x1, u0, p0)[0]
    np.testing.assert_array_equal(second, np.asarray(f(x1, u0, p0)).ravel())
    assert not np.array_equal(first, second)  # the first result was a copy, not the buffer

    x = ca.SX.sym("x", 3)
    sparse = ca.Function("sparse", [x], [ca.jacobian(ca.sin(x), x), ca.SX(0, 4), x.T])
    assert not sparse.sparsity_out(0).is_dense()
    J, empty, row = BufferedCall(sparse)([0.1, 0.2, 0.3])
    np.testing.assert_array_equal(J, np.diag(np.cos([0.1, 0.2, 0.3])))
    assert empty.shape == (0, 4) and row.shape == (1, 3)

    mapped = atm_model.f.map(4)
    np.testing.assert_array_equal(BufferedCall(mapped)(X, U, p0)[0], np.asarray(mapped(X, U, p0)))
    with pytest.raises(ValueError, match=r"input 'u' is 3 x 4, got an array of shape \(2,\)"):
        BufferedCall(mapped)(X, [1.0, 2.0], p0)
    with pytest.raises(ValueError, match=r"input 'x' is 7 x 4, got an array of shape \(4, 7\)"):
        BufferedCall(mapped)(X.T, U, p0)  # as many numbers, transposed: refused, not reordered
    np.testing.assert_array_equal(BufferedCall(f)(x0[None, :], u0[:, None], p0)[0], first)  # a row or a column
