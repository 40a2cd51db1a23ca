"""Sweeps (docs/sweep.md): ranges, batched trims against single-point trims, batched against looped,
generated C against the VM, local against Dask, kill-and-resume, the Dataset and its files."""

from __future__ import annotations

import importlib.util
import json
import math
import os
import signal
import subprocess
import sys
import time
from importlib import import_module
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from cli_run import assert_one_line_failure, interrupt_sweep_after, invoke
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.io import loadmat
from scipy.linalg import null_space

import hsv_casadi as hsv
from hsv_casadi import codegen
from hsv_casadi.analysis import classify_modes
from hsv_casadi.cli import main
from hsv_casadi.errors import InputError
from hsv_casadi.parameters import vehicle_with
from hsv_casadi.sweep import dataset, make_spec, run_spec, runner
from hsv_casadi.sweep.dataset import NETCDF
from hsv_casadi.sweep.grid import parse_range
from hsv_casadi.trim.batched import BatchedTrim, inequality_names, scaled_conditions, state_of
from hsv_casadi.units import UnitError

ROOT = Path(__file__).resolve().parent.parent
DEG = math.pi / 180


@pytest.fixture(scope="module")
def atm_model(paper_vehicle):
    return hsv.build_model(paper_vehicle, freestream="atmosphere")


# -- ranges -------------------------------------------------------------------------------------

def test_range_includes_stop_and_converts_units():
    assert parse_range("5:12:0.25", None, "-", what="--mach") == tuple(5 + 0.25 * i for i in range(29))
    alt = parse_range("60kft:110kft:2kft", "length", "ft", what="--altitude")
    assert len(alt) == 26 and alt[0] == 60000.0 and alt[-1] == pytest.approx(110000.0)
    assert parse_range("0deg,2deg", "angle", "deg", what="--flight-path") == (0.0, 2 * DEG)
    assert parse_range("1,2", "angle", "deg", what="x") == (DEG, 2 * DEG)  # bare numbers in the help's unit
    assert parse_range("10km", "length", "ft", what="x") == pytest.approx((10000 / 0.3048,))


@pytest.mark.parametrize("text", ["", "5:4:1", "5:6:0", "5:6", "1,1", "a:b:c", "5:6:-1"])
def test_bad_ranges_are_refused(text):
    with pytest.raises(InputError):
        parse_range(text, None, "-", what="--mach")


@settings(max_examples=60, deadline=None)
@given(st.text(max_size=20))
def test_any_range_text_parses_or_is_refused_as_bad_input(text):
    try:
        values = parse_range(text, "length", "ft", what="--altitude")
    except (InputError, UnitError):
        return
    assert values and all(math.isfinite(v) for v in values)


# -- batched trims against single-point trims -----------------------------------------------------

GRID28 = dict(mach=np.arange(5.0, 12.01, 1.0), altitude=[60e3, 75e3, 90e3, 110e3])


#: The trim forms of a sweep: T0 fixed, another control fixed, and each objective; with how
#: many converged points the batched path must settle, failures it must classify (of 28) and
#: points it may leave to hsv.trim (min-fuel: two trims on the combustor limit, M 5 and 6 at
#: 75 and 90 kft, whose KKT iterates and neighbours do not point at that limit).
FORMS = {
    "T0-fixed": ({"fix": {"T0": 2000.0}}, 17, 15, 0),
    "A_D-fixed": ({"fix": {"A_D": 0.3}}, 16, 16, 0),
    "min-control": ({}, 20, 12, 0),
    "min-fuel": ({"objective": "min-fuel"}, 18, 12, 2),
}


