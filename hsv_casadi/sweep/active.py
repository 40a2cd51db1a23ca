"""Active-set rounds of an objective's batched trims: one inequality held active.

Where the KKT Newton of an objective (:func:`hsv_casadi.trim.batched.kkt_function`) does not
settle a point, its optimum may lie on an inequality (a validity limit or a bound). The rounds
hold one inequality active at a time (:func:`hsv_casadi.trim.batched.active_function`), and
the points one round settles are the neighbours the next continues from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from hsv_casadi.model.vehicle import VehicleModel
from hsv_casadi.sweep.context import ChunkPoints
from hsv_casadi.sweep.continuation import continuation
from hsv_casadi.trim.batched import UNKNOWNS, inequality_names
from hsv_casadi.trim.nlp import trim_rows

#: How many inequalities are tried as the active one at a point, at most; rounds of it.
ACTIVE_CANDIDATES = 3
ACTIVE_ROUNDS = 3


@dataclass(frozen=True, eq=False)
class KKTIterates:
    """The last KKT iterate of every point of a chunk (unknowns (N, 5) and their validity
    margins g (N, n_g)): where it is not accepted, the inequality it violates most is the
    first to hold active."""

    unknowns: np.ndarray
    g: np.ndarray


@dataclass(frozen=True, eq=False)
class ActiveSet:
    """The trims after the active-set rounds: unknowns (N, 5) in UNKNOWNS order (NaN where none
    was accepted), accepted (N,), and the index of the inequality held active at each point
    (:func:`~hsv_casadi.trim.batched.inequality_names`; -1 where none is)."""

    unknowns: np.ndarray
    accepted: np.ndarray
    held: np.ndarray


@dataclass(frozen=True, eq=False)
class _ActiveSolve:
    """The continuation's solve of the points ``todo`` of a round, each with its inequality
    ``e`` (one-hot) active: accepted where the conditions hold (scaled residual <= 1e-11), every
    inequality holds (scaled, >= -1e-9) and its multiplier is positive."""

    points: ChunkPoints
    c: np.ndarray
    e: np.ndarray

    def __call__(self, idx: np.ndarray, starts: np.ndarray, near: bool) -> tuple[np.ndarray, np.ndarray]:
        w, r, g, mu = self.points.tools.batched.solve_active(starts, self.c[idx], self.e[idx], near,
                                                              self.points.spec.objective)
        mu = mu.ravel()
        good = np.all(np.isfinite(w), axis=1) & np.all(np.isfinite(g), axis=1) & np.isfinite(mu)
        return w, good & (np.max(np.abs(r), axis=1) <= 1e-11) & np.all(g >= -1e-9, axis=1) & (mu > 1e-12)


def scaled_inequalities(model: VehicleModel, w: np.ndarray, g: np.ndarray) -> np.ndarray:
    """The inequalities of an objective trim at unknowns w (N, 5) with validity margins g, in the
    order of :func:`~hsv_casadi.trim.batched.inequality_names`, scaled as the NLP's (validity
    rows over their scales, bound distances over the variables' scales); inf where not finite."""
    rows, g_scale = trim_rows(model)
    lo = np.array([model.bounds[nm][0] for nm in UNKNOWNS])
    hi = np.array([model.bounds[nm][1] for nm in UNKNOWNS])
    s = np.array([model.variable_scales[nm] for nm in UNKNOWNS])
    dist = np.stack([(w - lo) / s, (hi - w) / s], axis=2).reshape(len(w), -1)
    G = np.column_stack([g[:, rows] / g_scale, dist])
    return np.where(np.isfinite(G), G, np.inf)


def active_rounds(points: ChunkPoints, unknowns: np.ndarray, accepted: np.ndarray, last: KKTIterates,
                  seeds: np.ndarray) -> ActiveSet:
    """Up to ``ACTIVE_ROUNDS`` rounds of :func:`active_round` at the points not ``accepted``;
    the rounds stop when one settles no point."""
    W5, done = unknowns.copy(), accepted.copy()
    held = np.full(points.n, -1)
    for first in (True, *(False,) * (ACTIVE_ROUNDS - 1)):
        left = np.flatnonzero(~done)
        if left.size == 0:
            break
        got = active_round(points, ActiveSet(W5, done, held), last, seeds, first)
        ok = got.accepted
        if not np.any(ok):
            break
        W5[left[ok]] = got.unknowns[ok]
        done[left[ok]] = True
        held[left[ok]] = got.held[ok]
    return ActiveSet(W5, done, held)


def active_round(points: ChunkPoints, current: ActiveSet, last: KKTIterates, seeds: np.ndarray,
                 first: bool = True) -> ActiveSet:
    """The objective's trims with one inequality active at the points not yet accepted
    (``~current.accepted``; :func:`hsv_casadi.trim.batched.active_function`).

    The inequalities tried at a point, in turn (at most ``ACTIVE_CANDIDATES``): the one its last
    KKT iterate violates most, the one its nearest accepted neighbour holds active
    (``current.held``) or else is closest to, then the iterate's next; after the ``first`` round
    only the neighbour's. Each is held at zero from that neighbour's trim (else the iterate), the
    seeds and converged neighbours (:class:`_ActiveSolve` says when a point is accepted).
    Returns, for the points not yet accepted in order, their unknowns, whether accepted and
    the held inequality's index."""
    model = points.model
    left, src = np.flatnonzero(~current.accepted), np.flatnonzero(current.accepted)
    names = inequality_names(model)
    own = np.argsort(scaled_inequalities(model, last.unknowns[left], last.g[left]), axis=1, kind="stable")
    own_ok = np.all(np.isfinite(last.unknowns[left]), axis=1)
    start = last.unknowns[left].copy()
    near_k = np.full(len(left), -1)  # held at the nearest accepted point, or closest to active there
    if src.size:
        nb = src[cKDTree(points.coords[src]).query(points.coords[left])[1]]
        near_k = np.where(current.held[nb] >= 0, current.held[nb],
                          np.argmin(scaled_inequalities(model, current.unknowns[nb], last.g[nb]), axis=1))
        start = current.unknowns[nb]
    candidates = []
    for j in range(len(left)):
        mine = own_ok[j] and first
        order = ([own[j, 0]] if mine else []) + ([near_k[j]] if near_k[j] >= 0 else []) + \
            ([own[j, 1]] if mine else [])
        candidates.append(list(dict.fromkeys(int(k) for k in order))[:ACTIVE_CANDIDATES])
    W = np.full((len(left), len(UNKNOWNS)), np.nan)
    ok = np.zeros(len(left), dtype=bool)
    k_held = np.full(len(left), -1)
    for rank in range(ACTIVE_CANDIDATES):
        todo = np.array([j for j in range(len(left)) if not ok[j] and len(candidates[j]) > rank], dtype=int)
        if todo.size == 0:
            break
        k = np.array([candidates[j][rank] for j in todo])
        e = np.zeros((todo.size, len(names)))
        e[np.arange(todo.size), k] = 1.0
        solve = _ActiveSolve(points, points.c[left[todo]], e)
        w, got = continuation(solve, seeds, points.coords[left[todo]], start=start[todo])
        W[todo[got]] = w[got]
        ok[todo[got]] = True
        k_held[todo[got]] = k[got]
    return ActiveSet(W, ok, k_held)


__all__ = ["ACTIVE_CANDIDATES", "ACTIVE_ROUNDS", "ActiveSet", "KKTIterates", "active_round", "active_rounds",
           "scaled_inequalities"]
