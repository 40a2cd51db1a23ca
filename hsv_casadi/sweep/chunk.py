"""One chunk of a sweep: its points solved (trim) or evaluated (fixed), as arrays.

:func:`solve_chunk` turns a chunk of flat grid indices into plain dicts of numpy arrays, with
the worker's tools (:mod:`hsv_casadi.sweep.context`). A trim chunk runs in four steps, each
returning a named result: the batched solve (:func:`batched_solve`: Newton with continuation),
for an objective the active-set rounds (:func:`hsv_casadi.sweep.active.active_rounds`), the
diagnosis of what is left (:func:`diagnose`: the batched feasibility phase and validity check
of :mod:`hsv_casadi.sweep.diagnosis`, ``hsv.trim`` for what they leave) and the report
(:func:`assemble`). A chunk's answer depends on the specification and the chunk only, never on
the worker or on the order chunks complete, so a run with one worker, two, or a Dask cluster,
and a resumed one, give the same result.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hsv_casadi.model.vehicle import VehicleModel
from hsv_casadi.names import FORCE_SCALES
from hsv_casadi.sweep import diagnosis
from hsv_casadi.sweep.active import ActiveSet, KKTIterates, active_rounds
from hsv_casadi.sweep.context import ChunkPoints, VehicleTools, WorkerContext, context
from hsv_casadi.sweep.continuation import continuation
from hsv_casadi.sweep.diagnosis import Failure
from hsv_casadi.sweep.evaluate import judge
from hsv_casadi.sweep.grid import P_PARAMETERS, VEHICLE_PARAMETERS, SweepSpec
from hsv_casadi.sweep.layout import UNKNOWN, UNKNOWN_CONTROLS
from hsv_casadi.sweep.report import blank, point_report, states_at
from hsv_casadi.threads import serialized
from hsv_casadi.trim import TrimPoint
from hsv_casadi.trim.batched import (
    KKT_CONDITION_TOLERANCE,
    KKT_STATIONARITY_TOLERANCE,
    SEED_T0,
    SEEDS,
    SQUARE_TOLERANCE,
    UNKNOWNS,
    free_unknowns,
    full_unknowns,
    inequality_names,
    strict_minimum,
    within_limits,
)
from hsv_casadi.trim.status import TrimStatus


@serialized
def solve_chunk(spec: SweepSpec, start: int, stop: int) -> dict[str, np.ndarray]:
    """The results of flat points [start, stop) of ``spec``'s grid (every point a status)."""
    index = np.arange(start, stop)
    cols = spec.columns(index)
    vehicle = spec.vehicle_at({k: cols[k][0] for k in VEHICLE_PARAMETERS if k in cols})
    tools = context().for_vehicle(vehicle)
    k = np.column_stack([cols[name] if name in cols else np.ones(len(index)) for name in P_PARAMETERS])
    P = model_p(tools.model, k)
    if spec.mode == "fixed":
        out = _fixed(tools, cols, P)
    else:
        points = ChunkPoints(spec, tools, cols, k, P, _inputs(spec, cols, P), spec.grid_coordinates(index))
        solved = batched_solve(points)
        active = active_rounds(points, solved.unknowns, solved.accepted, solved.last, solved.seeds) \
            if spec.fixed is None else ActiveSet(solved.unknowns, solved.accepted, np.full(points.n, -1))
        out = assemble(points, active, diagnose(points, active.accepted))
    out["index"] = index
    return out


def model_p(model: VehicleModel, k: np.ndarray) -> np.ndarray:
    """The model's p at each point (N, n_p): its vehicle's parameters (a swept one is the
    vehicle's, :meth:`SweepSpec.vehicle_at`) and the force scales k (N, 3) at the end."""
    P = np.tile(model.default_p(), (len(k), 1))
    P[:, P.shape[1] - k.shape[1]:] = k
    return P


def _inputs(spec: SweepSpec, cols: dict[str, np.ndarray], P: np.ndarray) -> np.ndarray:
    """The batched Functions' per-point inputs c = (Mach, h, gamma, the fixed value, p...)
    (:data:`hsv_casadi.sweep.layout.INPUT`)."""
    fixed = cols[spec.fixed] if spec.fixed is not None else np.zeros(len(P))
    return np.column_stack([cols["mach"], cols["altitude"], cols["flight_path"], fixed, P])


