"""Linearisation benchmark at the Mach 8, 85,000 ft trim (US 1976): exact AD against two FD Jacobians.

Three ways to get A = df/dx, B = df/du of the same model function ``f(x, u, p)`` at the
same trim (``hsv.trim(model, FlightCondition.from_mach_altitude(8, 85000))``, computed once,
outside the timings):

* ours: ``linearize(model, tp)``, the algorithmic Jacobian (one call of the
  ``f_jac`` Function, built once per model) and the LinearModel with its operating point;
* baseline A: python-control's ``control.linearize`` of a ``control.NonlinearIOSystem``
  wrapping f (outputs = states), at its defaults: one-sided differences with the absolute
  step ``eps = 1e-6`` on every state and input (and the C, D of its output map);
* baseline B: central differences in numpy, 20 calls of f, step h_j = 1e-6 max(|w_j|, s_j)
  (relative, s_j the model's typical magnitude ``model.variable_scales``).

Accuracy, each method's largest relative error entry by entry, |J - J_ref| / |J_ref|, over the
entries of the reference at least 1e-12 of their row's largest (of the [A B] scaled by the
model's typical magnitudes); beside it the largest |J - J_ref| / row's largest entry over all
entries, which covers the structural zeros (d alpha_dot / d theta is 0 at theta = alpha):

* against the exact Jacobian, ours (zero by definition for ours);
* against the closed forms of the paper's Tables 1-4 (``hsv_casadi.analytic``, no CasADi),
  where they apply: they hold only at q = eta = eta_dot = 0, and the trim has eta = 0.905, so
  this comparison is made at the trim's rigid-body point (the trim with eta = 0, valid:
  every constraint >= 0), with every method evaluated there. The entries the closed forms
  give are the load rows without kinematics: q_dot = M / Iyy and eta_ddot = -omega^2 eta
  - 2 zeta omega eta_dot + Q / m_bar, in the columns u (F_M / (a cos alpha)), alpha
  (F_alpha + F_M M tan alpha), q, eta, eta_dot, delta, A_D and T0: 16 entries.

Targets (benchmarks/README.md): ours >= 20 x faster and >= 1e4 x more accurate (closed-form error
ratio) than python-control. Run ``python benchmarks/bench_linearize.py [--output
results.json] [--repeat N]``. Nothing is asserted; read the ratios (benchmarks/README.md).
"""

from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np
from _common import Timing, bench_main, fmt_time, machine, measure, print_table

# linearize and trim are bound (from hsv_casadi) before the submodule hsv_casadi.linearize is imported,
# which rebinds the package attribute hsv_casadi.linearize to the module.
import hsv_casadi as hsv
from hsv_casadi import linearize, trim
from hsv_casadi.analytic import COLUMNS, closed_form_derivatives
from hsv_casadi.linearize import jacobian_function
from hsv_casadi.parameters import Controls, EvaluationPoint, Freestream

CASE = "chavez_schmidt_1994"
MACH, ALTITUDE_FT = 8.0, 85000.0
#: The targets against python-control (benchmarks/README.md): speed-up and accuracy gain.
SPEED_TARGET, ACCURACY_TARGET = 20.0, 1e4
#: Relative step of the central differences.
CENTRAL_STEP = 1e-6
#: An entry below this fraction of its row's largest is measured against that floor.
ZERO_FLOOR = 1e-12
#: Rows of f whose entries are closed-form load derivatives (q_dot, eta_ddot), and their columns in [A B].
CF_ROWS = ("q_dot", "eta_ddot")
CF_COLUMNS = ("u", "alpha", "q", "eta", "eta_dot", "delta", "A_D", "T0")


def control_system(model, p):
    """control.NonlinearIOSystem wrapping f (parameters fixed; outputs = states)."""
    import control

    def update(t, x, u, params):
        return np.asarray(model.f(x, u, p), dtype=float).ravel()

    return control.NonlinearIOSystem(update, None, states=list(hsv.STATES), inputs=list(hsv.CONTROLS),
                                     name="hsv")


def control_jacobian(system, x, u) -> np.ndarray:
    """[A B] by python-control's ``linearize`` at its defaults."""
    lin = system.linearize(x, u)
    return np.hstack([np.asarray(lin.A), np.asarray(lin.B)])


