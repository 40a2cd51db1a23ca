"""Tests of hsv_casadi.atmosphere, the U.S. Standard Atmosphere 1976 below 86 km.

Layers (STYLE habit 11): published values (the ``ambiance`` package's ICAO 1993 atmosphere,
identical to US 1976 up to its 81 km limit; the standard's Table 4 base pressures; the
sea-level values), AD derivatives against central differences and against the hydrostatic
relation, continuity across the layer boundaries, finiteness of first and second derivatives
everywhere, float path equal to symbolic path, and hypothesis tests of the altitude check.
"""

from __future__ import annotations

import itertools
import math
import re

import ambiance
import casadi as ca
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hsv_casadi.atmosphere import (
    G0,
    GAMMA_AIR,
    H_MAX_FT,
    H_MIN_FT,
    LAYERS,
    R_AIR,
    AtmosphereError,
    _layer_temperature_pressure,
    atmosphere_function,
    check_altitude,
    geopotential_altitude,
    gravity,
    us1976,
)
from hsv_casadi.units import FT_PER_M, PSF_PER_PA, RANKINE_PER_KELVIN, SLUG_PER_KG

#: r0 of US 1976 Eq. 18 [m] and g0 [m/s^2], restated here so the tests do not trust the module.
R0_M = 6356766.0
G0_SI = 9.80665
#: Layer boundaries in geopotential altitude [km'] (US 1976, Table 4).
BOUNDARIES_KM = (11.0, 20.0, 32.0, 47.0, 51.0, 71.0)
#: Table 4 lapse rates [K/km'] of the layers starting at 0 and at each boundary.
LAPSES_K_PER_KM = (-6.5, 0.0, 1.0, 2.8, 0.0, -2.8, -2.0)
#: Table 4 base pressures [Pa] (US 1976, printed to 7 figures, computed there with
#: R*/M0 = 8314.32/28.9644 = 287.05307 J/(kg K)).
TABLE4_P_PA = (101325.0, 22632.06, 5474.889, 868.0187, 110.9063, 66.93887, 3.956420)
#: Pressure at 84.852 km' (= 86 km geometric) [Pa] (US 1976, Table I at 86 km: 3.7338E-1).
P_TOP_PA = 0.3733836
#: Density of slug/ft^3 in kg/m^3.
KG_M3_PER_SLUG_FT3 = FT_PER_M**3 / SLUG_PER_KG


def geometric_ft(H_m: float) -> float:
    """Geometric altitude [ft] of geopotential altitude H [m'], inverting Eq. 18."""
    return R0_M * H_m / (R0_M - H_m) * FT_PER_M


BOUNDARIES_FT = tuple(geometric_ft(1000.0 * H_km) for H_km in BOUNDARIES_KM)


@pytest.fixture(scope="module")
def derivative_functions() -> tuple[ca.Function, ca.Function]:
    """(d/dh, d^2/dh^2) of (T, P, rho, a), each a 4 x 1 output of h_ft, built once."""
    h = ca.SX.sym("h_ft")
    outputs = ca.vertcat(*atmosphere_function()(h))
    first = ca.jacobian(outputs, h)
    second = ca.jacobian(first, h)
    return (ca.Function("d_us1976", [h], [first], ["h_ft"], ["d_dh"]),
            ca.Function("d2_us1976", [h], [second], ["h_ft"], ["d2_dh2"]))


def evaluate(function: ca.Function, h_ft: np.ndarray) -> np.ndarray:
    """A Function of h at many altitudes: rows are its outputs, columns the altitudes."""
    result = function(ca.DM(np.asarray(h_ft, dtype=float).reshape(1, -1)))
    if isinstance(result, (tuple, list)):
        return np.vstack([np.asarray(r.full()) for r in result])
    return np.asarray(result.full())


def ambiance_si(h_ft: np.ndarray) -> np.ndarray:
    """ambiance (ICAO 1993) T [K], P [Pa], rho [kg/m^3], a [m/s] at geometric h [ft]."""
    atm = ambiance.Atmosphere(np.asarray(h_ft) / FT_PER_M)
    return np.vstack([atm.temperature, atm.pressure, atm.density, atm.speed_of_sound])


