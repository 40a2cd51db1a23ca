"""The tracking MPCs' QPs through other backends than the controllers' own (bench_mpc.py).

The controllers solve their QP by the dual active set of :mod:`hsv_casadi.mpc.qp` on the Riccati
recursion in generated C, each working set held as equalities of the stages
(:mod:`hsv_casadi.mpc.riccati`), and condense the QP in NumPy (:mod:`hsv_casadi.mpc.condense`)
for the dense dual active set only where a working set crowds a node. Here the same QPs, recorded
from a closed loop, go through that condensed path (the baseline), the controllers' own, and what
CasADi ships instead (:func:`compare`); and the QPs with active rows of the envelope transit, where
the combustor's margin is held along the horizon, through the controllers' path and the condensed
one (:func:`riccati_against_condensed`):

* **HPIPM** (``casadi.conic("hpipm")``) on the uncondensed, OCP-structured QP (variables
  [x0 u0 x1 u1 ...], dynamics and margins per stage, the horizon's dimensions given as options):
  a Riccati-based interior point, O(N (n + m)^3) per iteration;
* **DAQP** (``casadi.conic("daqp")``) on the condensed QP: the dual active set the controllers'
  solver follows, in C;
* **condensing in generated C**: the condensing (prediction, Hessian by the cost-to-go recursion,
  gradient, margin and state rows) as one CasADi MX Function, compiled (``codegen.compiled``) and
  called through a ``FunctionBuffer`` (no conversions), against the NumPy functions.

Each is timed per QP (median) with the largest difference of its inputs from the controllers'.
"""

from __future__ import annotations

import math
import time
from typing import Any

import casadi as ca
import numpy as np
import scipy.sparse as sp

from hsv_casadi import mpc
from hsv_casadi.codegen import compiled
from hsv_casadi.mpc.qp import DenseQP

N_X = 7  # the model's states (the margins' rows act on them); the prediction adds two integrals
BIG = 1e8  # an infinite bound for the conic interfaces


def record(model: Any, tp: Any, settings: Any, reference: Any, duration: float, schedule: Any = None,
           kind: Any = "nmpc") -> tuple[Any, list[dict[str, Any]]]:
    """The controller and the arguments of every ``solve_affine`` of a closed loop (k_aero = 0.9)."""
    ctrl: Any = mpc.controller(kind, model, tp, schedule=schedule, settings=settings)
    qps: list[dict[str, Any]] = []
    own = ctrl.solve_affine

    def solve_affine(*args: Any) -> Any:
        out = own(*args)
        names = ("a0", "A", "B", "d", "Q", "Q_N", "a_t", "u_t", "c0", "Cx", "Cu")
        qps.append({n: np.array(v) for n, v in zip(names, args[:11], strict=True)} | {"U": out[0]})
        return out

    ctrl.solve_affine = solve_affine
    mpc.closed_loop(model, ctrl, tp.x, duration, params={"k_aero": 0.9}, reference=reference)
    ctrl.solve_affine = own
    return ctrl, qps


def record_maneuver(maneuver_name: str, duration: float, params: dict[str, float]) -> tuple[Any, list[dict[str, Any]]]:
    """The LPV MPC of a shipped maneuver (its schedule built as ``simulate`` builds it) and the
    arguments of every ``solve_affine`` over its first ``duration`` s on a plant of ``params``,
    with the working set the controller started each QP from (``warm``) and the one it ended with."""
    from dataclasses import replace

    import hsv_casadi as hsv
    from hsv_casadi.simulate.controllers import build_controller
    from hsv_casadi.simulate.run import simulate, start_trim

    maneuver = hsv.load_maneuver(maneuver_name)
    model = hsv.build_model(hsv.load_case(maneuver.case))
    tp = start_trim(model, maneuver)
    ctrl = build_controller("lpv-mpc", model, tp, dt=maneuver.dt, maneuver=maneuver)
    qps: list[dict[str, Any]] = []
    own = ctrl.solve_affine

    def solve_affine(*args: Any) -> Any:
        warm = tuple(args[-1].active) if args[-1] is not None else ()
        out = own(*args)
        names = ("a0", "A", "B", "d", "Q", "Q_N", "a_t", "u_t", "c0", "Cx", "Cu")
        qps.append({n: np.array(v) for n, v in zip(names, args[:11], strict=True)}
                   | {"U": out[0], "warm": warm, "active": tuple(out[3].active)})
        return out

    ctrl.solve_affine = solve_affine
    simulate(model, ctrl, replace(maneuver, duration=duration), params=params, trim_point=tp)
    ctrl.solve_affine = own
    return ctrl, qps


