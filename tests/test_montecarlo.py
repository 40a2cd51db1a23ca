"""Monte Carlo: reproducible draws, the same file whatever the workers, chunks or interruptions,
failures reported as the plant's own simulation reports them, and bad input in one line.

The runs fly a 1.2-s climb step (60 samples) with the fixed-trim linear MPC: the properties
tested do not depend on the maneuver's length.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from cli_run import invoke

import hsv_casadi.montecarlo.run as mc_run
from hsv_casadi.errors import InputError, Interrupted
from hsv_casadi.maneuver import step_maneuver
from hsv_casadi.model import build_model
from hsv_casadi.montecarlo import (
    MonteCarloSpec,
    Uncertain,
    make_spec,
    montecarlo,
    parse_uncertain,
    run_spec,
    summary,
    wilson,
)
from hsv_casadi.parameters import vehicle_with
from hsv_casadi.simulate import simulate
from hsv_casadi.simulate.controllers import build_controller
from hsv_casadi.simulate.metrics import run_metrics
from hsv_casadi.simulate.run import start_trim
from hsv_casadi.sweep.dataset import NETCDF

UNCERTAIN = ["k_aero=0.9:1.1", "k_thrust=0.9:1.1", "Iyy=+-10%", "omega=+-5%"]
FIGURES = ("altitude_error_ft", "speed_error_ft_per_s", "smallest_margin_value", "violation_time_s")


@pytest.fixture(scope="module")
def short():
    return step_maneuver(8.0, altitude=85_000.0, altitude_change=30.0, duration=1.2, start=0.2)


@pytest.fixture(scope="module")
def reference(short):
    """4 runs in this process, one chunk each."""
    return montecarlo(short, "mpc", UNCERTAIN, runs=4, seed=3, workers=1, chunk=1)


@pytest.fixture(scope="module")
def kept(short):
    """The runs of ``reference`` with their histories."""
    return montecarlo(short, "mpc", UNCERTAIN, runs=4, seed=3, workers=1, chunk=1, keep_histories=True)


def differences(a, b) -> list[str]:
    """The variables in which two Monte Carlo results differ (NaN equal to NaN), bit for bit; the
    kept histories too (all but the step's wall time)."""
    histories = [n for n in a.data_vars if n.startswith("history_") and n != "history_step_time"]
    out = [name for name in (*FIGURES, "k_aero", "Iyy", *histories)
           if name not in b or not np.array_equal(a[name].values, b[name].values, equal_nan=True)]
    return out + [name for name in ("status", "smallest_margin", "failed")
                  if list(a[name].values.astype(str)) != list(b[name].values.astype(str))]


# --- the draws ------------------------------------------------------------------------------------

def test_draws_are_the_seeds_and_inside_their_ranges(paper_vehicle, short):
    def spec(**kw):
        return make_spec(short, "mpc", UNCERTAIN, case=paper_vehicle, **kw)

    a, b = spec(runs=50, seed=7).draws(), spec(runs=50, seed=7).draws()
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, spec(runs=50, seed=8).draws())
    np.testing.assert_array_equal(spec(runs=20, seed=7).draws(), a[:20])  # a longer run extends a shorter one
    lo = np.array([0.9, 0.9, 0.9 * paper_vehicle.mass.Iyy, 0.95 * paper_vehicle.elastic.omega])
    hi = np.array([1.1, 1.1, 1.1 * paper_vehicle.mass.Iyy, 1.05 * paper_vehicle.elastic.omega])
    for dist in ("uniform", "normal", "lhs"):
        d = spec(runs=60, seed=1, distribution=dist).draws()
        assert np.all(d >= lo) and np.all(d <= hi), dist
    lhs = (spec(runs=60, seed=1, distribution="lhs").draws() - lo) / (hi - lo)
    for j in range(4):  # one draw in each of the 60 strata of every parameter
        assert sorted(np.floor(lhs[:, j] * 60).astype(int)) == list(range(60))
    normal = (spec(runs=2000, seed=1, distribution="normal").draws() - lo) / (hi - lo)
    assert np.all(np.abs(normal.mean(axis=0) - 0.5) < 0.02) and np.all(np.abs(normal.std(axis=0) - 0.22) < 0.03)


