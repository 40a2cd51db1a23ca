"""Maneuvers as data: the reference signals, the shipped files, and bad maneuver files.

No model is built here: a maneuver is data (its start condition comes from the atmosphere).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest

import hsv_casadi as hsv
from hsv_casadi.errors import CaseFileError, InputError
from hsv_casadi.flight import FlightCondition
from hsv_casadi.maneuver import (
    STEP_SHAPES,
    ConstantDynamicPressure,
    Maneuver,
    Signal,
    list_maneuvers,
    load_maneuver,
    step_maneuver,
)
from hsv_casadi.maneuver.signals import altitude_of_density

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "trim_cases" / "maneuvers"
DEG = math.pi / 180.0


# --- signals ----------------------------------------------------------------------------------

def test_step_ramp_and_filter_at_known_times():
    step = Signal("h", "step", 100.0, 300.0, start=1.0)
    assert step([0.0, 0.999, 1.0, 5.0]).tolist() == [100.0, 100.0, 300.0, 300.0]
    ramp = Signal("V", "ramp", 10.0, 4.0, start=2.0, rate=3.0)  # downwards, 2 s long
    assert np.allclose(ramp([0.0, 2.0, 3.0, 4.0, 9.0]), [10.0, 10.0, 7.0, 4.0, 4.0], rtol=0, atol=1e-12)
    assert ramp.settle_time == pytest.approx(4.0)
    lag = Signal("h", "filter", 0.0, 1.0, time_constant=2.0)  # no rate limit: the first-order lag
    t = np.linspace(0.0, 10.0, 11)
    assert np.allclose(lag(t), 1.0 - np.exp(-t / 2.0), rtol=0, atol=1e-15)
    assert lag.settle_time == pytest.approx(2.0 * math.log(1e3))


def test_a_rate_limited_filter_is_a_ramp_then_the_lag_continuous_in_value_and_slope():
    f = Signal("h", "filter", 85_000.0, 87_000.0, start=2.0, rate=80.0, time_constant=2.5)
    t1 = 2.0 + (2000.0 - 80.0 * 2.5) / 80.0  # where the remaining change is rate * tau
    assert float(f(t1)) == pytest.approx(87_000.0 - 200.0, abs=1e-9)
    eps = 1e-6
    left = (float(f(t1)) - float(f(t1 - eps))) / eps
    right = (float(f(t1 + eps)) - float(f(t1))) / eps
    assert left == pytest.approx(80.0, rel=1e-6) and right == pytest.approx(80.0, rel=1e-4)
    t = np.arange(0.0, 60.0, 0.01)
    slope = np.diff(f(t)) / 0.01
    assert slope.max() <= 80.0 * (1 + 1e-9) and slope.min() >= 0.0  # the rate limit holds, no overshoot
    assert abs(float(f(f.settle_time)) - 87_000.0) == pytest.approx(2.0, rel=1e-9)  # 0.1 % of the change


def test_a_smooth_ramp_is_an_s_curve_exactly_at_its_end_continuous_in_value_and_slope():
    s = Signal("h", "smooth", 85_000.0, 87_000.0, start=1.0, rate=80.0, time_constant=13.0)
    assert s.settle_time == pytest.approx(1.0 + 2000.0 / 80.0 + 13.0)  # |change| / rate + time constant
    t = np.arange(0.0, 60.0, 1e-3)
    v, slope = s(t), s.slope(t)
    assert v[0] == 85_000.0 and float(s(s.settle_time)) == pytest.approx(87_000.0, abs=1e-9)
    assert float(s(1.0 + 6.5)) == pytest.approx(85_000.0 + 0.5 * (80.0 / 13.0) * 6.5**2, rel=1e-12)
    assert slope.max() == pytest.approx(80.0) and slope.min() == 0.0
    assert np.max(np.abs(np.diff(slope))) / 1e-3 <= 80.0 / 13.0 * (1 + 1e-9)  # the acceleration rate / tau
    assert np.allclose(np.gradient(v, t)[1:-1], slope[1:-1], rtol=0, atol=5e-3)  # slope is dv/dt
    short = Signal("V", "smooth", 0.0, -10.0, rate=6.0, time_constant=5.0)  # never reaches the rate
    assert short.settle_time == pytest.approx(2.0 * math.sqrt(10.0 / (6.0 / 5.0)))
    assert float(short(short.settle_time)) == pytest.approx(-10.0) and short.slope([1.0])[0] < 0.0


def test_the_reference_rates_are_the_references_slopes():
    for name in ("climb_and_accelerate", "envelope_transit"):
        m = load_maneuver(name)
        t = np.arange(0.0, m.duration, 0.05)
        refs, rates = m.references_at(t), m.reference_rates_at(t)
        for signal in ("h", "V"):
            fd = np.gradient(refs[signal], t)[1:-1]
            assert np.allclose(fd, rates[f"{signal}_dot"][1:-1], rtol=0, atol=1e-2 * np.abs(fd).max()), signal
        assert set(m.command(10.0)) == {"h", "V", "h_dot", "V_dot"}


def test_a_constant_dynamic_pressure_reference_must_start_at_the_start():
    start = FlightCondition.from_mach_dynamic_pressure(6.0, 1500.0)
    speed = Signal("V", "ramp", start.velocity, start.velocity + 10.0, rate=1.0)
    Maneuver("m", 6.0, dynamic_pressure=1500.0, references=(ConstantDynamicPressure(speed, 1500.0), speed))
    with pytest.raises(InputError, match="1600 psf at the V reference's start") as info:
        Maneuver("m", 6.0, dynamic_pressure=1500.0, references=(ConstantDynamicPressure(speed, 1600.0), speed))
    assert info.value.argument == "h"


@pytest.mark.parametrize("mach", [6.0, 7.3, 8.0, 10.0])
def test_constant_dynamic_pressure_altitude_matches_the_flight_condition(mach):
    exact = FlightCondition.from_mach_dynamic_pressure(mach, 1500.0)
    speed = Signal("V", "step", exact.velocity, exact.velocity)
    ref = ConstantDynamicPressure(speed, 1500.0)
    assert float(ref(0.0)) == pytest.approx(exact.altitude, abs=0.2)  # the 14-ft table: within 0.2 ft
    rho = 2.0 * 1500.0 / exact.velocity**2
    assert float(altitude_of_density(rho)) == pytest.approx(exact.altitude, abs=0.2)


@pytest.mark.parametrize(("kwargs", "argument"), [
    ({"name": "x", "shape": "step", "initial": 0.0, "final": 1.0}, "x"),
    ({"name": "h", "shape": "wiggle", "initial": 0.0, "final": 1.0}, "h.shape"),
    ({"name": "h", "shape": "ramp", "initial": 0.0, "final": 1.0}, "h.rate"),
    ({"name": "h", "shape": "filter", "initial": 0.0, "final": 1.0}, "h.time_constant"),
    ({"name": "h", "shape": "step", "initial": 0.0, "final": 1.0, "start": -1.0}, "h.start"),
    ({"name": "V", "shape": "ramp", "initial": 0.0, "final": 1.0, "rate": -2.0}, "V.rate"),
])
def test_bad_signals_name_their_field(kwargs, argument):
    with pytest.raises(InputError) as info:
        Signal(**kwargs)
    assert info.value.argument == argument


# --- the shipped maneuvers ----------------------------------------------------------------------

def test_the_shipped_maneuvers_are_found_by_name_and_by_path():
    assert list_maneuvers() == ["climb_and_accelerate", "envelope_transit"]
    assert hsv.load_maneuver is load_maneuver
    by_path = load_maneuver(SHIPPED / "climb_and_accelerate.toml")
    assert by_path == load_maneuver("climb_and_accelerate") == load_maneuver("climb_and_accelerate.toml")


def test_climb_and_accelerate_commands_2000_ft_and_200_ft_per_s_from_mach_8_in_about_60_s():
    m = load_maneuver("climb_and_accelerate")
    start = FlightCondition.from_mach_altitude(8.0, 85_000.0)
    assert (m.mach, m.altitude, m.duration, m.dt, m.substeps) == (8.0, 85_000.0, 60.0, 0.02, 4)
    assert m.reference(0.0) == pytest.approx({"h": 85_000.0, "V": start.velocity})
    assert m.reference(60.0) == pytest.approx({"h": 87_000.0, "V": start.velocity + 200.0}, abs=0.01)
    assert m.settle_time <= 40.0  # 20 s to hold the references before the end
    assert m.samples == 3000 and m.times()[-1] == pytest.approx(60.0)
    # the CLI's --altitude-step / --speed-step shapes are this file's
    for ref in m.references:
        assert isinstance(ref, Signal) and (ref.rate, ref.time_constant) == STEP_SHAPES[ref.name]


def test_envelope_transit_flies_mach_6_to_10_at_1500_psf_in_about_300_s():
    m = load_maneuver("envelope_transit")
    assert (m.duration, m.dynamic_pressure) == (330.0, 1500.0)
    t = m.times()
    refs = m.references_at(t)
    h, V = refs["h"], refs["V"]
    assert h[0] == pytest.approx(79_633.3, abs=0.5) and h[-1] == pytest.approx(101_818.7, abs=1.0)
    for k in range(0, t.size, 500):  # every 10 s: the dynamic pressure of the references is 1500 psf
        assert FlightCondition.from_velocity_altitude(V[k], h[k]).dynamic_pressure == pytest.approx(1500.0, rel=1e-4)
    end = FlightCondition.from_velocity_altitude(V[-1], h[-1])
    assert end.mach == pytest.approx(10.0, abs=1e-3)
    assert 300.0 <= m.settle_time <= 310.0 and m.duration >= m.settle_time + 20.0
    assert np.all(np.diff(h) >= 0.0) and np.all(np.diff(V) >= 0.0)  # a climbing acceleration


def test_the_wheel_ships_the_maneuvers(tmp_path: Path) -> None:
    pytest.importorskip("hatchling")
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(wheels), "."], cwd=REPO, check=True, capture_output=True)
    (wheel,) = wheels.glob("hsv_casadi-*.whl")
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as archive:
        for name in ("climb_and_accelerate", "envelope_transit"):
            packaged = f"hsv_casadi/trim_cases/maneuvers/{name}.toml"
            assert archive.read(packaged) == (SHIPPED / f"{name}.toml").read_bytes()
        archive.extractall(site)
    script = ("import hsv_casadi as h; from hsv_casadi.maneuver import list_maneuvers; print(h.__file__); "
              "print(list_maneuvers()); print(h.load_maneuver('envelope_transit').duration)")
    env = {**os.environ, "PYTHONPATH": str(site)}
    out = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env, check=True, capture_output=True,
                         text=True).stdout.splitlines()
    assert Path(out[0]).is_relative_to(site)
    assert out[1:] == [repr(["climb_and_accelerate", "envelope_transit"]), "330.0"]


# --- bad maneuver files ------------------------------------------------------------------------

def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


_GOOD = (SHIPPED / "climb_and_accelerate.toml").read_text()


@pytest.mark.parametrize(("old", "new", "argument", "words"), [
    ("mach = 8.0", "mach = 8.0\nmahc = 3", "start.mahc", ["unknown key start.mahc", "did you mean mach"]),
    ("[run]", "[runs]\n[run]", "runs", ["unknown table [runs]", "did you mean run"]),
    ("[reference.V]", "[reference.alpha]\nshape = 'step'\n[reference.V]", "reference.alpha",
     ["unknown table [reference.alpha]"]),
    ("rate_ft_per_s = 80.0", "rate_ft_per_s = 80.0\nrate_ft = 3.0", "reference.h.rate_ft",
     ["reference.h.rate_ft: 'ft' is a unit of length, but rate is velocity", "rate_ft_per_s"]),
    ("dt_s = 0.02", "dt_s = 0.02\ndtt_s = 1.0", "run.dtt_s", ["unknown key run.dtt_s", "did you mean dt_s"]),
    ('shape = "smooth"\nchange_ft', 'shape = "wobble"\nchange_ft', "reference.h.shape", ["wobble"]),
    ("change_ft = 2000.0", "change_ft = 300000.0", "reference.h.change_ft",
     ["reference h reaches", "ft", "altitude floor and ceiling"]),
    ("change_ft_per_s = 200.0", "change_ft_per_s = 400000.0", "reference.V.change_ft_per_s",
     ["reference V reaches", "Mach"]),
    ("change_ft = 2000.0", "change_ft = 2000.0\nfinal_ft = 3.0", "reference.h.change", ["change_<unit> or final"]),
    ("change_ft = 2000.0", "change_deg = 2.0", "reference.h.change_deg",
     ["'deg' is a unit of angle, but change is length"]),
    ("dt_s = 0.02", "dt_s = -0.02", "run.dt_s", ["dt = -0.02"]),
    ("duration_s = 60.0", "duration_ms = 1.0", "run.duration_ms", ["shorter than one sample"]),
    ("time_constant_s = 13.0\n\n[reference.V]", "time_constant_s = 0.0\n\n[reference.V]",
     "reference.h.time_constant_s", ["positive time constant"]),
    ("altitude_ft = 85000.0", "altitude_ft = 85000.0\ndynamic_pressure_psf = 1500.0", "start.altitude_ft",
     ["one of them"]),
    ("altitude_ft = 85000.0", "altitude_ft = 985000.0", "start.altitude_ft", ["altitude"]),
    ("mach = 8.0", "mach = 'eight'", "start.mach", ["expected a finite number"]),
    ("[run]", "[start.perturbation]\nbeta_deg = 1.0\n[run]", "start.perturbation.beta_deg",
     ["unknown key start.perturbation.beta_deg"]),
])
def test_a_bad_maneuver_file_is_one_line_naming_the_key(tmp_path, old, new, argument, words):
    assert old in _GOOD, old
    path = _write(tmp_path, _GOOD.replace(old, new, 1))
    with pytest.raises(CaseFileError) as info:
        load_maneuver(path)
    message = str(info.value)
    assert info.value.argument == argument, message
    assert "\n" not in message and message.startswith(str(path)), message
    for word in words:
        assert word in message, (word, message)


def test_missing_files_and_tables(tmp_path):
    with pytest.raises(CaseFileError, match="no maneuver named 'nowhere'; shipped maneuvers: climb_and_accelerate"):
        load_maneuver("nowhere")
    with pytest.raises(CaseFileError, match="not found"):
        load_maneuver(tmp_path / "missing.toml")
    with pytest.raises(CaseFileError, match=r"missing table \[run\]"):
        load_maneuver(_write(tmp_path, "[start]\nmach = 8.0\naltitude_ft = 85000.0\n"))
    with pytest.raises(CaseFileError, match="TOML syntax error"):
        load_maneuver(_write(tmp_path, "[start\n"))


def test_a_constant_dynamic_pressure_altitude_needs_a_speed_to_follow(tmp_path):
    text = (SHIPPED / "envelope_transit.toml").read_text()
    start = text.index("[reference.V]")
    without_v = text[:start] + text[text.index("[reference.h]"):]
    with pytest.raises(CaseFileError, match=r"needs a \[reference.V\]") as info:
        load_maneuver(_write(tmp_path, without_v))
    assert info.value.argument == "reference.h.shape"
    doc = tomllib.loads(text)
    assert doc["reference"]["h"] == {"shape": "constant-dynamic-pressure", "dynamic_pressure_psf": 1500.0}


# --- maneuvers built in code ------------------------------------------------------------------

def test_step_maneuver_and_perturbation():
    m = step_maneuver(8.0, altitude=85_000.0, altitude_change=500.0, perturbation={"alpha": DEG}, duration=2.0)
    assert m.commanded() == ("h",)
    assert set(m.reference(1.5)) == {"h", "V"}
    x = m.initial_state(np.zeros(7))
    assert x[2] == DEG and np.count_nonzero(x) == 1
    with pytest.raises(InputError) as info:
        step_maneuver(8.0, altitude=85_000.0, perturbation={"beta": 1.0})
    assert (info.value.argument, info.value.key) == ("perturbation", "beta")
    with pytest.raises(InputError, match="alpha given twice"):
        Maneuver("m", 8.0, 85_000.0, perturbation=(("alpha", DEG), ("alpha", DEG)))
    climb = Signal("gamma", "ramp", 0.0, 2.0 * DEG, start=0.0, rate=1.0 * DEG)
    m = Maneuver("m", 8.0, 85_000.0, references=(climb,), duration=4.0)
    assert m.commanded() == ("gamma",) and m.reference(1.0)["gamma"] == pytest.approx(DEG)
    assert m.reference(1.0)["h"] == 85_000.0
    with pytest.raises(InputError, match="reference gamma reaches 95 deg") as info:
        Maneuver("m", 8.0, 85_000.0, references=(Signal("gamma", "step", 0.0, 95.0 * DEG),), duration=4.0)
    assert info.value.argument == "gamma"
    with pytest.raises(InputError, match="shorter than one sample"):
        Maneuver("m", 8.0, 85_000.0, duration=0.001)
    with pytest.raises(InputError, match="reference h reaches") as info:
        step_maneuver(8.0, altitude=85_000.0, altitude_change=-90_000.0, duration=120.0)
    assert info.value.argument == "h"
