"""Build the printable/serialisable reports of the CLI commands from result objects.

Every table states its units; every JSON scalar key carries its unit (CONVENTIONS.md).
"""

from __future__ import annotations

import math

import numpy as np

from hsv_casadi.analysis import Mode
from hsv_casadi.derivatives import Derivatives
from hsv_casadi.export import Report, format_table
from hsv_casadi.linearize import LinearModel
from hsv_casadi.parameters import OperatingPoint, Vehicle


def point_json(point: OperatingPoint) -> dict:
    fs = point.freestream
    return {
        "mach": fs.mach,
        "alpha_deg": math.degrees(point.alpha),
        "q_deg_per_s": math.degrees(point.q),
        "eta": point.eta,
        "eta_dot_per_s": point.eta_dot,
        "delta_deg": math.degrees(point.controls.delta),
        "A_D": point.controls.A_D,
        "T0_R": point.controls.T0,
        "P_inf_psf": fs.pressure,
        "T_inf_R": fs.temperature,
        "V_inf_ft_per_s": fs.velocity,
        "a_inf_ft_per_s": fs.speed_of_sound,
    }


def point_header(vehicle: Vehicle, point: OperatingPoint) -> str:
    fs, c = point.freestream, point.controls
    return (f"case {vehicle.name}: M = {fs.mach:g}, alpha = {math.degrees(point.alpha):.4g} deg, "
            f"delta = {math.degrees(c.delta):.4g} deg, A_D = {c.A_D:g}, T0 = {c.T0:g} R\n"
            f"freestream (set directly): P_inf = {fs.pressure:g} psf, T_inf = {fs.temperature:g} R, "
            f"V_inf = {fs.velocity:.6g} ft/s, a_inf = V/M = {fs.speed_of_sound:.6g} ft/s")


def derivatives_report(vehicle: Vehicle, d: Derivatives) -> Report:
    rows = d.table5()
    header = ["derivative", "unit", "aero", "thrust", "exhaust", "total"]
    body = [[r["name"], r["unit"], r["aero"], r["thrust"], r["exhaust"], r["total"]] for r in rows]
    table = "\n".join([
        "Stability and control derivatives (Chavez & Schmidt 1994, Table 5 layout), algorithmic Jacobians",
        point_header(vehicle, d.point),
        "units: forces per ft of width (lb/ft), moments and generalized force ft*lb/ft (the paper's 'lb'); "
        "per unit Mach, per deg, per deg/s, per unit A_D, per R",
        "",
        format_table(header, body),
    ])
    payload = {
        "case": vehicle.name,
        "operating_point": point_json(d.point),
        "derivatives": {r["name"]: {k: r[k] for k in ("aero", "thrust", "exhaust", "total", "unit")} for r in rows},
    }
    return Report(table, payload, header, body)


def _fmt_time(t: float | None) -> str:
    return "-" if t is None else f"{t:.4g}"


def modes_report(vehicle: Vehicle, point: OperatingPoint, lin: LinearModel, modes: list[Mode]) -> Report:
    eig = np.linalg.eigvals(lin.A)
    eig = eig[np.lexsort((eig.imag, np.abs(eig)))]
    header = ["mode", "real [rad/s]", "imag [rad/s]", "omega_n [rad/s]", "zeta", "t_double [s]", "t_half [s]",
              "stability"]
    body = []
    for i, m in enumerate(modes, 1):
        s = m.eigenvalue
        body.append([str(i), s.real, (f"±{s.imag:.6g}" if m.is_pair else "0"), m.natural_frequency,
                     ("-" if math.isnan(m.damping_ratio) else f"{m.damping_ratio:.4g}"),
                     _fmt_time(m.time_to_double), _fmt_time(m.time_to_half), m.stability])
    units = modes[0].display_units if modes else ()
    vec_header = ["state [unit]", *(f"mode {i}" for i in range(1, len(modes) + 1))]
    vec_body = []
    for j, (name, unit) in enumerate(zip(lin.states, units)):
        row = [f"{name} [{unit}]"]
        for m in modes:
            v = m.eigenvector[j]
            row.append(f"{v.real:.4g}" if not m.is_pair else f"{abs(v):.4g}∠{math.degrees(np.angle(v)):.0f}°")
        vec_body.append(row)
    table = "\n".join([
        f"Open-loop modes: {lin.description}",
        point_header(vehicle, point),
        "",
        format_table(header, body),
        "",
        "Eigenvectors (largest component = 1; complex entries as magnitude∠phase):",
        format_table(vec_header, vec_body),
    ])
    payload = {
        "case": vehicle.name,
        "operating_point": point_json(point),
        "model": lin.description,
        "eigenvalues": [[float(s.real), float(s.imag)] for s in eig],
        "eigenvalue_unit": "rad/s",
        "modes": [
            {
                "eigenvalue": [m.eigenvalue.real, m.eigenvalue.imag],
                "natural_frequency_rad_per_s": m.natural_frequency,
                "damping_ratio": None if math.isnan(m.damping_ratio) else m.damping_ratio,
                "time_to_double_s": m.time_to_double,
                "time_to_half_s": m.time_to_half,
                "stability": m.stability,
                "eigenvector": {
                    name: {"re": float(v.real), "im": float(v.imag), "unit": unit}
                    for name, unit, v in zip(lin.states, m.display_units, m.eigenvector)
                },
            }
            for m in modes
        ],
    }
    csv_header = ["real_rad_per_s", "imag_rad_per_s", "natural_frequency_rad_per_s", "damping_ratio"]
    csv_rows = [[float(s.real), float(s.imag), float(abs(s)),
                 (float(-s.real / abs(s)) if abs(s) > 1e-9 else "")] for s in eig]
    return Report(table, payload, csv_header, csv_rows, {"A": lin.A, "B": lin.B, "eigenvalues": eig})
