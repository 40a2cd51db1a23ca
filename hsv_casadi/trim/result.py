"""The trim result, and its assembly from one call of the model's own Functions.

A :class:`TrimPoint` is immutable (read-only arrays, frozen mappings) and picklable, with a
fixed schema: the same margin keys whatever the specification, so thousands of points stack
into arrays. Every field is in internal units (ft, s, slug, lbf, R, rad; docs/conventions.md).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hsv_casadi.flight import FlightCondition, FreestreamMode
from hsv_casadi.frozen import FrozenDict, frozen_array, frozen_mapping, same_arrays
from hsv_casadi.model.limits import CONSTRAINT_TABLE
from hsv_casadi.model.vehicle import CHECKS, STATIONS, VehicleModel
from hsv_casadi.parameters import Controls, EvaluationPoint
from hsv_casadi.trim.diagnosis import RESIDUAL_TOLERANCE, diagnose
from hsv_casadi.trim.layout import STATE_SLICE, W, split_w
from hsv_casadi.trim.newton import WarmData
from hsv_casadi.trim.nlp import TRIM_CONSTRAINTS, TrimFunctions
from hsv_casadi.trim.spec import CONDITIONS, VARIABLES, TrimSpec, variable_ranges
from hsv_casadi.trim.status import TrimStatus

#: The variables whose bounds get a margin (``alpha_min``, ``alpha_max``, ...), fixed or not.
BOUNDED = ("alpha", "eta", "delta", "A_D", "T0")


_BOUND_UNITS = {"alpha": "rad", "eta": "-", "delta": "rad", "A_D": "-", "T0": "R"}


def margin_names(model: VehicleModel) -> tuple[str, ...]:
    """The margin keys of every TrimPoint of this model: its validity constraints, then bounds."""
    return (*model.constraint_names, *(f"{n}_{side}" for n in BOUNDED for side in ("min", "max")))


def margin_info(name: str) -> tuple[str, str]:
    """(definition, internal unit) of a margin key (>= 0 holds)."""
    if name in CONSTRAINT_TABLE:
        definition, unit, _ = CONSTRAINT_TABLE[name]
        return definition, unit
    var, side = name.rsplit("_", 1)
    text = f"{var} - its lower bound" if side == "min" else f"its upper bound - {var}"
    return text, _BOUND_UNITS[var]


def margin_units(model: VehicleModel) -> dict[str, str]:
    """The internal unit of each margin of this model's trims."""
    return {n: margin_info(n)[1] for n in margin_names(model)}


def margin_definitions(model: VehicleModel) -> dict[str, str]:
    """What each margin of this model's trims measures (>= 0 holds)."""
    return {n: margin_info(n)[0] for n in margin_names(model)}


