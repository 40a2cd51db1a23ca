"""Generated C compiled once per graph and cached on disk; the SX VM where no compiler is found
or where the one switch (``codegen.use_generated_c``) turns generated C off."""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

import hsv_casadi as hsv
from hsv_casadi import codegen
from hsv_casadi.codegen import BlockEvaluator
from hsv_casadi.linearize import _batch_evaluator, jacobian_function
from hsv_casadi.sweep import chunk, make_spec, runner

pytestmark = pytest.mark.skipif(codegen.find_compiler() is None, reason="no C compiler on this machine")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("HSV_CASADI_CACHE", str(tmp_path / "cache"))
    codegen.clear_loaded()
    with codegen.use_generated_c(True):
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
        for a, b in zip(fn(x, tp.u, tp.p), c_fn(x, tp.u, tp.p), strict=True):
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


def test_a_functions_graph_is_serialised_once_for_its_key(monkeypatch):
    """The key hashes the serialised graph with the CasADi version, the compiler and the flags (so
    a cache written before stays valid), serialising each Function object once: a trim's KKT
    Function takes about 0.1 s, and every trim of a model asks for its key. Another object with
    the same graph has the same key; another graph has its own."""
    x = ca.SX.sym("x")
    fn = ca.Function("g", [x], [ca.sin(x) * 2])
    real = ca.Function.serialize
    calls: list[str] = []

    def counted(self, *args):
        calls.append(self.name())
        return real(self, *args)

    monkeypatch.setattr(ca.Function, "serialize", counted)
    cc = "/usr/bin/gcc"
    key = codegen.graph_key(fn, cc)
    h = hashlib.sha256()
    for part in (real(fn), ca.CasadiMeta.version(), "gcc", " ".join(codegen.CFLAGS)):
        h.update(part.encode())
    assert key == h.hexdigest()[:24]
    assert [codegen.graph_key(fn, cc) for _ in range(3)] == [key] * 3 and calls == ["g"]
    assert codegen.graph_key(fn, "/usr/bin/clang") != key and calls == ["g"]
    twin = ca.Function("g", [x], [ca.sin(x) * 2])
    assert codegen.graph_key(twin, cc) == key and calls == ["g", "g"]
    assert codegen.graph_key(ca.Function("g", [x], [ca.cos(x) * 2]), cc) != key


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
    model, tp = atm
    A, B, xdot = (np.asarray(v) for v in jacobian_function(model)(tp.x, tp.u, tp.p))
    for on in (True, False):
        with codegen.use_generated_c(on):
            fe = BlockEvaluator(jacobian_function(model), block=1)
        assert fe.uses_c is on
        A2, B2, xdot2 = (v.reshape(shape, order="F") for v, shape in
                         zip(fe.split(fe(np.concatenate([tp.x, tp.u, tp.p])[None, :])),
                             ((7, 7), (7, 3), (7, 1)), strict=True))
        np.testing.assert_allclose(A2, A, rtol=1e-12, atol=1e-12 * np.max(np.abs(A)))
        np.testing.assert_allclose(B2, B, rtol=1e-12, atol=1e-12 * np.max(np.abs(B)))
        np.testing.assert_allclose(xdot2.ravel(), xdot.ravel(), rtol=1e-12, atol=1e-9)
    lin = hsv.linearize(model, tp)
    np.testing.assert_allclose(lin.A, A, rtol=1e-12, atol=1e-12 * np.max(np.abs(A)))


def test_the_switch_starts_from_the_environment_and_the_setter_changes_it():
    script = ("from hsv_casadi import codegen; a = codegen.enabled(); codegen.use_generated_c(True); "
              "print(a, codegen.enabled())")
    for value, first in (("0", "False"), ("1", "True")):
        env = {**os.environ, "HSV_CASADI_CODEGEN": value}
        out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
        assert out.stdout.split() == [first, "True"], value


