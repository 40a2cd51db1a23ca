"""The step-time probe of ``bench_as_filed.py``: run in a fresh interpreter on one tree (its
``hsv_casadi`` first on ``PYTHONPATH``), it prints one JSON line of median steps [s].

Only what both trees have is used for the old paths: ``mpc.ocp(method="linear" | "rti")`` at the
Mach 8, 85,000 ft trim, each on the 1 deg alpha perturbation and the 1 deg command step, 5 s each
on the nonlinear plant (``bench_mpc.py``'s closed loops). Where the tree has the tracking
controllers (``mpc.controller``), the linear MPC and the NMPC on the first 2 s of the climb and
acceleration at k_aero = 0.9 (``bench_mpc.py``'s tracking rows). Usage:
``python _as_filed_probe.py ROOT`` (ROOT: the tree whose package must be the one imported).
"""

from __future__ import annotations

import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np

HORIZON, DT = 50, 0.02


def main(root: str) -> dict[str, float]:
    warnings.simplefilter("ignore")
    import hsv_casadi as hsv
    from hsv_casadi import mpc

    if not Path(hsv.__file__).resolve().is_relative_to(Path(root).resolve()):
        raise SystemExit(f"the probe imported {hsv.__file__}, not the package of {root}")
    model = hsv.build_model(hsv.load_case("chavez_schmidt_1994"), freestream="atmosphere")
    tp = hsv.trim(model, hsv.FlightCondition.from_mach_altitude(8.0, 85_000.0))
    x_perturbed = np.array(tp.x)
    x_perturbed[2] += math.radians(1.0)
    step_ref = {"alpha": tp.alpha + math.radians(1.0)}
    out: dict[str, float] = {}
    for name, method in (("old linear", "linear"), ("old RTI", "rti")):
        ctrl = mpc.ocp(model, tp, horizon=HORIZON, dt=DT, method=method)
        ctrl.reset()
        a = mpc.closed_loop(model, ctrl, x_perturbed, 5.0).solve_times
        ctrl.reset()
        b = mpc.closed_loop(model, ctrl, tp.x, 5.0, reference=lambda _t: step_ref).solve_times
        out[name] = float(np.median(np.concatenate([a, b])))
    if hasattr(mpc, "controller"):
        h0, V0 = float(tp.x[0]), float(tp.x[1] / math.cos(tp.x[2]))

        def climb(t: float) -> dict[str, float]:
            shape = 0.5 - 0.5 * math.cos(math.pi * min(t / 60.0, 1.0))
            return {"h": h0 + 2000.0 * shape, "V": V0 + 200.0 * shape}

        for kind in ("mpc", "nmpc"):
            ctrl = mpc.controller(kind, model, tp, settings=mpc.TrackingSettings(horizon=HORIZON, dt=DT))
            times = mpc.closed_loop(model, ctrl, tp.x, 2.0, params={"k_aero": 0.9}, reference=climb).solve_times
            out[kind] = float(np.median(times))
    return out


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1])))
