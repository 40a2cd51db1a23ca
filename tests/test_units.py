"""hsv_casadi.units: parsing unit-suffixed quantities and converting to/from internal units.

Expected values are written from the unit definitions (1 ft = 0.3048 m exactly,
1 K = 1.8 R, 1 deg = pi/180 rad), not from the module's own factors.
"""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hsv_casadi import units
from hsv_casadi.errors import UnitError
from hsv_casadi.units import from_internal, parse_quantity, to_internal

M = 1.0 / 0.3048  # ft per m, the definition of the international foot
DEG = math.pi / 180.0


@pytest.mark.parametrize(
    ("text", "dimension", "default_unit", "expected"),
    [
        ("85000ft", "length", "ft", 85000.0),
        ("25.9km", "length", "ft", 25.9e3 * M),
        ("26000m", "length", "ft", 26000.0 * M),
        ("3deg", "angle", "deg", 3.0 * DEG),
        ("0.05rad", "angle", "deg", 0.05),
        ("2000R", "temperature", "R", 2000.0),
        ("1111K", "temperature", "R", 1111.0 * 1.8),
        ("44.95psf", "pressure", "psf", 44.95),
        ("7820.45ft/s", "velocity", "ft_per_s", 7820.45),
        ("3°", "angle", "deg", 3.0 * DEG),
        ("-2deg", "angle", "deg", -2.0 * DEG),
        ("+.5e1m", "length", "ft", 5.0 * M),
    ],
)
def test_parse_quantity_with_unit(text: str, dimension: str, default_unit: str, expected: float) -> None:
    assert parse_quantity(text, dimension, default_unit) == pytest.approx(expected, rel=1e-14)


@pytest.mark.parametrize(
    ("text", "dimension", "default_unit", "expected"),
    [
        ("85000", "length", "ft", 85000.0),
        ("3", "angle", "deg", 3.0 * DEG),
        ("2000", "temperature", "R", 2000.0),
        ("1e3", "length", "m", 1000.0 * M),
        ("5.", "length", "ft", 5.0),
    ],
)
def test_bare_number_is_in_the_default_unit(text: str, dimension: str, default_unit: str,
                                            expected: float) -> None:
    assert parse_quantity(text, dimension, default_unit) == pytest.approx(expected, rel=1e-14)


@pytest.mark.parametrize("text", ["  25.9 km ", "25.9 km", "\t25.9km\n", " 25.9km"])
def test_whitespace_around_number_and_unit_is_ignored(text: str) -> None:
    assert parse_quantity(text, "length", "ft") == pytest.approx(25.9e3 * M, rel=1e-14)


@pytest.mark.parametrize("text", ["abc", "", "nan", "inf", "--3ft", "5 5ft", "ft"])
def test_unreadable_input_is_named_in_the_error(text: str) -> None:
    with pytest.raises(UnitError, match=r"^--altitude: ") as info:
        parse_quantity(text, "length", "ft", what="--altitude")
    assert repr(text) in str(info.value)


def test_overflow_after_conversion_is_refused() -> None:
    with pytest.raises(UnitError, match=r"^--altitude: '1e308km' is not a finite number$"):
        parse_quantity("1e308km", "length", "ft", what="--altitude")


def test_infinite_number_is_refused() -> None:
    with pytest.raises(UnitError, match=r"^--altitude: '1e999' is not a finite number$"):
        parse_quantity("1e999", "length", "ft", what="--altitude")


def test_unknown_unit_names_the_unit_and_the_accepted_ones() -> None:
    with pytest.raises(UnitError) as info:
        parse_quantity("12 parsecs", "length", "ft", what="--altitude")
    message = str(info.value)
    assert message.startswith("--altitude '12 parsecs': ")
    assert "unknown unit 'parsecs'" in message
    assert message.endswith("a length takes ft, m, km, in, kft")


@pytest.mark.parametrize("text", ["100degF", "20degC"])
def test_offset_temperature_scales_are_refused(text: str) -> None:
    with pytest.raises(UnitError, match="unknown unit"):
        parse_quantity(text, "temperature", "R", what="--t0")


def test_unit_of_another_dimension_is_refused() -> None:
    with pytest.raises(UnitError, match=r"^--altitude '12deg': unit 'deg' is an angle, not a length \(ft, m, km"):
        parse_quantity("12deg", "length", "ft", what="--altitude")


def test_every_dimension_has_one_internal_unit() -> None:
    for dimension in set(d for d, _ in units.UNITS.values()):
        assert dimension in units.INTERNAL_UNIT
        internal = [u for u in units.units_of(dimension) if units.UNITS[u][1] == 1.0]
        assert len(internal) == 1, dimension


def test_units_of_lists_the_suffixes_of_a_dimension() -> None:
    assert units.units_of("length") == ["ft", "m", "km", "in", "kft"]
    assert units.units_of("dimensionless") == []


_UNIT = st.sampled_from(sorted(units.UNITS))
_VALUE = st.floats(min_value=-1e12, max_value=1e12, allow_nan=False, allow_infinity=False)


@settings(max_examples=100, deadline=None)
@given(unit=_UNIT, value=_VALUE)
def test_from_internal_inverts_to_internal(unit: str, value: float) -> None:
    dimension = units.UNITS[unit][0]
    back = from_internal(to_internal(value, unit, dimension), unit, dimension)
    assert math.isclose(back, value, rel_tol=1e-14, abs_tol=1e-300)
    again = to_internal(from_internal(value, unit, dimension), unit, dimension)
    assert math.isclose(again, value, rel_tol=1e-14, abs_tol=1e-300)


@settings(max_examples=100, deadline=None)
@given(unit=_UNIT, value=_VALUE, space=st.sampled_from(["", " "]))
def test_parse_quantity_agrees_with_to_internal(unit: str, value: float, space: str) -> None:
    dimension = units.UNITS[unit][0]
    assert parse_quantity(f"{value!r}{space}{unit}", dimension, "x") == to_internal(value, unit, dimension)