def test_the_switch_as_a_setter_and_as_a_context_manager():
    before = codegen.enabled()
    try:
        codegen.use_generated_c(False)
        assert not codegen.enabled()
        with codegen.use_generated_c(True):
            assert codegen.enabled()
            with hsv.use_generated_c(False):
                assert not codegen.enabled()
            assert codegen.enabled()
        assert not codegen.enabled()
    finally:
        codegen.use_generated_c(before)
    with pytest.raises(RuntimeError), codegen.use_generated_c(False):
        raise RuntimeError
    assert codegen.enabled() is before


def test_the_switch_turns_generated_c_off_and_on_for_linearize(cache, atm):
    model, tp = atm
    with codegen.use_generated_c(False):
        assert codegen.compiled(model.f) is model.f
        point_vm = _batch_evaluator(model, 1, block=1)
        batch_vm = _batch_evaluator(model, 2)
        lin_vm = hsv.linearize(model, tp)
        A_vm, _ = hsv.linearize_batch(model, tp.x[None, :], tp.u[None, :], tp.p, threads=2)
    assert not point_vm.uses_c and not batch_vm.uses_c
    point_c = _batch_evaluator(model, 1, block=1)
    assert point_c.uses_c and _batch_evaluator(model, 2).uses_c
    assert _batch_evaluator(model, 1, block=1) is point_c  # kept on the model, per setting
    with codegen.use_generated_c(False):
        assert _batch_evaluator(model, 1, block=1) is point_vm
    lin_c = hsv.linearize(model, tp)
    A_c, _ = hsv.linearize_batch(model, tp.x[None, :], tp.u[None, :], tp.p, threads=2)
    np.testing.assert_allclose(lin_c.A, lin_vm.A, rtol=1e-12, atol=1e-12 * np.max(np.abs(lin_vm.A)))
    np.testing.assert_allclose(A_c, A_vm, rtol=1e-12, atol=1e-12 * np.max(np.abs(A_vm)))


def test_the_switch_turns_generated_c_off_and_on_for_the_sweeps_evaluator(paper_vehicle):
    """A worker's tools are kept on its model, one set per setting of the switch."""
    with codegen.use_generated_c(False):
        vm = chunk.context().for_vehicle(paper_vehicle)
    with codegen.use_generated_c(True):
        c = chunk.context().for_vehicle(paper_vehicle)
        assert chunk.context().for_vehicle(paper_vehicle) is c
    assert c.model is vm.model and c is not vm
    assert not vm.evaluator.evaluator.uses_c and c.evaluator.evaluator.uses_c
    X = np.array([[85e3, 7800.0, 0.01, 0.01, 0.0, 0.0, 0.0]])
    U, P = np.array([[0.3, 0.2, 1000.0]]), vm.model.default_p()[None, :]
    for name, value in vm.evaluator(X, U, P).items():
        np.testing.assert_allclose(c.evaluator(X, U, P)[name], value, rtol=1e-12, atol=1e-12, err_msg=name)


def test_sweep_workers_run_under_the_switch_of_the_process_that_starts_them(paper_vehicle, monkeypatch):
    spec = make_spec(paper_vehicle, mach=[6.0, 8.0], altitude=[80e3], chunk=1)
    monkeypatch.setattr(runner, "solve_chunk", lambda spec, start, stop: {"generated_c": codegen.enabled()})
    before = codegen.enabled()
    for on in (False, True):
        with codegen.use_generated_c(on):
            for workers in (1, 2):
                results = dict(runner.iterate_chunks(spec, spec.chunks(), workers=workers))
                assert [r["generated_c"] for r in results.values()] == [on, on], (on, workers)
            # what a worker runs: the chunk under the submitter's setting, whatever its own
            assert runner._solve_chunk(not on, spec, 0, 1)["generated_c"] is (not on)
            assert codegen.enabled() is on
    assert codegen.enabled() is before


