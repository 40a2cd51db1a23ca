"""hsv_casadi.case_file: the shipped case, finding cases, packaging and the error messages.

The oracle is the ``paper_vehicle_reference`` fixture (``conftest.build_paper_vehicle_reference()``),
the paper's case written in Python.
Mutated cases are written from the parsed shipped file with a small TOML writer.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from importlib import resources
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hsv_casadi import case_file, units
from hsv_casadi.case_file import DEFAULT_CASE, list_cases, load_case
from hsv_casadi.errors import CaseFileError
from hsv_casadi.parameters import Limits, Vehicle

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "trim_cases" / f"{DEFAULT_CASE}.toml"
PACKAGED = f"hsv_casadi/trim_cases/{DEFAULT_CASE}.toml"


# ---------------------------------------------------------------------------------------------
# helpers


def shipped() -> dict[str, Any]:
    """The shipped case, parsed (a fresh copy to mutate)."""
    return tomllib.loads(SHIPPED.read_text(encoding="utf-8"))


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # a JSON string is a TOML basic string
    if isinstance(value, (int, float)):
        return repr(value)  # includes inf and nan, which TOML spells the same way
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(value)


def dump_toml(document: dict[str, Any]) -> str:
    """Top-level scalars, then one [table] per dict (no nesting needed here)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in document.items() if not isinstance(v, dict)]
    for name, table in document.items():
        if isinstance(table, dict):
            lines.append(f"[{name}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def write_case(directory: Path, document: dict[str, Any], name: str = "mutated") -> Path:
    path = directory / f"{name}.toml"
    path.write_text(dump_toml(document), encoding="utf-8")
    return path


def rename_key(table: dict[str, Any], old: str, new: str, value: Any = None) -> None:
    """Replace key ``old`` by ``new`` in place, keeping its position (and value unless given)."""
    items = [(new if k == old else k, (table[old] if value is None else value) if k == old else v)
             for k, v in table.items()]
    assert old in table
    table.clear()
    table.update(items)


def case_error(path: Path) -> str:
    """The message of the CaseFileError that loading ``path`` raises; one line, naming the file."""
    with pytest.raises(CaseFileError) as info:
        load_case(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}: "), message
    return message


def mutated_error(tmp_path: Path, table: str, key: str, value: Any) -> str:
    document = shipped()
    document[table][key] = value
    return case_error(write_case(tmp_path, document))


def assert_same(actual: Any, expected: Any, where: str = "vehicle") -> None:
    """Field-by-field equality, floats to 1e-12 relative; ``source`` is not compared."""
    if dataclasses.is_dataclass(actual):
        assert type(actual) is type(expected), where
        for f in dataclasses.fields(actual):
            if f.name != "source":
                assert_same(getattr(actual, f.name), getattr(expected, f.name), f"{where}.{f.name}")
    elif isinstance(actual, float):
        assert isinstance(expected, (int, float)), where
        assert math.isclose(actual, expected, rel_tol=1e-12), (where, actual, expected)
    else:
        assert actual == expected, where


# ---------------------------------------------------------------------------------------------
# the shipped case


def test_shipped_case_equals_the_paper_reference(paper_vehicle_reference: Vehicle) -> None:
    vehicle = load_case(DEFAULT_CASE)
    assert isinstance(vehicle, Vehicle)
    assert_same(vehicle, paper_vehicle_reference)
    assert vehicle.limits == Limits()


@pytest.mark.parametrize(
    ("quantity", "expected"),
    [("height", 22.19507), ("L1", 89.01955), ("L2", 60.98045), ("l1", 91.74476), ("l2", 64.89404)],
)
def test_derived_geometry(quantity: str, expected: float) -> None:
    geometry = load_case(DEFAULT_CASE).geometry
    assert getattr(geometry, quantity) == pytest.approx(expected, rel=1e-6)


def test_geometry_closes_exactly() -> None:
    g = load_case(DEFAULT_CASE).geometry
    assert math.isclose(g.L1 + g.L2, g.length, rel_tol=1e-12)
    assert math.isclose(g.L1 * math.tan(g.tau1), g.height, rel_tol=1e-12)
    assert math.isclose(g.L2 * math.tan(g.tau2), g.height, rel_tol=1e-12)


def test_source_name_and_altitude() -> None:
    vehicle = load_case(DEFAULT_CASE)
    source = dict(vehicle.source)
    assert all(isinstance(k, str) and isinstance(v, str) for k, v in vehicle.source)
    assert source["citation"].startswith("Chavez, F. R. and Schmidt, D. K.")
    assert "Vol. 17, No. 6, 1994, pp. 1308–1319" in source["citation"]
    assert source["doi"] == "10.2514/3.21349"
    assert "1.43" in source["notes"] and "Table 5" in source["notes"]
    assert vehicle.name == DEFAULT_CASE
    assert vehicle.altitude == 85000.0


def test_every_shipped_key_is_commented() -> None:
    for number, line in enumerate(SHIPPED.read_text(encoding="utf-8").splitlines(), 1):
        in_source = line.startswith(("citation", "doi", "section", "notes"))
        if "=" in line and not line.startswith("#") and not in_source:
            assert "#" in line, f"line {number} has no comment: {line}"


# ---------------------------------------------------------------------------------------------
# finding cases


def test_list_cases_and_default() -> None:
    assert DEFAULT_CASE in list_cases()
    assert list_cases() == sorted(list_cases())
    assert load_case() == load_case(DEFAULT_CASE)


def test_load_by_name_and_by_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    by_name = load_case(DEFAULT_CASE)
    assert load_case(SHIPPED) == by_name
    assert load_case(str(SHIPPED)) == by_name
    monkeypatch.chdir(REPO)
    assert load_case(f"trim_cases/{DEFAULT_CASE}.toml") == by_name


def test_a_copy_is_named_after_its_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    shutil.copy(SHIPPED, tmp_path / "my_variant.toml")
    shutil.copy(SHIPPED, tmp_path / "no_suffix")
    assert load_case(tmp_path / "my_variant.toml").name == "my_variant"
    monkeypatch.chdir(tmp_path)
    assert load_case("my_variant.toml").name == "my_variant"
    assert load_case("no_suffix").name == "no_suffix"  # an existing file is a path


def test_packaged_cases_are_used_outside_a_checkout(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(case_file, "_REPO_ROOT", tmp_path)
    assert case_file._case_dir() == resources.files("hsv_casadi") / "trim_cases"


def test_wheel_ships_the_cases_and_they_load_from_it(tmp_path: Path) -> None:
    pytest.importorskip("hatchling")
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(wheels), "."], cwd=REPO, check=True, capture_output=True)
    (wheel,) = wheels.glob("hsv_casadi-*.whl")
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as archive:
        assert PACKAGED in archive.namelist()
        assert archive.read(PACKAGED) == SHIPPED.read_bytes()
        archive.extractall(site)  # a pure-Python wheel unpacked is an installed package
    script = (
        "import hsv_casadi, hsv_casadi.case_file as c; "
        "print(hsv_casadi.__file__); print(c._case_dir()); print(c.list_cases()); "
        f"print(c.load_case({DEFAULT_CASE!r}).geometry.length)"
    )
    env = {**os.environ, "PYTHONPATH": str(site)}
    result = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env, check=True,
                            capture_output=True, text=True)
    module, directory, cases, length = result.stdout.splitlines()
    assert Path(module).is_relative_to(site)
    assert Path(directory) == site / "hsv_casadi" / "trim_cases"
    assert cases == repr([DEFAULT_CASE])
    assert float(length) == 150.0