def ours_si(h_ft: np.ndarray) -> np.ndarray:
    T, P, rho, a = us1976(np.asarray(h_ft, dtype=float))
    return np.vstack([T / RANKINE_PER_KELVIN, P / PSF_PER_PA, rho * KG_M3_PER_SLUG_FT3, a / FT_PER_M])


# --- constants and published values ---------------------------------------------------------------


def test_constants_in_internal_units() -> None:
    assert GAMMA_AIR == 1.4
    assert pytest.approx(1716.56, abs=0.005) == R_AIR  # docs/conventions.md §2
    assert pytest.approx(287.05287 * FT_PER_M**2 / RANKINE_PER_KELVIN, rel=1e-15) == R_AIR
    assert pytest.approx(32.174049, rel=1e-7) == G0
    assert H_MIN_FT == 0.0
    assert pytest.approx(86000.0 * FT_PER_M, rel=1e-15) == H_MAX_FT


def test_ambiance_uses_the_same_constants() -> None:
    """The ambiance comparison is like with like: same R, r0, g0, gamma, sea-level values."""
    const = ambiance.CONST
    assert (const.R, const.r, const.g_0, const.kappa) == (287.05287, 6356766, 9.80665, 1.4)
    assert (const.T_0, const.P_0) == (288.15, 101325.0)


def test_sea_level_values() -> None:
    """US 1976 sea level: 288.15 K, 101325 Pa, 1.2250 kg/m^3, 340.294 m/s."""
    T, P, rho, a = us1976(0.0)
    assert pytest.approx(288.15 * 1.8, rel=1e-15) == T
    assert pytest.approx(101325.0 * PSF_PER_PA, rel=1e-15) == P
    assert rho * KG_M3_PER_SLUG_FT3 == pytest.approx(1.2250, rel=1e-5)
    assert a / FT_PER_M == pytest.approx(340.294, rel=2e-6)


def test_layer_table_matches_table4() -> None:
    """Bases and lapse rates exactly as Table 4; base temperatures 288.15 ... 214.65 K.

    Base pressures agree with Table 4 to 1e-5: the residual (<= 7e-6) is R = 287.05287
    (docs/conventions.md §2, ICAO) against the 1976 printing's 287.05307.
    """
    assert len(LAYERS) == 7
    T_bases_K = (288.15, 216.65, 216.65, 228.65, 270.65, 270.65, 214.65)
    for layer, H_km, lapse, T_K, P_Pa in zip(LAYERS, (0.0, *BOUNDARIES_KM), LAPSES_K_PER_KM,
                                             T_bases_K, TABLE4_P_PA, strict=True):
        assert layer.H_base / FT_PER_M == pytest.approx(1000.0 * H_km, abs=1e-9)
        assert layer.lapse / RANKINE_PER_KELVIN * FT_PER_M * 1000.0 == pytest.approx(lapse, abs=1e-12)
        assert layer.T_base / RANKINE_PER_KELVIN == pytest.approx(T_K, rel=1e-13)
        assert layer.P_base / PSF_PER_PA == pytest.approx(P_Pa, rel=1e-5)
    for below, above in itertools.pairwise(LAYERS):
        assert below.H_top == above.H_base
    assert LAYERS[-1].H_top == pytest.approx(geopotential_altitude(H_MAX_FT), rel=1e-15)
    assert LAYERS[-1].H_top / FT_PER_M == pytest.approx(84852.0, abs=0.05)


def test_top_of_the_range() -> None:
    """At 84.852 km' the standard gives P = 0.3733836 Pa and T_M = 186.946 K."""
    temperature, pressure, _, _ = us1976(geometric_ft(84852.0))
    assert temperature / RANKINE_PER_KELVIN == pytest.approx(186.946, rel=1e-12)
    assert pressure / PSF_PER_PA == pytest.approx(P_TOP_PA, rel=1e-5)


# --- against ambiance (ICAO 1993) -----------------------------------------------------------------