@pytest.mark.parametrize("form", list(FORMS))
def test_batched_trims_equal_single_point_trims_on_the_28_point_grid(paper_vehicle, atm_model, form):
    kw, min_batched, min_classified, _ = FORMS[form]
    ds = hsv.sweep(paper_vehicle, **GRID28, **kw, workers=1, chunk=32)
    assert ds.status.shape == (8, 4)
    batched = failed = classified = 0
    for i, mach in enumerate(ds.mach.values):
        for j, h in enumerate(ds.altitude.values):
            tp = hsv.trim(atm_model, hsv.FlightCondition.from_mach_altitude(float(mach), float(h)), **kw)
            point = ds.isel(mach=i, altitude=j)
            assert str(point.status.values) == tp.status, (mach, h)
            assert str(point.reason.values) == tp.reason, (mach, h)
            if tp.converged:
                batched += str(point.method.values).startswith("batched")
                for name in ("alpha", "delta", "A_D", "T0", "eta"):
                    # T0 on its bound 0 (min-fuel): IPOPT ends within its bound relaxation (-5e-10 R)
                    assert float(point[name]) == pytest.approx(getattr(tp, name), rel=1e-9,
                                                               abs=1e-8 if name == "T0" else 1e-12), name
                assert float(point.residual) <= 1e-9
                lin = hsv.linearize(atm_model, tp)
                np.testing.assert_allclose(point.A.values, lin.A, rtol=1e-7, atol=1e-9)
                for k in tp.margins:
                    assert float(point[f"margin_{k}"]) == pytest.approx(tp.margins[k], rel=1e-7, abs=1e-9), k
            else:
                failed += 1
                assert np.isnan(float(point.alpha)) and np.all(np.isnan(point.A.values))
                if str(point.method.values) == "batched feasibility":
                    # the same feasibility point as IPOPT's, each to its solver's tolerance
                    classified += 1
                    assert float(point.residual) == pytest.approx(tp.residual_norm, rel=1e-6)
                    for k in tp.margins:
                        # to 1e-7 of the variable's scale (T0: 1e3 R) for a bound's margin
                        scale = (atm_model.variable_scales.get(k.rsplit("_", 1)[0], 1.0)
                                 if k.endswith(("_min", "_max")) else 1.0)
                        assert float(point[f"margin_{k}"]) == pytest.approx(tp.margins[k], rel=1e-5,
                                                                            abs=1e-7 * scale), k
                elif str(point.method.values) == "batched validity check":
                    # no valid point (T0 fixed near Mach 5): the same check, so the same point
                    classified += 1
                    assert tp.method == "validity check"
                    assert float(point.residual) == pytest.approx(tp.residual_norm, rel=1e-9)
                    for k in tp.margins:
                        assert float(point[f"margin_{k}"]) == pytest.approx(tp.margins[k], rel=1e-9, abs=1e-12), k
                else:
                    assert float(point.residual) == pytest.approx(tp.residual_norm, rel=1e-9)
    assert batched >= min_batched  # the batched path settles the trims, IPOPT only the rest
    # the batched feasibility phase and the validity check classify every failure here
    assert classified == failed and classified >= min_classified, (classified, failed)


@pytest.mark.parametrize("form", list(FORMS))
def test_the_sweep_calls_hsv_trim_for_almost_no_point_of_the_28_point_grid(paper_vehicle, form, monkeypatch):
    kw, _, _, most = FORMS[form]
    chunk = import_module("hsv_casadi.sweep.chunk")
    calls = []
    single = chunk._single_point
    monkeypatch.setattr(chunk, "_single_point", lambda *a, **k: calls.append(a[-1]) or single(*a, **k))
    ds = hsv.sweep(paper_vehicle, **GRID28, **kw, workers=1, chunk=32)
    assert len(calls) <= most, calls
    assert sum(str(m).startswith("single-point trim") for m in ds.method.values.ravel()) == len(calls)


def test_an_active_inequality_trim_is_the_single_trim_and_its_multiplier_the_slope_along_the_trims(atm_model):
    """min-fuel at M 5, 75 kft: hsv.trim ends on the combustor limit. Holding that limit, the
    active-set Newton returns its point, and mu equals (dJ/ds)/(dg/ds) along the curve of trims
    (its tangent from central differences of the force conditions); from a start near the
    curve's other crossing of the limit, mu < 0: not a minimum, refused."""
    tp = hsv.trim(atm_model, hsv.FlightCondition.from_mach_altitude(5.0, 75e3), objective="min-fuel")
    assert tp.converged and tp.active_constraints == ("combustor_unchoked",)
    names = inequality_names(atm_model)
    e = np.zeros((2, len(names)))
    e[:, names.index("combustor_unchoked")] = 1.0
    c = np.tile([5.0, 75e3, 0.0, 0.0, *atm_model.default_p()], (2, 1))
    w_tp = np.array([tp.alpha, tp.delta, tp.A_D, tp.T0, tp.eta])
    starts = np.array([w_tp * 1.02, [-0.09, 0.47, 0.34, 1400.0, 1.1]])
    w, r, g, mu = BatchedTrim.build(atm_model).solve_active(starts, c, e, objective_name="min-fuel")
    assert np.max(np.abs(r)) <= 1e-12 and np.min(g) >= -1e-12
    np.testing.assert_allclose(w[0], w_tp, rtol=1e-8, atol=1e-10)
    assert mu[0, 0] > 0 > mu[1, 0]

    scales = np.array([0.1, 0.1, 0.1, 1e3, 1.0])

    def conditions(z: np.ndarray) -> np.ndarray:
        x, V = state_of(atm_model, 5.0, 75e3, 0.0, z[0] * 0.1, z[4])
        return np.asarray(ca.evalf(scaled_conditions(atm_model, x, ca.DM(z[1:4] * scales[1:4]), atm_model.default_p(),
                                                     V))).ravel()

    def margin(z: np.ndarray) -> float:
        x, _ = state_of(atm_model, 5.0, 75e3, 0.0, z[0] * 0.1, z[4])
        row = atm_model.constraint_names.index("combustor_unchoked")
        return float(atm_model.constraints(x, ca.DM(z[1:4] * scales[1:4]), atm_model.default_p())[row]) \
            / atm_model.constraint_scales[row]

    z0, h = w[0] / scales, 1e-6
    E = np.eye(5)
    Jr = np.column_stack([(conditions(z0 + h * E[j]) - conditions(z0 - h * E[j])) / (2 * h) for j in range(5)])
    dg = np.array([(margin(z0 + h * E[j]) - margin(z0 - h * E[j])) / (2 * h) for j in range(5)])
    t = null_space(Jr)[:, 0]
    t *= np.sign(dg @ t)  # into the valid side
    dJ = t[3] * scales[3] / 1e3  # J = T0 / 1000 R
    assert mu[0, 0] == pytest.approx(dJ / (dg @ t), rel=1e-5)


