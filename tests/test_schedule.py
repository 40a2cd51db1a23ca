"""Scheduled models (hsv_casadi/schedule, docs/schedule.md): interpolants against exact trims and
Jacobians off the nodes, the Function's derivatives against finite differences, masking of
untrimmed cells, files, the dynamic-pressure grid, and bad input for the API and the command.

One small grid, Mach 7-9 by 0.5 x 80-90 kft by 2,500 ft (5 x 5 nodes, every one trims; enough
for the cubic B-spline), is swept once per module.
"""

from __future__ import annotations

import math
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from hsv_casadi.errors import InputError, PhysicsError
from hsv_casadi.flight import FlightCondition
from hsv_casadi.linearize import linearize
from hsv_casadi.schedule import MACH_DYNAMIC_PRESSURE, OUTPUTS, Schedule, schedule, schedule_variable
from hsv_casadi.trim import TrimStatus, trim
from tests.cli_run import assert_one_line_failure, invoke

MACH = (7.0, 7.5, 8.0, 8.5, 9.0)
ALTITUDE = (80_000.0, 82_500.0, 85_000.0, 87_500.0, 90_000.0)
#: cell centres (midway between nodes in both variables) where the error is checked
CENTRES = ((7.25, 81_250.0), (8.25, 86_250.0), (8.75, 88_750.0))
#: Largest errors allowed at the centres of this grid (the measured ones are about a third of
#: these for linear and a tenth for bspline; docs/schedule.md, "Interpolation error"):
#: alpha and theta [rad], body speed u [ft/s], eta, delta [rad], A_D, T0 [R], and A, B as the
#: largest entry error over the largest entry.
TOLERANCES = {
    "linear": {"alpha": 6e-4, "u": 0.4, "eta": 2e-3, "delta": 1.5e-3, "A_D": 5e-4, "T0": 10.0, "A": 6e-4, "B": 1e-2},
    "bspline": {"alpha": 1e-5, "u": 1e-2, "eta": 2e-5, "delta": 5e-5, "A_D": 5e-5, "T0": 0.2, "A": 2e-6,
                "B": 2e-4},
}


@pytest.fixture(scope="module")
def linear():
    return schedule(mach=MACH, altitude=ALTITUDE, workers=1)


@pytest.fixture(scope="module")
def bspline(linear):
    return Schedule.from_dataset(linear.data, linear.variables, "bspline")


@pytest.fixture(scope="module")
def exact(paper_atm_model):
    out = {}
    for c in CENTRES:
        tp = trim(paper_atm_model, FlightCondition.from_mach_altitude(*c))
        assert tp.converged
        out[c] = (tp, linearize(paper_atm_model, tp))
    return out


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.mark.parametrize("method", ["linear", "bspline"])
def test_interpolants_match_exact_trims_and_jacobians_at_cell_centres(method, linear, bspline, exact):
    sched = linear if method == "linear" else bspline
    tol = TOLERANCES[method]
    for c, (tp, lin) in exact.items():
        p = sched.at(*c)
        assert p.x[0] == pytest.approx(c[1], abs=1e-6)  # h: linear in the altitude, exact
        assert abs(p.x[1] - tp.x[1]) <= tol["u"], c
        assert abs(p.x[2] - tp.x[2]) <= tol["alpha"], c
        assert abs(p.x[3] - tp.x[3]) <= tol["alpha"], c
        assert p.x[4] == 0.0 and p.x[6] == 0.0
        assert abs(p.x[5] - tp.x[5]) <= tol["eta"], c
        for k, name in enumerate(("delta", "A_D", "T0")):
            assert abs(p.u[k] - tp.u[k]) <= tol[name], (c, name)
        assert _relative(p.A, lin.A) <= tol["A"], c
        assert _relative(p.B, lin.B) <= tol["B"], c
        assert p.margins.keys() == tp.margins.keys()


def test_bspline_is_more_accurate_than_linear_where_the_trims_are_smooth(linear, bspline, exact):
    for c, (_tp, lin) in exact.items():
        assert _relative(bspline.at(*c).A, lin.A) < 0.01 * _relative(linear.at(*c).A, lin.A)


