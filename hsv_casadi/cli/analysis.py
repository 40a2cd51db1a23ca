"""The analysis commands: ``modes``, ``zeros``, ``sensitivity`` and ``report`` (``derivatives`` is
:mod:`hsv_casadi.cli.derivatives`, which starts without the analysis package).

Each works at the case's operating point (the paper's, with --mach/--alpha/--delta/--ad/--t0/
--q/--eta/--eta-dot overrides) or at a trim: a flight condition (--altitude, --velocity,
--dynamic-pressure, --pressure/--temperature or --case-freestream) trims first with the trim
command's options (--flight-path, --load-factor, --fix, --free, --target, --objective), then
analyses there. docs/analysis.md describes the commands and what they compute.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from hsv_casadi.analysis import classify_modes, modal_analysis, paper_coordinates
from hsv_casadi.analysis.sensitivity import (
    SCALE_NAMES,
    LinearFamily,
    Sensitivity,
    family_at_trim,
    force_sensitivity,
    paper_point_family,
    scale_vector,
)
from hsv_casadi.analysis.zeros import STANDARD_CHANNELS, Zero, Zeros, transmission_zeros
from hsv_casadi.cli.options import (
    check_output_directory,
    output_directory,
    parse_number,
    readable,
)
from hsv_casadi.cli.plotting import check_plot, save_modes_plot, save_zeros_plot
from hsv_casadi.cli.reports import modes_report
from hsv_casadi.cli.where import Where, resolve
from hsv_casadi.derivatives import stability_derivatives
from hsv_casadi.errors import InputError
from hsv_casadi.flight import FreestreamMode
from hsv_casadi.linearize import LinearModel, linearize
from hsv_casadi.output import Report, format_table
from hsv_casadi.statespace import nonlinear_state_space, paper_state_space
from hsv_casadi.units import parse_quantity


def linear_model(where: Where, kind: str) -> LinearModel:
    """The linear model to analyse, in the paper's coordinates (dtau1 eta, dtau1 eta_dot)."""
    if kind == "paper":
        return paper_state_space(where.vehicle, stability_derivatives(where.model, where.point))
    if where.trim is None:
        where.model.evaluate(where.point)
        return nonlinear_state_space(where.model, where.point)
    return paper_coordinates(linearize(where.model, where.trim), where.vehicle.elastic.dtau1)


# --- derivatives ----------------------------------------------------------------------------

# --- modes ----------------------------------------------------------------------------------

def _fmt(v: float | None, fmt: str = "{:.4g}") -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)


def _pole_text(s: complex) -> str:
    return f"{s.real:.4g} ± j{abs(s.imag):.4g}" if s.imag else f"{s.real:.4g}"


def classification_table(lin: LinearModel) -> tuple[str, list[dict[str, Any]]]:
    """The classified modes as a table and as JSON rows."""
    cls = classify_modes(lin)
    plain = modal_analysis(lin)
    number = {complex(m.eigenvalue): i for i, m in enumerate(plain, 1)}
    body, rows = [], []
    for m in cls.modes:
        numbers = sorted({number[min(number, key=lambda t: abs(t - (s if s.imag >= 0 else s.conjugate())))]
                          for s in m.eigenvalues})
        poles = ", ".join(_pole_text(s) for s in m.eigenvalues if s.imag >= 0.0)
        share = ", ".join(f"{k} {v:.2f}" for k, v in m.participation.items())
        body.append([m.label, poles, _fmt(m.frequency), _fmt(m.damping_ratio),
                     m.frequency_definition, ", ".join(map(str, numbers)), share])
        rows.append({"kind": m.kind, "label": m.label,
                     "eigenvalues": [[s.real, s.imag] for s in m.eigenvalues],
                     "frequency_rad_per_s": m.frequency, "frequency_definition": m.frequency_definition,
                     "damping_ratio": m.damping_ratio, "participation": dict(m.participation),
                     "mode_numbers": numbers})
    header = ["class", "poles [rad/s]", "frequency [rad/s]", "zeta", "frequency definition", "mode #",
              "participation (height: h, u, theta; pitch: alpha, q; elastic: eta, eta_dot)"]
    return format_table(header, body), rows


def cmd_modes(args: argparse.Namespace) -> tuple[Report, int]:
    check_plot(args)
    where = resolve(args)
    lin = linear_model(where, args.model)
    source = ("set directly" if where.trim is None or where.trim.condition.source is FreestreamMode.FIXED
              else f"US 1976 at h = {where.trim.condition.altitude:,.0f} ft")
    report = modes_report(where.vehicle, where.point, lin, modal_analysis(lin), source)
    table, rows = classification_table(lin)
    head = f"Trimmed first, {where.describe()}\n" if where.trim is not None else ""
    report.table = (head + report.table + "\n\nClassified modes (by participation factors; 'mode #' refers to the "
                    "tables above; every frequency is the one its definition says):\n" + table)
    report.payload["classified_modes"] = rows
    report.payload.update(where.json())
    if args.plot is not None:
        save_modes_plot(args.plot, lin, f"{where.vehicle.name}: {lin.description}; {where.describe()}")
    return report, 0


