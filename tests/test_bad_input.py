"""Bad input and output, found by trying (docs/conventions.md).

Every case: its exit code (0, 1 no answer, 2 bad input, 130 interrupted), exactly one stderr
line naming the problem, no traceback, and no file left behind.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from cli_run import assert_one_line_failure, invoke, mat_strings
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hsv_casadi as hsv
import hsv_casadi.cli.derivatives as cli_derivatives
from hsv_casadi.case_file import load_case
from hsv_casadi.errors import AtmosphereError, CaseFileError, InputError, PhysicsError
from hsv_casadi.flight import FlightCondition
from hsv_casadi.linearize import sorted_eigenvalues
from hsv_casadi.output import report as report_module
from hsv_casadi.output.atomic import write_atomic
from hsv_casadi.sweep import runner
from hsv_casadi.trim import trim as api_trim  # hsv.trim; the attribute is the subpackage once that is imported

BASE = ("--mach", "8", "--altitude", "85000ft")
CASE_FILE = Path(__file__).resolve().parents[1] / "trim_cases" / "chavez_schmidt_1994.toml"
STATES = ["h", "u", "alpha", "theta", "q", "eta", "eta_dot"]
CONTROLS = ["delta", "A_D", "T0"]


def one_line(run, code: int, *words: str) -> str:
    """Exit ``code``, no traceback, exactly one stderr line containing every word (stdout free)."""
    assert "Traceback" not in run.err, run.err
    assert run.code == code, (run.code, run.err)
    lines = run.err.splitlines()
    assert len(lines) == 1, run.err
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


# ---------------------------------------------------------------------------------------------
# 1. atomic writes and refused output paths


@pytest.mark.parametrize("interrupt", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_write_failing_midway_leaves_nothing(tmp_path, interrupt):
    target = tmp_path / "out.json"

    def write(tmp: Path) -> None:
        tmp.write_bytes(b'{"half": ')
        raise interrupt

    with pytest.raises(type(interrupt)):
        write_atomic(target, write)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("interrupt", [RuntimeError("disk full"), KeyboardInterrupt()])
def test_write_failing_midway_keeps_the_good_file(tmp_path, interrupt):
    target = tmp_path / "out.json"
    target.write_text('{"good": true}\n')

    def write(tmp: Path) -> None:
        tmp.write_bytes(b'{"half": ')
        raise interrupt

    with pytest.raises(type(interrupt)):
        write_atomic(target, write)
    assert target.read_text() == '{"good": true}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


@pytest.mark.parametrize("suffix", [".npz", ".json"])
def test_cli_interrupted_while_writing(tmp_path, monkeypatch, suffix):
    """Ctrl-C inside the file writer: exit 130, one line, the old file intact, no temp file."""
    target = tmp_path / f"d{suffix}"
    target.write_bytes(b"GOOD")

    def broken(fh, **arrays):
        fh.write(b"PK\x03\x04 half")
        raise KeyboardInterrupt

    if suffix == ".npz":
        monkeypatch.setattr(report_module.np, "savez", broken)
    else:
        real = Path.write_text

        def half(self, text, *args, **kwargs):
            real(self, text[:10], *args, **kwargs)
            raise KeyboardInterrupt

        monkeypatch.setattr(Path, "write_text", half)
    run = invoke("derivatives", "--output", str(target))
    assert_one_line_failure(run, 130, "interrupted")
    assert target.read_bytes() == b"GOOD"
    assert [p.name for p in tmp_path.iterdir()] == [target.name]


def test_cli_write_error_midway(tmp_path, monkeypatch):
    """An OSError inside the writer (disk full): exit 2, one line, the old file intact."""
    target = tmp_path / "d.npz"
    target.write_bytes(b"GOOD")

    def broken(fh, **arrays):
        fh.write(b"PK half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(report_module.np, "savez", broken)
    run = invoke("derivatives", "--output", str(target))
    assert_one_line_failure(run, 2, str(target), "No space left on device")
    assert target.read_bytes() == b"GOOD"
    assert [p.name for p in tmp_path.iterdir()] == ["d.npz"]


def test_output_missing_directory():
    run = invoke("derivatives", "--output", "/nonexistent/dir/x.json")
    assert_one_line_failure(run, 2, "/nonexistent/dir", "does not exist")
    assert not Path("/nonexistent").exists()


def test_output_is_a_directory(tmp_path):
    run = invoke("trim", *BASE, "--output", str(tmp_path))
    assert_one_line_failure(run, 2, str(tmp_path), "is a directory")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root passes the access check")
def test_output_unwritable_directory(tmp_path):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        run = invoke("derivatives", "--output", str(locked / "x.json"))
        assert_one_line_failure(run, 2, str(locked), "not writable")
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o700)


@pytest.mark.parametrize("path, words", [
    ("/proc/x.json", ("/proc/x.json",)),  # passes the access check as root; the write itself fails
    ("/proc/version", ("/proc/version",)),
    ("/proc/self/x.json", ("/proc/self/x.json",)),
])
def test_output_in_proc(path, words):
    run = invoke("derivatives", "--output", path)
    assert_one_line_failure(run, 2, *words)
    assert not Path(path).exists() or path == "/proc/version"


@pytest.mark.parametrize("command", ["trim", "linearize"])
@pytest.mark.parametrize("fmt", ["json", "csv", "table"])
def test_no_answer_writes_no_file_but_prints_the_report(tmp_path, command, fmt):
    out = tmp_path / "r.json"
    run = invoke(command, "--mach", "2", "--altitude", "60000ft", "--format", fmt, "--output", str(out))
    one_line(run, 1, "no answer", "inlet")
    assert list(tmp_path.iterdir()) == []
    if fmt == "json":
        assert json.loads(run.out)["status"] == "diffuser-unstart"
    elif fmt == "csv":
        rows = list(csv.DictReader(io.StringIO(run.out)))
        assert rows[0]["status"] == "diffuser-unstart"
    else:
        assert "status: diffuser-unstart" in run.out and "NOT a trim" in run.out


@pytest.mark.parametrize("argv, words", [
    (("--free", "u_dot", "--target", "u_dot=1"), ("--free u_dot", "--target u_dot")),
    (("--free", "u_dot", "--free", "u_dot"), ("--free u_dot", "twice")),
    (("--mach", "7"), ("--mach", "twice")),
    (("--altitude", "80000ft"), ("--altitude", "twice")),
])
def test_contradicting_or_repeated_flags(tmp_path, argv, words):
    out = tmp_path / "t.json"
    run = invoke("trim", *BASE, *argv, "--output", str(out))
    assert_one_line_failure(run, 2, *words)
    assert not out.exists()


# ---------------------------------------------------------------------------------------------
# 2. failure reasons name the dominant physics


@pytest.fixture(scope="module")
def atm_model():
    from hsv_casadi import build_model

    return build_model(load_case(), freestream="atmosphere")


@pytest.mark.parametrize("mach, altitude_ft", [(1.2, 30e3), (2.0, 60e3), (3.0, 60e3), (3.0, 80e3)])
def test_low_mach_inlet_cannot_start(atm_model, mach, altitude_ft):
    tp = api_trim(atm_model, FlightCondition.from_mach_altitude(mach, altitude_ft))
    assert tp.status in ("inlet-subsonic", "diffuser-unstart"), tp.reason
    assert tp.reason.startswith("the inlet cannot start") and "chokes before thrust" not in tp.reason


def test_mach_1_inlet_subsonic(atm_model):
    tp = api_trim(atm_model, FlightCondition.from_mach_altitude(1.0, 60e3))
    assert tp.status == "inlet-subsonic", tp.reason
    assert "not supersonic" in tp.reason


def test_cli_mach_2_inlet():
    run = invoke("trim", "--mach", "2", "--altitude", "60000ft")
    line = one_line(run, 1, "no answer", "the inlet cannot start at M = 2")
    assert "the combustor chokes before" not in line
    assert "status: diffuser-unstart" in run.out


@pytest.mark.parametrize("altitude_ft", [85000 / 0.3048, 150e3])
def test_lift_limit(atm_model, altitude_ft):
    tp = api_trim(atm_model, FlightCondition.from_mach_altitude(8.0, altitude_ft))
    assert tp.status == "lift-limit", tp.reason
    assert tp.reason.startswith("lift cannot balance the weight") and "dynamic pressure" in tp.reason


def test_cli_lift_limit_85km():
    run = invoke("trim", "--mach", "8", "--altitude", "85000m", "--format", "json")
    one_line(run, 1, "lift cannot balance the weight", "0.417 psf")
    assert json.loads(run.out)["status"] == "lift-limit"


def test_closest_valid_point_is_valid(atm_model):
    """'closest valid point' only where every validity margin holds; otherwise 'best point found'."""
    from hsv_casadi.trim.nlp import TRIM_CONSTRAINTS

    for mach, h in ((2.0, 60e3), (3.0, 60e3), (8.0, 40e3), (8.0, 150e3), (1.2, 30e3)):
        tp = api_trim(atm_model, FlightCondition.from_mach_altitude(mach, h))
        valid = min(tp.margins[k] for k in TRIM_CONSTRAINTS) >= -1e-9
        if "closest valid point" in tp.reason:
            assert valid, (mach, h, tp.reason)
        if not valid:
            assert "best point found (it violates" in tp.reason, (mach, h, tp.reason)


# ---------------------------------------------------------------------------------------------
# 3. keys, saved A/B, margin columns, eigenvalue order


@pytest.fixture(scope="module")
def trim_json():
    run = invoke("trim", *BASE, "--format", "json")
    assert run.code == 0, run.err
    return json.loads(run.out)


def test_dynamic_pressure_keys(trim_json):
    assert "q_inf_vehicle_gamma_psf" in trim_json
    assert "dynamic_pressure_air_gamma_psf" in trim_json["flight_condition"]
    assert not any(k in ("q_psf", "dynamic_pressure_psf", "q_inf_psf") for k in trim_json)
    run = invoke("trim", *BASE, "--format", "csv")
    header = next(csv.reader(io.StringIO(run.out)))
    assert "q_inf_vehicle_gamma_psf" in header


def test_csv_margin_columns_carry_units():
    run = invoke("trim", *BASE, "--format", "csv")
    header = next(csv.reader(io.StringIO(run.out)))
    margins = [h for h in header if h.startswith("margin_")]
    assert margins
    assert all(re.fullmatch(r"margin_\w+_(nd|deg|R|ft)", h) for h in margins), margins
    assert {"margin_alpha_max_deg", "margin_T0_max_R", "margin_A_D_min_nd", "margin_combustor_unchoked_nd",
            "margin_altitude_above_floor_ft"} <= set(margins)


def _load(path: Path) -> dict:
    if path.suffix == ".json":
        d = json.loads(path.read_text())
        return d.get("linear_model", d)
    if path.suffix == ".npz":
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    return scipy.io.loadmat(path)


def _strings(d: dict, key: str, suffix: str) -> list[str]:
    if suffix == ".mat":
        return mat_strings(d[key])
    if suffix == ".npz":
        return [str(s) for s in np.asarray(d[key]).ravel()]
    return list(d[key])


@pytest.mark.parametrize("suffix", [".npz", ".mat", ".json"])
@pytest.mark.parametrize("command", ["modes", "trim", "linearize"])
def test_saved_A_B_carry_names_units_coordinates(tmp_path, command, suffix):
    out = tmp_path / f"ab{suffix}"
    argv = (command, "--output", str(out)) + (() if command == "modes" else BASE)
    run = invoke(*argv)
    assert run.code == 0, run.err
    d = _load(out)
    A, B = np.asarray(d["A"], dtype=float), np.asarray(d["B"], dtype=float)
    assert A.shape == (7, 7) and B.shape == (7, 3)
    states, controls = _strings(d, "states", suffix), _strings(d, "controls", suffix)
    assert controls == CONTROLS and len(states) == 7
    if command != "modes":  # modes of the paper's model use its own coordinates (dtau1_eta, ...)
        assert states == STATES
    assert len(_strings(d, "state_units", suffix)) == 7 and len(_strings(d, "control_units", suffix)) == 3
    coords = d["coordinates"]
    coords = coords if isinstance(coords, str) else " ".join(mat_strings(coords) if suffix == ".mat" else
                                                                [str(np.asarray(coords))])
    assert coords.strip()


def _pairs(values) -> list[complex]:
    return [complex(r, i) for r, i in values]


def _assert_documented_order(eig: list[complex]) -> None:
    keys = [(-round(s.real, 12), -round(s.imag, 12)) for s in eig]
    assert keys == sorted(keys), eig


@pytest.mark.parametrize("argv", [("modes",), ("modes", "--model", "nonlinear"), ("trim", *BASE),
                                  ("linearize", *BASE)])
def test_eigenvalue_order_in_json(argv):
    run = invoke(*argv, "--format", "json")
    assert run.code == 0, run.err
    d = json.loads(run.out)
    eig = _pairs(d["eigenvalues"])
    assert d["eigenvalue_order"] == "decreasing real part, then decreasing imaginary part"
    _assert_documented_order(eig)
    A = np.asarray(d["A"] if "A" in d else d["linear_model"]["A"])
    np.testing.assert_allclose(np.array(eig), sorted_eigenvalues(A), rtol=1e-9, atol=1e-12)
    if "modes" in d:
        _assert_documented_order([complex(*m["eigenvalue"]) for m in d["modes"]])


@pytest.mark.parametrize("argv", [("modes",), ("trim", *BASE)])
def test_eigenvalue_order_in_tables(argv):
    run = invoke(*argv)
    assert run.code == 0, run.err
    rows = re.findall(r"^\d+\s+(-?[\d.]+(?:e[+-]\d+)?)\s+(±[\d.]+(?:e[+-]\d+)?|0)\s", run.out, flags=re.M)
    values = [complex(float(r), float(i.lstrip("±"))) for r, i in rows]
    assert len(values) >= 3
    _assert_documented_order(values)


# ---------------------------------------------------------------------------------------------
# 4. case files


def test_case_name_with_toml_suffix(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # not an existing path here
    assert load_case("chavez_schmidt_1994.toml") == load_case("chavez_schmidt_1994")
    run = invoke("derivatives", "--case", "chavez_schmidt_1994.toml")
    assert run.code == 0 and "case chavez_schmidt_1994" in run.out


def test_unknown_case_name_with_toml_suffix(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    run = invoke("derivatives", "--case", "no_such_case.toml")
    assert_one_line_failure(run, 2, "no_such_case.toml", "not found")


def test_case_file_with_bom(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + CASE_FILE.read_bytes())
    vehicle = load_case(path)
    assert vehicle.nominal == load_case().nominal
    run = invoke("derivatives", "--case", str(path))
    assert run.code == 0, run.err


@pytest.mark.parametrize("key, value", [("mach", "6.0"), ("velocity_ft_per_s", "2383.6"),
                                        ("temperature_R", "600.0")])
def test_freestream_contradiction_refused(tmp_path, key, value):
    text = CASE_FILE.read_text()
    new, n = re.subn(rf"(?m)^{key} = \S+", f"{key} = {value}", text.split("[nominal]")[0])
    assert n == 1
    path = tmp_path / "bad.toml"
    path.write_text(new + "[nominal]" + text.split("[nominal]", 1)[1])
    with pytest.raises(CaseFileError) as exc:
        load_case(path)
    msg = str(exc.value)
    for word in ("freestream.velocity_ft_per_s", "freestream.mach", "freestream.temperature_R",
                 "ratio_of_specific_heats", "gas_constant", value):
        assert word in msg, (word, msg)
    run = invoke("derivatives", "--case", str(path))
    assert_one_line_failure(run, 2, "contradicts", f"{key} = {value}")


def test_packaged_freestream_within_tolerance():
    v = load_case()
    fs = v.nominal.freestream
    off = abs(fs.velocity / (fs.mach * math.sqrt(v.gas.gamma * v.gas.R * fs.temperature)) - 1.0)
    assert 0.005 < off < 0.02  # the paper's own 0.9 % (gamma = 1.43), accepted


# ---------------------------------------------------------------------------------------------
# 5. Ctrl-C, and CasADi's prints and warnings held back


def test_ctrl_c_in_handler(monkeypatch):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_derivatives, "cmd_derivatives", interrupted)
    run = invoke("derivatives")
    assert_one_line_failure(run, 130, "interrupted")


def test_casadi_output_held_back(monkeypatch):
    import sys

    import casadi as ca

    real = cli_derivatives.cmd_derivatives

    def noisy(args):
        x = ca.MX.sym("x")
        ca.Function("f", [x], [x.printme(3)])(2.0)  # CasADi prints on sys.stdout
        s = ca.SX.sym("s")  # a CasADi WARNING on sys.stderr
        ca.nlpsol("s", "ipopt", {"x": s, "f": (s - 1) ** 2},
                  {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"})(x0=5, lbx=0, ubx=1)
        print("plain print")
        print("plain stderr", file=sys.stderr)
        return real(args)

    monkeypatch.setattr(cli_derivatives, "cmd_derivatives", noisy)
    run = invoke("derivatives")
    assert run.code == 0 and run.err == "", run.err
    assert "|>" not in run.out and "plain" not in run.out and run.out.startswith("Stability")


def test_casadi_output_held_back_on_failure(monkeypatch):
    import sys

    def noisy(args):
        print("CasADi - WARNING(noise)", file=sys.stderr)
        raise PhysicsError("the combustor chokes")

    monkeypatch.setattr(cli_derivatives, "cmd_derivatives", noisy)
    run = invoke("derivatives")
    assert_one_line_failure(run, 1, "no answer: the combustor chokes")


# ---------------------------------------------------------------------------------------------
# 6. short decimals in tables and headers

LONG = re.compile(r"\d\.\d*(0000000|9999999)\d")


@pytest.mark.parametrize("argv, shown", [
    (("trim", *BASE, "--fix", "T0=2000R"), "T0 = 2000 R"),
    (("trim", *BASE, "--fix", "delta=30.02deg"), "delta = 30.02 deg"),
    (("derivatives", "--alpha", "2.02"), "alpha = 2.02 deg"),
    (("modes", "--alpha", "2.02", "--delta", "30.02"), "delta = 30.02 deg"),
])
def test_tables_print_short_decimals(argv, shown):
    run = invoke(*argv)
    assert run.code in (0, 1), run.err
    assert shown in run.out
    assert not LONG.search(run.out), LONG.search(run.out)
    assert not LONG.search(run.err)


# ---------------------------------------------------------------------------------------------
# 7. library messages in API terms; property tests of input validation


def test_flight_messages_use_argument_names():
    with pytest.raises(InputError) as exc:
        FlightCondition.from_freestream_values(8.0, 45.0, 400.0, velocity=1e6)
    assert "from velocity" in str(exc.value) and "--" not in str(exc.value)


def test_library_messages_have_no_flags():
    root = Path(__file__).resolve().parents[1] / "hsv_casadi"
    offenders = []
    for path in root.rglob("*.py"):
        if "cli" in path.relative_to(root).parts:
            continue
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if re.search(r"""f?["'][^"'#]*\s--[a-z][\w-]*""", line) and not line.lstrip().startswith("#"):
                offenders.append(f"{path.name}:{n}: {line.strip()}")
    docstring_ok = [o for o in offenders if "``--" in o or "-- constant-q" in o]
    assert [o for o in offenders if o not in docstring_ok] == []


BAD_TEXT = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "NaN", "+inf", "1e400", "-1e400", "", " ", "abc", "1_0", "--"]),
    st.floats(max_value=0.0, allow_nan=False, allow_infinity=False).map(repr),
    st.floats(min_value=1e3, allow_nan=False, allow_infinity=False).map(repr),
)
BAD_ALTITUDE = st.one_of(
    st.sampled_from(["nan", "inf", "-inf", "NaN", "1e400", "", "abc", "-1ft", "87km", "1e9"]),
    st.floats(max_value=-1e-3, allow_nan=False, allow_infinity=False).map(repr),
    st.floats(min_value=86e3 / 0.3048 + 1.0, allow_nan=False, allow_infinity=False).map(repr),
)
FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@FAST
@given(text=BAD_TEXT)
def test_bad_mach_text_exit_2(text):
    run = invoke("trim", "--mach", text, "--altitude", "85000ft")
    assert_one_line_failure(run, 2, "--mach")


