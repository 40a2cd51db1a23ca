"""The ``montecarlo`` command (its options: :mod:`hsv_casadi.cli.arguments`)."""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from hsv_casadi.cli.options import load_vehicle
from hsv_casadi.errors import InputError
from hsv_casadi.maneuver import load_maneuver
from hsv_casadi.montecarlo import make_spec, run_spec, summary, worst_case
from hsv_casadi.montecarlo.run import check_history_output
from hsv_casadi.montecarlo.search import DEFAULT_BUDGET, check_aim
from hsv_casadi.output import Report, format_table
from hsv_casadi.sweep import check_scheduler, dataset, runner
from hsv_casadi.sweep.store import CheckpointStore


def _fmt(v: Any, fmt: str = "{:.4g}") -> str:
    return "-" if v is None else fmt.format(v)


def cmd_montecarlo(args: argparse.Namespace) -> tuple[Report, int]:
    if not args.uncertain:
        raise InputError("--uncertain: give at least one drawn parameter (e.g. --uncertain k_aero=0.9:1.1)")
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: at least 1")
    if args.runs < 1:
        raise InputError(f"--runs {args.runs}: at least 1")
    if args.chunk < 1:
        raise InputError(f"--chunk {args.chunk}: at least 1")
    if args.seed < 0:
        raise InputError(f"--seed {args.seed}: a whole number >= 0")
    for flag, value in (("--search-aim", args.search_aim), ("--search-budget", args.search_budget)):
        if value is not None and args.search is None:
            raise InputError(f"{flag} {value}: only with --search worst")
    budget = DEFAULT_BUDGET if args.search_budget is None else args.search_budget
    aim = args.search_aim or "margin"
    if budget < 1:
        raise InputError(f"--search-budget {budget}: at least 1")
    scheduler = None if args.scheduler is None else check_scheduler(args.scheduler)
    dataset.require_extra(Path(args.montecarlo_output).suffix.lower())
    dataset.check_output(args.montecarlo_output)
    check_history_output(args.keep_histories, args.montecarlo_output, ("--output", "--keep-histories"))
    maneuver = load_maneuver(args.maneuver)
    if args.search is not None:
        check_aim(maneuver, aim, label=f"--search-aim {aim}")
    vehicle = load_vehicle(maneuver.case if args.case is None else args.case)
    spec = make_spec(maneuver, args.controller, args.uncertain, runs=args.runs, seed=args.seed,
                     distribution=args.distribution, case=vehicle, chunk=args.chunk,
                     keep_histories=args.keep_histories)
    user_stderr = getattr(args, "user_stderr", sys.stderr)
    resumed = len(CheckpointStore.beside(args.montecarlo_output, spec).done())
    progress = runner.LogProgress(spec.runs, stream=user_stderr, command="montecarlo", unit="runs")
    workers = "Dask" if scheduler else f"{args.workers or os.cpu_count() or 1} worker(s)"
    print(f"hsv-casadi montecarlo: {spec.runs} runs of {maneuver.name} ({maneuver.duration:g} s) with "
          f"{args.controller} on {workers}" + (f", {resumed} chunks already done" if resumed else "")
          + "; each worker first builds the model, the trim and the controller", file=user_stderr, flush=True)
    try:
        ds = run_spec(spec, workers=args.workers, scheduler=scheduler, output=args.montecarlo_output,
                      progress=progress,
                      notice=lambda line: print(f"hsv-casadi montecarlo: {line}", file=user_stderr, flush=True))
    finally:
        progress.close()
    found = None
    if args.search == "worst":
        search_progress = runner.LogProgress(budget, stream=user_stderr, command="montecarlo --search",
                                             unit="runs")
        try:
            found = worst_case(spec, ds, budget=budget, aim=aim, progress=search_progress)
        finally:
            search_progress.close()
        ds.attrs["worst_case"] = json.dumps(found)
        dataset.write(ds, args.montecarlo_output)
    s = summary(ds)
    lo, hi = s["success_rate_95"]
    names = list(spec.names)
    lines = [
        f"Monte Carlo of {maneuver.name} with {args.controller}: {spec.runs} plants ({spec.distribution}, seed "
        f"{spec.seed}; " + ", ".join(f"{u.name} {u.low:.6g}..{u.high:.6g}" for u in spec.uncertain) + ")",
        f"passed {s['passed']} of {s['computed']}: success rate {_fmt(s['success_rate'], '{:.1%}')} "
        f"(95 % interval {_fmt(lo, '{:.1%}')} to {_fmt(hi, '{:.1%}')})"
        + (f"; resumed from {resumed} checkpointed chunks" if resumed else ""),
        f"smallest validity margin over every run: {_fmt(s['worst_margin'])} ({s['worst_margin_name']}); "
        f"controller step time median {_fmt((s['step_time_median_s'] or 0) * 1e3, '{:.3g}')} ms, worst "
        f"{_fmt((s['step_time_max_s'] or 0) * 1e3, '{:.3g}')} ms",
        f"written to {args.montecarlo_output}",
        "",
        "worst runs:",
        format_table(["run", *names, "status", "failed", "smallest margin", "value", "|h err| ft", "|V err| ft/s"],
                     [[r["run"], *(f"{r[k]:.6g}" for k in names), r["status"], r["failed"] or "-",
                       r["smallest_margin"], _fmt(r["smallest_margin_value"]), _fmt(r["altitude_error_ft"]),
                       _fmt(r["speed_error_ft_per_s"])] for r in s["worst_runs"]]),
        "",
        "what the failures and the smallest margin go with (Spearman rank correlation; failure rate in the "
        "parameter's lowest and highest thirds):",
        format_table(["parameter", "rho(fail)", "rho(margin)", "fail rate, low third", "high third"],
                     [[r["parameter"], _fmt(r["rho_fail"], "{:+.2f}"), _fmt(r["rho_margin"], "{:+.2f}"),
                       _fmt(r.get("fail_rate_low_third"), "{:.0%}"), _fmt(r.get("fail_rate_high_third"), "{:.0%}")]
                      for r in s["parameters"]]),
    ]
    if found is not None:
        plant = ", ".join(f"{k} = {v:.6g}" for k, v in found["plant"].items())
        aimed = "its smallest margin" if found["aim"] == "margin" else "its tracking criteria"
        lines += ["", f"worst plant found by {aimed} ({found['runs']} runs from {found['started_from']}): {plant}",
                  f"  smallest margin {_fmt(found['smallest_margin_value'])} ({found['smallest_margin']}); "
                  + ("" if found["closest_criterion"] is None else
                     f"closest criterion {found['closest_criterion']} {_fmt(found['criterion_value'])} of "
                     f"{found['criterion_limit']:g} (headroom {_fmt(found['criterion_headroom'], '{:.1%}')}); ")
                  + ("stays valid" if found["valid"] else
                     f"leaves the valid region at {found['violation_time_s']:g} s ({found['violation']})")
                  + (f"; the input guard acted on {found['guarded_fraction']:.1%} of its samples"
                     if found.get("guarded_fraction") else "")
                  + f"; the controller {'survives it' if found['survives'] else 'does not survive it'}"
                  + ("" if found["survives"] else f" (fails {found['failed']})")]
    return Report("\n".join(lines), {**s, "worst_case": found, "output": str(args.montecarlo_output)}), 0


__all__ = ["cmd_montecarlo"]
