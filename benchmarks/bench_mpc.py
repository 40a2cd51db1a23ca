"""MPC benchmark at the Mach 8, 85,000 ft trim (US 1976): model evaluations and MPC step times.

Two parts, one run (benchmarks/README.md):

* **evaluations**: ``f`` and the Jacobian ``[A B]`` (``f_jac``) through the Python
  Function (one call), through ``Function.map(50)`` (per point) and through generated,
  compiled C (``hsv_casadi.codegen.compiled``, one call and mapped); the RK4 step's
  Jacobians (``F_jac``) likewise. Ratios against the one-call Python Function of the same
  graph;
* **MPC step** (horizon 50, dt 0.02 s): the solve time of every sample of a closed loop on
  the nonlinear plant (RK4, 4 substeps per sample), median and worst, for the linear MPC
  (``method="linear"``), the real-time-iteration NMPC (``method="rti"``), the same
  multiple-shooting NLP solved by IPOPT at each sample (``method="ipopt"``, warm-started:
  the general fallback and the baseline), and do-mpc (IPOPT,
  horizon 10, the example's settings) when installed. Each is run on the 1 deg alpha
  perturbation and on the 1 deg command step (k_aero = 1); IPOPT and do-mpc over the first
  second only (they are slow).

* **condensing** (horizon 50, the tracking controllers' 9 states and 3 inputs, a time-varying
  model): the Hessian ``mpc.condense.hessian`` (the cost-to-go recursion) against the whole
  product ``Gam' (Qbar Gam) + Rbar`` in NumPy, as the controllers formed it before (the baseline,
  in the same run), their ratio and largest difference;

* **tracking step** (horizon 50, dt 0.02 s): every controller of ``mpc.controller(kind, ...)``
  (``"lqr"``, ``"mpc"``, ``"lpv-mpc"``, ``"nmpc"``) on the first 2 s of a climb and acceleration
  (+2,000 ft, +200 ft/s shaped over 60 s) on the nonlinear plant, k_aero = 0.9, in the same run
  as the old paths above (``ocp(method="rti")``, ``ocp(method="linear")``), with the ratios of
  their medians. The LQR and the LPV MPC take a schedule from ``hsv.schedule`` over Mach 7.75-8.5
  and 84,000-88,000 ft; without it the LPV row is skipped and the LQR has the trim's gain.

* **QP backends** (``_qp_backends.py``): the NMPC's QPs of the first 0.5 s of that climb, recorded,
  through the controllers' own path (NumPy condensing and the dense dual active set) and through
  what CasADi ships: HPIPM on the OCP-structured QP, DAQP on the condensed one, and the condensing
  as one compiled MX Function; median per QP, ratio to the controllers' path, largest difference.

* **QPs with active rows** (``_qp_backends.py``): the LPV MPC's over the first 30 s of the envelope
  transit, where the combustor's margin is held along the horizon, each warm-started from the
  working set the controller had: the controllers' dual active set on the Riccati recursion
  (``mpc.riccati.RiccatiQP``) against condensing and the dense dual active set, in the same run.

Targets (benchmarks/README.md): linear MPC step <= 1 ms; NMPC step <= 5 ms median and <= 20 ms worst.
Targets (faster real-time steps): the RTI step <= 1/4 of the old RTI path's, the linear MPC step
<= 1/2 of the old linear path's, in the same run. The old RTI path is measured twice: as it runs
now (its stages share ``stage_function``'s sensitivities) and as filed (``_rti_as_filed``: its
stages by CasADi's Jacobian of the RK4 expression, as when the target was set);
``bench_as_filed.py`` runs the old paths of the code as it was then, beside today's.
Run ``python benchmarks/bench_mpc.py [--output results.json] [--repeat N]``. Nothing is
asserted; read the ratios.
"""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from _common import bench_main, fmt_time, machine, measure, print_table

import hsv_casadi as hsv
from hsv_casadi import mpc
from hsv_casadi.codegen import compiled
from hsv_casadi.linearize import jacobian_function

MACH, ALTITUDE_FT = 8.0, 85000.0
HORIZON, DT = 50, 0.02
TRANSIT_SECONDS = 30.0  # of the envelope transit, for its QPs with active rows
LINEAR_TARGET_S, NMPC_MEDIAN_TARGET_S, NMPC_WORST_TARGET_S = 1e-3, 5e-3, 20e-3
EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
RTI_AS_FILED = "NMPC, RTI, stages as filed"