def central_jacobian(model, x, u, p) -> np.ndarray:
    """[A B] by central differences of f, 2 calls per column."""
    w = np.concatenate([x, u])
    scales = np.array([model.variable_scales[n] for n in (*hsv.STATES, *hsv.CONTROLS)])
    steps = CENTRAL_STEP * np.maximum(np.abs(w), scales)
    nx = len(x)
    J = np.empty((nx, len(w)))
    for j, hj in enumerate(steps):
        wp, wm = w.copy(), w.copy()
        wp[j] += hj
        wm[j] -= hj
        fp = np.asarray(model.f(wp[:nx], wp[nx:], p), dtype=float).ravel()
        fm = np.asarray(model.f(wm[:nx], wm[nx:], p), dtype=float).ravel()
        J[:, j] = (fp - fm) / (wp[j] - wm[j])
    return J


def ad_jacobian(lin) -> np.ndarray:
    return np.hstack([lin.A, lin.B])


def scaled(model, J: np.ndarray) -> np.ndarray:
    """diag(1/s_x) [A B] diag(s_x, s_u): every entry in typical magnitudes (dimensionless)."""
    sx = np.array([model.variable_scales[n] for n in hsv.STATES])
    sw = np.array([model.variable_scales[n] for n in (*hsv.STATES, *hsv.CONTROLS)])
    return J * sw[None, :] / sx[:, None]


def relative_errors(J: np.ndarray, ref: np.ndarray, floor_rows: np.ndarray) -> dict[str, np.ndarray]:
    """Entry-by-entry errors of J against ref (inputs already scaled).

    ``relative``: |J - ref| / |ref| where |ref| >= ZERO_FLOOR x its row's largest entry (of
    ``floor_rows``), NaN elsewhere; ``row``: |J - ref| / that row's largest entry, every entry
    (the structural zeros included: their relative error means nothing).
    """
    row_max = np.max(np.abs(floor_rows), axis=1, keepdims=True)
    diff = np.abs(J - ref)
    significant = np.abs(ref) >= ZERO_FLOOR * row_max
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.where(significant, diff / np.abs(ref), np.nan)
        row = np.where(row_max > 0, diff / row_max, diff)
    return {"relative": relative, "row": row}


def worst(errors: dict[str, np.ndarray], row_names, column_names) -> dict[str, Any]:
    rel, row = errors["relative"], errors["row"]
    i, j = np.unravel_index(int(np.nanargmax(rel)), rel.shape)
    k, m = np.unravel_index(int(np.argmax(row)), row.shape)
    return {"max": float(rel[i, j]), "median": float(np.nanmedian(rel)), "entries": int(np.sum(~np.isnan(rel))),
            "worst_entry": f"d{row_names[i]}/d{column_names[j]}", "max_row_relative": float(row[k, m]),
            "worst_entry_row_relative": f"d{row_names[k]}/d{column_names[m]}"}


def rigid_body_point(model, tp) -> tuple[np.ndarray, np.ndarray, EvaluationPoint]:
    """The trim with eta = 0 (q = eta_dot = 0 already): x, u and the EvaluationPoint of the closed forms."""
    x = np.array(tp.x, dtype=float)
    x[5] = 0.0
    u = np.array(tp.u, dtype=float)
    _mach, _V, _q, fs = (np.asarray(v, dtype=float).ravel() for v in model.outputs(x, u, tp.p)[:4])
    P, T, a = fs
    V = x[1] / math.cos(x[2])
    point = EvaluationPoint(Freestream(V / a, P, T, V), float(x[2]), Controls(*u), q=x[4], eta=x[5], eta_dot=x[6])
    return x, u, point


