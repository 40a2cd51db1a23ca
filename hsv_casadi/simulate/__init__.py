"""Flying a maneuver on the nonlinear plant: ``simulate(model, controller, maneuver)``.

* :mod:`~hsv_casadi.simulate.plant`: the RK4 plant, its limits (validity margins and bounds)
  and outputs (V, Mach, q-bar, n_z, gamma);
* :mod:`~hsv_casadi.simulate.controllers`: ``build_controller(kind, ...)`` for the CLI's kinds;
* :mod:`~hsv_casadi.simulate.run`: ``simulate``, the closed loop, stopping where the plant
  leaves the valid region;
* :mod:`~hsv_casadi.simulate.history`: the time history as an ``xarray.Dataset`` and its files.

User documentation: docs/simulate.md.
"""

from hsv_casadi.simulate.controllers import KINDS, SimulatedController, build_controller, schedule_for
from hsv_casadi.simulate.history import check_output, violation_text, write
from hsv_casadi.simulate.plant import OUTPUTS, plant_functions
from hsv_casadi.simulate.run import Progress, simulate, start_trim

__all__ = [
    "KINDS",
    "OUTPUTS",
    "Progress",
    "SimulatedController",
    "build_controller",
    "check_output",
    "plant_functions",
    "schedule_for",
    "simulate",
    "start_trim",
    "violation_text",
    "write",
]