def test_a_quick_sweep_marks_every_point(paper_vehicle):
    ds = hsv.sweep(paper_vehicle, mach=[5.0, 8.0], altitude=[60e3, 85e3], fix={"T0": 2000.0}, workers=1,
                   diagnosis="quick")
    status = ds.status.values
    assert status[1, 1] == "converged" and status[0, 0] == "untrimmed"
    assert set(status.ravel()) <= {"converged", "untrimmed"}


# -- fixed mode: batched against looped -----------------------------------------------------------

def test_fixed_mode_equals_a_loop_of_jacobians_and_derivatives(paper_vehicle, atm_model):
    alphas = (-3 * DEG, 1 * DEG)
    ds = hsv.sweep(paper_vehicle, mode="fixed", mach=[7.0, 9.0], altitude=[80e3, 90e3], point={"alpha": alphas},
                   workers=1)
    assert ds.status.dims == ("mach", "altitude", "alpha")
    nom = paper_vehicle.nominal
    u = nom.controls.as_list()
    for i, M in enumerate(ds.mach.values):
        for j, h in enumerate(ds.altitude.values):
            for k, a in enumerate(alphas):
                _T, _P, _rho, sound = hsv.atmosphere.us1976(float(h))
                V = M * sound
                x = [h, V * math.cos(a), a, a, 0.0, nom.eta, 0.0]
                lin = hsv.jacobian_model(atm_model, x, u, atm_model.default_p())
                pt = ds.isel(mach=i, altitude=j, alpha=k)
                np.testing.assert_allclose(pt.A.values, lin.A, rtol=1e-10, atol=1e-12)
                np.testing.assert_allclose(pt.B.values, lin.B, rtol=1e-10, atol=1e-12)
                fs = hsv.Freestream(float(M), _P, _T, float(V))
                op = hsv.EvaluationPoint(freestream=fs, alpha=a, q=0.0, eta=nom.eta, eta_dot=0.0,
                                        controls=nom.controls)
                d = hsv.stability_derivatives(atm_model, op, check=False)
                assert float(pt.M_alpha.sel(part="aero")) == pytest.approx(d.aero[2, 1], rel=1e-10)
                assert float(pt.X_T0.sel(part="thrust")) == pytest.approx(d.thrust[0, 7], rel=1e-10)
                assert float(pt.Q_AD.sel(part="exhaust")) == pytest.approx(d.exhaust[3, 6], rel=1e-10)


