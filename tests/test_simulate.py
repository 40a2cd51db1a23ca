"""``simulate``: the RK4 plant against CVODES, the time history, its files, the controllers' plumbing
and the ``simulate`` command's exit codes. Short runs (2 s) from the Mach 8 / 85,000 ft trim;
the tracking quality of the controllers is tested with them (tests/test_mpc.py)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from cli_run import assert_one_line_failure, invoke

import hsv_casadi as hsv
from hsv_casadi.errors import FreestreamModeError, InputError, PhysicsError
from hsv_casadi.flight import FlightCondition
from hsv_casadi.maneuver import Maneuver, Signal, step_maneuver
from hsv_casadi.model.vehicle import CONTROLS, STATES
from hsv_casadi.mpc import closed_loop, ocp
from hsv_casadi.mpc.discretize import step_function
from hsv_casadi.simulate import KINDS, build_controller, plant_functions, start_trim, violation_text, write
from hsv_casadi.simulate.history import STATE_VARIABLES
from hsv_casadi.sweep.dataset import NETCDF

DEG = math.pi / 180.0
START = {"mach": 8.0, "altitude": 85_000.0}


@pytest.fixture(scope="module")
def model(paper_atm_model):
    return paper_atm_model  # the session's model of the shipped case (conftest.py), the atmosphere's


@pytest.fixture(scope="module")
def trim_point(model):
    return start_trim(model, step_maneuver(**START, duration=1.0))


def short(duration: float = 2.0, **kwargs) -> Maneuver:
    return step_maneuver(**START, duration=duration, **kwargs)


@pytest.fixture(scope="module")
def diverging(model, trim_point):
    """The trim's inputs held after a 1 deg alpha perturbation: the short period diverges and the
    combustor chokes within 2 s."""
    return hsv.simulate(model, None, short(perturbation={"alpha": DEG}), trim_point=trim_point)


# --- the plant --------------------------------------------------------------------------------

def test_the_rk4_plant_follows_cvodes(model, trim_point):
    """Two seconds of the open-loop plant (inputs held, 0.5 deg perturbation): RK4 with 4 substeps
    of dt = 0.02 s against CVODES at 1e-12 tolerances, each state within 1e-5 of its scale."""
    x0 = np.array(trim_point.x) + 0.5 * DEG * np.eye(7)[STATES.index("alpha")]
    u, p = np.array(trim_point.u), np.array(trim_point.p)
    dt, K = 0.02, 100
    x = ca.SX.sym("x", 7)
    up = ca.SX.sym("up", 3 + p.size)
    grid = np.arange(1, K + 1) * dt
    cvodes = ca.integrator("plant", "cvodes", {"x": x, "p": up, "ode": model.f(x, up[:3], up[3:])}, 0.0, grid,
                           {"abstol": 1e-12, "reltol": 1e-12})
    exact = np.asarray(cvodes(x0=x0, p=np.concatenate([u, p]))["xf"], dtype=float).T
    scale = np.array([model.variable_scales[s] for s in STATES])

    def error(substeps: int) -> np.ndarray:
        F = step_function(model, dt, substeps)
        rk4 = np.empty((K, 7))
        xk = x0
        for k in range(K):
            xk = np.asarray(F(xk, u, p), dtype=float).ravel()
            rk4[k] = xk
        return np.max(np.abs(rk4 - exact) / scale, axis=0)

    fine, coarse = error(4), error(1)
    assert np.all(fine < 1e-5), dict(zip(STATES, fine, strict=True))  # the largest: eta_dot, the 18 rad/s mode
    assert np.max(coarse) > 100.0 * np.max(fine)  # fourth order: 4 substeps are 4^4 = 256 times closer
    assert np.max(np.abs(exact[-1] - x0) / scale) > 1e-3  # the run goes somewhere: the check can fail


def test_the_limits_are_every_margin_and_every_finite_bound(model, trim_point):
    plant = plant_functions(model, 0.02, 4)
    names = plant.limit_names
    assert names[:len(model.constraint_names)] == model.constraint_names
    assert {"alpha_min", "alpha_max", "q_min", "eta_max", "delta_min", "A_D_max", "T0_max", "T0_min"} <= set(names)
    assert not any(n.startswith("h_") for n in names) and "u_max" not in names  # h: the altitude margins
    g = np.asarray(plant.limits(trim_point.x, trim_point.u, trim_point.p), dtype=float).ravel()
    for name in ("alpha_min", "alpha_max", "delta_max", "T0_max"):
        assert g[names.index(name)] == pytest.approx(trim_point.margins[name], rel=1e-12)
    assert np.all(g >= 0.0)


def test_a_fixed_freestream_model_cannot_fly_a_maneuver(paper_model):
    with pytest.raises(FreestreamModeError, match="atmosphere"):
        hsv.simulate(paper_model, None, short())


# --- the time history -----------------------------------------------------------------------

def test_holding_the_trim_stays_at_the_trim(model, trim_point):
    calls: list[tuple[int, int]] = []
    ds = hsv.simulate(model, None, short(), trim_point=trim_point, progress=lambda done, total: calls.append(
        (done, total)))
    assert calls == [(k, 101) for k in range(1, 102)]
    condition = FlightCondition.from_mach_altitude(8.0, 85_000.0)
    assert ds.attrs["valid"] == "yes" and violation_text(ds) == ""
    assert ds.sizes["time"] == 101 and ds.time.values[-1] == pytest.approx(2.0)
    assert np.allclose(ds.h.values, 85_000.0, rtol=0, atol=1e-3)
    assert np.allclose(ds.V.values, condition.velocity, rtol=1e-9)
    assert np.allclose(ds.mach.values, 8.0, rtol=1e-9)
    assert np.allclose(ds.qbar.values, condition.dynamic_pressure, rtol=1e-9)
    # level and steady: the body-axis normal load carries the weight's body component, n_z = cos(theta)
    assert np.allclose(ds.nz.values, np.cos(ds.theta.values), rtol=0, atol=1e-8) and ds.nz.values[0] < 0.995
    assert np.allclose(ds.gamma.values, 0.0, atol=1e-9)
    assert np.allclose(ds.h_ref.values, 85_000.0) and np.allclose(ds.V_ref.values, condition.velocity)
    assert set(ds.status.values) == {"ok"} and np.all(np.isnan(ds.step_time.values))
    for j, name in enumerate(CONTROLS):
        assert np.all(ds[name].values == trim_point.u[j])


def test_every_variable_has_units_and_the_attributes_say_what_flew(model, trim_point):
    ds = hsv.simulate(model, None, short(0.1), trim_point=trim_point, params={"k_aero": 0.9})
    expected = {*STATE_VARIABLES, *CONTROLS, "h_ref", "V_ref", "V", "mach", "qbar", "nz", "gamma", "step_time",
                "status", *(f"margin_{n}" for n in plant_functions(model, 0.02, 4).limit_names)}
    assert set(ds.data_vars) == expected and "u" not in ds
    for name in expected - {"status"}:
        assert ds[name].attrs["units"], name
    assert ds.time.attrs["units"] == "s"
    assert (ds.attrs["k_aero"], ds.attrs["k_thrust"], ds.attrs["k_exhaust"]) == (0.9, 1.0, 1.0)
    assert ds.attrs["controller"].startswith("none") and ds.attrs["maneuver"] == "steps"
    assert (ds.attrs["dt"], ds.attrs["substeps"]) == (0.02, 4)
    nominal = hsv.simulate(model, None, short(0.1), trim_point=trim_point)
    assert not np.allclose(ds.alpha.values, nominal.alpha.values, rtol=0, atol=1e-9)  # the plant's own k_aero


def test_leaving_the_valid_region_stops_the_run_and_marks_the_history(diverging):
    ds = diverging
    assert ds.attrs["valid"] == "no"
    t, name, value = ds.attrs["violation_time"], ds.attrs["violation_margin"], ds.attrs["violation_value"]
    assert name == "combustor_unchoked" and value < 0.0 and 1.0 < t < 2.0
    k = int(np.argmin(np.abs(ds.time.values - t)))
    assert ds[f"margin_{name}"].values[k] == value
    limits = np.column_stack([ds[v].values for v in ds.data_vars if str(v).startswith("margin_")])
    assert np.all(limits[:k] >= 0.0)
    assert np.all(np.isnan(ds.alpha.values[k + 1:])) and set(ds.status.values[k + 1:]) == {"not-simulated"}
    assert ds.sizes["time"] == 101  # the whole time axis: runs stack
    assert violation_text(ds) == f"the plant left the valid region at t = {t:g} s: combustor_unchoked = {value:.6g}"


def test_the_references_reach_the_controller_and_the_history(model, trim_point):
    class Recorder:
        dt, name = 0.02, "recorder"

        def __init__(self):
            self.seen: list[dict[str, float]] = []

        def reset(self):
            self.seen.clear()

        def step(self, x, reference):
            self.seen.append(dict(reference))
            return type("Step", (), {"u": trim_point.u, "solve_time": 1e-4})()

    m = short(0.4, altitude_change=100.0, speed_change=10.0, start=0.0)
    recorder = Recorder()
    ds = hsv.simulate(model, recorder, m, trim_point=trim_point)
    t = ds.time.values
    assert len(recorder.seen) == t.size - 1  # no step at the last sample
    refs = m.references_at(t)
    assert [s["h"] for s in recorder.seen] == pytest.approx(refs["h"][:-1].tolist(), rel=1e-15)
    assert [s["V"] for s in recorder.seen] == pytest.approx(refs["V"][:-1].tolist(), rel=1e-15)
    assert np.array_equal(ds.h_ref.values, refs["h"]) and ds.h_ref.values[-1] > 85_000.0
    assert ds.attrs["controller"] == "recorder"
    assert np.all(ds.step_time.values[:-1] == 1e-4) and ds.status.values[-1] == "held"


def test_a_controller_without_a_solution_holds_its_input(model, trim_point):
    class Failing:
        dt = 0.02

        def reset(self):
            self.k = 0

        def step(self, x, reference):
            self.k += 1
            if self.k == 2:
                raise PhysicsError("the MPC's NLP has no solution at this state", limit="mpc infeasible")
            return type("Step", (), {"u": np.array(trim_point.u) + np.array([1e-3, 0, 0]), "solve_time": 0.0,
                                     "status": "ok"})()

    ds = hsv.simulate(model, Failing(), short(0.1), trim_point=trim_point)
    assert ds.status.values[1] == "failed: the MPC's NLP has no solution at this state"
    assert ds.delta.values[1] == ds.delta.values[0] == trim_point.u[0] + 1e-3


# --- the controllers --------------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["mpc", "nmpc"])
def test_the_tracking_controllers_fly_as_in_the_mpc_closed_loop(model, trim_point, kind):
    """mpc and nmpc are hsv_casadi.mpc.controller's: the simulation equals hsv_casadi.mpc.closed_loop
    with the same controller, plant and references, and the commanded climb is followed."""
    m = short(altitude_change=20.0, speed_change=2.0)
    ds = hsv.simulate(model, build_controller(kind, model, trim_point, dt=m.dt), m, trim_point=trim_point)
    assert ds.attrs["valid"] == "yes" and set(ds.status.values[:-1]) == {"ok"}
    assert np.all(ds.step_time.values[:-1] > 0.0)
    reference = closed_loop(model, build_controller(kind, model, trim_point, dt=m.dt),
                            m.initial_state(trim_point.x), m.duration, substeps=m.substeps, reference=m.command)
    x = np.column_stack([ds[s].values for s in STATE_VARIABLES])
    assert np.allclose(x, reference.x, rtol=1e-9, atol=1e-9)
    assert np.max(np.abs(ds.h.values - ds.h_ref.values)) < 10.0 and ds.h.values[-1] > ds.h.values[0]  # 20 ft in 2 s


@pytest.mark.parametrize(("kind", "degrees"), [("mpc", 0.1), ("nmpc", 0.1), ("nmpc", 0.5)])
def test_the_tracking_controllers_win_back_the_flight_path_after_an_alpha_perturbation(model, trim_point, kind,
                                                                                        degrees):
    """An alpha perturbation at constant pitch attitude and speed is a flight-path error of as much
    (0.5 deg: 68 ft/s of sink at Mach 8). The controllers pitch up: within 2 s the sink has
    stopped and the vehicle climbs back to the altitude it lost (under 15 ft per 0.1 deg), the run
    valid (every margin held, the linearised ones with their back-off). The linear MPC's margins
    are linearised at the trim: at 0.5 deg its first input chokes the combustor (docs/mpc.md); the
    RTI's are relinearised at every sample."""
    m = short(3.0, perturbation={"alpha": degrees * DEG})
    ds = hsv.simulate(model, build_controller(kind, model, trim_point, dt=m.dt), m, trim_point=trim_point)
    assert ds.attrs["valid"] == "yes"
    gamma = ds.gamma.values
    assert gamma[0] == pytest.approx(-degrees * DEG, rel=1e-9)
    assert abs(gamma[round(1.0 / m.dt)]) < 0.6 * degrees * DEG
    assert np.all(gamma[round(2.0 / m.dt):] > 0.0)
    assert np.max(np.abs(ds.h.values - ds.h_ref.values)) < 150.0 * degrees


