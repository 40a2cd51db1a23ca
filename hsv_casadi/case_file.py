"""Case files: a TOML description of a vehicle and its nominal point -> a validated :class:`Vehicle`.

A case file (``trim_cases/<name>.toml``) has the tables ``[source]``, ``[geometry]``, ``[mass]``,
``[elastic]``, ``[gas]``, ``[engine]``, ``[freestream]``, ``[nominal]`` and, optionally,
``[limits]``.  A dimensional key ends in its unit, one of the suffixes of
:data:`hsv_casadi.units.UNITS` (``length_ft``, ``length_m``, ``forebody_angle_deg``, ``T0_R``);
a dimensionless key has none (``mach``, ``A_D``).  Values are converted with
:mod:`hsv_casadi.units` and validated by the dataclasses of :mod:`hsv_casadi.parameters`;
every problem is reported as a one-line :class:`CaseFileError` naming the file, the key
(``table.key``), the value and what is allowed.

Cases are found by file stem in the repository's ``trim_cases/`` (a clone or editable
install) or, after a regular install, in the copy packaged as ``hsv_casadi/trim_cases``
(docs/conventions.md §10).
"""

from __future__ import annotations

import difflib
import math
import os
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

from hsv_casadi.errors import CaseFileError, ParameterError
from hsv_casadi.parameters import (
    Controls,
    ElasticMode,
    Engine,
    EvaluationPoint,
    Freestream,
    Gas,
    Geometry,
    Limits,
    MassProperties,
    Vehicle,
)
from hsv_casadi.units import INTERNAL_UNIT, UNITS, from_internal, to_internal, units_of

__all__ = ["DEFAULT_CASE", "case_directory", "list_cases", "load_case", "toml_stems"]

DEFAULT_CASE = "chavez_schmidt_1994"

#: Largest relative difference allowed between a printed geometry value (h, L1, L2) and
#: the value derived from L, tau1, tau2.
CLOSURE_TOLERANCE = 1e-3
#: Largest relative difference allowed between [freestream] V and M sqrt(gamma R T) with the
#: case's gas constants: the paper sets its freestream directly and is 0.9% off with its own
#: gamma = 1.43 (docs/conventions.md), while a wrong Mach, speed or temperature is far more.
FREESTREAM_TOLERANCE = 0.02

_REPO_ROOT = Path(__file__).resolve().parent.parent
_DIMENSIONLESS = "dimensionless"
_T = TypeVar("_T")


@dataclass(frozen=True)
class _Key:
    """One quantity of a case-file table: key stem, dimension and the dataclass field it fills."""

    stem: str
    dimension: str
    field: str
    required: bool = True

    def spellings(self) -> list[str]:
        """Every accepted spelling of the key: the stem plus each unit suffix of its dimension."""
        if self.dimension == _DIMENSIONLESS:
            return [self.stem]
        return [f"{self.stem}_{unit}" for unit in units_of(self.dimension)]

    def describe(self) -> str:
        """What the key takes, for messages: ``a length: length_ft, length_m, ...``."""
        if self.dimension == _DIMENSIONLESS:
            return "dimensionless, no unit suffix"
        word = self.dimension.replace("_", " ")
        return f"{'an' if word[0] in 'aeiou' else 'a'} {word}: {', '.join(self.spellings())}"


def _optional(*keys: _Key) -> tuple[_Key, ...]:
    return tuple(_Key(k.stem, k.dimension, k.field, required=False) for k in keys)


