"""Divisions by a shared denominator as products with its reciprocal (hsv_casadi.reciprocals)."""

from __future__ import annotations

from collections import Counter

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hsv_casadi.reciprocals import shared_reciprocals


def _ops(fn: ca.Function) -> Counter[int]:
    return Counter(fn.instruction_id(k) for k in range(fn.n_instructions()))


def _example() -> ca.Function:
    """Divisions by the same denominators many times (as a Jacobian's chain rule makes them), by
    one used once, by a constant, and every kind of operation the vehicle's stages replay."""
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2)
    b = x[0] * x[1] + ca.exp(x[2])
    c = ca.sqrt(y[0] ** 2 + 1.0)
    q = ca.vertcat(x[0] / b, x[1] / b, (x[2] / b) / c, ca.sin(x[0]) / c, y[1] / (1.0 + x[0] ** 2),
                   ca.if_else(x[0] > 0.5, x[1] / b, ca.fmax(x[2], 0.0) / 3.0), ca.atan2(x[0], y[1]) / c,
                   ca.log1p(ca.fabs(y[0])) / b + ca.constpow(ca.fabs(x[1]) + 1.0, 2.7) / c)
    return ca.Function("example", [x, y], ca.cse([q, ca.jacobian(q, ca.vertcat(x, y))]), ["x", "y"], ["q", "J"])


def test_one_division_per_shared_denominator_and_the_same_values():
    fn = _example()
    rewritten = shared_reciprocals(fn)
    before, after = _ops(fn)[ca.OP_DIV], _ops(rewritten)[ca.OP_DIV]
    assert before >= 20 and after <= before // 2
    assert rewritten.name_in() == fn.name_in() and rewritten.name_out() == fn.name_out()
    assert all(rewritten.sparsity_out(i) == fn.sparsity_out(i) for i in range(fn.n_out()))
    rng = np.random.default_rng(0)
    for _ in range(50):
        args = [rng.uniform(-2.0, 2.0, 3), rng.uniform(-2.0, 2.0, 2)]
        for a, b in zip(fn(*args), rewritten(*args), strict=True):
            np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-14, atol=1e-15)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.1, 10.0), min_size=5, max_size=5))
def test_values_agree_to_rounding_anywhere(values):
    fn = _example()
    args = [np.array(values[:3]), np.array(values[3:])]
    for a, b in zip(fn(*args), shared_reciprocals(fn)(*args), strict=True):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-13, atol=1e-14)


def test_a_division_by_zero_is_as_infinite_as_before():
    x = ca.SX.sym("x", 2)
    fn = ca.Function("f", [x], [ca.vertcat(x[0] / x[1], 1.0 / x[1], -x[0] / x[1])])
    out = np.asarray(shared_reciprocals(fn)([2.0, 0.0])).ravel()
    assert out[0] == np.inf and out[1] == np.inf and out[2] == -np.inf


def test_an_mx_function_is_refused():
    x = ca.MX.sym("x")
    with pytest.raises(TypeError, match="not an SX Function"):
        shared_reciprocals(ca.Function("f", [x], [x / (x + 1.0)]))


def test_a_function_that_calls_another_is_refused():
    y = ca.SX.sym("y", 2)
    inner = ca.Function("inner", [y], [y[0] * y[1]], {"never_inline": True})
    x = ca.SX.sym("x", 2)
    with pytest.raises(ValueError, match="calls another Function"):
        shared_reciprocals(ca.Function("outer", [x], [inner(x) / x[1] + x[0] / x[1]]))


def test_sparse_inputs_and_outputs_keep_their_pattern():
    x = ca.SX.sym("x", ca.Sparsity.lower(3))
    out = ca.SX(3, 3)
    out[0, 0], out[2, 1] = x[0, 0] / x[2, 2], x[1, 0] / x[2, 2]
    fn = ca.Function("sparse", [x], [out, ca.SX(2, 2)])
    rewritten = shared_reciprocals(fn)
    assert rewritten.sparsity_in(0) == fn.sparsity_in(0)
    assert rewritten.sparsity_out(0) == fn.sparsity_out(0) and rewritten.sparsity_out(1) == fn.sparsity_out(1)
    value = ca.DM(ca.Sparsity.lower(3), [1.0, 2.0, 3.0, 4.0, 5.0, 8.0])
    for a, b in zip(fn(value), rewritten(value), strict=True):
        np.testing.assert_allclose(np.asarray(ca.densify(b)), np.asarray(ca.densify(a)), rtol=1e-15)