def test_uncertain_ranges_are_parsed_and_checked(paper_vehicle):
    assert parse_uncertain("k_aero=0.9:1.1", paper_vehicle) == Uncertain("k_aero", 0.9, 1.1)
    u = parse_uncertain("Iyy=+-10%", paper_vehicle)
    assert (u.low, u.high) == pytest.approx((0.9 * paper_vehicle.mass.Iyy, 1.1 * paper_vehicle.mass.Iyy))
    x = parse_uncertain("x_cg=90ft:100ft", paper_vehicle)
    assert (x.low, x.high, x.unit) == (90.0, 100.0, "ft")
    for text, match in (("k_aero=1.1:0.9", "is empty"), ("k_aero=1:1", "is empty"), ("mach=1:2", "unknown"),
                        ("k_aero", "expected NAME=LOW:HIGH"), ("Iyy=+-150%", r"in \(0, 100\)"),
                        ("k_aero=-1:1", "above 0"), ("k_aero=0.9:nan", "finite"), ("k_aero=a:b", "not a number"),
                        ("zeta=-0.1:0.1", "below 0")):
        with pytest.raises(InputError, match=match):
            parse_uncertain(text, paper_vehicle)


def test_a_specification_refuses_what_it_cannot_run(paper_vehicle, short):
    ok = (Uncertain("k_aero", 0.9, 1.1),)
    for kw, match in (({"runs": 0}, "runs"), ({"runs": -5}, "runs"), ({"seed": -1}, "seed"),
                      ({"distribution": "cauchy"}, "distribution"), ({"chunk": 0}, "chunk")):
        with pytest.raises(InputError, match=match):
            MonteCarloSpec(short, "mpc", paper_vehicle, ok, **{"runs": 3, **kw})
    with pytest.raises(InputError, match="controller 'pid'"):
        MonteCarloSpec(short, "pid", paper_vehicle, ok, 3)
    with pytest.raises(InputError, match="given twice"):
        MonteCarloSpec(short, "mpc", paper_vehicle, ok * 2, 3)
    with pytest.raises(InputError, match="no uncertain"):
        MonteCarloSpec(short, "mpc", paper_vehicle, (), 3)
    # a vehicle parameter's range stays where a case file may put it, at both ends
    for item, words in ((Uncertain("mass", 0.5, 600.0), "mass: the range [0.5, 600] leaves the vehicle's limits: 0.5"),
                        (Uncertain("x_cg", 2.0, 95.0), "at 2 the case's geometry.z_cg = 11.25 ft is outside")):
        with pytest.raises(InputError, match=re.escape(words)):
            MonteCarloSpec(short, "mpc", paper_vehicle, (item,), 3)


def test_wilson_interval():
    assert wilson(0, 10)[0] == 0.0 and wilson(10, 10)[1] == 1.0
    lo, hi = wilson(50, 100)
    assert lo == pytest.approx(0.4038, abs=1e-4) and hi == pytest.approx(0.5962, abs=1e-4)


# --- the runs -------------------------------------------------------------------------------------

def test_each_run_is_the_plants_own_simulation(reference, short, paper_vehicle):
    """A run's record is what simulate() of that plant (its force scales, Iyy and omega in p)
    reports, to the last bit; and that plant flies as the vehicle rebuilt with that Iyy and
    omega does (its own graph, on the VM)."""
    spec = make_spec(short, "mpc", UNCERTAIN, runs=4, seed=3, case=paper_vehicle, chunk=1)
    model = build_model(paper_vehicle)
    tp = start_trim(model, short)
    ctrl = build_controller("mpc", model, tp, dt=short.dt)
    k = 2
    drawn = dict(zip(spec.names, spec.draws()[k], strict=True))
    ds = simulate(model, ctrl, short, params=drawn, trim_point=tp)
    h_err = float(np.nanmax(np.abs(ds.h.values - ds.h_ref.values)))
    assert reference.altitude_error_ft.values[k] == h_err
    assert reference.guarded_fraction.values[k] == run_metrics(ds, short.settle_time)["guarded_fraction"]
    assert reference.Iyy.values[k] == drawn["Iyy"]
    plant = build_model(vehicle_with(paper_vehicle, {n: drawn[n] for n in ("Iyy", "omega")}))
    rebuilt = simulate(model, ctrl, short, params={n: drawn[n] for n in ("k_aero", "k_thrust")}, trim_point=tp,
                       plant_model=plant)
    for name in ("h", "V", "alpha", "eta", "T0"):
        np.testing.assert_allclose(rebuilt[name].values, ds[name].values, rtol=1e-9, atol=1e-9, err_msg=name)
    # the plant's vehicle matters: the same run with the nominal Iyy and omega differs
    nominal = simulate(model, ctrl, short, params={n: drawn[n] for n in ("k_aero", "k_thrust")}, trim_point=tp)
    assert float(np.nanmax(np.abs(nominal.h.values - nominal.h_ref.values))) != h_err


def test_the_same_file_whatever_the_workers_and_chunks(reference, short):
    assert differences(reference, montecarlo(short, "mpc", UNCERTAIN, runs=4, seed=3, workers=2, chunk=3)) == []


