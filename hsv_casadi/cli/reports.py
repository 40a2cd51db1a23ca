"""Build the printable/serialisable reports of the CLI commands from result objects.

Every table states its units; every JSON scalar key carries its unit, and every saved A/B
its signal names, units and coordinates (docs/conventions.md). Reports receive physics from
the result objects; they convert units and lay out, and compute nothing.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from hsv_casadi.derivatives import Derivatives
from hsv_casadi.flight import FlightCondition, FreestreamMode
from hsv_casadi.linearize import LinearModel, sorted_eigenvalues
from hsv_casadi.model.vehicle import CONTROL_UNITS, CONTROLS, STATE_UNITS, STATES
from hsv_casadi.output.report import Report, format_table
from hsv_casadi.parameters import EvaluationPoint, Vehicle
from hsv_casadi.trim import RESIDUAL_TOLERANCE
from hsv_casadi.trim.result import TrimPoint, margin_info
from hsv_casadi.trim.spec import CONDITIONS, TrimSpec, describe_fixed

if TYPE_CHECKING:
    from hsv_casadi.analysis import Mode


def point_json(point: EvaluationPoint) -> dict:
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


def point_header(vehicle: Vehicle, point: EvaluationPoint, source: str = "set directly") -> str:
    """The evaluation point in two lines; ``source`` says where its freestream comes from (``set
    directly`` as the paper does, or the atmosphere at a trim's altitude)."""
    fs, c = point.freestream, point.controls
    return (f"case {vehicle.name}: M = {fs.mach:g}, alpha = {math.degrees(point.alpha):.4g} deg, "
            f"delta = {math.degrees(c.delta):.4g} deg, A_D = {c.A_D:g}, T0 = {c.T0:g} R\n"
            f"freestream ({source}): P_inf = {fs.pressure:g} psf, T_inf = {fs.temperature:g} R, "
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
    arrays = {"names": np.array([r["name"] for r in rows]), "units": np.array([r["unit"] for r in rows]),
              **{part: np.array([r[part] for r in rows]) for part in ("aero", "thrust", "exhaust", "total")}}
    return Report(table, payload, header, body, arrays)


def _fmt_time(t: float | None) -> str:
    return "-" if t is None else f"{t:.4g}"


def signal_arrays(lin: LinearModel) -> dict[str, np.ndarray]:
    """A, B with their signal names, units and coordinates, for .npz/.mat files."""
    return {"A": lin.A, "B": lin.B, "states": np.array(lin.state_names), "state_units": np.array(lin.state_units),
            "controls": np.array(lin.input_names), "control_units": np.array(lin.input_units),
            "coordinates": np.array(lin.coordinates), "eigenvalues": sorted_eigenvalues(lin.A)}


def signal_json(lin: LinearModel) -> dict[str, object]:
    """The same for JSON."""
    return {"states": list(lin.state_names), "state_units": list(lin.state_units), "controls": list(lin.input_names),
            "control_units": list(lin.input_units), "coordinates": lin.coordinates, "A": lin.A, "B": lin.B}


def mode_table(modes: list[Mode]) -> str:
    header = ["mode", "real [rad/s]", "imag [rad/s]", "omega_n [rad/s]", "zeta", "t_double [s]", "t_half [s]",
              "stability"]
    body = []
    for i, m in enumerate(modes, 1):
        s = m.eigenvalue
        body.append([str(i), s.real, (f"±{s.imag:.6g}" if m.is_pair else "0"), m.natural_frequency,
                     ("-" if math.isnan(m.damping_ratio) else f"{m.damping_ratio:.4g}"),
                     _fmt_time(m.time_to_double), _fmt_time(m.time_to_half), m.stability])
    return format_table(header, body)


def modes_report(vehicle: Vehicle, point: EvaluationPoint, lin: LinearModel, modes: list[Mode],
                 source: str = "set directly") -> Report:
    eig = sorted_eigenvalues(lin.A)
    units = modes[0].display_units if modes else ()
    vec_header = ["state [unit]", *(f"mode {i}" for i in range(1, len(modes) + 1))]
    vec_body = []
    for j, (name, unit) in enumerate(zip(lin.state_names, units, strict=False)):  # no modes: no units, no rows
        row = [f"{name} [{unit}]"]
        for m in modes:
            v = m.eigenvector[j]
            row.append(f"{v.real:.4g}" if not m.is_pair else f"{abs(v):.4g}∠{math.degrees(np.angle(v)):.0f}°")
        vec_body.append(row)
    table = "\n".join([
        f"Open-loop modes: {lin.description}",
        point_header(vehicle, point, source),
        "",
        mode_table(modes),
        "",
        "Eigenvectors (largest component = 1; complex entries as magnitude∠phase):",
        format_table(vec_header, vec_body),
    ])
    payload = {
        "case": vehicle.name,
        "operating_point": point_json(point),
        "model": lin.description,
        **signal_json(lin),
        "eigenvalue_order": EIGENVALUE_ORDER,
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
                    for name, unit, v in zip(lin.state_names, m.display_units, m.eigenvector, strict=True)
                },
            }
            for m in modes
        ],
    }
    csv_header = ["real_rad_per_s", "imag_rad_per_s", "natural_frequency_rad_per_s", "damping_ratio"]
    csv_rows = [[float(s.real), float(s.imag), float(abs(s)),
                 (float(-s.real / abs(s)) if abs(s) > 1e-9 else "")] for s in eig]
    return Report(table, payload, csv_header, csv_rows, signal_arrays(lin))


