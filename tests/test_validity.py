"""The "no valid operating point" diagnosis (hsv_casadi/trim/validity.py): where it must fire and
where it must not, in hsv.trim and in the check itself."""

from __future__ import annotations

import re

import numpy as np
import pytest

import hsv_casadi as hsv
from hsv_casadi.trim import trimmer_for
from hsv_casadi.trim.nlp import TRIM_CONSTRAINTS
from hsv_casadi.trim.validity import STAGES, check_function, decide, none_valid, point_inputs, starts

T0 = {"T0": 2000.0}


@pytest.fixture(scope="module")
def atm_model(paper_vehicle):
    return hsv.build_model(paper_vehicle, freestream="atmosphere")


@pytest.fixture(scope="module")
def check(atm_model):
    return check_function(atm_model, square=True)


def runs(fn, model, mach, h, stage):
    cond = hsv.FlightCondition.from_mach_altitude(mach, h)
    c = point_inputs(cond.velocity, h, 0.0, 2000.0, model.default_p(), stage)
    out = [[np.asarray(o, dtype=float).ravel() for o in fn(z0, c)] for z0 in starts(True)]
    return tuple(np.array([r[k] for r in out]) for k in range(5))


def test_no_valid_point_at_mach_5_110kft_with_T0_2000R(atm_model, check):
    stages = [runs(check, atm_model, 5.0, 110e3, k) for k in range(len(STAGES))]
    assert none_valid(stages[-1])
    answer = decide(stages)
    assert answer is not None and answer.stage == 2 and answer.binding == ("combustor_unchoked",)
    assert answer.t < 0
    tp = hsv.trim(atm_model, hsv.FlightCondition.from_mach_altitude(5.0, 110e3), fix=T0)
    assert not tp.converged and tp.status == "combustor-choked" and tp.method == "validity check"
    assert tp.reason == ("no valid operating point at M = 5, h = 110,000 ft: with the fixed T0 = 2000 R the "
                          "combustor chokes wherever the inlet is started, for every alpha, delta and A_D within "
                          "their limits")
    # no number in it but the condition's and the fixed T0: nothing of where a solver stopped
    assert re.findall(r"\d+(?:,\d{3})*(?:\.\d+)?", tp.reason) == ["5", "110,000", "0", "2000"]
    # the reported point is the check's: the point closest to validity, the combustor choked there
    assert tp.margins["combustor_unchoked"] < 0
    assert min(tp.margins[k] / atm_model.constraint_scales[atm_model.constraint_names.index(k)]
               for k in TRIM_CONSTRAINTS) == pytest.approx(answer.t, rel=1e-9)


def test_no_diagnosis_where_a_valid_point_exists(atm_model, check):
    # Mach 6, 110 kft, T0 = 2000 R: valid points exist (the combustor chokes before thrust balances drag)
    assert not none_valid(runs(check, atm_model, 6.0, 110e3, len(STAGES) - 1))
    tp = hsv.trim(atm_model, hsv.FlightCondition.from_mach_altitude(6.0, 110e3), fix=T0)
    assert tp.status == "combustor-choked" and tp.method == "ipopt (feasibility)"
    assert tp.reason.startswith("the combustor chokes before thrust balances drag at M = 6")
    # min-control: the check is not run (T0 free: the inlet diagnosis explains low Mach)
    tp = hsv.trim(atm_model, hsv.FlightCondition.from_mach_altitude(2.0, 60e3))
    assert tp.status == "diffuser-unstart" and tp.method != "validity check"
    assert trimmer_for(atm_model)._checks.keys() <= {True}
