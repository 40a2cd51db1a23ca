"""``montecarlo(maneuver, controller, uncertain, runs=...)``: many drawn plants fly one maneuver.

The runs go through the sweep's runner (:mod:`hsv_casadi.sweep.runner`): in this process
(``workers=1``), on a process pool on every core (the default), or on a Dask cluster
(``scheduler``); chunks of :attr:`MonteCarloSpec.chunk` runs are fixed by the specification and,
with an ``output``, checkpointed beside it as they finish, so a killed run resumes where it
stopped and its file equals an uninterrupted one (docs/montecarlo.md).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import NoReturn

import xarray as xr

from hsv_casadi.case_file import load_case
from hsv_casadi.errors import ExecutionError, InputError, Interrupted
from hsv_casadi.maneuver import Maneuver, load_maneuver
from hsv_casadi.montecarlo.chunk import run_chunk
from hsv_casadi.montecarlo.result import build, merge
from hsv_casadi.montecarlo.spec import DEFAULT_CHUNK, MonteCarloSpec, Uncertain, parse_uncertain
from hsv_casadi.output.atomic import partial_path
from hsv_casadi.parameters import Vehicle
from hsv_casadi.sweep import check_scheduler, dataset, runner
from hsv_casadi.sweep.store import CheckpointStore

UncertainLike = Uncertain | str | tuple[str, float, float]


def make_spec(maneuver: Maneuver | str, controller: str, uncertain: Iterable[UncertainLike] | Mapping[str, tuple],
              *, runs: int, seed: int = 1, distribution: str = "uniform", case: str | Vehicle | None = None,
              chunk: int = DEFAULT_CHUNK, keep_histories: bool = False) -> MonteCarloSpec:
    """The specification from a maneuver (object, shipped name or file), a controller kind and the
    uncertain parameters: :class:`Uncertain`\\ s, ``"NAME=LOW:HIGH"`` / ``"NAME=+-P%"`` strings,
    (name, low, high) tuples or a mapping name -> (low, high)."""
    m = maneuver if isinstance(maneuver, Maneuver) else load_maneuver(str(maneuver))
    vehicle = case if isinstance(case, Vehicle) else load_case(m.case if case is None else case)
    items = [(k, *v) for k, v in uncertain.items()] if isinstance(uncertain, Mapping) else list(uncertain)
    parsed = []
    for item in items:
        if isinstance(item, Uncertain):
            parsed.append(item)
        elif isinstance(item, str):
            parsed.append(parse_uncertain(item, vehicle))
        elif isinstance(item, tuple) and len(item) == 3:
            parsed.append(Uncertain(str(item[0]), float(item[1]), float(item[2])))
        else:
            raise InputError(f"uncertain: {item!r} is not NAME=LOW:HIGH, (name, low, high) or an Uncertain",
                             argument="uncertain")
    return MonteCarloSpec(m, controller, vehicle, tuple(parsed), runs, seed, distribution, chunk, keep_histories)


def montecarlo(maneuver: Maneuver | str, controller: str,
               uncertain: Iterable[UncertainLike] | Mapping[str, tuple], *, runs: int = 100, seed: int = 1,
               distribution: str = "uniform", case: str | Vehicle | None = None, chunk: int = DEFAULT_CHUNK,
               keep_histories: bool = False, workers: int | None = None, scheduler: str | None = None,
               output: str | Path | None = None,
               progress: Callable[[int], None] | None = None,
               notice: Callable[[str], None] | None = None) -> xr.Dataset:
    """Fly ``runs`` drawn plants through ``maneuver`` with ``controller`` (its nominal model);
    returns the Dataset of :mod:`hsv_casadi.montecarlo.result`, written to ``output`` (.nc,
    .npz, .csv, .mat) when given, its checkpoints then removed. ``keep_histories``: every run's
    time history too, over (run, time) (about 1 MB per run of a 60-s maneuver)."""
    spec = make_spec(maneuver, controller, uncertain, runs=runs, seed=seed, distribution=distribution, case=case,
                     chunk=chunk, keep_histories=keep_histories)
    return run_spec(spec, workers=workers, scheduler=scheduler, output=output, progress=progress, notice=notice)


def run_spec(spec: MonteCarloSpec, *, workers: int | None = None, scheduler: str | None = None,
             output: str | Path | None = None, progress: Callable[[int], None] | None = None,
             notice: Callable[[str], None] | None = None) -> xr.Dataset:
    """:func:`montecarlo` of a specification already made (:func:`make_spec`)."""
    if output is not None:
        dataset.check_output(str(output))
        check_history_output(spec.keep_histories, output)
    if scheduler is not None:
        scheduler = check_scheduler(scheduler)  # HOST:PORT becomes tcp://HOST:PORT
    if output is None:
        results = runner.run(spec, workers=workers, scheduler=scheduler, progress=progress, notice=notice,
                             solve=run_chunk)
        return build(spec, merge(spec, results), complete=True)
    store = CheckpointStore.beside(output, spec)
    with runner.one_interrupt():  # a second Ctrl-C cannot cut the partial file short
        try:
            results = runner.run(spec, workers=workers, scheduler=scheduler, store=store, progress=progress,
                                 notice=notice, solve=run_chunk)
        except KeyboardInterrupt:
            _write_partial(spec, store, output)
        except ExecutionError as exc:
            raise ExecutionError(f"{exc}; nothing written; rerun the same command to resume (finished runs are "
                                 f"kept in {store.directory})") from None
    ds = build(spec, merge(spec, results), complete=True)
    if output is not None:
        dataset.write(ds, output)
        if store is not None:
            store.remove()
    return ds


def check_history_output(keep_histories: bool, output: str | Path,
                         names: tuple[str, str] = ("output", "keep_histories")) -> None:
    """Histories over (run, time) go to .nc, .npz or .mat: a CSV holds one row per run (``names``:
    what the error calls the output and the histories, the command line's flags)."""
    if keep_histories and Path(output).suffix.lower() == ".csv":
        raise InputError(f"{names[0]} {output}: {names[1]} keeps the histories over (run, time), which a CSV (one "
                         "row per run) cannot hold; write .nc, .npz or .mat", argument="output")


def _write_partial(spec: MonteCarloSpec, store: CheckpointStore, output: str | Path) -> NoReturn:
    """After Ctrl-C: the finished runs as a partial file (``complete = no``), and how to resume."""
    resume = f"rerun the same command to resume (finished runs are kept in {store.directory})"
    done = runner.load_checkpoints(store, spec.chunks(), notice=lambda line: None)
    if not done:
        raise Interrupted(f"interrupted before any chunk of runs finished; nothing written; {resume}") from None
    target = partial_path(output)
    dataset.write(build(spec, merge(spec, done), complete=False), target)
    n = sum(len(r["index"]) for r in done.values())
    kept = f" ({output} already existed and is kept)" if str(target) != str(output) else ""
    raise Interrupted(f"interrupted; {n} of {spec.runs} runs written to {target}{kept} (the rest: status "
                      f"not-computed); {resume}") from None


__all__ = ["check_history_output", "make_spec", "montecarlo", "run_spec"]