#: How every eigenvalue list is ordered (docs/conventions.md).
EIGENVALUE_ORDER = "decreasing real part, then decreasing imaginary part"


def condition_json(c: FlightCondition) -> dict[str, object]:
    return {
        "source": str(c.source),
        "mach": c.mach,
        "altitude_ft": c.altitude,
        "velocity_ft_per_s": c.velocity,
        "pressure_psf": c.pressure,
        "temperature_R": c.temperature,
        "density_slug_per_ft3": c.density,
        "speed_of_sound_ft_per_s": c.speed_of_sound,
        "dynamic_pressure_air_gamma_psf": c.dynamic_pressure,
    }


def trim_values(tp: TrimPoint) -> list[tuple[str, str, float, str]]:
    """(json key, label, value, unit) of the trimmed states and controls, display units."""
    d = math.degrees
    V = tp.condition.velocity
    return [
        ("alpha_deg", "alpha", d(tp.alpha), "deg"),
        ("theta_deg", "theta", d(tp.theta), "deg"),
        ("flight_path_deg", "flight path", d(tp.theta - tp.alpha), "deg"),
        ("q_deg_per_s", "q", d(tp.q), "deg/s"),
        ("delta_deg", "delta", d(tp.delta), "deg"),
        ("A_D", "A_D", tp.A_D, "-"),
        ("T0_R", "T0", tp.T0, "R"),
        ("eta", "eta", tp.eta, "- (ramp slopes change by eta deg)"),
        ("eta_dot_per_s", "eta_dot", tp.eta_dot, "1/s"),
        ("u_ft_per_s", "u (body axis)", tp.body_speed, "ft/s"),
        ("V_ft_per_s", "V", V, "ft/s"),
        ("h_ft", "h", tp.h, "ft"),
        ("thrust_lbf_per_ft", "thrust", tp.thrust, "lbf/ft"),
        ("q_inf_vehicle_gamma_psf", "q_inf (vehicle gamma)", tp.dynamic_pressure_vehicle_gamma, "psf"),
        *([("load_factor", "load factor n", tp.spec.load_factor, "-")] if tp.spec.load_factor is not None else []),
    ]


_RATES = (  # name, index in xdot, display unit, key unit, factor, target condition
    ("h_dot", 0, "ft/s", "ft_per_s", 1.0, "h_dot"),
    ("u_dot", 1, "ft/s^2", "ft_per_s2", 1.0, "u_dot"),
    ("alpha_dot", 2, "deg/s", "deg_per_s", 180 / math.pi, "alpha_dot"),
    ("theta_dot", 3, "deg/s", "deg_per_s", 180 / math.pi, "theta_dot"),
    ("q_dot", 4, "deg/s^2", "deg_per_s2", 180 / math.pi, "q_dot"),
    ("eta_dot", 5, "1/s", "per_s", 1.0, "eta_dot"),
    ("eta_ddot", 6, "1/s^2", "per_s2", 1.0, "eta_ddot"),
)


