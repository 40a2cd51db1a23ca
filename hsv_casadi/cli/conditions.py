"""The flight-condition and trim-specification options of the commands that trim, and their parsing.

``trim``, ``linearize``, ``export`` and the analysis commands given a flight condition share
them: :func:`add_condition_options` registers them, :func:`flight_condition` and
:func:`trim_spec` turn them into the library's :class:`~hsv_casadi.flight.FlightCondition`
and :class:`~hsv_casadi.trim.TrimSpec`, and :func:`solve_trim` trims there.
"""

from __future__ import annotations

import argparse

from hsv_casadi.cli.arguments import FIX_UNITS, TARGET_UNITS
from hsv_casadi.cli.options import load_vehicle, parse_mach, parse_number
from hsv_casadi.errors import InputError
from hsv_casadi.flight import FlightCondition
from hsv_casadi.model import VehicleModel
from hsv_casadi.model.shared import shared_model
from hsv_casadi.parameters import Vehicle
from hsv_casadi.trim import TrimPoint, TrimSpec, steady_spec, trim
from hsv_casadi.units import parse_quantity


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
    model = shared_model(vehicle, freestream=condition.source)
    return vehicle, model, trim(model, condition, spec)


__all__ = ["flight_condition", "solve_trim", "trim_spec"]
