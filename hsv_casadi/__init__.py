"""hsv_casadi: trim and linearisation of the Chavez & Schmidt (1994) hypersonic vehicle on CasADi.

The public API; everything a user needs is importable from here::

    import hsv_casadi as hsv

    vehicle = hsv.load_case("chavez_schmidt_1994")
    model = hsv.build_model(vehicle)           # US 1976 atmosphere; freestream="fixed": the paper's
    point = hsv.trim(model, hsv.FlightCondition.from_mach_altitude(8.0, 85_000.0))
    lin = hsv.linearize(model, point)          # exact A, B with the operating point

Internal units throughout (ft, s, slug, lbf, R, rad; docs/conventions.md). ``f`` is valid
only where the model's ``constraints`` Function is >= 0 (docs/conventions.md, "Validity").
"""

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
from hsv_casadi.version import __version__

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