def riccati_against_condensed(ctrl: Any, qps: list[dict[str, Any]]) -> tuple[list[list[Any]], dict[str, Any]]:
    """Per-QP times of the QPs with active rows, each warm-started from the working set the
    controller had: the controllers' path (the dual active set on the Riccati recursion,
    ``mpc.riccati.RiccatiQP``) against condensing and the dense dual active set (the baseline)."""
    t_own, t_dense, dev, sizes, iters = [], [], 0.0, [], []
    riccati = ctrl._riccati
    for q in (q for q in qps if q["active"]):
        args = [q[n] for n in ("a0", "A", "B", "d", "Q", "Q_N", "a_t", "u_t", "c0", "Cx", "Cu")]
        riccati.active = q["warm"]
        t0 = time.perf_counter()
        U1, _, _, res = ctrl.solve_affine(*args, riccati)
        t_own.append(time.perf_counter() - t0)
        ctrl._riccati, warm = None, DenseQP(np.eye(1))
        warm.active = q["warm"]
        t0 = time.perf_counter()
        U2, *_ = ctrl.solve_affine(*args, warm)
        t_dense.append(time.perf_counter() - t0)
        ctrl._riccati = riccati
        dev = max(dev, float(np.max(np.abs(U1 - U2))))
        sizes.append(len(res.active))
        iters.append(res.iterations)
    base = float(np.median(t_dense))
    rows = [["condensed: NumPy condensing + dense dual active set (the baseline)", fmt(t_dense), "1", "0"],
            ["dual active set on the Riccati recursion (the controllers')", fmt(t_own),
             f"{np.median(t_own) / base:.2f}", f"{dev:.1e}"]]
    out = {"qps": len(t_own), "active_rows_median": float(np.median(sizes)), "active_rows_max": int(max(sizes)),
           "iterations_median": float(np.median(iters)), "condensed_ms": _median_ms(t_dense),
           "riccati_ms": _median_ms(t_own), "ratio": float(np.median(t_own)) / base, "max_input_difference": dev}
    return rows, out


def _condensed_numpy(ctrl: Any, q: dict[str, Any]) -> tuple[np.ndarray, ...]:
    """H, g, G (margins, states, inputs), lb, ub as ``solve_affine`` forms them (``condensed_qp``)."""
    cq = ctrl.condensed_qp(q["a0"], q["A"], q["B"], q["d"], q["Q"], q["Q_N"], q["a_t"], q["u_t"], q["c0"], q["Cx"],
                           q["Cu"])
    return cq.H, cq.g, cq.G, cq.lb, cq.ub