def _evaluations(model: hsv.VehicleModel, tp: hsv.TrimPoint, repeat: int) -> tuple[list[list[Any]], dict]:
    x, u, p = tp.x, tp.u, tp.p
    X = np.tile(np.asarray(x)[:, None], (1, HORIZON))
    U = np.tile(np.asarray(u)[:, None], (1, HORIZON))
    F_jac = mpc.discretize(model, DT).F_jac
    rows, out = [], {}
    for label, fn in (("f", model.f), ("[A B] = f_jac", jacobian_function(model)), ("RK4 F_jac", F_jac)):
        c_fn = compiled(fn)
        mapped = fn.map(HORIZON)
        c_mapped = compiled(mapped)
        t_py = measure(f"{label} Function", lambda fn=fn: fn(x, u, p), repeat=repeat, number=20)
        t_c = measure(f"{label} C", lambda c_fn=c_fn: c_fn(x, u, p), repeat=repeat, number=20)
        t_map = measure(f"{label} map(50)", lambda m=mapped: m(X, U, p), repeat=repeat, number=2)
        t_cmap = measure(f"{label} C map(50)", lambda m=c_mapped: m(X, U, p), repeat=repeat, number=5)
        per = {"Function": t_py.median, "C": t_c.median, "map(50) per point": t_map.median / HORIZON,
               "C map(50) per point": t_cmap.median / HORIZON}
        for k, v in per.items():
            rows.append([label, k, fmt_time(v), f"{v / t_py.median:.3f}"])
        out[label] = {k: v * 1e3 for k, v in per.items()} | {"ratios_to_Function": {
            k: v / t_py.median for k, v in per.items()}, "instructions": fn.n_instructions()}
    return rows, out


def _rti_as_filed(model: hsv.VehicleModel, tp: hsv.TrimPoint) -> Any:
    """``ocp(method="rti")`` with its stages built as they were when the real-time targets were
    set: CasADi's Jacobian of the unrolled RK4 expression (``stage_function`` now carries the
    stages' sensitivities, ``mpc.discretize.rk4_jacobians``): the baseline of the RTI target,
    in the same run."""
    import casadi as ca

    from hsv_casadi.mpc.discretize import rk4

    ctrl = mpc.ocp(model, tp, horizon=HORIZON, dt=DT, method="rti")
    sc = ctrl.scaling
    xh, uh, p = ca.SX.sym("x_hat", 7), ca.SX.sym("u_hat", 3), ca.SX.sym("p", sc.f_hat.size1_in(2))
    xk = rk4(sc.f_hat, xh, uh, p, DT)
    c = ctrl.margins_hat(xh, uh, p)
    outs = [ca.jacobian(xk, xh), ca.jacobian(xk, uh), xk, c, ca.jacobian(c, xh), ca.jacobian(c, uh)]
    ctrl.stages = compiled(ca.Function("mpc_stage_expression", [xh, uh, p], ca.cse(outs)).map(HORIZON))
    return ctrl


def _closed_loop_times(s: Any, ctrl: Any, duration: float, x_perturbed: np.ndarray) -> dict[str, np.ndarray]:
    ref = {"alpha": s.trim.alpha + math.radians(1.0)}
    ctrl.reset()
    a = mpc.closed_loop(s.model, ctrl, x_perturbed, duration).solve_times
    ctrl.reset()
    b = mpc.closed_loop(s.model, ctrl, s.trim.x, duration, reference=lambda _t: ref).solve_times
    return {"perturbation": np.asarray(a), "step": np.asarray(b)}


