"""The flight-condition and trim-specification options of the commands that trim, and their parsing.

``trim``, ``linearize``, ``export`` and the analysis commands given a flight condition share
them: :func:`add_condition_options` registers them, :func:`flight_condition` and
:func:`trim_spec` turn them into the library's :class:`~hsv_casadi.flight.FlightCondition`
and :class:`~hsv_casadi.trim.TrimSpec`, and :func:`solve_trim` trims there.
"""

from __future__ import annotations

import argparse

from hsv_casadi.cli.options import load_vehicle, parse_mach, parse_number
from hsv_casadi.errors import InputError
from hsv_casadi.flight import FlightCondition
from hsv_casadi.model import VehicleModel, build_model
from hsv_casadi.parameters import Vehicle
from hsv_casadi.trim import TrimPoint, TrimSpec, steady_spec, trim
from hsv_casadi.units import parse_quantity

#: --fix names -> (dimension, default unit); None = dimensionless
FIX_UNITS = {
    "alpha": ("angle", "deg"), "theta": ("angle", "deg"), "delta": ("angle", "deg"),
    "q": ("angular_rate", "deg_per_s"), "eta": (None, "-"), "eta_dot": (None, "1/s"),
    "A_D": (None, "-"), "T0": ("temperature", "R"),
    # parsed so that the specification can say where they are set (the flight condition)
    "h": ("length", "ft"), "u": ("velocity", "ft_per_s"),
}
#: --target names -> (dimension, default unit)
TARGET_UNITS = {
    "h_dot": ("velocity", "ft_per_s"), "u_dot": ("acceleration", "ft_per_s2"),
    "alpha_dot": ("angular_rate", "deg_per_s"), "theta_dot": ("angular_rate", "deg_per_s"),
    "q_dot": ("angular_acceleration", "deg_per_s2"), "eta_dot": (None, "1/s"), "eta_ddot": (None, "1/s^2"),
}


def _names_with_units(table: dict[str, tuple[str | None, str]]) -> str:
    """``alpha [deg], ...``: each name with the unit a bare number is in."""
    return ", ".join(f"{n} [{u.replace('_per_', '/').replace('s2', 's^2')}]" for n, (_, u) in table.items()
                     if n not in ("h", "u"))


def _assignment(flag: str, text: str, table: dict[str, tuple[str | None, str]]) -> tuple[str, float]:
    if "=" not in text:
        raise InputError(f"{flag} {text!r}: expected NAME=VALUE (names: {', '.join(table)})")
    name, value = (t.strip() for t in text.split("=", 1))
    if name not in table:
        raise InputError(f"{flag} {text!r}: unknown name {name!r}; names are {', '.join(table)}")
    dimension, unit = table[name]
    if dimension is None:
        return name, parse_number(f"{flag} {name}", value)
    return name, parse_quantity(value, dimension, unit, what=f"{flag} {name}")


def add_condition_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("flight condition (one of: --mach with --altitude, --velocity with --altitude, "
                             "--mach with --dynamic-pressure, --mach with --pressure and --temperature "
                             "[and --velocity], or --case-freestream)")
    g.add_argument("--mach", help="free-stream Mach number")
    g.add_argument("--altitude", help="geometric altitude, US 1976 atmosphere, 0-86 km (bare number: ft; 25.9km)")
    g.add_argument("--velocity", help="true airspeed (bare number: ft/s; 2400m_per_s)")
    g.add_argument("--dynamic-pressure", help="q = rho V^2/2 (bare number: psf; 95kPa); sets the altitude")
    g.add_argument("--pressure", help="free-stream pressure set directly, with --mach and --temperature "
                   "(bare number: psf); optional --velocity sets V (else V = M sqrt(1.4 R T))")
    g.add_argument("--temperature", help="free-stream temperature set directly (bare number: R)")
    g.add_argument("--case-freestream", action="store_true",
                   help="the case file's freestream set directly (P, T, V), as the paper does; --mach keeps P, T, a")
    s = p.add_argument_group("trim specification")
    s.add_argument("--flight-path", default="0deg", help="flight-path angle gamma (bare number: deg), default 0")
    s.add_argument("--load-factor", default=None, help="steady pull-up at load factor n: q = g (n - cos gamma)/V")
    s.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                   help="fix a state or control; a bare number is in the unit shown: " + _names_with_units(FIX_UNITS)
                        + " (e.g. T0=2000R, A_D=0.3, alpha=-2deg)")
    s.add_argument("--free", action="append", default=[], metavar="CONDITION",
                   help="release a condition of the steady trim (e.g. u_dot for an accelerating point), or q "
                        "(then --target theta_dot=... sets the pitch rate)")
    s.add_argument("--target", action="append", default=[], metavar="NAME=VALUE",
                   help="set a derivative target; a bare number is in the unit shown: "
                        + _names_with_units(TARGET_UNITS) + " (e.g. u_dot=1ft_per_s2)")
    s.add_argument("--objective", choices=("min-control", "min-fuel", "none"), default=None,
                   help="for a trim with a free degree: min-control (closest to the case's nominal controls, "
                        "default) or min-fuel (least T0); none requires a square specification")