# ---------------------------------------------------------------------------------------------
# units in keys


def test_other_units_convert_through_the_units_module(tmp_path: Path,
                                                     paper_vehicle_reference: Vehicle) -> None:
    document = shipped()
    spelled = {  # table, internal-unit key -> (stem, other unit, dimension)
        ("geometry", "length_ft"): ("length", "m", "length"),
        ("geometry", "cg_aft_of_nose_ft"): ("cg_aft_of_nose", "in", "length"),
        ("geometry", "forebody_angle_deg"): ("forebody_angle", "rad", "angle"),
        ("freestream", "pressure_psf"): ("pressure", "Pa", "pressure"),
        ("freestream", "temperature_R"): ("temperature", "K", "temperature"),
        ("freestream", "velocity_ft_per_s"): ("velocity", "m_per_s", "velocity"),
        ("freestream", "altitude_ft"): ("altitude", "km", "length"),
        ("mass", "mass_slug_per_ft"): ("mass", "kg_per_m", "mass_per_width"),
        ("mass", "pitch_inertia_slug_ft2_per_ft"): ("pitch_inertia", "kg_m2_per_m", "inertia_per_width"),
        ("mass", "gravity_ft_per_s2"): ("gravity", "m_per_s2", "acceleration"),
        ("elastic", "frequency_rad_per_s"): ("frequency", "Hz", "angular_rate"),
        ("gas", "gas_constant_ft2_per_s2_R"): ("gas_constant", "J_per_kg_K", "gas_constant"),
        ("nominal", "T0_R"): ("T0", "K", "temperature"),
    }
    for (table, key), (stem, unit, dimension) in spelled.items():
        internal_unit = key.removeprefix(stem + "_")
        internal = units.to_internal(document[table][key], internal_unit, dimension)
        rename_key(document[table], key, f"{stem}_{unit}", units.from_internal(internal, unit, dimension))
    assert_same(load_case(write_case(tmp_path, document, DEFAULT_CASE)), paper_vehicle_reference)