#: table -> its keys.  Table names equal the prefixes that ``parameters`` uses in its
#: ParameterError messages (``geometry.length``), except ``nominal``, whose fields are bare.
_SCHEMA: dict[str, tuple[_Key, ...]] = {
    "geometry": (
        _Key("length", "length", "length"),
        _Key("forebody_angle", "angle", "tau1"),
        _Key("afterbody_angle", "angle", "tau2"),
        _Key("cg_aft_of_nose", "length", "x_cg"),
        _Key("cg_below_upper_surface", "length", "z_cg"),
        _Key("control_surface_x", "length", "x_cs"),
        _Key("control_surface_z", "length", "z_cs"),
        _Key("control_surface_area_per_width", "length", "S_cs"),
        # printed values, only checked against the derived Geometry.height, .L1, .L2
        *_optional(
            _Key("height", "length", "height"),
            _Key("forebody_horizontal_length", "length", "L1"),
            _Key("afterbody_horizontal_length", "length", "L2"),
        ),
    ),
    "mass": (
        _Key("mass", "mass_per_width", "mass"),
        _Key("pitch_inertia", "inertia_per_width", "Iyy"),
        _Key("gravity", "acceleration", "g"),
    ),
    "elastic": (
        _Key("generalized_mass", "inertia_per_width", "m_bar"),
        _Key("frequency", "angular_rate", "omega"),
        _Key("damping_ratio", _DIMENSIONLESS, "zeta"),
        _Key("forebody_slope_per_eta", "angle", "dtau1"),
        _Key("afterbody_slope_per_eta", "angle", "dtau2"),
    ),
    "gas": (
        _Key("ratio_of_specific_heats", _DIMENSIONLESS, "gamma"),
        _Key("newtonian_coefficient", _DIMENSIONLESS, "C_pN"),
        _Key("gas_constant", "gas_constant", "R"),
    ),
    "engine": (
        _Key("nozzle_area_ratio", _DIMENSIONLESS, "A_N"),
        _Key("exit_area_per_width", "length", "A_e"),
    ),
    "freestream": (
        _Key("mach", _DIMENSIONLESS, "mach"),
        _Key("pressure", "pressure", "pressure"),
        _Key("temperature", "temperature", "temperature"),
        _Key("velocity", "velocity", "velocity"),
        *_optional(_Key("altitude", "length", "altitude")),
    ),
    "nominal": (
        _Key("alpha", "angle", "alpha"),
        _Key("delta", "angle", "delta"),
        _Key("A_D", _DIMENSIONLESS, "A_D"),
        _Key("T0", "temperature", "T0"),
    ),
    "limits": _optional(
        _Key("delta_min", "angle", "delta_min"),
        _Key("delta_max", "angle", "delta_max"),
        _Key("A_D_min", _DIMENSIONLESS, "A_D_min"),
        _Key("A_D_max", _DIMENSIONLESS, "A_D_max"),
        _Key("T0_max", "temperature", "T0_max"),
        _Key("eta_max", _DIMENSIONLESS, "eta_max"),
        _Key("theta_L_min", "angle", "theta_L_min"),
        _Key("plate_deflection_min", "angle", "plate_deflection_min"),
        _Key("alpha_min", "angle", "alpha_min"),
        _Key("alpha_max", "angle", "alpha_max"),
        _Key("diffuser_margin", _DIMENSIONLESS, "diffuser_margin"),
        _Key("choke_margin", _DIMENSIONLESS, "choke_margin"),
        _Key("plume_margin", _DIMENSIONLESS, "plume_margin"),
    ),
}
_OPTIONAL_TABLES = {"limits"}


#: A case file larger than this is refused before it is parsed (the shipped one is 5 KiB).
MAX_CASE_BYTES = 1024 * 1024


class _Given(NamedTuple):
    """A quantity as written in the file (key, raw value) and in internal units."""

    key: str
    raw: Any
    value: float


# ---------------------------------------------------------------------------------------------
# Finding case files


def _case_dir() -> Traversable:
    """``trim_cases/`` of the repository when running from a clone, else the packaged copy."""
    repo_cases = _REPO_ROOT / "trim_cases"
    if repo_cases.is_dir() and (_REPO_ROOT / "pyproject.toml").is_file():
        return repo_cases
    return resources.files("hsv_casadi") / "trim_cases"


def case_directory() -> Traversable:
    """Where the shipped TOML files are (``trim_cases/``; maneuvers in its ``maneuvers/``)."""
    return _case_dir()


def toml_stems(directory: Traversable) -> list[str]:
    """Names (file stems) of the TOML files in ``directory``, sorted (none if it is missing)."""
    if not directory.is_dir():
        return []
    return sorted(p.name.removesuffix(".toml") for p in directory.iterdir() if p.name.endswith(".toml"))


def list_cases() -> list[str]:
    """Names (file stems) of the shipped case files, sorted."""
    return toml_stems(_case_dir())


def _resolve(name_or_path: str | os.PathLike[str]) -> tuple[Traversable, str]:
    """The file to read and the case name (its stem)."""
    text = os.fspath(name_or_path)
    is_path = (isinstance(name_or_path, os.PathLike) or "/" in text or os.sep in text
               or text.endswith(".toml") or Path(text).is_file())
    available = ", ".join(list_cases()) or "none"
    if is_path and text.endswith(".toml") and "/" not in text and os.sep not in text and not Path(text).exists():
        packaged = _case_dir() / text
        if packaged.is_file():  # ``chavez_schmidt_1994.toml``: the packaged case by its file name
            return packaged, text.removesuffix(".toml")
    if is_path:
        path = Path(text)
        if not path.is_file():
            raise CaseFileError(f"case file {text} not found (or not a file); available cases: {available}",
                                argument="name_or_path")
        return path, path.stem
    candidate = _case_dir() / f"{text}.toml"
    if not candidate.is_file():
        raise CaseFileError(f"no case named {text!r} in {_case_dir()}; available cases: {available}",
                            argument="name_or_path")
    return candidate, text


