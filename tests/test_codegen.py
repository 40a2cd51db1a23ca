"""The model graph is pure SX: it maps over many points and code-generates to C (docs/conventions.md §1)."""

from __future__ import annotations

import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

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
    x, u, p = (ca.SX.sym(n, k) for n, k in (("x", 7), ("u", 3), ("p", 3)))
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
    P = np.ones(3)
    for i in range(X.shape[1]):
        np.testing.assert_allclose(np.asarray(f_c(X[:, i], U[:, i], P)), np.asarray(atm_model.f(X[:, i], U[:, i], P)),
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.asarray(jac_c(X[:, i], U[:, i], P)), np.asarray(jac(X[:, i], U[:, i], P)),
                                   rtol=1e-12, atol=1e-12)


def test_batched_equals_looped(atm_model):
    X, U = _points(50)
    P = np.ones((3, 50))
    batched = np.asarray(atm_model.f.map(50)(X, U, P))
    looped = np.column_stack([np.asarray(atm_model.f(X[:, i], U[:, i], P[:, i])).ravel() for i in range(50)])
    np.testing.assert_array_equal(batched, looped)


def test_force_scale_factors_scale_each_part(atm_model):
    """p's k_aero, k_thrust, k_exhaust multiply their own part of the loads and nothing else."""
    X, U = _points(1)
    x, u = X[:, 0], U[:, 0]
    names = atm_model.outputs.name_out()
    base = dict(zip(names, atm_model.outputs(x, u, [1, 1, 1])))
    scaled = dict(zip(names, atm_model.outputs(x, u, [0.9, 1.1, 1.3])))
    for part, k in (("aero", 0.9), ("thrust", 1.1), ("exhaust", 1.3)):
        np.testing.assert_allclose(np.asarray(scaled[part]), k * np.asarray(base[part]), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(scaled["total"]),
                               sum(np.asarray(scaled[p]) for p in ("aero", "thrust", "exhaust")), rtol=1e-13)
