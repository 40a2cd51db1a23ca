"""Graph size benchmark: the lean area-Mach inversion and common subexpressions.

Against a baseline built in the same process, the 18-step Newton inversion the model had
before (a copy is kept here, ``old_supersonic_mach``), put into the engine in place of the
current one:

* SX instructions (``Function.n_instructions``) of one inversion, of ``f`` (fixed and
  atmosphere freestream) and of the dense [A B] Jacobian of xdot w.r.t. (x, u), each as built
  and after ``casadi.cse`` of its output expressions (what vehicle.py would do, see
  ``cse_functions``);
* time per evaluation of f and of the Jacobian at the nominal point (Table 5), new / old, one
  call (dominated by the per-call overhead) and per point of a ``map(1000)`` (the arithmetic);
* the inversion's worst relative residual |A(M)/target - 1| over the dense envelope (roots
  M 1.01..25 x gamma 1.2..5/3) and the largest difference of f and of the Jacobian between
  the two graphs at the nominal point (relative to the largest entry).

Run ``python benchmarks/bench_graph.py [--output results.json] [--repeat N]``. Nothing is
asserted: the machine is shared, so read the ratios (see benchmarks/README.md).
"""

from __future__ import annotations

import contextlib
import math
import sys
from typing import Any

import casadi as ca
import numpy as np
from _common import Timing, bench_main, fmt_time, machine, measure, print_table, ratio

import hsv_casadi.model.engine as engine
from hsv_casadi.case_file import load_case
from hsv_casadi.model.gasdynamics import area_ratio, supersonic_mach_from_area_ratio
from hsv_casadi.model.vehicle import build_model

CASE = "chavez_schmidt_1994"
#: The envelope of the inversion: roots M 1.01..25, gamma 1.2..5/3 (as tests/test_gasdynamics.py).
GAMMAS = np.linspace(1.2, 5.0 / 3.0, 25)
ROOTS = np.concatenate([np.linspace(1.01, 1.2, 200), np.geomspace(1.2, 25.0, 800)])
N_BATCH = 1000


def old_supersonic_mach(target, gamma, steps: int = 18):
    """The baseline: the model's earlier inversion, 18 Newton steps from the asymptote."""
    k = 0.5 * (gamma - 1.0)
    e = (gamma + 1.0) / (2.0 * (gamma - 1.0))
    C = ((gamma - 1.0) / (gamma + 1.0)) ** e
    t = ca.fmax(target, 1.0 + 1e-12)
    M = (t / C) ** (0.5 * (gamma - 1.0))
    for _ in range(steps):
        A = area_ratio(M, gamma)
        dA = A * (M**2 - 1.0) / (M * (1.0 + k * M**2))
        M = ca.fmax(M - (A - t) / dA, 1.0 + 1e-9)
    return M, area_ratio(M, gamma) / target - 1.0


@contextlib.contextmanager
def inversion(fn):
    """Build the engine with ``fn`` as its area-Mach inversion (engine.py imports it by name)."""
    saved = engine.supersonic_mach_from_area_ratio
    engine.supersonic_mach_from_area_ratio = fn
    try:
        yield
    finally:
        engine.supersonic_mach_from_area_ratio = saved


def cse_functions(model) -> dict[str, ca.Function]:
    """f and the [A B] Jacobian from the model's f, as built and with casadi.cse of the outputs."""
    f = model.f
    x, u, p = ca.SX.sym("x", 7), ca.SX.sym("u", 3), ca.SX.sym("p", f.size1_in(2))
    xdot = f(x, u, p)
    J = ca.jacobian(xdot, ca.vertcat(x, u))
    return {"f": ca.Function("f", [x, u, p], [xdot]),
            "f_cse": ca.Function("f", [x, u, p], [ca.cse(xdot)]),
            "AB": ca.Function("AB", [x, u, p], [J]),
            "AB_cse": ca.Function("AB", [x, u, p], [ca.cse(J)])}


def worst_residual(fn) -> float:
    """max |A(M)/target - 1| of an inversion over GAMMAS x ROOTS."""
    t = ca.SX.sym("t")
    worst = 0.0
    for g in GAMMAS:
        _M, res = fn(t, float(g))
        batch = ca.Function("inv", [t], [res]).map(ROOTS.size)
        worst = max(worst, float(np.max(np.abs(np.asarray(batch(area_ratio(ROOTS, float(g))))))))
    return worst


def inversion_size(fn) -> tuple[int, int]:
    """Instructions of one inversion at gamma 1.43 and of its derivative."""
    t = ca.SX.sym("t")
    M, _ = fn(t, 1.43)
    return ca.Function("inv", [t], [M]).n_instructions(), ca.Function("dinv", [t], [ca.jacobian(M, t)]).n_instructions()


