"""Sweep benchmark: --mode fixed Jacobians and --mode trim on a 10,000-point grid.

In one run, each figure as a ratio against a baseline of the same run:

* graph size: SX instructions of f and of the dense [A B] Jacobian, fixed freestream and
  atmosphere (the lean graph of hsv_casadi/model/vehicle.py);
* --mode fixed: Jacobian (A, B) points/s at N random points of the envelope for a Python
  loop over the casadi Function, ``map(N)`` on the virtual machine, ``map(N, "thread", 2)``
  and the generated C (``hsv.linearize_batch``), against the operation-count limit
  (instructions x points / the machine's scalar rate, measured here on a generated-C chain
  of multiply-adds); and the whole ``hsv.sweep(mode="fixed")`` (A, B, the 32 split
  derivatives, margins, eigenvalues) on a 100 x 100 grid;
* --mode trim: ``hsv.sweep`` over Mach 5-12 x 60-110 kft (100 x 100 = 10,000 points), T0
  fixed at 2000 R, with 1 and 2 workers, ``diagnosis="quick"`` (the batched path only) and,
  with ``--full``, ``diagnosis="full"`` (the physical diagnosis at every point the batched
  Newton path leaves: the batched feasibility phase, the batched validity check where no valid
  point exists, hsv.trim for the rest), with the points each path settles and, in one more
  1-worker run, the time of each phase on its own; against a loop of python-control ``find_operating_point`` on the
  equivalent 6 x 6 system (benchmarks/bench_trim.py) at every 50th point of the same grid.
  Each converged trim is verified from f (residual <= 1e-9, every validity margin held).

``--forms`` also runs the other trim forms (A_D or delta fixed, the min-control and min-fuel
objectives) on the same grid, each against a loop of hsv.trim with its specification at every
50th point, with the agreement of the two there.

``--map PATH.png`` also draws the trimmable map of the 10,000-point grid. Nothing is
asserted; read the ratios (benchmarks/README.md).
"""

from __future__ import annotations

import argparse
import sys
import time
from importlib import import_module
from typing import Any

import casadi as ca
import numpy as np
from _common import check_output, machine, print_table, write_json

import hsv_casadi as hsv
from hsv_casadi.codegen import compiled
from hsv_casadi.linearize import jacobian_function

GRID = {"mach": np.linspace(5.0, 12.0, 100), "altitude": np.linspace(60e3, 110e3, 100)}
T0 = 2000.0


def _best(fn: Any, repeat: int) -> float:
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def scalar_rate(repeat: int) -> float:
    """Scalar instructions/s of generated C on this machine, one core: eight independent chains of
    multiply-adds (so the processor can overlap them, as it does the Jacobian's independent
    operations), mapped and compiled."""
    x = ca.SX.sym("x", 8)
    ys = [x[k] for k in range(8)]
    for i in range(200):
        ys = [y * (1.0 + 1e-7 * ((i + k) % 7)) + 1e-9 * (k + 1) for k, y in enumerate(ys)]
    fn = ca.Function("chains", [x], [ca.vertcat(*ys)])
    n = 4096
    mapped = compiled(fn.map(n))
    arg = np.tile(np.linspace(0.0, 1.0, n)[None, :], (8, 1))
    t = _best(lambda: mapped(arg), repeat)
    return fn.n_instructions() * n / t