_LENGTH_SUFFIX = st.sampled_from(["ft", "m", "km", "in"])


@settings(max_examples=50, deadline=None)
@given(length_ft=st.floats(min_value=1.001, max_value=1999.0), unit=_LENGTH_SUFFIX)  # off the ends: round-off
def test_any_plausible_length_in_any_unit_converts_like_units(tmp_path_factory: pytest.TempPathFactory,
                                                              length_ft: float, unit: str) -> None:
    """The paper's section scaled to any length of the plausible range (1 - 2,000 ft), written in
    ``unit``, every length key in ``unit``."""
    length = units.from_internal(length_ft, unit, "length")
    document = shipped()
    geometry = document["geometry"]
    for key in ("height_ft", "forebody_horizontal_length_ft", "afterbody_horizontal_length_ft"):
        del geometry[key]
    scale = length / geometry["length_ft"]
    for key in [k for k in geometry if k.endswith("_ft")]:
        rename_key(geometry, key, key.removesuffix("_ft") + f"_{unit}", geometry[key] * scale)
    geometry[f"length_{unit}"] = length
    loaded = load_case(write_case(tmp_path_factory.mktemp("case"), document)).geometry
    assert loaded.length == units.to_internal(length, unit, "length")
    assert loaded.x_cg == units.to_internal(geometry[f"cg_aft_of_nose_{unit}"], unit, "length")


# ---------------------------------------------------------------------------------------------
# finding and reading errors


def test_unknown_case_name_lists_the_available_cases() -> None:
    with pytest.raises(CaseFileError) as info:
        load_case("no_such_case")
    message = str(info.value)
    assert message.startswith("no case named 'no_such_case' in ")
    assert message.endswith(f"available cases: {', '.join(list_cases())}")


def test_missing_file_lists_the_available_cases(tmp_path: Path) -> None:
    missing = tmp_path / "missing.toml"
    with pytest.raises(CaseFileError) as info:
        load_case(missing)
    assert str(info.value) == (f"case file {missing} not found (or not a file); "
                               f"available cases: {', '.join(list_cases())}")