def ambiance_altitudes_ft() -> np.ndarray:
    """241 altitudes evenly over 0-81 km, every layer boundary exactly and 1 m, 1 mm either side."""
    grid = np.linspace(0.0, 81000.0, 241) * FT_PER_M
    offsets = np.array([0.0, -1.0, 1.0, -1e-3, 1e-3]) * FT_PER_M
    near = np.array([b + d for b in BOUNDARIES_FT for d in offsets])
    return np.concatenate([grid, near])


def test_against_ambiance() -> None:
    """T, P, rho, a within 1e-5 relative of ambiance over 0-81 km (T and a within 1e-12).

    ambiance's P and rho use base pressures rounded to six figures (22632.0, 5474.87, ...),
    hence the 1e-5; T and a involve no tables and agree to rounding.
    """
    h = ambiance_altitudes_ft()
    assert h.size >= 200
    ours, ref = ours_si(h), ambiance_si(h)
    rel = np.abs(ours / ref - 1.0)
    assert rel[[0, 3]].max() <= 1e-12
    assert rel.max() <= 1e-5


def test_continuation_below_sea_level_is_the_first_layer_law() -> None:
    """Below 0 the Function (not the checked float path) continues the troposphere law, as ICAO.

    ambiance starts that layer at -5 km with a base pressure rounded to six figures, hence 1e-6.
    """
    h = np.array([-1000.0, -100.0, -1.0]) * FT_PER_M
    rows = evaluate(atmosphere_function(), h)
    ours = rows * np.array([[1 / RANKINE_PER_KELVIN], [1 / PSF_PER_PA], [KG_M3_PER_SLUG_FT3], [1 / FT_PER_M]])
    np.testing.assert_allclose(ours, ambiance_si(h), rtol=1e-6)


# --- continuity and derivatives -------------------------------------------------------------------


@pytest.mark.parametrize("index", range(len(BOUNDARIES_FT)))
def test_continuous_across_boundaries(index: int, derivative_functions) -> None:
    """T, P (and rho, a) equal to 1e-12 from either side of each boundary.

    The two points 1e-9 ft either side (some 30 ulp, well beyond the rounding of Eq. 18) lie in
    different layers: their temperature gradients are the two layers' lapse rates times
    dH/dZ = (r0 / (r0 + Z))^2.
    """
    boundary = BOUNDARIES_FT[index]
    h = np.array([boundary - 1e-9, boundary, boundary + 1e-9])
    values = evaluate(atmosphere_function(), h)
    np.testing.assert_allclose(values[:, 0], values[:, 2], rtol=1e-12)
    np.testing.assert_allclose(values[:, 1], values[:, 0], rtol=1e-12)
    dT_dh = evaluate(derivative_functions[0], h)[0]
    dH_dZ = (R0_M / (R0_M + boundary / FT_PER_M)) ** 2
    to_internal = RANKINE_PER_KELVIN / (1000.0 * FT_PER_M)
    lower, upper = LAPSES_K_PER_KM[index], LAPSES_K_PER_KM[index + 1]
    assert dT_dh[0] == pytest.approx(lower * to_internal * dH_dZ, rel=1e-9, abs=1e-15)
    assert dT_dh[2] == pytest.approx(upper * to_internal * dH_dZ, rel=1e-9, abs=1e-15)


def fd_altitudes_ft() -> np.ndarray:
    """60 altitudes over the range and 10 ft inside each side of every boundary and both ends."""
    grid = np.linspace(100.0, H_MAX_FT - 100.0, 60)
    near = [b + s * 10.0 for b in BOUNDARIES_FT for s in (-1.0, 1.0)]
    return np.concatenate([grid, near, [10.0, H_MAX_FT - 10.0]])


def test_ad_matches_central_differences(derivative_functions) -> None:
    """AD d(T, P, rho, a)/dh equals a 1 ft central difference to 1e-7 relative.

    The stencil never crosses a boundary.  Relative to max(|FD|, 1e-9 |value| / ft), so the
    exactly zero temperature gradient of the isothermal layers compares absolutely.
    """
    h = fd_altitudes_ft()
    step = 1.0
    F = atmosphere_function()
    fd = (evaluate(F, h + step) - evaluate(F, h - step)) / (2.0 * step)
    ad = evaluate(derivative_functions[0], h)
    scale = np.maximum(np.abs(fd), 1e-9 * np.abs(evaluate(F, h)))
    assert np.max(np.abs(ad - fd) / scale) <= 1e-7