def envelope_points(model: Any, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(11)
    h = rng.uniform(60e3, 110e3, n)
    V = rng.uniform(5.0, 12.0, n) * np.asarray(hsv.atmosphere.us1976(h)[3])
    a = rng.uniform(-0.12, 0.0, n)
    X = np.column_stack([h, V * np.cos(a), a, a, np.zeros(n), rng.uniform(0, 1.2, n), np.zeros(n)])
    U = np.column_stack([rng.uniform(0.35, 0.5, n), rng.uniform(0.2, 0.6, n), np.full(n, T0)])
    return X, U, model.default_p()


def bench_fixed(model: Any, repeat: int, rate: float) -> dict[str, Any]:
    n = 20_000
    X, U, p = envelope_points(model, n)
    fn = jacobian_function(model)
    loop_n = 2000

    def loop() -> None:
        for i in range(loop_n):
            fn(X[i], U[i], p)

    P = np.broadcast_to(p, (n, p.size))
    vm = fn.map(n)
    th = fn.map(n, "thread", 2)
    t_loop = _best(loop, max(1, repeat // 3)) / loop_n
    t_vm = _best(lambda: vm(X.T, U.T, P.T), repeat) / n
    t_th = _best(lambda: th(X.T, U.T, P.T), repeat) / n
    c_map = compiled(fn.map(n))
    t_cmap = _best(lambda: c_map(X.T, U.T, P.T), repeat) / n
    t_c1 = _best(lambda: hsv.linearize_batch(model, X, U, p, threads=1), repeat) / n
    t_c2 = _best(lambda: hsv.linearize_batch(model, X, U, p, threads=2), repeat) / n
    instr = fn.n_instructions()
    limit = rate / instr
    rows = {"python loop": t_loop, "map serial (VM)": t_vm, "map thread 2 (VM)": t_th,
            "generated C map, plain call": t_cmap, "generated C, FunctionBuffer (linearize_batch, 1 thread)": t_c1,
            "generated C, FunctionBuffer (linearize_batch, 2 threads)": t_c2}
    out = {"instructions": instr, "limit_points_per_s": limit, "points": n,
           "backends": {k: {"points_per_s": 1 / v, "fraction_of_limit": (1 / v) / limit,
                            "vs_python_loop": t_loop / v} for k, v in rows.items()}}
    print_table(f"--mode fixed: [A B] Jacobians, {instr} instructions; operation-count limit {limit:,.0f} points/s "
                f"per core (scalar rate {rate:.3g} instructions/s, one core)",
                ["backend", "points/s", "x python loop", "fraction of limit"],
                [[k, f"{1 / v:,.0f}", f"{t_loop / v:.1f}", f"{(1 / v) / limit:.2f}"] for k, v in rows.items()])
    sweeps = {}
    for workers in (1, 2):
        t = _best(lambda w=workers: hsv.sweep(mode="fixed", **GRID, workers=w, chunk=2500), max(1, repeat // 3))
        sweeps[workers] = 10_000 / t
    out["sweep_fixed_points_per_s"] = sweeps
    print_table("hsv.sweep(mode='fixed') on 100 x 100 points (A, B, 32 split derivatives, margins, eigenvalues)",
                ["workers", "points/s"], [[w, f"{r:,.0f}"] for w, r in sweeps.items()])
    return out


def baseline_loop(model: Any) -> dict[str, Any]:
    """python-control find_operating_point (bench_trim's 6 x 6 system) at every 50th grid point."""
    from bench_trim import START, Problem, nlsys_for, solve_A, unknowns

    vehicle = model.vehicle
    mm, hh = np.meshgrid(GRID["mach"], GRID["altitude"], indexing="ij")
    pts = list(zip(mm.ravel()[::50], hh.ravel()[::50], strict=True))
    converged = 0
    t0 = time.perf_counter()
    for mach, h in pts:
        prob = Problem(model, vehicle, hsv.FlightCondition.from_mach_altitude(float(mach), float(h)), T0)
        op = solve_A(prob, nlsys_for(prob), START)
        x, u = np.asarray(op.states, dtype=float), np.asarray(op.inputs, dtype=float)
        r = prob.residual(x, u)
        converged += bool(max(abs(v) for v in r.values()) <= hsv.RESIDUAL_TOLERANCE) and np.all(
            np.isfinite(unknowns(x, u)))
    t = time.perf_counter() - t0
    return {"points": len(pts), "seconds": t, "points_per_s": len(pts) / t, "converged": converged,
            "converged_per_s": converged / t}


def _paths(method: np.ndarray) -> dict[str, int]:
    """Points settled by each path: the batched Newton (or KKT) trims, the batched feasibility
    phase, and the single-point hsv.trim fallback (quick-classified points apart)."""
    m = np.asarray(method, dtype=str)
    trims = np.char.startswith(m, "batched newton") | np.char.startswith(m, "batched kkt")
    return {"batched newton": int(np.sum(trims)),
            "batched feasibility": int(np.sum(m == "batched feasibility")),
            "batched validity check": int(np.sum(m == "batched validity check")),
            "hsv.trim fallback": int(np.sum(np.char.startswith(m, "single-point trim"))),
            "quick": int(np.sum(m == "batched (quick)"))}


def agreement(model: Any, ds: Any, n: int) -> dict[str, Any]:
    """Status and reason of ``n`` random failed points of the full sweep against single-point hsv.trim."""
    status = ds.status.values
    failed = np.argwhere(status != "converged")
    rng = np.random.default_rng(7)
    pick = failed[rng.choice(len(failed), size=min(n, len(failed)), replace=False)]
    same_status = same_reason = 0
    by_path: dict[str, list[int]] = {}
    differ = []
    for i, j in pick:
        mach, h = float(ds.mach.values[i]), float(ds.altitude.values[j])
        tp = hsv.trim(model, hsv.FlightCondition.from_mach_altitude(mach, h), fix={"T0": T0})
        s_ok = str(status[i, j]) == tp.status
        r_ok = str(ds.reason.values[i, j]) == tp.reason
        same_status += s_ok
        same_reason += r_ok
        path = "hsv.trim fallback" if str(ds.method.values[i, j]).startswith("single") else str(ds.method.values[i, j])
        by_path.setdefault(path, [0, 0, 0])
        by_path[path][0] += 1
        by_path[path][1] += s_ok
        by_path[path][2] += r_ok
        if not s_ok:
            differ.append({"mach": mach, "altitude": h, "sweep": str(status[i, j]), "hsv.trim": tp.status})
    out = {"sample": len(pick), "same_status": same_status, "same_reason": same_reason,
           "by_path": {k: {"points": v[0], "same_status": v[1], "same_reason": v[2]} for k, v in by_path.items()},
           "status_differs_at": differ}
    print_table(f"full sweep against hsv.trim at {len(pick)} random failed points (T0 = {T0:g} R)",
                ["path", "points", "same status", "same reason"],
                [[k, v[0], v[1], v[2]] for k, v in by_path.items()] + [["all", len(pick), same_status, same_reason]])
    return out


def phase_times() -> dict[str, Any]:
    """One more full-diagnosis run with 1 worker (in this process), each phase timed on its own:
    the batched feasibility phase (interior point, continuation, classification), the batched
    validity check inside it, hsv.trim, and the rest (batched Newton, reports, Dataset)."""
    chunk = import_module("hsv_casadi.sweep.chunk")
    diagnosis = import_module("hsv_casadi.sweep.diagnosis")
    spent: dict[str, float] = {}
    modules = {"_batched_feasibility": (diagnosis, "batched_feasibility"), "_no_valid": (diagnosis, "no_valid"),
               "_single_point": (chunk, "_single_point")}
    originals = {name: getattr(module, attr) for name, (module, attr) in modules.items()}

    def timed(name: str) -> Any:
        fn = originals[name]

        def call(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[name] = spent.get(name, 0.0) + time.perf_counter() - t0
        return call

    for name, (module, attr) in modules.items():
        setattr(module, attr, timed(name))
    try:
        t0 = time.perf_counter()
        ds = hsv.sweep(**GRID, fix={"T0": T0}, workers=1, diagnosis="full")
        total = time.perf_counter() - t0
    finally:
        for name, fn in originals.items():
            module, attr = modules[name]
            setattr(module, attr, fn)
    paths = _paths(ds.method.values.ravel())
    feas, check = spent.get("_batched_feasibility", 0.0), spent.get("_no_valid", 0.0)
    single = spent.get("_single_point", 0.0)
    out = {"total_s": total, "batched_feasibility_s": feas - check, "validity_check_s": check,
           "hsv_trim_s": single, "rest_s": total - feas - single, "settled_by": paths}
    print_table("full diagnosis, 1 worker, by phase (10,000 points, T0 = 2000 R)", ["phase", "s", "points settled"],
                [["batched Newton, reports and Dataset", f"{out['rest_s']:.2f}", paths["batched newton"]],
                 ["batched feasibility phase (interior point + classify)", f"{out['batched_feasibility_s']:.2f}",
                  paths["batched feasibility"]],
                 ["batched validity check (no valid point)", f"{check:.2f}", paths["batched validity check"]],
                 ["hsv.trim fallback", f"{single:.2f}", paths["hsv.trim fallback"]],
                 ["all", f"{total:.2f}", int(ds.status.size)]])
    return out


def bench_trim(model: Any, full: bool, map_path: str | None, sample: int = 200) -> dict[str, Any]:
    res: dict[str, Any] = {}
    hsv.sweep(mach=[8.0], altitude=[85e3], fix={"T0": T0}, workers=1)  # build and cache the generated C
    rows = []
    datasets = {}
    for diagnosis in ("quick", "full") if full else ("quick",):
        for workers in (1, 2):
            t0 = time.perf_counter()
            ds = hsv.sweep(**GRID, fix={"T0": T0}, workers=workers, diagnosis=diagnosis)
            t = time.perf_counter() - t0
            status = ds.status.values.ravel()
            conv = int(np.sum(status == "converged"))
            assert np.all(ds.residual.values.ravel()[status == "converged"] <= 1e-9)
            key = f"{diagnosis}, {workers} worker{'s' if workers > 1 else ''}"
            paths = _paths(ds.method.values.ravel())
            res[key] = {"seconds": t, "converged": conv, "points": int(status.size),
                        "converged_per_s": conv / t, "points_per_s": status.size / t,
                        "statuses": {k: int(c) for k, c in zip(*np.unique(status, return_counts=True), strict=True)},
                        "settled_by": paths}
            rows.append([key, f"{t:.2f}", conv, f"{conv / t:,.0f}", f"{status.size / t:,.0f}",
                         paths["batched newton"], paths["batched feasibility"], paths["batched validity check"],
                         paths["hsv.trim fallback"]])
            datasets[diagnosis] = ds
    base = baseline_loop(model)
    res["find_operating_point loop"] = base
    rows.append([f"python-control find_operating_point loop ({base['points']} points)",
                 f"{base['seconds']:.2f}", base["converged"], f"{base['converged_per_s']:,.1f}",
                 f"{base['points_per_s']:,.1f}", "", "", "", ""])
    print_table("--mode trim on Mach 5-12 x 60-110 kft (100 x 100 points), T0 = 2000 R",
                ["run", "s", "converged", "converged/s", "points/s", "batched newton", "batched feasibility",
                 "validity check", "hsv.trim fallback"], rows)
    if full:
        res["phases"] = phase_times()
        res["agreement_with_hsv_trim"] = agreement(model, datasets["full"], sample)
    for key, r in res.items():
        if "converged_per_s" in r and key != "find_operating_point loop":
            r["vs_find_operating_point"] = r["converged_per_s"] / base["converged_per_s"]
    if map_path:
        from hsv_casadi.plots.envelope import plot_envelope

        plot_envelope(datasets["full" if full else "quick"], "trimmable", map_path)
        print(f"trimmable map written to {map_path}")
    return res


#: The other trim forms of a sweep: another control fixed, and each objective (``--forms``).
FORMS = {"A_D = 0.3": {"fix": {"A_D": 0.3}}, "delta = 24 deg": {"fix": {"delta": np.radians(24.0)}},
         "min-control": {}, "min-fuel": {"objective": "min-fuel"}}


def bench_forms(model: Any, every: int = 50) -> dict[str, Any]:
    """Each of :data:`FORMS` on the 10,000-point grid (diagnosis full, 2 workers), against a loop
    of hsv.trim with the same specification at every ``every``-th point: the rate of each, the
    points each path settles, and whether the two agree there (status and reason; the trim to
    1e-7 relative)."""
    res: dict[str, Any] = {}
    rows = []
    mach, alt = np.meshgrid(GRID["mach"], GRID["altitude"], indexing="ij")
    pick = np.arange(0, mach.size, every)
    for name, kw in FORMS.items():
        # build and cache the generated C of every path (a small grid with failures of each kind)
        hsv.sweep(mach=[5.0, 7.0, 9.0, 12.0], altitude=[60e3, 75e3, 90e3, 110e3], **kw, workers=1)
        t0 = time.perf_counter()
        ds = hsv.sweep(**GRID, **kw, workers=2, diagnosis="full")
        t_sweep = time.perf_counter() - t0
        status = ds.status.values.ravel()
        conv = int(np.sum(status == "converged"))
        paths = _paths(ds.method.values.ravel())
        t0 = time.perf_counter()
        trims = [hsv.trim(model, hsv.FlightCondition.from_mach_altitude(float(mach.flat[i]), float(alt.flat[i])), **kw)
                 for i in pick]
        t_loop = time.perf_counter() - t0
        same = same_reason = 0
        worst = 0.0
        for i, tp in zip(pick, trims, strict=True):
            same += str(status[i]) == tp.status
            same_reason += str(ds.reason.values.ravel()[i]) == tp.reason
            if tp.converged and status[i] == "converged":
                for v in ("alpha", "delta", "A_D", "T0", "eta"):
                    got = float(ds[v].values.ravel()[i]) if ds[v].ndim else float(ds[v])
                    worst = max(worst, abs(got - getattr(tp, v)) / (1.0 + abs(getattr(tp, v))))
        n_conv_loop = sum(tp.converged for tp in trims)
        res[name] = {"seconds": t_sweep, "converged": conv, "converged_per_s": conv / t_sweep,
                     "points_per_s": status.size / t_sweep, "settled_by": paths,
                     "hsv_trim_loop": {"points": len(pick), "seconds": t_loop, "converged": n_conv_loop,
                                       "points_per_s": len(pick) / t_loop},
                     "vs_hsv_trim_loop": (status.size / t_sweep) / (len(pick) / t_loop),
                     "same_status": same, "same_reason": same_reason, "largest_relative_difference": worst}
        rows.append([name, f"{t_sweep:.2f}", conv, f"{status.size / t_sweep:,.0f}", paths["batched newton"],
                     paths["batched feasibility"], paths["hsv.trim fallback"], f"{len(pick) / t_loop:,.0f}",
                     f"{res[name]['vs_hsv_trim_loop']:,.0f}x", f"{same}/{len(pick)}", f"{same_reason}/{len(pick)}",
                     f"{worst:.1e}"])
    print_table("other trim forms on the 10,000-point grid (diagnosis full, 2 workers) against a loop of "
                f"hsv.trim at every {every}th point",
                ["form", "s", "converged", "points/s", "batched trims", "batched feasibility", "hsv.trim fallback",
                 "hsv.trim loop points/s", "ratio", "same status", "same reason", "largest rel. diff"], rows)
    return res


def graph_sizes() -> dict[str, Any]:
    vehicle = hsv.load_case("chavez_schmidt_1994")
    out = {}
    for mode in ("fixed", "atmosphere"):
        model = hsv.build_model(vehicle, freestream=mode)
        out[mode] = {"f": model.f.n_instructions(), "AB": jacobian_function(model).n_instructions()}
    print_table("graph sizes (SX instructions; f_jac also returns xdot)", ["freestream", "f", "[A B] + f"],
                [[k, v["f"], v["AB"]] for k, v in out.items()])
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--output", default=None, help="also write the results as JSON")
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--full", action="store_true", help="also run diagnosis='full' on the 10,000-point grid")
    p.add_argument("--map", default=None, help="draw the trimmable map of the grid to this .png")
    p.add_argument("--trim-only", action="store_true", help="only the --mode trim benchmark")
    p.add_argument("--forms", action="store_true",
                   help="also the other trim forms (A_D or delta fixed, min-control, min-fuel) on the grid")
    p.add_argument("--sample", type=int, default=200,
                   help="failed points compared with hsv.trim after the full sweep (with --full)")
    args = p.parse_args(argv)
    check_output(args.output)
    model = hsv.build_model(hsv.load_case("chavez_schmidt_1994"), freestream="atmosphere")
    results: dict[str, Any] = {"machine": machine()}
    if not args.trim_only:
        results["graph"] = graph_sizes()
        rate = scalar_rate(args.repeat)
        results["scalar_rate_instructions_per_s"] = rate
        results["fixed"] = bench_fixed(model, args.repeat, rate)
    results["trim"] = bench_trim(model, args.full, args.map, args.sample)
    if args.forms:
        results["forms"] = bench_forms(model)
    if args.output:
        write_json(args.output, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
