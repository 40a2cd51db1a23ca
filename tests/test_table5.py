"""The model's algorithmic derivatives reproduce Chavez & Schmidt (1994) Table 5.

Tolerances (docs/model/00-overview.md §7): aerodynamic and exhaust-gas parts
1e-4 relative, engine thrust 3e-4 (the printed A_e/b = 8.88 ft gives a common +2.0-2.3e-4),
totals 3e-4 except X_alpha (1e-3) and X_eta (3e-3), small differences of large terms that
inherit the thrust deviation; structural zeros exactly 0.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from reference import EXHAUST_LOADS, STATIONS, TABLE5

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
    d = stability_derivatives(build_model(vehicle), vehicle.nominal)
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


def test_thrust_moment_arm_and_zero_rows(paper_model, paper_vehicle):
    """M_T = (h - zbar) X_T and Z_T = Q_T = 0 (Table 3)."""
    loads = paper_model.evaluate(paper_vehicle.nominal)
    g = paper_vehicle.geometry
    assert loads.thrust[2] == pytest.approx((g.height - g.z_cg) * loads.thrust[0], rel=1e-14)
    assert loads.thrust[1] == 0.0 and loads.thrust[3] == 0.0
    assert loads.total == pytest.approx(loads.aero + loads.thrust + loads.exhaust, rel=1e-14)


def test_nominal_point_is_not_a_trim(paper_model, paper_vehicle):
    """docs/model/00-overview.md §9: net X ~ 7 lb/ft, Z + mg cos(theta) ~ -2.2e4 lb/ft, Q ~ 1.9e4."""
    loads = paper_model.evaluate(paper_vehicle.nominal)
    mg = paper_vehicle.mass.mass * paper_vehicle.mass.g
    lift_excess = loads.total[1] + mg * np.cos(paper_vehicle.nominal.alpha)
    assert abs(loads.total[0]) < 20.0
    assert lift_excess == pytest.approx(-2.2e4, rel=0.05)
    assert loads.total[3] == pytest.approx(1.9e4, rel=0.05)
