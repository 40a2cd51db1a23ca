"""Every command under hostile flags and every case file under hostile edits (hypothesis): only
exit codes 0, 1 and 2, never a traceback, exit 2 with exactly one line, no file left after a
non-zero exit, and no physically impossible case accepted."""

from __future__ import annotations

import argparse
import math
import re
import tomllib
from pathlib import Path

import pytest
from cli_run import invoke
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hsv_casadi.cli import build_parser

CASE = Path(__file__).resolve().parents[1] / "trim_cases" / "chavez_schmidt_1994.toml"

#: a valid invocation of every command, small enough to run in a fraction of a second
BASE = {
    "derivatives": [],
    "modes": [],
    "zeros": ["--input", "delta", "--output-signal", "theta"],
    "sensitivity": ["--scale", "aero=0.9"],
    "trim": ["--mach", "8", "--altitude", "85kft"],
    "linearize": ["--mach", "8", "--altitude", "85kft"],
    "sweep": ["--mach", "8", "--altitude", "85kft", "--fix", "T0=2000R", "--workers", "1"],
    "export": ["--format", "casadi", "--mach", "8", "--altitude", "85kft", "--dt", "0.02s"],
    "schedule": ["--mach", "7,8", "--altitude", "80kft,85kft"],
    "simulate": ["--mach", "8", "--altitude", "85kft", "--perturb", "alpha=0.1deg", "--controller", "none",
                 "--duration", "0.2s"],
}
#: values no command should take as good input (or should take without a traceback)
HOSTILE = ["--", "", " ", "\n", "8\n9", "nan", "inf", "-inf", "1e308", "-1e308", "1e-320", "1e400", "-1", "0",
           "85000parsec", "3furlongs", "abc", "=", "1:2:0", "5:12:1e-320", "5:12:-1", "12:5:1", "1,1",
           "T0=", "=2000R", "k_aero=1e308", "aero=1e308", "x" * 300, "tcp://", "tcp://[::1", "tls://a:1"]


def _options(command: str) -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    out = []
    for action in sub.choices[command]._actions:
        if action.option_strings and not isinstance(action, argparse._HelpAction) and action.nargs != 0:
            out.append(action.option_strings[0])
    return [o for o in out if o not in ("--output", "--plot", "--scheduler")]  # files and servers: below


def check_run(run, outputs: list[Path]) -> None:
    assert "Traceback" not in run.err, run.err[-2000:]
    assert run.code in (0, 1, 2), (run.code, run.err[-500:])
    if run.code == 2:
        lines = [line for line in run.err.splitlines() if line.strip()]
        assert len(lines) == 1, run.err
    if run.code != 0:
        for p in outputs:
            assert not p.exists(), (p, run.err)
            assert not list(p.parent.glob(f".{p.name}*.part*")), run.err


@st.composite
def hostile_argv(draw, tmp: Path) -> tuple[list[str], list[Path]]:
    command = draw(st.sampled_from(sorted(BASE)))
    argv = [command, *BASE[command]]
    for _ in range(draw(st.integers(1, 3))):
        flag = draw(st.sampled_from(_options(command)))
        value = draw(st.sampled_from(HOSTILE))
        form = draw(st.sampled_from(["space", "equals", "repeat"]))
        if form == "space":
            argv += [flag, value]
        elif form == "equals":
            argv += [f"{flag}={value}"]
        else:
            argv += [flag, value, flag, value]
    suffixes = {"sweep": "out.nc", "schedule": "sched.nc", "simulate": "run.nc", "export": "outdir"}
    out = tmp / suffixes.get(command, "out.json")
    if out.exists():
        out.unlink() if out.is_file() else None
    if command in ("sweep", "schedule", "export") or draw(st.booleans()):
        argv += ["--output", str(out)]
    return argv, [out]


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