def _structured(ctrl: Any, q: dict[str, Any]) -> tuple[Any, ...]:
    """The OCP-structured QP of HPIPM's interface: H, g, A, lba, uba, lbx, ubx."""
    N, n, _ = q["A"].shape
    m, nc = q["B"].shape[2], q["c0"].shape[1]
    nv = (N + 1) * n + N * m

    def xi(k: int) -> int:
        return k * (n + m)

    Hs, gs = sp.lil_matrix((nv, nv)), np.zeros(nv)
    r = np.diag(ctrl.R)
    for k in range(1, N + 1):
        W = q["Q_N"] if k == N else q["Q"]
        Hs[xi(k):xi(k) + n, xi(k):xi(k) + n] = W
        gs[xi(k):xi(k) + n] = -W @ q["a_t"][k - 1]
    for k in range(N):
        Hs[xi(k) + n:xi(k) + n + m, xi(k) + n:xi(k) + n + m] = np.diag(r)
        gs[xi(k) + n:xi(k) + n + m] = -r * q["u_t"]
    As = sp.lil_matrix((N * (n + nc), nv))
    lba, uba = np.zeros(N * (n + nc)), np.zeros(N * (n + nc))
    row = 0
    for k in range(N):
        As[row:row + n, xi(k):xi(k) + n] = q["A"][k]
        As[row:row + n, xi(k) + n:xi(k) + n + m] = q["B"][k]
        As[row:row + n, xi(k + 1):xi(k + 1) + n] = -np.eye(n)
        lba[row:row + n] = uba[row:row + n] = -q["d"][k]
        row += n
        As[row:row + nc, xi(k):xi(k) + N_X] = q["Cx"][k]
        As[row:row + nc, xi(k) + n:xi(k) + n + m] = q["Cu"][k]
        lba[row:row + nc], uba[row:row + nc] = ctrl.settings.margin_backoff - q["c0"][k], BIG
        row += nc
    lbx, ubx = np.full(nv, -BIG), np.full(nv, BIG)
    lbx[:n] = ubx[:n] = q["a0"]
    for k in range(N):
        lbx[xi(k) + n:xi(k) + n + m], ubx[xi(k) + n:xi(k) + n + m] = ctrl.u_lo, ctrl.u_hi
    for k in range(1, N + 1):
        for j, i in enumerate(ctrl.bounded_state_indices):
            lbx[xi(k) + i], ubx[xi(k) + i] = ctrl.x_lo[j], ctrl.x_hi[j]
    return _dm(Hs), gs, _dm(As), lba, uba, lbx, ubx


def _dm(M: Any) -> ca.DM:
    M = sp.csc_matrix(M)
    M.sort_indices()
    return ca.DM(ca.Sparsity(M.shape[0], M.shape[1], M.indptr.tolist(), M.indices.tolist()), M.data)


def casadi_condenser(N: int, n: int, m: int, nc: int, states: list[int]) -> ca.Function:
    """The condensing of ``solve_affine`` as one MX Function (stacked stage matrices in, H, g,
    the margin and state rows and their free-response offsets out)."""
    A, B, d = ca.MX.sym("A", n, N * n), ca.MX.sym("B", n, N * m), ca.MX.sym("d", n, N)
    a0, Q, QN, r = ca.MX.sym("a0", n), ca.MX.sym("Q", n, n), ca.MX.sym("Q_N", n, n), ca.MX.sym("r", m)
    at, ut = ca.MX.sym("a_t", n, N), ca.MX.sym("u_t", m)
    Cx, Cu, c0 = ca.MX.sym("Cx", nc, N * N_X), ca.MX.sym("Cu", nc, N * m), ca.MX.sym("c0", nc, N)
    Ak = [A[:, k * n:(k + 1) * n] for k in range(N)]
    Bk = [B[:, k * m:(k + 1) * m] for k in range(N)]
    Gam: list[ca.MX] = [ca.MX(n, 0)]
    free = [a0]
    for k in range(N):
        Gam.append(ca.horzcat(Ak[k] @ Gam[k], Bk[k]) if k else Bk[k])
        free.append(Ak[k] @ free[k] + d[:, k])
    P, cols, diag = QN, list[ca.MX](), list[ca.MX]()
    for j in range(N - 1, -1, -1):
        PB = P @ Bk[j]
        D = Bk[j].T @ PB
        diag.insert(0, 0.5 * (D + D.T) + ca.diag(r))
        cols.insert(0, ca.vertcat(Gam[j + 1][:, :j * m].T @ PB, ca.MX((N - j) * m, m)) if j else ca.MX(N * m, m))
        if j:
            P = Q + Ak[j].T @ (P @ Ak[j])
    U = ca.horzcat(*cols)
    H = U + U.T + ca.diagcat(*diag)
    qe = [(Q if k < N - 1 else QN) @ (free[k + 1] - at[:, k]) for k in range(N)]
    lam, g = qe[N - 1], [ca.MX()] * N
    for i in range(N - 1, -1, -1):  # Gam' Qbar e by the adjoint recursion
        g[i] = Bk[i].T @ lam - r * ut
        if i:
            lam = Ak[i].T @ lam + qe[i - 1]
    rows = [ca.horzcat(*([Cx[:, k * N_X:(k + 1) * N_X] @ Gam[k][:N_X, :]] if k else []),
                       Cu[:, k * m:(k + 1) * m], ca.MX(nc, (N - k - 1) * m)) for k in range(N)]
    offs = [c0[:, k] + Cx[:, k * N_X:(k + 1) * N_X] @ free[k][:N_X] for k in range(N)]
    srows = [ca.horzcat(Gam[k][states, :], ca.MX(len(states), (N - k) * m)) for k in range(1, N + 1)]
    return ca.Function("condensed", [A, B, d, a0, Q, QN, r, at, ut, Cx, Cu, c0],
                       [ca.densify(H), ca.densify(ca.vertcat(*g)), ca.densify(ca.vertcat(*rows, *srows)),
                        ca.vertcat(*offs), ca.vertcat(*(free[k][states] for k in range(1, N + 1)))])