def _tracking_times(s: Any, medians: dict[str, float]) -> tuple[list[list[Any]], dict[str, Any]]:
    """Step times of the four tracking controllers on the first 2 s of the climb and acceleration."""
    model, tp = s.model, s.trim
    h0 = float(tp.x[0])
    V0 = float(tp.x[1] / math.cos(tp.x[2]))

    def reference(t: float) -> dict[str, float]:
        shape = 0.5 - 0.5 * math.cos(math.pi * min(t / 60.0, 1.0))
        return {"h": h0 + 2000.0 * shape, "V": V0 + 200.0 * shape}

    schedule = None
    if hasattr(hsv, "schedule"):
        schedule = hsv.schedule(mach=np.arange(7.75, 8.51, 0.25), altitude=np.arange(84e3, 88.1e3, 2e3))
    else:
        print("hsv.schedule is not available: the LPV MPC's row is skipped, the LQR has the trim's gain")
    rows, out = [], {}
    settings = mpc.TrackingSettings(horizon=HORIZON, dt=DT)
    for kind in mpc.controllers.KINDS:
        if kind == "lpv-mpc" and schedule is None:
            continue
        ctrl = mpc.controller(kind, model, tp, schedule=schedule, settings=settings)
        times = np.asarray(mpc.closed_loop(model, ctrl, tp.x, 2.0, params={"k_aero": 0.9},
                                           reference=reference).solve_times)
        olds = [RTI_AS_FILED, "NMPC, RTI"] if kind in ("nmpc", "lpv-mpc") else ["linear (condensed QP)"]
        ratios = {old: float(np.median(times)) / medians[old] for old in olds}
        out[kind] = {"median_ms": float(np.median(times)) * 1e3, "worst_ms": float(times.max()) * 1e3,
                     "samples": int(times.size)} | {f"median / old {old}": r for old, r in ratios.items()}
        rows.append([kind, times.size, fmt_time(float(np.median(times))), fmt_time(float(times.max())),
                     "; ".join(f"{r:.3f} ({old})" for old, r in ratios.items())])
    return rows, out


def _condensing(repeat: int) -> tuple[list[list[Any]], dict[str, float]]:
    """The Hessian by the recursion against the whole product (the baseline), N = 50, n = 9, m = 3."""
    from hsv_casadi.mpc.condense import hessian, predict

    N, n, m = HORIZON, 9, 3
    rng = np.random.default_rng(1)
    A = np.eye(n) + 0.05 * rng.standard_normal((N, n, n))
    B = rng.standard_normal((N, n, m))
    M = rng.standard_normal((n, n))
    Q, Q_N, r = M @ M.T + np.eye(n), 3.0 * np.eye(n), np.ones(m)
    Gam = predict(A, B, np.zeros((N, n))).Gam
    Gs = Gam[1:]

    def whole() -> np.ndarray:  # the controllers' former way: Qbar Gam node by node, then one product
        QG = np.matmul(Q, Gs)
        QG[-1] = Q_N @ Gs[-1]
        return Gs.reshape(N * n, N * m).T @ QG.reshape(N * n, N * m) + np.diag(np.tile(r, N))

    t_whole = measure("whole product", whole, repeat=repeat, number=20)
    t_rec = measure("cost-to-go recursion", lambda: hessian(Gam, A, B, Q, Q_N, r), repeat=repeat, number=20)
    ref = whole()
    dev = float(np.max(np.abs(hessian(Gam, A, B, Q, Q_N, r) - ref)) / np.max(np.abs(ref)))
    rows = [[t.name, fmt_time(t.median), f"{t.median / t_whole.median:.2f}"] for t in (t_whole, t_rec)]
    return rows, {"whole_ms": t_whole.median * 1e3, "recursion_ms": t_rec.median * 1e3,
                  "ratio": t_rec.median / t_whole.median, "max_relative_difference": dev}


def _qp_backend_times(s: Any) -> tuple[list[list[Any]], dict[str, Any]]:
    """The NMPC's QPs of the first 0.5 s of the climb through HPIPM, DAQP and generated-C condensing."""
    import _qp_backends

    tp = s.trim
    h0, V0 = float(tp.x[0]), float(tp.x[1] / math.cos(tp.x[2]))

    def reference(t: float) -> dict[str, float]:
        shape = 0.5 - 0.5 * math.cos(math.pi * min(t / 60.0, 1.0))
        return {"h": h0 + 2000.0 * shape, "V": V0 + 200.0 * shape}

    ctrl, qps = _qp_backends.record(s.model, tp, mpc.TrackingSettings(horizon=HORIZON, dt=DT), reference, 0.5)
    return _qp_backends.compare(ctrl, qps)


def _constrained_qp_times() -> tuple[list[list[Any]], dict[str, Any]]:
    """The LPV MPC's QPs with active rows over the first 30 s of the envelope transit (plant
    k_aero 1.066, k_thrust 0.913: the transit Monte Carlo's least margin): Riccati against condensed."""
    import _qp_backends

    ctrl, qps = _qp_backends.record_maneuver("envelope_transit", TRANSIT_SECONDS, {"k_aero": 1.066, "k_thrust": 0.913})
    return _qp_backends.riccati_against_condensed(ctrl, qps)


