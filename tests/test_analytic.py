"""The closed-form derivatives of hsv_casadi.analytic (Chavez & Schmidt 1994, Tables 1-5).

Layers: published values (engine stations, plume functions, Table 5 per part and in total),
the structural identities of docs/model/, the plume series against the direct formulas,
and central finite differences of nonlinear reference loads (the engine chain of this module
and an independent Gauss-Legendre evaluation of the region-I loads, Eqs. (10a)-(13)).
"""

from __future__ import annotations

import ast
import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss
from reference import EXHAUST_LOADS, STATIONS, TABLE5

from hsv_casadi import analytic
from hsv_casadi.analytic import (
    COLUMNS,
    PARTS,
    ROWS,
    Station,
    closed_form_derivatives,
    engine_sensitivities,
    engine_stations,
    exhaust_loads,
    plume_functions,
    thrust,
    to_table5_units,
)
from hsv_casadi.derivatives import stability_derivatives
from hsv_casadi.model import build_model
from hsv_casadi.parameters import Controls, EvaluationPoint, Freestream, Vehicle

DEG = math.pi / 180.0

#: Table 5 row-name suffix -> column of the derivative arrays
_T5_COLUMN = {"M": "M", "alpha": "alpha", "q": "q", "eta": "eta", "etadot": "eta_dot",
              "delta": "delta", "AD": "A_D", "T0": "T0"}


def table5_index(name: str) -> tuple[int, int]:
    """Row name of tests/reference.py TABLE5 ("X_alpha", "Q_T0", ...) -> (row, column) index."""
    row, col = name.split("_", 1)
    return ROWS.index(row), COLUMNS.index(_T5_COLUMN[col])


def _rel(value: float, ref: float) -> float:
    return abs(value - ref) / abs(ref)


@pytest.fixture(scope="module")
def vehicle(paper_vehicle_reference: Vehicle) -> Vehicle:
    return paper_vehicle_reference


@pytest.fixture(scope="module")
def table5(vehicle: Vehicle) -> dict[str, np.ndarray]:
    return {k: to_table5_units(v) for k, v in closed_form_derivatives(vehicle, vehicle.nominal).items()}


def off_nominal_point() -> EvaluationPoint:
    """A valid point away from the paper's, with another freestream (closed forms at current values)."""
    return EvaluationPoint(
        freestream=Freestream(mach=7.5, pressure=50.0, temperature=405.0, velocity=7.5 * 990.0),
        alpha=1.0 * DEG,
        controls=Controls(delta=20.0 * DEG, A_D=0.16, T0=1800.0),
    )


# ------------------------------------------------------------------------------------------
# Published values: stations, plume functions, exhaust loads
# ------------------------------------------------------------------------------------------

def test_station_values_match_the_notes(vehicle: Vehicle) -> None:
    pt = vehicle.nominal
    eng = engine_sensitivities(vehicle, pt.freestream.mach, analytic.inlet_flow_angle(vehicle, pt),
                               pt.controls.A_D, pt.controls.T0, pt.freestream.pressure,
                               pt.freestream.temperature)
    got = {"thrust": eng.Th}
    for label, st in zip(("1", "2", "3", "e"), eng.stations, strict=True):
        got.update({f"M{label}": st.M, f"P{label}": st.P, f"T{label}": st.T})
    assert got.keys() == STATIONS.keys()
    for key, ref in STATIONS.items():
        assert _rel(got[key], ref) <= 1e-6, (key, got[key], ref)


def test_plume_functions_at_the_nominal_pressure_ratio() -> None:
    pf = plume_functions(13.93254)
    assert _rel(pf.F, 2.837917) <= 1e-6
    assert _rel(pf.J, 0.857884) <= 1e-6
    assert _rel(pf.I_P, 0.06157417) <= 1e-6
    assert _rel(pf.L_P, 0.006227825) <= 1e-6


def test_exhaust_loads_at_nominal(vehicle: Vehicle) -> None:
    pt = vehicle.nominal
    st = engine_stations(vehicle, pt.freestream.mach, analytic.inlet_flow_angle(vehicle, pt),
                         pt.controls.A_D, pt.controls.T0, pt.freestream.pressure, pt.freestream.temperature)
    loads = exhaust_loads(vehicle, st.se.P, pt.freestream.pressure)
    for value, key in zip(loads, ROWS, strict=True):
        assert _rel(value, EXHAUST_LOADS[key]) <= 2e-6, key


# ------------------------------------------------------------------------------------------
# Table 5
# ------------------------------------------------------------------------------------------

