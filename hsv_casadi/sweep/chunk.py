"""One chunk of a sweep: its points solved (trim) or evaluated (fixed), as arrays.

A worker builds, per vehicle, the model, its batched trim Functions, the point evaluator
(generated C, :func:`hsv_casadi.codegen.compiled`) and its single-point :class:`Trimmer`
once (:class:`WorkerContext`), and then turns chunks of flat grid indices into plain dicts
of numpy arrays (:func:`solve_chunk`). A chunk's answer depends on the specification and
the chunk only, never on the worker or on the order chunks complete, so a run with one
worker, two, or a Dask cluster, and a resumed one, give the same result.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hsv_casadi.flight import FlightCondition
from hsv_casadi.model.vehicle import VehicleModel, build_model
from hsv_casadi.parameters import Vehicle
from hsv_casadi.sweep.batched import (
    POINT_INPUTS,
    SEED_T0,
    SEEDS,
    UNKNOWNS,
    BatchedTrim,
    continuation,
    free_unknowns,
    inequality_names,
)
from hsv_casadi.sweep.evaluate import (
    PointEvaluator,
    bound_margins,
    judge,
    mode_groups,
    scaled_residual,
    sorted_eigenvalues_batch,
    time_to_double,
)
from hsv_casadi.sweep.feasibility import BatchedFeasibility, classify_points, converged, unknowns
from hsv_casadi.sweep.grid import P_PARAMETERS, VEHICLE_PARAMETERS, SweepSpec, case_hash
from hsv_casadi.trim.nlp import trim_rows
from hsv_casadi.trim.result import BOUNDED, margin_names
from hsv_casadi.trim.status import TrimStatus

#: Mode names of the frequency/damping variables.
MODES = ("short_period", "elastic", "phugoid")
#: The fixed unknowns (None: an objective) whose failed points the batched feasibility phase
#: classifies: on the tests' 32-point grid its point is IPOPT's at every failure of these.
#: With eta fixed it stops at a worse local least-squares optimum than IPOPT's at 5 of 32
#: points (M 7-11 at 90 kft), so those failures go to ``hsv.trim``.
FEASIBILITY_FORMS = (None, "T0", "A_D", "delta", "alpha")


@dataclass
class VehicleTools:
    """What one vehicle needs, built once per worker."""

    model: VehicleModel
    batched: BatchedTrim
    evaluator: PointEvaluator
    _trimmer: Any = None
    _feasibility: BatchedFeasibility | None = None

    @property
    def trimmer(self) -> Any:
        if self._trimmer is None:
            from hsv_casadi.trim import trimmer_for

            self._trimmer = trimmer_for(self.model)
        return self._trimmer

    @property
    def feasibility(self) -> BatchedFeasibility:
        if self._feasibility is None:
            self._feasibility = BatchedFeasibility(self.model, self.trimmer.fns, self.batched.use_c)
        return self._feasibility


@dataclass
class WorkerContext:
    """Per-process cache of :class:`VehicleTools`, keyed by the case's hash."""

    use_c: bool = True
    tools: dict[str, VehicleTools] = field(default_factory=dict)

    def for_vehicle(self, vehicle: Vehicle) -> VehicleTools:
        key = case_hash(vehicle)
        t = self.tools.get(key)
        if t is None:
            model = build_model(vehicle, freestream="atmosphere")
            t = VehicleTools(model, BatchedTrim.build(model, use_c=self.use_c),
                             PointEvaluator(model, use_c=self.use_c))
            self.tools[key] = t
        return t


_CONTEXT: WorkerContext | None = None


def context(use_c: bool = True) -> WorkerContext:
    """This process's WorkerContext (built on first use)."""
    global _CONTEXT
    if _CONTEXT is None or _CONTEXT.use_c != use_c:
        _CONTEXT = WorkerContext(use_c)
    return _CONTEXT


