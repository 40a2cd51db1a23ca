"""The model's algorithmic derivatives reproduce Chavez & Schmidt (1994) Table 5.

Tolerances (docs/model/00-summary.md §7): aerodynamic and exhaust-gas parts
1e-4 relative, engine thrust 3e-4 (the printed A_e/b = 8.88 ft gives a common +2.0-2.3e-4),
totals 3e-4 except X_alpha (1e-3) and X_eta (3e-3), small differences of large terms that
inherit the thrust deviation; structural zeros exactly 0.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from reference import EXHAUST_LOADS, STATIONS, TABLE5
from test_analytic import all_loads

from hsv_casadi.derivatives import COLUMN_LABELS, TABLE5_FACTOR, stability_derivatives
from hsv_casadi.model import LOADS, PARTS, build_model

PART_TOL = {"aero": 1e-4, "thrust": 3e-4, "exhaust": 1e-4}
TOTAL_TOL = {"X_alpha": 1e-3, "X_eta": 3e-3}


def _index(name: str) -> tuple[int, int]:
    load, col = name.split("_", 1)
    return LOADS.index(load), COLUMN_LABELS.index(col)


def test_table5_has_32_rows_in_paper_order(paper_derivatives):
    names = [r["name"] for r in paper_derivatives.table5()]
    assert names == list(TABLE5)


@pytest.mark.parametrize("name", list(TABLE5))
@pytest.mark.parametrize("part", PARTS)
def test_table5_entry(paper_derivatives, name, part):
    r, c = _index(name)
    value = paper_derivatives.part(part)[r, c] * TABLE5_FACTOR[c]
    ref = TABLE5[name][PARTS.index(part)]
    if ref == 0.0:
        assert value == 0.0, f"{name} {part}: structural zero is {value}"
    else:
        assert value == pytest.approx(ref, rel=PART_TOL[part]), f"{name} {part}"


@pytest.mark.parametrize("name", list(TABLE5))
def test_table5_total(paper_derivatives, name):
    r, c = _index(name)
    value = paper_derivatives.total[r, c] * TABLE5_FACTOR[c]
    ref = TABLE5[name][3]
    if ref == 0.0:
        assert value == 0.0
    else:
        assert value == pytest.approx(ref, rel=TOTAL_TOL.get(name, 3e-4))


def test_thrust_column_with_the_exit_area_table5_implies(paper_vehicle):
    """A_e/b = 8.878 ft (which prints as 8.88) removes the common thrust deviation: <= 3e-5."""
    vehicle = dataclasses.replace(paper_vehicle, engine=dataclasses.replace(paper_vehicle.engine, A_e=8.878))
    d = stability_derivatives(build_model(vehicle, freestream="fixed"), vehicle.nominal)
    worst = 0.0
    for name, ref in TABLE5.items():
        r, c = _index(name)
        if ref[1] != 0.0:
            worst = max(worst, abs(d.thrust[r, c] * TABLE5_FACTOR[c] / ref[1] - 1.0))
    assert worst < 3e-5


def test_station_values_and_thrust(paper_model, paper_vehicle):
    loads = paper_model.evaluate(paper_vehicle.nominal)
    for key, ref in STATIONS.items():
        value = loads.thrust_force if key == "thrust" else loads.stations[key]
        assert value == pytest.approx(ref, rel=1e-6), key


def test_exhaust_loads(paper_model, paper_vehicle):
    loads = paper_model.evaluate(paper_vehicle.nominal)
    np.testing.assert_allclose(loads.exhaust, [EXHAUST_LOADS[k] for k in LOADS], rtol=2e-6)  # printed to 6 digits


def test_loads_equal_an_independent_evaluation(paper_model, paper_vehicle):
    """Each part against tests/test_analytic.py's nonlinear loads (Gauss-Legendre region I, the
    engine chain of analytic.py): 1e-12 relative; the Z_T, Q_T rows exactly 0 (Table 3)."""
    loads = paper_model.evaluate(paper_vehicle.nominal)
    ref = all_loads(paper_vehicle, paper_vehicle.nominal)
    for part in PARTS:
        np.testing.assert_allclose(getattr(loads, part), ref[part], rtol=1e-12, atol=0, err_msg=part)
    assert loads.thrust[1] == 0.0 and loads.thrust[3] == 0.0


def _loads_from_f(model, vehicle) -> np.ndarray:
    """(X, Z, M, Q) backed out of f's xdot at the nominal point through Eqs. (63)-(66), (72) by hand."""
    nom, mp, el = vehicle.nominal, vehicle.mass, vehicle.elastic
    fs = nom.freestream
    a, theta = nom.alpha, nom.alpha
    u, w = fs.velocity * np.cos(a), fs.velocity * np.sin(a)
    x = [vehicle.altitude, u, a, theta, 0.0, 0.0, 0.0]
    xdot = np.asarray(model.f(x, nom.controls.as_list(), model.default_p())).ravel()
    u_dot, alpha_dot, q_dot, eta_ddot = xdot[1], xdot[2], xdot[4], xdot[6]
    w_dot = (alpha_dot * (u**2 + w**2) + w * u_dot) / u
    return np.array([mp.mass * (u_dot + mp.g * np.sin(theta)), mp.mass * (w_dot - mp.g * np.cos(theta)),
                     mp.Iyy * q_dot, el.m_bar * eta_ddot])


def test_f_carries_the_total_of_the_independent_parts(paper_model, paper_vehicle):
    """f's loads (a second path: the equations of motion) = the sum of the independent parts."""
    ref = all_loads(paper_vehicle, paper_vehicle.nominal)
    total = ref["aero"] + ref["thrust"] + ref["exhaust"]
    np.testing.assert_allclose(_loads_from_f(paper_model, paper_vehicle), total, rtol=1e-9, atol=1e-8)


def test_nominal_point_is_not_a_trim(paper_model, paper_vehicle):
    """docs/model/00-summary.md §9, to its printed digits: net X ~ 7 lbf/ft, M ~ -550 ft lbf/ft,
    lift about 2.4 times the weight, Z + mg cos(theta) ~ -2.2e4 lbf/ft, Q ~ 1.9e4 ft lbf/ft and a
    static deflection eta = Q/(m_bar omega^2) ~ 1.5; from the independently evaluated loads."""
    ref = all_loads(paper_vehicle, paper_vehicle.nominal)
    X, Z, M, Q = ref["aero"] + ref["thrust"] + ref["exhaust"]
    mg = paper_vehicle.mass.mass * paper_vehicle.mass.g
    el = paper_vehicle.elastic
    assert round(X) == 7
    assert round(M, -1) == -550
    assert round(-Z / mg, 1) == 2.4
    assert round(Z + mg * np.cos(paper_vehicle.nominal.alpha), -3) == -22000
    assert round(Q, -3) == 19000
    assert round(Q / (el.m_bar * el.omega**2), 1) == 1.5
    # and the model's own loads say the same
    np.testing.assert_allclose(paper_model.evaluate(paper_vehicle.nominal).total, [X, Z, M, Q], rtol=1e-9, atol=1e-8)