def test_differences_sees_a_difference(reference):
    other = reference.copy(deep=True)
    other["k_aero"].values[1] *= 1 + 1e-15
    other["status"].values[0] = "fail" if other["status"].values[0] == "pass" else "pass"
    assert differences(reference, reference.copy(deep=True)) == []
    assert differences(reference, other) == ["k_aero", "status"]


@pytest.mark.parametrize("histories", [False, True])
def test_an_interrupted_run_resumes_to_the_uninterrupted_file(reference, kept, short, tmp_path, monkeypatch,
                                                               histories):
    out = tmp_path / "mc.nc"
    expected = kept if histories else reference
    real = mc_run.run_chunk
    calls = []

    def second_interrupts(spec, start, stop):
        calls.append(start)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(spec, start, stop)

    monkeypatch.setattr(mc_run, "run_chunk", second_interrupts)
    with pytest.raises(Interrupted, match=r"1 of 4 runs written to .*mc\.nc.*rerun the same command"):
        montecarlo(short, "mpc", UNCERTAIN, runs=4, seed=3, workers=1, chunk=1, output=out,
                   keep_histories=histories)
    import xarray as xr

    with xr.open_dataset(out, **NETCDF) as partial:
        assert partial.attrs["complete"] == "no"
        assert list(partial.status.values).count("not-computed") == 3
        if histories:  # the finished run's history is in the partial file, the others NaN
            assert np.isfinite(partial.history_h.values[0]).all() and np.isnan(partial.history_h.values[1:]).all()
    calls.clear()

    def counted(spec, start, stop):
        calls.append(start)
        return real(spec, start, stop)

    monkeypatch.setattr(mc_run, "run_chunk", counted)
    ds = montecarlo(short, "mpc", UNCERTAIN, runs=4, seed=3, workers=1, chunk=1, output=out,
                    keep_histories=histories)
    assert sorted(calls) == [1, 2, 3]  # the first chunk came from its checkpoint
    assert ds.attrs["complete"] == "yes"
    assert differences(expected, ds) == []
    with xr.open_dataset(out, **NETCDF) as final:
        assert differences(expected, final) == []
    assert not any(p.name.endswith(".sweep") for p in tmp_path.iterdir())  # the checkpoints are removed


def test_kept_histories_are_each_runs_own_history(reference, kept, short):
    """With keep_histories every run's time history is in the result over (run, time): that run's
    own simulate() history, bit for bit, whatever the workers and chunks; the figures are those
    of a run without; a run not computed is NaN throughout."""
    ds = montecarlo(short, "mpc", UNCERTAIN, runs=4, seed=3, workers=2, chunk=3, keep_histories=True)
    assert differences(kept, ds) == [] and differences(reference, ds) == [] and "time" not in reference.dims
    assert ds.sizes["time"] == short.samples + 1 and ds.attrs["key"] != reference.attrs["key"]
    np.testing.assert_array_equal(ds.time.values, short.times())
    spec = make_spec(short, "mpc", UNCERTAIN, runs=4, seed=3)
    model = build_model(spec.vehicle)
    tp = start_trim(model, short)
    ctrl = build_controller("mpc", model, tp, dt=short.dt)
    k = 1
    own = simulate(model, ctrl, short, params=dict(zip(spec.names, spec.draws()[k], strict=True)), trim_point=tp)
    kept = [n for n in ds.data_vars if n.startswith("history_")]
    assert {"history_h", "history_T0", "history_V", "history_h_ref", "history_margin_combustor_unchoked",
            "history_step_time"} <= set(kept)
    for name in kept:
        series = name.removeprefix("history_")
        assert ds[name].dims == ("run", "time") and ds[name].attrs["units"] == own[series].attrs["units"], name
        if series != "step_time":  # a wall time, not a result
            np.testing.assert_array_equal(ds[name].values[k], own[series].values, err_msg=name)
    from hsv_casadi.montecarlo.chunk import run_chunk
    from hsv_casadi.montecarlo.result import build, merge

    histories = make_spec(short, "mpc", UNCERTAIN, runs=4, seed=3, chunk=1, keep_histories=True)
    partial = build(histories, merge(histories, {2: run_chunk(histories, 2, 3)}), complete=False)
    assert np.isnan(partial.history_h.values[[0, 1, 3]]).all() and np.isfinite(partial.history_h.values[2]).all()


def test_histories_are_not_written_to_a_csv(cli, tmp_path, short):
    with pytest.raises(InputError, match=r"keep_histories keeps the histories over \(run, time\), which a CSV"):
        montecarlo(short, "mpc", UNCERTAIN, runs=2, keep_histories=True, output=tmp_path / "mc.csv")
    run = cli("montecarlo", "--maneuver", "climb_and_accelerate", "--controller", "mpc", "--uncertain",
              "k_aero=0.9:1.1", "--keep-histories", "--output", str(tmp_path / "mc.csv"))
    assert run.code == 2 and len(run.err.strip().splitlines()) == 1, run.err
    assert "--output" in run.err and "--keep-histories keeps" in run.err, run.err
    assert not list(tmp_path.iterdir())


