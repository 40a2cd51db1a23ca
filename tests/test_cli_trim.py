"""The CLI end to end as a user runs it: ``trim`` and ``linearize``.

In-process calls of :func:`hsv_casadi.cli.main` (``capsys``), plus one subprocess run of
``python -m hsv_casadi``. Flight conditions use the US 1976 atmosphere with V = M a(h),
a(h) from gamma_air = 1.4 and R = 287.05287 J/(kg K) (docs/conventions.md §2). Exit codes: 0 trimmed,
1 no trim exists (one stderr line with the physical reason), 2 bad input (one line, nothing
on stdout); never a traceback.
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest
import scipy.io
from cli_run import assert_one_line_failure, invoke, mat_strings

FT_PER_M = 1.0 / 0.3048
R_AIR_FT = 287.05287 * FT_PER_M**2 / 1.8  # ft^2/(s^2 R), = 1716.56
GAMMA_AIR = 1.4
G_CASE = 32.2  # ft/s^2, the case file's gravity_ft_per_s2
STATES = ["h", "u", "alpha", "theta", "q", "eta", "eta_dot"]
CONTROLS = ["delta", "A_D", "T0"]
BASE = ("--mach", "8", "--altitude", "85000ft")


# ---------------------------------------------------------------------------------------------
# helpers


def trim_json(cli, *argv: str) -> dict:
    run = cli("trim", *argv, "--format", "json")
    assert "Traceback" not in run.err
    assert run.code == 0, run.err
    assert run.err == ""
    payload = json.loads(run.out)
    assert payload["status"] == "converged"
    assert payload["residual_norm"] <= 1e-9
    return payload



def speed_of_sound(temperature_R: float) -> float:
    return math.sqrt(GAMMA_AIR * R_AIR_FT * temperature_R)


@pytest.fixture(scope="module")
def level() -> dict:
    """Level trim at Mach 8, 85,000 ft (min-control), as JSON."""
    run = invoke("trim", *BASE, "--format", "json")
    assert run.code == 0 and run.err == "", run.err
    return json.loads(run.out)


# ---------------------------------------------------------------------------------------------
# trim: the report


@pytest.fixture(scope="module")
def api_level(paper_atm_model):
    """The same trim through the API (hsv_casadi.trim), Mach 8, 85,000 ft, level, min-control."""
    from hsv_casadi.flight import FlightCondition
    from hsv_casadi.trim import trim

    tp = trim(paper_atm_model, FlightCondition.from_mach_altitude(8.0, 85000.0))
    assert tp.converged, tp.reason
    return tp


def test_trim_table(cli, api_level):
    run = cli("trim", *BASE)
    assert run.code == 0 and run.err == ""
    out = run.out
    assert "status: converged" in out
    assert "M = 8" in out and "85,000 ft" in out and "US 1976" in out
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.split() == ["quantity", "value", "unit"])
    rows = {}
    for line in lines[start + 2:]:
        if not line.strip():
            break
        name, value, unit = re.split(r"\s{2,}", line.strip(), maxsplit=2)  # columns: two or more spaces
        rows[name] = (float(value), unit)
    for name, unit in (("alpha", "deg"), ("theta", "deg"), ("delta", "deg"), ("A_D", "-"), ("T0", "R")):
        assert rows[name][1] == unit, (name, rows[name])
    assert rows["eta"][1].startswith("-")  # dimensionless generalized coordinate: one unit = 1 deg of slope
    assert rows["flight path"] == (0.0, "deg")
    # the printed values (6 significant digits) are the API's, rounded
    api = {"alpha": math.degrees(api_level.alpha), "theta": math.degrees(api_level.theta),
           "delta": math.degrees(api_level.delta), "A_D": api_level.A_D, "T0": api_level.T0,
           "eta": api_level.x[5], "V": api_level.condition.velocity, "thrust": api_level.thrust}
    for name, value in api.items():
        assert rows[name][0] == float(f"{value:.6g}"), (name, rows[name][0], value)
    for station in ("1 diffuser inlet", "2 combustor inlet", "3 combustor exit", "e engine exit"):
        assert station in out
    assert "Constraints" in out and "margin (>= 0 holds)" in out
    for constraint in ("inlet_supersonic", "diffuser_started", "combustor_unchoked", "plume_underexpanded",
                       "forebody_compression", "control_surface_compression", "A_D_min", "T0_max"):
        assert constraint in out
    assert "Eigenvalues of the linearization" in out
    start = next(i for i, line in enumerate(lines) if line.startswith("mode  real [rad/s]"))
    eig_rows = []
    for line in lines[start + 2:]:
        if not line.strip():
            break
        eig_rows.append(line)
    assert len(eig_rows) == 5  # 7 eigenvalues: 2 complex pairs, 3 real
    assert all(line.split()[-1] in ("stable", "unstable", "neutral") for line in eig_rows)
    assert any(line.split()[-1] == "unstable" for line in eig_rows)


def test_trim_json(level, api_level, paper_atm_model):
    for key in ("status", "alpha_deg", "theta_deg", "delta_deg", "A_D", "T0_R", "eta", "thrust_lbf_per_ft",
                "stations", "margins", "residual_norm", "eigenvalues", "flight_condition", "objective"):
        assert key in level, key
    assert level["status"] == "converged"
    assert level["residual_norm"] <= 1e-9
    assert level["objective"] == "min-control"
    assert "reason" not in level
    assert level["theta_deg"] == pytest.approx(level["alpha_deg"], abs=1e-9)  # level: gamma = 0
    assert level["q_deg_per_s"] == 0.0
    # the API's trim at the same condition, to 1e-9
    for key, value in (("alpha_deg", math.degrees(api_level.alpha)), ("delta_deg", math.degrees(api_level.delta)),
                       ("A_D", api_level.A_D), ("T0_R", api_level.T0), ("eta", api_level.x[5]),
                       ("thrust_lbf_per_ft", api_level.thrust)):
        assert level[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
    # and the JSON's numbers are an equilibrium of f (the scaled residual of docs/conventions.md §4)
    V = level["flight_condition"]["velocity_ft_per_s"]
    a = math.radians(level["alpha_deg"])
    x = [85000.0, V * math.cos(a), a, math.radians(level["theta_deg"]), 0.0, level["eta"], 0.0]
    xdot = np.asarray(paper_atm_model.f(x, [math.radians(level["delta_deg"]), level["A_D"], level["T0_R"]],
                                        paper_atm_model.default_p())).ravel()
    mp, v = paper_atm_model.vehicle.mass, paper_atm_model.vehicle
    scaled = [xdot[1] / mp.g, V * xdot[2] / mp.g, xdot[4] * mp.Iyy / (mp.mass * mp.g * v.geometry.length),
              xdot[6] / v.elastic.omega**2]
    assert max(abs(r) for r in scaled) <= 1e-9, scaled
    assert level["thrust_lbf_per_ft"] > 0.0
    assert set(level["stations"]) >= {"M1", "M2", "M3", "Me", "P1_psf", "Pe_psf", "T3_R", "Te_R"}
    assert level["stations"]["M2"] > 1.0 and level["stations"]["M3"] > 1.0
    assert all(m["margin"] >= -1e-9 for m in level["margins"].values()), level["margins"]
    assert level["margins"]["combustor_unchoked"]["quantity"] == "M3"
    assert level["margins"]["combustor_unchoked"]["value"] == pytest.approx(level["stations"]["M3"], rel=1e-14)
    assert level["margins"]["plume_underexpanded"]["margin"] == pytest.approx(
        level["stations"]["Pe_psf"] / level["flight_condition"]["pressure_psf"] - 1.0, rel=1e-12)
    assert level["margins"]["forebody_compression"]["unit"] == "deg" and level["margins"]["T0_max"]["unit"] == "R"
    eig = level["eigenvalues"]
    assert len(eig) == 7 and all(len(p) == 2 for p in eig)
    assert level["eigenvalue_unit"] == "rad/s"


def test_trim_flight_condition_uses_the_atmosphere_speed_of_sound(level):
    fc = level["flight_condition"]
    assert fc["source"] == "atmosphere"
    assert fc["mach"] == 8.0
    assert fc["altitude_ft"] == 85000.0
    assert fc["velocity_ft_per_s"] == pytest.approx(7847.6, abs=0.05)
    assert fc["velocity_ft_per_s"] == pytest.approx(8.0 * fc["speed_of_sound_ft_per_s"], rel=1e-14)
    assert fc["speed_of_sound_ft_per_s"] == pytest.approx(speed_of_sound(fc["temperature_R"]), rel=1e-12)
    assert fc["dynamic_pressure_air_gamma_psf"] == pytest.approx(
        0.5 * fc["density_slug_per_ft3"] * fc["velocity_ft_per_s"] ** 2, rel=1e-12)
    assert level["V_ft_per_s"] == fc["velocity_ft_per_s"]
    assert level["h_ft"] == 85000.0


def test_altitude_in_km(cli):
    km = trim_json(cli, "--mach", "8", "--altitude", "25.9km")
    ft = trim_json(cli, "--mach", "8", "--altitude", "84973")  # bare number: ft
    assert km["flight_condition"]["altitude_ft"] == pytest.approx(25900.0 * FT_PER_M, rel=1e-14)
    assert km["flight_condition"]["altitude_ft"] == pytest.approx(84973.75, abs=0.01)
    for key in ("alpha_deg", "delta_deg", "A_D", "T0_R", "eta"):
        assert km[key] == pytest.approx(ft[key], rel=1e-3), key
    assert km["flight_condition"]["velocity_ft_per_s"] == pytest.approx(
        ft["flight_condition"]["velocity_ft_per_s"], rel=1e-5)


def test_altitude_in_m(cli):
    m = trim_json(cli, "--mach", "8", "--altitude", "26000m")
    assert m["flight_condition"]["altitude_ft"] == pytest.approx(26000.0 * FT_PER_M, rel=1e-14)


def test_velocity_and_altitude(cli, level):
    v = trim_json(cli, "--velocity", f"{level['flight_condition']['velocity_ft_per_s']!r}", "--altitude", "85000")
    assert v["flight_condition"]["mach"] == pytest.approx(8.0, rel=1e-14)
    assert v["T0_R"] == pytest.approx(level["T0_R"], rel=1e-6)


# ---------------------------------------------------------------------------------------------
# trim: specifications


def test_fix_t0_is_square_with_no_objective(cli):
    payload = trim_json(cli, *BASE, "--fix", "T0=2000R")
    assert payload["T0_R"] == 2000.0
    assert payload["objective"] == "none"


def test_fix_in_kelvin(cli):
    payload = trim_json(cli, *BASE, "--fix", "T0=1000K")
    assert payload["T0_R"] == pytest.approx(1800.0, rel=1e-14)


def test_min_fuel_burns_less_than_min_control(cli, level):
    fuel = trim_json(cli, *BASE, "--objective", "min-fuel")
    assert fuel["objective"] == "min-fuel"
    assert fuel["T0_R"] < level["T0_R"]


def test_flight_path(cli):
    climb = trim_json(cli, *BASE, "--flight-path", "2deg")
    assert climb["theta_deg"] - climb["alpha_deg"] == pytest.approx(2.0, abs=1e-9)
    assert climb["flight_path_deg"] == pytest.approx(2.0, abs=1e-9)
    assert climb["mode"] == "climb"
    descent = trim_json(cli, *BASE, "--flight-path=-1")  # bare number: deg
    assert descent["theta_deg"] - descent["alpha_deg"] == pytest.approx(-1.0, abs=1e-9)
    assert descent["mode"] == "descent"
    assert descent["T0_R"] < climb["T0_R"]


def test_negative_flight_path_with_unit_as_separate_argument(cli):
    descent = trim_json(cli, *BASE, "--flight-path", "-2deg")
    assert descent["flight_path_deg"] == pytest.approx(-2.0, abs=1e-9)


def test_load_factor(cli):
    pull = trim_json(cli, *BASE, "--load-factor", "1.5")
    V = pull["flight_condition"]["velocity_ft_per_s"]
    assert pull["q_deg_per_s"] == pytest.approx(math.degrees(G_CASE * (1.5 - 1.0) / V), rel=1e-12)
    assert pull["q_deg_per_s"] == pytest.approx(0.117546, rel=1e-5)
    assert pull["mode"] == "pull-up"


def test_load_factor_gravity_comes_from_the_case():
    from hsv_casadi.case_file import load_case

    assert load_case("chavez_schmidt_1994").mass.g == G_CASE


def test_dynamic_pressure_sets_the_altitude(cli):
    payload = trim_json(cli, "--dynamic-pressure", "2000psf", "--mach", "8")
    fc = payload["flight_condition"]
    assert fc["mach"] == 8.0
    assert fc["dynamic_pressure_air_gamma_psf"] == pytest.approx(2000.0, rel=1e-9)
    # q = gamma_air P M^2 / 2 at the resolved altitude, which lies above 85,000 ft (q = 2076 psf there)
    assert 0.5 * GAMMA_AIR * fc["pressure_psf"] * 64.0 == pytest.approx(2000.0, rel=1e-9)
    assert 85000.0 < fc["altitude_ft"] < 87000.0


def test_dynamic_pressure_in_kpa(cli):
    payload = trim_json(cli, "--mach", "8", "--dynamic-pressure", "95kPa")
    assert payload["flight_condition"]["dynamic_pressure_air_gamma_psf"] == pytest.approx(95000 / 47.88025898, rel=1e-8)


def test_case_freestream(cli):
    payload = trim_json(cli, "--case-freestream")
    fc = payload["flight_condition"]
    assert fc["source"] == "fixed"
    assert fc["pressure_psf"] == 44.95
    assert fc["temperature_R"] == 396.36
    assert fc["velocity_ft_per_s"] == 7820.45
    assert fc["mach"] == 8.0


# ---------------------------------------------------------------------------------------------
# trim: no trim exists (exit 1)

NO_TRIM = [
    (("--mach", "5", "--altitude", "110000ft"), "chokes"),
    (("--mach", "10", "--altitude", "60000ft"), "over-expanded"),
]


@pytest.mark.parametrize(("argv", "word"), NO_TRIM, ids=[w for _, w in NO_TRIM])
def test_no_trim_table(cli, argv, word):
    run = cli("trim", *argv)
    assert "Traceback" not in run.err
    assert run.code == 1
    lines = run.err.splitlines()
    assert len(lines) == 1 and word in lines[0], run.err
    assert lines[0].startswith("hsv-casadi trim: ")
    assert "status: converged" not in run.out
    assert "NOT a trim" in run.out


@pytest.mark.parametrize(("argv", "word"), NO_TRIM, ids=[w for _, w in NO_TRIM])
def test_no_trim_json(cli, argv, word):
    run = cli("trim", *argv, "--format", "json")
    assert "Traceback" not in run.err
    assert run.code == 1
    assert len(run.err.splitlines()) == 1 and word in run.err
    payload = json.loads(run.out)
    assert payload["status"] != "converged"
    assert word in payload["reason"]
    assert payload["residual_norm"] > 1e-9


def test_no_trim_linearize(cli, tmp_path):
    """No trim: exit 1, the failure report on stdout, one line on stderr, and no file written."""
    out = tmp_path / "lin.json"
    run = cli("linearize", "--mach", "5", "--altitude", "110000ft", "--format", "json", "--output", str(out))
    assert run.code == 1 and "Traceback" not in run.err
    assert json.loads(run.out)["status"] == "combustor-choked"
    assert len(run.err.splitlines()) == 1 and "chokes" in run.err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_subsonic_mach_is_no_answer(cli):
    assert_one_line_failure(cli("trim", "--mach", "0.5", "--altitude", "85000ft"), 1, "subsonic")


def test_subsonic_velocity_is_no_answer(cli):
    run = cli("trim", "--velocity", "100", "--altitude", "0")
    assert "Traceback" not in run.err
    assert run.code == 1
    assert len(run.err.splitlines()) == 1 and "subsonic" in run.err, run.err


# ---------------------------------------------------------------------------------------------
# bad input (exit 2)

BAD = [
    (("--mach", "-8", "--altitude", "85000ft"), ["--mach"]),
    (("--mach", "abc", "--altitude", "85000ft"), ["--mach", "abc"]),
    (("--mach", "8", "--altitude", "300000ft"), ["altitude", "outside"]),
    (("--mach", "8", "--altitude", "5parsec"), ["--altitude", "parsec"]),
    (("--mach", "8", "--altitude", "85000deg"), ["--altitude", "deg"]),
    ((*BASE, "--fix", "foo=1"), ["--fix", "foo"]),
    ((*BASE, "--fix", "T0"), ["--fix", "T0"]),
    ((*BASE, "--fix", "T0=hot"), ["--fix", "T0"]),
    ((*BASE, "--fix", "h=1000ft"), ["--fix", "h"]),
    ((*BASE, "--fix", "T0=2000R", "--fix", "A_D=0.2", "--fix", "delta=20deg"), ["over-determined"]),
    ((*BASE, "--fix", "alpha=-2deg", "--fix", "theta=0deg", "--flight-path", "3deg"), ["inconsistent"]),
    ((*BASE, "--fix", "T0=2000R", "--fix", "T0=1000R"), ["T0", "twice"]),
    ((*BASE, "--objective", "none"), ["under-determined"]),
    ((*BASE, "--objective", "cheap"), ["--objective", "cheap"]),
    (("--mach", "8"), ["--altitude", "got: mach"]),
    (("--mach", "8", "--altitude", "85000", "--velocity", "7000"), ["--velocity", "got: altitude, mach, velocity"]),
    ((*BASE, "--fix", "A_D=1.5"), ["A_D", "limits"]),
    ((*BASE, "--fix", "T0=5000R"), ["T0", "limits"]),
    ((*BASE, "--load-factor", "0"), ["load factor"]),
    ((*BASE, "--load-factor", "abc"), ["--load-factor"]),
    ((*BASE, "--flight-path", "95deg"), ["flight-path", "90"]),
    (("--mach", "8", "--dynamic-pressure", "1e9psf"), ["dynamic pressure"]),
    (("--case-freestream", "--altitude", "1000ft"), ["--case-freestream"]),
    ((*BASE, "--case", "does_not_exist"), ["does_not_exist"]),
]


@pytest.mark.parametrize("command", ["trim", "linearize"])
@pytest.mark.parametrize(("argv", "words"), BAD, ids=[" ".join(a) for a, _ in BAD])
def test_bad_input_exits_2_with_one_line(cli, command, argv, words):
    line = assert_one_line_failure(cli(command, *argv), 2, *words)
    assert line.startswith("hsv-casadi ")


def test_fixed_eta_dot_contradicting_the_steady_condition_is_bad_input(cli):
    assert_one_line_failure(cli("trim", *BASE, "--fix", "eta_dot=1"), 2, "eta_dot")


def test_fixed_eta_dot_zero_restates_the_steady_condition(cli):
    payload = trim_json(cli, *BASE, "--fix", "eta_dot=0", "--fix", "T0=2000R")
    reference = trim_json(cli, *BASE, "--fix", "T0=2000R")
    assert payload["A_D"] == pytest.approx(reference["A_D"], rel=1e-9)


def test_trim_csv_and_array_outputs(cli, tmp_path):
    run = cli("trim", *BASE, "--format", "csv")
    assert run.code == 0
    rows = list(csv.reader(io.StringIO(run.out)))
    assert len(rows) == 2 and rows[0][0] == "status" and rows[1][0] == "converged"
    record = dict(zip(*rows, strict=True))
    assert float(record["residual_norm"]) <= 1e-9 and "margin_combustor_unchoked_nd" in record
    path = tmp_path / "trim.npz"
    assert cli("trim", *BASE, "--output", str(path)).code == 0
    data = np.load(path)
    assert data["A"].shape == (7, 7) and data["x_trim"].shape == (7,)
    assert float(data["alpha_deg"]) == pytest.approx(float(record["alpha_deg"]), rel=1e-12)


# ---------------------------------------------------------------------------------------------
# linearize


@pytest.fixture(scope="module")
def lin_files(tmp_path_factory) -> dict:
    """linearize at Mach 8, 85,000 ft written as every format, and what each run printed on stdout."""
    directory = tmp_path_factory.mktemp("lin")
    files = {}
    for suffix, fmt in (("json", "json"), ("npz", "table"), ("mat", "json"), ("csv", "csv")):
        path = directory / f"lin.{suffix}"
        run = invoke("linearize", *BASE, "--format", fmt, "--output", str(path))
        assert run.code == 0 and run.err == "", run.err
        files[suffix] = path
        files[f"stdout_{suffix}"] = run.out
    return files


@pytest.fixture(scope="module")
def lin_json(lin_files) -> dict:
    return json.loads(lin_files["json"].read_text())


def _strings(array) -> list[str]:
    return mat_strings(array)


def _loaded(lin_files, fmt: str) -> dict:
    """A, B, C, D and the names from one written file."""
    if fmt == "json":
        d = json.loads(lin_files["json"].read_text())
        return {k: (np.array(d[k], dtype=float) if k in "ABCD" else d[k]) for k in
                ("A", "B", "C", "D", "states", "state_units", "controls", "control_units")}
    if fmt == "npz":
        with np.load(lin_files["npz"]) as z:
            raw = {k: z[k] for k in z.files}
    else:
        raw = scipy.io.loadmat(lin_files["mat"])
    return {**{k: np.asarray(raw[k], dtype=float) for k in "ABCD"},
            **{k: _strings(raw[k]) for k in ("states", "state_units", "controls", "control_units")}}


def test_linearize_stdout_equals_the_file_form(lin_files):
    assert lin_files["json"].read_text() == lin_files["stdout_json"]
    assert lin_files["stdout_mat"] == lin_files["stdout_json"]
    assert lin_files["csv"].read_text() == lin_files["stdout_csv"]


def test_linearize_table(lin_files):
    out = lin_files["stdout_npz"]
    assert out.startswith("Linear model at the level trim")
    assert "C = I, D = 0" in out
    assert "alpha [rad]" in out and "T0 [R]" in out and "A_D [-]" in out
    assert "A: d(row)/dt per" in out and "B: d(row)/dt per" in out


@pytest.mark.parametrize("fmt", ["json", "npz", "mat"])
def test_linearize_file_loads_with_names_and_units(lin_files, fmt):
    d = _loaded(lin_files, fmt)
    assert d["A"].shape == (7, 7) and d["B"].shape == (7, 3)
    assert d["states"] == STATES
    assert d["controls"] == CONTROLS
    assert len(d["state_units"]) == 7 and len(d["control_units"]) == 3
    assert d["state_units"][:5] == ["ft", "ft/s", "rad", "rad", "rad/s"]
    assert d["control_units"] == ["rad", "-", "R"]
    np.testing.assert_array_equal(d["C"], np.eye(7))
    np.testing.assert_array_equal(d["D"], np.zeros((7, 3)))
    assert np.all(np.isfinite(d["A"])) and np.all(np.isfinite(d["B"]))


def test_linearize_csv_is_one_row_of_named_entries(lin_files, lin_json):
    rows = list(csv.DictReader(io.StringIO(lin_files["csv"].read_text())))
    assert len(rows) == 1
    row = rows[0]
    assert "A_alpha_q" in row and "A_h_theta" in row and "B_q_delta" in row and "B_u_T0" in row
    assert len(row) == 2 + 49 + 21
    assert float(row["mach"]) == 8.0 and float(row["altitude_ft"]) == 85000.0
    A = np.array(lin_json["A"])
    assert float(row["A_alpha_q"]) == A[STATES.index("alpha"), STATES.index("q")]


def test_linearize_same_matrices_in_every_format(lin_files):
    ref = _loaded(lin_files, "json")
    for fmt in ("npz", "mat"):
        d = _loaded(lin_files, fmt)
        assert np.allclose(d["A"], ref["A"], rtol=1e-12, atol=0), fmt
        assert np.allclose(d["B"], ref["B"], rtol=1e-12, atol=0), fmt
    row = next(csv.DictReader(io.StringIO(lin_files["csv"].read_text())))
    A = np.array([[float(row[f"A_{r}_{c}"]) for c in STATES] for r in STATES])
    B = np.array([[float(row[f"B_{r}_{c}"]) for c in CONTROLS] for r in STATES])
    assert np.allclose(A, ref["A"], rtol=1e-12, atol=0)
    assert np.allclose(B, ref["B"], rtol=1e-12, atol=0)


def test_linearize_json_eigenvalues_are_those_of_a(lin_json):
    A = np.array(lin_json["A"])
    listed = np.array([complex(re, im) for re, im in lin_json["eigenvalues"]])
    computed = np.linalg.eigvals(A)
    assert len(listed) == 7
    scale = np.max(np.abs(computed))
    for s in computed:
        assert np.min(np.abs(listed - s)) <= 1e-12 * scale, s
    for s in listed:
        assert np.min(np.abs(computed - s)) <= 1e-12 * scale, s


def test_linearize_agrees_with_trim(lin_json, level):
    assert lin_json["status"] == "converged"
    assert lin_json["trim"]["T0_R"] == pytest.approx(level["T0_R"], rel=1e-9)
    assert lin_json["flight_condition"] == level["flight_condition"]
    trim_eigs = np.sort_complex([complex(re, im) for re, im in level["eigenvalues"]])
    lin_eigs = np.sort_complex([complex(re, im) for re, im in lin_json["eigenvalues"]])
    np.testing.assert_allclose(lin_eigs, trim_eigs, rtol=1e-6, atol=1e-9)


def test_linearize_unknown_suffix(cli, tmp_path):
    run = cli("linearize", *BASE, "--output", str(tmp_path / "lin.xlsx"))
    assert run.code == 2
    assert len(run.err.splitlines()) == 1 and ".xlsx" in run.err


# ---------------------------------------------------------------------------------------------
# python -m hsv_casadi


def test_python_dash_m_trim(level):
    result = subprocess.run([sys.executable, "-m", "hsv_casadi", "trim", *BASE, "--format", "json"],
                            capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    payload = json.loads(result.stdout)
    assert payload["status"] == "converged"
    assert payload["T0_R"] == pytest.approx(level["T0_R"], rel=1e-9)


def test_freestream_set_directly(cli):
    payload = trim_json(cli, "--mach", "8", "--pressure", "44.95psf", "--temperature", "396.36R",
                        "--velocity", "7820.45")
    fc = payload["flight_condition"]
    assert fc["source"] == "fixed" and fc["pressure_psf"] == 44.95 and fc["temperature_R"] == 396.36
    assert fc["speed_of_sound_ft_per_s"] == pytest.approx(7820.45 / 8, rel=1e-14)
    paper = trim_json(cli, "--case-freestream")
    assert payload["alpha_deg"] == pytest.approx(paper["alpha_deg"], rel=1e-9)
    default_speed = trim_json(cli, "--mach", "8", "--pressure", "2152Pa", "--temperature", "220K")
    assert default_speed["flight_condition"]["speed_of_sound_ft_per_s"] == pytest.approx(
        (1.4 * 1716.5619 * 396.0) ** 0.5, rel=1e-6)
    assert_one_line_failure(cli("trim", "--mach", "8", "--pressure", "44.95"), 2, "--temperature")