def test_table5_names_cover_every_entry() -> None:
    assert sorted(table5_index(n) for n in TABLE5) == [(i, j) for i in range(4) for j in range(8)]


_PART_TOL = {"aero": 1e-4, "thrust": 3e-4, "exhaust": 1e-4}


@pytest.mark.parametrize("part", PARTS)
@pytest.mark.parametrize("name", list(TABLE5))
def test_table5_entry(table5: dict[str, np.ndarray], name: str, part: str) -> None:
    ref = TABLE5[name][PARTS.index(part)]
    value = table5[part][table5_index(name)]
    if ref == 0.0:
        assert value == 0.0  # structural zero, exactly
    else:
        assert _rel(value, ref) <= _PART_TOL[part], (value, ref)


def test_thrust_with_the_exit_area_table5_implies(vehicle: Vehicle) -> None:
    """A_e/b = 8.878 ft (prints as 8.88) removes the common +2.0-2.3e-4 thrust deviation."""
    v = dataclasses.replace(vehicle, engine=dataclasses.replace(vehicle.engine, A_e=8.878))
    th = to_table5_units(closed_form_derivatives(v, v.nominal)["thrust"])
    nonzero = 0
    for name, refs in TABLE5.items():
        ref = refs[PARTS.index("thrust")]
        if ref != 0.0:
            nonzero += 1
            assert _rel(th[table5_index(name)], ref) <= 3e-5, name
    assert nonzero == 12


def test_thrust_deviation_at_printed_exit_area_is_a_common_scale(table5: dict[str, np.ndarray]) -> None:
    ratios = [table5["thrust"][table5_index(n)] / r[1] - 1.0 for n, r in TABLE5.items() if r[1] != 0.0]
    assert len(ratios) == 12
    assert min(ratios) >= 2.0e-4 and max(ratios) <= 2.4e-4


@pytest.mark.parametrize("name", list(TABLE5))
def test_table5_total(table5: dict[str, np.ndarray], name: str) -> None:
    ref = TABLE5[name][3]
    value = sum(table5[p][table5_index(name)] for p in PARTS)
    if ref == 0.0:
        assert value == 0.0
    else:
        tol = {"X_alpha": 1e-3, "X_eta": 3e-3}.get(name, 3e-4)
        assert _rel(value, ref) <= tol, (value, ref)


# ------------------------------------------------------------------------------------------
# Structural identities (docs/model/00-summary.md §7, docs/model/02-engine.md §10, docs/model/03-external-nozzle.md §5)
# ------------------------------------------------------------------------------------------

POINTS = {"nominal": None, "off_nominal": off_nominal_point()}


@pytest.fixture(scope="module", params=list(POINTS))
def point_and_derivatives(request: pytest.FixtureRequest, vehicle: Vehicle):
    point = POINTS[request.param] or vehicle.nominal
    return point, closed_form_derivatives(vehicle, point)


def test_closed_forms_equal_casadi_ad(vehicle: Vehicle, point_and_derivatives) -> None:
    """A second path: CasADi's algorithmic Jacobian of the model graph (no closed form in it),
    1e-9 relative per entry, 1e-12 absolute where the closed form is 0."""
    point, d = point_and_derivatives
    assert tuple(d) == PARTS
    ad = stability_derivatives(build_model(vehicle, freestream="fixed"), point)
    for part in PARTS:
        cf, jac = d[part], ad.part(part)
        assert cf.shape == jac.shape == (len(ROWS), len(COLUMNS))
        zero = cf == 0.0
        assert np.all(np.abs(jac[zero]) <= 1e-12), part
        np.testing.assert_allclose(cf[~zero], jac[~zero], rtol=1e-9, atol=0, err_msg=part)


def _printed_half_unit(value: float) -> float:
    """Half a unit of the last printed digit of a Table 5 entry (as copied into reference.py)."""
    text = repr(abs(value))
    decimals = len(text.split(".")[1]) if "." in text else 0
    return 0.5 * 10.0**-decimals


