"""do-mpc closing the loop on the vehicle at Mach 8, 85,000 ft (needs the ``mpc`` extra).

The model goes to do-mpc as a discrete-time model whose right-hand side is our RK4 step
Function F(x, u, p) (``hsv_casadi.mpc.discretize``) with the states and inputs named as
ours; the validity margins of ``model.constraints`` become do-mpc nonlinear constraints
(``set_nl_cons``), the bounds come from ``model.bounds`` and the scaling from
``model.variable_scales``. An alpha-error integral state gives offset-free tracking, and the terminal
cost is the LQR cost-to-go of the trim's linear model, both as in ``hsv_casadi.mpc.ocp``.
do-mpc solves the NLP with IPOPT at each sample (its own warm start), so the horizon here is
10 samples (0.2 s; the LQR terminal cost carries the rest) to keep the run short. The plant is
our nonlinear model at a finer RK4 step:

    python examples/dompc_mpc.py
"""

from __future__ import annotations

import sys
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from mpc_common import DT, Setup, report, run_scenarios, setup

from hsv_casadi import mpc
from hsv_casadi.model.vehicle import CONTROLS, STATES

HORIZON_DOMPC = 10


@dataclass
class Step:
    u: np.ndarray
    solve_time: float


class DoMPCController:
    """do-mpc's MPC on the discrete model, with the step(x, reference) of hsv_casadi.mpc's controllers."""

    def __init__(self, s: Setup, horizon: int = HORIZON_DOMPC) -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # do-mpc warns that its optional PyTorch part is absent
            import do_mpc
        self.trim_point, self.dt, self.p = s.trim, DT, np.asarray(s.trim.p, dtype=float)
        model, tp = s.model, s.trim
        ref = mpc.ocp(model, tp, horizon=horizon, dt=DT, method="linear")  # weights, scaling, LQR terminal cost
        sc = ref.scaling
        F = mpc.discretize(model, DT).F
        m = do_mpc.model.Model("discrete", "SX")
        x = ca.vertcat(*(m.set_variable("_x", n) for n in STATES))
        z = m.set_variable("_x", "alpha_integral")
        u = ca.vertcat(*(m.set_variable("_u", n) for n in CONTROLS))
        alpha_ref = m.set_variable("_tvp", "alpha_ref")
        x_next = F(x, u, ca.DM(self.p))
        for i, n in enumerate(STATES):
            m.set_rhs(n, x_next[i])
        a = STATES.index("alpha")
        alpha_ref_hat = (alpha_ref - sc.x0[a]) / sc.s_x[a]
        m.set_rhs("alpha_integral", z + DT * ((x[a] - sc.x0[a]) / sc.s_x[a] - alpha_ref_hat))
        e = ca.vertcat((x - ca.DM(sc.x0)) / ca.DM(sc.s_x), z)
        e[a] -= alpha_ref_hat
        du = (u - ca.DM(sc.u0)) / ca.DM(sc.s_u)
        margins = model.constraints(x, u, ca.DM(self.p))
        m.set_expression("stage_cost", ca.bilin(ca.DM(ref.Q), e, e) + ca.bilin(ca.DM(ref.R), du, du))
        m.set_expression("terminal_cost", ca.bilin(ca.DM(ref.Q_terminal), e, e))
        m.set_expression("margins", margins / ca.DM(model.constraint_scales))
        m.setup()
        c = do_mpc.controller.MPC(m)
        c.settings.n_horizon = horizon
        c.settings.t_step = DT
        c.settings.store_full_solution = False
        # IPOPT from the previous sample's solution and multipliers (do-mpc passes them as the initial
        # guess), with a small initial barrier, the adaptive barrier update and a 1e-6 tolerance: the
        # same closed loop (the criteria of examples/mpc_common.py) in fewer iterations a sample
        # (at horizon 2, 3.0 instead of 3.9 with the monotone update, and 21 % less time)
        c.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0,
                                  "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-3,
                                  "ipopt.mu_strategy": "adaptive", "ipopt.tol": 1e-6, "ipopt.acceptable_tol": 1e-4}
        c.set_objective(lterm=m.aux["stage_cost"], mterm=m.aux["terminal_cost"])
        c.set_rterm(delta=0.0, A_D=0.0, T0=0.0)
        for n in CONTROLS:
            lo, hi = model.bounds[n]
            c.bounds["lower", "_u", n], c.bounds["upper", "_u", n] = lo, hi
            c.scaling["_u", n] = model.variable_scales[n]
        for n in STATES:
            c.scaling["_x", n] = model.variable_scales[n]
        for n in (STATES[i] for i in ref.bounded_state_indices):  # the state bounds hsv_casadi.mpc keeps
            lo, hi = model.bounds[n]
            c.bounds["lower", "_x", n], c.bounds["upper", "_x", n] = lo, hi
        for i, n in enumerate(model.constraint_names):
            c.set_nl_cons(n, -m.aux["margins"][i], ub=0.0)
        self._alpha_ref = float(tp.alpha)
        tvp = c.get_tvp_template()

        def tvp_fun(_t: float) -> Any:
            tvp["_tvp", :, "alpha_ref"] = self._alpha_ref
            return tvp

        c.set_tvp_fun(tvp_fun)
        c.setup()
        self.controller, self.scaling = c, sc
        self.reset()

    def reset(self) -> None:
        """Forget the integral state and start the next run from the trim (do-mpc's initial guess)."""
        c, tp = self.controller, self.trim_point
        self.z = 0.0
        c.reset_history()
        c.x0 = np.append(tp.x, 0.0)
        c.u0 = np.asarray(tp.u, dtype=float)
        c.set_initial_guess()

    def step(self, x: np.ndarray, reference: Mapping[str, float] | None = None) -> Step:
        t0 = time.perf_counter()
        self._alpha_ref = float(reference["alpha"]) if reference else float(self.trim_point.alpha)
        xa = np.append(np.asarray(x, dtype=float), self.z).reshape(-1, 1)
        u = np.asarray(self.controller.make_step(xa), dtype=float).ravel()
        a = STATES.index("alpha")
        sc = self.scaling
        self.z += DT * ((xa[a, 0] - sc.x0[a]) / sc.s_x[a] - (self._alpha_ref - sc.x0[a]) / sc.s_x[a])
        return Step(u, time.perf_counter() - t0)


def main() -> int:
    s = setup()
    return report(s, run_scenarios(s, DoMPCController(s)))


if __name__ == "__main__":
    sys.exit(main())