@dataclass(frozen=True, eq=False)
class TrimPoint:
    """A trim result, internal units. ``x`` = [h, u, alpha, theta, q, eta, eta_dot] is the state
    vector and ``u`` = [delta, A_D, T0] the input vector, as everywhere; the body-axis speed (the
    state named "u") is :attr:`body_speed`.

    Immutable and picklable; ``==`` is identity, and :meth:`same_as` compares results
    (docs/conventions.md, "same result"). Goes straight into :func:`hsv_casadi.linearize`.
    """

    condition: FlightCondition
    spec: TrimSpec
    x: np.ndarray  #: the states [h, u, alpha, theta, q, eta, eta_dot]
    u: np.ndarray  #: the inputs [delta, A_D, T0]
    p: np.ndarray  #: model parameters used (freestream in fixed mode, then k_aero, k_thrust, k_exhaust)
    freestream_mode: FreestreamMode
    mach: float  #: M_inf at the solution
    #: the model's q_inf = gamma M^2 P_inf / 2 with the vehicle's gamma [psf] (the condition's
    #: ``dynamic_pressure`` is rho V^2 / 2, the atmosphere's gamma 1.4)
    dynamic_pressure_vehicle_gamma: float
    stations: FrozenDict[float]  #: M, P [psf], T [R] at stations 1, 2, 3 and e
    #: the model's validity checks (theta_L [rad], T0_choke [R], A_D_unstart, ...; see model.vehicle.CHECKS)
    checks: FrozenDict[float]
    xdot: np.ndarray  #: f(x, u, p) at the point: [h_dot, u_dot, alpha_dot, theta_dot, q_dot, eta_dot, eta_ddot]
    thrust: float  #: engine thrust Th [lb/ft]
    loads: FrozenDict[np.ndarray]  #: aero, thrust, exhaust, total: [X, Z, M, Q] [lb/ft, lb/ft, ft*lb/ft, ft*lb/ft]
    #: every validity margin of the model and the bound margins of BOUNDED (>= 0 where it holds),
    #: internal units (``margin_units``); the same keys for every trim of a model
    margins: FrozenDict[float]
    residual: FrozenDict[float]  #: scaled residual of each targeted condition, from f itself
    residual_norm: float  #: max-norm of ``residual``
    converged: bool
    status: TrimStatus  #: CONVERGED or the failure kind
    reason: str  #: why, in physical terms ("trimmed" when converged)
    active_constraints: tuple[str, ...]
    solver_status: str
    iterations: int
    wall_time: float  #: [s]
    method: str  #: "newton (compiled)", "newton", "ipopt", "newton (warm)", "ipopt (warm)", "ipopt (feasibility)", ...
    objective_value: float = float("nan")
    notes: tuple[str, ...] = field(default=())
    #: solver state a later warm start reuses (multipliers, Hessian); not part of the result
    warm_data: WarmData | None = field(default=None, repr=False)

    def value(self, name: str) -> float:
        """A state or control by name (internal units); ``value("u")`` is the body-axis speed."""
        return float(self.w[W[name]])

    # named access to every state and control
    h = property(lambda self: self.value("h"), doc="altitude [ft]")
    body_speed = property(lambda self: self.value("u"), doc="body-axis speed u [ft/s]")
    alpha = property(lambda self: self.value("alpha"), doc="angle of attack [rad]")
    theta = property(lambda self: self.value("theta"), doc="pitch attitude [rad]")
    q = property(lambda self: self.value("q"), doc="pitch rate [rad/s]")
    eta = property(lambda self: self.value("eta"), doc="elastic coordinate [-]")
    eta_dot = property(lambda self: self.value("eta_dot"), doc="elastic rate [1/s]")
    delta = property(lambda self: self.value("delta"), doc="control-surface deflection [rad]")
    A_D = property(lambda self: self.value("A_D"), doc="diffuser area ratio [-]")
    T0 = property(lambda self: self.value("T0"), doc="combustor total-temperature rise [R]")

    @property
    def w(self) -> np.ndarray:
        """States then inputs, one vector."""
        return frozen_array(np.concatenate([self.x, self.u]))

    def same_as(self, other: TrimPoint, rtol: float = 1e-9, atol: float = 1e-12) -> bool:
        """The same result within ``rtol`` (docs/conventions.md): status and every number;
        timings, iteration counts, method and solver state excluded."""
        if not isinstance(other, TrimPoint):
            return False
        if (self.status, self.converged, self.freestream_mode, self.spec) != (
                other.status, other.converged, other.freestream_mode, other.spec):
            return False
        if self.condition != other.condition or set(self.margins) != set(other.margins):
            return False
        scalars = ("mach", "dynamic_pressure_vehicle_gamma", "thrust", "objective_value")
        pairs: list[tuple[Any, Any]] = [(getattr(self, k), getattr(other, k)) for k in scalars]
        pairs += [(self.x, other.x), (self.u, other.u), (self.p, other.p), (self.xdot, other.xdot)]
        pairs += [(self.margins[k], other.margins[k]) for k in self.margins]
        pairs += [(self.loads[k], other.loads[k]) for k in self.loads]
        return all(same_arrays(a, b, rtol, atol) for a, b in pairs)


def bound_margins(spec_ranges: Mapping[str, tuple[float, float] | tuple[float, float, str]],
                  w: np.ndarray) -> dict[str, Any]:
    """Distance of each BOUNDED variable to its bounds, internal units (>= 0 inside): floats for
    one decision vector w (layout ``W``), arrays (N,) for the rows of an (N, 10) array (a sweep).
    ``spec_ranges``: (lower, upper, ...) per variable (``variable_ranges`` or ``model.bounds``)."""
    w = np.asarray(w, dtype=float)
    out: dict[str, Any] = {}
    for name in BOUNDED:
        lo, hi = spec_ranges[name][0], spec_ranges[name][1]
        out[f"{name}_min"] = w[..., W[name]] - lo
        out[f"{name}_max"] = hi - w[..., W[name]]
    return out if w.ndim > 1 else {k: float(v) for k, v in out.items()}