def test_dask_equals_local(reference, short):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        ds = montecarlo(short, "mpc", UNCERTAIN, runs=4, seed=3, chunk=2, scheduler=cluster.scheduler_address)
    assert differences(reference, ds) == []


def test_a_host_port_scheduler_is_probed_as_tcp(short, monkeypatch):
    """The API takes HOST:PORT as the command does (tcp:// added), so a closed port is refused
    naming it, not handed to Dask unprobed."""
    import socket

    pytest.importorskip("distributed")
    from hsv_casadi.sweep import runner

    monkeypatch.setattr(runner, "PROBE_SECONDS", 0.3)  # the refused port's retries: 2 s by default
    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    with pytest.raises(InputError, match=f"nothing listens on port {port} of 127.0.0.1"):
        montecarlo(short, "mpc", UNCERTAIN, runs=2, seed=3, scheduler=f"127.0.0.1:{port}")


KICKED = step_maneuver(8.0, altitude=85_000.0, duration=3.0, perturbation={"alpha": np.radians(2.0)})


@pytest.fixture(scope="module")
def failing():
    """No controller (the trim's inputs held) after a 2-deg alpha kick: 3 runs, all failing."""
    return montecarlo(KICKED, "none", ["k_aero=0.95:1.05", "k_thrust=0.9:1.1"], runs=3, seed=1, workers=1, chunk=3)


def test_a_bad_controller_fails_with_the_margin_and_time_of_its_violation(paper_vehicle, failing):
    """Holding the trim's inputs after a 2-deg alpha kick lets the unstable short period diverge:
    every run fails, and each record names the margin and time simulate() reports."""
    kicked, ds = KICKED, failing
    assert list(ds.status.values) == ["fail"] * 3
    model = build_model(paper_vehicle)
    for k in range(3):
        one = simulate(model, None, kicked, params={"k_aero": float(ds.k_aero.values[k]),
                                                     "k_thrust": float(ds.k_thrust.values[k])})
        assert one.attrs["valid"] == "no"
        assert ds.violation_margin.values[k] == one.attrs["violation_margin"]
        assert ds.violation_time_s.values[k] == one.attrs["violation_time"]
        assert ds.failed.values[k].startswith("valid")
    s = summary(ds)
    assert s["passed"] == 0 and s["success_rate"] == 0.0 and s["worst_runs"][0]["status"] == "fail"


def test_summary_reads_the_runs(reference):
    s = summary(reference)
    assert s["computed"] == 4 and s["runs"] == 4 and 0 <= s["passed"] <= 4
    assert [r["parameter"] for r in s["parameters"]] == ["k_aero", "k_thrust", "Iyy", "omega"]
    assert s["worst_margin"] == pytest.approx(float(np.nanmin(reference.smallest_margin_value.values)))


# --- the command ----------------------------------------------------------------------------------

@pytest.mark.parametrize("argv, match", [
    (["--uncertain", "mach=1:2"], "unknown"),
    (["--uncertain", "k_aero=1.1:0.9"], "is empty"),
    (["--uncertain", "k_aero=0.9:1.1", "--runs", "-3"], "--runs -3"),
    (["--uncertain", "k_aero=0.9:1.1", "--seed", "-1"], "--seed"),
    ([], "--uncertain"),
    (["--uncertain", "k_aero=0.9:1.1", "--search-aim", "criteria"], "only with --search worst"),
    (["--uncertain", "k_aero=0.9:1.1", "--search-budget", "5"], "only with --search worst"),
    (["--uncertain", "k_aero=0.9:1.1", "--search", "worst", "--search-budget", "0"], "--search-budget 0"),
    (["--uncertain", "k_aero=0.9:1.1", "--search", "worst", "--search-aim", "speed"], "--search-aim"),
])
def test_bad_input_is_one_line_and_exit_2(cli, tmp_path, argv, match):
    """Refused before any run: nothing written."""
    base = ["montecarlo", "--maneuver", "climb_and_accelerate", "--controller", "mpc",
            "--output", str(tmp_path / "mc.nc")]
    run = cli(*base, *argv)
    assert run.code == 2, run.err
    lines = [line for line in run.err.splitlines() if line.strip()]
    assert len(lines) == 1 and match in lines[0], run.err
    assert not (tmp_path / "mc.nc").exists()


def test_an_output_it_cannot_write_is_refused_first(cli, tmp_path):
    run = cli("montecarlo", "--maneuver", "climb_and_accelerate", "--controller", "mpc", "--uncertain",
              "k_aero=0.9:1.1", "--output", str(tmp_path / "mc.txt"))
    assert run.code == 2 and "suffix" in run.err and len(run.err.strip().splitlines()) == 1


