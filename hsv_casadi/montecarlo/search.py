"""The worst plant in the uncertain box: a derivative-free search from the Monte Carlo's worst draws.

Averages hide the plant that breaks a controller. :func:`worst_case` minimises, over the box of
the uncertain parameters, how close the run comes to breaking (:func:`badness`), aimed at one of
two ways to break (``aim``):

* ``"margin"``: the smallest dimensionless validity margin of a valid run (less a share of the
  input guard's cushion by how long the guard had to hold a margin);
* ``"criteria"``: the tracking criteria's headroom of a valid run, 1 - error / limit of the
  criterion closest to its limit (:data:`~hsv_casadi.simulate.metrics.CRITERIA`; 0 on the limit,
  negative past it): where the guard holds every plant at its cushion the margins tie, and a
  plant that keeps its margins can still miss a late tracking error;

and below every valid run a failed one, the earlier its violation the worse. It ranks the
``starts`` worst runs of a Monte Carlo Dataset and starts from the worst of them (the box's
centre without one), refining it with scipy's bounded
Nelder-Mead in the box scaled to [0, 1] per parameter, ``budget`` runs in all; every evaluation
is one :func:`hsv_casadi.montecarlo.chunk.fly` of that plant. The result says which plant was
worst, its figures, and whether the controller survives it (valid and every criterion met).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hsv_casadi.errors import InputError
from hsv_casadi.montecarlo.chunk import fly
from hsv_casadi.montecarlo.spec import MonteCarloSpec
from hsv_casadi.mpc.tracking import GUARD_CUSHION
from hsv_casadi.simulate.metrics import CRITERIA, SETTLED_AFTER

#: Runs a search flies unless told (the Monte Carlo's own runs not counted).
DEFAULT_BUDGET = 24
#: What a search can aim at (:func:`badness`).
AIMS = ("margin", "criteria")


def check_aim(maneuver: Any, aim: str, label: str | None = None) -> None:
    """InputError unless ``aim`` is one of :data:`AIMS` and, aimed at the criteria, ``maneuver``
    lasts long enough for its late errors to be measured (20 s after its references settle):
    without them every valid run scores the floor and the search sees nothing to descend.
    ``label``: what the message names (default ``aim = '...'``)."""
    what = label or f"aim = {aim!r}"
    if aim not in AIMS:
        raise InputError(f"{what}: one of {', '.join(AIMS)}", argument="aim")
    late = float(maneuver.settle_time) + SETTLED_AFTER
    if aim == "criteria" and not float(maneuver.duration) >= late:
        raise InputError(f"{what}: {maneuver.name} lasts {maneuver.duration:g} s, and its late tracking errors "
                         f"are measured from {late:.3g} s ({SETTLED_AFTER:g} s after its references settle); "
                         "aim at the margin, or fly it longer", argument="aim")


def closest_criterion(metrics: dict[str, Any]) -> tuple[str, float]:
    """The tracking criterion closest to its limit and its headroom, 1 - value / limit (a value
    not measured, NaN, counts as missed: headroom -inf, as :func:`~hsv_casadi.simulate.metrics.failures`
    counts it)."""
    def headroom(name: str) -> float:
        v = float(metrics[name])
        return 1.0 - v / CRITERIA[name] if math.isfinite(v) else -math.inf

    name = min(CRITERIA, key=headroom)
    return name, headroom(name)


def badness(metrics: dict[str, Any], duration: float, aim: str = "margin") -> float:
    """Lower is worse. A valid run: with ``aim="margin"`` its smallest validity margin, less
    GUARD_CUSHION times the fraction of its samples on which the input guard acted
    (``guarded_fraction``, 0 where not known); with ``aim="criteria"`` the headroom of its
    criterion closest to its limit (:func:`closest_criterion`), at least -1 (a criterion missed by
    its own size or more). A failed run below -1, by how early its violation came (-2 at t = 0,
    just below -1 at the end).

    Where the guard holds a margin it leaves exactly its cushion (0.01), so the margins of every
    plant it works for tie there; how long it had to work (the linearised constraint alone would
    have broken the margin) ranks them, within one cushion below."""
    if aim not in AIMS:
        raise InputError(f"aim = {aim!r}: one of {', '.join(AIMS)}", argument="aim")
    if not metrics["valid"]:
        return -1.0 - max(1.0 - float(metrics["violation_time_s"]) / max(duration, 1e-9), 1e-9)
    if aim == "criteria":
        return max(-1.0, closest_criterion(metrics)[1])
    m = float(metrics["smallest_margin_value"])
    guarded = float(metrics.get("guarded_fraction", 0.0))
    return m - GUARD_CUSHION * (guarded if math.isfinite(guarded) else 0.0) if math.isfinite(m) else math.inf


def worst_case(spec: MonteCarloSpec, ds: Any = None, *, budget: int = DEFAULT_BUDGET, starts: int = 3,
               aim: str = "margin", progress: Any = None) -> dict[str, Any]:
    """The worst plant found (see the module docstring) as plain JSON-ready values."""
    if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
        raise InputError(f"budget = {budget!r}: a whole number of runs >= 1", argument="budget")
    check_aim(spec.maneuver, aim)
    lo = np.array([u.low for u in spec.uncertain])
    hi = np.array([u.high for u in spec.uncertain])
    duration = spec.maneuver.duration
    evaluations: list[tuple[np.ndarray, dict[str, Any], float]] = []

    def evaluate(z: np.ndarray) -> float:
        z = np.clip(np.asarray(z, dtype=float), 0.0, 1.0)
        metrics = fly(spec, lo + z * (hi - lo))
        score = badness(metrics, duration, aim)
        evaluations.append((z, metrics, score))
        if progress is not None:
            progress(1)
        return score

    seeds: list[np.ndarray] = []
    if ds is not None:
        done = ds.status.values.astype(str) != "not-computed"
        scores: list[tuple[float, int]] = []
        for i in (int(k) for k in np.flatnonzero(done)):
            m = {"valid": not str(ds.failed.values[i]).startswith("valid"),
                 **{k: float(ds[k].values[i]) for k in ("smallest_margin_value", "violation_time_s",
                                                         "guarded_fraction", *CRITERIA) if k in ds}}
            scores.append((badness(m, duration, aim), i))
        for _, i in sorted(scores)[:starts]:
            seeds.append((np.array([float(ds[u.name].values[i]) for u in spec.uncertain]) - lo) / (hi - lo))
    from_runs = bool(seeds)
    if not seeds:
        seeds = [np.full(len(lo), 0.5)]
    # the seeds' own scores are the Monte Carlo's: refine from the worst with what is left
    from scipy.optimize import minimize

    start = seeds[0]
    d = len(lo)
    simplex = np.vstack([start] + [np.clip(start + 0.25 * np.eye(d)[k] * (1 if start[k] < 0.5 else -1), 0, 1)
                                   for k in range(d)])
    minimize(evaluate, start, method="Nelder-Mead", bounds=[(0.0, 1.0)] * d,
             options={"maxfev": budget, "initial_simplex": simplex, "xatol": 1e-3, "fatol": 1e-4})
    z, metrics, score = min(evaluations, key=lambda e: e[2])
    survives = bool(metrics["valid"]) and metrics.get("status", "pass") == "pass"
    criterion: str | None
    criterion, headroom = closest_criterion(metrics)
    if not math.isfinite(headroom):  # a run that stopped before its late errors: no criterion to name
        criterion = None
    return {"plant": {u.name: float(lo[k] + z[k] * (hi[k] - lo[k])) for k, u in enumerate(spec.uncertain)},
            "aim": aim, "badness": _num(score), "valid": bool(metrics["valid"]), "survives": survives,
            "failed": metrics.get("failed", ""), "smallest_margin": metrics["smallest_margin"],
            "smallest_margin_value": _num(metrics["smallest_margin_value"]),
            "violation": metrics["violation_margin"] or None, "violation_time_s": _num(metrics["violation_time_s"]),
            "altitude_error_ft": _num(metrics["altitude_error_ft"]),
            "speed_error_ft_per_s": _num(metrics["speed_error_ft_per_s"]),
            "late_altitude_error_ft": _num(metrics["late_altitude_error_ft"]),
            "late_speed_error_ft_per_s": _num(metrics["late_speed_error_ft_per_s"]),
            "closest_criterion": criterion, "criterion_value": None if criterion is None else _num(metrics[criterion]),
            "criterion_limit": None if criterion is None else CRITERIA[criterion],
            "criterion_headroom": _num(headroom),
            "guarded_fraction": _num(metrics["guarded_fraction"]),
            "runs": len(evaluations), "started_from": "the Monte Carlo's worst run" if from_runs else "the centre"}


def _num(v: Any) -> float | None:
    """A JSON number, or None for NaN and infinity (JSON has neither)."""
    v = float(v)
    return v if math.isfinite(v) else None


__all__ = ["AIMS", "DEFAULT_BUDGET", "badness", "check_aim", "closest_criterion", "worst_case"]