def _fixed(tools: VehicleTools, cols: dict[str, np.ndarray], P: np.ndarray) -> dict[str, np.ndarray]:
    """--mode fixed: A, B and the split derivatives at the given alpha, delta, A_D, T0, eta."""
    model = tools.model
    X, V = states_at(cols, cols["alpha"], cols["eta"])
    U = np.column_stack([cols["delta"], cols["A_D"], cols["T0"]])
    rep = point_report(model, tools.evaluator, X, U, P, V, cols["flight_path"])
    out = dict(rep.variables)
    names = model.constraint_names
    violated = rep.g < 0
    reasons = np.array([", ".join(n for n, v in zip(names, row, strict=True) if v) for row in violated],
                       dtype=object)
    valid = ~violated.any(axis=1)
    for key, v in out.items():  # an invalid point is a failed one: NaN numbers but its residual and margins
        if key != "residual" and not key.startswith("margin_") and v.dtype.kind in "fc":
            out[key] = np.where(valid.reshape((-1,) + (1,) * (v.ndim - 1)), v, np.nan)
    out["status"] = np.where(valid, TrimStatus.VALID, TrimStatus.INVALID).astype(object)
    out["reason"] = np.where(valid, "inside every validity limit",
                             np.array(["outside the validity limits: " + r for r in reasons], dtype=object))
    out["method"] = np.full(len(X), "evaluated", dtype=object)
    return out


# -- step 1: the batched solve -------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class BatchedSolve:
    """The batched Newton path's trims of a chunk: unknowns (N, 5) in UNKNOWNS order (NaN where
    none was accepted), accepted (N,), the continuation's seeds (in the order of the solved
    unknowns) and, for an objective, the last KKT iterate of every point (NaN for a square trim)."""

    unknowns: np.ndarray
    accepted: np.ndarray
    seeds: np.ndarray
    last: KKTIterates








@dataclass(frozen=True, eq=False)
class _SquareSolve:
    """The continuation's solve with one unknown fixed: accepted where the conditions hold
    (scaled residual <= SQUARE_TOLERANCE) within every limit (:func:`within_limits`)."""

    points: ChunkPoints

    def __call__(self, idx: np.ndarray, starts: np.ndarray, near: bool) -> tuple[np.ndarray, np.ndarray]:
        fixed = str(self.points.spec.fixed)
        w, r, g = self.points.tools.batched.solve_square(starts, self.points.c[idx], near, fixed)
        five = full_unknowns(w, fixed, self.points.fixed_value[idx])
        ok = np.max(np.abs(r), axis=1) <= SQUARE_TOLERANCE
        return w, ok & within_limits(self.points.model, five, g, fixed, strict=False)


@dataclass(frozen=True, eq=False)
class _KKTSolve:
    """The continuation's solve of an objective (KKT Newton): accepted where the KKT conditions
    hold, every inequality is inactive (:func:`within_limits`, strict) and the point is a strict
    minimum (:func:`strict_minimum`). Records every point's last iterate in ``last``."""

    points: ChunkPoints
    last: KKTIterates

    def __call__(self, idx: np.ndarray, starts: np.ndarray, near: bool) -> tuple[np.ndarray, np.ndarray]:
        w, _lam, F, g, H, Jr = self.points.tools.batched.solve_kkt(starts, self.points.c[idx],
                                                                   self.points.spec.objective)
        self.last.unknowns[idx], self.last.g[idx] = w, g
        n_w = len(UNKNOWNS)  # F: stationarity in the unknowns, then the conditions
        ok = np.max(np.abs(F[:, n_w:]), axis=1) <= KKT_CONDITION_TOLERANCE
        ok &= np.max(np.abs(F[:, :n_w]), axis=1) <= KKT_STATIONARITY_TOLERANCE
        return w, ok & within_limits(self.points.model, w, g, None, strict=True) & strict_minimum(H, Jr)


def batched_solve(points: ChunkPoints) -> BatchedSolve:
    """The batched Newton path with continuation (:func:`hsv_casadi.trim.batched.continuation`):
    the square Newton with one unknown fixed, else the KKT Newton of the objective."""
    fixed = points.spec.fixed
    free = [UNKNOWN[name] for name in free_unknowns(fixed)]
    seeds = np.array([[a, d, ad, SEED_T0, e] for a, d, ad, e in SEEDS])[:, free]
    last = KKTIterates(np.full((points.n, len(UNKNOWNS)), np.nan),
                       np.full((points.n, points.model.constraints.size1_out(0)), np.nan))
    solve = _SquareSolve(points) if fixed is not None else _KKTSolve(points, last)
    w, accepted = continuation(solve, seeds, points.coords)
    return BatchedSolve(full_unknowns(w, fixed, points.fixed_value), accepted, seeds, last)





# -- step 3: the diagnosis of the points left ------------------------------------------------------

#: The reason of a point that the quick classification leaves untrimmed.
QUICK_REASON = ("the batched Newton path found no valid trim from its starts and converged neighbours "
                "(quick classification, no IPOPT; diagnosis 'full' gives the physical reason)")


