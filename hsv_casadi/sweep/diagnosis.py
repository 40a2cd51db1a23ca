"""Why the points a chunk's batched trims leave fail: the batched feasibility phase and the
validity check, each with the single trim's own classification (docs/sweep.md).

:func:`batched_feasibility` runs the feasibility phase (:mod:`hsv_casadi.sweep.feasibility`) of
the points in one batch with continuation from converged neighbours, then classifies them as
``hsv.trim`` does; :func:`no_valid` runs the validity check (:mod:`hsv_casadi.trim.validity`)
where that phase ends outside a limit. What neither settles is left for ``hsv.trim``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from hsv_casadi.flight import FlightCondition
from hsv_casadi.sweep.context import ChunkPoints
from hsv_casadi.sweep.continuation import continuation
from hsv_casadi.sweep.feasibility import classify_points, converged, unknowns
from hsv_casadi.sweep.layout import INPUT, INPUT_P, STATE
from hsv_casadi.sweep.report import states_at
from hsv_casadi.trim.batched import SEED_T0, SEEDS, UNKNOWNS
from hsv_casadi.trim.spec import TrimSpec, steady_spec
from hsv_casadi.trim.status import TrimStatus
from hsv_casadi.trim.validity import STAGES, decide, names_of, no_valid_reason, none_valid, stage_flags

#: The fixed unknowns (None: an objective) whose failed points the batched feasibility phase
#: classifies, where its point is IPOPT's. With eta fixed it may stop at a worse local
#: least-squares optimum than IPOPT's (docs/sweep.md, the diagnosis), so those failures go to
#: ``hsv.trim``.
FEASIBILITY_FORMS = (None, "T0", "A_D", "delta", "alpha")


@dataclass(frozen=True)
class Failure:
    """A point with no trim: its status, reason and the path that settled it, with the
    residual norm and margins of the point that path ended at (NaN and none where it has none)."""

    status: TrimStatus
    reason: str
    method: str
    residual_norm: float = float("nan")
    margins: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class _FeasibilitySolve:
    """The continuation's solve of the feasibility phase at the points ``c`` (their inputs)."""

    points: ChunkPoints
    c: np.ndarray

    def __call__(self, idx: np.ndarray, starts: np.ndarray, near: bool) -> tuple[np.ndarray, np.ndarray]:
        spec = self.points.spec
        w, _r, g, _lam, kkt, compl = self.points.tools.feasibility.solve(starts, self.c[idx], spec.fixed, near,
                                                                        spec.objective)
        return w, converged(g, kkt, compl)


def batched_feasibility(points: ChunkPoints, left: np.ndarray) -> tuple[dict[int, Failure], np.ndarray]:
    """The feasibility phase of the points ``left`` in one batch with continuation from
    converged neighbours, then their status and reason from the single trim's own classification.

    Returns ({point: its failure}, the points left for ``hsv.trim``). Where the interior-point
    run does not converge or its point is not valid, the validity check (:func:`no_valid`)
    settles the points at which no valid point exists; left are the others of those, and the
    points whose residual is <= 1e-6 (the single trim would run IPOPT again from there and may
    trim) or whose diagnosis names no physics (``not-converged``).
    """
    spec, tools = points.spec, points.tools
    fixed = spec.fixed
    if fixed not in FEASIBILITY_FORMS:
        return {}, left
    names = unknowns(fixed)
    seeds = np.array([[a, d, ad, SEED_T0, e, 0.0] for a, d, ad, e in SEEDS])[
        :, [(*UNKNOWNS, "eta_dot").index(nm) for nm in names]]
    Wf, ok = continuation(_FeasibilitySolve(points, points.c[left]), seeds, points.coords[left])
    idx = np.flatnonzero(ok)
    settled: dict[int, Failure] = {}
    if idx.size:
        pts = left[idx]
        val = {nm: Wf[idx, j] for j, nm in enumerate(names)}
        if fixed is not None:
            val[fixed] = points.fixed_value[pts]
        X, _V = states_at(points.columns_at(pts), val["alpha"], val["eta"])
        X[:, STATE["eta_dot"]] = val["eta_dot"]
        W10 = np.column_stack([X, val["delta"], val["A_D"], val["T0"]])
        conds, specs, P = point_problems(points, pts)
        for j, (rnorm, margins, valid, st, msg) in enumerate(
                classify_points(points.model, tools.trimmer.fns, tools.feasibility, conds, specs, W10, P)):
            if valid and rnorm > 1e-6 and st not in (TrimStatus.CONVERGED, TrimStatus.NOT_CONVERGED):
                settled[int(pts[j])] = Failure(st, msg, "batched feasibility", rnorm, margins)
    rest = np.array([i for i in left.tolist() if i not in settled], dtype=int)
    settled.update(no_valid(points, rest))
    rest = np.array([i for i in rest.tolist() if i not in settled], dtype=int)
    return settled, rest


