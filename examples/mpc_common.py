"""What the MPC examples share: the Mach 8, 85,000 ft trim, the scenarios and the criteria.

Every scenario runs on the NONLINEAR model (RK4, 4 substeps per 0.02 s sample, finer than
any controller's model), see :mod:`hsv_casadi.mpc.simulate`:

* open loop: a 1 deg alpha perturbation with the trim's controls held;
* closed loop: the same perturbation, and a 1 deg alpha command step from the trim, each
  with the plant's aerodynamic forces at k_aero = 1, 0.9 and 1.1 (the controller keeps 1).

The criteria (docs/mpc.md, Examples): open loop, the perturbation grows more than tenfold within 5 s;
closed loop, alpha is within 0.05 deg of its target over the last second of the 5 s run;
every control bound, state bound and validity margin holds at every sample.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

import hsv_casadi as hsv
from hsv_casadi.model.vehicle import CONTROLS, STATES
from hsv_casadi.mpc.simulate import Trajectory, closed_loop, open_loop

DT = 0.02  #: controller sample [s]
HORIZON = 50  #: samples (1 s)
DURATION = 5.0  #: [s]
PERTURBATION = math.radians(1.0)  #: [rad]
TOLERANCE_DEG = 0.05
K_AERO = (1.0, 0.9, 1.1)
#: state bounds the closed loop must respect (model.bounds)
CHECKED_STATES = ("alpha", "q", "eta", "eta_dot", "h")


@dataclass
class Setup:
    model: hsv.VehicleModel
    trim: hsv.TrimPoint


def setup() -> Setup:
    vehicle = hsv.load_case("chavez_schmidt_1994")
    model = hsv.build_model(vehicle, freestream="atmosphere")
    point = hsv.trim(model, hsv.FlightCondition.from_mach_altitude(8.0, 85_000.0))
    hsv.require_converged(point)
    return Setup(model, point)


def perturbed(s: Setup) -> np.ndarray:
    x0 = np.array(s.trim.x)
    x0[STATES.index("alpha")] += PERTURBATION
    return x0


def run_open_loop(s: Setup) -> Trajectory:
    return open_loop(s.model, perturbed(s), s.trim.u, DURATION, DT)


def run_scenarios(s: Setup, controller: Any, k_aero: Sequence[float] = K_AERO) -> dict[str, Trajectory]:
    """Both closed-loop scenarios at each ``k_aero`` of the plant, ``controller.reset()`` before each."""
    runs: dict[str, Trajectory] = {}
    step_ref = {"alpha": s.trim.alpha + PERTURBATION}
    for k in k_aero:
        plant = {"k_aero": k}
        controller.reset()
        runs[f"perturbation k_aero={k:g}"] = closed_loop(s.model, controller, perturbed(s), DURATION, params=plant)
        controller.reset()
        runs[f"step k_aero={k:g}"] = closed_loop(s.model, controller, s.trim.x, DURATION, params=plant,
                                                 reference=lambda _t: step_ref)
    return runs


def open_loop_growth_time(s: Setup, traj: Trajectory) -> float:
    """The first time [s] the alpha perturbation exceeds ten times its initial size (inf if never)."""
    err = np.abs(traj.state("alpha") - s.trim.alpha)
    above = np.flatnonzero(err > 10.0 * PERTURBATION)
    return float(traj.t[above[0]]) if above.size else math.inf


def violations(s: Setup, name: str, traj: Trajectory) -> list[str]:
    """Every criterion the closed-loop run misses (empty: all met)."""
    out: list[str] = []
    target = s.trim.alpha + (PERTURBATION if name.startswith("step") else 0.0)
    last_second = traj.t >= DURATION - 1.0 - 1e-9
    err = np.degrees(np.abs(traj.state("alpha") - target))[last_second]
    if not np.all(err <= TOLERANCE_DEG):
        out.append(f"{name}: alpha off its target by {err.max():.4f} deg in the last second")
    b = s.model.bounds
    for i, n in enumerate(CONTROLS):
        lo, hi = b[n]
        if not np.all((traj.u[:, i] >= lo) & (traj.u[:, i] <= hi)):
            out.append(f"{name}: control {n} leaves [{lo:g}, {hi:g}]")
    for n in CHECKED_STATES:
        lo, hi = b[n]
        v = traj.state(n)
        if not np.all((v >= lo) & (v <= hi)):
            out.append(f"{name}: state {n} leaves [{lo:g}, {hi:g}]")
    worst = traj.margins.min(axis=0)
    for n, m in zip(traj.margin_names, worst, strict=True):
        if not m >= 0.0:
            out.append(f"{name}: validity margin {n} = {m:.3g} < 0")
    return out


def summary(s: Setup, runs: dict[str, Trajectory]) -> str:
    lines = [f"{'run':28s} {'alpha err end [deg]':>20s} {'min margin':>11s} {'step median [ms]':>17s} "
             f"{'worst [ms]':>11s}"]
    for name, tr in runs.items():
        target = s.trim.alpha + (PERTURBATION if name.startswith("step") else 0.0)
        err = math.degrees(abs(tr.state("alpha")[-1] - target))
        lines.append(f"{name:28s} {err:20.4f} {tr.margins.min():11.4f} {np.median(tr.solve_times) * 1e3:17.3f} "
                     f"{tr.solve_times.max() * 1e3:11.3f}")
    return "\n".join(lines)


def report(s: Setup, runs: dict[str, Trajectory]) -> int:
    """Print the summary and the open-loop growth; exit code 0 when every criterion is met."""
    ol = run_open_loop(s)
    t10 = open_loop_growth_time(s, ol)
    print(f"open loop: the 1 deg alpha perturbation grows tenfold at t = {t10:.2f} s")
    print(summary(s, runs))
    bad = [v for name, tr in runs.items() for v in violations(s, name, tr)]
    if t10 > DURATION:
        bad.append("open loop: the perturbation does not grow tenfold within 5 s")
    for b in bad:
        print("MISSED:", b)
    print("all criteria met" if not bad else f"{len(bad)} criteria missed")
    return 0 if not bad else 1