def test_syntax_error_gives_the_line(tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text('[source]\ncitation = "x"\n[geometry]\nlength_ft = = 150\n', encoding="utf-8")
    message = case_error(path)
    assert "TOML syntax error" in message
    assert "line 4" in message


def test_missing_table(tmp_path: Path) -> None:
    document = shipped()
    del document["mass"]
    assert case_error(write_case(tmp_path, document)).endswith(": missing table [mass]")


def test_limits_table_is_optional(tmp_path: Path) -> None:
    document = shipped()
    del document["limits"]
    assert load_case(write_case(tmp_path, document)).limits == Limits()
    document["limits"] = {"T0_max_R": 3000.0}
    assert load_case(write_case(tmp_path, document)).limits == Limits(T0_max=3000.0)


def test_unknown_table_suggests_the_closest(tmp_path: Path) -> None:
    document = shipped()
    document["geometri"] = document.pop("geometry")
    assert case_error(write_case(tmp_path, document)).endswith(
        ": unknown table [geometri]; did you mean [geometry]?")


def test_a_table_that_is_not_a_table(tmp_path: Path) -> None:
    document = shipped()
    del document["mass"]
    document = {"mass": 500.0, **document}
    assert case_error(write_case(tmp_path, document)).endswith(": mass = 500.0: expected a table [mass]")


def test_missing_key_says_which_units_it_takes(tmp_path: Path) -> None:
    document = shipped()
    del document["gas"]["gas_constant_ft2_per_s2_R"]
    assert case_error(write_case(tmp_path, document)).endswith(
        ": missing key gas.gas_constant (a gas constant: gas_constant_ft2_per_s2_R, gas_constant_J_per_kg_K)")


def test_missing_dimensionless_key(tmp_path: Path) -> None:
    document = shipped()
    del document["nominal"]["A_D"]
    assert case_error(write_case(tmp_path, document)).endswith(
        ": missing key nominal.A_D (dimensionless, no unit suffix)")


def test_unknown_key_suggests_the_closest(tmp_path: Path) -> None:
    document = shipped()
    rename_key(document["geometry"], "length_ft", "lenght_ft")
    assert case_error(write_case(tmp_path, document)).endswith(
        ": unknown key geometry.lenght_ft; did you mean geometry.length_ft?")


def test_unit_suffix_on_a_dimensionless_key(tmp_path: Path) -> None:
    document = shipped()
    rename_key(document["elastic"], "damping_ratio", "damping_ratio_deg")
    assert case_error(write_case(tmp_path, document)).endswith(
        ": unknown key elastic.damping_ratio_deg; did you mean elastic.damping_ratio?")


def test_missing_unit_suffix(tmp_path: Path) -> None:
    document = shipped()
    rename_key(document["geometry"], "length_ft", "length")
    assert case_error(write_case(tmp_path, document)).endswith(
        ": geometry.length = 150.0 has no unit suffix; length is a length: "
        "length_ft, length_m, length_km, length_in, length_kft")


def test_wrong_unit_suffix(tmp_path: Path) -> None:
    document = shipped()
    rename_key(document["geometry"], "length_ft", "length_deg")
    assert case_error(write_case(tmp_path, document)).endswith(
        ": geometry.length_deg = 150.0: 'deg' is a unit of angle, but length is a length: "
        "length_ft, length_m, length_km, length_in, length_kft")


def test_unknown_unit_suffix(tmp_path: Path) -> None:
    document = shipped()
    rename_key(document["freestream"], "temperature_R", "temperature_F")
    message = case_error(write_case(tmp_path, document))
    assert "unknown key freestream.temperature_F; did you mean freestream.temperature_" in message


def test_two_spellings_of_one_key(tmp_path: Path) -> None:
    document = shipped()
    document["geometry"]["length_m"] = 45.72
    assert case_error(write_case(tmp_path, document)).endswith(
        ": geometry.length_ft and geometry.length_m both set geometry.length; keep one")


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        ("150 ft", ": geometry.length_ft = '150 ft': expected a number (the unit belongs in the key)"),
        (True, ": geometry.length_ft = True: expected a number"),
        ([150.0], ": geometry.length_ft = [150.0]: expected a number"),
        (math.nan, ": geometry.length_ft = nan: expected a finite number"),
        (math.inf, ": geometry.length_ft = inf: expected a finite number"),
    ],
)
def test_non_numeric_value(tmp_path: Path, value: Any, expected: str) -> None:
    assert mutated_error(tmp_path, "geometry", "length_ft", value).endswith(expected)


