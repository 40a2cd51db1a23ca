"""The CLI end to end as a user runs it: ``derivatives`` and ``modes``.

Most tests call :func:`hsv_casadi.cli.main` in-process and read stdout/stderr with ``capsys``;
one test runs the ``hsv-casadi`` console script in a subprocess. Exit codes and messages
follow docs/conventions.md §9: 0 success; 1 no answer (physics out of range), one line with the
reason; 2 bad input, one line naming the problem, nothing on stdout; never a traceback.

Reference values: Chavez & Schmidt (1994) Table 5 and Fig. 6 (``tests/reference.py``).
Table 5 tolerances (``tests/test_table5.py``): aerodynamic and exhaust parts 1e-4 relative,
thrust 3e-4, totals 3e-4 except X_alpha 1e-3 and X_eta 3e-3; structural zeros exactly 0.
"""

from __future__ import annotations

import csv
import io
import json
import math
import string
import subprocess
import sys
import sysconfig
from pathlib import Path
from shutil import which

import numpy as np
import pytest
import scipy.io
from cli_run import assert_one_line_failure, invoke, mat_strings
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reference import FIG6, TABLE5
from scipy.io import loadmat

from hsv_casadi.units import ALIASES, UNITS

REPO = Path(__file__).resolve().parents[1]
SHIPPED_CASE = REPO / "trim_cases" / "chavez_schmidt_1994.toml"

PARTS = ("aero", "thrust", "exhaust")
PART_TOL = {"aero": 1e-4, "thrust": 3e-4, "exhaust": 1e-4}
TOTAL_TOL = {"X_alpha": 1e-3, "X_eta": 3e-3}
DEFAULT_TOTAL_TOL = 3e-4
CASE_SPEED_OF_SOUND = 7820.45 / 8.0  # a_inf = V_inf / M_inf of the case file = 977.55625 ft/s
TABLE_HEADER = ["derivative", "unit", "aero", "thrust", "exhaust", "total"]


# ---------------------------------------------------------------------------------------------
# helpers



def assert_matches_table5(name: str, column: str, value: float) -> None:
    ref = TABLE5[name][(*PARTS, "total").index(column)]
    if ref == 0.0:
        assert value == 0.0, f"{name} {column}: structural zero is {value}"
    else:
        tol = PART_TOL[column] if column in PARTS else TOTAL_TOL.get(name, DEFAULT_TOTAL_TOL)
        assert value == pytest.approx(ref, rel=tol), f"{name} {column}"