def _median_ms(samples: list[float]) -> float:
    return float(np.median(samples)) * 1e3


def compare(ctrl: Any, qps: list[dict[str, Any]]) -> tuple[list[list[Any]], dict[str, Any]]:
    """Per-QP times of the condensed path (the baseline), the controllers' and each backend, in one run."""
    N, n, _ = qps[0]["A"].shape
    m, nc = qps[0]["B"].shape[2], qps[0]["c0"].shape[1]
    out: dict[str, Any] = {"qps": len(qps)}
    t_own, t_dense, t_cond, t_dqp = [], [], [], []
    riccati = ctrl._riccati
    for q in qps:
        args = (q["a0"], q["A"], q["B"], q["d"], q["Q"], q["Q_N"], q["a_t"], q["u_t"], q["c0"], q["Cx"], q["Cu"], None)
        t0 = time.perf_counter()
        ctrl.solve_affine(*args)
        t_own.append(time.perf_counter() - t0)
        ctrl._riccati = None  # the condensed QP alone
        t0 = time.perf_counter()
        ctrl.solve_affine(*args)
        t_dense.append(time.perf_counter() - t0)
        ctrl._riccati = riccati
        t0 = time.perf_counter()
        H, g, G, lb, ub = _condensed_numpy(ctrl, q)
        t_cond.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        DenseQP(H).solve(g, lb, ub, G=G)
        t_dqp.append(time.perf_counter() - t0)
    base = float(np.median(t_dense))
    rows = [["condensed: NumPy condensing + dense dual active set (the baseline)", fmt(t_dense), "1", "0"],
            ["  of which NumPy condensing", fmt(t_cond), f"{np.median(t_cond) / base:.2f}", ""],
            ["  of which the dense dual active set", fmt(t_dqp), f"{np.median(t_dqp) / base:.2f}", ""],
            ["controllers' (the dual active set on the Riccati recursion, mpc.riccati)", fmt(t_own),
             f"{np.median(t_own) / base:.2f}", "0"]]
    out["condensed_ms"], out["numpy_condensing_ms"], out["dense_qp_ms"], out["controllers_ms"] = map(
        _median_ms, (t_dense, t_cond, t_dqp, t_own))

    dims = {"N": N, "nx": [n] * (N + 1), "nu": [m] * N + [0], "ng": [nc] * N + [0]}
    Hs, _, As, *_ = _structured(ctrl, qps[0])
    S = ca.conic("hpipm", "hpipm", {"h": Hs.sparsity(), "a": As.sparsity()},
                 dims | {"error_on_fail": False, "hpipm": {"mode": "speed_abs"}})
    t_hp, dev_hp, iters = [], 0.0, []
    for q in qps:
        Hs, gs, As, lba, uba, lbx, ubx = _structured(ctrl, q)
        t0 = time.perf_counter()
        sol = S(h=Hs, g=gs, a=As, lba=lba, uba=uba, lbx=lbx, ubx=ubx)
        t_hp.append(time.perf_counter() - t0)
        iters.append(S.stats().get("iter_count", math.nan))
        z = np.asarray(sol["x"]).ravel()
        U = np.array([z[k * (n + m) + n:k * (n + m) + n + m] for k in range(N)])
        dev_hp = max(dev_hp, float(np.max(np.abs(U - q["U"]))))
    rows.append([f"HPIPM, OCP structure (casadi.conic; {np.median(iters):.0f} iterations)", fmt(t_hp),
                 f"{np.median(t_hp) / base:.2f}", f"{dev_hp:.1e}"])
    out["hpipm_ms"], out["hpipm_max_input_difference"] = _median_ms(t_hp), dev_hp

    H, g, G, lb, ub = _condensed_numpy(ctrl, qps[0])
    k = G.shape[0] - N * m  # the last N m rows are the input bounds: simple bounds for DAQP
    S = ca.conic("daqp", "daqp", {"h": ca.DM.ones(*H.shape).sparsity(), "a": ca.DM.ones(k, N * m).sparsity()},
                 {"error_on_fail": False})
    t_da, dev_da = [], 0.0
    for q in qps:
        H, g, G, lb, ub = _condensed_numpy(ctrl, q)
        Hd, Gd = ca.DM(H), ca.DM(G[:k])
        t0 = time.perf_counter()
        sol = S(h=Hd, g=g, a=Gd, lba=lb[:k], uba=np.minimum(ub[:k], BIG), lbx=lb[k:], ubx=ub[k:])
        t_da.append(time.perf_counter() - t0)
        dev_da = max(dev_da, float(np.max(np.abs(np.asarray(sol["x"]).ravel() - q["U"].ravel()))))
    rows.append(["DAQP, condensed (casadi.conic; the QP only)", fmt(t_da), f"{np.median(t_da) / base:.2f}",
                 f"{dev_da:.1e}"])
    out["daqp_ms"], out["daqp_max_input_difference"] = _median_ms(t_da), dev_da

    F = casadi_condenser(N, n, m, nc, list(ctrl.bounded_state_indices))
    Fc = compiled(F)
    ins = [np.zeros((F.size2_in(i), F.size1_in(i))) for i in range(F.n_in())]  # column-major, CasADi's
    outs = [np.zeros((F.size2_out(i), F.size1_out(i))) for i in range(F.n_out())]
    buffer, evaluate = Fc.buffer()
    for i, a in enumerate(ins):
        buffer.set_arg(i, memoryview(a))  # type: ignore[call-arg, arg-type]
    for i, a in enumerate(outs):
        buffer.set_res(i, memoryview(a))  # type: ignore[call-arg, arg-type]
    t_c, dev_c = [], 0.0
    for q in qps:
        args = [np.hstack(q["A"]), np.hstack(q["B"]), q["d"].T, q["a0"], q["Q"], q["Q_N"], np.diag(ctrl.R), q["a_t"].T,
                q["u_t"], np.hstack(q["Cx"]), np.hstack(q["Cu"]), q["c0"].T]
        t0 = time.perf_counter()
        for a, v in zip(ins, args, strict=True):
            a.T[...] = np.reshape(v, a.T.shape)
        evaluate()
        t_c.append(time.perf_counter() - t0)
        H = _condensed_numpy(ctrl, q)[0]
        dev_c = max(dev_c, float(np.max(np.abs(outs[0].T - H)) / np.max(np.abs(H))))
    rows.append([f"condensing in generated C ({F.n_instructions()} MX instructions; not the QP)", fmt(t_c),
                 f"{np.median(t_c) / base:.2f}", f"{dev_c:.1e} (H, relative)"])
    out["generated_c_condensing_ms"], out["generated_c_condensing_max_relative_difference"] = _median_ms(t_c), dev_c
    return rows, out


def fmt(samples: list[float]) -> str:
    return f"{np.median(samples) * 1e3:.3f} ms"
