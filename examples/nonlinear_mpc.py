"""Nonlinear MPC (real-time iteration) of the vehicle at Mach 8, 85,000 ft.

One Gauss-Newton SQP step per 0.02 s sample on the multiple-shooting problem of the RK4
step Function over 50 samples (``method="rti"``): the discrete Jacobians and the validity
margins at every node come from one Function mapped over the horizon and compiled to C,
the QP is condensed and solved by a dual active-set method, and the trajectory is shifted
to warm-start the next sample. The plant is the nonlinear model at a finer RK4 step, with
k_aero = 0.9 and 1.1 as well as 1. Run it:

    python examples/nonlinear_mpc.py            # the criteria
    python examples/nonlinear_mpc.py --plot docs/img/mpc_closed_loop.png
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np
from mpc_common import DT, HORIZON, Setup, perturbed, report, run_open_loop, run_scenarios, setup

from hsv_casadi import mpc
from hsv_casadi.mpc.simulate import closed_loop


def controller(s: Setup) -> mpc.Controller:
    return mpc.ocp(s.model, s.trim, horizon=HORIZON, dt=DT, method="rti")


def plot(s: Setup, path: str) -> None:
    """alpha, q, eta, delta and T0 against time, open and closed loop (needs the plot extra)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ol = run_open_loop(s)
    cl = closed_loop(s.model, controller(s), perturbed(s), 5.0)
    fig, axes = plt.subplots(5, 1, figsize=(7.5, 9.0), sharex=True)
    # the open loop is drawn until its alpha is 5 deg off (it diverges, and the model leaves its validity)
    off = np.abs(ol.state("alpha") - s.trim.alpha) > math.radians(5.0)
    n_ol = int(np.argmax(off)) if off.any() else ol.t.size
    rows = [("alpha", "alpha [deg]", True), ("q", "q [deg/s]", True), ("eta", "eta [-]", False),
            ("delta", "delta [deg]", True), ("T0", "T0 [R]", False)]
    for ax, (name, label, deg) in zip(axes, rows, strict=True):
        conv = math.degrees(1.0) if deg else 1.0
        for tr, n, style, lab in ((ol, n_ol, "--", "open loop (trim controls held)"),
                                  (cl, cl.t.size, "-", "NMPC (RTI), closed loop")):
            if name in ("delta", "T0"):
                y, t = tr.input(name) * conv, tr.t[:-1]
            else:
                y, t = tr.state(name) * conv, tr.t
            ax.plot(t[:n], y[:n], style, label=lab)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylim(math.degrees(s.trim.alpha) - 1.0, math.degrees(s.trim.alpha) + 3.0)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Mach 8, 85,000 ft: 1 deg alpha perturbation, nonlinear plant (RK4, 5 ms)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plot", metavar="PNG", help="write the open/closed-loop plot")
    args = parser.parse_args(argv)
    s = setup()
    if args.plot:
        plot(s, args.plot)
        print(f"wrote {args.plot}")
        return 0
    return report(s, run_scenarios(s, controller(s)))


if __name__ == "__main__":
    sys.exit(main())
