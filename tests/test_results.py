"""TrimPoint and LinearModel as values: pickling, read-only arrays, comparison, a fixed margin schema."""

from __future__ import annotations

import pickle
import subprocess
import sys

import numpy as np
import pytest

from hsv_casadi.linearize import linearize  # not hsv.linearize: see test_public_names_survive_a_submodule_import
from hsv_casadi.trim import margin_names


@pytest.fixture(scope="module")
def converged(envelope):
    tp = envelope[(8.0, 90e3)]
    assert tp.converged, tp.reason
    return tp


@pytest.fixture(scope="module")
def failed(envelope):
    tp = envelope[(5.0, 110e3)]
    assert not tp.converged
    return tp


@pytest.fixture(scope="module")
def linear(paper_atm_model, converged):
    return linearize(paper_atm_model, converged)


def _arrays(obj, names):
    return {n: getattr(obj, n) for n in names}


TRIM_ARRAYS = ("x", "u", "p", "xdot")
LINEAR_ARRAYS = ("A", "B", "x0", "u0", "p", "xdot0")


@pytest.mark.parametrize("which", ["converged", "failed"])
def test_trim_point_pickles(request, which):
    tp = request.getfixturevalue(which)
    back = pickle.loads(pickle.dumps(tp))
    assert back is not tp
    assert back.same_as(tp) and tp.same_as(back)
    assert back.status == tp.status and back.reason == tp.reason
    for name, arr in _arrays(tp, TRIM_ARRAYS).items():
        np.testing.assert_array_equal(getattr(back, name), arr, err_msg=name)
    assert dict(back.margins) == dict(tp.margins)


def test_linear_model_pickles(linear):
    back = pickle.loads(pickle.dumps(linear))
    assert back is not linear and back.same_as(linear) and linear.same_as(back)
    for name, arr in _arrays(linear, LINEAR_ARRAYS).items():
        np.testing.assert_array_equal(getattr(back, name), arr, err_msg=name)
    assert back.state_names == linear.state_names and back.coordinates == linear.coordinates


def test_same_as_sees_a_different_point(converged, envelope, linear, paper_atm_model):
    other = envelope[(9.0, 90e3)]
    assert not converged.same_as(other)

    assert not linear.same_as(linearize(paper_atm_model, other))


@pytest.mark.parametrize("name", TRIM_ARRAYS)
def test_trim_point_arrays_are_read_only(converged, name):
    arr = getattr(converged, name)
    before = np.array(arr, copy=True)
    with pytest.raises(ValueError):
        arr[0] = 1.0
    np.testing.assert_array_equal(arr, before)


def test_trim_point_loads_are_read_only(converged):
    for part, arr in converged.loads.items():
        with pytest.raises(ValueError):
            arr[0] = 1.0
        assert part in ("aero", "thrust", "exhaust", "total")


def test_trim_point_mappings_are_immutable(converged):
    for mapping in (converged.margins, converged.residual, converged.stations):
        key = next(iter(mapping))
        with pytest.raises(TypeError):
            mapping[key] = 1.0


@pytest.mark.parametrize("name", LINEAR_ARRAYS)
def test_linear_model_arrays_are_read_only(linear, name):
    arr = getattr(linear, name)
    with pytest.raises(ValueError):
        arr.flat[0] = 1.0


def test_equality_does_not_raise(converged, failed, linear):
    """``==`` on objects holding arrays must give a bool, never 'truth value of an array is ambiguous'."""
    copy = pickle.loads(pickle.dumps(converged))
    for a, b in ((converged, converged), (converged, copy), (converged, failed), (converged, 3.0),
                 (linear, linear), (linear, pickle.loads(pickle.dumps(linear))), (linear, converged)):
        assert isinstance(a == b, bool) and isinstance(a != b, bool)
    assert (converged == failed) is False and (linear == converged) is False


def test_margin_keys_are_the_same_for_a_converged_and_a_failed_trim(converged, failed, paper_atm_model):
    assert tuple(converged.margins) == tuple(failed.margins) == margin_names(paper_atm_model)
    assert set(paper_atm_model.constraint_names) <= set(failed.margins)
    assert all(np.isfinite(v) for v in failed.margins.values())


@pytest.mark.parametrize("name", ["trim", "linearize"])
def test_public_names_survive_a_submodule_import(name):
    """In a fresh interpreter: ``import hsv_casadi.<name>`` first, then ``hsv_casadi.<name>`` is the function."""
    code = (f"import hsv_casadi.{name}, hsv_casadi as hsv, types; "
            f"assert not isinstance(hsv.{name}, types.ModuleType), hsv.{name}")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr.strip().splitlines()[-1]
