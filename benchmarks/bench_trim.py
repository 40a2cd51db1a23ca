"""Trim benchmark at Mach 8, 85,000 ft (US 1976 atmosphere model): ours against two FD root-finders.

Ours (the Trimmer's NLP is built once, outside the timings):

* cold: ``Trimmer(model).trim(condition, spec)`` with the default level-flight spec
  (min-control objective), and with ``fix={"T0": T}``, T the T0 of that default trim
  (a square problem: 4 force balances in alpha, delta, A_D, eta);
* warm: ``.trim(condition2, spec2, warm_start=previous)`` at Mach 8.05, same altitude, from
  the Mach-8 trim of the same kind, for both specs (target: warm <= 1.5 ms, benchmarks/README.md).

Baselines, same run, same square problem (T0 = T, h = 85,000 ft, q = 0, eta_dot = 0, the
speed of the flight condition), the same model function ``f`` and the same start (alpha
-2 deg, delta 30.02 deg, A_D 0.1482, eta 0):

* A: python-control's ``find_operating_point`` (scipy ``root``, 'hybr', finite-difference
  Jacobian) on a ``control.nlsys`` wrapping f. It cannot tie theta = alpha and
  u = V cos(alpha), so it solves the equivalent 6 x 6 system: free u, alpha, theta, eta,
  delta, A_D; h_dot = u_dot = alpha_dot = q_dot = eta_ddot = 0 and the output V = V_c.
  Its default tolerance (xtol 1.5e-8 on the step) stops short of our 1e-9 residual, so it is
  also run with xtol = 1e-14 (same accuracy as ours);
* B: ``scipy.optimize.least_squares`` (default 'trf', 2-point FD Jacobian) on the 4 scaled
  residuals in the 4 unknowns, ties imposed, no bounds and no validity constraints.

Every answer is judged with OUR residual, recomputed from f: (V - V_c)/V_c, h_dot/V_c,
u_dot/g, V_c alpha_dot/g, q_dot Iyy/(m g L), eta_dot/omega1, eta_ddot/omega1^2 (max-norm;
converged means <= trim.RESIDUAL_TOLERANCE).

Run ``python benchmarks/bench_trim.py [--output results.json] [--repeat N]``. Nothing is
asserted; read the ratios (benchmarks/README.md).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
import warnings
from typing import Any

import numpy as np
from _common import Timing, bench_main, fmt_time, machine, measure, print_table, ratio
from scipy.optimize import least_squares

from hsv_casadi.case_file import load_case
from hsv_casadi.flight import FlightCondition
from hsv_casadi.model.vehicle import CONTROLS, STATES, build_model
from hsv_casadi.trim import RESIDUAL_TOLERANCE, Trimmer
from hsv_casadi.trim.nlp import FlatFunction
from hsv_casadi.trim.spec import steady_spec

CASE = "chavez_schmidt_1994"
MACH, MACH2, ALTITUDE_FT = 8.0, 8.05, 85000.0
#: The target for a warm-started trim [s] (benchmarks/README.md, Targets).
WARM_TARGET_S = 1.5e-3
#: Cold trims against python-control's find_operating_point at its default tolerance: (name, ratio, at most).
COLD_RATIO_TARGETS = (("square", "ours_cold_square / A_default", 0.3),
                      ("min-control", "ours_cold_min_control / A_default", 0.5))
#: The common start: alpha [rad], delta [rad], A_D [-], eta [-].
START = np.array([math.radians(-2.0), math.radians(30.02), 0.1482, 0.0])
UNKNOWNS = ("alpha", "delta", "A_D", "eta")
CONDITIONS = ("speed", "h_dot", "u_dot", "alpha_dot", "q_dot", "eta_dot", "eta_ddot")


class _Counting:
    """A callable that counts its calls (for the untimed evaluation counts)."""

    def __init__(self, fn) -> None:
        self.fn, self.calls = fn, 0

    def __call__(self, *args, **kwargs):
        self.calls += 1
        return self.fn(*args, **kwargs)

    def __getattr__(self, name: str):  # size1_in, name_out, ... of a casadi.Function
        return getattr(self.fn, name)


@dataclasses.dataclass
class Problem:
    """The square level-flight problem at one condition, T0 fixed, on the model's f."""

    model: Any
    vehicle: Any
    condition: FlightCondition
    T0: float

    def __post_init__(self) -> None:
        mp, el = self.vehicle.mass, self.vehicle.elastic
        self.p = self.model.default_p()
        self.V = self.condition.velocity
        self.scale4 = np.array([1 / mp.g, self.V / mp.g, mp.Iyy / (mp.mass * mp.g * self.vehicle.geometry.length),
                                1 / el.omega**2])
        self.f = _Counting(self.model.f)

    def xu(self, z) -> tuple[np.ndarray, np.ndarray]:
        """(alpha, delta, A_D, eta) -> x, u with theta = alpha, u = V cos(alpha), h, q, eta_dot, T0 fixed."""
        a, d, ad, eta = z
        return (np.array([self.condition.altitude, self.V * math.cos(a), a, a, 0.0, eta, 0.0]),
                np.array([d, ad, self.T0]))

    def xdot(self, x, u) -> np.ndarray:
        return np.asarray(self.f(x, u, self.p), dtype=float).ravel()

    def residual4(self, z) -> np.ndarray:
        """(u_dot/g, V alpha_dot/g, q_dot Iyy/(m g L), eta_ddot/omega1^2): baseline B's function."""
        x, u = self.xu(z)
        return self.xdot(x, u)[[1, 2, 4, 6]] * self.scale4

    def residual(self, x, u) -> dict[str, float]:
        """OUR scaled residual of every targeted condition (docs/conventions.md §4), from f (not counted)."""
        mp, el = self.vehicle.mass, self.vehicle.elastic
        xd = np.asarray(self.model.f(x, u, self.p), dtype=float).ravel()
        V = x[1] / math.cos(x[2])
        L = self.vehicle.geometry.length
        return {"speed": (V - self.V) / self.V, "h_dot": xd[0] / self.V, "u_dot": xd[1] / mp.g,
                "alpha_dot": self.V * xd[2] / mp.g, "q_dot": xd[4] * mp.Iyy / (mp.mass * mp.g * L),
                "eta_dot": xd[5] / el.omega, "eta_ddot": xd[6] / el.omega**2}