def test_value_that_overflows_on_conversion(tmp_path: Path) -> None:
    document = shipped()
    rename_key(document["geometry"], "length_ft", "length_km", 1e308)
    assert case_error(write_case(tmp_path, document)).endswith(
        ": geometry.length_km = 1e+308: too large, inf ft in internal units")


def test_source_needs_a_citation_and_strings(tmp_path: Path) -> None:
    document = shipped()
    del document["source"]["citation"]
    assert "missing key source.citation" in case_error(write_case(tmp_path, document))
    document = shipped()
    document["source"]["pages"] = [1308, 1319]
    assert case_error(write_case(tmp_path, document)).endswith(
        ": source.pages = [1308, 1319]: expected a string")


# ---------------------------------------------------------------------------------------------
# values out of range (ParameterError re-raised against the case key)


def test_negative_length(tmp_path: Path) -> None:
    assert mutated_error(tmp_path, "geometry", "length_ft", -150.0).endswith(
        ": geometry.length_ft = -150.0: -150 ft is outside the allowed range [1, 2000] ft")


@pytest.mark.parametrize(("table", "key", "value", "words"), [
    ("geometry", "length_ft", 3000.0, "geometry.length_ft = 3000.0: 3000 ft is outside the allowed range [1, 2000] ft"),
    ("geometry", "control_surface_z_ft", 1e300, "geometry.control_surface_z_ft = 1e+300"),
    ("mass", "mass_slug_per_ft", 5e-324, "mass.mass_slug_per_ft = 5e-324"),
    ("elastic", "frequency_rad_per_s", 1e300, "elastic.frequency_rad_per_s = 1e+300"),
    ("engine", "nozzle_area_ratio", 1e300, "engine.nozzle_area_ratio = 1e+300"),
])
def test_implausible_values_are_refused_naming_the_key(tmp_path: Path, table: str, key: str, value: float,
                                                       words: str) -> None:
    """Outside the plausible ranges (docs/conventions.md, "Case files"): the values that used to
    overflow the graph or make a matrix singular."""
    assert words in mutated_error(tmp_path, table, key, value)


def test_gamma_not_above_one(tmp_path: Path) -> None:
    assert mutated_error(tmp_path, "gas", "ratio_of_specific_heats", 1.0).endswith(
        ": gas.ratio_of_specific_heats = 1.0: 1 is outside the allowed range (1, 1.66667]")


def test_diffuser_area_ratio_outside_zero_one(tmp_path: Path) -> None:
    assert mutated_error(tmp_path, "nominal", "A_D", 1.2).endswith(
        ": nominal.A_D = 1.2: 1.2 is outside the allowed range (0, 1)")


def test_angle_out_of_range_shows_the_value_as_written(tmp_path: Path) -> None:
    assert mutated_error(tmp_path, "geometry", "forebody_angle_deg", 95.0).endswith(
        ": geometry.forebody_angle_deg = 95.0: 1.65806 rad is outside the allowed range (0, 1.5708) rad, "
        "i.e. (0, 90) deg")


def test_mass_centre_below_the_section(tmp_path: Path) -> None:
    message = mutated_error(tmp_path, "geometry", "cg_below_upper_surface_ft", 30.0)
    assert ": geometry.cg_below_upper_surface_ft = 30.0: 30 ft is outside the allowed range (0, 21.83" in message


def test_mass_centre_behind_the_tail(tmp_path: Path) -> None:
    assert mutated_error(tmp_path, "geometry", "cg_aft_of_nose_ft", 160.0).endswith(
        ": geometry.cg_aft_of_nose_ft = 160.0: 160 ft is outside the allowed range (0, 150) ft")


