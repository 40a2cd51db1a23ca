"""The MPC examples run as tests: their criteria (docs/mpc.md, examples/mpc_common.py) on the NONLINEAR plant.

Open loop, a 1 deg alpha perturbation grows tenfold within 5 s; closed loop, alpha is within
0.05 deg of its target over the last second of 5 s after the perturbation and after a 1 deg
command step, with every control bound, state bound and validity margin held at every sample,
for k_aero = 1, 0.9 and 1.1 in the plant (1 in the controller).
"""

from __future__ import annotations

import importlib
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.fixture(scope="module")
def common():
    sys.path.insert(0, str(EXAMPLES))
    try:
        yield importlib.import_module("mpc_common")
    finally:
        sys.path.remove(str(EXAMPLES))


@pytest.fixture(scope="module")
def s(common):
    return common.setup()


def _example(name):
    sys.path.insert(0, str(EXAMPLES))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(EXAMPLES))


def _assert_criteria(common, s, runs, count=6):
    assert len(runs) == count
    bad = [v for name, tr in runs.items() for v in common.violations(s, name, tr)]
    assert not bad, "\n".join(bad)
    return runs


def test_open_loop_grows_tenfold_within_5s(common, s):
    ol = common.run_open_loop(s)
    assert common.open_loop_growth_time(s, ol) <= 5.0


def test_criteria_can_fail(common, s):
    """The checks see a miss: a run that stays 1 deg off, and a negative margin."""
    ol = common.run_open_loop(s)
    bad = common.violations(s, "perturbation k_aero=1", ol)
    assert any("alpha off its target" in b for b in bad)


def test_linear_mpc_example(common, s):
    ex = _example("linear_mpc")
    runs = _assert_criteria(common, s, common.run_scenarios(s, ex.controller(s)))
    times = np.concatenate([tr.solve_times for tr in runs.values()])
    assert times.size == 6 * 250


def test_nonlinear_mpc_example(common, s):
    ex = _example("nonlinear_mpc")
    _assert_criteria(common, s, common.run_scenarios(s, ex.controller(s)))


#: The plants the do-mpc example flies, one test each (those of examples/mpc_common.py).
DOMPC_PLANTS = (1.0, 0.9, 1.1)


def test_the_dompc_tests_fly_every_plant_of_the_examples(common):
    assert sorted(DOMPC_PLANTS) == sorted(common.K_AERO)


@pytest.mark.slow
@pytest.mark.parametrize("k_aero", DOMPC_PLANTS)
def test_dompc_example(common, s, k_aero):
    """do-mpc's MPC meets the criteria in both scenarios at each plant; at horizon 2 (0.04 s), not
    the example's 10: what is tested is our model in do-mpc (its right-hand side, margins as
    nonlinear constraints on a predicted state, bounds, scaling, the LQR terminal cost carrying
    the horizon's tail), which closes the loop to the same criteria at any horizon, and IPOPT's
    Hessian of the Lagrangian through the RK4 stages (most of a sample's time: 267,000 SX
    instructions at horizon 3, against 10,400 for the constraints) grows with it: the six
    scenarios take 16 s at horizon 2 and 75 s at 10 (with IPOPT's monotone barrier update instead
    of the example's adaptive one: 13 s at 1, 20 s at 2, 28 s at 3, 40 s at 5, 93 s at 10). One
    test per plant, so that the suite's workers share them."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # do-mpc: its optional PyTorch part; casadi's numpy-mode notice
        pytest.importorskip("do_mpc")
        ex = _example("dompc_mpc")
        runs = common.run_scenarios(s, ex.DoMPCController(s, horizon=2), k_aero=(k_aero,))
        _assert_criteria(common, s, runs, count=2)


def test_plot_writes_a_png(s, tmp_path):
    pytest.importorskip("matplotlib")
    ex = _example("nonlinear_mpc")
    out = tmp_path / "cl.png"
    ex.plot(s, str(out))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