def test_thrust_moment_arm_is_the_one_table5_prints(point_and_derivatives) -> None:
    """M_T/X_T of the closed forms, in every column, against the ratio of the printed thrust
    entries, within the rounding of the two printed numbers (docs/model/00-summary.md §6: 10.9451 ft)."""
    _, d = point_and_derivatives
    T = d["thrust"]
    X, M = ROWS.index("X"), ROWS.index("M")
    checked = 0
    for name, (_, thrust_x, _, _) in TABLE5.items():
        load, col = name.split("_", 1)
        if load != "X" or thrust_x == 0.0:
            continue
        thrust_m = TABLE5["M_" + col][1]
        j = COLUMNS.index(_T5_COLUMN[col])
        printed = thrust_m / thrust_x
        tol = _printed_half_unit(thrust_m) / abs(thrust_m) + _printed_half_unit(thrust_x) / abs(thrust_x)
        assert T[M, j] / T[X, j] == pytest.approx(printed, rel=tol), (name, T[M, j] / T[X, j], printed)
        checked += 1
    assert checked == 6
    assert T[M, 0] / T[X, 0] == pytest.approx(10.9451, abs=5e-5)


def test_exhaust_z_over_x_is_minus_cot_tau2(vehicle: Vehicle, point_and_derivatives) -> None:
    _, d = point_and_derivatives
    E = d["exhaust"]
    cols = [j for j, c in enumerate(COLUMNS) if c != "eta"]
    np.testing.assert_allclose(E[1, cols], -E[0, cols] / math.tan(vehicle.geometry.tau2),
                               rtol=1e-13, atol=0.0)
    # and eta really differs (the geometric terms)
    assert abs(E[1, COLUMNS.index("eta")] / E[0, COLUMNS.index("eta")]
               + 1.0 / math.tan(vehicle.geometry.tau2)) > 1e-2


@pytest.mark.parametrize("part", ["thrust", "exhaust"])
def test_q_column_over_alpha_column_is_dtheta_dq(vehicle: Vehicle, point_and_derivatives, part: str) -> None:
    point, d = point_and_derivatives
    D = d[part]
    dth_dq = analytic.dtheta_L_dq(vehicle, point)
    g = vehicle.geometry
    K = (g.height - g.z_cg) * math.sin(point.alpha) - (g.L1 - g.x_cg) * math.cos(point.alpha)
    assert dth_dq == pytest.approx(-K / point.freestream.velocity, rel=1e-15)
    if point is vehicle.nominal:
        assert dth_dq == pytest.approx(-7.644983e-5, rel=1e-6)
    rows = [i for i in range(4) if D[i, COLUMNS.index("alpha")] != 0.0]
    assert rows == ([0, 2] if part == "thrust" else [0, 1, 2, 3])
    np.testing.assert_allclose(D[rows, COLUMNS.index("q")], dth_dq * D[rows, COLUMNS.index("alpha")],
                               rtol=1e-14, atol=0.0)


def test_exhaust_q_eta_is_dtau1_q_alpha(vehicle: Vehicle, point_and_derivatives) -> None:
    _, d = point_and_derivatives
    E = d["exhaust"]
    Q, a, e = ROWS.index("Q"), COLUMNS.index("alpha"), COLUMNS.index("eta")
    assert E[Q, e] == pytest.approx(vehicle.elastic.dtau1 * E[Q, a], rel=1e-14)


@pytest.mark.parametrize("part", PARTS)
def test_structural_zeros_are_the_printed_zeros(point_and_derivatives, part: str) -> None:
    """Exactly the entries Table 5 prints as 0 are 0, at the nominal point and away from it."""
    _, d = point_and_derivatives
    printed_zero = {name for name, row in TABLE5.items() if row[PARTS.index(part)] == 0.0}
    computed_zero = {name for name in TABLE5 if d[part][table5_index(name)] == 0.0}
    assert computed_zero == printed_zero


def test_to_table5_units_scales_only_angle_columns() -> None:
    a = np.arange(32.0).reshape(4, 8) + 1.0
    b = to_table5_units(a)
    scale = np.array([1.0, DEG, DEG, DEG, DEG, DEG, 1.0, 1.0])
    np.testing.assert_array_equal(b, a * scale)
    assert b is not a and np.all(a == np.arange(32.0).reshape(4, 8) + 1.0)


# ------------------------------------------------------------------------------------------
# Plume functions: series near P = 1
# ------------------------------------------------------------------------------------------

def test_plume_functions_at_one() -> None:
    assert tuple(plume_functions(1.0)) == pytest.approx((1.0, 0.5, 0.5, 1.0 / 6.0), rel=0, abs=1e-16)