def solve_chunk(spec: SweepSpec, start: int, stop: int, use_c: bool = True) -> dict[str, np.ndarray]:
    """The results of flat points [start, stop) of ``spec``'s grid (every point a status)."""
    index = np.arange(start, stop)
    cols = spec.columns(index)
    vehicle = spec.vehicle_at({k: cols[k][0] for k in VEHICLE_PARAMETERS if k in cols})
    tools = context(use_c).for_vehicle(vehicle)
    k = np.column_stack([cols[name] if name in cols else np.ones(len(index)) for name in P_PARAMETERS])
    out = _fixed(tools, cols, k) if spec.mode == "fixed" else _trim(spec, tools, cols, k, spec.grid_coordinates(index))
    out["index"] = index
    return out


def _state(cols: dict[str, np.ndarray], alpha: np.ndarray, eta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x = [h, V cos(alpha), alpha, alpha + gamma, 0, eta, 0] and V = M a(h) (US 1976)."""
    from hsv_casadi.atmosphere import us1976

    h = cols["altitude"]
    levels, where = np.unique(h, return_inverse=True)  # a grid repeats its altitudes: each once
    V = cols["mach"] * np.asarray(us1976(levels)[3]).reshape(-1)[where.reshape(-1)]
    z = np.zeros_like(h)
    return np.column_stack([h, V * np.cos(alpha), alpha, alpha + cols["flight_path"], z, eta, z]), V


def _report(tools: VehicleTools, X: np.ndarray, U: np.ndarray, k: np.ndarray, V_target: np.ndarray,
            gamma: np.ndarray) -> dict[str, np.ndarray]:
    """Everything the dataset holds at the points (X, U), from the model's own Functions."""
    model = tools.model
    ev = tools.evaluator(X, U, k)
    residual = scaled_residual(model, ev["xdot"], ev["V"], V_target, gamma)
    W = np.column_stack([X[:, 2], X[:, 5], U])  # BOUNDED: alpha, eta, delta, A_D, T0
    bounds = bound_margins(model, W)
    eig = sorted_eigenvalues_batch(ev["A"])
    out: dict[str, Any] = {
        "alpha": X[:, 2], "theta": X[:, 3], "eta": X[:, 5], "delta": U[:, 0], "A_D": U[:, 1], "T0": U[:, 2],
        "residual": np.max(np.abs(residual), axis=1), "A": ev["A"], "B": ev["B"], "eigenvalues": eig,
        "derivatives": ev["derivatives"], "time_to_double": time_to_double(eig), "mach_solution": ev["mach"],
    }
    for name, (omega, zeta) in mode_groups(eig).items():
        out[f"{name}_frequency"] = omega
        out[f"{name}_damping"] = zeta
    for i, name in enumerate(model.constraint_names):
        out[f"margin_{name}"] = ev["g"][:, i]
    for name, v in bounds.items():
        out[f"margin_{name}"] = v
    out["_g"] = ev["g"]
    out["_bounds"] = bounds
    out["_residual"] = residual
    return out


def _blank(n: int, model: VehicleModel) -> dict[str, np.ndarray]:
    """NaN everywhere: a point with no number."""
    nan = np.full(n, np.nan)
    out: dict[str, Any] = {k: nan.copy() for k in ("alpha", "theta", "eta", "delta", "A_D", "T0", "residual",
                                                   "time_to_double", "mach_solution")}
    out.update({"A": np.full((n, 7, 7), np.nan), "B": np.full((n, 7, 3), np.nan),
                "eigenvalues": np.full((n, 7), np.nan + 0j), "derivatives": np.full((n, 32, 3), np.nan)})
    for m in MODES:
        out[f"{m}_frequency"] = nan.copy()
        out[f"{m}_damping"] = nan.copy()
    for name in margin_names(model):
        out[f"margin_{name}"] = nan.copy()
    return out


def _fixed(tools: VehicleTools, cols: dict[str, np.ndarray], k: np.ndarray) -> dict[str, np.ndarray]:
    """--mode fixed: A, B and the split derivatives at the given alpha, delta, A_D, T0, eta."""
    model = tools.model
    X, V = _state(cols, cols["alpha"], cols["eta"])
    U = np.column_stack([cols["delta"], cols["A_D"], cols["T0"]])
    rep = _report(tools, X, U, k, V, cols["flight_path"])
    g = rep.pop("_g")
    rep.pop("_bounds")
    rep.pop("_residual")
    names = model.constraint_names
    violated = g < 0
    reasons = np.array([", ".join(n for n, v in zip(names, row) if v) for row in violated], dtype=object)
    valid = ~violated.any(axis=1)
    rep["status"] = np.where(valid, TrimStatus.VALID, TrimStatus.INVALID).astype(object)
    rep["reason"] = np.where(valid, "inside every validity limit",
                             np.array(["outside the validity limits: " + r for r in reasons], dtype=object))
    rep["method"] = np.full(len(X), "evaluated", dtype=object)
    return rep


def _trim(spec: SweepSpec, tools: VehicleTools, cols: dict[str, np.ndarray], k: np.ndarray,
          coords: np.ndarray) -> dict[str, np.ndarray]:
    """--mode trim: batched Newton with continuation; where it does not settle, the batched
    feasibility phase and the single trim's diagnosis (``full``), hsv.trim for what stays open."""
    model = tools.model
    n = len(coords)
    fixed = spec.fixed
    c = _inputs(spec, cols, k)
    _X, V_target = _state(cols, np.zeros(n), np.zeros(n))
    rows, g_scale = trim_rows(model)
    lo = {name: model.bounds[name][0] for name in BOUNDED}
    hi = {name: model.bounds[name][1] for name in BOUNDED}
    square = fixed is not None
    free = [UNKNOWNS.index(nm) for nm in free_unknowns(fixed)]

    def five(w: np.ndarray, idx: np.ndarray | slice) -> np.ndarray:
        """(N, 5) unknowns in UNKNOWNS order from the solved ones and the fixed value."""
        if not square:
            return w
        out = np.empty((len(w), 5))
        out[:, free] = w
        out[:, UNKNOWNS.index(fixed)] = c[idx, 3]
        return out

    def inside(W5: np.ndarray, g: np.ndarray, strict: bool) -> np.ndarray:
        # W5 columns: UNKNOWNS (alpha, delta, A_D, T0, eta)
        tol = 1e-6 if strict else -1e-12
        ok = np.all(np.isfinite(W5), axis=1) & np.all(np.isfinite(g), axis=1)
        ok &= np.all(g[:, rows] / g_scale >= (1e-6 if strict else -1e-9), axis=1)
        for j, name in enumerate(UNKNOWNS):
            if name == fixed:
                continue
            s = model.variable_scales[name] if strict else 1.0
            ok &= (W5[:, j] - lo[name]) / s >= tol
            ok &= (hi[name] - W5[:, j]) / s >= tol
        return ok

    if square:
        def solve(idx: np.ndarray, starts: np.ndarray, near: bool) -> tuple[np.ndarray, np.ndarray]:
            w, r, g = tools.batched.solve_square(starts, c[idx], near, str(fixed))
            ok = (np.max(np.abs(r), axis=1) <= 1e-11) & inside(five(w, idx), g, strict=False)
            return w, ok
    else:
        # the last KKT iterate of every point: where it is not accepted, the inequality it
        # violates most is the one to hold active (below)
        last_w, last_g = np.full((n, 5), np.nan), np.full((n, model.constraints.size1_out(0)), np.nan)

        def solve(idx: np.ndarray, starts: np.ndarray, near: bool) -> tuple[np.ndarray, np.ndarray]:
            w, _lam, F, g, H, Jr = tools.batched.solve_kkt(starts, c[idx], spec.objective)
            last_w[idx], last_g[idx] = w, g
            ok = (np.max(np.abs(F[:, 5:]), axis=1) <= 1e-13) & (np.max(np.abs(F[:, :5]), axis=1) <= 1e-11)
            ok &= inside(w, g, strict=True) & _strict_minimum(H, Jr)
            return w, ok

    seeds = np.array([[a, d, ad, SEED_T0, e] for a, d, ad, e in SEEDS])[:, free]
    W, done = continuation(solve, seeds, coords)
    W5 = five(W, slice(None))
    status = np.full(n, TrimStatus.CONVERGED, dtype=object)
    reason = np.full(n, "trimmed", dtype=object)
    method = np.full(n, "batched newton" if square else f"batched kkt ({spec.objective})", dtype=object)
    if not square:
        # rounds: the points an active-set trim settles are neighbours of the next round
        held = np.full(n, -1)
        for first in (True, *(False,) * (ACTIVE_ROUNDS - 1)):
            left = np.flatnonzero(~done)
            if left.size == 0:
                break
            w_a, ok_a, k_a = _active_set(spec, tools, c, coords, done, W5, last_w, last_g, held, seeds, first)
            if not np.any(ok_a):
                break
            W5[left[ok_a]] = w_a[ok_a]
            done[left[ok_a]] = True
            held[left[ok_a]] = k_a[ok_a]
        names = inequality_names(model)
        method[held >= 0] = [f"batched kkt ({spec.objective}, {names[k]} active)" for k in held[held >= 0]]
    failed_residual: dict[int, float] = {}
    failed_margins: dict[int, dict[str, float]] = {}
    if spec.diagnosis == "quick":
        left = np.flatnonzero(~done)
        status[left] = TrimStatus.UNTRIMMED
        reason[left] = ("the batched Newton path found no valid trim from its starts and converged neighbours "
                        "(quick classification, no IPOPT; diagnosis 'full' gives the physical reason)")
        method[left] = "batched (quick)"
    fallback = np.flatnonzero(~done)
    if spec.diagnosis == "full" and fallback.size:
        settled, fallback = _batched_feasibility(spec, tools, cols, c, coords, fallback)
        for i, (rnorm, margins, st, msg, how) in settled.items():
            status[i], reason[i], method[i] = st, msg, how
            failed_residual[i] = rnorm
            failed_margins[i] = margins
    for i in (fallback.tolist() if spec.diagnosis == "full" else []):
        tp = _single_point(spec, tools, cols, k, i)
        method[i] = "single-point trim (" + tp.method + ")"
        if tp.converged:
            W5[i] = [tp.alpha, tp.delta, tp.A_D, tp.T0, tp.eta]
            done[i] = True
        else:
            status[i], reason[i] = tp.status, tp.reason
            failed_residual[i] = tp.residual_norm
            failed_margins[i] = dict(tp.margins)
    out = _blank(n, model)
    ok = np.flatnonzero(done)
    if ok.size:
        X, _ = _state({k_: v[ok] for k_, v in cols.items()}, W5[ok, 0], W5[ok, 4])
        U = W5[ok, 1:4]
        rep = _report(tools, X, U, k[ok], V_target[ok], cols["flight_path"][ok])
        residual, g_ok, bounds_ok = rep.pop("_residual"), rep.pop("_g"), rep.pop("_bounds")
        verified = judge(model, residual, g_ok, bounds_ok, (fixed,) if fixed else ())  # type: ignore[arg-type]
        for key, v in rep.items():
            out[key][ok] = v
        bad = ok[~verified]
        status[bad] = TrimStatus.NOT_CONVERGED
        reason[bad] = "the solution failed its verification from f (residual or validity margins)"
    for j, r in failed_residual.items():
        out["residual"][j] = r
        for name, value in failed_margins[j].items():
            out[f"margin_{name}"][j] = value
    out["status"], out["reason"], out["method"] = status, reason, method
    return out


#: How many inequalities are tried as the active one at a point, at most; rounds of it.
ACTIVE_CANDIDATES = 3
ACTIVE_ROUNDS = 3


def _active_set(spec: SweepSpec, tools: VehicleTools, c: np.ndarray, coords: np.ndarray, done: np.ndarray,
                W5: np.ndarray, last_w: np.ndarray, last_g: np.ndarray, held: np.ndarray, seeds: np.ndarray,
                first: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The objective's trims with one inequality active at the points not yet accepted
    (``~done``; :func:`hsv_casadi.sweep.batched.active_function`).

    The inequalities tried at a point, in turn (at most ``ACTIVE_CANDIDATES``): the one its last
    KKT iterate violates most, the one its nearest accepted neighbour holds active (``held``,
    an index of :func:`~hsv_casadi.sweep.batched.inequality_names`, or -1) or else is closest
    to, then the iterate's next; after the ``first`` round only the neighbour's. Each is held
    at zero from that neighbour's trim (else the iterate), the seeds and converged neighbours;
    a point is accepted where the conditions hold (scaled residual <= 1e-11), every inequality
    holds (scaled, >= -1e-9) and the multiplier of the held one is positive (a strict local
    minimum). Returns, for the points ``~done`` in order, (w (., 5), accepted, the held
    inequality's index)."""
    from scipy.spatial import cKDTree

    model = tools.model
    left, src = np.flatnonzero(~done), np.flatnonzero(done)
    names = np.array(inequality_names(model), dtype=object)
    rows, g_scale = trim_rows(model)
    lo = np.array([model.bounds[nm][0] for nm in UNKNOWNS])
    hi = np.array([model.bounds[nm][1] for nm in UNKNOWNS])
    s = np.array([model.variable_scales[nm] for nm in UNKNOWNS])

    def scaled(w: np.ndarray, g: np.ndarray) -> np.ndarray:
        dist = np.stack([(w - lo) / s, (hi - w) / s], axis=2).reshape(len(w), -1)
        G = np.column_stack([g[:, rows] / g_scale, dist])
        return np.where(np.isfinite(G), G, np.inf)

    own = np.argsort(scaled(last_w[left], last_g[left]), axis=1, kind="stable")
    own_ok = np.all(np.isfinite(last_w[left]), axis=1)
    start = last_w[left].copy()
    near_k = np.full(len(left), -1)  # held at the nearest accepted point, or closest to active there
    if src.size:
        nb = src[cKDTree(coords[src]).query(coords[left])[1]]
        near_k = np.where(held[nb] >= 0, held[nb], np.argmin(scaled(W5[nb], last_g[nb]), axis=1))
        start = W5[nb]
    candidates = []
    for j in range(len(left)):
        mine = own_ok[j] and first
        order = ([own[j, 0]] if mine else []) + ([near_k[j]] if near_k[j] >= 0 else []) + \
            ([own[j, 1]] if mine else [])
        candidates.append(list(dict.fromkeys(int(k) for k in order))[:ACTIVE_CANDIDATES])
    W = np.full((len(left), 5), np.nan)
    ok = np.zeros(len(left), dtype=bool)
    k_held = np.full(len(left), -1)
    for rank in range(ACTIVE_CANDIDATES):
        todo = np.array([j for j in range(len(left)) if not ok[j] and len(candidates[j]) > rank], dtype=int)
        if todo.size == 0:
            break
        k = np.array([candidates[j][rank] for j in todo])
        e = np.zeros((todo.size, len(names)))
        e[np.arange(todo.size), k] = 1.0
        ct = c[left[todo]]

        def solve(idx: np.ndarray, starts: np.ndarray, near: bool) -> tuple[np.ndarray, np.ndarray]:
            w, r, g, mu = tools.batched.solve_active(starts, ct[idx], e[idx], near, spec.objective)  # noqa: B023
            good = np.all(np.isfinite(w), axis=1) & np.all(np.isfinite(g), axis=1) & np.isfinite(mu.ravel())
            return w, good & (np.max(np.abs(r), axis=1) <= 1e-11) & np.all(g >= -1e-9, axis=1) & (mu.ravel() > 1e-12)

        w, got = continuation(solve, seeds, coords[left[todo]], start=start[todo])
        W[todo[got]] = w[got]
        ok[todo[got]] = True
        k_held[todo[got]] = k[got]
    return W, ok, k_held


def _batched_feasibility(spec: SweepSpec, tools: VehicleTools, cols: dict[str, np.ndarray], c: np.ndarray,
                         coords: np.ndarray, left: np.ndarray) -> tuple[dict[int, Any], np.ndarray]:
    """The feasibility phase of the points ``left`` in one batch (:mod:`hsv_casadi.sweep.feasibility`)
    with continuation from converged neighbours, then their status and reason from the single
    trim's own classification.

    Returns ({point: (residual norm, margins, status, reason, method)}, the points left for
    ``hsv.trim``). Where the interior-point run does not converge or its point is not valid, the
    validity check (:func:`_no_valid`) settles the points at which no valid point exists; left
    are the others of those, and the points whose residual is <= 1e-6 (the single trim would run
    IPOPT again from there and may trim) or whose diagnosis names no physics (``not-converged``).
    """

    model, feas = tools.model, tools.feasibility
    fixed = spec.fixed
    if fixed not in FEASIBILITY_FORMS:
        return {}, left
    cl = c[left]
    names = unknowns(fixed)

    def solve(idx: np.ndarray, starts: np.ndarray, near: bool) -> tuple[np.ndarray, np.ndarray]:
        w, _r, g, _lam, kkt, compl = feas.solve(starts, cl[idx], fixed, near, spec.objective)
        return w, converged(g, kkt, compl)

    seeds = np.array([[a, d, ad, SEED_T0, e, 0.0] for a, d, ad, e in SEEDS])[
        :, [(*UNKNOWNS, "eta_dot").index(nm) for nm in names]]
    Wf, ok = continuation(solve, seeds, coords[left])
    idx = np.flatnonzero(ok)
    settled: dict[int, Any] = {}
    if idx.size:
        pts = left[idx]
        Wk = Wf[idx]
        val = {nm: Wk[:, j] for j, nm in enumerate(names)}
        if fixed is not None:
            val[fixed] = c[pts, 3]
        X, _V = _state({k_: v[pts] for k_, v in cols.items()}, val["alpha"], val["eta"])
        X[:, 6] = val["eta_dot"]
        W10 = np.column_stack([X, val["delta"], val["A_D"], val["T0"]])
        conds, specs, P = _point_problems(spec, tools, cols, c, pts)
        for j, (rnorm, margins, valid, st, msg) in enumerate(
                classify_points(model, tools.trimmer.fns, feas, conds, specs, W10, P)):
            if valid and rnorm > 1e-6 and st not in (TrimStatus.CONVERGED, TrimStatus.NOT_CONVERGED):
                settled[int(pts[j])] = (rnorm, margins, st, msg, "batched feasibility")
    rest = np.array([i for i in left.tolist() if i not in settled], dtype=int)
    settled.update(_no_valid(spec, tools, cols, c, rest))
    rest = np.array([i for i in rest.tolist() if i not in settled], dtype=int)
    return settled, rest


def _no_valid(spec: SweepSpec, tools: VehicleTools, cols: dict[str, np.ndarray], c: np.ndarray,
              pts: np.ndarray) -> dict[int, Any]:
    """The validity check (:mod:`hsv_casadi.trim.validity`, the one ``hsv.trim`` runs where its
    feasibility point violates a limit) at the points ``pts`` in one batch: where it proves that
    no valid point exists, the point closest to validity and hsv.trim's status and reason."""
    from hsv_casadi.trim.validity import STAGES, decide, names_of, no_valid_reason, none_valid, stage_flags

    square = spec.fixed == "T0"
    if pts.size == 0 or not square:  # as hsv.trim: only with T0 fixed
        return {}
    model, feas = tools.model, tools.feasibility
    _X, V = _state({k_: v[pts] for k_, v in cols.items()}, np.zeros(pts.size), np.zeros(pts.size))
    last = len(STAGES) - 1

    def run(sel: np.ndarray, stage: int) -> list[np.ndarray]:
        flags = np.repeat(stage_flags(stage)[None, :], sel.size, axis=0)
        # (V, h, gamma, T0, flags, p...), as trim.validity.point_inputs
        return feas.check(np.column_stack([V[sel], c[pts[sel], 1:len(POINT_INPUTS)], flags,
                                           c[pts[sel], len(POINT_INPUTS):]]), square)

    full = run(np.arange(pts.size), last)
    cand = np.array([j for j in range(pts.size) if none_valid(tuple(o[j] for o in full))], dtype=int)
    if cand.size == 0:
        return {}
    stages = [run(cand, k) for k in range(last)]
    found = {}
    for jj, j in enumerate(cand.tolist()):
        runs = [tuple(o[jj] for o in st) for st in stages] + [tuple(o[j] for o in full)]
        answer = decide(runs)
        if answer is not None:
            found[int(pts[j])] = answer
    if not found:
        return {}
    idx = np.array(sorted(found), dtype=int)
    val = {nm: np.array([found[i].w[k] for i in idx]) for k, nm in enumerate(names_of(square))}
    val["T0"] = c[idx, 3]
    X, _V = _state({k_: v[idx] for k_, v in cols.items()}, val["alpha"], val["eta"])
    W10 = np.column_stack([X, val["delta"], val["A_D"], val["T0"]])
    conds, specs, P = _point_problems(spec, tools, cols, c, idx)
    settled: dict[int, Any] = {}
    for j, (rnorm, margins, _valid, _st, _msg) in enumerate(
            classify_points(model, tools.trimmer.fns, feas, conds, specs, W10, P)):
        i = int(idx[j])
        st, msg = no_valid_reason(model.vehicle, conds[j], specs[j], square, found[i])
        settled[i] = (rnorm, margins, st, msg, "batched validity check")
    return settled


def _point_problems(spec: SweepSpec, tools: VehicleTools, cols: dict[str, np.ndarray], c: np.ndarray,
                    points: np.ndarray) -> tuple[list[FlightCondition], list[Any], np.ndarray]:
    """The single trim's flight condition, specification and NLP parameter vector at each of
    ``points`` (the Trimmer's own :meth:`~hsv_casadi.trim.solve.Trimmer.parameters`), so that its
    classification judges a batched point exactly as it judges its own."""
    conds, specs, P = [], [], []
    for i in points:
        cond, tspec = _point_spec(spec, tools, cols, c, int(i))
        conds.append(cond)
        specs.append(tspec)
        P.append(tools.trimmer.parameters(cond, tspec, tuple(c[i, len(POINT_INPUTS):])))
    return conds, specs, np.array(P)


def _strict_minimum(H: np.ndarray, Jr: np.ndarray) -> np.ndarray:
    """The Hessian of the Lagrangian positive definite on the null space of the condition Jacobian."""
    n = len(H)
    if n == 0:
        return np.zeros(0, dtype=bool)
    Hm = H.reshape(n, 5, 5)
    Jm = Jr.reshape(n, 4, 5)
    ok = np.all(np.isfinite(Hm.reshape(n, -1)), axis=1) & np.all(np.isfinite(Jm.reshape(n, -1)), axis=1)
    res = np.zeros(n, dtype=bool)
    if np.any(ok):
        _u, sv, vt = np.linalg.svd(Jm[ok])
        full_rank = sv[:, -1] > 1e-12 * sv[:, 0]
        z = vt[:, -1, :]  # the one null direction of a rank-4 4x5 Jacobian
        curvature = np.einsum("ni,nij,nj->n", z, Hm[ok], z)
        res[ok] = full_rank & (curvature > 0)
    return res


def _inputs(spec: SweepSpec, cols: dict[str, np.ndarray], k: np.ndarray) -> np.ndarray:
    """The batched Functions' per-point inputs c = (Mach, h, gamma, the fixed value, p...)
    (:data:`hsv_casadi.sweep.batched.POINT_INPUTS`)."""
    fixed = cols[spec.fixed] if spec.fixed is not None else np.zeros(len(k))
    return np.column_stack([cols["mach"], cols["altitude"], cols["flight_path"], fixed, k])


def _point_spec(spec: SweepSpec, tools: VehicleTools, cols: dict[str, np.ndarray], c: np.ndarray,
                i: int) -> tuple[FlightCondition, Any]:
    """The single trim's flight condition and specification at point i: level or climbing
    flight with the sweep's fixed unknown at its value there, or the sweep's objective."""
    from hsv_casadi.trim.spec import steady_spec

    cond = FlightCondition.from_mach_altitude(float(cols["mach"][i]), float(cols["altitude"][i]))
    fixed = spec.fixed
    fix = {fixed: float(c[i, 3])} if fixed is not None else {}
    tspec = steady_spec(tools.model.vehicle, cond, flight_path=float(cols["flight_path"][i]), fix=fix,
                        objective=None if fixed is not None else spec.objective)
    return cond, tspec


def _single_point(spec: SweepSpec, tools: VehicleTools, cols: dict[str, np.ndarray], k: np.ndarray, i: int) -> Any:
    """``hsv.trim`` at point i: IPOPT and the full diagnosis (the point the batched path left)."""
    cond, tspec = _point_spec(spec, tools, cols, _inputs(spec, cols, k), i)
    return tools.trimmer.trim(cond, tspec, force_scales=tuple(float(v) for v in k[i]))


__all__ = ["MODES", "WorkerContext", "context", "solve_chunk"]
