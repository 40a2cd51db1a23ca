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

from hsv_casadi.errors import Arg, InputError, literal
from hsv_casadi.flight import FlightCondition
from hsv_casadi.frozen import FrozenDict
from hsv_casadi.model.limits import ETA_DOT_MAX, Q_MAX, variable_bounds
from hsv_casadi.model.vehicle import CONTROLS, STATES
from hsv_casadi.names import TRIM_OBJECTIVES
from hsv_casadi.parameters import Vehicle

VARIABLES = STATES + CONTROLS
#: Conditions, in the order of the trim NLP's equality rows, with their target units.
CONDITIONS = ("speed", "h_dot", "u_dot", "alpha_dot", "theta_dot", "q_dot", "eta_dot", "eta_ddot")
CONDITION_UNITS = ("ft/s", "ft/s", "ft/s^2", "rad/s", "rad/s", "rad/s^2", "1/s", "1/s^2")
OBJECTIVES = TRIM_OBJECTIVES
#: What each reported margin measures (>= 0 holds) and its unit.
MARGIN_DEFINITIONS: dict[str, tuple[str, str]] = {
    "diffuser": ("M2 - (1 + diffuser_margin): started diffuser with a supersonic exit", "-"),
    "combustor": ("M3 - (1 + choke_margin): combustor not thermally choked", "-"),
    "plume": ("Pe/P_inf - (1 + plume_margin): under-expanded exhaust", "-"),
    "forebody": ("theta_L - theta_L_min: Newtonian fore-body", "deg"),
    "control_surface": ("alpha + delta - plate_deflection_min: Newtonian control surface", "deg"),
}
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
    user_fixed: tuple[str, ...] = ()  #: the variables the user fixed (beyond the mode's h, q)

    def __post_init__(self) -> None:
        # immutable and picklable like the results built from it
        object.__setattr__(self, "fixed", FrozenDict(dict(self.fixed)))
        object.__setattr__(self, "targets", FrozenDict(dict(self.targets)))

    @property
    def free(self) -> tuple[str, ...]:
        return tuple(v for v in VARIABLES if v not in self.fixed)

    @property
    def degrees_of_freedom(self) -> int:
        return len(self.free) - len(self.targets)


def steady_targets(speed: float, flight_path: float) -> dict[str, float]:
    """The condition targets of steady flight at ``speed`` [ft/s] and ``flight_path`` [rad]: the
    speed, the climb rate V sin(gamma), and every other rate 0."""
    return {"speed": speed, "h_dot": speed * math.sin(flight_path), "u_dot": 0.0, "alpha_dot": 0.0,
            "q_dot": 0.0, "eta_dot": 0.0, "eta_ddot": 0.0}