def test_controller_kinds_and_bad_controllers(model, trim_point):
    assert KINDS == ("lqr", "mpc", "lpv-mpc", "nmpc", "none")
    assert build_controller("none", model, trim_point, dt=0.02) is None
    with pytest.raises(InputError, match="unknown") as info:
        build_controller("pid", model, trim_point, dt=0.02)
    assert info.value.argument == "controller"
    with pytest.raises(InputError, match=r"samples every 0\.05 s, the maneuver every 0\.02 s") as info:
        hsv.simulate(model, ocp(model, trim_point, dt=0.05, method="linear"), short(0.1), trim_point=trim_point)
    assert info.value.argument == "controller"


def test_a_sample_time_the_integrator_cannot_follow_is_bad_input(model, trim_point):
    with pytest.raises(InputError, match="fastest mode") as info:
        hsv.simulate(model, None, short(2.0, dt=0.5, substeps=1), trim_point=trim_point)
    assert info.value.argument == "dt"
    with pytest.raises(InputError, match="k_areo") as info:
        hsv.simulate(model, None, short(0.1), trim_point=trim_point, params={"k_areo": 0.9})
    assert info.value.argument == "params"


# --- files ------------------------------------------------------------------------------------

def test_the_history_is_written_as_netcdf_csv_and_npz(tmp_path: Path, diverging):
    xr = pytest.importorskip("xarray")
    nc = write(diverging, tmp_path / "run.nc")
    back = xr.load_dataset(nc, **NETCDF)
    assert back.attrs["valid"] == "no" and back.attrs["violation_margin"] == "combustor_unchoked"
    assert np.array_equal(back.alpha.values, diverging.alpha.values, equal_nan=True)
    assert back.status.values.tolist() == diverging.status.values.tolist()
    lines = write(diverging, tmp_path / "run.csv").read_text().splitlines()
    header, units = lines[0].split(","), lines[1].split(",")
    assert header[0] == "time" and units[header.index("alpha")] == "rad" and units[header.index("qbar")] == "psf"
    assert len(lines) == 2 + diverging.sizes["time"]
    npz = np.load(write(diverging, tmp_path / "run.npz"))
    assert np.array_equal(npz["h"], diverging.h.values, equal_nan=True) and str(npz["attr_valid"]) == "no"
    from scipy.io import loadmat

    mat = loadmat(write(diverging, tmp_path / "run.mat"))
    assert np.array_equal(mat["margin_combustor_unchoked"].ravel(), diverging.margin_combustor_unchoked.values,
                          equal_nan=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.mat", "run.nc", "run.npz"]  # nothing else
    with pytest.raises(InputError, match=r"a simulation writes \.nc, \.csv, \.npz, \.mat"):
        write(diverging, tmp_path / "run.txt")
    with pytest.raises(InputError, match="does not exist"):
        write(diverging, tmp_path / "missing" / "run.nc")


# --- a maneuver with a reference signal as data -------------------------------------------------

def test_a_ramp_maneuver_from_a_dynamic_pressure_start(model):
    start = FlightCondition.from_mach_dynamic_pressure(8.0, 1500.0)
    ramp = Signal("V", "ramp", start.velocity, start.velocity + 2.0, start=0.0, rate=10.0)
    m = Maneuver("ramp", 8.0, dynamic_pressure=1500.0, references=(ramp,), duration=0.2)
    ds = hsv.simulate(model, None, m)
    assert ds.attrs["valid"] == "yes"
    assert ds.V_ref.values[-1] == pytest.approx(start.velocity + 2.0)
    assert ds.h.values[0] == pytest.approx(start.altitude, rel=1e-12)
    assert ds.qbar.values[0] == pytest.approx(1500.0, rel=1e-9)


# --- the simulate command ---------------------------------------------------------------------

CLI_START = ("simulate", "--mach", "8", "--altitude", "85000ft", "--duration", "2s")


def test_cli_a_run_that_leaves_the_valid_region_exits_1_with_the_file_written_and_marked(tmp_path):
    xr = pytest.importorskip("xarray")
    out = tmp_path / "run.nc"
    run = invoke(*CLI_START, "--perturb", "alpha=1deg", "--controller", "none", "--output", str(out),
                 "--format", "json")
    assert run.code == 1 and "Traceback" not in run.err
    (line,) = run.err.splitlines()
    assert line.startswith("hsv-casadi simulate: no answer: the plant left the valid region at t = 1.7")
    assert "combustor_unchoked = -" in line and f"written to {out}, marked valid = no" in line
    payload = json.loads(run.out)
    assert payload["valid"] == "no" and payload["violation"]["margin"] == "combustor_unchoked"
    ds = xr.load_dataset(out, **NETCDF)
    assert ds.attrs["valid"] == "no" and ds.attrs["violation_margin"] == "combustor_unchoked"


def test_cli_a_valid_run_exits_0_and_writes_the_history_and_the_plot(tmp_path):
    pytest.importorskip("matplotlib")
    csv, png = tmp_path / "run.csv", tmp_path / "run.png"
    run = invoke(*CLI_START, "--altitude-step", "20ft", "--controller", "mpc", "--plant-scale", "aero=0.95",
                 "--output", str(csv), "--plot", str(png))
    assert (run.code, run.err) == (0, ""), run.err
    assert "valid: yes" in run.out and "k_aero = 0.95" in run.out and "controller step time: median" in run.out
    assert csv.read_text().splitlines()[1].startswith("s,")  # the units row
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv", "run.png"]


def test_cli_a_shipped_maneuver_shortened(tmp_path):
    run = invoke("simulate", "--maneuver", "climb_and_accelerate", "--duration", "0.1s", "--controller", "none",
                 "--format", "json")
    assert run.code == 0, run.err
    assert '"maneuver": "climb_and_accelerate"' in run.out and '"samples": 6' in run.out


_BAD = [
    (("--controller", "pid"), "invalid choice: 'pid'"),
    (("--controller", "none", "--altitude-step", "300000ft"), "--altitude-step: reference h reaches"),
    (("--controller", "none", "--speed-step", "-7000ft/s"), "--speed-step: reference V reaches"),
    (("--controller", "none", "--dt", "0.5s", "--substeps", "1"), "--dt: dt = 0.5 s: the fastest mode"),
    (("--controller", "none", "--dt", "-1s"), "--dt: dt = -1"),
    (("--controller", "none", "--perturb", "beta=1deg"), "--perturb 'beta=1deg': expected NAME=VALUE"),
    (("--controller", "none", "--plant-scale", "areo=0.9"), "--plant-scale 'areo=0.9'"),
    (("--controller", "none", "--plant-scale", "aero=-1"), "a scale factor is positive"),
    (("--controller", "none", "--maneuver", "climb_and_accelerate"), "--maneuver sets the start"),
]


@pytest.mark.parametrize(("extra", "words"), _BAD, ids=[b[1][:24] for b in _BAD])
def test_cli_bad_input_exits_2_with_one_line_and_no_file(tmp_path, extra, words):
    out = tmp_path / "run.nc"
    run = invoke(*CLI_START, *extra, "--output", str(out))
    assert_one_line_failure(run, 2, words)
    assert list(tmp_path.iterdir()) == []


def test_cli_bad_maneuver_files_and_paths_exit_2(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text((Path(__file__).parents[1] / "trim_cases" / "maneuvers" / "climb_and_accelerate.toml")
                   .read_text().replace("mach = 8.0", "mach = 8.0\nmahc = 3"))
    out = tmp_path / "run.nc"
    line = assert_one_line_failure(invoke("simulate", "--maneuver", str(bad), "--controller", "none", "--output",
                                          str(out)), 2, "unknown key start.mahc")
    assert str(bad) in line and not out.exists()
    assert_one_line_failure(invoke("simulate", "--maneuver", "nowhere", "--controller", "none"), 2,
                            "no maneuver named 'nowhere'")
    assert_one_line_failure(invoke(*CLI_START, "--controller", "none", "--output", str(tmp_path / "run.txt")), 2,
                            "a simulation writes .nc")
    assert_one_line_failure(invoke(*CLI_START, "--controller", "none", "--plot", str(tmp_path / "run.gif")), 2,
                            "--plot")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_cli_scheduled_controllers_build_their_schedule_over_the_maneuver(tmp_path):
    """lqr and lpv-mpc take their model from a schedule built around the maneuver's path."""
    xr = pytest.importorskip("xarray")
    out = tmp_path / "run.nc"
    run = invoke(*CLI_START, "--altitude-step", "50ft", "--controller", "lpv-mpc", "--output", str(out))
    assert run.code == 0, run.err
    ds = xr.open_dataset(out, **NETCDF).load()
    assert ds.attrs["valid"] == "yes" and set(ds.status.values[:-1]) == {"ok"}


def test_the_public_names():
    from hsv_casadi.simulate.run import simulate

    assert hsv.simulate is simulate and "simulate" in hsv.__all__ and "load_maneuver" in hsv.__all__


def test_cli_progress_is_one_line_rewritten_on_a_terminal_and_nothing_elsewhere():
    import io

    from hsv_casadi.cli.simulate import _TerminalProgress

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    tty, pipe = Terminal(), io.StringIO()
    for stream in (tty, pipe):
        progress = _TerminalProgress(stream)
        for k in range(1, 11):
            progress(k, 10)
        progress.close()
    assert pipe.getvalue() == ""
    text = tty.getvalue()
    import re

    # at most every 0.2 s, and the last sample: a fast run shows only that one
    assert re.fullmatch(r"\rhsv-casadi simulate: 10/10 samples, \d+ samples/s\n", text), text
