"""Generated C compiled once per graph and cached on disk; the SX VM where no compiler is found."""

from __future__ import annotations

import shutil

import casadi as ca
import numpy as np
import pytest

import hsv_casadi as hsv
from hsv_casadi import codegen
from hsv_casadi.linearize import jacobian_function

pytestmark = pytest.mark.skipif(codegen.find_compiler() is None, reason="no C compiler on this machine")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HSV_CASADI_CACHE", str(tmp_path / "cache"))
    codegen.clear_loaded()
    yield tmp_path / "cache"
    codegen.clear_loaded()


@pytest.fixture(scope="module")
def atm(paper_vehicle):
    model = hsv.build_model(paper_vehicle, freestream="atmosphere")
    return model, hsv.trim(model, hsv.FlightCondition.from_mach_altitude(8.0, 85e3))


def test_compiled_jacobian_equals_the_vm(cache, atm):
    model, tp = atm
    fn = jacobian_function(model)
    c_fn = codegen.compiled(fn)
    assert c_fn.class_name() == "External"
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = tp.x * (1 + 1e-3 * rng.standard_normal(7))
        for a, b in zip(fn(x, tp.u, tp.p), c_fn(x, tp.u, tp.p)):
            a, b = np.asarray(a), np.asarray(b)
            np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12 * np.max(np.abs(a)))


def test_one_compilation_per_graph(cache, atm):
    model, _ = atm
    lib = codegen.library_for(model.f)
    assert lib is not None and lib.parent == cache
    mtime = lib.stat().st_mtime_ns
    assert codegen.library_for(model.f) == lib and lib.stat().st_mtime_ns == mtime  # cached, not rebuilt
    other = ca.Function("f", [ca.SX.sym("x")], [ca.SX.sym("x") * 0 + 1])
    assert codegen.library_for(other) != lib  # another graph, another key
    assert not list(cache.glob(".build_*"))  # no build left-overs


def test_mapped_c_equals_mapped_vm(cache, atm):
    model, tp = atm
    n = 50
    X = np.tile(tp.x[:, None], (1, n)) * (1 + 1e-4 * np.arange(n))
    U = np.tile(tp.u[:, None], (1, n))
    P = np.tile(tp.p[:, None], (1, n))
    vm = np.asarray(model.f.map(n)(X, U, P))
    c = np.asarray(codegen.compiled(model.f).map(n, "thread", 2)(X, U, P))
    np.testing.assert_allclose(c, vm, rtol=1e-12, atol=1e-12)


def test_without_a_compiler_the_vm_is_used_and_said_once(cache, atm, monkeypatch, capsys):
    model, _ = atm
    monkeypatch.setattr(codegen, "find_compiler", lambda: None)
    codegen._WARNED.clear()
    assert codegen.compiled(model.f) is model.f
    assert codegen.compiled(model.f) is model.f
    err = capsys.readouterr().err
    assert err.count("no C compiler found") == 1


def test_a_failing_compiler_falls_back(cache, atm, tmp_path, capsys):
    model, _ = atm
    bad = tmp_path / "badcc"
    bad.write_text("#!/bin/sh\necho 'error: broken compiler' >&2\nexit 1\n")
    bad.chmod(0o755)
    codegen._WARNED.clear()
    assert codegen.compiled(model.f, compiler=str(bad)) is model.f
    assert "compiling f failed" in capsys.readouterr().err
    assert shutil.which(str(bad))


def test_linearize_fast_path_equals_the_vm_jacobian(cache, atm):
    """linearize goes through a FunctionBuffer over the compiled C; the plain VM Function agrees."""
    from hsv_casadi.codegen import BlockEvaluator

    model, tp = atm
    A, B, xdot = (np.asarray(v) for v in jacobian_function(model)(tp.x, tp.u, tp.p))
    for use_c in (True, False):
        fe = BlockEvaluator(jacobian_function(model), block=1, use_c=use_c)
        assert fe.uses_c is use_c
        A2, B2, xdot2 = (v.reshape(shape, order="F") for v, shape in
                         zip(fe.split(fe(np.concatenate([tp.x, tp.u, tp.p])[None, :])),
                             ((7, 7), (7, 3), (7, 1))))
        np.testing.assert_allclose(A2, A, rtol=1e-12, atol=1e-12 * np.max(np.abs(A)))
        np.testing.assert_allclose(B2, B, rtol=1e-12, atol=1e-12 * np.max(np.abs(B)))
        np.testing.assert_allclose(xdot2.ravel(), xdot.ravel(), rtol=1e-12, atol=1e-9)
    lin = hsv.linearize(model, tp)
    np.testing.assert_allclose(lin.A, A, rtol=1e-12, atol=1e-12 * np.max(np.abs(A)))


def test_codegen_can_be_turned_off(monkeypatch):
    monkeypatch.setenv("HSV_CASADI_CODEGEN", "0")
    assert not codegen.codegen_enabled()
    monkeypatch.setenv("HSV_CASADI_CODEGEN", "1")
    assert codegen.codegen_enabled()
