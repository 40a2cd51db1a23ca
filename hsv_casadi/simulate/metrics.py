"""What a flown maneuver scores: the figures of a time history that its criteria are read from.

:func:`run_metrics` reduces a :func:`~hsv_casadi.simulate.simulate` Dataset to the numbers the
command line's summary prints and the Monte Carlo keeps per run (docs/simulate.md, "Results"):

* the worst |h - h_ref| [ft] and |V - V_ref| [ft/s] over the run, and from 20 s after the
  references settle (:data:`SETTLED_AFTER`; NaN when the run ends before that);
* validity: ``valid`` and, where the plant left the valid region, the time, margin and value;
* the smallest margin of every limit and when (the validity margins and the bound margins of
  :mod:`hsv_casadi.simulate.plant`), and the smallest of the dimensionless validity margins;
* the controller's step time: median, 95th percentile and worst [s], and the fraction of the
  samples whose input the controller's guard moved to keep a margin (its status says "guarded").

:func:`passes` applies the tracking criteria of the maneuvers (:data:`CRITERIA`), :func:`failures` says which fail.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: How long after the references settle the "late" errors are measured from [s].
SETTLED_AFTER = 20.0
#: The tracking criteria: worst altitude [ft] and speed [ft/s] errors throughout, and after settling.
CRITERIA = {"altitude_error_ft": 50.0, "speed_error_ft_per_s": 5.0,
            "late_altitude_error_ft": 5.0, "late_speed_error_ft_per_s": 0.5}


def _worst(err: np.ndarray) -> float:
    return float(np.nanmax(err)) if err.size and np.any(np.isfinite(err)) else math.nan


def _guarded_fraction(status: np.ndarray) -> float:
    """The share of the controller's samples (not the last one, held, nor those after a stop)
    whose status says the input guard moved the input."""
    stepped = status[(status != "held") & (status != "not-simulated")]
    return float(np.mean(np.char.find(stepped, "guarded") >= 0)) if stepped.size else 0.0


def run_metrics(ds: Any, settle_time: float) -> dict[str, Any]:
    """The figures of one run (see the module docstring); ``settle_time``: when the maneuver's
    references reach their final values [s]."""
    t = ds.time.values
    h_err = np.abs(ds.h.values - ds.h_ref.values)
    V_err = np.abs(ds.V.values - ds.V_ref.values)
    late = t >= settle_time + SETTLED_AFTER
    ran_late = bool(np.any(late & np.isfinite(h_err)))
    step = ds.step_time.values[np.isfinite(ds.step_time.values)]
    margins: list[dict[str, Any]] = []
    for name in (str(v) for v in ds.data_vars if str(v).startswith("margin_")):
        values = ds[name].values
        if np.all(np.isnan(values)):
            continue
        k = int(np.nanargmin(values))
        unit = ds[name].attrs.get("units", "")
        margins.append({"margin": name.removeprefix("margin_"), "value": float(values[k]),
                        "unit": "-" if unit == "1" else unit, "time_s": float(t[k])})
    validity = [m for m in margins if m["unit"] == "-" and not m["margin"].endswith(("_min", "_max"))]
    smallest = min(validity, key=lambda m: m["value"]) if validity else None
    valid = ds.attrs["valid"] == "yes"
    return {
        "valid": valid,
        "violation_time_s": math.nan if valid else float(ds.attrs["violation_time"]),
        "violation_margin": "" if valid else str(ds.attrs["violation_margin"]),
        "violation_value": math.nan if valid else float(ds.attrs["violation_value"]),
        "altitude_error_ft": _worst(h_err), "speed_error_ft_per_s": _worst(V_err),
        "late_altitude_error_ft": _worst(h_err[late]) if ran_late else math.nan,
        "late_speed_error_ft_per_s": _worst(V_err[late]) if ran_late else math.nan,
        "smallest_margin": "" if smallest is None else smallest["margin"],
        "smallest_margin_value": math.nan if smallest is None else smallest["value"],
        "margins": margins,
        "step_time_median_s": float(np.median(step)) if step.size else math.nan,
        "step_time_p95_s": float(np.percentile(step, 95)) if step.size else math.nan,
        "step_time_max_s": float(np.max(step)) if step.size else math.nan,
        "guarded_fraction": _guarded_fraction(ds.status.values.astype(str)),
        "samples": int(t.size), "duration_s": float(t[-1]), "wall_time_s": float(ds.attrs["wall_time"]),
    }


def failures(metrics: dict[str, Any]) -> list[str]:
    """What a run fails of: "valid" (it left the valid region) and each criterion of
    :data:`CRITERIA` not met (a late error not measured, the run having ended or stopped too soon,
    is not met)."""
    out = [] if metrics["valid"] else ["valid"]
    return out + [k for k, limit in CRITERIA.items() if not float(metrics[k]) <= limit]


def passes(metrics: dict[str, Any]) -> bool:
    """Valid throughout, and every tracking criterion of :data:`CRITERIA` met."""
    return not failures(metrics)


__all__ = ["CRITERIA", "SETTLED_AFTER", "failures", "passes", "run_metrics"]
