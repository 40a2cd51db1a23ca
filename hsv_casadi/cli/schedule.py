"""The ``schedule`` command (docs/schedule.md): trims and Jacobians over Mach x altitude or Mach x
dynamic pressure, written as a schedule (NetCDF) that ``hsv_casadi.schedule.Schedule.load`` reads.

Exit 0 when the schedule is written (however many nodes failed to trim: they are masked), 1
when no node trims (nothing written), 2 for bad input (one line, nothing written).
"""

from __future__ import annotations

import argparse
import sys

from hsv_casadi.case_file import DEFAULT_CASE
from hsv_casadi.cli.options import cli_message, load_vehicle
from hsv_casadi.errors import InputError
from hsv_casadi.output import Report, format_table
from hsv_casadi.schedule import schedule
from hsv_casadi.sweep import runner
from hsv_casadi.sweep.grid import P_PARAMETERS, POINT_AXES, VEHICLE_PARAMETERS, parse_range
from hsv_casadi.units import parse_quantity

#: The API's argument names as the command's flags (for messages).
_FLAGS = {"mach": "--mach", "altitude": "--altitude", "dynamic_pressure": "--dynamic-pressure",
          "method": "--method", "output": "--output", "flight_path": "--flight-path", "params": "--param",
          "fix": "--fix", "objective": "--objective"}


def _pairs(texts: list[str], flag: str, known: dict[str, tuple[str | None, str]]) -> dict[str, float]:
    """``NAME=VALUE`` options, one value each, with units (bad input names the flag)."""
    out: dict[str, float] = {}
    for text in texts:
        name, _, value = (t.strip() for t in text.partition("="))
        if name not in known or not value:
            raise InputError(f"{flag} {text!r}: expected NAME=VALUE with NAME one of {', '.join(known)}")
        if name in out:
            raise InputError(f"{flag} {name} given twice; give it once")
        dim, unit = known[name]
        values = parse_range(value, dim, unit, what=f"{flag} {name}")
        if len(values) != 1:
            raise InputError(f"{flag} {name}={value}: a schedule takes one value (it is a grid over Mach and "
                             "altitude or dynamic pressure)")
        out[name] = values[0]
    return out


def cmd_schedule(args: argparse.Namespace) -> tuple[Report, int]:
    vehicle = load_vehicle(args.case)
    mach = parse_range(args.mach, None, "-", what="--mach")
    altitude = dynamic_pressure = None
    if args.dynamic_pressure is not None:
        dynamic_pressure = parse_range(args.dynamic_pressure, "pressure", "psf", what="--dynamic-pressure")
    else:
        altitude = parse_range(args.altitude, "length", "ft", what="--altitude")
    flight_path = parse_quantity(args.flight_path, "angle", "deg", what="--flight-path")
    params = _pairs(args.param, "--param", {**{k: (None, "-") for k in P_PARAMETERS},
                                            **{k: (v[1], v[2]) for k, v in VEHICLE_PARAMETERS.items()}})
    fix = _pairs(args.fix, "--fix", POINT_AXES)
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: at least 1")
    second = len(dynamic_pressure) if dynamic_pressure is not None else len(altitude or ())
    progress = runner.LogProgress(len(mach) * second, stream=getattr(args, "user_stderr", sys.stderr))
    try:
        result = schedule(vehicle if args.case is not None else DEFAULT_CASE, mach=mach, altitude=altitude,
                          dynamic_pressure=dynamic_pressure, method=args.method, flight_path=flight_path,
                          params=params, fix=fix, objective=args.objective, diagnosis=args.diagnosis,
                          workers=args.workers, output=args.schedule_output, progress=progress)
    except InputError as exc:
        message, name = cli_message(exc), exc.argument
        if name in _FLAGS and message.startswith(name):  # the schedule's own messages name its variables
            message = _FLAGS[name] + message[len(name):]
        raise InputError(message, argument=name) from None
    finally:
        progress.close()
    n1, n2 = result.shape
    trimmed = int(result.mask.sum())
    over = " x ".join(result.variables)
    rows = [[name, f"{nodes[0]:g}", f"{nodes[-1]:g}", len(nodes), "-" if unit == "1" else unit]
            for name, nodes, unit in zip(result.variables, result.grid, result.units(), strict=True)]
    masked = n1 * n2 - trimmed
    trimmed_text = f"all {trimmed} trimmed" if not masked else \
        f"{trimmed} trimmed (the cells around the other {masked} are masked)"
    table = "\n".join([
        f"schedule of {result.data.attrs.get('case', DEFAULT_CASE)} over {over}: {n1} x {n2} nodes, "
        f"{trimmed_text}, {result.method} interpolation",
        f"written to {args.schedule_output}",
        "",
        format_table(["variable", "from", "to", "nodes", "unit"], rows),
    ])
    payload = {"variables": list(result.variables), "shape": [n1, n2], "trimmed": trimmed,
               "method": result.method, "output": str(args.schedule_output),
               "grid": {name: [float(v) for v in nodes] for name, nodes in zip(result.variables, result.grid,
                                                                                strict=True)}}
    return Report(table, payload), 0


__all__ = ["cmd_schedule"]