def test_linearize_batch_equals_a_loop(atm_model):
    rng = np.random.default_rng(3)
    n = 40
    X = np.column_stack([rng.uniform(7e4, 9e4, n), rng.uniform(7000, 8000, n), rng.uniform(-0.1, 0.0, n),
                         rng.uniform(-0.1, 0.0, n), np.zeros(n), rng.uniform(0, 1, n), np.zeros(n)])
    U = np.column_stack([rng.uniform(0.3, 0.5, n), rng.uniform(0.2, 0.5, n), rng.uniform(500, 2000, n)])
    A, B = hsv.linearize_batch(atm_model, X, U, atm_model.default_p())
    with hsv.use_generated_c(False):
        A_vm, B_vm = hsv.linearize_batch(atm_model, X, U, atm_model.default_p())
    for i in range(n):
        lin = hsv.jacobian_model(atm_model, X[i], U[i], atm_model.default_p())
        np.testing.assert_allclose(A[i], lin.A, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(B[i], lin.B, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(A, A_vm, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(B, B_vm, rtol=1e-12, atol=1e-12)


# -- generated C against the VM, local against Dask ----------------------------------------------

SMALL = dict(mach=[6.0, 8.0, 10.0], altitude=[80e3, 90e3], fix={"T0": 2000.0})


@pytest.fixture(scope="module")
def small_local(paper_vehicle):
    return hsv.sweep(paper_vehicle, **SMALL, workers=1, chunk=4)


def test_generated_c_equals_the_virtual_machine(paper_vehicle, small_local):
    with hsv.use_generated_c(False):
        vm = hsv.sweep(paper_vehicle, **SMALL, workers=1, chunk=4)
    assert dataset.same_result(small_local, vm) == []
    assert np.all(small_local.status.values == "converged")


def test_two_workers_equal_one(paper_vehicle, small_local):
    two = hsv.sweep(paper_vehicle, **SMALL, workers=2, chunk=4)
    assert dataset.same_result(small_local, two) == []


def test_dask_cluster_equals_the_local_run(paper_vehicle, small_local):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        ds = hsv.sweep(paper_vehicle, **SMALL, scheduler=cluster.scheduler_address, chunk=4)
    assert dataset.same_result(small_local, ds) == []


def test_same_result_sees_a_difference(small_local):
    other = small_local.copy(deep=True)
    other["alpha"].values[0, 0] *= 1 + 1e-6
    assert dataset.same_result(small_local, other) == ["alpha"]


# -- the Dataset and its files --------------------------------------------------------------------

def test_every_variable_has_units_and_the_attributes_say_what_it_is(small_local):
    for name, var in small_local.data_vars.items():
        if name not in ("status", "reason", "method"):
            assert var.attrs.get("units"), name
    for name in ("mach", "altitude"):
        assert small_local[name].attrs["units"]
    attrs = small_local.attrs
    assert attrs["case"] == "chavez_schmidt_1994" and len(attrs["case_hash"]) == 16
    assert attrs["hsv_casadi_version"] == hsv.__version__ and attrs["casadi_version"] == ca.CasadiMeta.version()
    assert json.loads(attrs["spec"])["fix"] == {"T0_R": [2000.0]}
    assert small_local.eigenvalues.dtype.kind == "c"
    assert {"short_period_frequency", "elastic_damping", "phugoid_frequency", "X_alpha", "margin_T0_max"} <= set(
        small_local.data_vars)


def test_files_round_trip(small_local, tmp_path):
    import xarray as xr

    nc = dataset.write(small_local, tmp_path / "e.nc")
    back = xr.open_dataset(nc, **NETCDF).load()
    assert dataset.same_result(small_local, back) == []
    # the same file to another reader (HDF5 through h5py), complex eigenvalues included
    xr.testing.assert_identical(xr.open_dataset(nc, engine="h5netcdf").load(), back)
    assert back.eigenvalues.dtype == np.complex128
    assert back.alpha.attrs["units"] == "rad"
    npz = np.load(dataset.write(small_local, tmp_path / "e.npz"))
    np.testing.assert_array_equal(npz["A"], small_local.A.values)
    mat = loadmat(dataset.write(small_local, tmp_path / "e.mat"))
    np.testing.assert_allclose(mat["T0"], small_local.T0.values)
    lines = dataset.write(small_local, tmp_path / "e.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert len(lines) == 2 + small_local.status.size  # names, units, one row per point
    assert "A_q_alpha" in header and "eigenvalue_0_real" in header and "X_alpha_aero" in header
    units = dict(zip(header, lines[1].split(","), strict=True))
    assert units["alpha"] == "rad" and units["T0"] == "R" and units["A_q_alpha"] == "(rad/s^2)/(rad)"
    assert units["eigenvalue_0_real"] == "rad/s" and units["X_alpha_aero"] == "(lbf/ft)/rad"
    row = dict(zip(header, lines[2].split(","), strict=True))
    assert float(row["A_q_alpha"]) == pytest.approx(float(small_local.A.isel(mach=0, altitude=0)
                                                          .sel(state="q", state_in="alpha")))
    with pytest.raises(InputError):
        dataset.write(small_local, tmp_path / "e.txt")
    with pytest.raises(InputError):
        dataset.write(small_local, tmp_path / "missing" / "e.nc")


# -- the command line -----------------------------------------------------------------------------

def test_cli_sweep_and_plot(cli, tmp_path):
    out = tmp_path / "env.nc"
    run = cli("sweep", "--mach", "7,8", "--altitude", "85kft", "--fix", "T0=2000R", "--output", str(out),
              "--workers", "1", "--format", "json")
    assert run.code == 0, run.err
    assert '"converged": 2' in run.out and out.is_file()
    png = tmp_path / "map.png"
    run = cli("plot", str(out), "--what", "alpha", "--output", str(png))
    assert run.code == 0, run.err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("fix, words", [
    ({"T0": [2000.0, 2000.0]}, ["fix['T0']", "repeated"]),
    ({"T0": "abc"}, ["fix['T0']", "not a number"]),
    ({"T0": None}, ["fix['T0']", "no value"]),
    ({"T0": float("nan")}, ["fix['T0']", "not finite"]),
    ({"A_D": [0.3, 1.2]}, ["fix['A_D'] = 1.2", "trim limits"]),
])
def test_bad_fixed_values_are_refused_in_the_api(paper_vehicle, fix, words):
    with pytest.raises(InputError) as info:
        make_spec(paper_vehicle, mach=[8.0], altitude=[85e3], fix=fix)
    for word in words:
        assert word in str(info.value), (word, str(info.value))


def test_a_fixed_control_range_is_a_dimension_equal_to_one_sweep_per_value(paper_vehicle):
    grid = dict(mach=[6.0, 8.0, 10.0], altitude=[80e3, 90e3], workers=1)
    both = hsv.sweep(paper_vehicle, **grid, fix={"T0": [1800.0, 2200.0]})
    assert both.status.dims == ("mach", "altitude", "T0") and both.T0.attrs["units"] == "R"
    assert json.loads(both.attrs["spec"])["fix"] == {"T0_R": [1800.0, 2200.0]}
    for T0 in (1800.0, 2200.0):
        one = hsv.sweep(paper_vehicle, **grid, fix={"T0": T0})
        assert float(one.T0) == T0 and "T0" not in one.data_vars  # the fixed value is a coordinate
        part = both.sel(T0=T0).drop_vars("T0")
        assert dataset.same_result(part, one.drop_vars("T0")) == []
    assert np.sum(both.status.values == "converged") >= 6


def test_cli_sweeps_fixed_controls_and_the_min_fuel_objective(cli, tmp_path):
    import xarray as xr

    out = tmp_path / "ad.nc"
    run = cli("sweep", "--mach", "7,8", "--altitude", "85kft", "--fix", "A_D=0.25,0.35", "--output", str(out),
              "--workers", "1", "--format", "json")
    assert run.code == 0, run.err
    ds = xr.open_dataset(out, **NETCDF).load()
    assert ds.status.dims == ("mach", "altitude", "A_D") and np.all(ds.status.values == "converged")
    # a larger diffuser area ratio takes more heat for the same thrust at these points
    assert np.all(ds.T0.sel(A_D=0.35).values > ds.T0.sel(A_D=0.25).values)
    fuel, control = tmp_path / "fuel.csv", tmp_path / "control.csv"
    for path, objective in ((fuel, "min-fuel"), (control, "min-control")):
        run = cli("sweep", "--mach", "7,8", "--altitude", "85kft", "--objective", objective, "--output", str(path),
                  "--workers", "1")
        assert run.code == 0, run.err
    T0 = {}
    for path in (fuel, control):
        lines = path.read_text().splitlines()
        header = lines[0].split(",")
        assert "flight_path" in header  # the single-valued coordinates are columns too
        T0[path] = [float(row.split(",")[header.index("T0")]) for row in lines[2:]]
    assert all(f < c for f, c in zip(T0[fuel], T0[control], strict=True))  # min-fuel takes less heat


@pytest.mark.parametrize("argv, words", [
    (["sweep", "--mach", "5:4:1", "--altitude", "80kft", "--output", "X/e.nc"], ["--mach", "stop"]),
    (["sweep", "--mach", "8", "--altitude", "80kft", "--output", "e.txt"], ["suffix"]),
    (["sweep", "--mach", "8", "--altitude", "80kft", "--fix", "h=80kft", "--output", "e.nc"],
     ["--fix h", "--altitude"]),
    (["sweep", "--mach", "8", "--altitude", "80kft", "--fix", "T0=2000R", "--fix", "delta=5deg", "--output", "e.nc"],
     ["--fix T0 and --fix delta", "one degree of freedom"]),
    (["sweep", "--mach", "8", "--altitude", "80kft", "--fix", "wings=2", "--output", "e.nc"], ["--fix", "A_D, T0"]),
    (["sweep", "--mach", "8", "--altitude", "80kft", "--fix", "T0=2000R", "--objective", "min-fuel", "--output",
      "e.nc"], ["--fix T0", "square", "--objective min-fuel"]),
    (["sweep", "--mach", "8", "--altitude", "80kft", "--fix", "A_D=0.5,1.5", "--output", "e.nc"],
     ["--fix A_D", "1.5", "trim limits"]),
    (["sweep", "--mach", "8", "--altitude", "80kft", "--fix", "delta=80deg", "--output", "e.nc"],
     ["--fix delta", "80 deg", "trim limits"]),
    (["sweep", "--mach", "8", "--altitude", "80kft", "--fix", "T0=-5R", "--output", "e.nc"], ["--fix T0", "-5"]),
    (["sweep", "--mach", "8", "--altitude", "80kft", "--objective", "cheap", "--output", "e.nc"], ["cheap"]),
    (["sweep", "--mach", "8", "--altitude", "80kft", "--mode", "fixed", "--objective", "min-fuel", "--output",
      "e.nc"], ["--objective min-fuel", "--mode trim"]),
    (["sweep", "--mach", "8", "--altitude", "80kft", "--mode", "fixed", "--fix", "T0=2000R", "--output", "e.nc"],
     ["--fix T0", "--mode trim"]),
    (["sweep", "--mach", "8", "--altitude", "80kft", "--param", "wings=2", "--output", "e.nc"], ["wings"]),
    (["sweep", "--mach", "8", "--altitude", "80kft", "--alpha", "2", "--output", "e.nc"], ["--mode fixed"]),
    (["plot", "nothing.nc", "--output", "m.png"], ["no such file"]),
])
def test_cli_bad_input_is_one_line_exit_2(cli, tmp_path, argv, words):
    argv = [a.replace("X/", str(tmp_path) + "/") if a.endswith(".nc") and a.startswith("X/") else
            (str(tmp_path / a) if a.endswith((".nc", ".txt", ".png")) and a != "nothing.nc" else a) for a in argv]
    assert_one_line_failure(cli(*argv), 2, *words)


def test_ctrl_c_writes_a_valid_partial_file(cli, tmp_path, monkeypatch):
    import xarray as xr

    real = runner.iterate_chunks
    interrupt_sweep_after(monkeypatch, chunks=1)
    out = tmp_path / "env.nc"
    run = cli("sweep", "--mach", "7,8,9", "--altitude", "85kft", "--fix", "T0=2000R", "--output", str(out),
              "--workers", "1", "--chunk", "1")
    assert run.code == 130
    assert "rerun the same command to resume" in run.err
    ds = xr.open_dataset(out, **NETCDF).load()
    assert ds.attrs["complete"] == "no"
    assert list(ds.status.values.ravel()) == ["converged", "not-computed", "not-computed"]
    monkeypatch.setattr(runner, "iterate_chunks", real)
    run = cli("sweep", "--mach", "7,8,9", "--altitude", "85kft", "--fix", "T0=2000R", "--output", str(out),
              "--workers", "1", "--chunk", "1")
    assert run.code == 0 and "resumed from 1 checkpointed chunks" in run.out
    ds = xr.open_dataset(out, **NETCDF).load()
    assert ds.attrs["complete"] == "yes" and np.all(ds.status.values == "converged")


@pytest.mark.slow
def test_a_killed_sweep_resumes_and_equals_an_uninterrupted_one(tmp_path, monkeypatch):
    import xarray as xr

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    args = ["--mach", "5:8:1", "--altitude", "60kft,75kft,90kft,110kft", "--fix", "T0=2000R", "--workers", "1",
            "--chunk", "2"]
    killed = tmp_path / "killed.nc"
    cmd = [sys.executable, "-m", "hsv_casadi", "sweep", *args, "--output", str(killed)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    chunks: list[Path] = []
    while time.monotonic() < deadline and proc.poll() is None:
        chunks = list(tmp_path.glob(".killed.*.sweep/chunk_*.npz"))
        if len(chunks) >= 2:
            break
        time.sleep(0.02)
    assert proc.poll() is None, "the sweep finished before it could be killed"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not killed.exists() and len(chunks) >= 2
    kept = len(list(tmp_path.glob(".killed.*.sweep/chunk_*.npz")))  # the child (no pool at --workers 1) is gone
    assert kept < 8, "the killed sweep had finished its 8 chunks"
    # the same command again, and the uninterrupted one, in this process (the kill needs the child;
    # what resumes is the checkpoints on disk, whoever reads them): the resume computes only the
    # chunks the checkpoints do not hold
    real, computed = runner.solve_chunk, []

    def counted(spec, start, stop):
        computed.append(start)
        return real(spec, start, stop)

    monkeypatch.setattr(runner, "solve_chunk", counted)
    resumed = invoke("sweep", *args, "--output", str(killed))
    assert resumed.code == 0, resumed.err
    assert f"resumed from {kept} checkpointed chunks" in resumed.out
    assert len(computed) == 8 - kept
    assert not list(tmp_path.glob(".killed.*.sweep"))  # checkpoints removed once written
    whole = tmp_path / "whole.nc"
    uninterrupted = invoke("sweep", *args, "--output", str(whole))
    assert uninterrupted.code == 0, uninterrupted.err
    assert len(computed) == 8 - kept + 8
    a = xr.open_dataset(killed, **NETCDF).load()
    b = xr.open_dataset(whole, **NETCDF).load()
    assert dataset.same_result(a, b) == []
    assert set(a.status.values.ravel()) >= {"converged", "combustor-choked"}


def test_spec_key_changes_with_the_sweep(paper_vehicle):
    a = make_spec(paper_vehicle, mach=[8.0], altitude=[85e3], fix={"T0": 2000.0})
    b = make_spec(paper_vehicle, mach=[8.0], altitude=[85e3], fix={"T0": 2100.0})
    assert a.key() != b.key() and a.key() == make_spec(paper_vehicle, mach=[8.0], altitude=[85e3],
                                                       fix={"T0": 2000.0}).key()


def test_vehicle_parameters_are_swept(paper_vehicle):
    """Swept vehicle parameters are entries of the model's p: each value is its own vehicle's
    trim, and the sweep compiles no library the nominal vehicle's sweep did not."""
    nominal = hsv.sweep(paper_vehicle, mach=[8.0], altitude=[85e3], fix={"T0": 2000.0}, workers=1)
    before = sorted(p.name for p in codegen.cache_dir().glob("*.so"))
    ds = hsv.sweep(paper_vehicle, mach=[8.0], altitude=[85e3], fix={"T0": 2000.0},
                   params={"Iyy": [0.8e6, 1.2e6], "x_cg": [88.0, 92.0]}, workers=1)
    assert sorted(p.name for p in codegen.cache_dir().glob("*.so")) == before
    assert ds.status.dims == ("Iyy", "x_cg", "mach", "altitude")
    assert np.all(ds.status.values == "converged")
    # Iyy does not enter the trim; it scales the pitch row of A
    np.testing.assert_allclose(ds.alpha.values[0], ds.alpha.values[1], rtol=1e-10)
    qa = ds.A.sel(state="q", state_in="alpha").values
    assert qa[0, 0, 0, 0] / qa[1, 0, 0, 0] == pytest.approx(1.5, rel=1e-9)
    # the mass centre (the case's 90 ft) moves the trim, as the vehicle rebuilt with it trims
    d = ds.delta.values[0, :, 0, 0]
    assert d[0] != d[1] and nominal.delta.values[0, 0] not in d
    single = hsv.trim(hsv.build_model(vehicle_with(paper_vehicle, {"x_cg": 88.0})),
                      hsv.FlightCondition.from_mach_altitude(8.0, 85e3), fix={"T0": 2000.0})
    assert single.delta == pytest.approx(d[0], rel=1e-8)


def test_run_spec_refuses_a_bad_output_before_work(paper_vehicle, tmp_path):
    spec = make_spec(paper_vehicle, mach=[8.0], altitude=[85e3], fix={"T0": 2000.0})
    with pytest.raises(InputError):
        run_spec(spec, output=str(tmp_path / "none" / "e.nc"))


def test_a_missing_sweep_extra_is_one_line_exit_2(monkeypatch, tmp_path, capsys):
    """Without netCDF4 a .nc sweep is refused before any work, naming what to install."""
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "netCDF4" else real(name, *a))
    out = tmp_path / "e.nc"
    assert main(["sweep", "--mach", "8", "--altitude", "85kft", "--fix", "T0=2000R", "--output", str(out)]) == 2
    assert "netCDF4" in capsys.readouterr().err
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_a_too_old_netcdf4_or_xarray_is_refused_naming_the_version_needed(monkeypatch, tmp_path, capsys):
    """netCDF4 < 1.7 has no complex values (auto_complex), xarray < 2025.10.1 cannot pass them:
    refused before any work, naming the version found and the one needed."""
    real = dataset._version
    for module, old in (("netCDF4", "1.6.5"), ("xarray", "2025.9.0")):
        monkeypatch.setattr(dataset, "_version", lambda m, module=module, old=old: old if m == module else real(m))
        out = tmp_path / "e.nc"
        assert main(["sweep", "--mach", "8", "--altitude", "85kft", "--fix", "T0=2000R", "--output", str(out)]) == 2
        err = capsys.readouterr().err
        assert f"{module} {old} (>= " in err and len(err.strip().splitlines()) == 1, err
        assert list(tmp_path.iterdir()) == []


# -- mode frequencies: the classification of hsv_casadi.analysis.modes ------------------------------

def test_the_sweeps_mode_frequencies_are_those_of_the_mode_classification(paper_vehicle, atm_model):
    """At 20 sampled converged points, each mode variable is the frequency and damping of its
    class's pair in classify_modes(linearize(trim)) (the `modes` command's), the short period
    included where its pair is real (there sqrt(|s1 s2|), damping NaN for opposite signs)."""
    ds = hsv.sweep(paper_vehicle, mach=np.arange(6.0, 12.01, 0.5), altitude=np.arange(70e3, 100e3 + 1, 5e3),
                   fix={"T0": 2000.0}, workers=1, diagnosis="quick")
    converged = np.argwhere(ds.status.values == "converged")
    assert len(converged) >= 20
    sample = converged[np.random.default_rng(7).choice(len(converged), 20, replace=False)]
    real_pitch_pairs = 0
    for i, j in sample:
        point = ds.isel(mach=i, altitude=j)
        condition = hsv.FlightCondition.from_mach_altitude(float(point.mach), float(point.altitude))
        classification = classify_modes(hsv.linearize(atm_model, hsv.trim(atm_model, condition, fix={"T0": 2000.0})))
        for name, kind in (("short_period", "pitch"), ("elastic", "elastic"), ("phugoid", "height")):
            pair = next(m for m in classification.modes if m.kind == kind and len(m.eigenvalues) == 2)
            assert float(point[f"{name}_frequency"]) == pytest.approx(pair.frequency, rel=1e-8), (name, i, j)
            zeta = float(point[f"{name}_damping"])
            if pair.damping_ratio is None:
                assert math.isnan(zeta), (name, i, j)
            else:
                assert zeta == pytest.approx(pair.damping_ratio, rel=1e-7, abs=1e-10), (name, i, j)
        real_pitch_pairs += classification.mode("pitch").is_real_pair
        assert math.isfinite(float(point.short_period_frequency))
    assert real_pitch_pairs > 0  # the case the magnitude-sorted grouping reported as NaN


def test_progress_of_a_resumed_run_rates_only_what_it_computes(monkeypatch):
    """Off a terminal: the runs loaded from checkpoints count as done, but the rate and the time
    left come from the runs this invocation computes (a resumed run said '1 runs/s, ETA 881 s'
    for a job of 10 s a run)."""
    import io

    clock = [100.0]
    monkeypatch.setattr(runner.time, "perf_counter", lambda: clock[0])
    stream = io.StringIO()
    progress = runner.LogProgress(100, every=0.0, stream=stream, command="montecarlo", unit="runs")
    progress.resumed(60)
    clock[0] += 10.0
    progress(4)
    assert stream.getvalue().strip() == "hsv-casadi montecarlo: 64/100 runs, 0.4 runs/s, ETA 90 s"


def test_progress_bar_of_a_resumed_run_rates_only_what_it_computes():
    """On a terminal (tqdm): 60 runs resumed, then 4 computed in 0.3 s or more: the bar says at
    most 4 / 0.3 runs/s, not 64 / 0.3."""
    import io
    import re
    import time

    pytest.importorskip("tqdm")

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    stream = Terminal()
    progress = runner.LogProgress(100, stream=stream, command="montecarlo", unit="runs")
    progress.resumed(60)
    time.sleep(0.3)
    progress(4)
    progress.close()
    rates = [float(r) for r in re.findall(r"([\d.]+)runs/s", stream.getvalue())]
    assert rates and max(rates) <= 4 / 0.3 + 1e-9, stream.getvalue()[-300:]
    assert "64/100" in stream.getvalue()
