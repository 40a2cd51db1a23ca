"""The Chavez & Schmidt (1994) vehicle as one CasADi graph: one module per physical subsystem."""

from hsv_casadi.model.vehicle import (
    CONTROLS,
    LOADS,
    PARTS,
    STATES,
    Loads,
    VehicleModel,
    build_model,
    check_validity,
)

__all__ = ["CONTROLS", "LOADS", "PARTS", "STATES", "Loads", "VehicleModel", "build_model", "check_validity"]