@FAST
@given(text=BAD_ALTITUDE)
def test_bad_altitude_text_exit_2(text):
    run = invoke("trim", "--mach", "8", "--altitude", text)
    assert_one_line_failure(run, 2, "altitude")


NUMBERS = st.floats(allow_nan=True, allow_infinity=True)


@settings(max_examples=200, deadline=None)
@given(mach=NUMBERS, altitude=NUMBERS)
def test_flight_condition_raises_only_documented_errors(mach, altitude):
    try:
        c = FlightCondition.from_mach_altitude(mach, altitude)
    except (InputError, PhysicsError, AtmosphereError) as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    assert 1.0 <= mach <= 40.0 and 0.0 <= altitude <= 86e3 / 0.3048 + 1e-6
    assert math.isfinite(c.velocity) and c.velocity > 0 and c.density > 0


@settings(max_examples=100, deadline=None)
@given(velocity=NUMBERS, altitude=st.floats(0.0, 280e3), q=NUMBERS)
def test_other_flight_constructors_raise_only_documented_errors(velocity, altitude, q):
    for make in (lambda: FlightCondition.from_velocity_altitude(velocity, altitude),
                 lambda: FlightCondition.from_mach_dynamic_pressure(8.0, q),
                 lambda: FlightCondition.from_freestream_values(8.0, 45.0, 400.0, velocity=velocity)):
        try:
            make()
        except (InputError, PhysicsError, AtmosphereError) as exc:
            assert str(exc) and "\n" not in str(exc)