@dataclass(frozen=True, eq=False)
class Trimmed:
    """A point ``hsv.trim`` trimmed where the batched path did not: its unknowns (5,) in
    UNKNOWNS order and the method."""

    unknowns: np.ndarray
    method: str


@dataclass(frozen=True, eq=False)
class Diagnosis:
    """What became of the points the batched path left: each failure by point, and the points
    ``hsv.trim`` trimmed."""

    failures: dict[int, Failure]
    trimmed: dict[int, Trimmed]


def diagnose(points: ChunkPoints, accepted: np.ndarray) -> Diagnosis:
    """The points not ``accepted``: with the quick diagnosis each is ``untrimmed``; with the
    full one the batched feasibility phase and validity check settle what they can
    (:func:`hsv_casadi.sweep.diagnosis.batched_feasibility`) and ``hsv.trim`` the rest."""
    left = np.flatnonzero(~accepted)
    if points.spec.diagnosis == "quick":
        return Diagnosis({int(i): Failure(TrimStatus.UNTRIMMED, QUICK_REASON, "batched (quick)") for i in left}, {})
    failures: dict[int, Failure] = {}
    trimmed: dict[int, Trimmed] = {}
    if left.size:
        failures, left = diagnosis.batched_feasibility(points, left)
    for i in left.tolist():
        tp = _single_point(points, i)
        method = "single-point trim (" + tp.method + ")"
        if tp.converged:
            trimmed[i] = Trimmed(np.array([getattr(tp, name) for name in UNKNOWNS]), method)
        else:
            failures[i] = Failure(tp.status, tp.reason, method, tp.residual_norm, dict(tp.margins))
    return Diagnosis(failures, trimmed)


def _single_point(points: ChunkPoints, i: int) -> TrimPoint:
    """``hsv.trim`` at point i: IPOPT and the full diagnosis (the point the batched path left)."""
    cond, tspec = diagnosis.point_spec(points, i)
    params = {name: float(v) for name, v in zip(FORCE_SCALES, points.k[i], strict=True)}
    return points.tools.trimmer.trim(cond, tspec, params=params)


# -- step 4: the report --------------------------------------------------------------------------

#: The reason of a trim that fails its verification from f.
UNVERIFIED_REASON = "the solution failed its verification from f (residual or validity margins)"


def assemble(points: ChunkPoints, solved: ActiveSet, found: Diagnosis) -> dict[str, np.ndarray]:
    """The chunk's variables (:func:`hsv_casadi.sweep.report.point_report` at every trim, judged
    from f by :func:`hsv_casadi.sweep.evaluate.judge`) with every point's status, reason and method."""
    spec, model, n = points.spec, points.model, points.n
    fixed = spec.fixed
    W5, done = solved.unknowns.copy(), solved.accepted.copy()
    status = np.full(n, TrimStatus.CONVERGED, dtype=object)
    reason = np.full(n, "trimmed", dtype=object)
    method = np.full(n, "batched newton" if fixed is not None else f"batched kkt ({spec.objective})", dtype=object)
    names = inequality_names(model)
    held = np.flatnonzero(solved.held >= 0)
    method[held] = [f"batched kkt ({spec.objective}, {names[k]} active)" for k in solved.held[held]]
    for i, trim in found.trimmed.items():
        W5[i], done[i], method[i] = trim.unknowns, True, trim.method
    for i, failure in found.failures.items():
        status[i], reason[i], method[i] = failure.status, failure.reason, failure.method
    out = blank(n, model)
    ok = np.flatnonzero(done)
    if ok.size:
        X, V_target = states_at(points.columns_at(ok), W5[ok, UNKNOWN["alpha"]], W5[ok, UNKNOWN["eta"]])
        U = W5[ok][:, UNKNOWN_CONTROLS]
        rep = point_report(model, points.tools.evaluator, X, U, points.p[ok], V_target, points.cols["flight_path"][ok])
        verified = judge(model, rep.residual, rep.g, rep.bounds, (fixed,) if fixed else ())
        for key, v in rep.variables.items():
            out[key][ok] = v
        bad = ok[~verified]
        status[bad] = TrimStatus.NOT_CONVERGED
        reason[bad] = UNVERIFIED_REASON
    for j, failure in found.failures.items():
        out["residual"][j] = failure.residual_norm
        for name, value in failure.margins.items():
            out[f"margin_{name}"][j] = value
    out["status"], out["reason"], out["method"] = status, reason, method
    return out


__all__ = ["BatchedSolve", "Diagnosis", "Trimmed", "WorkerContext", "assemble", "batched_solve",
           "context", "diagnose", "solve_chunk"]
