"""A process keeps one model per case, freestream mode and code-generation cache: asked again, it
returns the model it built (the command line called in-process, a sweep's worker), a different
case or mode or cache a model of its own; the last few kept."""

from __future__ import annotations

import pytest

import hsv_casadi.model.shared as shared
from hsv_casadi.errors import InputError
from hsv_casadi.parameters import vehicle_with


def test_the_same_case_gets_the_same_model_and_another_its_own(paper_vehicle, monkeypatch, tmp_path):
    model = shared.shared_model(paper_vehicle)
    assert shared.shared_model(paper_vehicle) is model
    rebuilt_case = vehicle_with(paper_vehicle, {})  # equal content, another object: the same model
    assert shared.shared_model(rebuilt_case) is model
    other = vehicle_with(paper_vehicle, {"Iyy": 1.05 * paper_vehicle.mass.Iyy})
    assert shared.shared_model(other) is not model
    assert shared.shared_model(paper_vehicle, freestream="fixed") is not model
    assert shared.shared_model(paper_vehicle, freestream="fixed") is shared.shared_model(paper_vehicle, "fixed")
    monkeypatch.setenv("HSV_CASADI_CACHE", str(tmp_path / "elsewhere"))
    assert shared.shared_model(paper_vehicle) is not model  # its compiled tools came from the other cache


def test_only_the_last_models_are_kept(paper_vehicle, monkeypatch):
    monkeypatch.setattr(shared, "MAX_MODELS", 2)
    monkeypatch.setattr(shared, "_MODELS", type(shared._MODELS)())
    first = shared.shared_model(paper_vehicle)
    shared.shared_model(paper_vehicle, "fixed")
    assert shared.shared_model(paper_vehicle) is first  # used last now
    shared.shared_model(vehicle_with(paper_vehicle, {"omega": 19.0}))
    assert len(shared._MODELS) == 2
    assert shared.shared_model(paper_vehicle) is first  # the fixed-freestream model went
    assert shared.shared_model(paper_vehicle, "fixed") is not None and len(shared._MODELS) == 2


def test_an_unknown_freestream_mode_is_refused_naming_it(paper_vehicle):
    with pytest.raises(InputError, match="windtunnel"):
        shared.shared_model(paper_vehicle, "windtunnel")


def test_the_command_line_in_process_trims_on_the_kept_model(cli, monkeypatch):
    import hsv_casadi.cli.conditions as conditions

    built = []
    real = shared.build_model
    monkeypatch.setattr(shared, "build_model", lambda *a, **k: built.append(1) or real(*a, **k))
    monkeypatch.setattr(shared, "_MODELS", type(shared._MODELS)())
    assert conditions.shared_model is shared.shared_model
    for altitude in ("85kft", "86kft"):
        run = cli("trim", "--mach", "8", "--altitude", altitude)
        assert run.code == 0, run.err
    assert built == [1]


def test_a_kept_model_trims_on_the_vm_when_generated_c_is_off(paper_atm_model):
    """A model keeps one Trimmer per code-generation setting: a trim with generated C off runs on
    the VM even after trims with it on (a Trimmer's Functions bind compiled C or the VM once)."""
    from hsv_casadi.codegen import use_generated_c
    from hsv_casadi.trim.solve import trimmer_for

    on = trimmer_for(paper_atm_model)
    with use_generated_c(False):
        off = trimmer_for(paper_atm_model)
        assert off is not on and trimmer_for(paper_atm_model) is off
    assert trimmer_for(paper_atm_model) is on
