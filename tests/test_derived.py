"""What is derived from a model (Jacobian Functions, the trim's solver, RK4 steps, evaluators)
is built once and kept on the model itself (``VehicleModel.derived``), not in module globals:
one per model, gone with the model, rebuilt by a pickled-and-loaded model."""

from __future__ import annotations

import dataclasses
import gc
import pickle
import weakref

import numpy as np

import hsv_casadi as hsv
from hsv_casadi.analysis.sensitivity import scale_jacobian_function
from hsv_casadi.linearize import jacobian_function
from hsv_casadi.mpc.discretize import step_function
from hsv_casadi.trim import trimmer_for

CONDITION = hsv.FlightCondition.from_mach_altitude(8.0, 85e3)


def _model(vehicle):
    return hsv.build_model(vehicle, freestream="atmosphere")


def test_derived_builds_once_per_key(paper_vehicle):
    model = _model(paper_vehicle)
    calls = []

    def build():
        calls.append(1)
        return object()

    first = model.derived(("thing", 1), build)
    assert model.derived(("thing", 1), build) is first
    assert model.derived(("thing", 2), build) is not first
    assert len(calls) == 2


def test_building_twice_returns_the_same_object_and_a_second_model_gets_its_own(paper_vehicle):
    one, two = _model(paper_vehicle), _model(paper_vehicle)
    for get in (jacobian_function, scale_jacobian_function, trimmer_for, lambda m: step_function(m, 0.02, 2)):
        assert get(one) is get(one)
        assert get(two) is not get(one)
    assert step_function(one, 0.02, 2) is not step_function(one, 0.02, 1)
    assert trimmer_for(one).model is one and trimmer_for(two).model is two


def test_the_cache_is_not_part_of_equality_repr_or_hash(paper_vehicle):
    model = _model(paper_vehicle)
    jacobian_function(model)
    assert model == model and model != _model(paper_vehicle)  # identity, as before
    assert {model: 1}[model] == 1
    assert "_derived" not in repr(model)
    copy = dataclasses.replace(model)
    assert jacobian_function(copy) is not jacobian_function(model)


def test_a_pickled_and_loaded_model_works_and_rebuilds(paper_vehicle):
    model = _model(paper_vehicle)
    tp = hsv.trim(model, CONDITION)  # the model now holds a solver and evaluators, which do not pickle
    lin = hsv.linearize(model, tp)
    back = pickle.loads(pickle.dumps(model))
    assert jacobian_function(back) is not jacobian_function(model)
    assert trimmer_for(back) is not trimmer_for(model) and trimmer_for(back).model is back
    tp_back = hsv.trim(back, CONDITION)
    assert tp_back.converged
    np.testing.assert_allclose(tp_back.x, tp.x, rtol=1e-9)
    np.testing.assert_allclose(hsv.linearize(back, tp_back).A, lin.A, rtol=1e-7, atol=1e-9)
    assert pickle.loads(pickle.dumps(back)).f.name() == "f"  # and it pickles again, with its own cache full


def test_nothing_outside_the_model_keeps_it_alive(paper_vehicle):
    model = _model(paper_vehicle)
    hsv.trim(model, CONDITION)
    hsv.jacobian_model(model, [85e3, 7800.0, 0.01, 0.01, 0.0, 0.0, 0.0], [0.3, 0.2, 1000.0], model.default_p())
    step_function(model, 0.02)
    scale_jacobian_function(model)
    ref = weakref.ref(model)
    del model
    gc.collect()
    assert ref() is None


def test_models_of_one_case_share_the_batched_trims_graphs_and_nothing_else(paper_vehicle):
    """The batched trims' per-point Functions (immutable graphs) are shared by the models of one
    case and freestream mode in the process (keyed by content): a model built afresh traces and
    hashes none of them again. Each model keeps its own trimmer and evaluators, so two fresh
    models' first trims are the same to the bit; another case, or the other freestream mode, has
    its own Functions."""
    one, two = _model(paper_vehicle), _model(paper_vehicle)
    a, b = trimmer_for(one).batched, trimmer_for(two).batched
    assert a is not b and a.kkt_point() is b.kkt_point() and a.square_point() is b.square_point()
    first, second = hsv.trim(one, CONDITION), hsv.trim(two, CONDITION)
    assert first.converged and np.array_equal(first.x, second.x) and np.array_equal(first.u, second.u)
    longer = dataclasses.replace(paper_vehicle, geometry=dataclasses.replace(paper_vehicle.geometry, length=151.0))
    fixed = hsv.build_model(paper_vehicle, freestream="fixed")
    copy = dataclasses.replace(one)  # assembled, not built: it may hold other Functions
    assert copy.graph_source == "" and one.graph_source.endswith(" atmosphere")
    for other in (_model(longer), fixed, copy):
        assert trimmer_for(other).batched.kkt_point() is not a.kkt_point()


def test_shared_graphs_are_keyed_by_case_mode_and_key_and_bounded(paper_vehicle, monkeypatch):
    from hsv_casadi.model import shared

    monkeypatch.setattr(shared, "_GRAPHS", type(shared._GRAPHS)())
    monkeypatch.setattr(shared, "_MODELS", type(shared._MODELS)())  # the session's kept models stay kept
    monkeypatch.setattr(shared, "MAX_GRAPHS", 3)
    one, two = _model(paper_vehicle), _model(paper_vehicle)
    fixed = hsv.build_model(paper_vehicle, freestream="fixed")
    built: list[str] = []

    def build(name):
        built.append(name)
        return (name,)

    a = shared.shared_graph(one, "k", lambda: build("a"))
    assert shared.shared_graph(two, "k", lambda: build("b")) is a and built == ["a"]
    assert shared.shared_graph(fixed, "k", lambda: build("c")) == ("c",)
    assert shared.shared_graph(one, "other", lambda: build("d")) == ("d",)
    shared.shared_graph(one, "k", lambda: build("e"))  # used last: kept
    shared.shared_graph(one, "more", lambda: build("f"))  # the fourth: the least recently used goes
    assert len(shared._GRAPHS) == 3 and shared.shared_graph(two, "k", lambda: build("g")) is a
    assert shared.shared_graph(fixed, "k", lambda: build("h")) == ("h",) and built == ["a", "c", "d", "f", "h"]
    copy = dataclasses.replace(one)  # not made by build_model: nothing shared, nothing kept
    assert shared.shared_graph(copy, "k", lambda: build("i")) == ("i",) and len(shared._GRAPHS) == 3
    shared.forget_models()
    assert len(shared._GRAPHS) == 0