def steady_spec(vehicle: Vehicle, condition: FlightCondition, *, flight_path: float = 0.0,
                load_factor: float | None = None, fix: Mapping[str, float] | None = None,
                free: Iterable[str] = (), targets: Mapping[str, float] | None = None,
                objective: str | None = None) -> TrimSpec:
    """Level flight, climb/descent at ``flight_path`` [rad] or pull-up at ``load_factor``.

    ``objective`` chooses among trims when unknowns outnumber conditions (default
    ``min-control``); naming one for a square specification is refused.

    ``fix`` fixes further variables (internal units); ``free`` releases standard conditions
    (e.g. ``u_dot`` for an accelerating point) or the pitch rate ``q`` (then a ``theta_dot``
    target sets it); ``targets`` sets condition targets.
    """
    fix = dict(fix or {})
    targets_in = dict(targets or {})
    free = tuple(free)
    if objective is not None and objective not in OBJECTIVES:
        raise InputError(f"{{0}}: use one of {', '.join(OBJECTIVES)}", Arg("objective", value=objective))
    if not (math.isfinite(flight_path) and abs(flight_path) < math.pi / 2):
        deg = f"{math.degrees(flight_path):g}"
        raise InputError("{0}: must be within (-90, 90) deg",
                         Arg("flight_path", value=f"{flight_path!r} rad ({deg} deg)", fmt="s", shown=f"{deg}deg"))
    for name in fix:
        if name in ("h", "u"):
            raise InputError(f"{{0}}: {name} is set by the flight condition "
                             f"({'altitude' if name == 'h' else 'speed'}); give it there",
                             Arg("fix", name, form="entry"))
        if name not in FIXABLE:
            raise InputError(f"{{0}}: unknown name; fixable: {', '.join(FIXABLE)}", Arg("fix", name, form="entry"))
    free_vars = tuple(n for n in free if n in VARIABLES)
    free = tuple(n for n in free if n not in VARIABLES)
    for name in free_vars:
        if name != "q":
            raise InputError("{0}: only q, which steady flight fixes, can be freed"
                             + ("; h and u are the flight condition" if name in ("h", "u") else
                                f"; {name} is already free unless fix fixes it"), Arg("free", name, form="tuple"))
        if load_factor is not None:
            raise InputError("{0} contradicts {1}, which sets q", Arg("free", "q", form="tuple"), Arg("load_factor"))
        if "q" in fix:
            raise InputError("{0} and {1} contradict each other", Arg("free", "q", form="tuple"),
                             Arg("fix", "q", form="entry"))
    for name in (*free, *targets_in):
        if name not in CONDITIONS:
            raise InputError(f"condition {literal(repr(name))}: unknown; conditions are {', '.join(CONDITIONS)} "
                             "(and {0} releases the pitch rate)", Arg("free", "q", form="tuple"),
                             argument="targets" if name in targets_in else "free", key=name)
    if "speed" in free or "speed" in targets_in:
        raise InputError("the speed is set by the flight condition (its Mach number, velocity or dynamic pressure); "
                         "it can be neither released nor targeted",
                         argument="targets" if "speed" in targets_in else "free", key="speed")
    if "h_dot" in targets_in and flight_path != 0.0:
        raise InputError("{0} and {1} both set the climb rate; give one", Arg("targets", "h_dot"), Arg("flight_path"))
    for name, value in targets_in.items():
        _check_target(name, value, condition.velocity)

    V, g = condition.velocity, vehicle.mass.g
    fixed = {"h": condition.altitude}
    mode = "level" if flight_path == 0.0 else ("climb" if flight_path > 0 else "descent")
    if load_factor is not None:
        if not (math.isfinite(load_factor) and 0.0 < load_factor <= 10.0):
            raise InputError("{0}: the load factor must be in (0, 10]", Arg("load_factor", value=load_factor))
        q = g * (load_factor - math.cos(flight_path)) / V
        if "q" in fix and not math.isclose(fix["q"], q, rel_tol=1e-12, abs_tol=1e-15):
            raise InputError(f"{{0}} contradicts {{1}}: the pull-up needs q = {math.degrees(q):.6g} deg/s",
                             Arg("fix", "q", form="entry"), Arg("load_factor", value=load_factor, fmt="g"))
        fixed["q"] = q
        if q != 0.0:
            mode = "pull-up" if q > 0.0 else "push-over"
    elif "q" not in free_vars:
        fixed["q"] = fix.get("q", 0.0)
    fixed.update(fix)
    if free or free_vars or targets_in or "q" in fix:
        mode = "custom"
    if "q" in fixed and not abs(fixed["q"]) <= Q_MAX:
        source = () if load_factor is None else (Arg("load_factor", value=load_factor, fmt="g"),)
        raise InputError(f"pitch rate q = {math.degrees(fixed['q']):.6g} deg/s is outside +-{math.degrees(Q_MAX):g} "
                         "deg/s" + (" (from {0})" if source else ""), *source,
                         argument="load_factor" if source else "fix", key=None if source else "q")

    tg = steady_targets(V, flight_path)
    for name in free:
        if name not in tg:
            raise InputError(f"{{0}}: this trim does not hold {name}, so there is nothing to release",
                             Arg("free", name, form="tuple"))
        tg.pop(name)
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
                             f"at {fixed['eta_dot']:.6g} 1/s and d(eta)/dt targeted at {tg['eta_dot']:.6g} 1/s")
        del tg["eta_dot"]
    if "alpha" in fixed and "theta" in fixed and "h_dot" in tg:
        sin_gamma = tg["h_dot"] / V
        gamma_fixed = fixed["theta"] - fixed["alpha"]
        if not math.isclose(math.sin(gamma_fixed), sin_gamma, rel_tol=1e-9, abs_tol=1e-12):
            raise InputError(
                f"inconsistent specification: fixed theta - alpha = {math.degrees(gamma_fixed):.6g} deg but "
                f"the flight path needs {math.degrees(math.asin(max(-1, min(1, sin_gamma)))):.6g} deg")
        del tg["h_dot"]
    ordered = {name: tg[name] for name in CONDITIONS if name in tg}
    n_free = sum(1 for v in VARIABLES if v not in fixed)
    if objective is not None and objective != "none" and n_free == len(ordered):
        raise InputError("{0}: the specification is square (as many conditions as unknowns), so there is nothing "
                         "left to optimize; fix one variable fewer or drop the objective",
                         Arg("objective", value=objective))
    if objective is None:
        objective = "min-control" if n_free > len(ordered) else "none"
    spec = TrimSpec(fixed=fixed, targets=ordered, objective=objective, mode=mode, flight_path=flight_path,
                    load_factor=load_factor, user_fixed=tuple(fix))
    return validate(vehicle, condition, spec)


#: The display unit of each trim variable (values are internal: rad shown as deg).
DISPLAY_UNITS = {"h": "ft", "u": "ft/s", "alpha": "deg", "theta": "deg", "q": "deg/s", "eta": "-",
                 "eta_dot": "1/s", "delta": "deg", "A_D": "-", "T0": "R"}


