"""Continuation over a chunk of the grid: every point solved from a few seeds, then from its
nearest converged neighbour, repeated while points are gained (the batched trims of
:mod:`hsv_casadi.trim.batched` do the solving)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

#: Continuation passes from the nearest converged neighbour, at most.
MAX_PASSES = 12


#: A continuation's solve: (points, their starts, whether the starts are converged neighbours)
#: -> (the unknowns there, accepted).
Solve = Callable[[np.ndarray, np.ndarray, bool], tuple[np.ndarray, np.ndarray]]


def continuation(solve: Solve, seeds: np.ndarray, coords: np.ndarray,
                 start: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Solve every point: from each seed in turn, then from the nearest converged neighbour
    (normalised grid coordinates), repeated while points are gained.

    ``solve(idx, starts, near) -> (w, accepted)`` solves the points ``idx`` from ``starts``
    (``near``: the starts are converged neighbours). A later seed is tried only while no point
    has converged (continuation from a converged neighbour is closer than any seed). ``start``
    (N, k), where finite, is each point's own first start, tried before the seeds.
    Returns (w (N, k), accepted (N,)); w is NaN where nothing was accepted.
    """
    n = len(coords)
    k = seeds.shape[1]
    W = np.full((n, k), np.nan)
    done = np.zeros(n, dtype=bool)
    last_source = np.full(n, -1)

    def spread() -> None:
        for _ in range(MAX_PASSES):
            todo = np.flatnonzero(~done)
            src = np.flatnonzero(done)
            if todo.size == 0 or src.size == 0:
                break
            nearest = src[cKDTree(coords[src]).query(coords[todo])[1]]
            fresh = nearest != last_source[todo]
            if not np.any(fresh):
                break
            todo, nearest = todo[fresh], nearest[fresh]
            last_source[todo] = nearest
            w, ok = solve(todo, W[nearest], True)
            if not np.any(ok):
                continue
            W[todo[ok]] = w[ok]
            done[todo[ok]] = True

    if start is not None:
        todo = np.flatnonzero(np.all(np.isfinite(start), axis=1))
        if todo.size:
            w, ok = solve(todo, start[todo], False)
            W[todo[ok]] = w[ok]
            done[todo[ok]] = True
            spread()
    for seed in seeds:
        todo = np.flatnonzero(~done)
        if todo.size == 0 or np.any(done):
            break
        w, ok = solve(todo, np.repeat(seed[None, :], todo.size, axis=0), False)
        W[todo[ok]] = w[ok]
        done[todo[ok]] = True
        spread()
    return W, done


__all__ = ["MAX_PASSES", "Solve", "continuation"]
