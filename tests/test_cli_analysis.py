"""The analysis commands end to end: modes (classified, at a trim, plotted), zeros, sensitivity, report."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_run import assert_one_line_failure, invoke

import hsv_casadi as hsv

PNG = b"\x89PNG\r\n\x1a\n"
TRIM = ("--mach", "8", "--altitude", "85000ft")


def _png(path: Path) -> None:
    data = path.read_bytes()
    assert data[:8] == PNG and len(data) > 10_000


@pytest.fixture(scope="module")
def modes_trim_json():
    run = invoke("modes", *TRIM, "--model", "nonlinear", "--format", "json")
    assert run.code == 0, run.err
    return json.loads(run.out)


def test_modes_table_classifies_the_papers_point(cli):
    run = cli("modes")
    assert run.code == 0
    for word in ("pitch/short period", "phugoid/height", "elastic bending", "structural zero",
                 "sqrt(|s1 s2|) of the pair"):
        assert word in run.out
    line = next(ln for ln in run.out.splitlines() if ln.startswith("pitch/short period"))
    assert "2.309, -2.454" in line and " 2.38 " in line


def test_modes_json_at_the_trim_matches_the_api(modes_trim_json, paper_vehicle):
    from hsv_casadi.analysis import classify_modes, paper_coordinates

    model = hsv.build_model(paper_vehicle, freestream="atmosphere")  # its own: the command's is the shared one
    tp = hsv.trim(model, hsv.FlightCondition.from_mach_altitude(8.0, 85_000.0))
    cls = classify_modes(paper_coordinates(hsv.linearize(model, tp), paper_vehicle.elastic.dtau1))
    rows = modes_trim_json["classified_modes"]
    assert [r["kind"] for r in rows] == [m.kind for m in cls.modes]
    for r, m in zip(rows, cls.modes, strict=True):
        assert r["frequency_rad_per_s"] == pytest.approx(m.frequency, rel=1e-9)
    assert modes_trim_json["trim"]["flight_condition"]["altitude_ft"] == pytest.approx(85_000.0)


def test_modes_at_given_q_and_eta_changes_the_model(cli):
    base = json.loads(cli("modes", "--format", "json").out)
    moved = json.loads(cli("modes", "--q", "0.5", "--eta", "0.3", "--format", "json").out)
    assert moved["operating_point"]["q_deg_per_s"] == pytest.approx(0.5)
    assert moved["operating_point"]["eta"] == pytest.approx(0.3)
    assert moved["eigenvalues"] != base["eigenvalues"]


def test_derivatives_at_a_trim(cli):
    run = cli("derivatives", *TRIM, "--format", "json")
    assert run.code == 0
    payload = json.loads(run.out)
    assert payload["trim"]["mode"] == "level"
    assert payload["operating_point"]["alpha_deg"] == pytest.approx(-6.95, abs=0.01)


@pytest.mark.parametrize("argv", [("modes",), ("modes", *TRIM), ("trim", *TRIM)])
def test_plots_are_pngs(cli, tmp_path, argv):
    path = tmp_path / "modes.png"
    run = cli(*argv, "--plot", str(path))
    assert run.code == 0, run.err
    _png(path)


@pytest.mark.parametrize("argv,words", [
    (("modes", "--plot", "modes.svg"), ("PNG",)),
    (("modes", "--plot", "/no/such/dir/m.png"), ("does not exist",)),
    (("modes", "--alpha", "2", "--altitude", "85000"), ("--alpha", "--fix")),
    (("modes", "--flight-path", "2deg"), ("--flight-path", "flight condition")),
    (("zeros", "--input", "delta", "--output-signal", "h", "--output-signal", "q"), ("square",)),
    (("zeros", "--input", "delta", "--output-signal", "wind"), ("wind",)),
    (("zeros", "--input", "delta"), ("--output-signal",)),
    (("sensitivity",), ("--scale",)),
    (("sensitivity", "--scale", "wing=0.9"), ("wing",)),
    (("sensitivity", "--scale", "aero=-1"), ("positive",)),
    (("sensitivity", "--scale", "aero=0.9", "--retrim"), ("--retrim", "flight condition")),
    (("report", "--output", "/no/such/dir"), ("directory",)),
])
def test_bad_input_is_one_line_exit_2(cli, argv, words):
    assert_one_line_failure(cli(*argv), 2, *words)


def test_zeros_flags_rhp_zero(cli, tmp_path):
    path = tmp_path / "z.png"
    run = cli("zeros", "--input", "delta", "--output-signal", "h", "--plot", str(path))
    assert run.code == 0
    assert "RIGHT HALF PLANE" in run.out and "non-minimum phase" in run.out
    _png(path)


def test_zeros_json_equals_the_api(cli, paper_vehicle, paper_derivatives):
    from hsv_casadi.analysis.zeros import transmission_zeros

    payload = json.loads(cli("zeros", "--input", "delta", "--output-signal", "nz", "--station", "30ft",
                             "--format", "json").out)
    lin = hsv.paper_state_space(paper_vehicle, paper_derivatives)
    z = transmission_zeros(lin, ["delta"], ["nz"], station_ft=30.0, x_cg_ft=paper_vehicle.geometry.x_cg,
                           g=paper_vehicle.mass.g)
    got = np.array([complex(r["real_rad_per_s"], r["imag_rad_per_s"]) for r in payload["channels"][0]["zeros"]])
    np.testing.assert_allclose(got, z.values, rtol=1e-12, atol=1e-12)
    assert payload["channels"][0]["station_ft"] == 30.0


def test_zeros_default_channels(cli):
    payload = json.loads(cli("zeros", "--format", "json").out)
    names = [(c["inputs"][0], c["outputs"][0]) for c in payload["channels"]]
    assert ("delta", "nz") in names and ("T0", "u") in names and len(names) == 7


def test_sensitivity_csv_and_json(cli, tmp_path):
    run = cli("sensitivity", "--scale", "aero=0.9", "--format", "csv")
    assert run.code == 0
    header = run.out.splitlines()[0].split(",")
    assert header == ["quantity", "unit", "nominal", "scaled", "change_percent", "first_order_percent"]
    path = tmp_path / "s.json"
    run = cli("sensitivity", "--scale", "thrust=1.1", *TRIM, "--retrim", "--output", str(path))
    assert run.code == 0
    payload = json.loads(path.read_text())
    assert payload["retrim"] and payload["scales"] == {"aero": 1.0, "thrust": 1.1, "exhaust": 1.0}
    assert any(r["quantity"] == "pitch/short period frequency" for r in payload["rows"])


def _numbers(text: str) -> list[float]:
    return [float(t) for t in re.findall(r"[-+]?\d+\.?\d*(?:e[-+]?\d+)?", text)]


def test_report_end_to_end(tmp_path):
    """`hsv-casadi report` as a separate process, into a directory it creates (``--output out/``,
    as the README shows): files exist, PNGs valid, numbers equal the API's."""
    from hsv_casadi.analysis.report import reproduction
    from hsv_casadi.plots.report import pct

    xr = pytest.importorskip("xarray")
    sweep = tmp_path / "sweep.nc"
    status = np.array([["converged", "no trim"], ["converged", "converged"]], dtype=object)
    ds = xr.Dataset({"status": (("mach", "altitude"), status)},
                    coords={"mach": [7.0, 8.0], "altitude": [80000.0, 90000.0]})
    ds["altitude"].attrs["units"] = "ft"
    ds.to_netcdf(sweep, engine="h5netcdf")
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    proc = subprocess.run([sys.executable, "-m", "hsv_casadi", "report", "--output", "out/", "--sweep",
                           str(sweep)], capture_output=True, text=True, env=env, timeout=300, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "out"
    page = (out / "report.md").read_text()
    for name in ("modes_paper.png", "modes_trim.png", "zeros_delta_h.png", "envelope.png"):
        _png(out / name)
        assert f"({name})" in page
    assert "3 of 4 points trimmed" in page
    rep = reproduction()
    lines = page.splitlines()
    for row in rep.table5:
        line = next(ln for ln in lines if ln.startswith(f"| {row['name']} |"))
        assert f"| {row['ours']:.6g} |" in line
    for r in rep.readings:
        line = next(ln for ln in lines if ln.startswith(f"| {r.name} |"))
        for part, q in (("aero", "short-period frequency"), ("aero", "elastic damping"),
                        ("thrust", "short-period frequency")):
            lo, hi = (r.values.get((part, s, q), float("nan")) for s in ("-10", "+10"))
            assert f"{pct(lo)} / {pct(hi)}" in line
    sp = rep.paper_modes.mode("pitch")
    assert f"| {sp.frequency:.4g} |" in next(ln for ln in lines if ln.startswith("| pitch/short period |"))
    assert "paper's claim" in page and "| 34 | 14 | 50 | 11 |" in page