# --- zeros ----------------------------------------------------------------------------------


def _channels(args: argparse.Namespace, default: list[tuple[tuple[str, ...], tuple[str, ...]]]
              ) -> list[tuple[tuple[str, ...], tuple[str, ...]]]:
    if not args.input and not args.output_signal:
        return default
    if not args.input or not args.output_signal:
        raise InputError("give both --input and --output-signal (e.g. --input delta --output-signal theta)")
    return [(tuple(args.input), tuple(args.output_signal))]


def _station(args: argparse.Namespace) -> float | None:
    if args.station is None:
        return None
    return parse_quantity(args.station, "length", "ft", what="--station")


def zero_rows(zeros: Zeros) -> list[dict[str, Any]]:
    return [{"real_rad_per_s": z.value.real, "imag_rad_per_s": z.value.imag, "abs_rad_per_s": abs(z.value),
             "damping_ratio": (-z.value.real / abs(z.value)) if z.value != 0 else None,
             "right_half_plane": z.right_half_plane, "cancels_pole": z.cancels_pole, "at_origin": z.at_origin}
            for z in zeros.zeros]


def _zero_flags(z: Zero) -> str:
    flags = []
    if z.at_origin:
        flags.append("at the origin")
    elif z.right_half_plane:
        flags.append("RIGHT HALF PLANE")
    if z.cancels_pole:
        flags.append("cancels a pole (decoupling)")
    return ", ".join(flags) or "-"


def cmd_zeros(args: argparse.Namespace) -> tuple[Report, int]:
    check_plot(args)
    where = resolve(args)
    lin = linear_model(where, args.model)
    v = where.vehicle
    default: list[tuple[tuple[str, ...], tuple[str, ...]]] = [((i,), (o,)) for i, o in STANDARD_CHANNELS]
    channels = _channels(args, default)
    station = _station(args)
    if station is not None:
        if not any("nz" in outs for _, outs in channels):
            raise InputError("--station applies to the output nz only; add --output-signal nz")
        if not 0.0 <= station <= v.geometry.length:
            raise InputError(f"--station {station:g} ft: a body station lies between the nose (0 ft) and the "
                             f"tail ({v.geometry.length:g} ft)")
    results = [transmission_zeros(lin, ins, outs, station_ft=station if "nz" in outs else None,
                                  x_cg_ft=v.geometry.x_cg, g=v.mass.g)
               for ins, outs in channels]
    parts = [f"Transmission zeros (Rosenbrock pencil, scipy QZ) of {lin.description}", where.describe(),
             "nz = (V0/g)(dq - dalpha_dot) + (l/g) dq_dot, l = x_cg - station [ft]; zeros in rad/s", ""]
    body, csv_rows, payload_channels = [], [], []
    for res in results:
        verdict = "non-minimum phase" if res.non_minimum_phase else "minimum phase"
        if not res.zeros:
            body.append([res.channel, "none", "", "", "", verdict])
        for z in res.zeros:
            s = z.value
            body.append([res.channel, f"{s.real:.6g}", f"{s.imag:.6g}", f"{abs(s):.6g}", _zero_flags(z), verdict])
            csv_rows.append([res.channel, s.real, s.imag, abs(s), z.right_half_plane, z.cancels_pole])
        payload_channels.append({"inputs": list(res.inputs), "outputs": list(res.outputs),
                                 "output_units": list(res.output_units), "station_ft": res.station_ft,
                                 "non_minimum_phase": res.non_minimum_phase, "zeros": zero_rows(res)})
    parts.append(format_table(["channel", "real [rad/s]", "imag [rad/s]", "|z| [rad/s]", "flags", "channel is"],
                              body))
    payload = {"case": v.name, "model": lin.description, "coordinates": lin.coordinates, **where.json(),
               "zero_unit": "rad/s", "channels": payload_channels,
               "poles": [[s.real, s.imag] for s in lin.eigenvalues()]}
    if args.plot is not None:
        if len(results) != 1:
            raise InputError("--plot draws one channel; choose it with --input and --output-signal")
        save_zeros_plot(args.plot, lin, results[0], f"{results[0].channel}: {lin.description}")
    return Report("\n".join(parts), payload, ["channel", "real_rad_per_s", "imag_rad_per_s", "abs_rad_per_s",
                                              "right_half_plane", "cancels_pole"], csv_rows), 0


# --- sensitivity ----------------------------------------------------------------------------

#: The largest force scale factor taken: far beyond any uncertainty, short of overflowing the model.
MAX_SCALE = 100.0


