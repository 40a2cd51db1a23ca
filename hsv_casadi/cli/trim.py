"""The ``trim`` and ``linearize`` commands (their options: :mod:`hsv_casadi.cli.conditions`)."""

from __future__ import annotations

import argparse
from typing import Any

from hsv_casadi.cli.conditions import add_condition_options, solve_trim
from hsv_casadi.cli.options import add_case_option, add_output_options
from hsv_casadi.cli.plotting import check_plot, save_modes_plot
from hsv_casadi.cli.reports import linear_report, trim_report
from hsv_casadi.linearize import linearize
from hsv_casadi.output import Report


def _cmd_trim(args: argparse.Namespace) -> tuple[Report, int]:
    check_plot(args)
    vehicle, model, tp = solve_trim(args)
    lin = linearize(model, tp) if tp.converged else None
    if args.plot is not None and lin is not None:
        save_modes_plot(args.plot, lin, f"{vehicle.name}: modes at the {tp.spec.mode} trim, "
                        f"{tp.condition.describe()}", dtau1=vehicle.elastic.dtau1)
    return trim_report(vehicle, tp, lin), (0 if tp.converged else 1)


def _cmd_linearize(args: argparse.Namespace) -> tuple[Report, int]:
    vehicle, model, tp = solve_trim(args)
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


__all__ = ["add_trim_commands"]