def rate_rows(tp: TrimPoint) -> list[dict[str, object]]:
    """Every state derivative at the point with its target (or 'free' where released)."""
    rows = []
    for name, i, unit, key_unit, fac, cond in _RATES:
        target = tp.spec.targets.get(cond)
        if cond == "theta_dot" and target is None and "q" in tp.spec.fixed:
            target = tp.spec.fixed["q"]  # theta_dot = q identically
        if cond == "eta_dot" and target is None and "eta_dot" in tp.spec.fixed:
            target = tp.spec.fixed["eta_dot"]
        rows.append({"name": name, "value": float(tp.xdot[i] * fac), "unit": unit, "key_unit": key_unit,
                     "target_value": None if target is None else float(target * fac),
                     "target": "free" if target is None else f"{target * fac:.6g}"})
    return rows


def _quantity(tp: TrimPoint, name: str) -> tuple[str, float | None]:
    """The physical quantity behind a margin, from the trim's stations, checks and state."""
    st, ch, d = tp.stations, tp.checks, math.degrees
    table: dict[str, tuple[str, float | None]] = {
        "inlet_supersonic": ("M1", st["M1"]),
        "diffuser_started": ("M2", st["M2"]),
        "combustor_unchoked": ("M3", st["M3"]),
        "plume_underexpanded": ("Pe/P_inf", ch["pressure_ratio"]),
        "forebody_compression": ("theta_L [deg]", d(ch["theta_L"])),
        "forebody_below_normal": ("theta_L [deg]", d(ch["theta_L"])),
        "control_surface_compression": ("alpha + delta [deg]", d(ch["plate_deflection"])),
        "altitude_above_floor": ("h [ft]", tp.h),
        "altitude_below_ceiling": ("h [ft]", tp.h),
    }
    if name in table:
        return table[name]
    var = name.rsplit("_", 1)[0]
    value = tp.value(var)
    return (f"{var} [deg]", d(value)) if var in ("alpha", "delta") else (var, value)


def margin_rows(tp: TrimPoint) -> list[dict[str, object]]:
    """One row per margin (the same set at every trim): the quantity, the margin (>= 0 holds)
    in display units, the unit and the definition."""
    rows: list[dict[str, object]] = []
    for name, value in tp.margins.items():
        definition, unit = margin_info(name)
        shown, shown_unit = (math.degrees(value), "deg") if unit == "rad" else (value, unit)
        quantity, q_value = _quantity(tp, name)
        rows.append({"name": name, "quantity": quantity, "value": q_value, "margin": shown, "unit": shown_unit,
                     "definition": definition, "key": f"{name}_{_unit_key(shown_unit)}"})
    return rows


def _unit_key(unit: str) -> str:
    """A unit as a key suffix: deg, R, ft, dimensionless as 'nd'."""
    return {"-": "nd", "deg": "deg", "R": "R", "ft": "ft"}[unit]


def _released(spec: TrimSpec) -> list[str]:
    return [c for c in CONDITIONS if c not in spec.targets and c != "theta_dot"]


def _shown_fixed(tp: TrimPoint) -> list[str]:
    """The fixed variables worth printing: with a freestream set directly the altitude state is a
    placeholder (0 ft, the freestream does not depend on it), so it is left out."""
    direct = tp.condition.source is FreestreamMode.FIXED
    return [n for n in tp.spec.fixed if not (direct and n == "h")]


def _rate_shown(tp: TrimPoint, row: dict[str, object]) -> object:
    """A rate as the table shows it: its target where the scaled residual of its condition is
    within the residual floor (docs/conventions.md §4), so round-off (u_dot = 9.6e-14) reads as
    what it is; JSON keeps every digit."""
    name, target = str(row["name"]), row["target_value"]
    residual = tp.residual.get(name)
    if target is not None and residual is not None and abs(residual) <= RESIDUAL_TOLERANCE:
        return target
    return row["value"]


def _below_floor(vehicle: Vehicle, tp: TrimPoint, key: str, value: float) -> float:
    """A rate state of the values table, q [deg/s] or eta_dot [1/s], as 0 where its scaled size is
    within the residual floor (q V/g and eta_dot/omega1, the scales of theta_dot and eta_dot in
    docs/conventions.md §4): eta_dot = -2.5e-30 is round-off. The other values as they are."""
    if key == "q_deg_per_s":
        scaled = math.radians(value) * tp.condition.velocity / vehicle.mass.g
    elif key == "eta_dot_per_s":
        scaled = value / vehicle.elastic.omega
    else:
        return value
    return 0.0 if abs(scaled) <= RESIDUAL_TOLERANCE else value


