"""The ``derivatives`` command: Table 5 at the case's point, an overridden one, or a trim. Its
own module, so that it starts without the analysis package (see :mod:`hsv_casadi.cli.where`)."""

from __future__ import annotations

import argparse

from hsv_casadi.cli.reports import derivatives_report
from hsv_casadi.cli.where import resolve
from hsv_casadi.derivatives import stability_derivatives
from hsv_casadi.output import Report


def cmd_derivatives(args: argparse.Namespace) -> tuple[Report, int]:
    """Table 5 at the case's point, an overridden one, or a trim."""
    where = resolve(args)
    report = derivatives_report(where.vehicle, stability_derivatives(where.model, where.point))
    if where.trim is not None:
        report.table = f"Trimmed first, {where.describe()}\n" + report.table
        report.payload.update(where.json())
    return report, 0


__all__ = ["cmd_derivatives"]