def run(repeat: int | None = None) -> dict[str, Any]:
    repeat = repeat or 15
    sys.path.insert(0, str(EXAMPLES))
    import mpc_common

    s = mpc_common.setup()
    model, tp = s.model, s.trim
    rows, evals = _evaluations(model, tp, repeat)
    print_table(f"Evaluations at the trim (median of {repeat}; ratio = time / one Function call)",
                ["graph", "how", "time per point", "ratio"], rows)

    controllers: list[tuple[str, Any, float]] = [
        ("linear (condensed QP)", mpc.ocp(model, tp, horizon=HORIZON, dt=DT, method="linear"), 5.0),
        ("NMPC, RTI", mpc.ocp(model, tp, horizon=HORIZON, dt=DT, method="rti"), 5.0),
        (RTI_AS_FILED, _rti_as_filed(model, tp), 5.0),
        ("IPOPT, warm-started (baseline)", mpc.ocp(model, tp, horizon=HORIZON, dt=DT, method="ipopt"), 1.0),
    ]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import dompc_mpc

            controllers.append(("do-mpc (IPOPT, horizon 10)", dompc_mpc.DoMPCController(s), 1.0))
    except ImportError:
        print("do-mpc is not installed (the mpc extra): its row is skipped")
    step_rows, steps = [], {}
    medians: dict[str, float] = {}
    for name, ctrl, duration in controllers:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            times = _closed_loop_times(s, ctrl, duration, mpc_common.perturbed(s))
        allt = np.concatenate(list(times.values()))
        medians[name] = float(np.median(allt))
        steps[name] = {k: {"median_ms": float(np.median(v)) * 1e3, "worst_ms": float(v.max()) * 1e3,
                           "samples": int(v.size)} for k, v in times.items()}
        for k, v in times.items():
            step_rows.append([name, k, v.size, fmt_time(float(np.median(v))), fmt_time(float(v.max()))])
    base = medians["IPOPT, warm-started (baseline)"]
    print_table(f"MPC step, horizon {HORIZON}, dt {DT} s, closed loop on the nonlinear plant (k_aero = 1)",
                ["controller", "scenario", "samples", "median", "worst"], step_rows)
    print_table("Ratios of the median step to IPOPT's", ["controller", "median / IPOPT"],
                [[n, f"{m / base:.4f}"] for n, m in medians.items()])
    lin = np.concatenate([[v["median_ms"], v["worst_ms"]] for v in steps["linear (condensed QP)"].values()])
    rti = steps["NMPC, RTI"]
    targets = {
        "linear median <= 1 ms": bool(max(v["median_ms"] for v in steps["linear (condensed QP)"].values()) <= 1.0),
        "linear worst <= 1 ms": bool(max(lin[1::2]) <= 1.0),
        "NMPC median <= 5 ms": bool(max(v["median_ms"] for v in rti.values()) <= 5.0),
        "NMPC worst <= 20 ms": bool(max(v["worst_ms"] for v in rti.values()) <= 20.0),
    }
    print_table("Targets", ["target", "met"], [[k, v] for k, v in targets.items()])
    cond_rows, condensing = _condensing(repeat)
    print_table(f"Condensed Hessian, horizon {HORIZON}, 9 states, 3 inputs (largest relative difference "
                f"{condensing['max_relative_difference']:.1e})", ["how", "median", "ratio"], cond_rows)
    track_rows, tracking = _tracking_times(s, medians)
    print_table(f"Tracking step, horizon {HORIZON}, dt {DT} s, climb and acceleration (k_aero = 0.9)",
                ["controller", "samples", "median", "worst", "median / old path's"], track_rows)
    qp_rows, qp_backends = _qp_backend_times(s)
    print_table(f"The NMPC's QPs through other backends ({qp_backends['qps']} QPs of the climb, horizon {HORIZON})",
                ["how", "median per QP", "ratio", "largest input difference"], qp_rows)
    con_rows, constrained = _constrained_qp_times()
    print_table(f"The LPV MPC's QPs with active rows ({constrained['qps']} QPs of the first {TRANSIT_SECONDS:g} s "
                f"of the envelope transit; {constrained['active_rows_median']:.0f} active rows median, "
                f"{constrained['active_rows_max']} most; warm-started)",
                ["how", "median per QP", "ratio", "largest input difference"], con_rows)
    return {"machine": machine(), "evaluations_ms": evals, "mpc_step": steps, "tracking_step": tracking,
            "condensing": condensing, "qp_backends": qp_backends, "constrained_qps": constrained,
            "median_ratio_to_ipopt": {n: m / base for n, m in medians.items()}, "targets_met": targets}


if __name__ == "__main__":
    sys.exit(bench_main(__doc__, run))