def load_case(name_or_path: str | os.PathLike[str] = DEFAULT_CASE) -> Vehicle:
    """Read a case file into a validated :class:`Vehicle`.

    ``name_or_path`` is a case name (a file stem in the case directory, see :func:`list_cases`)
    or a path: anything that is a ``PathLike``, contains a ``/``, ends in ``.toml`` or names an
    existing file.  Raises :class:`CaseFileError` for every problem with the file.
    """
    try:
        file, name = _resolve(name_or_path)
    except OSError as exc:  # a name too long for the file system, say
        raise CaseFileError(f"case file {_shown(os.fspath(name_or_path))}: cannot be read "
                            f"({exc.strerror or exc})", argument="name_or_path") from None
    try:
        with file.open("rb") as stream:
            data = stream.read(MAX_CASE_BYTES + 1)
        if len(data) > MAX_CASE_BYTES:
            raise CaseFileError(f"{file}: larger than {MAX_CASE_BYTES // 1024} KiB; a case file is a few KiB of "
                                "TOML", argument="name_or_path")
        document = tomllib.loads(data.decode("utf-8-sig"))  # a UTF-8 BOM is accepted
    except tomllib.TOMLDecodeError as exc:
        raise CaseFileError(f"{file}: TOML syntax error: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CaseFileError(f"{file}: cannot read: {exc}") from None
    except RecursionError:
        raise CaseFileError(f"{file}: TOML nested too deeply (arrays, tables or dotted keys)") from None
    except ValueError as exc:  # an integer of more digits than Python converts
        raise CaseFileError(f"{file}: cannot read: {exc}") from None
    return _CaseReader(str(file), document).vehicle(name)


# ---------------------------------------------------------------------------------------------
# Reading a parsed document


class _CaseReader:
    """Turns one parsed TOML document into a Vehicle, reporting errors against ``label`` (the file)."""

    def __init__(self, label: str, document: dict[str, Any]) -> None:
        self.label = label
        self.document = document

    def error(self, message: str, argument: str | None = None) -> CaseFileError:
        """``message`` about this file; ``argument`` the key (``table.key``) it concerns, if one."""
        return CaseFileError(f"{self.label}: {message}", argument=argument)

    def vehicle(self, name: str) -> Vehicle:
        self._check_tables()
        source = self._source()

        geometry_in = self._table("geometry")
        geometry = self._build("geometry", geometry_in, Geometry, exclude=("height", "L1", "L2"))
        self._check_closure(geometry, geometry_in)

        mass = self._build("mass", self._table("mass"), MassProperties)
        elastic = self._build("elastic", self._table("elastic"), ElasticMode)
        gas_in = self._table("gas")
        gas = self._build("gas", gas_in, Gas)
        engine = self._build("engine", self._table("engine"), Engine)

        freestream_in = self._table("freestream")
        freestream = self._build("freestream", freestream_in, Freestream, exclude=("altitude",))
        self._check_freestream(freestream, gas, freestream_in, gas_in)
        altitude = freestream_in["altitude"].value if "altitude" in freestream_in else None

        nominal_in = self._table("nominal")
        controls = self._build("nominal", nominal_in, Controls, exclude=("alpha",))
        nominal = self._build("nominal", nominal_in, EvaluationPoint, exclude=("delta", "A_D", "T0"),
                              freestream=freestream, controls=controls)
        limits = self._build("limits", self._table("limits"), Limits)

        try:
            return Vehicle(name=name, geometry=geometry, mass=mass, elastic=elastic, gas=gas,
                           engine=engine, nominal=nominal, limits=limits, altitude=altitude,
                           source=source)
        except ParameterError as exc:  # the stated altitude, the one check of Vehicle itself
            raise self._parameter_error("freestream", freestream_in, exc) from None

    # -- structure -----------------------------------------------------------------------------

    def _check_tables(self) -> None:
        known = ["source", *_SCHEMA]
        for name, value in self.document.items():
            if name not in known:
                raise self.error(f"unknown table [{name}]{_suggest(name, known, '[{}]')}", argument=name)
            if not isinstance(value, dict):
                raise self.error(f"{name} = {value!r}: expected a table [{name}]", argument=name)
        for name in known:
            if name not in self.document and name not in _OPTIONAL_TABLES:
                raise self.error(f"missing table [{name}]", argument=name)

    def _source(self) -> tuple[tuple[str, str], ...]:
        """The [source] table as (key, value) string pairs; ``citation`` is required."""
        source = self.document["source"]
        if "citation" not in source:
            raise self.error("missing key source.citation (the publication the case comes from)",
                             argument="source.citation")
        for key, value in source.items():
            if isinstance(value, bool) or not isinstance(value, (str, int)):
                raise self.error(f"source.{key} = {value!r}: expected a string", argument=f"source.{key}")
        return tuple((key, str(value)) for key, value in source.items())

    def _table(self, table: str) -> dict[str, _Given]:
        """The quantities of ``table`` by dataclass field, converted to internal units."""
        keys = _SCHEMA[table]
        content = self.document.get(table, {})
        given: dict[str, _Given] = {}
        for key, raw in content.items():
            spec = self._match(table, key, raw)
            if spec.field in given:
                raise self.error(f"{table}.{given[spec.field].key} and {table}.{key} both set "
                                 f"{table}.{spec.stem}; keep one", argument=f"{table}.{key}")
            given[spec.field] = _Given(key, raw, self._value(table, key, raw, spec))
        for spec in keys:
            if spec.required and spec.field not in given:
                raise self.error(f"missing key {table}.{spec.stem} ({spec.describe()})",
                                 argument=f"{table}.{spec.stem}")
        return given

    def _match(self, table: str, key: str, raw: Any) -> _Key:
        """The schema entry that ``key`` spells, or a CaseFileError saying what is wrong with it."""
        for spec in _SCHEMA[table]:
            if key == spec.stem and spec.dimension == _DIMENSIONLESS:
                return spec
            if key == spec.stem:
                raise self.error(f"{table}.{key} = {raw!r} has no unit suffix; {spec.stem} is "
                                 f"{spec.describe()}", argument=f"{table}.{key}")
            if key in spec.spellings():
                return spec
        for spec in _SCHEMA[table]:
            suffix = key.removeprefix(spec.stem + "_")
            if spec.dimension != _DIMENSIONLESS and suffix != key and suffix in UNITS:
                dimension = UNITS[suffix][0].replace("_", " ")
                raise self.error(f"{table}.{key} = {raw!r}: {suffix!r} is a unit of {dimension}, but "
                                 f"{spec.stem} is {spec.describe()}", argument=f"{table}.{key}")
        spellings = [s for spec in _SCHEMA[table] for s in spec.spellings()]
        raise self.error(f"unknown key {table}.{key}{_suggest(key, spellings, table + '.{}')}",
                         argument=f"{table}.{key}")

    def _value(self, table: str, key: str, raw: Any, spec: _Key) -> float:
        """``raw`` in internal units, after checking that it is a finite number."""
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            hint = " (the unit belongs in the key)" if isinstance(raw, str) else ""
            raise self.error(f"{table}.{key} = {raw!r}: expected a number{hint}", argument=f"{table}.{key}")
        try:
            finite = math.isfinite(raw)
        except OverflowError:  # an integer too large for a float
            raise self.error(f"{table}.{key} = an integer of {len(str(raw))} digits: too large for a number of this "
                             "model", argument=f"{table}.{key}") from None
        if not finite:
            raise self.error(f"{table}.{key} = {raw!r}: expected a finite number", argument=f"{table}.{key}")
        if spec.dimension == _DIMENSIONLESS:
            return float(raw)
        unit = key.removeprefix(spec.stem + "_")
        value = to_internal(raw, unit, spec.dimension, what=f"{table}.{key}")  # a UnitError names the key
        if not math.isfinite(value):
            raise self.error(f"{table}.{key} = {raw!r}: too large, {value} "
                             f"{INTERNAL_UNIT[spec.dimension]} in internal units", argument=f"{table}.{key}")
        return value

    # -- validation ----------------------------------------------------------------------------

    def _build(self, table: str, given: dict[str, _Given], make: Callable[..., _T],
               exclude: tuple[str, ...] = (), **extra: Any) -> _T:
        """``make(**fields, **extra)``, with a ParameterError re-raised against the case key."""
        fields = {f: g.value for f, g in given.items() if f not in exclude}
        try:
            return make(**fields, **extra)
        except ParameterError as exc:
            raise self._parameter_error(table, given, exc) from exc

    def _parameter_error(self, table: str, given: dict[str, _Given], exc: ParameterError) -> CaseFileError:
        """Rename ``geometry.tau1 = ...`` to ``geometry.forebody_angle_deg = 95.0: ...`` (from the
        error's ``argument``, the dataclass field, and its ``reason``)."""
        name, detail = exc.argument or "", exc.reason
        field = name.removeprefix(f"{table}.") if table != "nominal" else name
        spec = next((s for s in _SCHEMA[table] if s.field == field), None)
        if field in given:
            as_written = self._range_as_written(given[field].key, spec, exc)
            return self.error(f"{table}.{given[field].key} = {given[field].raw!r}: {detail}{as_written}",
                              argument=f"{table}.{given[field].key}")
        if spec is not None:
            return self.error(f"{table}.{spec.stem} (not set, default) = {detail}", argument=f"{table}.{spec.stem}")
        return self.error(f"[{table}]: {exc}", argument=table)

    @staticmethod
    def _range_as_written(key: str, spec: _Key | None, exc: ParameterError) -> str:
        """The allowed range restated in the key's own unit, e.g. (-90, 90) deg for an _deg key."""
        if spec is None or spec.dimension == _DIMENSIONLESS or (exc.low is None and exc.high is None):
            return ""
        unit = key[len(spec.stem) + 1:]
        if not unit or unit == INTERNAL_UNIT.get(spec.dimension):
            return ""
        lo = "-inf" if exc.low is None else f"{from_internal(exc.low, unit, spec.dimension):g}"
        hi = "inf" if exc.high is None else f"{from_internal(exc.high, unit, spec.dimension):g}"
        return f", i.e. ({lo}, {hi}) {unit}"

    def _check_closure(self, geometry: Geometry, given: dict[str, _Given]) -> None:
        """Printed h, L1, L2 (optional) must agree with those derived from L, tau1, tau2."""
        ft = INTERNAL_UNIT["length"]
        if "L1" in given and "L2" in given:
            l1, l2 = given["L1"], given["L2"]
            total = l1.value + l2.value
            if abs(total - geometry.length) > CLOSURE_TOLERANCE * geometry.length:
                raise self.error(
                    f"geometry.{l1.key} + geometry.{l2.key} = {total:g} {ft} does not close with "
                    f"geometry.{given['length'].key} = {given['length'].raw!r} "
                    f"(L1 + L2 must equal L within {CLOSURE_TOLERANCE:.1%})", argument=f"geometry.{l1.key}")
        for field in ("height", "L1", "L2"):
            if field not in given:
                continue
            printed, derived = given[field], getattr(geometry, field)
            relative = abs(printed.value - derived) / derived
            if relative > CLOSURE_TOLERANCE:
                raise self.error(
                    f"geometry.{printed.key} = {printed.raw!r} differs by {relative:.3%} from "
                    f"{derived:.7g} {ft}, derived from length, forebody_angle and afterbody_angle "
                    f"(allowed {CLOSURE_TOLERANCE:.1%})", argument=f"geometry.{printed.key}")


    def _check_freestream(self, fs: Freestream, gas: Gas, given: dict[str, _Given], gas_in: dict[str, _Given]
                          ) -> None:
        """[freestream] V must agree with M sqrt(gamma R T), gamma and R the case's [gas] values."""
        speed = fs.mach * math.sqrt(gas.gamma * gas.R * fs.temperature)
        relative = abs(fs.velocity - speed) / speed
        if relative > FREESTREAM_TOLERANCE:
            def key(table: str, g: dict[str, _Given], field: str) -> str:
                return f"{table}.{g[field].key} = {g[field].raw!r}" if field in g else f"{table}.{field} (default)"

            raise self.error(
                f"{key('freestream', given, 'velocity')} contradicts {key('freestream', given, 'mach')} and "
                f"{key('freestream', given, 'temperature')}: M sqrt(gamma R T) = {speed:.6g} ft/s with "
                f"{key('gas', gas_in, 'gamma')} and {key('gas', gas_in, 'R')}, a difference of {relative:.1%} "
                f"(allowed {FREESTREAM_TOLERANCE:.0%})",
                argument=f"freestream.{given['velocity'].key}" if "velocity" in given else "freestream.velocity")


def _shown(text: str, limit: int = 80) -> str:
    """``text`` for a one-line message: cut short (with its length) when longer than ``limit``."""
    return text if len(text) <= limit else f"{text[:limit // 2]}... ({len(text)} characters)"


def _suggest(word: str, choices: list[str], template: str) -> str:
    """``; did you mean X?`` for the closest of ``choices``, or a list of them if none is close."""
    close = difflib.get_close_matches(word, choices, n=1)
    if close:
        return f"; did you mean {template.format(close[0])}?"
    return f"; valid: {', '.join(template.format(c) for c in choices)}"
