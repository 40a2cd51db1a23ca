"""Where the model is valid, and the bounds and scales of its variables: data the model carries.

The model function f is a pure, smooth graph; it is physics only where every margin of
:data:`CONSTRAINTS` is >= 0 (docs/conventions.md, "Validity"). The margins are built here,
once, from the graph's own stations and checks, with the case's ``[limits]`` margins:

==============================  =========================================  ======  ==============
name                            margin (>= 0 where valid)                  unit    paper
==============================  =========================================  ======  ==============
``inlet_supersonic``            M1 - 1                                     -       Eq. (9)
``diffuser_started``            A_D A(M1) / A(1 + eps_d) - 1               -       Eqs. (17)-(19)
``combustor_unchoked``          1 - c / G(1 + eps_c)                       -       Eqs. (20)-(22)
``plume_underexpanded``         Pe/P_inf - (1 + eps_p)                     -       Eq. (53)
``forebody_compression``        theta_L - theta_L,min                      rad     Eq. (7)
``forebody_below_normal``       pi/2 - theta_L                             rad     Eq. (7)
``control_surface_compression`` alpha + delta - (alpha + delta)_min        rad     Eqs. (10b)-(12b)
``altitude_above_floor``        h - 0 (atmosphere models only)             ft      US 1976
``altitude_below_ceiling``      86 km - h (atmosphere models only)         ft      US 1976
==============================  =========================================  ======  ==============

The diffuser and combustor margins are written in the area and Rayleigh functions rather
than as M2 - (1 + eps), M3 - (1 + eps): the same sets, but smooth and free of the
inversion's accuracy near M = 1, so an optimiser can sit on them. ``diffuser_started`` >= 0
holds exactly when M2 >= 1 + eps_d, ``combustor_unchoked`` >= 0 when M3 >= 1 + eps_c.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

from hsv_casadi.atmosphere import H_MAX_FT, H_MIN_FT
from hsv_casadi.model.gasdynamics import area_ratio, rayleigh_choke_value
from hsv_casadi.model.gasdynamics import rayleigh_G as rayleigh_g
from hsv_casadi.parameters import Limits

#: name -> (definition, unit, the scale an optimiser divides it by)
CONSTRAINT_TABLE: dict[str, tuple[str, str, float]] = {
    "inlet_supersonic": ("M1 - 1: supersonic flow at the engine inlet", "-", 1.0),
    "diffuser_started": ("A_D A(M1)/A(1 + diffuser_margin) - 1: started diffuser, M2 >= 1 + diffuser_margin",
                         "-", 1.0),
    "combustor_unchoked": ("1 - c/G(1 + choke_margin): combustor not thermally choked, M3 >= 1 + choke_margin",
                           "-", 1.0),
    "plume_underexpanded": ("Pe/P_inf - (1 + plume_margin): under-expanded exhaust", "-", 1.0),
    "forebody_compression": ("theta_L - theta_L_min: Newtonian compression on the fore-body", "rad", 0.1),
    "forebody_below_normal": ("pi/2 - theta_L: fore-body flow deflection below 90 deg", "rad", 0.1),
    "control_surface_compression": ("alpha + delta - plate_deflection_min: Newtonian control surface",
                                    "rad", 0.1),
    "altitude_above_floor": ("h - 0 ft: inside the US 1976 atmosphere", "ft", 1e4),
    "altitude_below_ceiling": ("86 km - h: inside the US 1976 atmosphere", "ft", 1e4),
}
CONSTRAINTS = tuple(CONSTRAINT_TABLE)
#: The constraints of a fixed-freestream model (altitude does not enter its physics).
FIXED_FREESTREAM_CONSTRAINTS = CONSTRAINTS[:-2]

#: Largest |pitch rate| of a trim [rad/s], and of eta_dot [1/s].
Q_MAX = 1.0
ETA_DOT_MAX = 50.0

#: Typical magnitude of each state and control, internal units: the variable scales of every
#: NLP and Newton path (w = s * w_hat), of the min-control objective and of MPC scaling. The one
#: definition; a model carries it as ``variable_scales``.
VARIABLE_SCALES: dict[str, float] = {
    "h": 1e4, "u": 1e3, "alpha": 0.1, "theta": 0.1, "q": 0.01, "eta": 1.0, "eta_dot": 1.0,
    "delta": 0.1, "A_D": 0.1, "T0": 1e3,
}


def variable_scales(names: Iterable[str]) -> np.ndarray:
    """The :data:`VARIABLE_SCALES` of the named states and controls, in order."""
    return np.array([VARIABLE_SCALES[n] for n in names], dtype=float)


def variable_bounds(limits: Limits, *, atmosphere: bool) -> dict[str, tuple[float, float]]:
    """(lower, upper) of every state and control, internal units, from the case's ``[limits]``.

    The speed's bounds are the trim's business (it pins V); here u >= 0 only. The altitude
    is bounded by the atmosphere's range in an atmosphere model, unbounded otherwise.
    """
    lim = limits
    h = (H_MIN_FT, H_MAX_FT) if atmosphere else (-math.inf, math.inf)
    return {
        "h": h,
        "u": (0.0, math.inf),
        "alpha": (lim.alpha_min, lim.alpha_max),
        "theta": (-math.pi / 2, math.pi / 2),
        "q": (-Q_MAX, Q_MAX),
        "eta": (-lim.eta_max, lim.eta_max),
        "eta_dot": (-ETA_DOT_MAX, ETA_DOT_MAX),
        "delta": (lim.delta_min, lim.delta_max),
        "A_D": (lim.A_D_min, lim.A_D_max),
        "T0": (0.0, lim.T0_max),
    }


def constraint_margins(checks: Mapping[str, Any], h: Any, limits: Limits, gamma: float, *,
                       atmosphere: bool) -> list[Any]:
    """The margins of :data:`CONSTRAINTS` (fixed mode: without the altitude rows), from the
    ``checks`` of the loads graph; CasADi-compatible values in, the same out."""
    lim = limits
    c_comb = rayleigh_choke_value(gamma) * (1.0 - checks["choke_margin"])
    margins = [
        checks["inlet_mach"] - 1.0,
        (checks["diffuser_start_margin"] + 1.0) / area_ratio(1.0 + lim.diffuser_margin, gamma) - 1.0,
        1.0 - c_comb / rayleigh_g(1.0 + lim.choke_margin, gamma),
        checks["pressure_ratio"] - (1.0 + lim.plume_margin),
        checks["theta_L"] - lim.theta_L_min,
        math.pi / 2 - checks["theta_L"],
        checks["plate_deflection"] - lim.plate_deflection_min,
    ]
    if atmosphere:
        margins += [h - H_MIN_FT, H_MAX_FT - h]
    return margins
