"""A Monte Carlo's result: an ``xarray.Dataset`` over runs, and its summary.

Variables (dimension ``run``): each drawn parameter (internal units), ``status`` ("pass",
"fail", or "not-computed" in a partial file), ``failed`` (what a failing run failed of: "valid"
and the criteria of :data:`hsv_casadi.simulate.metrics.CRITERIA`), the worst tracking errors throughout and after
settling, the first violation (time, margin, value; NaN and "" for a valid run), the smallest
dimensionless validity margin and which, and the controller's step-time statistics. With
``keep_histories``, every numeric time series of each run's history
(:mod:`hsv_casadi.simulate.history`: states, inputs, references, outputs, every margin, the
step time) as ``history_<name>`` over (``run``, ``time`` [s]), NaN after a run stopped and for
runs not computed. The attributes hold the specification (``spec``, JSON), the criteria,
``complete`` and the version.

:func:`summary`: the success rate with its Wilson 95 % interval, the worst runs with their
parameters, and how each parameter goes with failing and with the smallest margin (Spearman rank
correlations; the failure rate in the parameter's lowest and highest thirds).
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import xarray as xr

from hsv_casadi.montecarlo.chunk import FIGURES, TEXT
from hsv_casadi.montecarlo.spec import MonteCarloSpec
from hsv_casadi.simulate.metrics import CRITERIA
from hsv_casadi.version import __version__

NOT_COMPUTED = "not-computed"
#: Units of the per-run figures.
UNITS = {"violation_time_s": "s", "violation_value": "1", "altitude_error_ft": "ft", "speed_error_ft_per_s": "ft/s",
         "late_altitude_error_ft": "ft", "late_speed_error_ft_per_s": "ft/s", "smallest_margin_value": "1",
         "guarded_fraction": "1",
         "step_time_median_s": "s", "step_time_p95_s": "s", "step_time_max_s": "s", "wall_time_s": "s"}


def merge(spec: MonteCarloSpec, results: dict[int, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """One array per figure over all runs; runs not computed are "not-computed" and NaN, as is a
    figure a checkpoint from before it was recorded lacks (``guarded_fraction``: such a Monte
    Carlo resumes and keeps its runs)."""
    n = spec.runs
    out: dict[str, np.ndarray] = {name: np.full(n, np.nan) for name in FIGURES}
    for name in TEXT:
        out[name] = np.full(n, NOT_COMPUTED if name == "status" else "", dtype=object)
    for r in results.values():
        idx = np.asarray(r["index"], dtype=int)
        for name in (*FIGURES, *TEXT):
            if name in r:
                out[name][idx] = r[name]
    if spec.keep_histories and results:
        first = next(iter(results.values()))
        out["history"] = np.full((n, *np.shape(first["history"])[1:]), np.nan)
        out["history_names"], out["history_units"] = first["history_names"][0], first["history_units"][0]
        for r in results.values():
            out["history"][np.asarray(r["index"], dtype=int)] = r["history"]
    return out


def build(spec: MonteCarloSpec, data: dict[str, np.ndarray], *, complete: bool = True) -> xr.Dataset:
    """The Dataset of a Monte Carlo from its merged figures (:func:`merge`)."""
    draws = spec.draws()
    variables: dict[str, Any] = {}
    for j, u in enumerate(spec.uncertain):
        variables[u.name] = ("run", draws[:, j], {"units": u.unit, "long_name": f"drawn {u.name}",
                                                  "range": [u.low, u.high]})
    for name in FIGURES:
        variables[name] = ("run", np.asarray(data[name], dtype=float), {"units": UNITS[name]})
    for name in TEXT:
        variables[name] = ("run", np.asarray(data[name]).astype(str))
    coords: dict[str, Any] = {"run": np.arange(spec.runs)}
    if "history" in data:
        coords["time"] = ("time", spec.maneuver.times(), {"units": "s"})
        for j, (name, unit) in enumerate(zip(data["history_names"], data["history_units"], strict=True)):
            variables[f"history_{name}"] = (("run", "time"), data["history"][:, j, :],
                                            {"units": str(unit), "long_name": f"{name} over time, each run"})
    ds = xr.Dataset(variables, coords=coords)
    ds.attrs.update({
        "title": f"Monte Carlo of {spec.maneuver.name} with {spec.controller}", "spec": json.dumps(spec.description()),
        "key": spec.key(), "maneuver": spec.maneuver.name, "controller": spec.controller, "case": spec.vehicle.name,
        "seed": spec.seed, "distribution": spec.distribution, "criteria": json.dumps(CRITERIA),
        "complete": "yes" if complete else "no", "hsv_casadi_version": __version__,
    })
    return ds


def wilson(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion (95 % by default)."""
    if n == 0:
        return math.nan, math.nan
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    lo, hi = max(0.0, centre - half), min(1.0, centre + half)
    return (0.0 if successes == 0 else lo), (1.0 if successes == n else hi)  # exact at the ends


