"""What the commands print says what happened: no contradictory freestream lines, no placeholder
altitude, no round-off noise in tables (JSON keeps every digit), every accepted form named."""

from __future__ import annotations

import json
import re

import pytest
from cli_run import invoke

#: a number in scientific notation far below any physical size: round-off printed as data
NOISE = re.compile(r"\s-?\d(\.\d+)?e-(1[3-9]|[2-9]\d)\b")


@pytest.fixture(scope="module")
def trim_table():
    run = invoke("trim", "--mach", "8", "--altitude", "85kft")
    assert run.code == 0, run.err
    return run.out


def test_trim_tables_print_no_round_off_noise(trim_table):
    tables = trim_table.split("\n\n", 1)[1]  # the header states the residual itself, rightly
    assert not NOISE.search(tables), NOISE.search(tables)
    rates = trim_table.split("Rates at the point", 1)[1].split("Engine stations", 1)[0]
    assert re.search(r"^u_dot\s+0\s+0\s", rates, re.M) and re.search(r"^eta_dot\s+0\s+0\s", rates, re.M)


def test_trim_json_keeps_full_precision():
    run = invoke("trim", "--mach", "8", "--altitude", "85kft", "--format", "json")
    data = json.loads(run.out)
    rates = data["rates"]
    assert any(v != 0.0 for v in rates.values())  # the round-off is there, unrounded
    assert max(abs(v) for k, v in rates.items() if not k.startswith("h_dot")) < 1e-9


def test_a_freestream_set_directly_prints_no_placeholder_altitude():
    run = invoke("trim", "--mach", "8", "--pressure", "44.95psf", "--temperature", "396.36R")
    assert run.code == 0, run.err
    assert "fixed: h = 0 ft" not in run.out and "fixed: q = 0 deg/s" in run.out


def test_modes_at_a_trim_names_the_atmosphere_once():
    run = invoke("modes", "--mach", "8", "--altitude", "85000ft", "--model", "nonlinear")
    assert run.code == 0, run.err
    assert "(atmosphere freestream)" in run.out and "set directly" not in run.out
    assert "freestream (US 1976 at h = 85,000 ft)" in run.out


def test_trim_without_a_condition_lists_every_accepted_form():
    run = invoke("trim")
    assert run.code == 2
    for words in ("--mach and --altitude", "--velocity and --altitude", "--dynamic-pressure",
                  "--pressure and --temperature", "--case-freestream"):
        assert words in run.err
