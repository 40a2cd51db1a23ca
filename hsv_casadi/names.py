"""The names the package's inputs accept, defined once and importable without numpy or CasADi.

The modules that act on these names (the model, the trims, the sweeps, the schedules, the
controllers, the maneuvers) import them from here, and so does the command line's parser: its
``--help`` and its argument errors list them without loading the numerical stack
(docs/conventions.md, "Start-up").
"""

from __future__ import annotations

from typing import Literal

#: The force scales at the end of the model's p (k_aero, k_thrust, k_exhaust): factors on the
#: aerodynamic, engine-thrust and exhaust-gas parts of every load.
FORCE_SCALES = ("k_aero", "k_thrust", "k_exhaust")
#: Vehicle parameters a sweep or a Monte Carlo may vary, entries of every model's p in this order:
#: name -> (dataclass field path, dimension, default unit).
VEHICLE_PARAMETERS: dict[str, tuple[str, str | None, str]] = {
    "mass": ("mass.mass", None, "slug/ft"),
    "Iyy": ("mass.Iyy", None, "slug*ft^2/ft"),
    "x_cg": ("geometry.x_cg", "length", "ft"),
    "omega": ("elastic.omega", None, "rad/s"),
    "zeta": ("elastic.zeta", None, "-"),
    "m_bar": ("elastic.m_bar", None, "slug*ft^2/ft"),
}
#: What chooses a trim with a free degree; "none" asks for a square specification.
TRIM_OBJECTIVES = ("min-control", "min-fuel", "none")
#: The objectives of the batched (sweep and schedule) trims: a sweep point always has its free degree.
SWEEP_OBJECTIVES = TRIM_OBJECTIVES[:2]

Kind = Literal["lqr", "mpc", "lpv-mpc", "nmpc"]
#: The tracking controllers (docs/mpc.md).
CONTROLLER_KINDS: tuple[Kind, ...] = ("lqr", "mpc", "lpv-mpc", "nmpc")
#: What a simulation can be flown with: a controller, or "none" (the trim's inputs held).
SIMULATION_KINDS = (*CONTROLLER_KINDS, "none")

#: How a Monte Carlo draws its plants (docs/montecarlo.md).
DISTRIBUTIONS = ("uniform", "normal", "lhs")

#: How a schedule interpolates between its nodes (docs/schedule.md).
INTERPOLATION_METHODS = ("linear", "bspline")

#: The command line's altitude and speed steps: (top rate, time constant [s]) of their smooth
#: ramps, altitude [ft/s] and speed [ft/s^2] (docs/simulate.md).
STEP_SHAPES: dict[str, tuple[float, float]] = {"h": (80.0, 13.0), "V": (6.0, 5.0)}

__all__ = ["CONTROLLER_KINDS", "DISTRIBUTIONS", "FORCE_SCALES", "INTERPOLATION_METHODS", "SIMULATION_KINDS",
           "STEP_SHAPES", "SWEEP_OBJECTIVES", "TRIM_OBJECTIVES", "VEHICLE_PARAMETERS", "Kind"]