def _modes(lin: LinearModel) -> list[Mode]:
    """The trim's modes (the analysis package, with scipy.linalg, imported only for a report
    that shows them: ``derivatives`` starts without it)."""
    from hsv_casadi.analysis import modal_analysis

    return modal_analysis(lin)


def trim_report(vehicle: Vehicle, tp: TrimPoint, lin: LinearModel | None) -> Report:
    c = tp.condition
    src = ("US 1976 atmosphere" if c.source is FreestreamMode.ATMOSPHERE else "freestream set directly")
    head = [
        f"{tp.spec.mode.capitalize()} trim of {vehicle.name} at {c.describe()} ({src})",
        f"freestream: P = {c.pressure:.5g} psf, T = {c.temperature:.5g} R, a = {c.speed_of_sound:.6g} ft/s, "
        f"V = {c.velocity:.6g} ft/s, q = rho V^2/2 = {c.dynamic_pressure:.5g} psf",
        f"status: {tp.status}" + ("" if tp.converged else f": {tp.reason}"),
        f"scaled model residual {tp.residual_norm:.2e} (converged means <= 1e-9); solver {tp.method}: "
        f"{tp.solver_status}, {tp.iterations} iterations, {tp.wall_time * 1e3:.1f} ms",
        f"objective: {tp.spec.objective if tp.spec.degrees_of_freedom else 'none (square specification)'}; "
        f"fixed: {describe_fixed(vehicle, tp.condition, tp.spec, _shown_fixed(tp))}; "
        f"released: {', '.join(_released(tp.spec)) or 'none'}",
    ]
    if not tp.converged:
        head.append("values below are the best point found, NOT a trim")
    values = format_table(["quantity", "value", "unit"],
                          [[lab, _below_floor(vehicle, tp, key, val), unit] for key, lab, val, unit in trim_values(tp)])
    st = tp.stations
    stations = format_table(
        ["station", "M [-]", "P [psf]", "T [R]"],
        [[name, st[f"M{k}"], st[f"P{k}"], st[f"T{k}"]] for name, k in
         (("1 diffuser inlet", "1"), ("2 combustor inlet", "2"), ("3 combustor exit", "3"), ("e engine exit", "e"))])
    rates = rate_rows(tp)
    rate_table = format_table(["rate", "value", "target", "unit"],
                              [[r["name"], _rate_shown(tp, r), r["target"], r["unit"]] for r in rates])
    mrows = margin_rows(tp)
    margins = format_table(
        ["constraint", "quantity", "value", "margin (>= 0 holds)", "unit"],
        [[r["name"], r["quantity"], r["value"], r["margin"], r["unit"]] for r in mrows])
    parts = [*head, "", values, "", "Rates at the point (f evaluated there; target 'free' = released)", rate_table,
             "", "Engine stations", stations, "", "Constraints", margins]
    payload: dict[str, Any] = {
        "status": tp.status,
        "case": vehicle.name,
        "mode": tp.spec.mode,
        "objective": tp.spec.objective if tp.spec.degrees_of_freedom else "none",
        "flight_condition": condition_json(c),
        **{key: val for key, _, val, _ in trim_values(tp)},
        "stations": {**{k: v for k, v in st.items() if k[0] == "M"},
                     **{f"{k}_psf": v for k, v in st.items() if k[0] == "P"},
                     **{f"{k}_R": v for k, v in st.items() if k[0] == "T"}},
        "load_factor": tp.spec.load_factor,
        "rates": {f"{r['name']}_{r['key_unit']}": r["value"] for r in rates},
        "targets": {f"{r['name']}_{r['key_unit']}": r["target_value"] for r in rates if r["target_value"] is not None},
        "margins": {r["name"]: {k: r[k] for k in ("quantity", "value", "margin", "unit", "definition")}
                    for r in mrows},
        "active_constraints": list(tp.active_constraints),
        "residual": dict(tp.residual),
        "residual_norm": tp.residual_norm,
        "solver": {"method": tp.method, "status": tp.solver_status, "iterations": tp.iterations,
                   "wall_time_s": tp.wall_time},
    }
    report_error = ""
    if not tp.converged:
        payload["reason"] = tp.reason
        report_error = tp.reason
    if lin is not None:

        eig = sorted_eigenvalues(lin.A)
        parts += ["", "Eigenvalues of the linearization at the trim (exact Jacobian"
                  + (", atmosphere in the graph)" if c.source is FreestreamMode.ATMOSPHERE else ")"),
                  mode_table(_modes(lin))]
        payload["linear_model"] = signal_json(lin)
        payload["eigenvalue_order"] = EIGENVALUE_ORDER
        payload["eigenvalues"] = [[float(s.real), float(s.imag)] for s in eig]
        payload["eigenvalue_unit"] = "rad/s"
    scalars = {"status": tp.status, "mach": c.mach, "altitude_ft": c.altitude,
               **{key: val for key, _, val, _ in trim_values(tp)}, "residual_norm": tp.residual_norm,
               **{f"margin_{r['key']}": r["margin"] for r in mrows}}
    arrays = {"x_trim": tp.x, "controls_trim": tp.u, "states": np.array(STATES),
              "state_units": np.array(STATE_UNITS), "controls": np.array(CONTROLS),
              "control_units": np.array(CONTROL_UNITS),
              **{k: np.array(v) for k, v in scalars.items() if k != "status"}, "status": np.array(tp.status)}
    if lin is not None:
        arrays.update(signal_arrays(lin))
    return Report("\n".join(parts), payload, list(scalars), [list(scalars.values())], arrays, error=report_error)


