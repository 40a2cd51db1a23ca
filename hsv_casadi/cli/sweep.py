"""The ``sweep`` and ``plot`` commands (docs/sweep.md).

``sweep`` writes the grid's Dataset to ``--output`` (.nc, .npz, .mat, .csv), checkpointing
as chunks finish: a killed sweep rerun with the same command resumes; Ctrl-C (once or many
times) stops the workers, writes the points so far (status ``not-computed`` elsewhere; beside
``--output`` as ``<stem>.partial<suffix>`` when a file is already there) and says how to resume. It exits 0
however many points failed (failures are data) and says how many converged.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import NoReturn

import numpy as np

from hsv_casadi.case_file import DEFAULT_CASE
from hsv_casadi.cli.options import POINT_FLAGS, load_vehicle, readable
from hsv_casadi.errors import ExecutionError, InputError, Interrupted
from hsv_casadi.output import Report, format_table
from hsv_casadi.output.atomic import partial_path
from hsv_casadi.sweep import check_scheduler, dataset, make_spec, runner
from hsv_casadi.sweep.grid import P_PARAMETERS, POINT_AXES, VEHICLE_PARAMETERS, SweepSpec, parse_range
from hsv_casadi.sweep.store import CheckpointStore
from hsv_casadi.trim import TrimStatus

#: --ad -> A_D: the dest of each operating-point flag (``point_ad``) and the entry it sets
_POINT_DESTS = {flag[2:]: name for name, flag in POINT_FLAGS.items()}


def _spec(args: argparse.Namespace) -> SweepSpec:
    vehicle = load_vehicle(args.case)
    mach = parse_range(args.mach, None, "-", what="--mach")
    altitude = parse_range(args.altitude, "length", "ft", what="--altitude")
    gamma = parse_range(args.flight_path, "angle", "deg", what="--flight-path")
    params: dict[str, tuple[float, ...]] = {}
    for text in args.param:
        if "=" not in text:
            names = ", ".join((*P_PARAMETERS, *VEHICLE_PARAMETERS))
            raise InputError(f"--param {text!r}: expected NAME=RANGE (names: {names})")
        name, values = (t.strip() for t in text.split("=", 1))
        if name in params:
            raise InputError(f"--param {name} given twice")
        if name in VEHICLE_PARAMETERS:
            dim, unit = VEHICLE_PARAMETERS[name][1], VEHICLE_PARAMETERS[name][2]
        elif name in P_PARAMETERS:
            dim, unit = None, "-"
        else:
            raise InputError(f"--param {name}: unknown; use {', '.join((*P_PARAMETERS, *VEHICLE_PARAMETERS))}")
        params[name] = parse_range(values, dim, unit, what=f"--param {name}")
    fix: dict[str, tuple[float, ...]] = {}
    for text in args.fix:
        name, _, value = (t.strip() for t in text.partition("="))
        if name in ("h", "u", "V", "mach", "altitude"):
            raise InputError(f"--fix {name}: the grid sets the altitude and Mach number (--altitude, --mach); "
                             f"a sweep fixes one of {', '.join(POINT_AXES)}")
        if name not in POINT_AXES or not value:
            raise InputError(f"--fix {text!r}: expected NAME=RANGE with NAME one of {', '.join(POINT_AXES)}, "
                             "e.g. --fix T0=2000R or --fix delta=10deg,15deg")
        if name in fix:
            raise InputError(f"--fix {name} given twice; give it once")
        dim, unit = POINT_AXES[name]
        fix[name] = parse_range(value, dim, unit, what=f"--fix {name}")
    if len(fix) > 1:
        raise InputError(f"{' and '.join('--fix ' + n for n in fix)} given, but a level trim has one degree of "
                         "freedom (five unknowns, four force conditions); fix one of them")
    point: dict[str, tuple[float, ...]] = {}
    for dest, name in _POINT_DESTS.items():
        text = getattr(args, f"point_{dest}")
        if text is not None:
            dim, unit = POINT_AXES[name]
            point[name] = parse_range(text, dim, unit, what=POINT_FLAGS[name])
    return make_spec(vehicle if args.case is not None else DEFAULT_CASE, mach=mach, altitude=altitude,
                     flight_path=gamma, params=params, fix=fix, objective=args.objective, mode=args.mode,
                     point=point, chunk=args.chunk, diagnosis=args.diagnosis)


def cmd_sweep(args: argparse.Namespace) -> tuple[Report, int]:
    spec = _spec(args)
    scheduler = None if args.scheduler is None else check_scheduler(args.scheduler)
    dataset.require_extra(Path(args.sweep_output).suffix.lower())
    dataset.check_output(args.sweep_output)
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers {args.workers}: at least 1")
    store = CheckpointStore.beside(args.sweep_output, spec)
    user_stderr = getattr(args, "user_stderr", sys.stderr)
    resumed = len(store.done())
    progress = runner.LogProgress(spec.size, stream=user_stderr)
    results: dict[int, dict[str, np.ndarray]] = {}
    with runner.one_interrupt():  # a second Ctrl-C cannot cut the partial file short
        try:
            results = runner.run(spec, workers=args.workers, scheduler=scheduler, store=store,
                                 progress=progress, notice=lambda line: print(
                                     f"hsv-casadi sweep: {line}", file=user_stderr, flush=True))
        except KeyboardInterrupt:
            progress.close()
            _write_partial(spec, store, args.sweep_output)
        except ExecutionError as exc:
            progress.close()
            raise ExecutionError(f"{exc}; nothing written; rerun the same command to resume (finished chunks "
                                 f"are kept in {store.directory})") from None
    progress.close()
    ds = dataset.build(spec, runner.merge(spec, results))
    dataset.write(ds, args.sweep_output)
    store.remove()
    status = ds.status.values.ravel()
    kinds, counts = np.unique(status, return_counts=True)
    good = TrimStatus.CONVERGED if spec.mode == "trim" else TrimStatus.VALID
    n_good = int(np.sum(status == good))
    rows = [[str(k), int(c)] for k, c in zip(kinds, counts, strict=True)]
    grid = " x ".join(f"{d} {n}" for d, n in zip(spec.dims(), spec.shape, strict=True))
    table = "\n".join([
        f"{spec.mode} sweep of {spec.case}: {spec.size} points ({grid})",
        f"{n_good} of {spec.size} {good}" + (f"; resumed from {resumed} checkpointed chunks" if resumed else ""),
        f"written to {args.sweep_output}",
        "",
        format_table(["status", "points"], rows),
    ])
    payload = {"points": spec.size, good: n_good, "status_counts": {r[0]: r[1] for r in rows},
               "output": str(args.sweep_output), "dims": list(spec.dims()), "shape": list(spec.shape)}
    return Report(table, payload), 0


def _write_partial(spec: SweepSpec, store: CheckpointStore, output: str) -> NoReturn:
    """After Ctrl-C: the finished chunks as a partial file, and how to resume (exit 130)."""
    from hsv_casadi.sweep import dataset, runner

    resume = "rerun the same command to resume (finished chunks are kept in " f"{store.directory})"
    partial = runner.load_checkpoints(store, spec.chunks(), notice=lambda line: None)
    if not partial:
        raise Interrupted(f"interrupted before any chunk finished; nothing written; {resume}") from None
    ds = dataset.build(spec, runner.merge(spec, partial), complete=False)
    target = partial_path(output)
    dataset.write(ds, target)
    n = sum(len(r["index"]) for r in partial.values())
    kept = f" ({output} already existed and is kept)" if str(target) != str(output) else ""
    raise Interrupted(f"interrupted; {n} of {spec.size} points written to {target}{kept} "
                      f"(the rest: status not-computed); {resume}") from None


def cmd_plot(args: argparse.Namespace) -> tuple[Report, int]:
    from hsv_casadi.plots.envelope import plot_envelope, read_netcdf  # the plot extra (see cli.plotting)
    from hsv_casadi.plots.montecarlo import is_montecarlo, plot_montecarlo

    readable(args.input, "sweep file")
    ds = read_netcdf(args.input)
    if is_montecarlo(ds):
        params = None
        if args.parameters is not None:
            names = [n.strip() for n in args.parameters.split(",")]
            if len(names) != 2 or not all(names):
                raise InputError(f"--parameters {args.parameters!r}: two drawn parameters, e.g. k_aero,k_thrust")
            params = (names[0], names[1])
        path = plot_montecarlo(ds, args.what if args.what != "trimmable" else "success", args.plot_output, params)
    else:
        if args.parameters is not None:
            raise InputError("--parameters: only for a Monte Carlo file")
        path = plot_envelope(ds, args.what, args.plot_output)
    return Report(f"{args.what} map of {args.input} written to {path}", {"output": str(path), "what": args.what}), 0


__all__ = ["cmd_plot", "cmd_sweep"]
