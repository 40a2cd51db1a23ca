"""Maneuver files: TOML under ``trim_cases/maneuvers/``, found by stem or by path, like case files.

A maneuver file has the tables ``[source]`` (a ``description``), ``[start]``, ``[run]`` and one
``[reference.<signal>]`` per commanded signal (``h``, ``V``, ``gamma``); a dimensional key
ends in its unit (``altitude_ft``, ``dt_s``, ``rate_ft_per_s2``), as in the case files::

    [start]
    mach = 8.0
    altitude_ft = 85000.0          # or dynamic_pressure_psf
    flight_path_deg = 0.0          # optional, the start trim's
    objective = "min-control"      # optional: min-control, min-fuel, none
    case = "chavez_schmidt_1994"   # optional: the vehicle's case file

    [start.perturbation]           # optional: changes added to the trimmed state
    alpha_deg = 1.0

    [run]
    duration_s = 60.0
    dt_s = 0.02
    substeps = 4                   # optional, RK4 steps of the plant per sample

    [reference.h]
    shape = "smooth"               # step, ramp, filter, smooth; for h also constant-dynamic-pressure
    change_ft = 2000.0             # or final_ft (absolute)
    start_s = 2.0                  # optional, default 0
    rate_ft_per_s = 80.0           # ramp, smooth: required; filter: optional rate limit
    time_constant_s = 13.0         # filter: its lag; smooth: how long the rate ramps in and out

``shape = "constant-dynamic-pressure"`` (for ``h`` only) commands the altitude at which the ``V``
reference flies at ``dynamic_pressure_psf`` (default: the start's). Every problem is a one-line
:class:`~hsv_casadi.errors.CaseFileError` naming the file and the key (``argument``), a
reference outside the case's limits included.
"""

from __future__ import annotations

import difflib
import math
import os
import tomllib
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any, cast

from hsv_casadi.case_file import case_directory, toml_stems
from hsv_casadi.errors import CaseFileError, InputError
from hsv_casadi.maneuver.definition import OBJECTIVES, Maneuver
from hsv_casadi.maneuver.signals import SHAPES, ConstantDynamicPressure, Reference, Shape, Signal
from hsv_casadi.model.vehicle import STATE_UNITS, STATES
from hsv_casadi.units import UNITS, to_internal, units_of

#: The directory of the shipped maneuvers, inside the case directory.
MANEUVER_DIRECTORY = "maneuvers"
#: The dimension of each signal's value and of its rate.
_SIGNAL_DIMENSIONS = {"h": ("length", "velocity"), "V": ("velocity", "acceleration"),
                      "gamma": ("angle", "angular_rate")}
_STATE_DIMENSIONS = {"ft": "length", "ft/s": "velocity", "rad": "angle", "rad/s": "angular_rate", "-": None,
                     "1/s": None}
CONSTANT_Q = "constant-dynamic-pressure"


def _directory() -> Traversable:
    return case_directory() / MANEUVER_DIRECTORY


def list_maneuvers() -> list[str]:
    """Names (file stems) of the shipped maneuvers, sorted."""
    return toml_stems(_directory())


def _resolve(name_or_path: str | os.PathLike[str]) -> tuple[Traversable, str]:
    text = os.fspath(name_or_path)
    available = ", ".join(list_maneuvers()) or "none"
    if isinstance(name_or_path, os.PathLike) or "/" in text or os.sep in text or Path(text).is_file():
        path = Path(text)
        if not path.is_file():
            raise CaseFileError(f"maneuver file {text} not found (or not a file); shipped maneuvers: {available}",
                                argument="maneuver")
        return path, path.stem
    stem = text.removesuffix(".toml")
    candidate = _directory() / f"{stem}.toml"
    if not candidate.is_file():
        raise CaseFileError(f"no maneuver named {text!r}; shipped maneuvers: {available}", argument="maneuver")
    return candidate, stem


def load_maneuver(name_or_path: str | os.PathLike[str]) -> Maneuver:
    """Read a maneuver file (a shipped name, see :func:`list_maneuvers`, or a path) into a
    :class:`~hsv_casadi.maneuver.definition.Maneuver`; :class:`CaseFileError` for every problem."""
    file, name = _resolve(name_or_path)
    try:
        with file.open("rb") as stream:
            document = tomllib.loads(stream.read().decode("utf-8-sig"))
    except tomllib.TOMLDecodeError as exc:
        raise CaseFileError(f"{file}: TOML syntax error: {exc}", argument="maneuver") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseFileError(f"{file}: cannot read: {exc}", argument="maneuver") from exc
    return _Reader(str(file), document).maneuver(name)


