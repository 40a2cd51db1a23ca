"""The ``trim`` and ``linearize`` commands: flight-condition options and their parsing."""

from __future__ import annotations

import argparse
import re
from typing import Any

from hsv_casadi.cli.options import add_case_option, add_output_options, load_vehicle, parse_mach, parse_number
from hsv_casadi.errors import InputError
from hsv_casadi.flight import FlightCondition
from hsv_casadi.model.vehicle import VehicleModel
from hsv_casadi.output.report import Report
from hsv_casadi.parameters import Vehicle
from hsv_casadi.trim.result import TrimPoint
from hsv_casadi.trim.spec import TrimSpec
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
                     f"--mach and --dynamic-pressure, or --case-freestream (got: {', '.join(sorted(given)) or 'none'})")


def trim_spec(vehicle: Vehicle, condition: FlightCondition, args: argparse.Namespace) -> TrimSpec:
    from hsv_casadi.trim.spec import steady_spec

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
    try:
        return steady_spec(vehicle, condition, flight_path=gamma, load_factor=n, fix=fix, free=args.free,
                           targets=targets, objective=args.objective)
    except InputError as exc:
        raise InputError(cli_wording(str(exc))) from None


#: The library's argument names (steady_spec) as the CLI's flags.
_CLI_WORDS = (
    (re.compile(r"fix=\{'(\w+)': \.\.\.\}"), r"--fix \1"),
    (re.compile(r"fix\['(\w+)'\]"), r"--fix \1"),
    (re.compile(r"free=\('(\w+)',\)"), r"--free \1"),
    (re.compile(r"targets\['(\w+)'\]"), r"--target \1"),
    (re.compile(r"\bload_factor=?"), "--load-factor "),
    (re.compile(r"\bflight_path=\S+ rad \((\S+) deg\)"), r"--flight-path \1deg"),
    (re.compile(r"\bflight_path\b"), "--flight-path"),
    (re.compile(r"\bobjective='?([\w-]+)'?"), r"--objective \1"),
    (re.compile(r"\(free\)"), "(--free)"),
    (re.compile(r"\bmode='(\w+)'"), r"--mode \1"),
    (re.compile(r"\bdiagnosis='(\w+)'"), r"--diagnosis \1"),
    (re.compile(r"\bparams\['(\w+)'\]"), r"--param \1"),
    (re.compile(r"\bfix_T0\b"), "--fix T0"),
    (re.compile(r"\bpoint\['A_D'\]"), "--ad"),
    (re.compile(r"\bpoint\['(\w+)'\]"), lambda m: f"--{m.group(1).lower()}"),
    (re.compile(r"\bT0 in the operating point\b"), "--t0"),
    (re.compile(r"the operating point \(alpha, delta, A_D, T0, eta\)"),
     "the operating point (--alpha, --delta, --ad, --t0, --eta)"),
)


def cli_wording(message: str) -> str:
    """A steady_spec message in the CLI's terms (``fix={'h': ...}`` -> ``--fix h``)."""
    for pattern, repl in _CLI_WORDS:
        message = pattern.sub(repl, message)
    return message.replace("--load-factor  ", "--load-factor ").replace("--load-factor ,", "--load-factor,")


def _solve(args: argparse.Namespace) -> tuple[Vehicle, VehicleModel, TrimPoint]:
    from hsv_casadi.trim import TrimSession, trimmer_for

    vehicle = load_vehicle(args.case)
    condition = flight_condition(vehicle, args)
    spec = trim_spec(vehicle, condition, args)
    session = TrimSession(vehicle)
    model = session.model_for(condition)
    return vehicle, model, trimmer_for(model).trim(condition, spec)


def _cmd_trim(args: argparse.Namespace) -> tuple[Report, int]:
    from hsv_casadi.cli.analysis import check_plot, trim_plot
    from hsv_casadi.cli.reports import trim_report
    from hsv_casadi.linearize import linearize

    check_plot(args)
    vehicle, model, tp = _solve(args)
    lin = linearize(model, tp) if tp.converged else None
    trim_plot(args, lin, vehicle, f"{vehicle.name}: modes at the {tp.spec.mode} trim, {tp.condition.describe()}")
    return trim_report(vehicle, tp, lin), (0 if tp.converged else 1)


def _cmd_linearize(args: argparse.Namespace) -> tuple[Report, int]:
    from hsv_casadi.cli.reports import linear_report, trim_report
    from hsv_casadi.linearize import linearize

    vehicle, model, tp = _solve(args)
    if not tp.converged:
        # no linear model: the failure report in the chosen format, exit 1, no file
        report = trim_report(vehicle, tp, None)
        report.error = f"no trim to linearize about: {tp.reason}"
        return report, 1
    return linear_report(vehicle, tp, linearize(model, tp)), 0


def add_trim_commands(sub: Any) -> None:

    t = sub.add_parser("trim", help="trim at a flight condition (IPOPT) and show the linear modes",
                       description="Trim the vehicle at a flight condition: level flight by default, climb/descent "
                       "with --flight-path, pull-up with --load-factor, or a custom specification with --fix, "
                       "--free and --target. Exit code 1 with the physical reason when no trim exists.")
    add_case_option(t)
    add_condition_options(t)
    add_output_options(t, formats=("table", "json", "csv"), suffixes=".json, .csv, .npz, .mat")
    t.add_argument("--plot", metavar="FILE.png", default=None,
                   help="also draw the modes at the trim (pole map, one eigenvector bar chart per mode, like "
                        "Fig. 6) as PNG; needs the plot extra")
    t.set_defaults(handler=_cmd_trim)

    lz = sub.add_parser("linearize", help="trim, then write A, B (C = I, D = 0) with names and units",
                        description="Trim at the flight condition, then linearize there with algorithmic Jacobians. "
                        "--output writes JSON, NPZ, MATLAB .mat or CSV by the suffix.")
    add_case_option(lz)
    add_condition_options(lz)
    add_output_options(lz, formats=("table", "json", "csv"), suffixes=".json, .npz, .mat, .csv")
    lz.set_defaults(handler=_cmd_linearize)