def test_second_derivative_matches_central_differences(derivative_functions) -> None:
    """AD d^2/dh^2 equals a central difference of the AD first derivative (trim uses Hessians)."""
    h = fd_altitudes_ft()
    step = 1.0
    first, second = derivative_functions
    fd = (evaluate(first, h + step) - evaluate(first, h - step)) / (2.0 * step)
    ad = evaluate(second, h)
    scale = np.maximum(np.abs(fd), 1e-9 * np.abs(evaluate(first, h)) + 1e-30)
    assert np.max(np.abs(ad - fd) / scale) <= 1e-6


def test_derivatives_finite_everywhere(derivative_functions) -> None:
    """First and second derivatives are finite on [0, 86 km], exactly at the boundaries, at both
    ends, and far outside the range (where only the unchecked Function evaluates)."""
    h = np.concatenate([
        np.linspace(H_MIN_FT, H_MAX_FT, 2001),
        BOUNDARIES_FT,
        [LAYER.H_base for LAYER in LAYERS],  # geopotential values used as geometric altitudes
        [H_MIN_FT, H_MAX_FT, -1e7, -1e5, -1.0, H_MAX_FT + 1.0, 1e6, 1e7],
    ])
    for function in (atmosphere_function(), *derivative_functions):
        assert np.all(np.isfinite(evaluate(function, h)))


def test_every_layer_branch_is_finite_at_every_altitude() -> None:
    """The guard itself: each layer's formulas, clamped to their own range, stay finite with finite
    first and second derivatives at any altitude, so an unselected layer cannot inject NaN
    (the lowest layer's unclamped power law is NaN above 44 km')."""
    H = ca.SX.sym("H")
    h = np.concatenate([np.linspace(-1e6, 1e6, 801), [layer.H_base for layer in LAYERS]])
    for layer in LAYERS:
        T, P = _layer_temperature_pressure(layer, H)
        values = ca.vertcat(T, P)
        first = ca.jacobian(values, H)
        branch = ca.Function("branch", [H], [values, first, ca.jacobian(first, H)])
        assert np.all(np.isfinite(evaluate(branch, h)))
        assert np.all(evaluate(branch, h)[:2] > 0.0)


def test_continuation_above_86_km_keeps_a_gradient(derivative_functions) -> None:
    """Just above 86 km the last layer's law continues: P still falls, T_M still decreases."""
    h = np.array([H_MAX_FT, H_MAX_FT + 1000.0, H_MAX_FT + 10000.0])
    d = evaluate(derivative_functions[0], h)
    assert np.all(d[1] < 0.0)
    assert np.all(d[0] < 0.0)


def test_hydrostatic_balance(derivative_functions) -> None:
    """dP/dZ = -rho g(Z) with g = g0 (r0 / (r0 + Z))^2, to 1e-9: AD checked by the physics."""
    h = np.array([0.0, 20000.0, 50000.0, 85000.0, 120000.0, 160000.0, 200000.0, 250000.0, H_MAX_FT])
    _, P, rho, _ = us1976(h)
    g_ft_s2 = G0_SI * (R0_M / (R0_M + h / FT_PER_M)) ** 2 * FT_PER_M
    dP_dh = evaluate(derivative_functions[0], h)[1]
    np.testing.assert_allclose(dP_dh, -rho * g_ft_s2, rtol=1e-9)
    np.testing.assert_allclose(gravity(h), g_ft_s2, rtol=1e-14)
    assert np.all(P > 0.0)


def test_gas_relations_hold_exactly() -> None:
    """rho = P / (R T) and a = sqrt(gamma R T) (Eqs. 42, 50) at every altitude."""
    h = np.linspace(H_MIN_FT, H_MAX_FT, 101)
    T, P, rho, a = us1976(h)
    np.testing.assert_allclose(rho, P / (R_AIR * T), rtol=1e-15)
    np.testing.assert_allclose(a, np.sqrt(GAMMA_AIR * R_AIR * T), rtol=1e-15)