@pytest.mark.parametrize("method", ["linear", "bspline"])
def test_nodes_reproduce_the_sweep_and_the_exact_trim(method, linear, bspline, paper_atm_model):
    sched = linear if method == "linear" else bspline
    tp = trim(paper_atm_model, FlightCondition.from_mach_altitude(8.0, 85_000.0))
    lin = linearize(paper_atm_model, tp)
    p = sched.at(8.0, 85_000.0)
    np.testing.assert_allclose(p.x, tp.x, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(p.u, tp.u, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(p.A, lin.A, rtol=1e-8, atol=1e-9 * np.abs(lin.A).max())
    np.testing.assert_allclose(p.B, lin.B, rtol=1e-8, atol=1e-9 * np.abs(lin.B).max())
    for name, value in tp.margins.items():
        assert p.margins[name] == pytest.approx(value, rel=1e-8, abs=1e-9)
    # the interpolated state is a state of this schedule's point
    np.testing.assert_allclose(schedule_variable(p.x), [8.0, 85_000.0], rtol=1e-12)


@pytest.mark.parametrize("method", ["linear", "bspline"])
def test_function_derivatives_match_central_differences(method, linear, bspline):
    fn = (linear if method == "linear" else bspline).function
    assert fn.name_out() == list(OUTPUTS)
    s = ca.MX.sym("s", 2)
    outs = fn(s)
    flat = ca.vertcat(*[ca.vec(o) for o in outs[:5]])
    jacobian = ca.Function("jacobian", [s], [ca.jacobian(flat, s)])
    value = ca.Function("value", [s], [flat])
    point = np.array([8.3, 86_100.0])  # inside a cell, away from its edges
    J = np.asarray(jacobian(point).full())
    steps = np.array([1e-4, 1e-1])
    for k in range(2):
        e = np.zeros(2)
        e[k] = steps[k]
        fd = (np.asarray(value(point + e).full()) - np.asarray(value(point - e).full())).ravel() / (2 * steps[k])
        # rounding of the differences: 1e-9 of each output's magnitude over the step
        rounding = 1e-9 * np.maximum(1.0, np.abs(np.asarray(value(point).full()).ravel())) / steps[k]
        rtol = 1e-6 if method == "linear" else 1e-5
        np.testing.assert_array_less(np.abs(fd - J[:, k]), rtol * np.abs(J[:, k]) + rounding)


def test_the_function_embeds_in_a_graph_and_exports(linear, tmp_path):
    s = ca.MX.sym("s", 2)
    x_trim, u_trim, A, B, _margins, valid = linear.function(s)
    g = ca.Function("g", [s], [ca.sumsqr(A @ x_trim) + ca.sum1(B @ u_trim), valid])
    assert float(g([8.2, 84_000.0])[1]) == 1.0
    path = tmp_path / "schedule.casadi"
    linear.function.save(str(path))
    loaded = ca.Function.load(str(path))
    for a, b in zip(loaded([8.2, 84_000.0]), linear.function([8.2, 84_000.0]), strict=True):
        np.testing.assert_array_equal(np.asarray(a.full()), np.asarray(b.full()))


def test_outside_the_grid_at_refuses_and_valid_is_zero(linear):
    with pytest.raises(InputError, match="outside the schedule's grid") as info:
        linear.at(9.5, 85_000.0)
    assert info.value.argument == "mach"
    with pytest.raises(InputError, match="h = 95,000 ft is outside") as info:
        linear.at(8.0, 95_000.0)
    assert info.value.argument == "altitude"
    with pytest.raises(InputError) as info:
        linear.at(float("nan"), 85_000.0)
    assert info.value.argument == "mach"
    for s in ([9.01, 85_000.0], [8.0, 79_999.0], [6.0, 100_000.0]):
        assert float(linear.function(s)[5]) == 0.0
    assert float(linear.function([9.0, 90_000.0])[5]) == 1.0  # the grid's corner is inside


def _with_untrimmed_node(ds, i: int, j: int):
    """The sweep's Dataset with node (i, j) as a failed trim: status, reason and NaN numbers."""
    ds = ds.copy(deep=True)
    ds["status"], ds["reason"] = ds["status"].astype(object), ds["reason"].astype(object)
    for var in ds.data_vars.values():
        if var.dtype.kind == "f":
            var[{"mach": i, "altitude": j}] = np.nan
    ds["status"][{"mach": i, "altitude": j}] = str(TrimStatus.COMBUSTOR_CHOKED)
    ds["reason"][{"mach": i, "altitude": j}] = "the combustor chokes"
    return ds


def test_untrimmed_nodes_mask_their_cells(linear):
    masked = Schedule.from_dataset(_with_untrimmed_node(linear.data, 2, 2), linear.variables)
    assert not masked.mask[2, 2] and masked.mask.sum() == 24
    # the four cells around node (8, 85,000 ft) and their edges through it are masked ...
    for s in ((7.75, 83_750.0), (8.25, 83_750.0), (7.75, 86_250.0), (8.25, 86_250.0), (8.0, 85_000.0),
              (8.0, 84_000.0), (7.9, 85_000.0)):
        assert float(masked.function(list(s))[5]) == 0.0, s
        with pytest.raises(InputError, match=r"untrimmable cell.*M = 8, h = 85,000 ft is combustor-choked "
                           r"\(the combustor chokes\)") as info:
            masked.at(*s)
        assert info.value.argument == "mach"
    # ... the others are not, and every output there is finite
    for s in ((7.25, 81_250.0), (8.75, 88_750.0), (8.5, 85_000.0), (8.0, 87_500.0)):
        out = masked.function(list(s))
        assert float(out[5]) == 1.0, s
        assert all(np.all(np.isfinite(np.asarray(o.full()))) for o in out)
    # local: a cell away from the failed node is unchanged
    np.testing.assert_array_equal(masked.at(7.25, 81_250.0).A, linear.at(7.25, 81_250.0).A)


def test_bspline_masks_the_cells_next_to_an_untrimmed_node(linear):
    masked = Schedule.from_dataset(_with_untrimmed_node(linear.data, 0, 0), linear.variables, "bspline")
    # the cell of node (7, 80,000 ft) and the cells whose nodes are next to it
    for s in ((7.25, 81_250.0), (7.75, 83_750.0), (7.25, 83_750.0), (7.75, 81_250.0)):
        assert float(masked.function(list(s))[5]) == 0.0, s
        with pytest.raises(InputError, match=r"M = 7, h = 80,000 ft \(in or next to the cell: a B-spline masks "
                           r"both\) is combustor-choked"):
            masked.at(*s)
    # two nodes away in either variable the cells are valid
    for s in ((8.25, 86_250.0), (7.25, 86_250.0), (8.25, 81_250.0), (8.75, 88_750.0)):
        assert float(masked.function(list(s))[5]) == 1.0, s
        masked.at(*s)


def test_a_grid_where_nothing_trims_has_no_schedule(linear):
    ds = linear.data.copy(deep=True)
    ds["status"] = ds["status"].astype(object)
    ds["status"][:] = str(TrimStatus.COMBUSTOR_CHOKED)
    with pytest.raises(PhysicsError, match="no node of the grid trims"):
        Schedule.from_dataset(ds, linear.variables)


def test_save_and_load_round_trip(bspline, tmp_path):
    """(The linear method's round trip: test_cli_writes_a_schedule_that_loads.)"""
    sched, method = bspline, "bspline"
    path = tmp_path / "sched.nc"
    assert sched.save(path) == path
    loaded = Schedule.load(path)
    assert loaded.variables == sched.variables and loaded.method == method
    assert loaded.margin_names == sched.margin_names
    for g, h in zip(loaded.grid, sched.grid, strict=True):
        np.testing.assert_array_equal(g, h)
    np.testing.assert_array_equal(loaded.mask, sched.mask)
    for s in ([8.3, 86_100.0], [7.0, 80_000.0], [9.5, 85_000.0]):
        for a, b in zip(loaded.function(s), sched.function(s), strict=True):
            np.testing.assert_array_equal(np.asarray(a.full()), np.asarray(b.full()))
    assert not list(tmp_path.glob("*.tmp*"))


def test_save_and_load_refuse_what_they_cannot_do(linear, tmp_path):
    with pytest.raises(InputError, match="NetCDF"):
        linear.save(tmp_path / "sched.csv")
    with pytest.raises(InputError, match="no such file"):
        Schedule.load(tmp_path / "missing.nc")
    import xarray as xr

    xr.Dataset({"alpha": ("mach", [0.0])}).to_netcdf(tmp_path / "plain.nc", engine="h5netcdf")
    with pytest.raises(InputError, match="not a schedule"):
        Schedule.load(tmp_path / "plain.nc")
    (tmp_path / "text.nc").write_text("not NetCDF")
    with pytest.raises(InputError, match="not a NetCDF file"):
        Schedule.load(tmp_path / "text.nc")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plain.nc", "text.nc"]


def test_dynamic_pressure_schedule(paper_atm_model):
    sched = schedule(mach=(7.0, 8.0), dynamic_pressure=(1_000.0, 1_500.0), workers=1)
    assert sched.variables == MACH_DYNAMIC_PRESSURE and sched.shape == (2, 2)
    assert sched.data["altitude"].dims == ("mach", "dynamic_pressure")
    condition = FlightCondition.from_mach_dynamic_pressure(8.0, 1_500.0)
    assert float(sched.data["altitude"].sel(mach=8.0, dynamic_pressure=1_500.0)) == condition.altitude
    tp = trim(paper_atm_model, condition)
    p = sched.at(8.0, 1_500.0)
    np.testing.assert_allclose(p.x, tp.x, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(schedule_variable(tp.x, sched.variables), [8.0, 1_500.0], rtol=1e-9)
    np.testing.assert_allclose(sched.variable(tp.x), [8.0, 1_500.0], rtol=1e-9)
    with pytest.raises(InputError, match="q = 2,000 psf is outside") as info:
        sched.at(7.5, 2_000.0)
    assert info.value.argument == "dynamic_pressure"


@pytest.mark.parametrize("variables", [("mach", "altitude"), ("mach", "dynamic_pressure")])
def test_schedule_variable_symbolic_equals_numeric_and_differentiates(variables, paper_atm_model):
    x0 = np.array(trim(paper_atm_model, FlightCondition.from_mach_altitude(8.0, 85_000.0)).x)
    for kind in (ca.SX, ca.MX):
        x = kind.sym("x", 7)
        fn = ca.Function("s", [x], [schedule_variable(x, variables), ca.jacobian(schedule_variable(x, variables), x)])
        value, jac = (np.asarray(v.full()) for v in fn(x0))
        np.testing.assert_allclose(value.ravel(), schedule_variable(x0, variables), rtol=1e-14)
        for k in (0, 1, 2):
            e = np.zeros(7)
            e[k] = 1e-6 * max(1.0, abs(x0[k]))
            fd = (schedule_variable(x0 + e, variables) - schedule_variable(x0 - e, variables)) / (2 * e[k])
            np.testing.assert_allclose(jac[:, k], fd, rtol=1e-6, atol=1e-12)
    assert schedule_variable(x0, variables)[0] == pytest.approx(8.0, rel=1e-12)
    with pytest.raises(InputError, match="a state has 7") as info:
        schedule_variable(x0[:3], variables)
    assert info.value.argument == "x"


@pytest.mark.parametrize(("kwargs", "argument", "words"), [
    ({"altitude": ALTITUDE, "dynamic_pressure": (1_000.0, 1_500.0)}, "dynamic_pressure", "not both"),
    ({"altitude": ALTITUDE, "method": "cubic"}, "method", "use linear or bspline"),
    ({"mach": MACH, "altitude": (80_000.0, 85_000.0), "method": "bspline"}, "altitude", "at least 4"),
    ({"altitude": (85_000.0,)}, "altitude", "at least 2"),
    ({"altitude": ALTITUDE, "params": {"k_aero": [0.9, 1.0]}}, "params", "one value"),
    ({"altitude": ALTITUDE, "output": "sched.csv"}, "output", "NetCDF"),
    ({"dynamic_pressure": (1_000.0, 99_999.0)}, "dynamic_pressure", "is not reached"),
])
def test_bad_input_is_refused_before_any_trim(kwargs, argument, words):
    with pytest.raises(InputError, match=words) as info:
        schedule(**{"mach": (7.0, 8.0), **kwargs})
    assert info.value.argument == argument


@pytest.mark.parametrize(("args", "words"), [
    (["--mach", "8"], ("--mach", "at least 2")),
    (["--mach", "8:7:0.5"], ("--mach", "stop is below start")),
    (["--mach", "7,8", "--altitude", "5:12:1e-320"], ("--altitude", "too many")),
    (["--mach", "7,8", "--altitude", "80kft,85kft", "--dynamic-pressure", "1000psf,1500psf"], ("not allowed",)),
    (["--mach", "7,8", "--dynamic-pressure", "1000psf,99999psf"], ("is not reached",)),
    (["--mach", "7,8", "--altitude", "80kft,85kft", "--method", "cubic"], ("--method",)),
    (["--mach", "7:8.5:0.5", "--altitude", "80kft,85kft", "--method", "bspline"], ("--altitude", "at least 4")),
    (["--mach", "7,8", "--altitude", "80kft,85kft", "--param", "k_aero=0.9,1.0"], ("--param k_aero", "one value")),
    (["--mach", "7,8", "--altitude", "80kft,85kft", "--fix", "h=80kft"], ("--fix",)),
    (["--mach", "7,8", "--altitude", "80kft,85kft", "--flight-path", "95deg"], ("flight",)),
    (["--mach", "7,8", "--altitude", "80kft,1000km"], ("altitude",)),
])
def test_cli_bad_input_exit_2_one_line_no_file(tmp_path, args, words):
    out = tmp_path / "sched.nc"
    assert_one_line_failure(invoke("schedule", *args, "--output", str(out)), 2, *words)
    assert not list(tmp_path.iterdir())


def test_cli_refuses_an_output_it_cannot_write(tmp_path):
    for target, words in ((tmp_path / "sched.csv", ("NetCDF",)), (tmp_path / "missing" / "sched.nc", ("--output",))):
        assert_one_line_failure(invoke("schedule", "--mach", "7,8", "--altitude", "80kft,85kft", "--output",
                                       str(target)), 2, *words)
    assert not list(tmp_path.iterdir())


def test_cli_writes_a_schedule_that_loads(tmp_path):
    out = tmp_path / "sched.nc"
    run = invoke("schedule", "--mach", "7.5,8", "--altitude", "84kft,86kft", "--workers", "1", "--output", str(out),
                 "--format", "json")
    assert run.code == 0, run.err
    assert '"trimmed": 4' in run.out
    loaded = Schedule.load(out)
    assert loaded.variables == ("mach", "altitude") and loaded.shape == (2, 2)
    assert math.isclose(loaded.at(7.75, 85_000.0).x[0], 85_000.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sched.nc"]


@pytest.mark.parametrize("fmt", ["casadi", "c", "mat"])
def test_export_writes_the_function_or_its_table(linear, tmp_path, fmt):
    import json

    from scipy.io import loadmat

    paths = linear.export(tmp_path, fmt)
    names = sorted(p.name for p in paths)
    assert sorted(p.name for p in tmp_path.iterdir()) == names  # nothing else left behind
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["variables"] == ["mach", "altitude"] and manifest["method"] == "linear"
    assert [o["name"] for o in manifest["function"]["outputs"]] == list(OUTPUTS)
    s = [8.3, 86_100.0]
    if fmt == "casadi":
        loaded = ca.Function.load(str(tmp_path / "schedule.casadi"))
        np.testing.assert_array_equal(np.asarray(loaded(s)[2].full()), np.asarray(linear.function(s)[2].full()))
    elif fmt == "c":
        assert names == ["Makefile", "hsv_schedule.c", "hsv_schedule.h", "manifest.json"]
        assert "schedule" in (tmp_path / "hsv_schedule.h").read_text()
        if shutil.which("gcc") and shutil.which("make"):  # CI has both (docs/conventions.md)
            subprocess.run(["make", "-s", "-C", str(tmp_path)], check=True, capture_output=True)
            compiled = ca.external("schedule", str(tmp_path / "libhsv_schedule.so"))
            for a, b in zip(compiled(s), linear.function(s), strict=True):
                np.testing.assert_allclose(np.asarray(a.full()), np.asarray(b.full()), rtol=1e-14, atol=0.0)
    else:
        data = loadmat(tmp_path / "schedule.mat")
        assert data["A"].shape == (5, 5, 7, 7)
        np.testing.assert_array_equal(data["mach"].ravel(), MACH)
        np.testing.assert_allclose(data["A"][2, 2], linear.at(8.0, 85_000.0).A, rtol=1e-12)


def test_export_refuses_a_missing_directory_or_format(linear, tmp_path):
    with pytest.raises(InputError, match="no such directory"):
        linear.export(tmp_path / "missing")
    with pytest.raises(InputError, match="use one of casadi, c, mat") as info:
        linear.export(tmp_path, "acados")
    assert info.value.argument == "fmt"
    assert not list(tmp_path.iterdir())


def test_a_real_untrimmable_node_is_masked():
    """At Mach 5-5.5 the combustor chokes above about 90 kft (docs/sweep.md): those cells are masked."""
    sched = schedule(mach=(5.0, 5.5), altitude=(70_000.0, 80_000.0, 100_000.0), workers=1)
    assert sched.mask.tolist() == [[True, True, False], [True, True, False]]
    assert float(sched.function([5.25, 75_000.0])[5]) == 1.0
    assert float(sched.function([5.25, 90_000.0])[5]) == 0.0
    with pytest.raises(InputError, match=r"h = 100,000 ft is combustor-choked \(") as info:
        sched.at(5.25, 90_000.0)
    assert info.value.argument == "mach"
    sched.at(5.25, 80_000.0)  # the edge of the trimmed cells is still valid


def test_only_a_trim_sweep_over_the_two_variables_makes_a_schedule(linear):
    with pytest.raises(InputError, match="is over k_aero, mach, altitude") as info:
        Schedule.from_dataset(linear.data.expand_dims(k_aero=[0.9, 1.0]), linear.variables)
    assert info.value.argument == "ds"
    with pytest.raises(InputError, match="lacks alpha"):
        Schedule.from_dataset(linear.data.drop_vars("alpha"), linear.variables)
    with pytest.raises(InputError, match="is over mach, altitude"):
        Schedule.from_dataset(linear.data, ("mach", "dynamic_pressure"))