def test_limit_conflicting_with_a_default(tmp_path: Path) -> None:
    document = shipped()
    document["limits"] = {"delta_max_deg": -40.0}
    message = case_error(write_case(tmp_path, document))
    assert message.endswith(": limits.delta_max_deg = -40.0: -0.698132 rad must be greater than "
                            "limits.delta_min = -0.523599 rad")


def test_printed_height_that_does_not_match(tmp_path: Path) -> None:
    message = mutated_error(tmp_path, "geometry", "height_ft", 25.0)
    assert message.endswith(
        ": geometry.height_ft = 25.0 differs by 12.638% from 22.19507 ft, derived from length, "
        "forebody_angle and afterbody_angle (allowed 0.1%)")


def test_printed_lengths_that_do_not_add_up(tmp_path: Path) -> None:
    message = mutated_error(tmp_path, "geometry", "forebody_horizontal_length_ft", 95.0)
    assert message.endswith(
        ": geometry.forebody_horizontal_length_ft + geometry.afterbody_horizontal_length_ft = 155.98 ft "
        "does not close with geometry.length_ft = 150.0 (L1 + L2 must equal L within 0.1%)")


def test_printed_length_that_does_not_match(tmp_path: Path) -> None:
    document = shipped()
    del document["geometry"]["forebody_horizontal_length_ft"]
    document["geometry"]["afterbody_horizontal_length_ft"] = 61.2
    message = case_error(write_case(tmp_path, document))
    assert ": geometry.afterbody_horizontal_length_ft = 61.2 differs by 0.360% from 60.98045 ft" in message


def test_printed_values_within_tolerance_are_accepted(tmp_path: Path) -> None:
    document = shipped()
    document["geometry"]["height_ft"] = 22.19507 * 1.0009
    assert load_case(write_case(tmp_path, document)).geometry == load_case(DEFAULT_CASE).geometry


# ---------------------------------------------------------------------------------------------
# property tests: invalid values always give a CaseFileError naming the key

_POSITIVE_LENGTHS = st.sampled_from([
    ("geometry", "length_ft"), ("geometry", "cg_aft_of_nose_ft"),
    ("geometry", "cg_below_upper_surface_ft"), ("geometry", "height_ft"),
    ("engine", "exit_area_per_width_ft"),
])


def _error_for(directory: Path, table: str, key: str, value: float) -> str:
    document = shipped()
    document[table][key] = value
    with pytest.raises(CaseFileError) as info:
        load_case(write_case(directory, document))
    return str(info.value)


@settings(max_examples=50, deadline=None)
@given(where=_POSITIVE_LENGTHS, value=st.floats(min_value=-1e9, max_value=0.0))
def test_non_positive_lengths_are_refused(tmp_path_factory: pytest.TempPathFactory,
                                          where: tuple[str, str], value: float) -> None:
    table, key = where
    message = _error_for(tmp_path_factory.mktemp("case"), table, key, value)
    assert f": {table}.{key} = {value!r}" in message


@settings(max_examples=50, deadline=None)
@given(value=st.floats(min_value=-10.0, max_value=1.0, exclude_min=True))
def test_gamma_at_or_below_one_is_refused(tmp_path_factory: pytest.TempPathFactory, value: float) -> None:
    message = _error_for(tmp_path_factory.mktemp("case"), "gas", "ratio_of_specific_heats", value)
    assert f": gas.ratio_of_specific_heats = {value!r}: " in message
    assert "(1, 1.66667]" in message


@settings(max_examples=50, deadline=None)
@given(value=st.one_of(st.floats(min_value=-1e6, max_value=0.0), st.floats(min_value=1.0, max_value=1e6)))
def test_diffuser_area_ratio_outside_the_unit_interval_is_refused(
        tmp_path_factory: pytest.TempPathFactory, value: float) -> None:
    message = _error_for(tmp_path_factory.mktemp("case"), "nominal", "A_D", value)
    assert f": nominal.A_D = {value!r}: " in message
    assert "(0, 1)" in message