def unknowns(x, u) -> np.ndarray:
    return np.array([x[2], u[0], u[1], x[5]])


def distance(z, z_ref) -> dict[str, float]:
    """Max relative distance over the 4 unknowns, and each difference in its unit."""
    d = np.asarray(z) - np.asarray(z_ref)
    return {"max_rel": float(np.max(np.abs(d) / np.maximum(np.abs(z_ref), 1e-12))),
            "alpha_deg": math.degrees(d[0]), "delta_deg": math.degrees(d[1]), "A_D": float(d[2]), "eta": float(d[3])}


def nlsys_for(problem: Problem):
    """control.nlsys wrapping f: states x, inputs u, output V (params fixed inside)."""
    import control

    def update(t, x, u, params):
        return problem.xdot(x, u)

    def output(t, x, u, params):
        return np.array([x[1] / math.cos(x[2])])

    return control.nlsys(update, output, states=list(STATES), inputs=list(CONTROLS), outputs=["V"], name="hsv")


def solve_A(problem: Problem, sys_, z0, root_kwargs: dict | None = None):
    """find_operating_point on the 6 x 6 equivalent system (see the module docstring)."""
    import control

    x0, u0 = problem.xu(z0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        op = control.find_operating_point(
            sys_, x0, u0, y0=[problem.V],
            ix=[0, 4, 6],  # h, q, eta_dot fixed
            iu=[2],  # T0 fixed
            idx=[0, 1, 2, 4, 6],  # h_dot, u_dot, alpha_dot, q_dot, eta_ddot = 0 (theta_dot = q, eta_dot fixed)
            iy=[0],  # V = V_c
            root_kwargs=dict(root_kwargs or {}), return_result=True)
    return op


def solve_B(problem: Problem, z0):
    return least_squares(problem.residual4, z0)


def run(repeat: int | None = None) -> dict[str, Any]:
    def n(default: int) -> int:
        return default if repeat is None else repeat

    vehicle = load_case(CASE)
    model = build_model(vehicle, freestream="atmosphere")
    t0 = time.perf_counter()
    trimmer = Trimmer(model)
    t_trimmer_build = time.perf_counter() - t0
    cond = FlightCondition.from_mach_altitude(MACH, ALTITUDE_FT)
    cond2 = FlightCondition.from_mach_altitude(MACH2, ALTITUDE_FT)

    spec_mc = steady_spec(vehicle, cond)
    tp_mc = trimmer.trim(cond, spec_mc)
    T = float(tp_mc.u[2])
    spec_sq = steady_spec(vehicle, cond, fix={"T0": T})
    tp_sq = trimmer.trim(cond, spec_sq)
    spec2_mc = steady_spec(vehicle, cond2)
    spec2_sq = steady_spec(vehicle, cond2, fix={"T0": T})
    ref2_mc = trimmer.trim(cond2, spec2_mc)  # cold references at condition 2
    ref2_sq = trimmer.trim(cond2, spec2_sq)
    counter = _EvaluationCounter(model)

    prob, prob2 = Problem(model, vehicle, cond, T), Problem(model, vehicle, cond2, T)
    sys1, sys2 = nlsys_for(prob), nlsys_for(prob2)
    z_sq, z2_sq = unknowns(tp_sq.x, tp_sq.u), unknowns(ref2_sq.x, ref2_sq.u)
    tight = {"options": {"xtol": 1e-14}}

    rows: list[dict[str, Any]] = []
    timings: dict[str, Timing] = {}

    def ours(key, label, condition, spec, warm, ref, problem):
        tim = measure(label, lambda: trimmer.trim(condition, spec, warm_start=warm), repeat=n(51 if warm else 21))
        tp = trimmer.trim(condition, spec, warm_start=warm)
        counts = counter.count(condition, spec, warm)
        res = problem.residual(tp.x, tp.u)
        rnorm = max(abs(v) for v in res.values())
        timings[key] = tim
        rows.append({"key": key, "name": label, "timing": tim, "f_evals": counts["f_evals"],
                     "ad_evals": counts["ad_evals"], "iterations": tp.iterations, "method": tp.method,
                     "solver_ok": bool(tp.converged), "residual_norm": rnorm, "residual_norm_trimmer": tp.residual_norm,
                     "converged": bool(rnorm <= RESIDUAL_TOLERANCE),
                     "distance": None if ref is None else distance(unknowns(tp.x, tp.u),
                                                                   unknowns(ref.x, ref.u)),
                     "T0_R": float(tp.u[2])})

    def baseline_A(key, label, problem, sys_, z0, z_ref, root_kwargs=None):
        tim = measure(label, lambda: solve_A(problem, sys_, z0, root_kwargs), repeat=n(21))
        problem.f.calls = 0
        op = solve_A(problem, sys_, z0, root_kwargs)
        calls = problem.f.calls
        x, u = np.asarray(op.states, dtype=float), np.asarray(op.inputs, dtype=float)
        res = problem.residual(x, u)
        rnorm = max(abs(v) for v in res.values())
        timings[key] = tim
        rows.append({"key": key, "name": label, "timing": tim, "f_evals": calls, "ad_evals": 0,
                     "solver_nfev": int(op.result.nfev), "method": "scipy root hybr (FD)",
                     "formulation": "6x6: free u, alpha, theta, eta, delta, A_D; h_dot = u_dot = alpha_dot = q_dot "
                                    "= eta_ddot = 0, V = V_c",
                     "solver_ok": bool(op.result.success), "residual_norm": rnorm,
                     "converged": bool(rnorm <= RESIDUAL_TOLERANCE), "distance": distance(unknowns(x, u), z_ref),
                     "message": str(op.result.message)})

    def baseline_B(key, label, problem, z0, z_ref):
        tim = measure(label, lambda: solve_B(problem, z0), repeat=n(21))
        problem.f.calls = 0
        r = solve_B(problem, z0)
        calls = problem.f.calls
        x, u = problem.xu(r.x)
        res = problem.residual(x, u)
        rnorm = max(abs(v) for v in res.values())
        timings[key] = tim
        rows.append({"key": key, "name": label, "timing": tim, "f_evals": calls, "ad_evals": 0,
                     "solver_nfev": int(r.nfev), "method": "least_squares trf (2-point FD)",
                     "formulation": "4x4: alpha, delta, A_D, eta; scaled u_dot, alpha_dot, q_dot, eta_ddot; "
                                    "theta = alpha, u = V_c cos(alpha) imposed",
                     "solver_ok": bool(r.success), "residual_norm": rnorm,
                     "converged": bool(rnorm <= RESIDUAL_TOLERANCE), "distance": distance(r.x, z_ref),
                     "message": str(r.message)})

    ours("ours_cold_min_control", f"ours cold, min-control (M {MACH:g})", cond, spec_mc, None, None, prob)
    ours("ours_cold_square", f"ours cold, T0 fixed (M {MACH:g})", cond, spec_sq, None, None, prob)
    ours("ours_warm_min_control", f"ours warm, min-control (M {MACH:g} -> {MACH2:g})", cond2, spec2_mc, tp_mc,
         ref2_mc, prob2)
    ours("ours_warm_square", f"ours warm, T0 fixed (M {MACH:g} -> {MACH2:g})", cond2, spec2_sq, tp_sq, ref2_sq, prob2)
    baseline_A("A_default", "A find_operating_point, default tol", prob, sys1, START, z_sq)
    baseline_A("A_tight", "A find_operating_point, xtol 1e-14", prob, sys1, START, z_sq, tight)
    baseline_B("B_default", "B least_squares, default", prob, START, z_sq)
    baseline_A("A_tight_warm", f"A xtol 1e-14, started at the M {MACH:g} trim", prob2, sys2, z_sq, z2_sq, tight)
    baseline_B("B_warm", f"B default, started at the M {MACH:g} trim", prob2, z_sq, z2_sq)

    pairs = [(a, b) for a in ("ours_cold_square", "ours_cold_min_control", "ours_warm_square", "ours_warm_min_control")
             for b in ("A_default", "A_tight", "B_default")]
    pairs += [("ours_warm_square", "A_tight_warm"), ("ours_warm_square", "B_warm"),
              ("ours_warm_square", "ours_cold_square"), ("ours_warm_min_control", "ours_cold_min_control")]
    ratios = {f"{a} / {b}": ratio(timings[a], timings[b]) for a, b in pairs}

    warm_met = {k: timings[k].median <= WARM_TARGET_S for k in ("ours_warm_square", "ours_warm_min_control")}
    fast_met = {f"ours_cold_square <= {b}": timings["ours_cold_square"].median <= timings[b].median
                for b in ("A_default", "A_tight", "B_default")}

    print(f"bench_trim: {vehicle.name}, M {MACH:g}, {ALTITUDE_FT:,.0f} ft (US 1976), T0 of the min-control trim "
          f"= {T:.3f} R; warm starts to M {MACH2:g}")
    info = machine()
    print(f"(Trimmer construction, excluded from the timings: {fmt_time(t_trimmer_build)}; "
          f"{info['cpu_count']} CPUs, load average {info.get('load_average_1min', float('nan')):.2f})")
    print_table("Trim timings (median and min of the samples; residual = ours, scaled, max-norm [-]; "
                "distance = max relative over alpha, delta, A_D, eta from our answer)",
                ["solver", "median", "min", "f evals", "AD J/H", "solver ok", "res <= 1e-9", "residual",
                 "distance"],
                [[r["name"], fmt_time(r["timing"].median), fmt_time(r["timing"].min), r["f_evals"], r["ad_evals"],
                  r["solver_ok"], r["converged"], f"{r['residual_norm']:.1e}",
                  "(reference)" if r["distance"] is None else f"{r['distance']['max_rel']:.1e}"] for r in rows])
    print_table("Ratios of median (and min) times (same run; < 1 means ours is faster)", ["ratio", "median", "min"],
                [[k, f"{v['median']:.3g}", f"{v['min']:.3g}"] for k, v in ratios.items()])
    print(f"\nwarm target <= {WARM_TARGET_S * 1e3:g} ms: "
          + ", ".join(f"{k} {fmt_time(timings[k].median)}: {'met' if v else 'NOT met'}" for k, v in warm_met.items()))
    print("our constrained trim at least as fast as their unconstrained one: "
          + ", ".join(f"{k}: {'yes' if v else 'no'}" for k, v in fast_met.items()))
    ratio_met = {name: ratios[key]["median"] <= limit for name, key, limit in COLD_RATIO_TARGETS}
    print("cold trims against find_operating_point (default tolerance): "
          + ", ".join(f"{name}: {ratios[key]['median']:.3g} ({'met' if ratio_met[name] else 'NOT met'})"
                      for name, key, _ in COLD_RATIO_TARGETS))
    cross = max(abs(r["residual_norm"] - r["residual_norm_trimmer"]) for r in rows if "residual_norm_trimmer" in r)
    print(f"our recomputed residual vs TrimPoint.residual_norm (ours rows): max difference {cross:.1e}")
    print("f evals: calls of the model function (ours: IPOPT constraint evaluations plus the Python-level\n"
          "  residual, Newton and KKT helper calls and f/outputs calls; baselines: every call, finite-difference\n"
          "  ones included). AD J/H: algorithmic Jacobian and Hessian evaluations (IPOPT jac_g + hess_l,\n"
          "  Newton and KKT helpers).")

    return {
        "benchmark": "trim",
        "case": CASE,
        "machine": info,
        "condition": {"mach": MACH, "mach_warm": MACH2, "altitude_ft": ALTITUDE_FT, "atmosphere": "US 1976"},
        "T0_fixed_R": T,
        "start": {"alpha_deg": math.degrees(START[0]), "delta_deg": math.degrees(START[1]), "A_D": START[2],
                  "eta": START[3]},
        "trimmer_construction_ms": 1e3 * t_trimmer_build,
        "residual_tolerance": RESIDUAL_TOLERANCE,
        "results": [{**{k: v for k, v in r.items() if k != "timing"}, **r["timing"].as_json()} for r in rows],
        "ratios": ratios,
        "targets": {"warm_le_1.5ms": warm_met, "ours_cold_square_at_least_as_fast": fast_met,
                    "cold_ratios": ratio_met,
                    "warm_target_ms": WARM_TARGET_S * 1e3},
    }


class _EvaluationCounter:
    """A counting copy of the Trimmer, untimed.

    The model's f and outputs, and every helper Function the Trimmer calls from Python (all
    its casadi Functions but the IPOPT solvers) count their calls; a helper with a Jacobian
    or Hessian output also counts as an algorithmic-derivative evaluation.
    """

    def __init__(self, model) -> None:
        self.f, self.outputs = _Counting(model.f), _Counting(model.outputs)
        self.trimmer = Trimmer(dataclasses.replace(model, f=self.f, outputs=self.outputs))
        self.helpers: list[_Counting] = []
        self.derivative_helpers: list[_Counting] = []
        fns = self.trimmer.fns
        for helper in vars(fns).values():
            if isinstance(helper, FlatFunction):  # every evaluation goes through its compiled buffer
                helper.compile()
                counting = _Counting(helper._eval)
                helper._eval = counting
                self.helpers.append(counting)
                if any(k in out for out in helper.names for k in ("jacobian", "hess")):
                    self.derivative_helpers.append(counting)

    def count(self, condition, spec, warm) -> dict[str, int]:
        """Model and derivative evaluations of one trim."""
        for c in (self.f, self.outputs, *self.helpers):
            c.calls = 0  # also drops the symbolic calls of the NLP construction
        tp = self.trimmer.trim(condition, spec, warm_start=warm)
        nlp_g = nlp_ad = 0
        if "ipopt" in tp.method:
            t = self.trimmer
            solvers = [t.feasibility, t.solver] if "feasibility" in tp.method else [t.solver]
            for s in solvers:
                st = s.stats()
                nlp_g += int(st.get("n_call_nlp_g", 0))
                nlp_ad += int(st.get("n_call_nlp_jac_g", 0)) + int(st.get("n_call_nlp_hess_l", 0))
        return {"f_evals": nlp_g + self.f.calls + self.outputs.calls + sum(c.calls for c in self.helpers),
                "ad_evals": nlp_ad + sum(c.calls for c in self.derivative_helpers)}


def main(argv: list[str] | None = None) -> int:
    return bench_main(__doc__, run, argv)


if __name__ == "__main__":
    sys.exit(main())