@settings(max_examples=120, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(data=st.data())
def test_every_command_under_hostile_flags(fuzz_dir, data):
    argv, outputs = data.draw(hostile_argv(fuzz_dir))
    for p in outputs:
        if p.is_file():
            p.unlink()
    check_run(invoke(*argv), [p for p in outputs if not p.exists()])


@pytest.mark.parametrize("argv", [
    ["trim", "--mach=--"], ["trim", "--case=--"], ["sweep", "--mach", "8", "--altitude", "85kft", "--output=--"],
    ["trim", "--mach", "8", "--altitude", "85kft", "--output", "/tmp/" + "x" * 300 + ".json"],
    ["trim", "--case", "x" * 300, "--mach", "8", "--altitude", "85kft"],
    ["plot", "y" * 300 + ".nc", "--output", "m.png"],
    ["sweep", "--mach", "5:12:1e-320", "--altitude", "85kft", "--output", "o.nc"],
    ["sweep", "--mach", "5:12:1e-300", "--altitude", "85kft", "--output", "o.nc"],
    ["sensitivity", "--scale", "aero=1e308"],
    ["trim", "--mach", "8", "--altitude", "85kft\n90kft"],
    *[["sweep", "--mach", "8", "--altitude", "85kft", "--fix", "T0=2000R", "--output", "o.nc", "--scheduler", s]
      for s in ["", "garbage", "tcp://:", "tcp://[::1", "inproc://x", "tls://a:8786", "tcp://localhost:99999",
                "tcp://localhost:0", "tcp://localhost", "tcp://a:1/path", "tcp://a:1\n"]],
    ["export", "--mach", "8", "--altitude", "85kft", "--output", "d" * 300],
    ["export", "--mach", "8", "--altitude", "85kft", "--output", "no/such/parent"],
    ["report", "--output", "r" * 300 + "/x"],
    ["report", "--output", "o.nc/x"],
    ["trim", "--mach", "8", "--altitude", "85kft", "--load-factor", "inf\n"],
    ["sweep", "--mach", "5:12:1e-320", "--altitude", "85kft", "--output", "o.nc", "--mode", "fixed"],
])
def test_known_hostile_invocations_are_one_line(tmp_path, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    run = invoke(*argv)
    assert run.code == 2, run.err[-1500:]
    check_run(run, [tmp_path / "o.nc"])


def _numeric_keys() -> list[tuple[str, str]]:
    data = tomllib.loads(CASE.read_text())
    return [(section, key) for section, table in data.items() if section != "source"
            for key, value in table.items() if isinstance(value, float | int) and not isinstance(value, bool)]


def _toml_value(v: object) -> str:
    if isinstance(v, float) and math.isnan(v):
        return "nan"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(v) if not isinstance(v, str) else v


def _with(section: str, key: str, literal: str | None) -> str:
    """The shipped case with one key's value replaced by ``literal`` (None: the key removed)."""
    out, current = [], None
    for line in CASE.read_text().splitlines():
        m = re.match(r"^\[(\w+)\]", line)
        if m:
            current = m.group(1)
        elif current == section and re.match(rf"^{re.escape(key)}\s*=", line):
            if literal is None:
                continue
            line = f"{key} = {literal}"
        out.append(line)
    return "\n".join(out) + "\n"


IMPOSSIBLE = ["1e300", "-1e300", "nan", "inf", "-inf", "1" + "0" * 400]


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(target=st.sampled_from(_numeric_keys()), literal=st.sampled_from(IMPOSSIBLE))
def test_an_impossible_case_value_is_refused_naming_the_key(fuzz_dir, target, literal):
    section, key = target
    path = fuzz_dir / "case.toml"
    path.write_text(_with(section, key, literal))
    for command in (["trim", "--mach", "8", "--altitude", "85kft"], ["derivatives"]):
        run = invoke(command[0], "--case", str(path), *command[1:])
        check_run(run, [])
        assert run.code == 2 and key in run.err, (key, literal, run.code, run.err[-600:])


@settings(max_examples=60, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)
@given(target=st.sampled_from(_numeric_keys()),
       literal=st.sampled_from([None, "-1.0", "0.0", "5e-324", "1e-300", '"text"', "[1.0, 2.0]", "{ a = 1 }", "true",
                                "1e30"]))
def test_case_files_with_odd_values_never_crash(fuzz_dir, target, literal):
    section, key = target
    path = fuzz_dir / "odd.toml"
    path.write_text(_with(section, key, literal))
    for command in (["trim", "--mach", "8", "--altitude", "85kft"], ["modes"], ["derivatives"]):
        run = invoke(command[0], "--case", str(path), *command[1:], "--format", "json")
        check_run(run, [])


@pytest.mark.parametrize("content", [
    b"\x00\xff\xfe garbage \x89PNG",
    b"[geometry]\nlength_ft = 150.0\nlength_ft = 150.0\n",
    b"x = " + b"[" * 3000 + b"]" * 3000 + b"\n",
    b"x = " + b"{a = " * 3000 + b"1" + b"}" * 3000 + b"\n",
    b"." .join([b"k"] * 3000) + b" = 1\n",
    b"[mass]\nmass_slug_per_ft = " + b"9" * 5000 + b"\n",
])
def test_hostile_case_files_are_one_line(tmp_path, content):
    path = tmp_path / "bad.toml"
    path.write_bytes(content)
    run = invoke("trim", "--case", str(path), "--mach", "8", "--altitude", "85kft")
    check_run(run, [])
    assert run.code == 2


def test_a_directory_and_a_huge_file_as_case_are_one_line(tmp_path):
    (tmp_path / "dir.toml").mkdir()
    check_run(run := invoke("trim", "--case", str(tmp_path / "dir.toml"), "--mach", "8", "--altitude", "85kft"), [])
    assert run.code == 2
    huge = tmp_path / "huge.toml"
    with open(huge, "wb") as fh:
        fh.write(b"# " + b"x" * (50 * 1024 * 1024) + b"\n")
    check_run(run := invoke("trim", "--case", str(huge), "--mach", "8", "--altitude", "85kft"), [])
    assert run.code == 2