def no_valid(points: ChunkPoints, pts: np.ndarray) -> dict[int, Failure]:
    """The validity check (:mod:`hsv_casadi.trim.validity`, the one ``hsv.trim`` runs where its
    feasibility point violates a limit) at the points ``pts`` in one batch: where it proves that
    no valid point exists, the point closest to validity and hsv.trim's status and reason."""
    square = points.spec.fixed == "T0"
    if pts.size == 0 or not square:  # as hsv.trim: only with T0 fixed
        return {}
    model, tools, c = points.model, points.tools, points.c
    _X, V = states_at(points.columns_at(pts), np.zeros(pts.size), np.zeros(pts.size))
    last = len(STAGES) - 1
    condition_inputs = [INPUT["h"], INPUT["gamma"], INPUT["fixed"]]

    def run(sel: np.ndarray, stage: int) -> list[np.ndarray]:
        flags = np.repeat(stage_flags(stage)[None, :], sel.size, axis=0)
        # (V, h, gamma, T0, flags, p...), as trim.validity.point_inputs
        return tools.feasibility.check(np.column_stack([V[sel], c[pts[sel]][:, condition_inputs], flags,
                                                        c[pts[sel], INPUT_P]]), square)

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
    val["T0"] = points.fixed_value[idx]
    X, _V = states_at(points.columns_at(idx), val["alpha"], val["eta"])
    W10 = np.column_stack([X, val["delta"], val["A_D"], val["T0"]])
    conds, specs, P = point_problems(points, idx)
    settled: dict[int, Failure] = {}
    for j, (rnorm, margins, _valid, _st, _msg) in enumerate(
            classify_points(model, tools.trimmer.fns, tools.feasibility, conds, specs, W10, P)):
        i = int(idx[j])
        st, msg = no_valid_reason(model.vehicle, conds[j], specs[j], square, found[i])
        settled[i] = Failure(st, msg, "batched validity check", rnorm, margins)
    return settled


def point_problems(points: ChunkPoints, idx: np.ndarray) -> tuple[list[FlightCondition], list[TrimSpec], np.ndarray]:
    """The single trim's flight condition, specification and NLP parameter vector at each of the
    points ``idx`` (the Trimmer's own :meth:`~hsv_casadi.trim.solve.Trimmer.parameters`), so that
    its classification judges a batched point exactly as it judges its own."""
    conds, specs, P = [], [], []
    for i in idx:
        cond, tspec = point_spec(points, int(i))
        conds.append(cond)
        specs.append(tspec)
        P.append(points.tools.trimmer.parameters(cond, tspec, p=points.c[i, INPUT_P]))
    return conds, specs, np.array(P)


def point_spec(points: ChunkPoints, i: int) -> tuple[FlightCondition, TrimSpec]:
    """The single trim's flight condition and specification at point i: level or climbing
    flight with the sweep's fixed unknown at its value there, or the sweep's objective."""
    spec, cols = points.spec, points.cols
    cond = FlightCondition.from_mach_altitude(float(cols["mach"][i]), float(cols["altitude"][i]))
    fixed = spec.fixed
    fix = {fixed: float(points.fixed_value[i])} if fixed is not None else {}
    tspec = steady_spec(points.model.vehicle, cond, flight_path=float(cols["flight_path"][i]), fix=fix,
                        objective=None if fixed is not None else spec.objective)
    return cond, tspec


__all__ = ["FEASIBILITY_FORMS", "Failure", "batched_feasibility", "no_valid", "point_problems", "point_spec"]