def summary(ds: xr.Dataset, worst: int = 5) -> dict[str, Any]:
    """Success rate, its interval, the worst runs and the parameters' correlations (see the module
    docstring), as plain JSON-ready values."""
    from scipy.stats import spearmanr

    spec = json.loads(ds.attrs["spec"])
    names = [u[0] for u in spec["uncertain"]]
    status = ds.status.values.astype(str)
    done = status != NOT_COMPUTED
    n = int(done.sum())
    passed = int((status == "pass").sum())
    lo, hi = wilson(passed, n)
    margin = ds.smallest_margin_value.values
    failing = status == "fail"
    # the worst: failures first (earliest violation), then the smallest margins
    order = sorted(np.flatnonzero(done), key=lambda i: (0 if failing[i] else 1,
                                                        ds.violation_time_s.values[i] if failing[i] else margin[i]))
    rows = []
    for i in order[:worst]:
        rows.append({"run": int(i), **{k: float(ds[k].values[i]) for k in names}, "status": str(status[i]),
                     "failed": str(ds.failed.values[i]) or None,
                     "violation": str(ds.violation_margin.values[i]) or None,
                     "violation_time_s": _num(ds.violation_time_s.values[i]),
                     "smallest_margin": str(ds.smallest_margin.values[i]), "smallest_margin_value": _num(margin[i]),
                     "altitude_error_ft": _num(ds.altitude_error_ft.values[i]),
                     "speed_error_ft_per_s": _num(ds.speed_error_ft_per_s.values[i])})
    relations = []
    for k in names:
        v = ds[k].values[done]
        rel: dict[str, Any] = {"parameter": k}
        fail = failing[done].astype(float)
        rel["rho_fail"] = _num(spearmanr(v, fail).statistic) if n > 2 and 0 < fail.sum() < n else None
        m = margin[done]
        ok = np.isfinite(m)
        rel["rho_margin"] = _num(spearmanr(v[ok], m[ok]).statistic) if ok.sum() > 2 else None
        if n >= 3:
            third_lo, third_hi = np.quantile(v, [1 / 3, 2 / 3])
            rel["fail_rate_low_third"] = _num(float(np.mean(fail[v <= third_lo])))
            rel["fail_rate_high_third"] = _num(float(np.mean(fail[v >= third_hi])))
        relations.append(rel)
    step = ds.step_time_median_s.values[done]
    step = step[np.isfinite(step)]  # none without a controller
    worst_step = ds.step_time_max_s.values[done]
    worst_step = worst_step[np.isfinite(worst_step)]
    return {
        "maneuver": ds.attrs["maneuver"], "controller": ds.attrs["controller"], "runs": int(ds.sizes["run"]),
        "computed": n, "passed": passed, "success_rate": _num(passed / n) if n else None,
        "success_rate_95": [_num(lo), _num(hi)], "complete": ds.attrs["complete"],
        "worst_margin": _num(float(np.nanmin(margin))) if np.any(np.isfinite(margin)) else None,
        "worst_margin_name": str(ds.smallest_margin.values[int(np.nanargmin(margin))])
        if np.any(np.isfinite(margin)) else None,
        "worst_runs": rows, "parameters": relations,
        "step_time_median_s": _num(float(np.median(step))) if step.size else None,
        "step_time_max_s": _num(float(np.max(worst_step))) if worst_step.size else None,
        "wall_time_s": _num(float(np.nansum(ds.wall_time_s.values))),
    }


def _num(v: Any) -> float | None:
    v = float(v)
    return None if math.isnan(v) else v


__all__ = ["NOT_COMPUTED", "UNITS", "build", "merge", "summary", "wilson"]
