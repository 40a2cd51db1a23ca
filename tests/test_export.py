"""Export: serialized Functions load with plain CasADi, generated C matches to 1e-12, A/B files."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest
from cli_run import assert_one_line_failure, mat_strings
from scipy.io import loadmat

import hsv_casadi as hsv
from hsv_casadi.mpc import discretize_linear
from hsv_casadi.mpc.discretize import RK4_STABILITY
from hsv_casadi.mpc.export import build_c, case_hash, export, model_functions

FUNCTIONS = ("f", "F", "F_jac", "f_jac", "y", "constraints")


@pytest.fixture(scope="module")
def setup(paper_atm_model):
    model = paper_atm_model  # the session's model (conftest.py)
    tp = hsv.trim(model, hsv.FlightCondition.from_mach_altitude(8.0, 85e3))
    return model, tp


def _points(tp, n=5):
    rng = np.random.default_rng(11)
    x = np.array(tp.x)[:, None] + np.array([100.0, 20.0, 0.02, 0.02, 0.05, 0.5, 0.5])[:, None] * rng.uniform(
        -1, 1, (7, n))
    u = np.array(tp.u)[:, None] * (1.0 + 0.1 * rng.uniform(-1, 1, (3, n)))
    return x, u


def _relative(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = np.maximum(np.abs(b), 1e-300)
    return float(np.max(np.where(b == 0, np.abs(a), np.abs(a - b) / scale), initial=0.0))


def test_casadi_files_load_without_hsv_casadi(setup, tmp_path):
    model, tp = setup
    out = export(model, tp, tmp_path, "casadi", dt=0.02)
    assert set(out.files) == {f"{n}.casadi" for n in FUNCTIONS} | {"manifest.json"}
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["casadi_version"] == ca.CasadiMeta.version()
    assert manifest["case_hash"] == case_hash(model.vehicle) and manifest["dt_s"] == 0.02
    assert manifest["functions"]["F_jac"]["outputs"][0] == {"name": "A_d", "size": [7, 7]}
    x, u = _points(tp)
    np.save(tmp_path / "x.npy", x)
    np.save(tmp_path / "u.npy", u)
    # a fresh interpreter in which importing hsv_casadi fails
    script = (
        "import sys; sys.modules['hsv_casadi'] = None\n"
        "import casadi, numpy as np, json\n"
        f"d = {str(tmp_path)!r}\n"
        "x, u = np.load(d + '/x.npy'), np.load(d + '/u.npy')\n"
        "p = np.array(json.load(open(d + '/manifest.json'))['operating_point']['p'])\n"
        "out = {}\n"
        f"for n in {FUNCTIONS!r}:\n"
        "    F = casadi.Function.load(d + '/' + n + '.casadi').map(x.shape[1])\n"
        "    out[n] = [np.asarray(v).tolist() for v in F.call([x, u, p])]\n"
        "print(json.dumps(out))\n")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    loaded = json.loads(run.stdout)
    fns = model_functions(model, 0.02)
    for n in FUNCTIONS:
        ref = fns[n].map(x.shape[1]).call([x, u, tp.p])
        for a, b in zip(loaded[n], ref, strict=True):
            assert _relative(a, b) <= 1e-12, n


@pytest.mark.slow
def test_generated_c_builds_and_matches(setup, tmp_path):
    if shutil.which("gcc") is None or shutil.which("make") is None:
        pytest.fail("gcc and make are needed for the C export test (both are on the CI machine)")
    model, tp = setup
    out = export(model, tp, tmp_path, "c", dt=0.02)
    assert {"hsv_model.c", "hsv_model.h", "Makefile"} <= set(out.files)
    header = (tmp_path / "hsv_model.h").read_text()
    for n in FUNCTIONS:
        assert f"int {n}(const casadi_real** arg" in header
    assert "CFLAGS ?= -O2 -fPIC -fno-math-errno" in (tmp_path / "Makefile").read_text()
    # the generated C at -O0 (1.2 s to compile against 6.6 at the Makefile's -O2): what is tested
    # is that it builds and computes the model, not how fast
    lib = build_c(tmp_path, cflags="-O0 -fPIC -fno-math-errno")
    with pytest.raises(hsv.InputError, match="failed"):  # the flags are the compiler's: a bad one fails the build
        build_c(tmp_path, cflags="-fPIC -fno-such-flag")
    x, u = _points(tp)
    fns = model_functions(model, 0.02)
    for n in FUNCTIONS:
        ext = ca.external(n, str(lib))
        for k in range(x.shape[1]):
            for a, b in zip(ext.call([x[:, k], u[:, k], tp.p]), fns[n].call([x[:, k], u[:, k], tp.p]), strict=True):
                assert _relative(a, b) <= 1e-12, n


def test_acados_files(setup, tmp_path):
    model, tp = setup
    out = export(model, tp, tmp_path, "acados")
    info = json.loads((tmp_path / "acados.json").read_text())
    assert info["x"] == list(hsv.STATES) and info["con_h"] == list(model.constraint_names)
    assert info["p"] == list(model.p_names) and info["parameter_values"] == list(tp.p)
    assert "acados.json" in out.files
    f_expl = ca.Function.load(str(tmp_path / "f_expl.casadi"))
    f_impl = ca.Function.load(str(tmp_path / "f_impl.casadi"))
    con_h = ca.Function.load(str(tmp_path / "con_h.casadi"))
    x, u = _points(tp, 1)
    xdot = np.asarray(f_expl(x, u, tp.p))
    assert np.array_equal(xdot, np.asarray(model.f(x, u, tp.p)))
    assert np.all(np.asarray(f_impl(xdot, x, u, tp.p)) == 0.0)
    assert np.array_equal(np.asarray(con_h(x, u, tp.p)), np.asarray(model.constraints(x, u, tp.p)))


def test_mat_and_json_linear_model(setup, tmp_path):
    model, tp = setup
    export(model, tp, tmp_path, "mat", dt=0.05)
    lin = hsv.linearize(model, tp)
    zoh = discretize_linear(lin, 0.05)
    m = loadmat(tmp_path / "linear_model.mat")
    assert np.array_equal(m["A"], lin.A) and np.array_equal(m["B_d"], zoh.B_d)
    assert mat_strings(m["states"]) == list(hsv.STATES)
    assert mat_strings(m["control_units"]) == ["rad", "-", "R"]
    j = json.loads((tmp_path / "linear_model.json").read_text())
    assert np.array_equal(np.array(j["A_d"]), zoh.A_d) and j["dt_s"] == 0.05
    assert j["x0"] == list(tp.x) and j["u0"] == list(tp.u) and j["altitude_ft"] == 85000.0


def test_export_refuses_a_sample_time_rk4_cannot_follow(setup, tmp_path):
    """The library refuses it (not only the CLI), for every format, before writing anything."""
    model, tp = setup
    limit = RK4_STABILITY / float(np.max(np.abs(np.linalg.eigvals(hsv.linearize(model, tp).A))))
    for fmt in ("casadi", "mat"):
        with pytest.raises(hsv.InputError, match="unstable above") as err:
            export(model, tp, tmp_path, fmt, dt=1.01 * limit)
        assert err.value.argument == "dt"
        assert list(tmp_path.iterdir()) == []
    out = export(model, tp, tmp_path, "casadi", dt=1.01 * limit, substeps=2)  # two RK4 steps per sample
    assert out.manifest["rk4_substeps"] == 2


def test_cli_export(cli, tmp_path):
    run = cli("export", "--format", "mat", "--mach", "8", "--altitude", "85000ft", "--dt", "20ms",
              "--output", str(tmp_path))
    assert run.code == 0, run.err
    assert "linear_model.mat" in run.out and "case chavez_schmidt_1994" in run.out
    assert json.loads((tmp_path / "linear_model.json").read_text())["dt_s"] == pytest.approx(0.02)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left


def test_cli_export_refusals(cli, tmp_path):
    assert_one_line_failure(cli("export", "--mach", "8", "--altitude", "85000ft", "--output",
                                str(tmp_path / "missing" / "out")), 2, "no such directory")
    assert_one_line_failure(cli("export", "--mach", "8", "--altitude", "85000ft"), 2, "--output")
    assert_one_line_failure(cli("export", "--mach", "8", "--altitude", "85000ft", "--dt", "2deg",
                                "--output", str(tmp_path)), 2, "--dt")
    assert_one_line_failure(cli("export", "--mach", "8", "--altitude", "85000ft", "--dt", "0s",
                                "--output", str(tmp_path)), 2, "--dt")
    assert_one_line_failure(cli("export", "--format", "json", "--mach", "8", "--altitude", "85000ft",
                                "--output", str(tmp_path)), 2, "--format")
    assert list(tmp_path.iterdir()) == []


def test_cli_export_no_trim_writes_nothing(cli, tmp_path):
    run = cli("export", "--mach", "5", "--altitude", "110000ft", "--output", str(tmp_path))
    assert run.code == 1 and "Traceback" not in run.err
    assert len(run.err.splitlines()) == 1 and "no trim" in run.err
    assert list(tmp_path.iterdir()) == []
