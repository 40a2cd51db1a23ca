"""Units at the edges: the only module that knows about non-internal units.

Inside hsv_casadi every number is in the paper's US customary system
(Chavez & Schmidt 1994): ft, s, slug, lbf, degree Rankine, psf, angles in rad,
and everything per ft of vehicle width.  Case files and command-line values carry a
unit suffix (``85000ft``, ``25.9km``, ``3deg``, ``2000R``); this module turns them
into internal values and back (docs/conventions.md §3).

Each unit maps to ``(dimension, factor)`` with ``internal = factor * value``.
Temperatures are absolute scales (R, K) only, so the same factor serves a
temperature and a temperature rise; offset scales (degF, degC) are refused.
"""

from __future__ import annotations

import math
import re

from hsv_casadi.errors import UnitError

FT_PER_M = 1.0 / 0.3048
SLUG_PER_KG = 1.0 / 14.59390293720636
LBF_PER_N = 1.0 / 4.4482216152605
PSF_PER_PA = LBF_PER_N / FT_PER_M**2
RANKINE_PER_KELVIN = 1.8

#: Internal unit of each dimension, as printed in tables.
INTERNAL_UNIT: dict[str, str] = {
    "length": "ft",
    "angle": "rad",
    "temperature": "R",
    "pressure": "psf",
    "velocity": "ft/s",
    "acceleration": "ft/s^2",
    "angular_rate": "rad/s",
    "angular_acceleration": "rad/s^2",
    "mass_per_width": "slug/ft",
    "inertia_per_width": "slug*ft^2/ft",
    "gas_constant": "ft^2/(s^2*R)",
    "dimensionless": "-",
    "time": "s",
}

#: unit suffix -> (dimension, factor to the internal unit)
UNITS: dict[str, tuple[str, float]] = {
    "ft": ("length", 1.0),
    "m": ("length", FT_PER_M),
    "km": ("length", 1000.0 * FT_PER_M),
    "in": ("length", 1.0 / 12.0),
    "kft": ("length", 1000.0),
    "rad": ("angle", 1.0),
    "deg": ("angle", math.pi / 180.0),
    "R": ("temperature", 1.0),
    "K": ("temperature", RANKINE_PER_KELVIN),
    "psf": ("pressure", 1.0),
    "Pa": ("pressure", PSF_PER_PA),
    "kPa": ("pressure", 1000.0 * PSF_PER_PA),
    "psi": ("pressure", 144.0),
    "ft_per_s": ("velocity", 1.0),
    "m_per_s": ("velocity", FT_PER_M),
    "ft_per_s2": ("acceleration", 1.0),
    "m_per_s2": ("acceleration", FT_PER_M),
    "rad_per_s": ("angular_rate", 1.0),
    "deg_per_s": ("angular_rate", math.pi / 180.0),
    "Hz": ("angular_rate", 2.0 * math.pi),
    "rad_per_s2": ("angular_acceleration", 1.0),
    "deg_per_s2": ("angular_acceleration", math.pi / 180.0),
    "slug_per_ft": ("mass_per_width", 1.0),
    "kg_per_m": ("mass_per_width", SLUG_PER_KG / FT_PER_M),
    "slug_ft2_per_ft": ("inertia_per_width", 1.0),
    "kg_m2_per_m": ("inertia_per_width", SLUG_PER_KG * FT_PER_M),
    "ft2_per_s2_R": ("gas_constant", 1.0),
    "J_per_kg_K": ("gas_constant", FT_PER_M**2 / RANKINE_PER_KELVIN),
    "s": ("time", 1.0),
    "ms": ("time", 1e-3),
}

#: Spellings accepted on the command line besides the suffixes above.
ALIASES: dict[str, str] = {
    "feet": "ft",
    "°": "deg",
    "degR": "R",
    "°R": "R",
    "ft/s": "ft_per_s",
    "m/s": "m_per_s",
    "deg/s": "deg_per_s",
    "rad/s": "rad_per_s",
    "deg/s2": "deg_per_s2",
    "rad/s2": "rad_per_s2",
    "ft/s2": "ft_per_s2",
    "m/s2": "m_per_s2",
    "lb/ft2": "psf",
    "lbf/ft2": "psf",
}

_QUANTITY = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([^\d\s].*?)?\s*$")


def _a(word: str) -> str:
    return ("an " if word[:1] in "aeiou" else "a ") + word


def units_of(dimension: str) -> list[str]:
    """The unit suffixes accepted for ``dimension``."""
    return [u for u, (d, _) in UNITS.items() if d == dimension]


def factor(unit: str, dimension: str, *, what: str = "value", argument: str | None = None) -> float:
    """Factor that converts ``unit`` to the internal unit of ``dimension``.

    A UnitError's message starts with ``what``; its ``argument`` is ``argument`` (default: ``what``).
    """
    argument = what if argument is None else argument
    unit = ALIASES.get(unit, unit)
    if unit not in UNITS:
        raise UnitError(
            f"{what}: unknown unit {unit!r}; {_a(dimension.replace('_', ' '))} takes "
            + ", ".join(units_of(dimension)), argument=argument
        )
    dim, fac = UNITS[unit]
    if dim != dimension:
        raise UnitError(
            f"{what}: unit {unit!r} is {_a(dim.replace('_', ' '))}, not "
            f"{_a(dimension.replace('_', ' '))} ({', '.join(units_of(dimension))})", argument=argument
        )
    return fac


def to_internal(value: float, unit: str, dimension: str, *, what: str = "value",
                argument: str | None = None) -> float:
    """``value`` in ``unit`` expressed in the internal unit of ``dimension``."""
    return float(value) * factor(unit, dimension, what=what, argument=argument)


def from_internal(value: float, unit: str, dimension: str) -> float:
    """An internal value expressed in ``unit``."""
    return float(value) / factor(unit, dimension)


def parse_quantity(text: str, dimension: str, default_unit: str, *, what: str = "value") -> float:
    """Parse ``"85000ft"``, ``"25.9 km"``, ``"3deg"`` or a bare number into internal units.

    A bare number is in ``default_unit`` (the unit shown in ``--help``).
    """
    match = _QUANTITY.match(str(text))
    if not match:
        raise UnitError(
            f"{what}: cannot read {text!r} as a number with an optional unit "
            f"(e.g. 12{default_unit})", argument=what
        )
    number, unit = match.groups()
    value = to_internal(float(number), unit or default_unit, dimension, what=f"{what} {text!r}", argument=what)
    if not math.isfinite(value):
        raise UnitError(f"{what}: {text!r} is not a finite number", argument=what)
    return value
