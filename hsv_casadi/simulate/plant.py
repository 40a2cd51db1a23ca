"""The plant of a simulation: the nonlinear model stepped by RK4, its limits and its outputs.

The step is :func:`hsv_casadi.mpc.discretize.step_function` (``substeps`` classical RK4 steps
of ``xdot = f(x, u, p)`` per sample, the input held), the one the MPC's closed loop
(:func:`hsv_casadi.mpc.simulate.closed_loop`) integrates with. At every sample the plant's
*limits* are evaluated in one call of :func:`limit_function`:

* every validity margin of ``model.constraints`` (docs/conventions.md, "Validity"), >= 0 valid;
* every finite bound of ``model.bounds`` on a state or an input other than the altitude (whose
  bounds are the ``altitude_above_floor`` / ``altitude_below_ceiling`` margins), as
  ``<name>_min = value - lower`` and ``<name>_max = upper - value``, >= 0 held.

The outputs (:func:`output_function`) are the flight speed V, the Mach number, the dynamic
pressure rho V^2 / 2 (of the air, US 1976: the one a flight condition's ``dynamic_pressure`` and
a maneuver's ``dynamic_pressure_psf`` mean), the normal load factor n_z at the mass centre
(:func:`hsv_casadi.mpc.outputs.output_functions`) and the flight-path angle gamma = theta - alpha.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from hsv_casadi.atmosphere import R_AIR
from hsv_casadi.codegen import compiled
from hsv_casadi.errors import FreestreamModeError
from hsv_casadi.flight import FreestreamMode
from hsv_casadi.model.vehicle import CONTROL_UNITS, CONTROLS, STATE_UNITS, STATES, VehicleModel
from hsv_casadi.mpc.discretize import step_function
from hsv_casadi.mpc.outputs import output_functions
from hsv_casadi.trim.result import margin_info

#: The outputs of :func:`output_function`: name -> (unit, long name).
OUTPUTS = {
    "V": ("ft/s", "flight speed"),
    "mach": ("1", "free-stream Mach number"),
    "qbar": ("psf", "dynamic pressure rho V^2 / 2 (US 1976 air)"),
    "nz": ("1", "normal load factor at the mass centre [g]"),
    "gamma": ("rad", "flight-path angle theta - alpha"),
}


@dataclass(frozen=True, eq=False)
class PlantFunctions:
    """What the simulation loop calls: ``step(x, u, p) -> x_next``, ``limits(x, u, p) -> g``,
    ``outputs(x, u, p) -> (V, mach, qbar, nz, gamma)``, and ``sample``: the limits and the step
    in one Function, run in generated C (:func:`hsv_casadi.codegen.compiled`; CasADi's virtual
    machine without a compiler)."""

    step: ca.Function
    limits: ca.Function
    outputs: ca.Function
    sample: ca.Function  #: sample(x, u, p) -> (g, x_next): limits and step in one call, generated C where it can
    limit_names: tuple[str, ...]
    limit_units: tuple[str, ...]  #: internal units, "1" for dimensionless
    limit_definitions: tuple[str, ...]


def _bounded(model: VehicleModel) -> list[tuple[str, int, int, str, float, float]]:
    """(name, 0 state / 1 input, index, unit, lower, upper) of every bounded variable but h."""
    out = []
    for kind, names, units in ((0, STATES, STATE_UNITS), (1, CONTROLS, CONTROL_UNITS)):
        for i, (name, unit) in enumerate(zip(names, units, strict=True)):
            if name == "h":
                continue
            lo, hi = model.bounds[name]
            out.append((name, kind, i, unit, lo, hi))
    return out


def limit_function(model: VehicleModel) -> tuple[ca.Function, tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
    """``limits(x, u, p)``: the validity margins, then the bound margins (see the module
    docstring), with their names, units and definitions; built once per model."""

    def build() -> tuple[ca.Function, tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
        x = ca.SX.sym("x", len(STATES))
        u = ca.SX.sym("u", len(CONTROLS))
        p = ca.SX.sym("p", len(model.p_names))
        rows = [model.constraints(x, u, p)]
        names = list(model.constraint_names)
        units = ["1" if unit == "-" else unit for unit in model.constraint_units]
        definitions = [margin_info(n)[0] for n in model.constraint_names]
        for name, kind, i, unit, lo, hi in _bounded(model):
            value = (x, u)[kind][i]
            for side, bound, expr in (("min", lo, value - lo), ("max", hi, hi - value)):
                if math.isfinite(bound):
                    rows.append(expr)
                    names.append(f"{name}_{side}")
                    units.append("1" if unit == "-" else unit)
                    definitions.append(f"{name} - {bound:g}" if side == "min" else f"{bound:g} - {name}")
        fn = ca.Function("limits", [x, u, p], [ca.vertcat(*rows)], ["x", "u", "p"], ["g"])
        return fn, tuple(names), tuple(units), tuple(definitions)

    return model.derived(("simulate_limits",), build)


def output_function(model: VehicleModel) -> ca.Function:
    """``outputs(x, u, p) -> V, mach, qbar, nz, gamma`` (see :data:`OUTPUTS`); built once per model."""

    def build() -> ca.Function:
        x = ca.SX.sym("x", len(STATES))
        u = ca.SX.sym("u", len(CONTROLS))
        p = ca.SX.sym("p", len(model.p_names))
        out = model.outputs(x=x, u=u, p=p)
        P_inf, T_inf = out["fs"][0], out["fs"][1]
        V = out["V"]
        qbar = 0.5 * P_inf / (R_AIR * T_inf) * V**2
        nz = output_functions(model)["load_factor"](x, u, p)
        gamma = x[STATES.index("theta")] - x[STATES.index("alpha")]
        return ca.Function("outputs", [x, u, p], ca.cse([V, out["mach"], qbar, nz, gamma]), ["x", "u", "p"],
                           list(OUTPUTS))

    return model.derived(("simulate_outputs",), build)


def plant_functions(model: VehicleModel, dt: float, substeps: int, *, generated: bool = True) -> PlantFunctions:
    """The plant's Functions for a sample time ``dt`` [s] and ``substeps`` RK4 steps per sample
    (``generated=False``: ``sample`` on CasADi's virtual machine, nothing compiled).

    The model must take its freestream from the atmosphere (a maneuver changes the altitude).
    """
    if model.freestream_mode != FreestreamMode.ATMOSPHERE:
        raise FreestreamModeError("a simulation flies through the atmosphere: build the model with "
                                  "build_model(vehicle, freestream='atmosphere') (the default)", argument="model")
    limits, names, units, definitions = limit_function(model)
    step = step_function(model, dt, substeps)

    def build() -> ca.Function:
        x = ca.SX.sym("x", len(STATES))
        u = ca.SX.sym("u", len(CONTROLS))
        p = ca.SX.sym("p", len(model.p_names))
        return ca.Function("plant_sample", [x, u, p], [limits(x, u, p), step(x, u, p)], ["x", "u", "p"],
                           ["g", "x_next"])

    sample = model.derived(("simulate_sample", float(dt), substeps), build)
    if generated:
        sample = compiled(sample)
    return PlantFunctions(step, limits, output_function(model), sample, names, units, definitions)


__all__ = ["OUTPUTS", "PlantFunctions", "limit_function", "output_function", "plant_functions"]
