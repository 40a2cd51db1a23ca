"""The ``trim`` and ``linearize`` commands (their options: :mod:`hsv_casadi.cli.conditions`)."""

from __future__ import annotations

import argparse

from hsv_casadi.cli.conditions import solve_trim
from hsv_casadi.cli.plotting import check_plot, save_modes_plot
from hsv_casadi.cli.reports import linear_report, trim_report
from hsv_casadi.linearize import linearize
from hsv_casadi.output import Report


def cmd_trim(args: argparse.Namespace) -> tuple[Report, int]:
    check_plot(args)
    vehicle, model, tp = solve_trim(args)
    lin = linearize(model, tp) if tp.converged else None
    if args.plot is not None and lin is not None:
        save_modes_plot(args.plot, lin, f"{vehicle.name}: modes at the {tp.spec.mode} trim, "
                        f"{tp.condition.describe()}", dtau1=vehicle.elastic.dtau1)
    return trim_report(vehicle, tp, lin), (0 if tp.converged else 1)


def cmd_linearize(args: argparse.Namespace) -> tuple[Report, int]:
    vehicle, model, tp = solve_trim(args)
    if not tp.converged:
        # no linear model: the failure report in the chosen format, exit 1, no file
        report = trim_report(vehicle, tp, None)
        report.error = f"no trim to linearize about: {tp.reason}"
        return report, 1
    return linear_report(vehicle, tp, linearize(model, tp)), 0


__all__ = ["cmd_linearize", "cmd_trim"]