def linear_report(vehicle: Vehicle, tp: TrimPoint, lin: LinearModel) -> Report:
    su = [f"{n} [{u}]" for n, u in zip(lin.state_names, lin.state_units, strict=True)]
    cu = [f"{n} [{u}]" for n, u in zip(lin.input_names, lin.input_units, strict=True)]
    A = format_table(["A: d(row)/dt per", *su], [[s, *row] for s, row in zip(su, lin.A, strict=True)],
                     floatfmt="{:.5g}")
    B = format_table(["B: d(row)/dt per", *cu], [[s, *row] for s, row in zip(su, lin.B, strict=True)],
                     floatfmt="{:.5g}")
    c = tp.condition
    text = "\n".join([
        f"Linear model at the {tp.spec.mode} trim of {vehicle.name}, {c.describe()}: "
        "x_dot = A x + B u, y = x (C = I, D = 0)",
        f"trim: alpha = {math.degrees(tp.alpha):.6g} deg, delta = {math.degrees(tp.delta):.6g} deg, "
        f"A_D = {tp.A_D:.6g}, T0 = {tp.T0:.6g} R, eta = {tp.eta:.6g}; residual {tp.residual_norm:.1e}",
        "", A, "", B])
    payload = {
        "status": tp.status,
        "case": vehicle.name,
        "flight_condition": condition_json(c),
        "trim": {key: val for key, _, val, _ in trim_values(tp)},
        **signal_json(lin),
        "outputs": list(lin.output_names),
        "C": lin.C, "D": lin.D,
        "operating_point": {"x0": lin.x0, "u0": lin.u0, "p": lin.p, "p_names": list(lin.p_names),
                            "xdot0": lin.xdot0},
        "eigenvalue_order": EIGENVALUE_ORDER,
        "eigenvalues": [[float(s.real), float(s.imag)] for s in lin.eigenvalues()],
    }
    header, row = ["mach", "altitude_ft"], [c.mach, c.altitude]
    for name, M, rows, cols in (("A", lin.A, lin.state_names, lin.state_names),
                                ("B", lin.B, lin.state_names, lin.input_names)):
        for i, r in enumerate(rows):
            for j, col in enumerate(cols):
                header.append(f"{name}_{r}_{col}")
                row.append(float(M[i, j]))
    arrays = {**signal_arrays(lin), "C": lin.C, "D": lin.D, "x0": lin.x0, "u0": lin.u0, "p": lin.p,
              "p_names": np.array(lin.p_names), "xdot0": lin.xdot0,
              "mach": np.array(c.mach), "altitude_ft": np.array(c.altitude)}
    return Report(text, payload, header, [row], arrays)