def run(repeat: int | None = None) -> dict[str, Any]:
    """Measure everything; print the tables; return the JSON-ready results."""
    def n(default: int) -> int:
        return default if repeat is None else repeat

    vehicle = load_case(CASE)
    point = vehicle.nominal
    fsm = point.freestream
    uc = np.array(point.controls.as_list(), dtype=float)
    x_fixed = np.array([0.0, fsm.velocity * math.cos(point.alpha), point.alpha, point.alpha,
                        point.q, point.eta, point.eta_dot])
    x_atm = x_fixed.copy()
    x_atm[0] = vehicle.altitude or 85000.0

    fns: dict[tuple[str, str], dict[str, ca.Function]] = {}
    args: dict[str, tuple] = {}
    for label, inv in (("old", old_supersonic_mach), ("new", supersonic_mach_from_area_ratio)):
        with inversion(inv):
            for mode, xs in (("fixed", x_fixed), ("atmosphere", x_atm)):
                model = build_model(vehicle, freestream=mode)
                fns[label, mode] = cse_functions(model)
                args[mode] = (xs, uc, model.default_p())

    counts = {f"{label}/{mode}": {k: fn.n_instructions() for k, fn in d.items()} for (label, mode), d in fns.items()}
    sizes = {"old": inversion_size(old_supersonic_mach), "new": inversion_size(supersonic_mach_from_area_ratio)}

    timings: list[Timing] = []
    ratios: dict[str, dict[str, float]] = {}
    for mode in ("fixed", "atmosphere"):
        t = {}
        for key in ("f", "f_cse", "AB", "AB_cse"):
            for label in ("old", "new"):
                fn, a = fns[label, mode][key], args[mode]
                t[label, key] = measure(f"{key} ({mode}), {label} inversion", lambda fn=fn, a=a: fn(*a),
                                        repeat=n(21), number=100)
                timings.append(t[label, key])
            ratios[f"{key} ({mode}): new / old"] = ratio(t["new", key], t["old", key])
        ratios[f"AB_cse new / AB old ({mode})"] = ratio(t["new", "AB_cse"], t["old", "AB"])
    # per point in a batch: the arithmetic, without the per-call overhead that dominates one call
    cols = np.tile(args["fixed"][0][:, None], (1, N_BATCH))
    cols[1] *= np.linspace(0.95, 1.05, N_BATCH)
    batch_args = (cols, np.tile(uc[:, None], (1, N_BATCH)), np.tile(args["fixed"][2][:, None], (1, N_BATCH)))
    for key in ("f_cse", "AB_cse"):
        t = {}
        for label in ("old", "new"):
            fmap = fns[label, "fixed"][key].map(N_BATCH)
            t[label] = measure(f"{key}.map({N_BATCH}) (fixed), {label} inversion", lambda fmap=fmap: fmap(*batch_args),
                               repeat=n(11))
            timings.append(t[label])
        ratios[f"{key}.map({N_BATCH}) (fixed): new / old"] = ratio(t["new"], t["old"])

    # same answers: f and the Jacobian of the two graphs at the nominal point, max |new - old| / max |old|
    agree = {}
    for mode in ("fixed", "atmosphere"):
        for key in ("f", "AB"):
            old = np.asarray(fns["old", mode][key](*args[mode]), dtype=float)
            new = np.asarray(fns["new", mode][key + "_cse"](*args[mode]), dtype=float)
            agree[f"{key} ({mode})"] = float(np.max(np.abs(new - old)) / np.max(np.abs(old)))
    residual = {"old": worst_residual(old_supersonic_mach), "new": worst_residual(supersonic_mach_from_area_ratio)}

    info = machine()
    print(f"bench_graph: {vehicle.name}, nominal point (Table 5); {info['cpu_count']} CPUs, "
          f"load average {info.get('load_average_1min', float('nan')):.2f}")
    print_table("SX instructions of one area-Mach inversion (gamma 1.43)", ["graph", "old", "new", "new / old"],
                [[name, sizes["old"][i], sizes["new"][i], f"{sizes['new'][i] / sizes['old'][i]:.3f}"]
                 for i, name in enumerate(("M(target)", "dM/dtarget"))])
    rows = []
    for mode in ("fixed", "atmosphere"):
        o, w = counts[f"old/{mode}"], counts[f"new/{mode}"]
        for key, name in (("f", "f"), ("f_cse", "f, cse"), ("AB", "[A B] Jacobian"),
                          ("AB_cse", "[A B] Jacobian, cse")):
            built = o[key.split("_")[0]]
            rows.append([f"{name} ({mode})", o[key], w[key], f"{w[key] / o[key]:.3f}", f"{w[key] / built:.3f}"])
    print_table("SX instructions (old = 18-step inversion, new = current)",
                ["function", "old", "new", "new / old", "new / old as built"], rows)
    print_table("Timings (per call; repeat x number calls, median and min)", ["operation", "median", "min", "samples"],
                [[t.name, fmt_time(t.median), fmt_time(t.min), f"{len(t.samples)} x {t.number}"] for t in timings])
    print_table("Ratios (same run; < 1 means the new graph is faster)", ["ratio", "median", "min"],
                [[name, f"{r['median']:.4g}", f"{r['min']:.4g}"] for name, r in ratios.items()])
    print(f"\ninversion residual max |A(M)/target - 1| over {GAMMAS.size} gammas x {ROOTS.size} roots: "
          f"old {residual['old']:.2e}, new {residual['new']:.2e}")
    print("new (cse) against old (as built) at the nominal point, max |new - old| / max |old|: "
          + ", ".join(f"{k} {v:.1e}" for k, v in agree.items()))

    return {
        "benchmark": "graph",
        "case": CASE,
        "machine": info,
        "inversion_instructions": {k: {"M": v[0], "dM": v[1]} for k, v in sizes.items()},
        "instructions": counts,
        "timings": [t.as_json() for t in timings],
        "ratios": ratios,
        "inversion_residual_max": residual,
        "new_vs_old_max_rel": agree,
    }


def main(argv: list[str] | None = None) -> int:
    return bench_main(__doc__, run, argv)


if __name__ == "__main__":
    sys.exit(main())
