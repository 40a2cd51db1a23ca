"""hsv_casadi: trim and linearisation of the Chavez & Schmidt (1994) hypersonic vehicle on CasADi.

The public API; everything a user needs is importable from here::

    import hsv_casadi as hsv

    vehicle = hsv.load_case("chavez_schmidt_1994")
    model = hsv.build_model(vehicle, freestream="atmosphere")
    point = hsv.trim(model, hsv.FlightCondition.from_mach_altitude(8.0, 85_000.0))
    lin = hsv.linearize(model, point)          # exact A, B with the operating point

Names are imported on first use, so ``import hsv_casadi`` itself is light. Internal units
throughout (ft, s, slug, lbf, R, rad; docs/conventions.md). ``f`` is valid
only where the model's ``constraints`` Function is >= 0 (docs/conventions.md, "Validity").
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from hsv_casadi.analysis import Mode, modal_analysis
    from hsv_casadi.atmosphere import AtmosphereError
    from hsv_casadi.case_file import CaseFileError, list_cases, load_case
    from hsv_casadi.derivatives import Derivatives, stability_derivatives
    from hsv_casadi.errors import FreestreamModeError, InputError, PhysicsError
    from hsv_casadi.flight import FlightCondition, FreestreamMode
    from hsv_casadi.linearize import LinearModel, jacobian_model, linearize, linearize_batch
    from hsv_casadi.model.vehicle import CONTROLS, STATES, VehicleModel, build_model
    from hsv_casadi.parameters import Controls, Freestream, OperatingPoint, ParameterError, Vehicle
    from hsv_casadi.statespace import nonlinear_state_space, paper_state_space
    from hsv_casadi.trim import RESIDUAL_TOLERANCE, Trimmer, TrimPoint, TrimSpec, require_converged, steady_spec, trim
    from hsv_casadi.units import UnitError

_EXPORTS = {
    "AtmosphereError": "hsv_casadi.atmosphere",
    "CONTROLS": "hsv_casadi.model.vehicle",
    "CaseFileError": "hsv_casadi.case_file",
    "Controls": "hsv_casadi.parameters",
    "Derivatives": "hsv_casadi.derivatives",
    "FlightCondition": "hsv_casadi.flight",
    "Freestream": "hsv_casadi.parameters",
    "FreestreamMode": "hsv_casadi.flight",
    "FreestreamModeError": "hsv_casadi.errors",
    "InputError": "hsv_casadi.errors",
    "LinearModel": "hsv_casadi.linearize",
    "Mode": "hsv_casadi.analysis",
    "OperatingPoint": "hsv_casadi.parameters",
    "ParameterError": "hsv_casadi.parameters",
    "PhysicsError": "hsv_casadi.errors",
    "RESIDUAL_TOLERANCE": "hsv_casadi.trim",
    "STATES": "hsv_casadi.model.vehicle",
    "TrimPoint": "hsv_casadi.trim",
    "TrimSpec": "hsv_casadi.trim",
    "Trimmer": "hsv_casadi.trim",
    "UnitError": "hsv_casadi.units",
    "Vehicle": "hsv_casadi.parameters",
    "VehicleModel": "hsv_casadi.model.vehicle",
    "build_model": "hsv_casadi.model.vehicle",
    "jacobian_model": "hsv_casadi.linearize",
    "linearize": "hsv_casadi.linearize",
    "linearize_batch": "hsv_casadi.linearize",
    "list_cases": "hsv_casadi.case_file",
    "load_case": "hsv_casadi.case_file",
    "modal_analysis": "hsv_casadi.analysis",
    "nonlinear_state_space": "hsv_casadi.statespace",
    "paper_state_space": "hsv_casadi.statespace",
    "require_converged": "hsv_casadi.trim",
    "stability_derivatives": "hsv_casadi.derivatives",
    "steady_spec": "hsv_casadi.trim",
    "trim": "hsv_casadi.trim",
}

__version__ = "0.1.0"

__all__ = [
    "CONTROLS",
    "RESIDUAL_TOLERANCE",
    "STATES",
    "AtmosphereError",
    "CaseFileError",
    "Controls",
    "Derivatives",
    "FlightCondition",
    "Freestream",
    "FreestreamMode",
    "FreestreamModeError",
    "InputError",
    "LinearModel",
    "Mode",
    "OperatingPoint",
    "ParameterError",
    "PhysicsError",
    "TrimPoint",
    "TrimSpec",
    "Trimmer",
    "UnitError",
    "Vehicle",
    "VehicleModel",
    "__version__",
    "build_model",
    "jacobian_model",
    "linearize",
    "linearize_batch",
    "list_cases",
    "load_case",
    "modal_analysis",
    "nonlinear_state_space",
    "paper_state_space",
    "require_converged",
    "stability_derivatives",
    "steady_spec",
    "trim",
]


def __getattr__(name: str) -> Any:
    """Import a public name on first use (``import hsv_casadi`` stays light: no CasADi until needed)."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'hsv_casadi' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