@pytest.mark.parametrize("P", [0.95, 1.05])
@pytest.mark.parametrize("offset", [-1e-9, 0.0, 1e-9])
def test_plume_series_matches_direct_at_the_switch(P: float, offset: float) -> None:
    """At |P - 1| = 0.05 both branches agree to ~1e-12 (the direct L_P loses ~12 digits there)."""
    x = P + offset
    series = plume_functions(x, method="series")
    direct = plume_functions(x, method="direct")
    np.testing.assert_allclose(series, direct, rtol=3e-12, atol=0.0)
    inside = abs(x - 1.0) < analytic.PLUME_SERIES_RADIUS
    assert plume_functions(x) == (series if inside else direct)


def test_plume_functions_reject_nonpositive_ratio() -> None:
    with pytest.raises(ValueError, match=r"must be > 0"):
        plume_functions(0.0)


# ------------------------------------------------------------------------------------------
# Finite differences of the nonlinear chain (an independent check of Tables 2-4)
# ------------------------------------------------------------------------------------------

def _central(f, x: float, step: float):
    return (np.asarray(f(x + step)) - np.asarray(f(x - step))) / (2.0 * step)


ENGINE_INPUTS = {"nominal": (8.0, 12.0 * DEG, 0.1482, 2000.0),
                 "off_nominal": (7.5, 15.0 * DEG, 0.16, 1800.0)}


@pytest.mark.parametrize("case", list(ENGINE_INPUTS))
def test_thrust_and_exit_pressure_sensitivities_match_finite_differences(vehicle: Vehicle, case: str) -> None:
    P_inf, T_inf = 44.95, 396.36
    M0, th0, AD0, T00 = ENGINE_INPUTS[case]

    def th_pe(M: float, th: float, AD: float, T0: float) -> tuple[float, float]:
        st = engine_stations(vehicle, M, th, AD, T0, P_inf, T_inf)
        return thrust(vehicle, st, AD, P_inf), st.se.P

    eng = engine_sensitivities(vehicle, M0, th0, AD0, T00, P_inf, T_inf)
    assert eng.Th == th_pe(M0, th0, AD0, T00)[0]
    fd = {
        "M": _central(lambda x: th_pe(x, th0, AD0, T00), M0, 1e-4),
        "theta": _central(lambda x: th_pe(M0, x, AD0, T00), th0, 1e-6),
        "A_D": _central(lambda x: th_pe(M0, th0, x, T00), AD0, 1e-6),
        "T0": _central(lambda x: th_pe(M0, th0, AD0, x), T00, 1e-2),
    }
    closed = {
        "M": (eng.dTh_dM, eng.dPe_dM),
        "theta": (eng.dTh_dtheta_L, eng.dPe_dtheta_L),
        "A_D": (eng.dTh_dA_D, eng.dPe_dA_D),
        "T0": (eng.dTh_dT0, eng.dPe_dT0),
    }
    for key, value in closed.items():
        np.testing.assert_allclose(value, fd[key], rtol=1e-6, atol=0.0, err_msg=key)


def _jacobian(f, x: np.ndarray, rel_step: float = 1e-6) -> np.ndarray:
    cols = []
    for i in range(len(x)):
        step = rel_step * max(abs(x[i]), 1.0)
        e = np.zeros_like(x)
        e[i] = step
        cols.append((np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2.0 * step))
    return np.column_stack(cols)


