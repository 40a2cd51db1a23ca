"""Schedule benchmark: interpolation error against grid spacing, and the schedule's build time.

Over Mach 5-12 x 60-110 kft (min-control level trims, US 1976), for three grid spacings
(Mach 1 x 8,000 ft, 0.5 x 4,000 ft, 0.25 x 2,000 ft) and both interpolation methods (linear,
B-spline):

* **build time**: ``hsv.schedule`` (the trim sweep with the full diagnosis, then the
  interpolants), and of that the interpolants alone (``Schedule.from_dataset`` on the sweep's
  Dataset); one evaluation of ``schedule.function``;
* **interpolation error** at cell centres (midway between the grid's nodes in both
  variables), at every centre whose four nodes trimmed for the two coarser grids and at 120
  random such centres for the finest, each method where its ``valid`` is 1 (the B-spline also
  masks the cells next to an untrimmed node, so linear is also measured on the B-spline's
  cells): the interpolated trim (alpha, delta [deg],
  A_D, T0 [R], eta, body speed u [ft/s]), margins and A, B against the exact ``hsv.trim`` and
  ``hsv.linearize`` there. A, B are compared scaled by ``model.variable_scales``
  (diag(1/s_x) [A B] diag(s_x, s_u), as bench_linearize), as the largest entry error over the
  largest entry of the exact scaled [A B]. Centres where the exact trim fails are counted.

Ratios: the median error of each spacing over the next finer one's (about 4 for a
second-order method where the model is smooth). Nothing is asserted; docs/schedule.md gives the
figures and the default chosen from them.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

import numpy as np
from _common import bench_main, machine, print_table

import hsv_casadi as hsv
from hsv_casadi.schedule import Schedule

CASE = "chavez_schmidt_1994"
SPACINGS = ((1.0, 8_000.0), (0.5, 4_000.0), (0.25, 2_000.0))
MACH_RANGE, ALTITUDE_RANGE = (5.0, 12.0), (60_000.0, 110_000.0)
SAMPLE = 120
TRIM = ("alpha", "delta", "A_D", "T0", "eta", "u")


def _nodes(lo: float, hi: float, step: float) -> np.ndarray:
    return lo + step * np.arange(round((hi - lo) / step) + 1)


def _errors(sched: Schedule, model: hsv.VehicleModel, exact: dict[tuple[float, float], tuple[Any, Any]],
            centres: list[tuple[float, float]]) -> dict[str, dict[str, Any]]:
    """Per quantity: the largest and the median error over the centres, and where the largest is."""
    sx = np.array([model.variable_scales[n] for n in hsv.STATES])
    su = np.array([model.variable_scales[n] for n in hsv.CONTROLS])
    left, right = np.diag(1.0 / sx), np.diag(np.concatenate([sx, su]))
    table: dict[str, list[float]] = {k: [] for k in (*TRIM, "margins", "AB")}
    for c in centres:
        tp, lin = exact[c]
        p = sched.at(*c)
        d = {"alpha": math.degrees(abs(p.x[2] - tp.x[2])), "delta": math.degrees(abs(p.u[0] - tp.u[0])),
             "A_D": abs(p.u[1] - tp.u[1]), "T0": abs(p.u[2] - tp.u[2]), "eta": abs(p.x[5] - tp.x[5]),
             "u": abs(p.x[1] - tp.x[1]),
             "margins": max(abs(p.margins[n] - tp.margins[n]) / max(1.0, abs(tp.margins[n]))
                            for n in sched.margin_names)}
        J = left @ np.hstack([lin.A, lin.B]) @ right
        Ji = left @ np.hstack([p.A, p.B]) @ right
        d["AB"] = float(np.abs(Ji - J).max() / np.abs(J).max())
        for k, v in d.items():
            table[k].append(float(v))
    out = {}
    for k, v in table.items():
        i = int(np.argmax(v))
        out[k] = {"max": v[i], "median": float(np.median(v)), "where": centres[i]}
    return out


def run(repeat: int | None) -> dict[str, Any]:
    model = hsv.build_model(hsv.load_case(CASE))
    rng = np.random.default_rng(0)
    info = machine()
    print(f"bench_schedule: {CASE}, Mach {MACH_RANGE[0]:g}-{MACH_RANGE[1]:g} x {ALTITUDE_RANGE[0]:,.0f}-"
          f"{ALTITUDE_RANGE[1]:,.0f} ft; {info['cpu_count']} CPUs, load average "
          f"{info.get('load_average_1min', float('nan')):.2f}")
    rows, build_rows, worst_rows, results = [], [], [], []
    previous: dict[str, dict[str, dict[str, Any]]] = {}
    for dm, dh in SPACINGS:
        mach, alt = _nodes(*MACH_RANGE, dm), _nodes(*ALTITUDE_RANGE, dh)
        t0 = time.perf_counter()
        sched = hsv.schedule(CASE, mach=mach, altitude=alt, workers=1)
        t_build = time.perf_counter() - t0
        by_method = {"linear": sched}
        t_interp = {}
        for method in ("linear", "bspline"):
            t0 = time.perf_counter()
            by_method[method] = Schedule.from_dataset(sched.data, sched.variables, method)
            t_interp[method] = time.perf_counter() - t0
        t_eval = {}
        for method, s in by_method.items():
            s.function([8.1, 85_100.0])
            t0 = time.perf_counter()
            for _ in range(200):
                s.function([8.1, 85_100.0])
            t_eval[method] = (time.perf_counter() - t0) / 200
        centres = [(0.5 * (mach[i] + mach[i + 1]), 0.5 * (alt[j] + alt[j + 1]))
                   for i in range(len(mach) - 1) for j in range(len(alt) - 1)
                   if sched.mask[i, j] and sched.mask[i + 1, j] and sched.mask[i, j + 1] and sched.mask[i + 1, j + 1]]
        if len(centres) > SAMPLE:
            centres = [centres[k] for k in sorted(rng.choice(len(centres), SAMPLE, replace=False))]
        exact: dict[tuple[float, float], tuple[Any, Any]] = {}
        failed = 0
        for c in centres:
            tp = hsv.trim(model, hsv.FlightCondition.from_mach_altitude(*c))
            if tp.converged:
                exact[c] = (tp, hsv.linearize(model, tp))
            else:
                failed += 1
        good = list(exact)
        label = f"M {dm:g} x {dh:,.0f} ft"
        n_nodes = sched.mask.size
        build_rows.append([label, f"{len(mach)} x {len(alt)} ({int(sched.mask.sum())} trimmed)",
                           f"{t_build:.2f} s", f"{1e3 * t_interp['linear']:.1f} ms",
                           f"{1e3 * t_interp['bspline']:.0f} ms", f"{1e6 * t_eval['linear']:.0f} us",
                           f"{1e6 * t_eval['bspline']:.0f} us"])
        entry = {"spacing": {"mach": dm, "altitude_ft": dh}, "nodes": n_nodes, "trimmed": int(sched.mask.sum()),
                 "build_s": t_build, "interpolants_s": t_interp, "evaluation_s": t_eval,
                 "centres": {}, "exact_failed": failed, "errors": {}}
        spline_cells = [c for c in good if float(by_method["bspline"].function(list(c))[5]) == 1.0]
        runs = [("linear", by_method["linear"], good), ("bspline", by_method["bspline"], spline_cells),
                ("linear, B-spline's cells", by_method["linear"], spline_cells)]
        for method, s, mine in runs:  # the B-spline masks more cells: both compared on its cells too
            err = _errors(s, model, exact, mine)
            entry["errors"][method] = err
            ratio = {k: previous[method][k]["median"] / err[k]["median"]
                     if method in previous and err[k]["median"] > 0 else float("nan") for k in err}
            entry["centres"][method] = len(mine)
            rows.append([label, method, len(mine),
                         *(f"{err[k]['median']:.2g} / {err[k]['max']:.2g}" for k in (*TRIM, "margins", "AB")),
                         f"{ratio['alpha']:.2g}", f"{ratio['AB']:.2g}"])
            worst_rows.append([label, method, *(f"M {err[k]['where'][0]:g}, {err[k]['where'][1]:,.0f} ft"
                                                for k in ("alpha", "T0", "AB"))])
            previous[method] = err
        results.append(entry)
        print(f"  {label}: {len(good)} centres ({failed} exact trims failed)", file=sys.stderr)
    print_table("Build time: hsv.schedule (sweep with full diagnosis + interpolants), the interpolants alone, "
                "one call of schedule.function",
                ["spacing", "nodes", "hsv.schedule", "linear", "bspline", "call linear", "call bspline"], build_rows)
    print_table("Median / largest error at cell centres against hsv.trim / hsv.linearize (alpha, delta in deg, "
                "T0 in R, u in ft/s; margins relative to max(1, |margin|); [A B] scaled, over its largest entry); "
                "ratio = the coarser spacing's median error / this one's",
                ["spacing", "method", "centres", *TRIM, "margins", "[A B]", "ratio alpha", "ratio [A B]"], rows)
    print_table("Where the largest error is", ["spacing", "method", "alpha", "T0", "[A B]"], worst_rows)
    return {"benchmark": "schedule", "case": CASE, "machine": info, "results": results}


if __name__ == "__main__":
    sys.exit(bench_main(__doc__, run))