def parse_scales(texts: list[str]) -> dict[str, float]:
    out: dict[str, float] = {}
    for text in texts:
        if "=" not in text:
            raise InputError(f"--scale {text!r}: expected PART=FACTOR with PART one of {', '.join(SCALE_NAMES)}")
        name, value = (t.strip() for t in text.split("=", 1))
        if name not in SCALE_NAMES:
            raise InputError(f"--scale {text!r}: unknown part {name!r}; parts are {', '.join(SCALE_NAMES)}")
        if name in out:
            raise InputError(f"--scale {name} given twice; give each part once")
        factor = parse_number(f"--scale {name}", value)
        if not factor > 0.0:
            raise InputError(f"--scale {name}={value}: a scale factor must be positive")
        if factor > MAX_SCALE:
            raise InputError(f"--scale {name}={value}: at most {MAX_SCALE:g} (a factor on the {name} forces)")
        out[name] = factor
    return out


def family_for(where: Where, kind: str, retrim: bool) -> LinearFamily:
    if where.trim is None:
        if retrim:
            raise InputError("--retrim re-trims at the scaled forces: give a flight condition to trim at "
                             "(e.g. --mach 8 --altitude 85000ft); the case's point is not a trim")
        return paper_point_family(where.model, where.point, kind=kind)
    return family_at_trim(where.model, where.trim, kind=kind, retrim=retrim)


def sensitivity_table(result: Sensitivity) -> str:
    body = [[r.quantity, r.unit, r.nominal, r.scaled, _fmt(r.change_percent, "{:+.3f}"),
             _fmt(r.first_order_percent, "{:+.3f}")] for r in result.rows]
    return format_table(["quantity", "unit", "nominal", "scaled", "change [%]", "first order (AD) [%]"], body,
                        floatfmt="{:.6g}")


def cmd_sensitivity(args: argparse.Namespace) -> tuple[Report, int]:
    scales = parse_scales(args.scale)
    if not scales:
        raise InputError("give at least one --scale PART=FACTOR (e.g. --scale aero=0.9)")
    where = resolve(args)
    v = where.vehicle
    default: list[tuple[tuple[str, ...], tuple[str, ...]]] = [(("delta",), ("theta",))]
    channels = _channels(args, default)
    k = scale_vector(scales)
    res = force_sensitivity(family_for(where, args.model, args.retrim), k, channel=channels[0],
                            x_cg_ft=v.geometry.x_cg, g=v.mass.g, station_ft=_station(args))
    text = "\n".join([
        f"Force-uncertainty sensitivity: k_aero = {k[0]:g}, k_thrust = {k[1]:g}, k_exhaust = {k[2]:g}",
        f"{res.description}; {where.describe()}",
        "change: re-evaluated at the scaled forces" + (" (re-trimmed)" if res.retrim else " (point held)")
        + "; first order: eigenvalue derivatives y^H dA x / y^H x by AD at the held point; "
        "percent of the nominal value (a pole's magnitude for a real pole)",
        "frequencies: sqrt(|s1 s2|) of each pair (= omega_n for a complex pair)", "",
        sensitivity_table(res)])
    payload = {"case": v.name, "scales": dict(zip(SCALE_NAMES, map(float, k), strict=True)), "model": res.description,
               "retrim": res.retrim, **where.json(), "rows": [r.as_dict for r in res.rows],
               "eigenvalues": [[s.real, s.imag] for s in res.eigenvalues],
               "scaled_eigenvalues": [[s.real, s.imag] for s in res.scaled_eigenvalues],
               "eigenvalue_unit": "rad/s"}
    header = ["quantity", "unit", "nominal", "scaled", "change_percent", "first_order_percent"]
    csv_rows = [[r.quantity, r.unit, r.nominal, r.scaled, r.change_percent, r.first_order_percent] for r in res.rows]
    return Report(text, payload, header, csv_rows), 0


# --- report ---------------------------------------------------------------------------------

def cmd_report(args: argparse.Namespace) -> tuple[Report, int]:
    from hsv_casadi.plots.report import write_report  # the plot extra (see cli.plotting)

    create = check_output_directory(args.directory, "report.md", args.force)  # refused before any work
    sweep = None if args.sweep is None else Path(args.sweep)
    if args.sweep is not None:
        readable(args.sweep, "--sweep")
    if sweep is not None and not sweep.is_file():
        raise InputError(f"--sweep {sweep}: no such file")
    with output_directory(args.directory, create) as directory:
        result = write_report(directory, case=args.case, sweep=sweep)
    lines = [f"Reproduction report written to {result.page}", *(f"  {p}" for p in result.files)]
    return Report("\n".join(lines), {"page": str(result.page), "files": [str(p) for p in result.files],
                                     "summary": result.summary}), 0


__all__ = ["cmd_modes", "cmd_report", "cmd_sensitivity", "cmd_zeros"]
