"""hsv_casadi: trim and linearisation of the Chavez & Schmidt (1994) hypersonic vehicle on CasADi.

The public API; everything a user needs is importable from here::

    import hsv_casadi as hsv

    vehicle = hsv.load_case("chavez_schmidt_1994")
    model = hsv.build_model(vehicle)           # US 1976 atmosphere; freestream="fixed": the paper's
    point = hsv.trim(model, hsv.FlightCondition.from_mach_altitude(8.0, 85_000.0))
    lin = hsv.linearize(model, point)          # exact A, B with the operating point

Internal units throughout (ft, s, slug, lbf, R, rad; docs/conventions.md). ``f`` is valid
only where the model's ``constraints`` Function is >= 0 (docs/conventions.md, "Validity").

The names load when first used (``hsv.trim`` imports the trim and its model; ``import hsv_casadi``
alone loads nothing numerical), so that a script or the command line pays only for what it uses.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

from hsv_casadi.version import __version__

if TYPE_CHECKING:  # the same names, for type checkers and editors
    from hsv_casadi.analysis import ClassifiedMode, Mode, ModeClassification, classify_modes, modal_analysis
    from hsv_casadi.analysis.sensitivity import Sensitivity, family_at_trim, force_sensitivity, paper_point_family
    from hsv_casadi.analysis.zeros import Zeros, transmission_zeros
    from hsv_casadi.case_file import list_cases, load_case
    from hsv_casadi.codegen import use_generated_c
    from hsv_casadi.derivatives import Derivatives, stability_derivatives
    from hsv_casadi.errors import (
        AtmosphereError,
        CaseFileError,
        ExecutionError,
        FreestreamModeError,
        InputError,
        ParameterError,
        PhysicsError,
        UnitError,
    )
    from hsv_casadi.flight import FlightCondition, FreestreamMode
    from hsv_casadi.linearize import LinearModel, jacobian_model, linearize, linearize_batch
    from hsv_casadi.maneuver import load_maneuver
    from hsv_casadi.model.vehicle import CONTROLS, STATES, VehicleModel, build_model
    from hsv_casadi.parameters import Controls, EvaluationPoint, Freestream, Vehicle
    from hsv_casadi.schedule import Schedule, schedule
    from hsv_casadi.simulate import simulate
    from hsv_casadi.statespace import nonlinear_state_space, paper_state_space
    from hsv_casadi.sweep import sweep
    from hsv_casadi.trim import (
        RESIDUAL_TOLERANCE,
        Trimmer,
        TrimPoint,
        TrimSpec,
        TrimStatus,
        require_converged,
        steady_spec,
        trim,
    )

#: Every public name, by the module that defines it (imported on first use, :func:`__getattr__`).
_EXPORTS: dict[str, tuple[str, ...]] = {
    "hsv_casadi.analysis": ("ClassifiedMode", "Mode", "ModeClassification", "classify_modes", "modal_analysis"),
    "hsv_casadi.analysis.sensitivity": ("Sensitivity", "family_at_trim", "force_sensitivity", "paper_point_family"),
    "hsv_casadi.analysis.zeros": ("Zeros", "transmission_zeros"),
    "hsv_casadi.case_file": ("list_cases", "load_case"),
    "hsv_casadi.codegen": ("use_generated_c",),
    "hsv_casadi.derivatives": ("Derivatives", "stability_derivatives"),
    "hsv_casadi.errors": ("AtmosphereError", "CaseFileError", "ExecutionError", "FreestreamModeError", "InputError",
                          "ParameterError", "PhysicsError", "UnitError"),
    "hsv_casadi.flight": ("FlightCondition", "FreestreamMode"),
    "hsv_casadi.linearize": ("LinearModel", "jacobian_model", "linearize", "linearize_batch"),
    "hsv_casadi.maneuver": ("load_maneuver",),
    "hsv_casadi.model.vehicle": ("CONTROLS", "STATES", "VehicleModel", "build_model"),
    "hsv_casadi.parameters": ("Controls", "EvaluationPoint", "Freestream", "Vehicle"),
    "hsv_casadi.schedule": ("Schedule", "schedule"),
    "hsv_casadi.simulate": ("simulate",),
    "hsv_casadi.statespace": ("nonlinear_state_space", "paper_state_space"),
    "hsv_casadi.sweep": ("sweep",),
    "hsv_casadi.trim": ("RESIDUAL_TOLERANCE", "Trimmer", "TrimPoint", "TrimSpec", "TrimStatus", "require_converged",
                        "steady_spec", "trim"),
}
_MODULE_OF = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = [
    "CONTROLS",
    "RESIDUAL_TOLERANCE",
    "STATES",
    "AtmosphereError",
    "CaseFileError",
    "ClassifiedMode",
    "Controls",
    "Derivatives",
    "EvaluationPoint",
    "ExecutionError",
    "FlightCondition",
    "Freestream",
    "FreestreamMode",
    "FreestreamModeError",
    "InputError",
    "LinearModel",
    "Mode",
    "ModeClassification",
    "ParameterError",
    "PhysicsError",
    "Schedule",
    "Sensitivity",
    "TrimPoint",
    "TrimSpec",
    "TrimStatus",
    "Trimmer",
    "UnitError",
    "Vehicle",
    "VehicleModel",
    "Zeros",
    "__version__",
    "build_model",
    "classify_modes",
    "family_at_trim",
    "force_sensitivity",
    "jacobian_model",
    "linearize",
    "linearize_batch",
    "list_cases",
    "load_case",
    "load_maneuver",
    "modal_analysis",
    "nonlinear_state_space",
    "paper_point_family",
    "paper_state_space",
    "require_converged",
    "schedule",
    "simulate",
    "stability_derivatives",
    "steady_spec",
    "sweep",
    "transmission_zeros",
    "trim",
    "use_generated_c",
]


class _Package(types.ModuleType):
    """The package module: importing a subpackage that shares a public name (``hsv_casadi.trim``,
    ``.linearize``, ``.sweep``, ``.schedule``, ``.simulate``) does not bind it over that name, so
    ``hsv.trim`` is the function whichever modules were imported first, as the public API says."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _MODULE_OF and isinstance(value, types.ModuleType):
            return  # the import system binding a submodule; the module stays in sys.modules
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str) -> Any:
    """A public name, its module imported on first use (PEP 562) and the value cached here."""
    module = _MODULE_OF.get(name)
    if module is None:
        raise AttributeError(f"module 'hsv_casadi' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