# ---------------------------------------------------------------------------------------------
# 8. Found by a review of the sweep, export, analysis commands


def test_export_into_an_unwritable_place_is_one_line(tmp_path):
    run = invoke("export", "--output", "/proc", "--mach", "8", "--altitude", "85kft")
    assert_one_line_failure(run, 2, "/proc")


def test_a_trailing_slash_names_a_directory(tmp_path):
    target = tmp_path / "m.png"
    run = invoke("modes", "--plot", f"{target}/")
    assert_one_line_failure(run, 2, "path separator")
    assert not target.exists()


def test_sweep_refuses_what_the_other_commands_refuse(tmp_path):
    out = tmp_path / "x.nc"
    base = ["sweep", "--mach", "8", "--altitude", "85000ft", "--output", str(out)]
    for extra, words in ((["--fix", "T0=2000R", "--fix", "T0=1500R"], "given twice"),
                         (["--mode", "fixed", "--ad", "1.5"], "(0, 1)"),
                         (["--fix", "T0=2000R", "--param", "k_aero=-1"], "positive"),
                         (["--fix", "T0=2000R", "--param", "k_aero=0,1"], "positive")):
        assert_one_line_failure(invoke(*base, *extra), 2, words)
    assert list(tmp_path.iterdir()) == []


def test_plot_refuses_a_swept_coordinate(tmp_path):
    nc = tmp_path / "jac.nc"
    assert invoke("sweep", "--mode", "fixed", "--mach", "6,8", "--altitude", "70kft,80kft", "--alpha", "-4:0:2",
                  "--output", str(nc)).code == 0
    run = invoke("plot", str(nc), "--what", "alpha", "--output", str(tmp_path / "m.png"))
    assert_one_line_failure(run, 2, "swept coordinate")
    assert not (tmp_path / "m.png").exists()
    fixed = tmp_path / "t0.nc"
    assert invoke("sweep", "--mach", "7,8", "--altitude", "85kft", "--fix", "T0=2000R", "--output", str(fixed),
                  "--workers", "1").code == 0
    run = invoke("plot", str(fixed), "--what", "T0", "--output", str(tmp_path / "m.png"))
    assert_one_line_failure(run, 2, "T0 is fixed at 2000 R")
    assert not (tmp_path / "m.png").exists()