def closed_form_entries(vehicle, point: EvaluationPoint) -> np.ndarray:
    """The q_dot and eta_ddot rows of [A B] in CF_COLUMNS from Tables 1-4 (2 x 8)."""
    cf = closed_form_derivatives(vehicle, point)
    F = cf["aero"] + cf["thrust"] + cf["exhaust"]  # rows X, Z, M, Q; columns COLUMNS
    c = {name: F[:, COLUMNS.index(name)] for name in COLUMNS}
    fs = point.freestream
    a, M, alpha = fs.speed_of_sound, fs.mach, point.alpha
    dF = {"u": c["M"] / (a * math.cos(alpha)), "alpha": c["alpha"] + c["M"] * M * math.tan(alpha),
          **{n: c[n] for n in ("q", "eta", "eta_dot", "delta", "A_D", "T0")}}
    mp, el = vehicle.mass, vehicle.elastic
    out = np.empty((2, len(CF_COLUMNS)))
    for j, name in enumerate(CF_COLUMNS):
        out[0, j] = dF[name][2] / mp.Iyy
        out[1, j] = dF[name][3] / el.m_bar
    out[1, CF_COLUMNS.index("eta")] -= el.omega**2
    out[1, CF_COLUMNS.index("eta_dot")] -= 2.0 * el.zeta * el.omega
    return out