def _suggest(word: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(word, choices, n=1)
    return f"; did you mean {close[0]}?" if close else f"; valid: {', '.join(choices)}"


class _Reader:
    def __init__(self, label: str, document: dict[str, Any]) -> None:
        self.label, self.document = label, document

    def error(self, message: str, key: str) -> CaseFileError:
        return CaseFileError(f"{self.label}: {message}", argument=key)

    def table(self, name: str, allowed: list[str], *, required: bool = True,
              stems: dict[str, str | None] | None = None) -> dict[str, Any]:
        parts = name.split(".")
        value: Any = self.document
        for part in parts:
            value = value.get(part) if isinstance(value, dict) else None
        if value is None:
            if required:
                raise self.error(f"missing table [{name}]", name)
            return {}
        if not isinstance(value, dict):
            raise self.error(f"{name} = {value!r}: expected a table [{name}]", name)
        for key in value:
            if key not in allowed:
                for stem, dimension in (stems or {}).items():
                    unit = key.removeprefix(stem + "_")
                    if dimension is not None and unit != key and unit in UNITS:
                        raise self.error(f"{name}.{key}: {unit!r} is a unit of {UNITS[unit][0].replace('_', ' ')}, "
                                         f"but {stem} is {dimension.replace('_', ' ')} "
                                         f"({', '.join(self.keys_of({stem: dimension}))})", f"{name}.{key}")
                raise self.error(f"unknown key {name}.{key}{_suggest(key, allowed)}", f"{name}.{key}")
        return value

    def number(self, table: dict[str, Any], where: str, stem: str, dimension: str | None, *,
               default: float | None = None, required: bool = False) -> tuple[float | None, str]:
        """The value of ``stem`` (with one of its unit suffixes) in internal units, and its key."""
        spellings = [stem] if dimension is None else [f"{stem}_{u}" for u in units_of(dimension)]
        found = [k for k in spellings if k in table]
        if len(found) > 1:
            raise self.error(f"{where}.{found[0]} and {where}.{found[1]} both set {stem}; keep one",
                             f"{where}.{found[1]}")
        if not found:
            if required:
                raise self.error(f"missing key {where}.{stem} ({', '.join(spellings)})", f"{where}.{stem}")
            return default, f"{where}.{stem}"
        key = found[0]
        raw = table[key]
        if isinstance(raw, bool) or not isinstance(raw, (int, float)) or not math.isfinite(raw):
            raise self.error(f"{where}.{key} = {raw!r}: expected a finite number", f"{where}.{key}")
        if dimension is None:
            return float(raw), f"{where}.{key}"
        return to_internal(raw, key[len(stem) + 1:], dimension, what=f"{where}.{key}",
                           argument=f"{where}.{key}"), f"{where}.{key}"

    def keys_of(self, stems: dict[str, str | None]) -> list[str]:
        return [s for stem, dim in stems.items() for s in ([stem] if dim is None else
                                                           [f"{stem}_{u}" for u in units_of(dim)])]

    def maneuver(self, name: str) -> Maneuver:
        for table in self.document:
            if table not in ("source", "start", "run", "reference"):
                raise self.error(f"unknown table [{table}]{_suggest(table, ['source', 'start', 'run', 'reference'])}",
                                 table)
        source = self.table("source", ["description", "citation"], required=False)
        start_stems: dict[str, str | None] = {"mach": None, "altitude": "length", "dynamic_pressure": "pressure",
                                              "flight_path": "angle"}
        start = self.table("start", [*self.keys_of(start_stems), "case", "objective", "perturbation"],
                           stems=start_stems)
        run_stems: dict[str, str | None] = {"duration": "time", "dt": "time", "substeps": None}
        run = self.table("run", self.keys_of(run_stems), stems=run_stems)
        mach, _ = self.number(start, "start", "mach", None, required=True)
        altitude, alt_key = self.number(start, "start", "altitude", "length")
        qbar, q_key = self.number(start, "start", "dynamic_pressure", "pressure")
        if (altitude is None) == (qbar is None):
            raise self.error("[start] needs altitude_<unit> or dynamic_pressure_<unit> (one of them)", alt_key)
        gamma, _ = self.number(start, "start", "flight_path", "angle", default=0.0)
        duration, duration_key = self.number(run, "run", "duration", "time", required=True)
        dt, dt_key = self.number(run, "run", "dt", "time", required=True)
        substeps_raw = run.get("substeps", 4)
        if isinstance(substeps_raw, bool) or not isinstance(substeps_raw, int) or substeps_raw < 1:
            raise self.error(f"run.substeps = {substeps_raw!r}: a whole number >= 1", "run.substeps")
        case = start.get("case", "chavez_schmidt_1994")
        objective = start.get("objective")
        for key, value, allowed in (("case", case, None), ("objective", objective, OBJECTIVES)):
            if value is not None and (not isinstance(value, str) or (allowed and value not in allowed)):
                raise self.error(f"start.{key} = {value!r}: expected " + (f"one of {', '.join(allowed)}" if allowed
                                                                          else "a case name or path"), f"start.{key}")
        perturbation = self.perturbation(start.get("perturbation", {}))
        assert mach is not None and duration is not None and dt is not None
        try:
            condition = Maneuver(name, mach, altitude, qbar).condition()
        except InputError as exc:
            raise self.error(str(exc), alt_key if altitude is not None else q_key) from None
        references, keys = self.references(condition.altitude, condition.velocity, gamma or 0.0,
                                           condition.dynamic_pressure)
        try:
            return Maneuver(name, mach, altitude, qbar, tuple(references), duration, dt, substeps_raw, case,
                            gamma or 0.0, objective, perturbation, str(source.get("description", "")))
        except InputError as exc:
            where = {"dt": dt_key, "duration": duration_key, "perturbation": f"start.perturbation.{exc.key}", **keys}
            raise self.error(str(exc), where.get(exc.argument or "", "start")) from None

    def perturbation(self, table: Any) -> tuple[tuple[str, float], ...]:
        if not isinstance(table, dict):
            raise self.error(f"start.perturbation = {table!r}: expected a table", "start.perturbation")
        stems = {s: _STATE_DIMENSIONS[u] for s, u in zip(STATES, STATE_UNITS, strict=True)}
        allowed = self.keys_of(stems)
        for key in table:
            if key not in allowed:
                raise self.error(f"unknown key start.perturbation.{key}{_suggest(key, allowed)}",
                                 f"start.perturbation.{key}")
        out = []
        for stem, dim in stems.items():
            value, _ = self.number(table, "start.perturbation", stem, dim)
            if value is not None:
                out.append((stem, value))
        return tuple(out)

    def references(self, h0: float, V0: float, gamma0: float, q0: float) -> tuple[list[Reference], dict[str, str]]:
        tables = self.document.get("reference", {})
        if not isinstance(tables, dict):
            raise self.error("reference: expected tables [reference.h], [reference.V], [reference.gamma]", "reference")
        initial = {"h": h0, "V": V0, "gamma": gamma0}
        signals: dict[str, Signal] = {}
        keys: dict[str, str] = {}
        pending_q: tuple[float, str] | None = None
        for name in tables:
            if name not in _SIGNAL_DIMENSIONS:
                raise self.error(f"unknown table [reference.{name}]{_suggest(name, list(_SIGNAL_DIMENSIONS))}",
                                 f"reference.{name}")
        for name, (dim, rate_dim) in _SIGNAL_DIMENSIONS.items():
            if name not in tables:
                continue
            where = f"reference.{name}"
            stems: dict[str, str | None] = {"change": dim, "final": dim, "start": "time", "rate": rate_dim,
                                            "time_constant": "time"}
            if name == "h":
                stems["dynamic_pressure"] = "pressure"
            table = self.table(where, ["shape", *self.keys_of(stems)], stems=stems)
            shape = table.get("shape")
            shapes = [*SHAPES, CONSTANT_Q] if name == "h" else list(SHAPES)
            if shape not in shapes:
                raise self.error(f"{where}.shape = {shape!r}: use one of {', '.join(shapes)}", f"{where}.shape")
            if shape == CONSTANT_Q:
                for stem in ("change", "final", "start", "rate", "time_constant"):
                    if any(k.startswith(stem + "_") for k in table):
                        raise self.error(f"{where}: a {CONSTANT_Q} altitude follows the V reference; it takes "
                                         f"only dynamic_pressure_<unit>", f"{where}.{stem}")
                q, q_key = self.number(table, where, "dynamic_pressure", "pressure", default=q0)
                assert q is not None
                pending_q = (q, q_key)
                keys["h"] = q_key
                continue
            if "dynamic_pressure_psf" in table or any(k.startswith("dynamic_pressure_") for k in table):
                raise self.error(f"{where}.dynamic_pressure: only for shape = {CONSTANT_Q!r}",
                                 f"{where}.dynamic_pressure")
            change, change_key = self.number(table, where, "change", dim)
            final, final_key = self.number(table, where, "final", dim)
            if (change is None) == (final is None):
                raise self.error(f"{where} needs change_<unit> or final_<unit> (one of them)", f"{where}.change")
            start, start_key = self.number(table, where, "start", "time", default=0.0)
            rate, rate_key = self.number(table, where, "rate", rate_dim, default=math.inf)
            tau, tau_key = self.number(table, where, "time_constant", "time", default=0.0)
            target = initial[name] + change if change is not None else final
            assert target is not None and start is not None and rate is not None and tau is not None
            by_field = {"start": start_key, "rate": rate_key, "time_constant": tau_key, "shape": f"{where}.shape"}
            try:
                signals[name] = Signal(name, cast(Shape, shape), initial[name], target, start, rate, tau)
            except InputError as exc:
                raise self.error(str(exc), by_field.get((exc.argument or "").partition(".")[2], where)) from None
            keys[name] = change_key if change is not None else final_key
        refs: list[Reference] = list(signals.values())
        if pending_q is not None:
            if "V" not in signals:
                raise self.error(f"reference.h: a {CONSTANT_Q} altitude needs a [reference.V] to follow",
                                 "reference.h.shape")
            refs.insert(0, ConstantDynamicPressure(signals["V"], pending_q[0]))
            if not math.isclose(refs[0].initial, h0, rel_tol=0.0, abs_tol=1.0):
                raise self.error(f"{pending_q[1]}: the V reference starts at {refs[0].initial:.0f} ft at this dynamic "
                                 f"pressure, not at the start's {h0:.0f} ft", pending_q[1])
        return refs, keys


__all__ = ["MANEUVER_DIRECTORY", "list_maneuvers", "load_maneuver"]