# --- one kernel: float, numpy, DM, SX and MX give the same numbers --------------------------------


def test_float_and_symbolic_paths_identical() -> None:
    h = np.concatenate([np.linspace(H_MIN_FT, H_MAX_FT, 301), BOUNDARIES_FT])
    floats = np.array([us1976(float(x)) for x in h]).T
    for sym in (ca.SX.sym("h"), ca.MX.sym("h")):
        function = ca.Function("f", [sym], list(us1976(sym)))
        np.testing.assert_array_equal(evaluate(function, h), floats)
    np.testing.assert_array_equal(np.vstack(us1976(h)), floats)
    np.testing.assert_array_equal(np.vstack([np.asarray(v.full()).ravel() for v in us1976(ca.DM(h))]), floats)
    np.testing.assert_array_equal(evaluate(atmosphere_function(), h), floats)


def test_return_types_and_shapes() -> None:
    values = us1976(85000.0)
    assert all(type(v) is float for v in values)
    assert all(type(v) is float for v in us1976(np.float64(85000.0)))
    assert all(type(v) is float for v in us1976(85000))
    grid = np.full((2, 3), 85000.0)
    for array in us1976(grid):
        assert isinstance(array, np.ndarray)
        assert array.shape == (2, 3)
    vector = ca.SX.sym("h", 3)
    T, P, rho, a = us1976(vector)
    assert all(isinstance(v, ca.SX) and v.shape == (3, 1) for v in (T, P, rho, a))
    np.testing.assert_array_equal(
        np.asarray(ca.Function("f", [vector], [P])(ca.DM([85000.0] * 3)).full()).ravel(), [values[1]] * 3
    )


def test_atmosphere_function_is_named_and_cached() -> None:
    F = atmosphere_function()
    assert F is atmosphere_function()
    assert F.name() == "us1976"
    assert F.name_in() == ["h_ft"]
    assert F.name_out() == ["T_R", "P_psf", "rho_slug_ft3", "a_ft_s"]
    assert F.is_a("SXFunction")


# --- the altitude check --------------------------------------------------------------------------


@given(st.floats(min_value=H_MIN_FT, max_value=H_MAX_FT))
def test_check_accepts_every_altitude_in_range(h: float) -> None:
    check_altitude(h)
    assert all(math.isfinite(v) and v > 0.0 for v in us1976(h))


@given(st.one_of(
    st.floats(max_value=H_MIN_FT, exclude_max=True),
    st.floats(min_value=H_MAX_FT, exclude_min=True),
    st.sampled_from([math.nan, math.inf, -math.inf]),
))
def test_check_rejects_every_altitude_outside(h: float) -> None:
    with pytest.raises(AtmosphereError) as excinfo:
        check_altitude(h)
    assert repr(h) in str(excinfo.value)
    assert "ft" in str(excinfo.value)
    assert "km" in str(excinfo.value)
    with pytest.raises(AtmosphereError):
        us1976(h)


def test_check_message_exact() -> None:
    with pytest.raises(AtmosphereError) as excinfo:
        check_altitude(300000.0)
    assert str(excinfo.value) == (
        "altitude h = 300000.0 ft (91.44 km) is outside the valid range [0, 282152.2] ft "
        "([0, 86] km) of the U.S. Standard Atmosphere 1976"
    )
    with pytest.raises(AtmosphereError) as excinfo:
        check_altitude(math.nan)
    assert str(excinfo.value) == (
        "altitude h = nan ft (nan km) is not a finite number; the U.S. Standard Atmosphere 1976 "
        "is evaluated for [0, 282152.2] ft ([0, 86] km)"
    )


def test_error_is_a_value_error_and_arrays_are_checked() -> None:
    assert issubclass(AtmosphereError, ValueError)
    with pytest.raises(AtmosphereError, match=re.escape("h = -5.0 ft")):
        us1976(np.array([0.0, 1000.0, -5.0]))
    with pytest.raises(AtmosphereError, match=re.escape("h = 300000.0 ft")):
        us1976(ca.DM([1000.0, 300000.0]))