def classify(model: VehicleModel, condition: FlightCondition, spec: TrimSpec, w: np.ndarray, scales: np.ndarray,
             cond: np.ndarray, ineq: np.ndarray, constraints: np.ndarray, checks: dict[str, float], finite: bool,
             solver_status: str
             ) -> tuple[dict[str, float], float, dict[str, float], tuple[str, ...], bool, TrimStatus, str]:
    """(residual, its max-norm, margins, active constraints, converged, status, reason) of the
    unscaled point w from the report's conditions, scaled inequalities, constraints and checks:
    what :func:`assemble` (and the sweep's batched feasibility phase) says about a point."""
    residual = {c: float(cond[i]) for i, c in enumerate(CONDITIONS) if c in spec.targets}
    rnorm = float(np.max(np.abs(list(residual.values())))) if residual else 0.0  # NaN propagates
    ranges = variable_ranges(model.vehicle, condition)
    margins = dict(zip(model.constraint_names, (float(v) for v in constraints), strict=True))
    bounds = bound_margins(ranges, w)
    margins.update(bounds)
    free_bounds = {k: v / scales[W[k.rsplit("_", 1)[0]]] for k, v in bounds.items()
                   if k.rsplit("_", 1)[0] not in spec.fixed}
    active = tuple([k for k, v in zip(TRIM_CONSTRAINTS, ineq, strict=True) if v <= 1e-6]
                   + [k for k, v in free_bounds.items() if v <= 1e-6])
    valid = bool(np.all(ineq >= -1e-9)) and finite
    converged = bool(math.isfinite(rnorm) and rnorm <= RESIDUAL_TOLERANCE and valid)
    status, reason = (TrimStatus.CONVERGED, "trimmed") if converged else diagnose(
        model.vehicle, condition, spec, residual, margins, checks, active, solver_status)
    return residual, rnorm, margins, active, converged, status, reason


def assemble(model: VehicleModel, fns: TrimFunctions, condition: FlightCondition, spec: TrimSpec, w: np.ndarray,
             P: np.ndarray, solver_status: str, iterations: int, t_start: float, method: str,
             warm: WarmData | None = None) -> TrimPoint:
    """A TrimPoint at the unscaled point w, from one call of the model's report Function."""
    x, u = split_w(w)
    out = fns.report.named(w / fns.scales, P)
    cond, ineq, J = (np.asarray(out[k]).ravel() for k in ("conditions", "inequalities", "objective"))
    checks = dict(zip(CHECKS, np.asarray(out["checks"]).ravel(), strict=True))
    finite = all(np.all(np.isfinite(np.asarray(out[k]))) for k in ("xdot", "stations", "total"))
    residual, rnorm, margins, active, converged, status, reason = classify(
        model, condition, spec, w, fns.scales, cond, ineq, np.asarray(out["constraints"]).ravel(), checks, finite,
        solver_status)
    stations = dict(zip(STATIONS, (float(s) for s in np.asarray(out["stations"]).ravel()), strict=True))
    loads = {k: np.asarray(out[k], dtype=float).ravel() for k in ("aero", "thrust", "exhaust", "total")}
    return TrimPoint(
        condition=condition, spec=spec, x=frozen_array(x), u=frozen_array(u),
        p=frozen_array(P[fns.layout.model]), freestream_mode=model.freestream_mode, mach=float(out["mach"][0, 0]),
        dynamic_pressure_vehicle_gamma=float(out["q_inf"][0, 0]), stations=frozen_mapping(stations),
        checks=frozen_mapping({k: float(v) for k, v in checks.items()}),
        xdot=frozen_array(np.asarray(out["xdot"]).ravel()), thrust=float(out["thrust_lbf_per_ft"][0, 0]),
        loads=frozen_mapping(loads, arrays=True), margins=frozen_mapping(margins),
        residual=frozen_mapping(residual), residual_norm=rnorm, converged=converged, status=status,
        reason=reason, active_constraints=active, solver_status=str(solver_status), iterations=int(iterations),
        wall_time=time.perf_counter() - t_start, method=method,
        objective_value=float(J[0]) if spec.degrees_of_freedom > 0 else float("nan"), notes=spec.notes,
        warm_data=warm)


def badness(tp: TrimPoint) -> float:
    """How far a failed trim is from an answer: residual plus the worst constraint violation."""
    viol = -min(0.0, *(tp.margins[k] for k in TRIM_CONSTRAINTS))
    return tp.residual_norm + viol


def trim_operating_point(tp: TrimPoint) -> EvaluationPoint:
    """The paper's operating point (freestream, alpha, q, eta, eta_dot, controls) of a trim."""
    return EvaluationPoint(freestream=tp.condition.freestream(), alpha=tp.alpha,
                          controls=Controls(tp.delta, tp.A_D, tp.T0), q=tp.q, eta=tp.eta, eta_dot=tp.eta_dot)


__all__ = ["BOUNDED", "STATE_SLICE", "VARIABLES", "TrimPoint", "assemble", "badness", "bound_margins", "classify",
           "margin_definitions", "margin_info", "margin_names", "margin_units", "trim_operating_point"]