def test_the_command_writes_the_runs_and_prints_the_summary(cli, tmp_path):
    maneuver = tmp_path / "short.toml"
    maneuver.write_text('[start]\ncase = "chavez_schmidt_1994"\nmach = 8.0\naltitude_ft = 85000.0\n'
                        '[run]\nduration_s = 1.0\ndt_s = 0.02\nsubsteps = 4\n'
                        '[reference.h]\nshape = "smooth"\nfinal_ft = 85020.0\nstart_s = 0.2\nrate_ft_per_s = 80.0\n'
                        'time_constant_s = 0.5\n')
    out = tmp_path / "mc.csv"
    run = cli("montecarlo", "--maneuver", str(maneuver), "--controller", "mpc", "--runs", "3", "--uncertain",
              "k_thrust=0.9:1.1", "--workers", "1", "--output", str(out), "--format", "json")
    assert run.code == 0, run.err
    import json

    payload = json.loads(run.out)
    assert payload["runs"] == payload["computed"] == 3 and payload["output"] == str(out)
    rows = out.read_text().splitlines()
    assert rows[0].startswith("run,") and len(rows) == 2 + 3  # header, units, one row per run
    table = cli("montecarlo", "--maneuver", str(maneuver), "--controller", "mpc", "--runs", "3", "--uncertain",
                "k_thrust=0.9:1.1", "--workers", "1", "--output", str(tmp_path / "again.nc"), "--search", "worst",
                "--search-budget", "2", "--keep-histories")
    assert table.code == 0 and "success rate" in table.out and "worst runs:" in table.out
    assert "worst plant found by its smallest margin" in table.out and "k_thrust = " in table.out
    import xarray as xr

    with xr.open_dataset(tmp_path / "again.nc", **NETCDF) as ds:
        found = json.loads(ds.attrs["worst_case"])
        assert found["plant"]["k_thrust"] > 0 and found["aim"] == "margin"
        assert found["closest_criterion"] is None  # a 1-s run measures no late error
        assert ds.history_h.dims == ("run", "time") and ds.history_h.shape == (3, 51)
        assert np.isfinite(ds.history_margin_combustor_unchoked.values).all()


def test_the_worst_case_search_starts_from_the_worst_draw_and_finds_no_better(reference, short, paper_vehicle):
    """The search flies at most its budget, stays in the box, and its worst plant is at least as
    bad as the Monte Carlo's worst run (it starts there)."""
    from hsv_casadi.montecarlo import worst_case
    from hsv_casadi.montecarlo.search import badness

    spec = make_spec(short, "mpc", UNCERTAIN, runs=4, seed=3, case=paper_vehicle, chunk=1)
    found = worst_case(spec, reference, budget=5)
    assert 1 <= found["runs"] <= 6  # Nelder-Mead may finish the iteration it is in
    for u in spec.uncertain:
        assert u.low <= found["plant"][u.name] <= u.high
    mc_worst = min(badness({"valid": not f.startswith("valid"), "smallest_margin_value": m, "violation_time_s": t},
                           short.duration)
                   for f, m, t in zip(reference.failed.values, reference.smallest_margin_value.values,
                                      reference.violation_time_s.values, strict=True))
    assert found["badness"] <= mc_worst + 1e-12
    assert isinstance(found["survives"], bool)
    with pytest.raises(InputError, match="budget"):
        worst_case(spec, reference, budget=0)


def test_the_search_ranks_plants_the_guard_holds_at_its_cushion_by_how_long_it_acts():
    """Valid runs whose margin the input guard held at its cushion tie on the margin: the one on
    which it acted on more samples is the worse, within one cushion; a failed run stays below
    every valid one; a run without the fraction is scored by its margin."""
    from hsv_casadi.montecarlo.search import badness
    from hsv_casadi.mpc.tracking import GUARD_CUSHION

    def run(fraction=None, valid=True, t=float("nan")):
        m = {"valid": valid, "smallest_margin_value": GUARD_CUSHION, "violation_time_s": t}
        return m if fraction is None else {**m, "guarded_fraction": fraction}

    assert badness(run(0.4), 300.0) < badness(run(0.1), 300.0) < badness(run(0.0), 300.0) == GUARD_CUSHION
    assert badness(run(1.0), 300.0) == pytest.approx(0.0) and badness(run(), 300.0) == GUARD_CUSHION
    assert badness(run(valid=False, t=299.0), 300.0) < -1.0 < badness(run(1.0), 300.0)