def parse_derivative_table(text: str) -> dict[str, tuple[str, list[float]]]:
    """Rows of the printed table: name -> (unit, [aero, thrust, exhaust, total])."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.split() == TABLE_HEADER)
    assert set(lines[start + 1].replace(" ", "")) == {"-"}
    rows = {}
    for line in lines[start + 2:]:
        if not line.strip():
            break
        name, unit, *numbers = line.split()
        rows[name] = (unit, [float(v) for v in numbers])
    return rows


def to_complex(pairs) -> np.ndarray:
    return np.array([complex(re, im) for re, im in pairs])


_T5_COLUMN = {"M": "M", "alpha": "alpha", "q": "q", "eta": "eta", "etadot": "eta_dot",
              "delta": "delta", "AD": "A_D", "T0": "T0"}


def override_point(mach=None, alpha_deg=None, delta_deg=None, A_D=None, T0=None):
    """The case's nominal point with the CLI's overrides applied through the API."""
    import dataclasses

    from hsv_casadi.case_file import load_case

    nominal = load_case("chavez_schmidt_1994").nominal
    c = nominal.controls
    controls = dataclasses.replace(c, delta=c.delta if delta_deg is None else math.radians(delta_deg),
                                   A_D=c.A_D if A_D is None else A_D, T0=c.T0 if T0 is None else T0)
    return dataclasses.replace(
        nominal, freestream=nominal.freestream if mach is None else nominal.freestream.with_mach(mach),
        alpha=nominal.alpha if alpha_deg is None else math.radians(alpha_deg), controls=controls)


def assert_cli_equals_closed_forms(derivatives: dict, point) -> None:
    """Every entry the CLI prints equals hsv_casadi.analytic's closed forms (Tables 1-4, no CasADi)
    at the same point, in Table 5 units: 1e-9 relative, 1e-12 absolute where the closed form is 0."""
    from hsv_casadi import analytic
    from hsv_casadi.case_file import load_case

    cf = {k: analytic.to_table5_units(v)
          for k, v in analytic.closed_form_derivatives(load_case("chavez_schmidt_1994"), point).items()}
    assert set(derivatives) == set(TABLE5)
    for name, row in derivatives.items():
        load, col = name.split("_", 1)
        i, j = analytic.ROWS.index(load), analytic.COLUMNS.index(_T5_COLUMN[col])
        for part in PARTS:
            assert row[part] == pytest.approx(cf[part][i, j], rel=1e-9, abs=1e-12), (name, part)
        assert row["total"] == pytest.approx(sum(cf[p][i, j] for p in PARTS), rel=1e-9, abs=1e-9), name


@pytest.fixture(scope="module")
def nominal_json() -> dict:
    run = invoke("derivatives", "--format", "json")
    assert run.code == 0 and run.err == "", run.err
    return json.loads(run.out)


@pytest.fixture(scope="module")
def modes_json() -> dict:
    run = invoke("modes", "--format", "json")
    assert run.code == 0 and run.err == "", run.err
    return json.loads(run.out)


# ---------------------------------------------------------------------------------------------
# derivatives: the table


def test_derivatives_table_has_all_rows_and_units(cli):
    run = cli("derivatives")
    assert run.code == 0 and run.err == ""
    rows = parse_derivative_table(run.out)
    assert list(rows) == list(TABLE5)  # all 32, X_M ... Q_T0, in the paper's order
    assert "units:" in run.out and "lb/ft" in run.out and "per deg" in run.out and "per R" in run.out
    assert rows["X_M"][0] == "lb/ft"
    assert rows["X_alpha"][0] == "(lb/ft)/deg"
    assert rows["M_q"][0] == "(ft*lb/ft)/(deg/s)"
    assert rows["Q_T0"][0] == "(ft*lb/ft)/R"
    assert "M = 8" in run.out and "A_D = 0.1482" in run.out and "T0 = 2000 R" in run.out


@pytest.mark.parametrize("name", ["X_M", "Z_alpha", "M_alpha", "M_q", "Q_eta", "X_AD", "M_T0", "Q_delta"])
def test_derivatives_table_values_match_table5(cli, name):
    _unit, values = parse_derivative_table(cli("derivatives").out)[name]
    for column, value in zip((*PARTS, "total"), values, strict=True):
        assert_matches_table5(name, column, value)  # printed to 6 significant digits


# ---------------------------------------------------------------------------------------------
# derivatives: JSON, CSV and files


def test_derivatives_json_layout(nominal_json):
    assert set(nominal_json) == {"case", "operating_point", "derivatives"}
    assert nominal_json["case"] == "chavez_schmidt_1994"
    rows = nominal_json["derivatives"]
    assert list(rows) == list(TABLE5)
    for name, row in rows.items():
        assert set(row) == {"aero", "thrust", "exhaust", "total", "unit"}, name
        assert isinstance(row["unit"], str) and row["unit"], name
        assert all(isinstance(row[k], float) for k in (*PARTS, "total")), name
    units = {name: row["unit"] for name, row in rows.items()}
    assert units["X_M"] == "lb/ft"
    assert units["X_alpha"] == "(lb/ft)/deg"
    assert units["X_q"] == "(lb/ft)/(deg/s)"
    assert units["X_etadot"] == "(lb/ft)/(deg/s)"
    assert units["M_M"] == "ft*lb/ft"
    assert units["X_AD"] == "lb/ft"
    assert units["X_T0"] == "(lb/ft)/R"
    assert units["M_delta"] == "(ft*lb/ft)/deg"


def test_derivatives_json_operating_point_is_the_papers(nominal_json):
    op = nominal_json["operating_point"]
    assert op["mach"] == 8.0
    assert op["alpha_deg"] == pytest.approx(-2.0, abs=1e-12)
    assert op["delta_deg"] == pytest.approx(30.02, abs=1e-12)
    assert op["A_D"] == 0.1482
    assert op["T0_R"] == 2000.0
    assert op["P_inf_psf"] == 44.95
    assert op["T_inf_R"] == 396.36
    assert op["V_inf_ft_per_s"] == 7820.45
    assert op["a_inf_ft_per_s"] == pytest.approx(CASE_SPEED_OF_SOUND, rel=1e-15)


@pytest.mark.parametrize("name", list(TABLE5))
def test_derivatives_json_reproduces_table5(nominal_json, name):
    row = nominal_json["derivatives"][name]
    for column in (*PARTS, "total"):
        assert_matches_table5(name, column, row[column])
    assert row["total"] == pytest.approx(sum(row[p] for p in PARTS), rel=1e-12, abs=1e-12)


def test_derivatives_csv_parses(cli, nominal_json):
    run = cli("derivatives", "--format", "csv")
    assert run.code == 0 and run.err == ""
    rows = list(csv.reader(io.StringIO(run.out)))
    assert rows[0] == TABLE_HEADER
    body = rows[1:]
    assert len(body) == 32
    assert [r[0] for r in body] == list(TABLE5)
    for name, unit, *numbers in body:
        ref = nominal_json["derivatives"][name]
        assert unit == ref["unit"]
        assert [float(v) for v in numbers] == [ref[k] for k in (*PARTS, "total")]


@pytest.mark.parametrize("fmt", ["json", "csv"])
def test_derivatives_output_file_equals_stdout_form(cli, tmp_path, fmt):
    path = tmp_path / f"x.{fmt}"
    run = cli("derivatives", "--format", fmt, "--output", str(path))
    assert run.code == 0 and run.err == ""
    assert path.read_text() == run.out


def test_derivatives_output_json_with_table_on_stdout(cli, tmp_path, nominal_json):
    path = tmp_path / "derivs.json"
    run = cli("derivatives", "--output", str(path))
    assert run.code == 0 and run.err == ""
    assert run.out.startswith("Stability and control derivatives")
    assert json.loads(path.read_text()) == nominal_json


def test_derivatives_output_csv_with_table_on_stdout(cli, tmp_path):
    path = tmp_path / "derivs.csv"
    assert cli("derivatives", "--output", str(path)).code == 0
    assert path.read_text() == cli("derivatives", "--format", "csv").out


@pytest.mark.parametrize("suffix", [".npz", ".mat"])
def test_derivatives_array_output(cli, tmp_path, suffix, nominal_json):
    """NPZ/MAT hold the 32 rows in Table 5 order and units: names, units, aero, thrust, exhaust, total."""
    path = tmp_path / f"x{suffix}"
    run = cli("derivatives", "--output", str(path))
    assert run.code == 0 and run.err == ""
    if suffix == ".npz":
        data = dict(np.load(path))
        names = [str(n) for n in data["names"]]
    else:
        data = loadmat(path)
        names = mat_strings(data["names"])
    assert names == list(TABLE5)
    total = np.ravel(data["total"])
    expected = [nominal_json["derivatives"][n]["total"] for n in names]
    np.testing.assert_allclose(total, expected, rtol=1e-12)


def test_derivatives_unknown_output_suffix_is_bad_input(cli, tmp_path):
    run = cli("derivatives", "--output", str(tmp_path / "x.txt"))
    assert run.code == 2
    lines = run.err.splitlines()
    assert len(lines) == 1 and ".txt" in lines[0], run.err


@pytest.mark.parametrize("name", ["x.txt", "x.nc", ""])
def test_refused_output_prints_nothing_on_stdout(cli, tmp_path, name):
    run = cli("derivatives", "--format", "json", "--output", str(tmp_path / name))
    assert_one_line_failure(run, 2, "--output")


# ---------------------------------------------------------------------------------------------
# operating-point overrides


def test_mach_override_keeps_the_case_speed_of_sound(cli, nominal_json):
    run = cli("derivatives", "--mach", "10", "--format", "json")
    assert run.code == 0 and run.err == ""
    op = json.loads(run.out)["operating_point"]
    assert op["mach"] == 10.0
    assert op["a_inf_ft_per_s"] == pytest.approx(977.556, abs=5e-4)
    assert op["a_inf_ft_per_s"] == pytest.approx(CASE_SPEED_OF_SOUND, rel=1e-14)
    assert op["V_inf_ft_per_s"] == pytest.approx(10.0 * CASE_SPEED_OF_SOUND, rel=1e-14)
    assert op["P_inf_psf"] == 44.95 and op["T_inf_R"] == 396.36
    derivs = json.loads(run.out)["derivatives"]
    assert_cli_equals_closed_forms(derivs, override_point(mach=10.0))
    assert derivs["X_M"]["total"] != pytest.approx(nominal_json["derivatives"]["X_M"]["total"], rel=1e-3)


def test_mach_override_in_the_table_header(cli):
    run = cli("derivatives", "--mach", "10")
    assert run.code == 0
    assert "M = 10" in run.out and "V_inf = 9775.56 ft/s" in run.out


@pytest.mark.parametrize(("argv", "alpha_deg"), [
    (["--alpha", "0deg"], 0.0),
    (["--alpha", "0.01rad"], math.degrees(0.01)),
    (["--alpha", "-1"], -1.0),  # bare number: deg
    (["--alpha=-1"], -1.0),
    (["--alpha=-1deg"], -1.0),
    (["--alpha", "-1deg"], -1.0),  # a negative value with a unit suffix as a separate argument
])
def test_alpha_override(cli, argv, alpha_deg):
    run = cli("derivatives", *argv, "--format", "json")
    assert run.code == 0 and run.err == ""
    payload = json.loads(run.out)
    assert payload["operating_point"]["alpha_deg"] == pytest.approx(alpha_deg, rel=1e-12, abs=1e-12)
    assert_cli_equals_closed_forms(payload["derivatives"], override_point(alpha_deg=alpha_deg))


def test_bare_alpha_equals_deg_suffix(cli):
    bare = json.loads(cli("derivatives", "--alpha", "-1", "--format", "json").out)
    suffixed = json.loads(cli("derivatives", "--alpha=-1deg", "--format", "json").out)
    assert bare == suffixed


def test_t0_in_kelvin_equals_the_same_rise_in_rankine(cli):
    kelvin = json.loads(cli("derivatives", "--t0", "1111K", "--format", "json").out)
    rankine = json.loads(cli("derivatives", "--t0", "1999.8", "--format", "json").out)
    assert kelvin["operating_point"]["T0_R"] == pytest.approx(1999.8, rel=1e-14)
    for name, row in kelvin["derivatives"].items():
        for column in (*PARTS, "total"):
            assert row[column] == pytest.approx(rankine["derivatives"][name][column], rel=1e-12, abs=1e-12)
    assert kelvin == json.loads(cli("derivatives", "--t0", "1999.8R", "--format", "json").out)


def test_ad_override(cli):
    run = cli("derivatives", "--ad", "0.2", "--format", "json")
    assert run.code == 0 and run.err == ""
    payload = json.loads(run.out)
    assert payload["operating_point"]["A_D"] == 0.2
    assert_cli_equals_closed_forms(payload["derivatives"], override_point(A_D=0.2))


def test_delta_override(cli, nominal_json):
    run = cli("derivatives", "--delta", "25", "--format", "json")
    assert run.code == 0 and run.err == ""
    payload = json.loads(run.out)
    assert payload["operating_point"]["delta_deg"] == pytest.approx(25.0, rel=1e-14)
    # the control-surface force depends on delta; the engine does not
    assert_cli_equals_closed_forms(payload["derivatives"], override_point(delta_deg=25.0))
    assert payload["derivatives"]["X_T0"] == nominal_json["derivatives"]["X_T0"]


def test_overrides_also_apply_to_modes(cli, modes_json):
    payload = json.loads(cli("modes", "--mach", "10", "--format", "json").out)
    assert payload["operating_point"]["mach"] == 10.0
    # the API at the same point: Eqs. (73)-(81) from the closed-form derivatives, numpy's eigvals
    from hsv_casadi import analytic
    from hsv_casadi.case_file import load_case
    from hsv_casadi.derivatives import stability_derivatives
    from hsv_casadi.model import build_model
    from hsv_casadi.statespace import paper_state_space

    vehicle, point = load_case("chavez_schmidt_1994"), override_point(mach=10.0)
    d = stability_derivatives(build_model(vehicle, freestream="fixed"), point)
    cf = analytic.closed_form_derivatives(vehicle, point)
    np.testing.assert_allclose(d.total, sum(cf.values()), rtol=1e-9, atol=1e-9)
    ss = paper_state_space(vehicle, d)
    np.testing.assert_allclose(np.array(payload["A"]), ss.A, rtol=1e-12, atol=0)
    api = np.sort_complex(np.linalg.eigvals(ss.A))
    cli_eigs = np.sort_complex(to_complex(payload["eigenvalues"]))
    np.testing.assert_allclose(cli_eigs, api, rtol=1e-9, atol=1e-9)
    assert np.abs(cli_eigs - np.sort_complex(to_complex(modes_json["eigenvalues"]))).max() > 1e-2


# ---------------------------------------------------------------------------------------------
# bad input: exit 2, one line, nothing on stdout


def _broken_case(tmp_path: Path) -> Path:
    """The shipped case with the vehicle mass removed."""
    lines = SHIPPED_CASE.read_text(encoding="utf-8").splitlines(keepends=True)
    kept = [line for line in lines if not line.startswith("mass_slug_per_ft")]
    assert len(kept) == len(lines) - 1
    path = tmp_path / "broken_case.toml"
    path.write_text("".join(kept), encoding="utf-8")
    return path


BAD_POINT = [
    (["--ad", "1.5"], ["--ad", "A_D", "(0, 1)"]),
    (["--ad", "0"], ["--ad", "A_D", "(0, 1)"]),
    (["--ad", "-0.5"], ["--ad", "A_D"]),
    (["--ad", "x"], ["--ad", "not a number"]),
    (["--mach", "-1"], ["--mach", "Mach"]),
    (["--mach", "0"], ["--mach", "Mach"]),
    (["--mach", "abc"], ["--mach", "abc"]),
    (["--mach", "nan"], ["--mach"]),
    (["--alpha", "3parsec"], ["--alpha", "parsec"]),
    (["--alpha", "3ft"], ["--alpha", "ft"]),
    (["--alpha", "100"], ["--alpha", "90"]),
    (["--delta", "95deg"], ["--delta", "90"]),
    (["--t0", "-5"], ["--t0", "T0"]),
    (["--t0", "2000psf"], ["--t0", "psf"]),
    (["--case", "does_not_exist"], ["does_not_exist"]),
]


@pytest.mark.parametrize("command", ["derivatives", "modes"])
@pytest.mark.parametrize(("argv", "words"), BAD_POINT, ids=[" ".join(a) for a, _ in BAD_POINT])
def test_bad_input_exits_2_with_one_line(cli, command, argv, words):
    assert_one_line_failure(cli(command, *argv), 2, *words)


def test_broken_case_file_names_the_missing_key(cli, tmp_path):
    path = _broken_case(tmp_path)
    line = assert_one_line_failure(cli("derivatives", "--case", str(path)), 2, "missing key", "mass.mass")
    assert str(path) in line


def test_case_file_with_toml_syntax_error(cli, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[geometry\nlength_ft = 150.0\n", encoding="utf-8")
    assert_one_line_failure(cli("modes", "--case", str(path)), 2, "TOML", str(path))


def test_missing_case_file_path(cli, tmp_path):
    path = tmp_path / "nowhere.toml"
    assert_one_line_failure(cli("derivatives", "--case", str(path)), 2, "nowhere.toml", "not found")


def test_unknown_option(cli):
    assert_one_line_failure(cli("derivatives", "--foo"), 2, "--foo")


def test_missing_subcommand(cli):
    assert_one_line_failure(cli(), 2, "required", "COMMAND")


def test_unknown_subcommand(cli):
    assert_one_line_failure(cli("derivates"), 2, "derivates")


def test_bad_model_choice(cli):
    assert_one_line_failure(cli("modes", "--model", "exact"), 2, "--model", "exact")


def test_version_and_help(cli):
    version = cli("--version")
    assert version.code == 0 and version.out.startswith("hsv-casadi ")
    helped = cli("derivatives", "--help")
    assert helped.code == 0 and "--ad" in helped.out and "--t0" in helped.out and helped.err == ""


_HYPOTHESIS = settings(max_examples=30, deadline=None, derandomize=True, database=None,
                       suppress_health_check=[HealthCheck.function_scoped_fixture])

finite = {"allow_nan": False, "allow_infinity": False}


@_HYPOTHESIS
@given(st.one_of(st.floats(max_value=0.0, **finite), st.floats(min_value=1.0, **finite)))
def test_any_ad_outside_the_unit_interval_is_bad_input(cli, value):
    run = cli("derivatives", f"--ad={value!r}")
    assert_one_line_failure(run, 2, "A_D")


ANGLE_UNITS = {u for u, (dim, _) in UNITS.items() if dim == "angle"}
ANGLE_UNITS |= {alias for alias, unit in ALIASES.items() if unit in ANGLE_UNITS}


@_HYPOTHESIS
@given(st.integers(-80, 80), st.text(alphabet=string.ascii_letters, min_size=1, max_size=8)
       .filter(lambda s: s not in ANGLE_UNITS))
def test_any_malformed_alpha_unit_is_bad_input(cli, number, suffix):
    run = cli("derivatives", f"--alpha={number}{suffix}")
    assert_one_line_failure(run, 2, "--alpha")


# ---------------------------------------------------------------------------------------------
# physics out of range: exit 1 with a one-line reason


PHYSICS = [
    (["--mach", "6"], "choked"),
    (["--ad", "0.015"], "unstart"),
    (["--alpha", "-15"], "theta_L"),
]


@pytest.mark.parametrize("command", ["derivatives", "modes"])
@pytest.mark.parametrize(("argv", "word"), PHYSICS, ids=[w for _, w in PHYSICS])
def test_physics_out_of_range_exits_1_with_the_reason(cli, command, argv, word):
    line = assert_one_line_failure(cli(command, *argv), 1, word)
    assert line.startswith(f"hsv-casadi {command}: ")


def test_physics_out_of_range_with_nonlinear_model(cli):
    assert_one_line_failure(cli("modes", "--model", "nonlinear", "--mach", "6"), 1, "choked")


# ---------------------------------------------------------------------------------------------
# modes


def test_modes_table_shows_five_modes_with_stability(cli):
    run = cli("modes")
    assert run.code == 0 and run.err == ""
    lines = run.out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("mode ") and "stability" in line)
    assert "[rad/s]" in lines[start]
    rows = []
    for line in lines[start + 2:]:
        if not line.strip():
            break
        rows.append(line)
    assert [r.split()[0] for r in rows] == ["1", "2", "3", "4", "5"]
    words = [("unstable" if "unstable" in r else "neutral" if "neutral" in r else "stable" if "stable" in r
              else None) for r in rows]
    assert None not in words
    assert words.count("unstable") == 1 and words.count("neutral") == 1 and words.count("stable") == 3
    assert "Eigenvectors" in run.out and "alpha [deg]" in run.out


def test_modes_json_eigenvalues_match_fig6(modes_json):
    assert modes_json["eigenvalue_unit"] == "rad/s"
    pairs = modes_json["eigenvalues"]
    assert len(pairs) == 7 and all(len(p) == 2 for p in pairs)
    eigs = to_complex(pairs)
    for mode, (re, im, decimals) in FIG6.items():
        s = min(eigs, key=lambda s, c=complex(re, im): abs(s - c))
        assert round(s.real, decimals) == pytest.approx(re, abs=1e-12), mode
        assert round(abs(s.imag), decimals) == pytest.approx(im, abs=1e-12), mode
        if im:
            assert np.min(np.abs(eigs - s.conjugate())) <= 1e-12 * abs(s), f"{mode}: conjugate missing"
    assert np.sum(np.abs(eigs) <= 1e-6) == 1  # mode 3, the structural zero
    assert len(modes_json["modes"]) == 5
    assert sorted(m["stability"].split()[0] for m in modes_json["modes"]) == [
        "neutral", "stable", "stable", "stable", "unstable"]


def test_modes_csv_lists_seven_eigenvalues(cli, modes_json):
    rows = list(csv.reader(io.StringIO(cli("modes", "--format", "csv").out)))
    assert rows[0][:2] == ["real_rad_per_s", "imag_rad_per_s"]
    assert [[float(r[0]), float(r[1])] for r in rows[1:]] == modes_json["eigenvalues"]


def test_modes_nonlinear_model_differs_in_the_slow_modes(cli, modes_json):
    run = cli("modes", "--model", "nonlinear", "--format", "json")
    assert run.code == 0 and run.err == ""
    nonlinear = json.loads(run.out)
    assert nonlinear["model"] != modes_json["model"]
    # its A against central finite differences of f at the nominal (level) point, eta scaled by dtau1
    from hsv_casadi.case_file import load_case
    from hsv_casadi.model import build_model

    vehicle = load_case("chavez_schmidt_1994")
    model, nom = build_model(vehicle, freestream="fixed"), vehicle.nominal
    V = nom.freestream.velocity
    x0 = np.array([0.0, V * math.cos(nom.alpha), nom.alpha, nom.alpha, 0.0, 0.0, 0.0])
    u0, p0 = nom.controls.as_list(), model.default_p()
    steps = [1.0, 1e-3, 1e-6, 1e-6, 1e-6, 1e-5, 1e-5]
    fd = np.column_stack([
        (np.asarray(model.f(x0 + e, u0, p0)) - np.asarray(model.f(x0 - e, u0, p0))).ravel() / (2 * dx)
        for dx, e in ((dx, dx * np.eye(7)[j]) for j, dx in enumerate(steps))])
    s = np.array([1, 1, 1, 1, 1, vehicle.elastic.dtau1, vehicle.elastic.dtau1])
    fd = s[:, None] * fd / s[None, :]
    A_cli = np.array(nonlinear["A"])
    for j in range(7):
        np.testing.assert_allclose(A_cli[:, j], fd[:, j], rtol=0, atol=1e-6 * max(np.abs(fd[:, j]).max(), 1e-300),
                                   err_msg=f"column {j}")
    paper, exact = to_complex(modes_json["eigenvalues"]), to_complex(nonlinear["eigenvalues"])
    assert len(exact) == 7

    def slow_pair(eigs):
        return max((s for s in eigs if s.imag > 0), key=lambda s: -abs(s))

    def fast_pair(eigs):
        return max((s for s in eigs if s.imag > 0), key=abs)

    # the bending mode agrees closely; the phugoid (kinematics the paper drops) does not
    assert abs(fast_pair(exact) - fast_pair(paper)) <= 1e-3 * abs(fast_pair(paper))
    assert abs(slow_pair(exact) - slow_pair(paper)) > 0.1 * abs(slow_pair(paper))


@pytest.mark.parametrize("suffix", [".npz", ".mat"])
def test_modes_output_arrays(cli, tmp_path, modes_json, suffix):
    path = tmp_path / f"modes{suffix}"
    run = cli("modes", "--format", "json", "--output", str(path))
    assert run.code == 0 and run.err == ""
    assert json.loads(run.out) == modes_json
    if suffix == ".npz":
        with np.load(path) as data:
            arrays = {k: data[k] for k in data.files}
    else:
        arrays = scipy.io.loadmat(path)
    A, B = np.asarray(arrays["A"]), np.asarray(arrays["B"])
    eig = np.asarray(arrays["eigenvalues"]).ravel()
    assert A.shape == (7, 7) and B.shape == (7, 3) and eig.shape == (7,)
    assert np.iscomplexobj(eig)
    np.testing.assert_allclose(eig, to_complex(modes_json["eigenvalues"]), rtol=1e-15, atol=0)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(eig),
                               rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# the console script, as installed


def _console_script() -> str:
    name = "hsv-casadi.exe" if sys.platform == "win32" else "hsv-casadi"
    candidate = Path(sysconfig.get_path("scripts")) / name
    if candidate.is_file():
        return str(candidate)
    found = which("hsv-casadi")
    assert found, "the hsv-casadi console script is not installed"
    return found


def test_console_script_derivatives_json(nominal_json):
    result = subprocess.run([_console_script(), "derivatives", "--format", "json"], capture_output=True,
                            text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    payload = json.loads(result.stdout)
    assert len(payload["derivatives"]) == 32
    assert payload == nominal_json
    bad = subprocess.run([_console_script(), "derivatives", "--ad", "1.5"], capture_output=True, text=True,
                         timeout=120, check=False)
    assert bad.returncode == 2 and bad.stdout == "" and len(bad.stderr.splitlines()) == 1
    assert "A_D" in bad.stderr and "Traceback" not in bad.stderr


# ---------------------------------------------------------------------------------------------
# errors carry the arguments they name: the CLI spells them as its flags from one table


def test_every_argument_an_error_names_has_a_flag():
    """Each ``Arg("name", ...)`` the library raises is in the CLI's table (else the CLI would show
    the Python spelling)."""
    import re

    from hsv_casadi.cli.options import FLAGS, POINT_FLAGS

    named = set()
    for path in (REPO / "hsv_casadi").rglob("*.py"):
        named |= set(re.findall(r"\bArg\(\"(\w+)\"", path.read_text()))
    assert named and named - {"point"} <= set(FLAGS), sorted(named - set(FLAGS))
    from hsv_casadi.sweep.grid import POINT_AXES
    assert set(POINT_FLAGS) == set(POINT_AXES)


def test_an_error_names_its_arguments_in_python_and_as_flags(paper_vehicle):
    import pickle

    from hsv_casadi.cli.options import cli_message
    from hsv_casadi.errors import InputError
    from hsv_casadi.flight import FlightCondition
    from hsv_casadi.trim import steady_spec

    condition = FlightCondition.from_mach_altitude(8.0, 85000.0)
    with pytest.raises(InputError) as info:
        steady_spec(paper_vehicle, condition, load_factor=1.5, fix={"q": 0.01})
    exc = info.value
    assert str(exc).startswith("fix={'q': ...} contradicts load_factor=1.5: the pull-up needs q = ")
    assert cli_message(exc).startswith("--fix q contradicts --load-factor 1.5: the pull-up needs q = ")
    assert (exc.argument, exc.key) == ("fix", "q")
    again = pickle.loads(pickle.dumps(exc))  # through a process pool
    assert (str(again), cli_message(again), again.argument) == (str(exc), cli_message(exc), "fix")
    with pytest.raises(InputError) as info:  # user text with braces stays as it was written
        steady_spec(paper_vehicle, condition, free=["{0}"])
    assert str(info.value).startswith("condition '{0}': unknown") and "(and free=('q',) releases" in str(info.value)
    assert "(and --free q releases" in cli_message(info.value)