def test_report_checks_the_sweep_file_before_writing(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    bad = tmp_path / "s.npz"
    bad.write_text("not a sweep")
    assert_one_line_failure(invoke("report", "--output", str(out), "--sweep", str(bad)), 2, "sweep file")
    assert list(out.iterdir()) == []


def test_zeros_station_needs_nz_and_lies_on_the_body():
    assert_one_line_failure(invoke("zeros", "--input", "delta", "--output-signal", "theta", "--station", "30ft"),
                            2, "nz only")
    assert_one_line_failure(invoke("zeros", "--input", "delta", "--output-signal", "nz", "--station", "-1000ft"),
                            2, "between the nose")


def test_transmission_zeros_station_needs_the_mass_centre(paper_vehicle):
    model = hsv.build_model(paper_vehicle, freestream="fixed")
    lin = hsv.paper_state_space(paper_vehicle, hsv.stability_derivatives(model, paper_vehicle.nominal))
    with pytest.raises(InputError, match="x_cg_ft"):
        hsv.transmission_zeros(lin, ["delta"], ["nz"], station_ft=30.0, g=paper_vehicle.mass.g)
    with pytest.raises(InputError, match="give g"):
        hsv.transmission_zeros(lin, ["delta"], ["nz"])
    at_cg = hsv.transmission_zeros(lin, ["delta"], ["nz"], x_cg_ft=paper_vehicle.geometry.x_cg,
                                   g=paper_vehicle.mass.g)
    explicit = hsv.transmission_zeros(lin, ["delta"], ["nz"], station_ft=paper_vehicle.geometry.x_cg,
                                      x_cg_ft=paper_vehicle.geometry.x_cg, g=paper_vehicle.mass.g)
    assert [z.value for z in at_cg.zeros] == [z.value for z in explicit.zeros]


def test_one_case_hash_for_sweeps_and_exports(tmp_path, paper_vehicle):
    from hsv_casadi.mpc import export as mpc_export
    from hsv_casadi.parameters import case_hash
    from hsv_casadi.sweep import grid

    assert grid.case_hash is case_hash and mpc_export.case_hash is case_hash
    assert case_hash(paper_vehicle) == case_hash(hsv.load_case("chavez_schmidt_1994"))


def test_linearize_batch_names_a_wrong_p(paper_vehicle):
    model = hsv.build_model(paper_vehicle, freestream="atmosphere")
    with pytest.raises(InputError, match=r"P must be \(N, 9\) or \(9,\) \(the model's p: mass, Iyy, x_cg"):
        hsv.linearize_batch(model, np.zeros((2, 7)), np.zeros((2, 3)), [1.0, 1.0])
    x, u = np.zeros(7), np.zeros(3)
    for args, name in (((x, u, [1.0, 1.0, 1.0]), "p"), ((x[:6], u, model.default_p()), "x"),
                       ((x, u[:2], model.default_p()), "u")):
        with pytest.raises(InputError, match=rf"jacobian_model: {name} must have") as err:
            hsv.jacobian_model(model, *args)
        assert err.value.argument == name


def test_export_refuses_a_sample_time_rk4_cannot_follow(tmp_path):
    run = invoke("export", "--output", str(tmp_path), "--mach", "8", "--altitude", "85kft", "--dt", "1000s")
    assert_one_line_failure(run, 2, "unstable above")
    assert list(tmp_path.iterdir()) == []


# ---------------------------------------------------------------------------------------------
# 9. Faults and hostile input at the command line


def _subprocess(*argv: str, stdout, cwd=None):
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    return subprocess.run([sys.executable, "-m", "hsv_casadi", *argv], stdout=stdout, stderr=subprocess.PIPE,
                          text=True, env=env, cwd=cwd, timeout=300)


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_a_full_stdout_is_one_line_with_the_reason_and_what_was_written(tmp_path):
    out = tmp_path / "t.json"
    with open("/dev/full", "w") as full:
        proc = _subprocess("trim", "--mach", "8", "--altitude", "85kft", "--output", str(out), stdout=full)
        helped = _subprocess("--help", stdout=full)
    assert proc.returncode == 1 and len(proc.stderr.splitlines()) == 1, proc.stderr
    assert "No space left on device" in proc.stderr and f"written to {out}" in proc.stderr
    assert json.loads(out.read_text())["status"] == "converged"  # the result is kept, and said so
    assert helped.returncode == 1 and len(helped.stderr.splitlines()) == 1, helped.stderr
    assert "cannot write to stdout" in helped.stderr


def test_a_value_with_a_line_break_is_shown_escaped_on_one_line():
    line = assert_one_line_failure(invoke("trim", "--mach", "8", "--altitude", "85kft", "--load-factor", "inf\n"),
                                   2, "--load-factor")
    assert "inf\\n" in line


def test_a_huge_range_count_is_short_and_a_bad_scheduler_is_refused_at_once(tmp_path, monkeypatch):
    import time

    monkeypatch.chdir(tmp_path)
    line = assert_one_line_failure(invoke("sweep", "--mach", "5:12:1e-300", "--altitude", "85kft", "--output", "o.nc"),
                                   2, "too many")
    assert len(line) < 200, line
    started = time.monotonic()
    line = assert_one_line_failure(invoke("sweep", "--mach", "8", "--altitude", "85kft", "--fix", "T0=2000R",
                                          "--output", "o.nc", "--scheduler", "tcp://localhost:99999"), 2,
                                   "--scheduler 'tcp://localhost:99999'")
    assert time.monotonic() - started < 3.0 and "port" in line.lower()
    with pytest.raises(InputError, match="scheduler='tls://a:1'"):
        hsv.sweep(mach=8.0, altitude=85e3, fix={"T0": 2000.0}, scheduler="tls://a:1", output=str(tmp_path / "p.nc"))
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(("address", "says"), [
    ("tcp://no-such-host.invalid:8786", "the host 'no-such-host.invalid' is not known"),
    ("tcp://127.0.0.1:{port}", "nothing listens on port {port} of 127.0.0.1"),
])
def test_an_unknown_scheduler_host_or_a_closed_port_is_refused_without_dask_s_timeout(tmp_path, monkeypatch,
                                                                                      address, says):
    import socket
    import time

    if "{port}" in address:
        pytest.importorskip("distributed")  # the port is probed where the Dask run would start
    real = socket.getaddrinfo

    def resolver(host, *args, **kwargs):  # the unknown name answered at once, not by a name server
        if host == "no-such-host.invalid":
            raise socket.gaierror(socket.EAI_NONAME, "Name or service not known")
        return real(host, *args, **kwargs)

    monkeypatch.setattr(socket, "getaddrinfo", resolver)
    from hsv_casadi.sweep import runner

    monkeypatch.setattr(runner, "PROBE_SECONDS", 0.3)  # the refused port's retries: 2 s by default
    with socket.socket() as free:  # a port nothing listens on once this socket is closed
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    monkeypatch.chdir(tmp_path)
    started = time.monotonic()
    run = invoke("sweep", "--mach", "8", "--altitude", "85kft", "--fix", "T0=2000R", "--output", "o.nc",
                 "--scheduler", address.format(port=port))
    assert_one_line_failure(run, 2, says.format(port=port))
    assert time.monotonic() - started < 5.0  # Dask's client alone waits 10 s
    assert not list(tmp_path.iterdir())


def test_write_errors_name_the_flag(tmp_path):
    out = tmp_path / "z.npz"
    assert_one_line_failure(invoke("zeros", "--output", str(out)), 2, f"--output {out}: this output has no arrays")
    assert not out.exists()


def test_a_scheduler_that_goes_away_says_so_and_how_to_resume(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    from distributed.client import FutureCancelledError

    class Gone:
        key = "k"

        def result(self):
            raise FutureCancelledError("k", "scheduler-connection-lost")

    class Client:
        def __init__(self, address, timeout):
            pass

        def submit(self, *args, **kwargs):
            return Gone()

        def close(self):
            pass

    monkeypatch.setattr(distributed, "Client", Client)
    monkeypatch.setattr(distributed, "as_completed", lambda futures: iter(futures))
    monkeypatch.setattr(runner, "_probe", lambda scheduler: None)  # no scheduler listens: the stand-in Client is it
    out = tmp_path / "o.nc"
    run = invoke("sweep", "--mach", "8", "--altitude", "85kft", "--fix", "T0=2000R", "--output", str(out),
                 "--scheduler", "tcp://127.0.0.1:8786")
    line = assert_one_line_failure(run, 1, "Dask scheduler tcp://127.0.0.1:8786 went away", "rerun the same command")
    assert "nothing written" in line and not out.exists()


def test_an_invalid_fixed_mode_point_has_nan_numbers(paper_vehicle):
    ds = hsv.sweep(paper_vehicle, mode="fixed", mach=[8.0], altitude=[85e3], point={"alpha": [0.0, math.radians(-30)]},
                   workers=1)
    good, bad = (ds.isel(mach=0, altitude=0, alpha=i) for i in (0, 1))
    assert str(good.status.values) == "valid" and str(bad.status.values) == "invalid"
    assert np.isfinite(good.A.values).all() and np.isnan(bad.A.values).all()
    assert np.isnan(bad.eigenvalues.values).all() and np.isnan(bad.X_alpha.values).all()
    assert np.isfinite(bad.residual.values) and np.isfinite(bad.margin_forebody_compression.values)


def test_directory_outputs_are_created_when_their_parent_exists(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    base = ("export", "--format", "mat", "--mach", "8", "--altitude", "85kft")
    run = invoke(*base, "--output", "new/")
    assert run.code == 0, run.err
    assert (tmp_path / "new" / "manifest.json").is_file()
    again = assert_one_line_failure(invoke(*base, "--output", "new"), 2, "manifest.json", "--force")
    assert "new" in again
    assert invoke(*base, "--output", "new", "--force").code == 0
    (tmp_path / "file").write_text("x")
    assert_one_line_failure(invoke(*base, "--output", "file"), 2, "not a directory")
    assert_one_line_failure(invoke(*base, "--output", "missing/new"), 2, "no such directory")
    assert invoke("export", "--mach", "5", "--altitude", "110000ft", "--output", "none").code == 1  # no trim
    assert_one_line_failure(invoke(*base, "--dt", "1000s", "--output", "none"), 2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "new"]  # a failure leaves no directory
    assert not [p for p in (tmp_path / "new").iterdir() if p.name.startswith(".")]
    usage = " ".join(invoke("export", "--help").out.split("\n\n")[0].split())
    assert "--output DIR" in usage and "[--output DIR]" not in usage


def test_a_report_over_an_earlier_one_needs_force(tmp_path, monkeypatch):
    """A directory that holds a report is refused without --force, before any work and without
    touching it (writing a report into a new directory: test_cli_analysis.py's end-to-end test)."""
    pytest.importorskip("matplotlib")
    monkeypatch.chdir(tmp_path)
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "report.md").write_text("an earlier report")
    assert_one_line_failure(invoke("report", "--output", "out/"), 2, "report.md", "--force")
    assert [p.name for p in (tmp_path / "out").iterdir()] == ["report.md"]
    assert (tmp_path / "out" / "report.md").read_text() == "an earlier report"
