"""Running a sweep's chunks: in this process, on a local process pool, or on a Dask cluster.

* **Local (default):** all cores (``workers=None``: ``os.cpu_count()``), a process pool in
  which each worker builds its model, generated code and solvers once
  (:class:`~hsv_casadi.sweep.chunk.WorkerContext`); IPOPT with MUMPS is not thread-safe, so
  processes, not threads. ``workers=1`` runs in this process.
* **Dask:** ``scheduler="tcp://HOST:PORT"`` submits the same chunk function to a
  ``dask.distributed`` cluster (extra ``hsv-casadi[distributed]``); what travels is the
  specification (the case's numbers), not solvers.

Chunks are fixed by the specification (:meth:`~hsv_casadi.sweep.grid.SweepSpec.chunks`),
whatever the number of workers, and each is saved on arrival when a
:class:`~hsv_casadi.sweep.store.CheckpointStore` is given; a failed point is data, not an
exception. :func:`merge` puts the chunks back in grid order.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

import numpy as np

from hsv_casadi.errors import InputError
from hsv_casadi.sweep.chunk import solve_chunk
from hsv_casadi.sweep.grid import SweepSpec
from hsv_casadi.sweep.store import CheckpointStore
from hsv_casadi.trim.status import TrimStatus

Progress = Callable[[int], None]


def _ignore_sigint() -> None:
    # Ctrl-C is the parent's: it stops the pool and writes the partial file
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _pool_context() -> Any:
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


def iterate_chunks(spec: SweepSpec, chunks: list[tuple[int, int]], *, workers: int | None = None,
                   scheduler: str | None = None, use_c: bool = True) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    """(start, result) of each chunk as it completes."""
    if not chunks:
        return
    if scheduler is not None:
        yield from _dask(spec, chunks, scheduler, use_c)
        return
    n = (os.cpu_count() or 1) if workers is None else workers
    if n < 1:
        raise InputError(f"--workers {n}: at least 1")
    if n == 1 or len(chunks) == 1:
        for start, stop in chunks:
            yield start, solve_chunk(spec, start, stop, use_c)
        return
    with ProcessPoolExecutor(max_workers=min(n, len(chunks)), mp_context=_pool_context(),
                             initializer=_ignore_sigint) as pool:
        pending = {pool.submit(solve_chunk, spec, a, b, use_c): a for a, b in chunks}
        try:
            while pending:
                finished, _ = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    start = pending.pop(fut)
                    yield start, fut.result()
        finally:
            for fut in pending:
                fut.cancel()


def _dask(spec: SweepSpec, chunks: list[tuple[int, int]], scheduler: str,
          use_c: bool) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("--scheduler needs Dask: pip install 'hsv-casadi[distributed]'") from None
    try:
        client = Client(scheduler, timeout=10)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    try:
        futures = [client.submit(solve_chunk, spec, a, b, use_c, pure=False, key=f"hsv-sweep-{spec.key()}-{a}")
                   for a, b in chunks]
        start_of = {f.key: a for f, (a, _b) in zip(futures, chunks)}
        for fut in as_completed(futures):
            yield start_of[fut.key], fut.result()
    finally:
        client.close()


def run(spec: SweepSpec, *, workers: int | None = None, scheduler: str | None = None,
        store: CheckpointStore | None = None, progress: Progress | None = None,
        use_c: bool = True) -> dict[int, dict[str, np.ndarray]]:
    """Every chunk's result by start index: those in ``store`` loaded, the rest computed (and saved)."""
    results: dict[int, dict[str, np.ndarray]] = {}
    chunks = spec.chunks()
    if store is not None:
        for start in sorted(store.done() & {a for a, _ in chunks}):
            results[start] = store.load(start)
    if progress is not None and results:
        progress(sum(len(r["index"]) for r in results.values()))
    todo = [(a, b) for a, b in chunks if a not in results]
    for start, result in iterate_chunks(spec, todo, workers=workers, scheduler=scheduler, use_c=use_c):
        if store is not None:
            store.save(start, result)
        results[start] = result
        if progress is not None:
            progress(len(result["index"]))
    return results


def merge(spec: SweepSpec, results: dict[int, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """One array per variable over the whole grid, flat C order; points not computed have
    status ``not-computed`` and NaN numbers (a partial sweep)."""
    n = spec.size
    if not results:
        raise InputError("no chunk of the sweep has finished; nothing to write")
    sample = next(iter(results.values()))
    out: dict[str, np.ndarray] = {}
    for key, v in sample.items():
        if key == "index":
            continue
        shape = (n, *np.shape(v)[1:])
        if np.asarray(v).dtype.kind in "OUS":
            out[key] = np.full(shape, TrimStatus.NOT_COMPUTED if key == "status" else "", dtype=object)
        else:
            out[key] = np.full(shape, np.nan, dtype=np.asarray(v).dtype)
    for r in results.values():
        idx = r["index"]
        for key in out:
            out[key][idx] = r[key]
    out["reason"] = np.where(out["status"] == TrimStatus.NOT_COMPUTED, "the sweep was interrupted before this point",
                             out["reason"]).astype(object)
    return out


class LogProgress:
    """A tqdm bar on a terminal, else one line on stderr every ``every`` seconds."""

    def __init__(self, total: int, *, every: float = 5.0, stream: Any = None) -> None:
        self.total, self.done, self.every = total, 0, every
        self.stream = stream or sys.stderr
        self.t0 = self.last = time.perf_counter()
        self.bar = None
        if getattr(self.stream, "isatty", lambda: False)():
            try:
                from tqdm import tqdm

                self.bar = tqdm(total=total, unit="pt", file=self.stream, smoothing=0.1, dynamic_ncols=True)
            except ImportError:  # pragma: no cover - tqdm is in the sweep extra
                self.bar = None

    def __call__(self, n: int) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
            return
        now = time.perf_counter()
        if now - self.last >= self.every or self.done >= self.total:
            self.last = now
            rate = self.done / max(now - self.t0, 1e-9)
            eta = (self.total - self.done) / rate if rate > 0 else float("inf")
            print(f"hsv-casadi sweep: {self.done}/{self.total} points, {rate:.0f} points/s, ETA {eta:.0f} s",
                  file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


__all__ = ["LogProgress", "iterate_chunks", "merge", "run"]