def test_the_criteria_aim_ranks_valid_runs_by_the_criterion_closest_to_its_limit():
    """Aimed at the criteria, a valid run scores 1 - error / limit of its criterion nearest the
    limit (the late speed error at 0.49 of 0.5 ft/s: 0.02), whatever its margin; a missed
    criterion is negative, down to -1; an error not measured counts as missed; a run that left the
    valid region stays below every valid one."""
    from hsv_casadi.montecarlo.search import badness, closest_criterion

    def run(late_speed=0.1, altitude=10.0, valid=True, t=float("nan"), margin=0.3):
        return {"valid": valid, "smallest_margin_value": margin, "violation_time_s": t,
                "altitude_error_ft": altitude, "speed_error_ft_per_s": 1.0, "late_altitude_error_ft": 1.0,
                "late_speed_error_ft_per_s": late_speed}

    assert closest_criterion(run(0.49)) == ("late_speed_error_ft_per_s", pytest.approx(0.02))
    assert closest_criterion(run(0.1, altitude=45.0)) == ("altitude_error_ft", pytest.approx(0.1))
    assert badness(run(0.49), 300.0, "criteria") == pytest.approx(0.02)
    assert badness(run(0.49, margin=0.01), 300.0, "criteria") == pytest.approx(0.02)  # the margin plays no part
    assert badness(run(0.49), 300.0) == 0.3  # aimed at the margin, the margin alone
    assert badness(run(0.6), 300.0, "criteria") == pytest.approx(-0.2)
    assert badness(run(5.0), 300.0, "criteria") == badness(run(float("nan")), 300.0, "criteria") == -1.0
    assert badness(run(valid=False, t=299.0), 300.0, "criteria") < -1.0
    with pytest.raises(InputError, match="aim"):
        badness(run(), 300.0, "speed")


def test_the_search_aimed_at_the_criteria_starts_from_the_run_closest_to_missing_one(paper_vehicle):
    """The search aimed at the criteria seeds from the Monte Carlo's run with the least criteria
    headroom and reports a plant at least as close to missing one, with the criterion it is
    closest on. A 25.5-s step (its late errors measured from 24.6 s), so that every criterion is."""
    from hsv_casadi.montecarlo import worst_case
    from hsv_casadi.montecarlo.search import badness
    from hsv_casadi.simulate.metrics import CRITERIA

    long = step_maneuver(8.0, altitude=85_000.0, altitude_change=30.0, duration=25.5, start=0.2)
    spec = make_spec(long, "mpc", UNCERTAIN, runs=3, seed=3, case=paper_vehicle, chunk=1)
    ds = run_spec(spec, workers=1)
    assert np.isfinite(ds.late_speed_error_ft_per_s.values).all()
    found = worst_case(spec, ds, budget=3, aim="criteria")
    scores = [badness({"valid": not str(ds.failed.values[i]).startswith("valid"),
                       **{k: float(ds[k].values[i]) for k in ("violation_time_s", *CRITERIA)}},
                      long.duration, "criteria") for i in range(3)]
    assert -1.0 < min(scores) < 1.0  # measured, not the floor of an error not measured
    assert found["aim"] == "criteria" and found["badness"] <= min(scores) + 1e-12
    assert found["closest_criterion"] in CRITERIA and found["valid"]
    assert found["criterion_headroom"] == pytest.approx(
        1.0 - found["criterion_value"] / CRITERIA[found["closest_criterion"]])
    assert found["badness"] == pytest.approx(max(-1.0, found["criterion_headroom"]))


