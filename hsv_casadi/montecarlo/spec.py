"""What a Monte Carlo flies: the maneuver, the controller, the uncertain parameters and the draws.

An :class:`Uncertain` parameter is an entry of the plant's p: a force scale (``k_aero``,
``k_thrust``, ``k_exhaust``; :data:`hsv_casadi.names.FORCE_SCALES`) or a vehicle parameter
(``mass``, ``Iyy``, ``x_cg``, ``omega``, ``zeta``, ``m_bar``;
:data:`hsv_casadi.names.VEHICLE_PARAMETERS`), over a range ``[low, high]`` in internal units.
The controller always has the nominal model; only the plant is drawn.

The draws (:meth:`MonteCarloSpec.draws`) are a function of the specification alone (seed,
number of runs, ranges, distribution), computed whole in every process: a run's plant is the
same whatever the number of workers or chunks. ``uniform`` and ``normal`` take the rows of one
``numpy.random.default_rng(seed)`` stream, so the first k runs are the same for any number of
runs >= k; ``normal`` is centred on the range with a standard deviation of a quarter of it,
truncated to the range (a draw never leaves the box the worst-case search works in); ``lhs`` is
a Latin hypercube over the whole set of runs (scipy's ``qmc.LatinHypercube``, seeded).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hsv_casadi.errors import InputError
from hsv_casadi.maneuver import Maneuver
from hsv_casadi.names import DISTRIBUTIONS, FORCE_SCALES, SIMULATION_KINDS, VEHICLE_PARAMETERS
from hsv_casadi.parameters import Vehicle, case_hash, vehicle_parameter_problem, vehicle_value
from hsv_casadi.units import parse_quantity

#: Every name a Monte Carlo can draw.
UNCERTAIN_NAMES = (*FORCE_SCALES, *VEHICLE_PARAMETERS)
#: Parameters that must stay positive (every one but the mass centre's station and the damping,
#: which must stay non-negative).
_NON_NEGATIVE = ("zeta",)
_SIGNED = ("x_cg",)
#: Runs per chunk (the checkpoint unit and the progress step) unless given: a run is seconds to minutes.
DEFAULT_CHUNK = 1
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class Uncertain:
    """One drawn parameter: ``name`` (:data:`UNCERTAIN_NAMES`) over ``[low, high]``, internal units."""

    name: str
    low: float
    high: float

    def __post_init__(self) -> None:
        if self.name not in UNCERTAIN_NAMES:
            raise InputError(f"uncertain parameter {self.name!r}: unknown; use one of {', '.join(UNCERTAIN_NAMES)}",
                             argument="uncertain", key=self.name)
        lo, hi = float(self.low), float(self.high)
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise InputError(f"uncertain {self.name}: the range [{lo:g}, {hi:g}] must be finite",
                             argument="uncertain", key=self.name)
        if not hi > lo:
            raise InputError(f"uncertain {self.name}: the range [{lo:g}, {hi:g}] is empty; give low < high",
                             argument="uncertain", key=self.name)
        if self.name in _NON_NEGATIVE and lo < 0.0:
            raise InputError(f"uncertain {self.name}: the range [{lo:g}, {hi:g}] goes below 0",
                             argument="uncertain", key=self.name)
        if self.name not in _NON_NEGATIVE + _SIGNED and not lo > 0.0:
            raise InputError(f"uncertain {self.name}: the range [{lo:g}, {hi:g}] must stay above 0",
                             argument="uncertain", key=self.name)

    @property
    def unit(self) -> str:
        """The parameter's internal unit ("1" for the force scales and the damping ratio)."""
        if self.name in FORCE_SCALES:
            return "1"
        unit = VEHICLE_PARAMETERS[self.name][2]
        return "1" if unit == "-" else unit


def nominal_value(vehicle: Vehicle, name: str) -> float:
    """The case's value of a drawable parameter (1 for a force scale)."""
    return 1.0 if name in FORCE_SCALES else vehicle_value(vehicle, name)


_RELATIVE = re.compile(r"^\s*(?:\+-|±)\s*([0-9.eE+-]+)\s*%\s*$")


def parse_uncertain(text: str, vehicle: Vehicle) -> Uncertain:
    """``NAME=LOW:HIGH`` (each value a number in the internal unit, or with a unit where the
    parameter has a dimension: ``x_cg=90ft:95ft``) or ``NAME=+-P%`` (the case's value +- P %)."""
    if "=" not in text:
        raise InputError(f"uncertain {text!r}: expected NAME=LOW:HIGH or NAME=+-P% (names: "
                         f"{', '.join(UNCERTAIN_NAMES)})", argument="uncertain")
    name, _, rng = (s.strip() for s in text.partition("="))
    if name not in UNCERTAIN_NAMES:
        raise InputError(f"uncertain {name!r}: unknown; use one of {', '.join(UNCERTAIN_NAMES)}",
                         argument="uncertain", key=name)
    rel = _RELATIVE.match(rng)
    if rel:
        try:
            pct = float(rel.group(1))
        except ValueError:
            pct = math.nan
        if not (math.isfinite(pct) and 0.0 < pct < 100.0):
            raise InputError(f"uncertain {name}={rng}: the percentage must be in (0, 100)", argument="uncertain",
                             key=name)
        nom = nominal_value(vehicle, name)
        lo, hi = sorted((nom * (1.0 - pct / 100.0), nom * (1.0 + pct / 100.0)))
        return Uncertain(name, lo, hi)
    parts = rng.split(":")
    if len(parts) != 2:
        raise InputError(f"uncertain {name}={rng}: expected LOW:HIGH or +-P%", argument="uncertain", key=name)
    dim = None if name in FORCE_SCALES else VEHICLE_PARAMETERS[name][1]
    unit = "-" if name in FORCE_SCALES else VEHICLE_PARAMETERS[name][2]
    values = []
    for part in parts:
        if dim is None:
            try:
                v = float(part)
            except ValueError:
                raise InputError(f"uncertain {name}={rng}: {part!r} is not a number", argument="uncertain",
                                 key=name) from None
        else:
            v = parse_quantity(part, dim, default_unit=unit, what=f"uncertain {name}")
        values.append(v)
    return Uncertain(name, values[0], values[1])