def run(repeat: int | None = None) -> dict[str, Any]:
    n = 51 if repeat is None else repeat
    vehicle = hsv.load_case(CASE)
    model = hsv.build_model(vehicle, freestream="atmosphere")
    cond = hsv.FlightCondition.from_mach_altitude(MACH, ALTITUDE_FT)
    tp = trim(model, cond)
    x, u, p = np.asarray(tp.x, dtype=float), np.asarray(tp.u, dtype=float), np.asarray(tp.p, dtype=float)
    system = control_system(model, p)
    f_jac = jacobian_function(model)

    methods = {
        "ours": ("ours: hsv.linearize (AD)", lambda: linearize(model, tp)),
        "ours_function": ("ours: the Jacobian Function alone (no LinearModel)",
                          lambda: [np.asarray(v, dtype=float) for v in f_jac(x, u, p)]),
        "control": ("A: python-control linearize (default)", lambda: system.linearize(x, u)),
        "central": (f"B: central differences (numpy, h = {CENTRAL_STEP:g} rel.)",
                    lambda: central_jacobian(model, x, u, p)),
    }
    timings: dict[str, Timing] = {k: measure(label, fn, repeat=n) for k, (label, fn) in methods.items()}

    state_rates = [f"{s}_dot" for s in hsv.STATES]
    columns = [*hsv.STATES, *hsv.CONTROLS]

    def jacobians(xx, uu) -> dict[str, np.ndarray]:
        return {"ours": ad_jacobian(hsv.jacobian_model(model, xx, uu, p)),
                "control": control_jacobian(system, xx, uu), "central": central_jacobian(model, xx, uu, p)}

    # accuracy against the exact Jacobian, at the trim
    J = jacobians(x, u)
    assert np.array_equal(J["ours"], ad_jacobian(linearize(model, tp)))  # the timed call gives the same
    J["ours_function"] = np.hstack([np.asarray(v, dtype=float) for v in f_jac(x, u, p)[:2]])
    S = {k: scaled(model, v) for k, v in J.items()}
    vs_exact = {k: worst(relative_errors(S[k], S["ours"], S["ours"]), state_rates, columns) for k in S}

    # accuracy against the closed forms (Tables 1-4), at the trim's rigid-body point (eta = 0)
    xr, ur, point = rigid_body_point(model, tp)
    margins_r = np.asarray(model.constraints(xr, ur, p), dtype=float).ravel()
    Jr = jacobians(xr, ur)
    Jr["ours_function"] = Jr["ours"]
    rows = [hsv.STATES.index("q"), hsv.STATES.index("eta_dot")]  # q_dot and eta_ddot rows of f
    cols = [columns.index(c) for c in CF_COLUMNS]
    cf_full = np.full((7, 10), np.nan)
    cf_full[np.ix_(rows, cols)] = closed_form_entries(vehicle, point)
    cf = scaled(model, cf_full)[np.ix_(rows, cols)]
    Sr = {k: scaled(model, v) for k, v in Jr.items()}
    Sr_exact_rows = Sr["ours"][rows]
    vs_closed = {k: worst(relative_errors(Sr[k][np.ix_(rows, cols)], cf, Sr_exact_rows), CF_ROWS, CF_COLUMNS)
                 for k in Sr}

    def gain(key: str, which: dict) -> float:
        return which[key]["max"] / which["ours"]["max"] if which["ours"]["max"] > 0 else math.inf

    speedup = {k: timings[k].median / timings["ours"].median for k in ("control", "central")}
    speedup_min = {k: timings[k].min / timings["ours"].min for k in ("control", "central")}
    speedup_fn = {"median": timings["ours_function"].median / timings["ours"].median,
                  "min": timings["ours_function"].min / timings["ours"].min}
    accuracy_gain = {k: gain(k, vs_closed) for k in ("control", "central")}
    targets = {"speed_up_vs_control_ge_20": speedup["control"] >= SPEED_TARGET,
               "accuracy_gain_vs_control_ge_1e4": accuracy_gain["control"] >= ACCURACY_TARGET}

    info = machine()
    print(f"bench_linearize: {vehicle.name}, trim at M {MACH:g}, {ALTITUDE_FT:,.0f} ft (US 1976): "
          f"{tp.status}, eta = {tp.eta:.4f}")
    print(f"({info['cpu_count']} CPUs, load average {info.get('load_average_1min', float('nan')):.2f}; "
          f"rigid-body point min margin {margins_r.min():.3g} >= 0)")
    def entry(w: dict[str, Any], key: str = "max", where: str = "worst_entry") -> str:
        return f"{w[key]:.1e} ({w[where]})" if w[key] > 0 else "0"

    n_exact, n_closed = vs_exact["ours"]["entries"], vs_closed["ours"]["entries"]
    print_table(f"Time per linearisation (repeat {n}) and largest errors of the scaled [A B]: relative over the "
                f"{n_exact} significant entries at the trim (vs exact) and over {n_closed} entries at the rigid-body "
                "point (vs Tables 1-4); '/ row max' covers every entry, the zeros too",
                ["method", "median", "min", "vs exact", "vs exact / row max", "vs Tables 1-4"],
                [[timings[k].name, fmt_time(timings[k].median), fmt_time(timings[k].min), entry(vs_exact[k]),
                  entry(vs_exact[k], "max_row_relative", "worst_entry_row_relative"), entry(vs_closed[k])]
                 for k in methods])
    print_table("Ratios (same run)", ["ratio", "median", "min"],
                [["speed-up: python-control / ours", f"{speedup['control']:.3g}", f"{speedup_min['control']:.3g}"],
                 ["speed-up: central / ours", f"{speedup['central']:.3g}", f"{speedup_min['central']:.3g}"],
                 ["linearize / Jacobian Function alone", f"{1 / speedup_fn['median']:.3g}",
                  f"{1 / speedup_fn['min']:.3g}"],
                 ["accuracy gain (Tables 1-4): python-control error / ours", f"{accuracy_gain['control']:.3g}", ""],
                 ["accuracy gain (Tables 1-4): central error / ours", f"{accuracy_gain['central']:.3g}", ""]])
    print(f"\ntarget >= {SPEED_TARGET:g} x faster than python-control: "
          f"{'met' if targets['speed_up_vs_control_ge_20'] else 'NOT met'} ({speedup['control']:.3g} x); "
          f">= {ACCURACY_TARGET:g} x more accurate: "
          f"{'met' if targets['accuracy_gain_vs_control_ge_1e4'] else 'NOT met'} ({accuracy_gain['control']:.3g} x)")

    return {
        "benchmark": "linearize",
        "case": CASE,
        "machine": info,
        "condition": {"mach": MACH, "altitude_ft": ALTITUDE_FT, "atmosphere": "US 1976"},
        "trim": {"x": x, "controls": u, "status": tp.status},
        "rigid_body_point": {"x": xr, "controls": ur, "min_margin": float(margins_r.min())},
        "central_step_relative": CENTRAL_STEP,
        "results": [{"key": k, **timings[k].as_json(), "error_vs_exact": vs_exact[k],
                     "error_vs_tables_1_4": vs_closed[k]} for k in methods],
        "speed_up_median": speedup,
        "speed_up_min": speedup_min,
        "jacobian_function_over_linearize": speedup_fn,
        "accuracy_gain_tables_1_4": accuracy_gain,
        "targets": {**targets, "speed_up": SPEED_TARGET, "accuracy_gain": ACCURACY_TARGET},
    }


def main(argv: list[str] | None = None) -> int:
    return bench_main(__doc__, run, argv)


if __name__ == "__main__":
    sys.exit(main())