@pytest.mark.parametrize("case", list(ENGINE_INPUTS))
def test_table2_matrices_match_finite_differences(vehicle: Vehicle, case: str) -> None:
    """[D], [D_c], [B], [B_c], [N], [T_i], [T_e], [T_c] against the element relations they linearise."""
    gamma, A_N = vehicle.gas.gamma, vehicle.engine.A_N
    P_inf, T_inf = 44.95, 396.36
    M0, th0, AD0, T00 = ENGINE_INPUTS[case]
    eng = engine_sensitivities(vehicle, M0, th0, AD0, T00, P_inf, T_inf)
    s1, s2, s3, se = eng.stations

    def diff(z: np.ndarray) -> Station:
        return analytic.diffuser(Station(*z[:3]), z[3], gamma)

    def comb(z: np.ndarray) -> Station:
        return analytic.combustor(Station(*z[:3]), z[3], gamma)

    J_D = _jacobian(diff, np.array([*s1, AD0]))
    np.testing.assert_allclose(eng.D, J_D[:, :3], rtol=1e-6, atol=1e-9 * np.abs(J_D).max())
    np.testing.assert_allclose(eng.D_c, J_D[:, 3:], rtol=1e-6, atol=0.0)
    J_B = _jacobian(comb, np.array([*s2, T00]))
    np.testing.assert_allclose(eng.B, J_B[:, :3], rtol=1e-6, atol=1e-9 * np.abs(J_B).max())
    np.testing.assert_allclose(eng.B_c, J_B[:, 3:], rtol=1e-6, atol=0.0)
    J_N = _jacobian(lambda z: analytic.internal_nozzle(Station(*z), A_N, gamma), np.array([*s3]))
    np.testing.assert_allclose(eng.N, J_N, rtol=1e-6, atol=1e-9 * np.abs(J_N).max())

    def th(z: np.ndarray) -> float:
        st = analytic.EngineStations(Station(*z[0:3]), s2, s3, Station(*z[3:6]))
        return thrust(vehicle, st, z[6], P_inf)

    J_T = _jacobian(th, np.array([*s1, *se, AD0]))[0]
    np.testing.assert_allclose(eng.T_i[0], J_T[0:3], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(eng.T_e[0], J_T[3:6], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(eng.T_c[0, 0], J_T[6], rtol=1e-6)
    assert eng.T_c[0, 1] == 0.0

    J_in = _jacobian(lambda z: analytic.inlet_conditions(z[0], z[1], P_inf, T_inf, gamma, vehicle.gas.C_pN),
                     np.array([M0, th0]))
    np.testing.assert_allclose(eng.dz1_dM, J_in[:, 0], rtol=1e-7)
    np.testing.assert_allclose(eng.dz1_dtheta, J_in[:, 1], rtol=1e-7)


def region1_loads(vehicle: Vehicle, point: EvaluationPoint, nodes: int = 40) -> np.ndarray:
    """(X_A, Z_A, M_A, Q_A), Eqs. (10a)-(13) with theta_L(s1) = atan2(v_n, v_t) of docs/model/01-geometry-aero.md §4.

    Written in the test, independently of Table 1: the fore-body integrals by Gauss-Legendre
    quadrature, so any q, eta, eta_dot is allowed.
    """
    g, el = vehicle.geometry, vehicle.elastic
    gamma, C_pN = vehicle.gas.gamma, vehicle.gas.C_pN
    h, L1, l1, L = g.height, g.L1, g.l1, g.length
    xbar, zbar = g.x_cg, g.z_cg
    M, P, V = point.freestream.mach, point.freestream.pressure, point.freestream.velocity
    alpha, q, eta, eta_dot, delta = point.alpha, point.q, point.eta, point.eta_dot, point.controls.delta
    tau = g.tau1 + el.dtau1 * eta
    x, w = leggauss(nodes)
    s = 0.5 * l1 * (x + 1.0)
    w = 0.5 * l1 * w
    v_n = (V * math.sin(alpha + tau) + q * ((h - zbar) * math.sin(tau) + (L1 - xbar) * math.cos(tau) - s)
           - el.dtau1 * eta_dot * s)
    v_t = V * math.cos(alpha + tau) + q * ((h - zbar) * math.cos(tau) - (L1 - xbar) * math.sin(tau))
    sin2 = v_n**2 / (v_n**2 + v_t**2)
    q_inf = 0.5 * gamma * M**2 * P
    F1 = P * l1 + q_inf * C_pN * np.sum(w * sin2)
    G1 = 0.5 * P * l1**2 + q_inf * C_pN * np.sum(w * s * sin2)
    X_cs = -q_inf * C_pN * math.sin(alpha + delta) ** 2 * math.sin(delta) * g.S_cs
    Z_cs = -q_inf * C_pN * math.sin(alpha + delta) ** 2 * math.cos(delta) * g.S_cs
    M_cs = X_cs * g.z_cs - Z_cs * g.x_cs
    return np.array([
        -F1 * math.sin(tau) + X_cs,
        P * L - F1 * math.cos(tau) + Z_cs,
        G1 - ((h - zbar) * math.sin(tau) + (L1 - xbar) * math.cos(tau)) * F1 - P * L * (xbar - L / 2) + M_cs,
        el.dtau1 * G1,
    ])


def all_loads(vehicle: Vehicle, point: EvaluationPoint) -> dict[str, np.ndarray]:
    """Nonlinear (aero, thrust, exhaust) loads at any point (thrust along x at depth h, docs/model/02-engine.md §8)."""
    fs, c = point.freestream, point.controls
    st = engine_stations(vehicle, fs.mach, analytic.inlet_flow_angle(vehicle, point), c.A_D, c.T0,
                         fs.pressure, fs.temperature)
    Th = thrust(vehicle, st, c.A_D, fs.pressure)
    g = vehicle.geometry
    return {
        "aero": region1_loads(vehicle, point),
        "thrust": np.array([Th, 0.0, (g.height - g.z_cg) * Th, 0.0]),
        "exhaust": exhaust_loads(vehicle, st.se.P, fs.pressure, point.eta),
    }


def _perturbed(point: EvaluationPoint, column: str, dx: float) -> EvaluationPoint:
    if column == "M":
        return dataclasses.replace(point, freestream=point.freestream.with_mach(point.freestream.mach + dx))
    if column in ("delta", "A_D", "T0"):
        c = point.controls
        return dataclasses.replace(point, controls=dataclasses.replace(c, **{column: getattr(c, column) + dx}))
    return dataclasses.replace(point, **{column: getattr(point, column) + dx})


_FD_STEP = {"M": 1e-4, "alpha": 1e-6, "q": 1e-4, "eta": 1e-4, "eta_dot": 1e-3,
            "delta": 1e-6, "A_D": 1e-7, "T0": 1e-2}


@pytest.mark.parametrize("which", list(POINTS))
def test_closed_forms_match_finite_differences_of_the_nonlinear_loads(vehicle: Vehicle, which: str) -> None:
    """Every entry of Tables 1, 3, 4 is the derivative of the loads.

    docs/model/01-geometry-aero.md §6, docs/model/02-engine.md §8, docs/model/03-external-nozzle.md §4.
    """
    point = POINTS[which] or vehicle.nominal
    closed = closed_form_derivatives(vehicle, point)
    fd = {p: np.zeros((4, 8)) for p in PARTS}
    for j, col in enumerate(COLUMNS):
        step = _FD_STEP[col]
        plus = all_loads(vehicle, _perturbed(point, col, step))
        minus = all_loads(vehicle, _perturbed(point, col, -step))
        for p in PARTS:
            fd[p][:, j] = (plus[p] - minus[p]) / (2.0 * step)
    for p in PARTS:
        for i in range(4):
            scale = np.abs(closed[p][i]).max()
            np.testing.assert_allclose(closed[p][i], fd[p][i], rtol=1e-6, atol=1e-9 * scale,
                                       err_msg=f"{p} {ROWS[i]} row at the {which} point")


# ------------------------------------------------------------------------------------------
# Input validation and independence from the model graph
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize(("field", "got"), [
    ("q", "got q = 0.01, eta = 0.0, eta_dot = 0.0"),
    ("eta", "got q = 0.0, eta = 0.01, eta_dot = 0.0"),
    ("eta_dot", "got q = 0.0, eta = 0.0, eta_dot = 0.01"),
])
def test_nonzero_rate_or_deflection_is_refused(vehicle: Vehicle, field: str, got: str) -> None:
    point = dataclasses.replace(vehicle.nominal, **{field: 0.01})
    expected = "the closed-form derivatives hold only at q = eta = eta_dot = 0; " + got
    for function in (closed_form_derivatives, analytic.aero_derivatives, analytic.thrust_derivatives,
                     analytic.exhaust_derivatives):
        with pytest.raises(ValueError) as excinfo:
            function(vehicle, point)
        assert str(excinfo.value) == expected


def test_engine_limits_raise(vehicle: Vehicle) -> None:
    with pytest.raises(ValueError, match=r"^diffuser unstart"):
        engine_stations(vehicle, 8.0, 12.0 * DEG, 0.01, 2000.0, 44.95, 396.36)
    with pytest.raises(ValueError, match=r"^thermal choking"):
        engine_stations(vehicle, 6.0, 12.0 * DEG, 0.1482, 2000.0, 44.95, 396.36)


def test_module_is_independent_of_casadi_and_the_model() -> None:
    """analytic.py and every hsv_casadi module it imports, transitively, import neither casadi nor
    the model graph: the closed forms are an independent cross-check of AD."""
    root = Path(analytic.__file__).resolve().parent
    seen, todo = set(), ["hsv_casadi.analytic"]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        rel = name.split(".")[1:]
        path = root.joinpath(*rel).with_suffix(".py")
        if not path.exists():
            path = root.joinpath(*rel, "__init__.py")
        for node in ast.walk(ast.parse(path.read_text())):
            mods = ([a.name for a in node.names] if isinstance(node, ast.Import)
                    else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for mod in mods:
                assert mod != "casadi" and not mod.startswith(("casadi.", "hsv_casadi.model")), (name, mod)
                if mod.startswith("hsv_casadi."):
                    todo.append(mod)
    assert "hsv_casadi.parameters" in seen