@dataclass(frozen=True)
class MonteCarloSpec:
    """A Monte Carlo: ``runs`` plants drawn from ``uncertain`` (``distribution``, ``seed``), each
    flying ``maneuver`` with a ``controller`` of the nominal ``vehicle``; ``chunk`` runs per
    checkpoint; ``keep_histories``: every run's time history in the result too."""

    maneuver: Maneuver
    controller: str
    vehicle: Vehicle
    uncertain: tuple[Uncertain, ...]
    runs: int
    seed: int = 1
    distribution: str = "uniform"
    chunk: int = DEFAULT_CHUNK
    keep_histories: bool = False
    _cache: dict[str, Any] = field(default_factory=dict, compare=False, repr=False, hash=False)

    def __post_init__(self) -> None:
        if self.controller not in SIMULATION_KINDS:
            raise InputError(f"controller {self.controller!r}: unknown; use one of {', '.join(SIMULATION_KINDS)}",
                             argument="controller")
        if isinstance(self.runs, bool) or not isinstance(self.runs, int) or not 1 <= self.runs <= MAX_RUNS:
            raise InputError(f"runs = {self.runs!r}: a whole number from 1 to {MAX_RUNS:,}", argument="runs")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise InputError(f"seed = {self.seed!r}: a whole number >= 0", argument="seed")
        if self.distribution not in DISTRIBUTIONS:
            raise InputError(f"distribution {self.distribution!r}: use one of {', '.join(DISTRIBUTIONS)}",
                             argument="distribution")
        if isinstance(self.chunk, bool) or not isinstance(self.chunk, int) or self.chunk < 1:
            raise InputError(f"chunk = {self.chunk!r}: a whole number >= 1", argument="chunk")
        if not isinstance(self.keep_histories, bool):
            raise InputError(f"keep_histories = {self.keep_histories!r}: True or False", argument="keep_histories")
        if not self.uncertain:
            raise InputError("no uncertain parameter: give at least one (e.g. k_aero=0.9:1.1)", argument="uncertain")
        for u in self.uncertain:  # both ends a vehicle a case file could describe
            if u.name in VEHICLE_PARAMETERS:
                for end in (u.low, u.high):
                    problem = vehicle_parameter_problem(self.vehicle, u.name, end)
                    if problem is not None:
                        other, reason = problem
                        where = reason if other is None else f"at {end:g} the case's {other} = {reason}"
                        raise InputError(f"uncertain {u.name}: the range [{u.low:g}, {u.high:g}] leaves the "
                                         f"vehicle's limits: {where}", argument="uncertain", key=u.name)
        names = [u.name for u in self.uncertain]
        if len(set(names)) != len(names):
            raise InputError(f"uncertain: {', '.join(sorted({n for n in names if names.count(n) > 1}))} given twice",
                             argument="uncertain")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(u.name for u in self.uncertain)

    @property
    def size(self) -> int:
        return self.runs

    def chunks(self) -> list[tuple[int, int]]:
        """[start, stop) of each chunk of runs, fixed by the specification."""
        return [(a, min(a + self.chunk, self.runs)) for a in range(0, self.runs, self.chunk)]

    def draws(self) -> np.ndarray:
        """(runs, parameters) of drawn values, internal units (see the module docstring)."""
        cached = self._cache.get("draws")
        if cached is not None:
            return np.array(cached)
        d, n = len(self.uncertain), self.runs
        if self.distribution == "lhs":
            from scipy.stats import qmc

            unit = qmc.LatinHypercube(d=d, seed=np.random.default_rng(self.seed)).random(n)
        else:
            rng = np.random.default_rng(self.seed)
            unit = rng.random((n, d))
            if self.distribution == "normal":  # N(centre, (range/4)^2) truncated to the range: by inversion
                from scipy.stats import truncnorm

                unit = 0.5 + 0.25 * truncnorm.ppf(unit, -2.0, 2.0)
        lo = np.array([u.low for u in self.uncertain])
        hi = np.array([u.high for u in self.uncertain])
        values = lo + unit * (hi - lo)
        self._cache["draws"] = values
        return np.array(values)

    def description(self) -> dict[str, Any]:
        """The specification as plain JSON (internal units), stored in the output's attributes."""
        return {
            "maneuver": self.maneuver.name, "maneuver_definition": repr(self.maneuver), "controller": self.controller,
            "case": self.vehicle.name, "runs": self.runs, "seed": self.seed, "distribution": self.distribution,
            "uncertain": [[u.name, u.low, u.high] for u in self.uncertain], "chunk": self.chunk,
            "keep_histories": self.keep_histories,
        }

    def key(self) -> str:
        """A hash of the specification and the case's contents (names the checkpoints)."""
        h = hashlib.sha256(json.dumps(self.description(), sort_keys=True).encode())
        h.update(case_hash(self.vehicle).encode())
        return h.hexdigest()[:16]


__all__ = ["DEFAULT_CHUNK", "DISTRIBUTIONS", "UNCERTAIN_NAMES", "MonteCarloSpec", "Uncertain", "nominal_value",
           "parse_uncertain"]