def variable_ranges(vehicle: Vehicle, condition: FlightCondition) -> dict[str, tuple[float, float, str]]:
    """(lower, upper, display unit) of every trim variable, internal units: the NLP's bounds.

    The model's bounds (:func:`hsv_casadi.model.limits.variable_bounds`, the case's
    ``[limits]``) with the speed kept near the condition's (0.2 V to 1.5 V); the one table
    that the NLP bounds, fixed-value checks and margins all read.
    """
    bounds = variable_bounds(vehicle.limits, atmosphere=False)
    bounds["u"] = (0.2 * condition.velocity, 1.5 * condition.velocity)
    return {name: (lo, hi, DISPLAY_UNITS[name]) for name, (lo, hi) in bounds.items()}


def display_value(value: float, unit: str) -> str:
    """An internal value in the display unit of ``variable_ranges`` (rad shown as deg)."""
    return f"{math.degrees(value):.6g} {unit}" if unit in ("deg", "deg/s") else f"{value:.6g} {unit}".rstrip(" -")


def describe_fixed(vehicle: Vehicle, condition: FlightCondition, spec: TrimSpec,
                   names: Iterable[str] | None = None) -> str:
    """``h = 85000 ft, q = 0 deg/s, T0 = 1500 R``: the fixed values (or ``names`` of them)."""
    ranges = variable_ranges(vehicle, condition)
    return ", ".join(f"{n} = {display_value(spec.fixed[n], ranges[n][2])}"
                     for n in (spec.fixed if names is None else names))


def _check_target(name: str, value: float, V: float) -> None:
    """Targets must be finite and of flight-mechanics size (a guard against unit slips)."""
    limits = {"h_dot": V, "u_dot": 1e3, "alpha_dot": 1.0, "theta_dot": Q_MAX, "q_dot": 10.0,
              "eta_dot": ETA_DOT_MAX, "eta_ddot": 1e4}
    unit = CONDITION_UNITS[CONDITIONS.index(name)]
    if not (math.isfinite(value) and abs(value) <= limits[name]):
        raise InputError(f"{{0}} = {value:g} {unit}: outside +-{limits[name]:g} {unit}", Arg("targets", name))


def validate(vehicle: Vehicle, condition: FlightCondition, spec: TrimSpec) -> TrimSpec:
    """Check a specification against the flight condition and the limits, then count it.

    Every spec is checked, hand-built ones too: h must be fixed at the condition's altitude
    and the speed targeted at its speed (the result reports that condition), fixed values
    must lie within the trim limits, and conditions are counted against unknowns.
    """
    if not math.isclose(spec.fixed.get("h", math.nan), condition.altitude, rel_tol=1e-12, abs_tol=1e-9):
        raise InputError(f"the specification must fix h at the flight condition's altitude "
                         f"{condition.altitude:g} ft (it fixes h = {spec.fixed.get('h')})")
    if not math.isclose(spec.targets.get("speed", math.nan), condition.velocity, rel_tol=1e-12):
        raise InputError(f"the specification must target the flight condition's speed {condition.velocity:g} ft/s "
                         f"(it targets {spec.targets.get('speed')})")
    unknown = [k for k in spec.fixed if k not in VARIABLES] + [k for k in spec.targets if k not in CONDITIONS]
    if unknown:
        raise InputError(f"unknown names in the specification: {', '.join(unknown)}")
    ranges = variable_ranges(vehicle, condition)
    for name, value in spec.fixed.items():
        lo, hi, unit = ranges[name]
        if not (math.isfinite(value) and lo <= value <= hi):
            raise InputError(f"{{0}} = {display_value(value, unit)} is outside the trim limits "
                             f"[{display_value(lo, unit)}, {display_value(hi, unit)}]", Arg("fix", name))
    if spec.objective not in OBJECTIVES:
        raise InputError(f"objective {spec.objective!r}: use one of {', '.join(OBJECTIVES)}", argument="objective")
    return count(spec)


def count(spec: TrimSpec) -> TrimSpec:
    """Refuse an over-determined specification, or an under-determined one without objective."""
    n_free, n_cond = len(spec.free), len(spec.targets)
    if n_cond > n_free:
        raise InputError(
            f"over-determined trim: {n_cond} conditions ({', '.join(spec.targets)}) for {n_free} free unknowns "
            f"({', '.join(spec.free) or 'none'}); unfix a variable or release a condition ({{0}})", Arg("free"),
            argument=None)
    if n_cond < n_free and spec.objective == "none":
        raise InputError(
            f"under-determined trim: {n_free} free unknowns ({', '.join(spec.free)}) for {n_cond} conditions; "
            f"fix {n_free - n_cond} more or choose {{0}} or 'min-fuel'", Arg("objective", value="min-control"),
            argument=None)
    return spec