def flight_condition(vehicle: Vehicle, args: argparse.Namespace) -> FlightCondition:
    mach = None if args.mach is None else parse_mach(args.mach)
    alt = None if args.altitude is None else parse_quantity(args.altitude, "length", "ft", what="--altitude")
    vel = None if args.velocity is None else parse_quantity(args.velocity, "velocity", "ft_per_s", what="--velocity")
    qbar = None if args.dynamic_pressure is None else parse_quantity(
        args.dynamic_pressure, "pressure", "psf", what="--dynamic-pressure")
    P = None if args.pressure is None else parse_quantity(args.pressure, "pressure", "psf", what="--pressure")
    T = None if args.temperature is None else parse_quantity(args.temperature, "temperature", "R",
                                                             what="--temperature")
    given = {k for k, v in (("mach", mach), ("altitude", alt), ("velocity", vel), ("dynamic-pressure", qbar),
                            ("pressure", P), ("temperature", T)) if v is not None}
    if args.case_freestream and given - {"mach"}:
        raise InputError("--case-freestream sets the freestream directly; it takes only --mach besides")
    if given & {"pressure", "temperature"}:
        if not {"mach", "pressure", "temperature"} <= given or given - {"mach", "pressure", "temperature",
                                                                         "velocity", "altitude"}:
            raise InputError("a freestream set directly needs --mach, --pressure and --temperature "
                             "(optionally --velocity, and --altitude as a label); no --dynamic-pressure")
        assert mach is not None and P is not None and T is not None  # checked above
        return FlightCondition.from_freestream_values(mach, P, T, vel, altitude=alt)
    if args.case_freestream:
        if given - {"mach"}:
            raise InputError("--case-freestream sets the freestream directly; it takes only --mach besides")
        fs = vehicle.nominal.freestream if mach is None else vehicle.nominal.freestream.with_mach(mach)
        return FlightCondition.from_freestream(fs, altitude=vehicle.altitude or 0.0)
    if given == {"mach", "altitude"}:
        assert mach is not None and alt is not None
        return FlightCondition.from_mach_altitude(mach, alt)
    if given == {"velocity", "altitude"}:
        assert vel is not None and alt is not None
        return FlightCondition.from_velocity_altitude(vel, alt)
    if given == {"mach", "dynamic-pressure"}:
        assert mach is not None and qbar is not None
        return FlightCondition.from_mach_dynamic_pressure(mach, qbar)
    raise InputError("give the flight condition as --mach and --altitude, --velocity and --altitude, "
                     "--mach and --dynamic-pressure, --mach with --pressure and --temperature (a freestream set "
                     f"directly), or --case-freestream (got: {', '.join(sorted(given)) or 'none'})")


def trim_spec(vehicle: Vehicle, condition: FlightCondition, args: argparse.Namespace) -> TrimSpec:
    fix: dict[str, float] = {}
    targets: dict[str, float] = {}
    for text in args.fix:
        name, value = _assignment("--fix", text, FIX_UNITS)
        if name in fix:
            raise InputError(f"--fix {name} given twice; give each variable once")
        fix[name] = value
    for text in args.target:
        name, value = _assignment("--target", text, TARGET_UNITS)
        if name in targets:
            raise InputError(f"--target {name} given twice; give each condition once")
        targets[name] = value
    seen: set[str] = set()
    for name in args.free:
        if name in seen:
            raise InputError(f"--free {name} given twice")
        seen.add(name)
        if name in targets:
            raise InputError(f"--free {name} and --target {name}=... contradict each other: a released condition "
                             "has no target")
    gamma = parse_quantity(args.flight_path, "angle", "deg", what="--flight-path")
    n = None
    if args.load_factor is not None:
        n = parse_number("--load-factor", args.load_factor)
    return steady_spec(vehicle, condition, flight_path=gamma, load_factor=n, fix=fix, free=args.free,
                       targets=targets, objective=args.objective)


def solve_trim(args: argparse.Namespace) -> tuple[Vehicle, VehicleModel, TrimPoint]:
    """The case, the model of the condition's freestream mode, and the trim the options ask for."""
    vehicle = load_vehicle(args.case)
    condition = flight_condition(vehicle, args)
    spec = trim_spec(vehicle, condition, args)
    model = build_model(vehicle, freestream=condition.source)
    return vehicle, model, trim(model, condition, spec)


__all__ = ["FIX_UNITS", "TARGET_UNITS", "add_condition_options", "flight_condition", "solve_trim",
           "trim_spec"]
