"""Trim specifications: which states and controls are fixed, which derivatives are targeted.

Like Simulink's operating-point specifications: every state and control is either fixed at a
value or free (within its bounds), and every condition (a state derivative, the speed) is
either held at a target or released. The standard modes are built by :func:`steady_spec`:

* level flight: h fixed, q = 0; V = V_c, h_dot = 0, u_dot = alpha_dot = q_dot = eta_dot =
  eta_ddot = 0. Five unknowns (alpha, delta, A_D, T0, eta, with theta = alpha) against four
  force conditions: one more unknown than conditions, so a control is fixed or an objective
  (``min-control``, the default, or ``min-fuel``) chooses;
* steady climb or descent: h_dot = V sin(gamma), so theta = alpha + gamma;
* steady pull-up at load factor n: q = g (n - cos gamma) / V, theta_dot = q.

:func:`count` checks conditions against unknowns before anything is solved.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

from hsv_casadi.errors import InputError
from hsv_casadi.flight import FlightCondition
from hsv_casadi.model.vehicle import CONTROLS, STATES
from hsv_casadi.parameters import Vehicle

VARIABLES = STATES + CONTROLS
VARIABLE_UNITS = ("ft", "ft/s", "rad", "rad", "rad/s", "rad", "rad/s", "rad", "-", "R")
#: Conditions, in the order of the trim NLP's equality rows, with their target units.
CONDITIONS = ("speed", "h_dot", "u_dot", "alpha_dot", "theta_dot", "q_dot", "eta_dot", "eta_ddot")
CONDITION_UNITS = ("ft/s", "ft/s", "ft/s^2", "rad/s", "rad/s", "rad/s^2", "rad/s", "rad/s^2")
OBJECTIVES = ("min-control", "min-fuel", "none")
#: Variables a user may fix: h and u are set by the flight condition (altitude and speed).
FIXABLE = ("alpha", "theta", "q", "eta", "eta_dot", *CONTROLS)


@dataclass(frozen=True)
class TrimSpec:
    """A complete specification: fixed variables, condition targets and the objective.

    Values in internal units. ``h`` is always fixed (the flight condition's altitude) and
    ``speed`` always targeted (its speed), so one NLP serves every condition.
    """

    fixed: Mapping[str, float]
    targets: Mapping[str, float]
    objective: str = "min-control"
    mode: str = "level"
    flight_path: float = 0.0  #: [rad]
    load_factor: float | None = None
    notes: tuple[str, ...] = field(default=())

    @property
    def free(self) -> tuple[str, ...]:
        return tuple(v for v in VARIABLES if v not in self.fixed)

    @property
    def degrees_of_freedom(self) -> int:
        return len(self.free) - len(self.targets)


def steady_spec(vehicle: Vehicle, condition: FlightCondition, *, flight_path: float = 0.0,
                load_factor: float | None = None, fix: Mapping[str, float] | None = None,
                free: Iterable[str] = (), targets: Mapping[str, float] | None = None,
                objective: str = "min-control") -> TrimSpec:
    """Level flight, climb/descent at ``flight_path`` [rad] or pull-up at ``load_factor``.

    ``fix`` fixes further variables (internal units); ``free`` releases standard conditions
    (e.g. ``u_dot`` for an accelerating point) or the pitch rate ``q`` (then a ``theta_dot``
    target sets it); ``targets`` sets condition targets.
    """
    fix = dict(fix or {})
    targets_in = dict(targets or {})
    free = tuple(free)
    if objective not in OBJECTIVES:
        raise InputError(f"objective {objective!r}: use one of {', '.join(OBJECTIVES)}")
    if not (math.isfinite(flight_path) and abs(flight_path) < math.pi / 2):
        raise InputError(f"flight-path angle {math.degrees(flight_path):g} deg: must be within (-90, 90) deg")
    for name in fix:
        if name in ("h", "u"):
            raise InputError(f"--fix {name}: {name} is set by the flight condition "
                             f"({'altitude' if name == 'h' else 'speed'}); give it there")
        if name not in FIXABLE:
            raise InputError(f"--fix {name}: unknown name; fixable: {', '.join(FIXABLE)}")
    free_vars = tuple(n for n in free if n in VARIABLES)
    free = tuple(n for n in free if n not in VARIABLES)
    for name in free_vars:
        if name != "q":
            raise InputError(f"--free {name}: only q, which steady flight fixes, can be freed"
                             + ("; h and u are the flight condition" if name in ("h", "u") else
                                f"; {name} is already free unless --fix fixes it"))
        if load_factor is not None:
            raise InputError("--free q contradicts --load-factor, which sets q")
        if "q" in fix:
            raise InputError("--free q and --fix q contradict each other")
    for name in (*free, *targets_in):
        if name not in CONDITIONS:
            raise InputError(f"condition {name!r}: unknown; conditions are {', '.join(CONDITIONS)} "
                             "(and --free q releases the pitch rate)")
    if "speed" in free:
        raise InputError("--free speed: the speed is the flight condition; it cannot be released")

    V, g = condition.velocity, vehicle.mass.g
    fixed = {"h": condition.altitude}
    mode = "level" if flight_path == 0.0 else ("climb" if flight_path > 0 else "descent")
    if load_factor is not None:
        if not (math.isfinite(load_factor) and 0.0 < load_factor <= 10.0):
            raise InputError(f"load factor n = {load_factor!r}: must be in (0, 10]")
        q = g * (load_factor - math.cos(flight_path)) / V
        if "q" in fix and not math.isclose(fix["q"], q, rel_tol=1e-12, abs_tol=1e-15):
            raise InputError(f"--fix q contradicts --load-factor {load_factor:g}: the pull-up needs "
                             f"q = {math.degrees(q):.6g} deg/s")
        fixed["q"] = q
        mode = "pull-up" if q != 0.0 else mode
    elif "q" not in free_vars:
        fixed["q"] = fix.get("q", 0.0)
    fixed.update(fix)
    if free or free_vars or targets_in:
        mode = "custom"

    tg = {"speed": V, "h_dot": V * math.sin(flight_path), "u_dot": 0.0, "alpha_dot": 0.0, "q_dot": 0.0,
          "eta_dot": 0.0, "eta_ddot": 0.0}
    for name in free:
        tg.pop(name, None)
    tg.update(targets_in)
    if "theta_dot" in tg and "q" in fixed:
        # theta_dot = q identically: with q fixed this condition has no unknown
        if not math.isclose(tg["theta_dot"], fixed["q"], rel_tol=1e-12, abs_tol=1e-15):
            raise InputError(f"inconsistent specification: theta_dot = q identically, but q is fixed at "
                             f"{math.degrees(fixed['q']):.6g} deg/s and theta_dot targeted at "
                             f"{math.degrees(tg['theta_dot']):.6g} deg/s")
        del tg["theta_dot"]
    if "eta_dot" in tg and "eta_dot" in fixed:
        # the condition d(eta)/dt = target is the state eta_dot itself: with it fixed, no unknown
        if not math.isclose(tg["eta_dot"], fixed["eta_dot"], rel_tol=1e-12, abs_tol=1e-15):
            raise InputError(f"inconsistent specification: d(eta)/dt = eta_dot identically, but eta_dot is fixed "
                             f"at {fixed['eta_dot']:.6g} rad/s and d(eta)/dt targeted at {tg['eta_dot']:.6g} rad/s")
        del tg["eta_dot"]
    if "alpha" in fixed and "theta" in fixed and "h_dot" in tg:
        sin_gamma = tg["h_dot"] / V
        gamma_fixed = fixed["theta"] - fixed["alpha"]
        if not math.isclose(math.sin(gamma_fixed), sin_gamma, rel_tol=1e-9, abs_tol=1e-12):
            raise InputError(
                f"inconsistent specification: fixed theta - alpha = {math.degrees(gamma_fixed):.6g} deg but "
                f"the flight path needs {math.degrees(math.asin(max(-1, min(1, sin_gamma)))):.6g} deg")
        del tg["h_dot"]
    _check_fixed_values(vehicle, fixed)
    ordered = {name: tg[name] for name in CONDITIONS if name in tg}
    spec = TrimSpec(fixed=fixed, targets=ordered, objective=objective, mode=mode, flight_path=flight_path,
                    load_factor=load_factor)
    return count(spec)


def _check_fixed_values(vehicle: Vehicle, fixed: Mapping[str, float]) -> None:
    lim = vehicle.limits
    ranges = {
        "alpha": (lim.alpha_min, lim.alpha_max, "rad"),
        "delta": (lim.delta_min, lim.delta_max, "rad"),
        "A_D": (lim.A_D_min, lim.A_D_max, "-"),
        "T0": (0.0, lim.T0_max, "R"),
        "eta": (-lim.eta_max, lim.eta_max, "-"),
    }
    for name, value in fixed.items():
        if not math.isfinite(value):
            raise InputError(f"--fix {name}: {value!r} is not a finite number")
        if name in ranges:
            lo, hi, unit = ranges[name]
            if not lo <= value <= hi:
                if unit == "rad":
                    raise InputError(f"--fix {name}={math.degrees(value):g}deg is outside the case's limits "
                                     f"[{math.degrees(lo):g}, {math.degrees(hi):g}] deg")
                raise InputError(f"--fix {name}={value:g} is outside the case's limits [{lo:g}, {hi:g}] {unit}")


def count(spec: TrimSpec) -> TrimSpec:
    """Refuse an over-determined specification, or an under-determined one without objective."""
    n_free, n_cond = len(spec.free), len(spec.targets)
    if n_cond > n_free:
        raise InputError(
            f"over-determined trim: {n_cond} conditions ({', '.join(spec.targets)}) for {n_free} free unknowns "
            f"({', '.join(spec.free) or 'none'}); unfix a variable or release a condition (--free)")
    if n_cond < n_free and spec.objective == "none":
        raise InputError(
            f"under-determined trim: {n_free} free unknowns ({', '.join(spec.free)}) for {n_cond} conditions; "
            f"fix {n_free - n_cond} more (--fix) or choose --objective min-control|min-fuel")
    return spec