def test_several_functions_compile_at_once_in_parallel(cache, monkeypatch):
    """compiled_many builds what is not cached in one go (one message naming them all, one
    compiler per Function, at -O1) and gives each Function's own values."""
    import io

    x = ca.SX.sym("x", 3)
    fns = [ca.Function(f"g{k}", [x], [ca.sin(x) * (k + 1) + ca.sumsqr(x) ** k]) for k in range(3)]
    started = []
    real = subprocess.Popen

    def counting(*args, **kwargs):
        started.append(args[0])
        return real(*args, **kwargs)

    monkeypatch.setattr(codegen.subprocess, "Popen", counting)
    said = io.StringIO()
    with codegen.notices_to(said):
        out = codegen.compiled_many(fns)
    assert [f.class_name() for f in out] == ["External"] * 3
    assert len(started) == 3 and all(cmd[1] == "-O1" for cmd in started)
    lines = said.getvalue().splitlines()
    assert len(lines) == 1 and all(f"g{k}" in lines[0] for k in range(3)) and str(cache) in lines[0]
    v = np.array([0.3, -1.2, 2.0])
    for fn, c in zip(fns, out, strict=True):
        np.testing.assert_allclose(np.asarray(c(v)), np.asarray(fn(v)), rtol=1e-14)
    started.clear()
    again = io.StringIO()
    with codegen.notices_to(again):
        codegen.compiled_many(fns)
    assert started == [] and again.getvalue() == ""  # all cached: nothing compiled, nothing said


def test_a_library_another_process_is_compiling_is_waited_for(cache):
    """Two workers needing the same library: one compiles, the other waits for it (a lock beside
    the library) and says so, then loads what the first built."""
    import io
    import threading
    import time

    x = ca.SX.sym("x")
    fn = ca.Function("waited_for", [x], [3 * x + 1])
    cache.mkdir(parents=True, exist_ok=True)
    lib = cache / f"{fn.name()}_{codegen.graph_key(fn, codegen.find_compiler())}.so"
    other = codegen._lock(lib, block=False)  # the other process, building it
    assert other is not None and codegen._lock(lib, block=False) is None
    said, result = io.StringIO(), []
    waiter = threading.Thread(target=lambda: result.append(codegen.compiled_many([fn])[0]))
    with codegen.notices_to(said):
        waiter.start()
        time.sleep(0.5)
        assert waiter.is_alive() and "waiting for another process compiling waited_for" in said.getvalue()
        codegen._release(other)
        waiter.join(60)
    assert not waiter.is_alive() and result[0].class_name() == "External"
    assert float(result[0](2.0)) == 7.0


def test_a_vehicle_differing_only_in_its_parameters_has_the_same_graph(paper_vehicle, atm):
    """mass, Iyy, x_cg, omega, zeta and m_bar are entries of p, not constants of the graph: the
    varied vehicle's Functions serialise as the case's (one cache key, one library), and the
    case's graph at the varied vehicle's p is the varied vehicle's model, bit for bit."""
    from hsv_casadi.parameters import vehicle_with

    model, tp = atm
    other = vehicle_with(paper_vehicle, {"mass": 450.0, "Iyy": 1.1e6, "x_cg": 88.0, "omega": 19.0, "zeta": 0.03,
                                         "m_bar": 42.0})
    varied = hsv.build_model(other, freestream="atmosphere")
    for name in ("f", "constraints", "outputs", "forces", "forces_jacobian"):
        assert getattr(varied, name).serialize() == getattr(model, name).serialize(), name
    assert jacobian_function(varied).serialize() == jacobian_function(model).serialize()
    p = varied.default_p()
    assert not np.array_equal(p, model.default_p())
    for a, b in zip(model.outputs(tp.x, tp.u, p), varied.outputs(tp.x, tp.u, p), strict=True):
        assert np.array_equal(np.asarray(a), np.asarray(b))
    assert np.array_equal(np.asarray(model.f(tp.x, tp.u, p)), np.asarray(varied.f(tp.x, tp.u, p)))
    assert not np.allclose(np.asarray(model.f(tp.x, tp.u, p)), np.asarray(model.f(tp.x, tp.u, tp.p)))