def test_the_criteria_aimed_search_seeds_from_the_least_headroom_and_descends_it(monkeypatch, paper_vehicle):
    """On a synthetic plant whose late speed error grows as k_thrust falls (every margin 0.3 but
    the first run's, 0.01): aimed at the criteria, the search flies the Monte Carlo's run with the
    least headroom first (not the one with the smallest margin) and ends at a plant with less."""
    import xarray as xr

    import hsv_casadi.montecarlo.search as search

    long = step_maneuver(8.0, altitude=85_000.0, altitude_change=30.0, duration=25.5, start=0.2)
    spec = make_spec(long, "mpc", ["k_aero=0.9:1.1", "k_thrust=0.9:1.1"], runs=4, seed=3, case=paper_vehicle)

    def late_speed(k_thrust):
        return 0.3 + 0.25 * (1.1 - k_thrust) / 0.2

    def metrics(k_thrust, margin=0.3):
        return {"valid": True, "status": "pass", "failed": "", "smallest_margin": "combustor_unchoked",
                "smallest_margin_value": margin, "violation_margin": "", "violation_time_s": float("nan"),
                "altitude_error_ft": 10.0, "speed_error_ft_per_s": 1.0, "late_altitude_error_ft": 1.0,
                "late_speed_error_ft_per_s": late_speed(k_thrust), "guarded_fraction": 0.0}

    k_thrust = np.array([1.05, 0.97, 1.08, 1.02])  # run 0 the smallest margin, run 1 the least headroom
    rows = [metrics(k, 0.01 if i == 0 else 0.3) for i, k in enumerate(k_thrust)]
    ds = xr.Dataset({"k_aero": ("run", np.full(4, 1.0)), "k_thrust": ("run", k_thrust),
                     "status": ("run", np.array(["pass"] * 4)), "failed": ("run", np.array([""] * 4)),
                     **{k: ("run", np.array([r[k] for r in rows])) for k in
                        ("smallest_margin_value", "violation_time_s", "altitude_error_ft", "speed_error_ft_per_s",
                         "late_altitude_error_ft", "late_speed_error_ft_per_s")}})
    flown = []

    def fly(spec, values):
        flown.append(np.array(values))
        return metrics(float(values[1]))

    monkeypatch.setattr(search, "fly", fly)
    found = search.worst_case(spec, ds, budget=12, aim="criteria")
    np.testing.assert_allclose(flown[0], [1.0, 0.97])
    assert found["plant"]["k_thrust"] < 0.97 and found["closest_criterion"] == "late_speed_error_ft_per_s"
    assert found["badness"] == pytest.approx(1.0 - late_speed(found["plant"]["k_thrust"]) / 0.5)
    flown.clear()
    search.worst_case(spec, ds, budget=1)  # aimed at the margin, the first run is the one to fly
    np.testing.assert_allclose(flown[0], [1.0, 1.05])


def test_a_criteria_aimed_search_refuses_a_maneuver_too_short_for_late_errors(cli, tmp_path, short, paper_vehicle):
    """A run shorter than its references' settling plus 20 s measures no late error: every valid
    plant would tie at the floor, so the search is refused there (the API and the command, before
    any run)."""
    from hsv_casadi.montecarlo import worst_case

    spec = make_spec(short, "mpc", UNCERTAIN, runs=2, seed=3, case=paper_vehicle)
    with pytest.raises(InputError, match=r"late tracking errors are measured from 24\.6 s"):
        worst_case(spec, None, budget=2, aim="criteria")
    maneuver = tmp_path / "short.toml"
    maneuver.write_text('[start]\ncase = "chavez_schmidt_1994"\nmach = 8.0\naltitude_ft = 85000.0\n'
                        '[run]\nduration_s = 1.0\ndt_s = 0.02\nsubsteps = 4\n')
    out = tmp_path / "mc.nc"
    run = cli("montecarlo", "--maneuver", str(maneuver), "--controller", "mpc", "--runs", "2", "--uncertain",
              "k_thrust=0.9:1.1", "--workers", "1", "--output", str(out), "--search", "worst", "--search-aim",
              "criteria")
    assert run.code == 2 and "--search-aim criteria" in run.err and len(run.err.strip().splitlines()) == 1, run.err
    assert not out.exists()


def test_a_checkpoint_from_before_the_guarded_fraction_still_merges(monkeypatch, short, paper_vehicle):
    """Checkpoints written before the file kept ``guarded_fraction`` still merge: their runs keep
    every other figure, the fraction NaN; and the search seeds from the file's fractions, a run
    the guard held longer first among runs tied at the cushion."""
    import hsv_casadi.montecarlo.search as search
    from hsv_casadi.montecarlo.chunk import FIGURES, TEXT
    from hsv_casadi.montecarlo.result import build, merge

    spec = make_spec(short, "mpc", ["k_thrust=0.9:1.1"], runs=3, seed=3, case=paper_vehicle)

    def chunk(i, fraction=None):
        r = {"index": np.array([i]), **{f: np.array([0.5]) for f in FIGURES}, **{t: np.array([""]) for t in TEXT}}
        r["status"], r["smallest_margin_value"] = np.array(["pass"]), np.array([0.01])
        if fraction is None:
            del r["guarded_fraction"]
        else:
            r["guarded_fraction"] = np.array([fraction])
        return r

    ds = build(spec, merge(spec, {0: chunk(0), 1: chunk(1, 0.02), 2: chunk(2, 0.3)}))
    assert np.isnan(ds.guarded_fraction.values[0]) and list(ds.guarded_fraction.values[1:]) == [0.02, 0.3]
    assert list(ds.altitude_error_ft.values) == [0.5] * 3 and ds.guarded_fraction.attrs["units"] == "1"
    flown = []

    def fly(spec, values):
        flown.append(float(values[0]))
        return {"valid": True, "status": "pass", "failed": "", "smallest_margin": "combustor_unchoked",
                "smallest_margin_value": 0.3, "violation_margin": "", "violation_time_s": float("nan"),
                **{k: 0.0 for k in ("altitude_error_ft", "speed_error_ft_per_s", "late_altitude_error_ft",
                                    "late_speed_error_ft_per_s", "guarded_fraction")}}

    monkeypatch.setattr(search, "fly", fly)
    search.worst_case(spec, ds, budget=1)
    assert flown[0] == pytest.approx(float(ds.k_thrust.values[2]))


