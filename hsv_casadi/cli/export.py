"""The ``export`` command: trim, then write the model for MPC code outside Python.

``hsv-casadi export --format casadi|c|acados|mat [trim options] [--dt 0.02s] --output DIR``
(:mod:`hsv_casadi.mpc.export`). ``--format`` here names what is written into DIR, created when
its parent exists (one that already holds an export needs ``--force``); stdout lists the files
written. No trim, no files (exit 1); a ``--dt`` the RK4 step
cannot take at the trim is refused by the library's check (``mpc.discretize.check_sample_time``).
"""

from __future__ import annotations

import argparse

from hsv_casadi.cli.conditions import solve_trim
from hsv_casadi.cli.options import check_output_directory, output_directory
from hsv_casadi.errors import InputError
from hsv_casadi.output.report import Report, format_table
from hsv_casadi.units import parse_quantity


def cmd_export(args: argparse.Namespace) -> tuple[Report, int]:
    from hsv_casadi.cli.reports import trim_report
    from hsv_casadi.mpc.export import export

    create = check_output_directory(args.output, "manifest.json", args.force)  # refused before any work
    dt = parse_quantity(args.dt, "time", "s", what="--dt")
    if not dt > 0.0:
        raise InputError(f"--dt {args.dt}: the sample time must be > 0 s")
    vehicle, model, tp = solve_trim(args)
    if not tp.converged:
        report = trim_report(vehicle, tp, None)
        report.error = f"no trim to export about: {tp.reason}"
        return report, 1
    with output_directory(args.output, create) as directory:
        out = export(model, tp, directory, args.format, dt=dt)
    rows = [[name, str((out.directory / name).stat().st_size)] for name in out.files]
    table = (f"exported ({args.format}) at Mach {tp.mach:g}, h = {tp.x[0]:.0f} ft, dt = {dt:g} s, "
             f"case {out.manifest['case']} (hash {out.manifest['case_hash']}), CasADi {out.manifest['casadi_version']}"
             f" into {out.directory}\n" + format_table(["file", "bytes"], rows))
    return Report(table, {"directory": str(out.directory), "files": list(out.files), "manifest": out.manifest}), 0


__all__ = ["cmd_export"]
