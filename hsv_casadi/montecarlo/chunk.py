"""One chunk of a Monte Carlo: its runs flown one after another in one process.

A process builds what every run shares once per specification (:func:`context`): the nominal
model (its own, not the process's shared one: a shared model's start trim could take the
compiled path where a fresh worker's takes the VM's, 1e-11 apart, and the file must be the same
bit for bit whatever the workers), the start trim, the schedule of a scheduled controller
(trimmed in this process, one worker) and the controller. Each run then draws its plant
(:meth:`MonteCarloSpec.draws`): the force scales and the vehicle parameters alike go into the
plant's p, so every run flies on the one compiled plant, and the run's figures are those of
:func:`hsv_casadi.simulate.metrics.run_metrics`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hsv_casadi.model.vehicle import VehicleModel, build_model
from hsv_casadi.montecarlo.spec import MonteCarloSpec
from hsv_casadi.simulate.controllers import SCHEDULED, build_controller, schedule_for
from hsv_casadi.simulate.metrics import failures, run_metrics
from hsv_casadi.simulate.run import simulate, start_trim
from hsv_casadi.trim.result import TrimPoint

#: The per-run figures a chunk returns, numbers (float) unless listed in :data:`TEXT`.
FIGURES = ("violation_time_s", "violation_value", "altitude_error_ft", "speed_error_ft_per_s",
           "late_altitude_error_ft", "late_speed_error_ft_per_s", "smallest_margin_value", "guarded_fraction",
           "step_time_median_s", "step_time_p95_s", "step_time_max_s", "wall_time_s")
TEXT = ("status", "failed", "violation_margin", "smallest_margin")
#: What a chunk of a Monte Carlo that keeps its histories returns besides: ``history`` (runs,
#: variables, samples), every numeric time series of the run's Dataset
#: (:mod:`hsv_casadi.simulate.history`), with their names and units (runs, variables; the same
#: in every row).
HISTORY = ("history", "history_names", "history_units")


@dataclass
class Context:
    """What the runs of one specification share in one process."""

    key: str
    model: VehicleModel
    trim_point: TrimPoint
    controller: Any


_CONTEXT: list[Context] = []


def context(spec: MonteCarloSpec) -> Context:
    """The shared model, trim and controller of ``spec`` in this process (built on first use)."""
    key = spec.key()
    if _CONTEXT and _CONTEXT[0].key == key:
        return _CONTEXT[0]
    _CONTEXT.clear()
    model = build_model(spec.vehicle)  # afresh: the start trim must not depend on the process's past
    tp = start_trim(model, spec.maneuver)
    schedule = schedule_for(model, spec.maneuver, tp, workers=1) if spec.controller in SCHEDULED else None
    ctrl = build_controller(spec.controller, model, tp, dt=spec.maneuver.dt, schedule=schedule)
    _CONTEXT.append(Context(key, model, tp, ctrl))
    return _CONTEXT[0]


def fly(spec: MonteCarloSpec, values: np.ndarray) -> dict[str, Any]:
    """One run: the plant of the drawn ``values`` (in :attr:`MonteCarloSpec.names` order) flies
    the maneuver; its figures, with ``status`` "pass" or "fail" and ``failed``, what it failed
    of (:func:`~hsv_casadi.simulate.metrics.failures`, comma-separated); with the specification's
    ``keep_histories``, also ``history`` (variables, samples), ``history_names`` and ``history_units``."""
    ctx = context(spec)
    drawn = dict(zip(spec.names, (float(v) for v in values), strict=True))
    ds = simulate(ctx.model, ctx.controller, spec.maneuver, params=drawn, trim_point=ctx.trim_point)
    metrics = run_metrics(ds, spec.maneuver.settle_time)
    failed = failures(metrics)
    metrics["status"] = "fail" if failed else "pass"
    metrics["failed"] = ",".join(failed)
    if spec.keep_histories:
        names = [n for n, v in ds.data_vars.items() if v.dims == ("time",) and v.dtype.kind == "f"]
        metrics["history"] = np.stack([ds[n].values for n in names])
        metrics["history_names"] = np.array(names, dtype=str)
        metrics["history_units"] = np.array([str(ds[n].attrs.get("units", "")) for n in names], dtype=str)
    return metrics


def run_chunk(spec: MonteCarloSpec, start: int, stop: int) -> dict[str, np.ndarray]:
    """The runs [start, stop): one array per figure (:data:`FIGURES`, :data:`TEXT`), and ``index``."""
    draws = spec.draws()[start:stop]
    rows = [fly(spec, values) for values in draws]
    out: dict[str, np.ndarray] = {"index": np.arange(start, stop)}
    for name in FIGURES:
        out[name] = np.array([float(r[name]) for r in rows])
    for name in TEXT:
        out[name] = np.array([str(r[name]) for r in rows], dtype=object)
    if spec.keep_histories:  # every array a row per run, as a checkpoint holds them
        for name in HISTORY:
            out[name] = np.stack([r[name] for r in rows])
    return out


__all__ = ["FIGURES", "HISTORY", "TEXT", "Context", "context", "fly", "run_chunk"]