def test_the_guarded_fraction_counts_the_samples_the_guard_moved(short):
    """run_metrics' guarded_fraction is the share of the controller's samples whose status says
    "guarded" (the last sample, held, and those after a stop not counted)."""
    import xarray as xr

    from hsv_casadi.simulate.metrics import run_metrics

    status = np.array(["ok", "ok; guarded: combustor_unchoked", "ok", "ok; guarded: diffuser_started", "held",
                       "not-simulated"])
    n = status.size
    ds = xr.Dataset({"h": ("time", np.zeros(n)), "h_ref": ("time", np.zeros(n)), "V": ("time", np.zeros(n)),
                     "V_ref": ("time", np.zeros(n)), "step_time": ("time", np.full(n, 1e-3)),
                     "status": ("time", status)}, coords={"time": 0.02 * np.arange(n)},
                    attrs={"valid": "yes", "wall_time": 0.1})
    assert run_metrics(ds, short.settle_time)["guarded_fraction"] == 0.5


def test_a_killed_monte_carlo_resumes_to_the_uninterrupted_file(tmp_path, monkeypatch):
    """SIGKILL of the command after its first checkpoint; the same command again finishes from the
    checkpoints, and its file holds the uninterrupted runs, bit for bit."""
    import os
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    import xarray as xr

    root = Path(__file__).resolve().parents[1]
    maneuver = tmp_path / "short.toml"
    maneuver.write_text('[start]\ncase = "chavez_schmidt_1994"\nmach = 8.0\naltitude_ft = 85000.0\n'
                        '[run]\nduration_s = 1.2\ndt_s = 0.02\nsubsteps = 4\n'
                        '[reference.h]\nshape = "smooth"\nfinal_ft = 85030.0\nstart_s = 0.2\nrate_ft_per_s = 80.0\n'
                        'time_constant_s = 13.0\n')
    out = tmp_path / "mc.nc"
    cmd = [sys.executable, "-m", "hsv_casadi", "montecarlo", "--maneuver", str(maneuver), "--controller", "mpc",
           "--runs", "6", "--chunk", "1", "--workers", "1", "--seed", "3", "--output", str(out),
           *(a for u in UNCERTAIN for a in ("--uncertain", u))]
    env = {**os.environ, "PYTHONPATH": str(root)}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if list(tmp_path.glob(".mc.*.sweep/chunk_*.npz")):
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the Monte Carlo finished before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not out.exists()
    kept = len(list(tmp_path.glob(".mc.*.sweep/chunk_*.npz")))
    assert 1 <= kept < 6
    # the same command again, in this process (what resumes is on disk): only the runs the
    # checkpoints do not hold are flown
    real, computed = mc_run.run_chunk, []

    def counted(spec, start, stop):
        computed.append(start)
        return real(spec, start, stop)

    monkeypatch.setattr(mc_run, "run_chunk", counted)
    done = invoke(*cmd[3:])
    assert done.code == 0, done.err
    assert f"resumed from {kept} checkpointed chunks" in done.out
    assert len(computed) == 6 - kept
    uninterrupted = montecarlo(load_short(maneuver), "mpc", UNCERTAIN, runs=6, seed=3, workers=1, chunk=1)
    with xr.open_dataset(out, **NETCDF) as resumed:
        assert differences(uninterrupted, resumed) == []


def load_short(path):
    from hsv_casadi.maneuver import load_maneuver

    return load_maneuver(str(path))


@pytest.mark.parametrize("what", ["success", "margin", "error"])
def test_plot_draws_the_runs(cli, tmp_path, failing, reference, what):
    pytest.importorskip("matplotlib")
    from hsv_casadi.sweep import dataset

    for name, ds in (("failing", failing), ("passing", reference)):
        src = dataset.write(ds, tmp_path / f"{name}.nc")
        out = tmp_path / f"{name}_{what}.png"
        run = cli("plot", str(src), "--what", what, "--output", str(out))
        assert run.code == 0, run.err
        assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_refuses_parameters_that_were_not_drawn(cli, tmp_path, failing):
    pytest.importorskip("matplotlib")
    from hsv_casadi.sweep import dataset

    src = dataset.write(failing, tmp_path / "mc.nc")
    for value, match in (("k_aero,mach", "'mach' is not a drawn parameter"), ("k_aero", "two drawn parameters")):
        run = cli("plot", str(src), "--parameters", value, "--output", str(tmp_path / "x.png"))
        assert run.code == 2 and match in run.err and len(run.err.strip().splitlines()) == 1, run.err
