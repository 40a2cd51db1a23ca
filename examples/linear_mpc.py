"""Linear MPC of the Chavez & Schmidt vehicle at Mach 8, 85,000 ft, closed on the nonlinear model.

The controller is the trim's exact linearisation, discretised by zero-order hold over
dt = 0.02 s and condensed into a dense QP over a 50-sample horizon (``method="linear"``):
delta, A_D and T0 bounds, the state bounds and every validity margin (combustor choking,
diffuser start, ...) linearised at the trim, as hard constraints. Run it:

    python examples/linear_mpc.py
"""

from __future__ import annotations

import sys

from mpc_common import DT, HORIZON, Setup, report, run_scenarios, setup

from hsv_casadi import mpc


def controller(s: Setup) -> mpc.Controller:
    return mpc.ocp(s.model, s.trim, horizon=HORIZON, dt=DT, method="linear")


def main() -> int:
    s = setup()
    return report(s, run_scenarios(s, controller(s)))


if __name__ == "__main__":
    sys.exit(main())
