"""Running a sweep's chunks: in this process, on a local process pool, or on a Dask cluster.

* **Local (default):** all cores (``workers=None``: ``os.cpu_count()``), a process pool in
  which each worker builds its model, generated code and solvers once
  (:class:`~hsv_casadi.sweep.context.WorkerContext`); IPOPT with MUMPS is not thread-safe, so
  processes, not threads. ``workers=1`` runs in this process.
* **Dask:** ``scheduler="tcp://HOST:PORT"`` submits the same chunk function to a
  ``dask.distributed`` cluster (extra ``hsv-casadi[distributed]``); what travels is the
  specification (the case's numbers), not solvers.

Workers run under the code-generation switch of the process that starts the sweep
(:func:`hsv_casadi.codegen.use_generated_c`): its setting travels with each chunk.

Chunks are fixed by the specification (:meth:`~hsv_casadi.sweep.grid.SweepSpec.chunks`),
whatever the number of workers, and each is saved on arrival when a
:class:`~hsv_casadi.sweep.store.CheckpointStore` is given; a failed point is data, not an
exception. :func:`merge` puts the chunks back in grid order.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import multiprocessing.context
import os
import signal
import socket
import sys
import threading
import time
import warnings
from collections.abc import Callable, Generator, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from types import FrameType
from typing import Any, Protocol, TextIO

import numpy as np

import hsv_casadi.codegen as codegen
from hsv_casadi.errors import ExecutionError, InputError
from hsv_casadi.sweep.chunk import solve_chunk
from hsv_casadi.sweep.grid import SweepSpec
from hsv_casadi.sweep.store import CheckpointStore, DamagedChunk
from hsv_casadi.trim.status import TrimStatus

Progress = Callable[[int], None]
#: (start, result) of each chunk as it completes
Chunks = Generator[tuple[int, dict[str, np.ndarray]], None, None]


#: Linux's prctl option that sends the child a signal when its parent dies.
_PR_SET_PDEATHSIG = 1


def _worker_init(parent: int) -> None:
    """A pool worker's start: Ctrl-C is the parent's (it stops the pool and writes the partial
    file), and the worker ends when its parent does, however the parent ended (SIGKILL included):
    ``PR_SET_PDEATHSIG`` on Linux, and everywhere a thread that exits the worker once it has been
    reparented. Without this a killed sweep left its workers idle for good, holding the caller's
    stdout and stderr open."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the signal was asked for
        os._exit(1)
    threading.Thread(target=_exit_when_orphaned, args=(parent,), daemon=True, name="hsv-parent-watch").start()


def _exit_when_orphaned(parent: int, every: float = 1.0) -> None:
    while os.getppid() == parent:
        time.sleep(every)
    os._exit(1)


@contextlib.contextmanager
def one_interrupt() -> Iterator[None]:
    """The first Ctrl-C raises ``KeyboardInterrupt`` and any further ones are ignored until the
    block ends, so the work it interrupts (stopping the pool, writing the partial file) finishes
    in bounded time whatever number of interrupts follow. Only in the main thread (elsewhere
    signals cannot be handled and nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def first(signum: int, frame: FrameType | None) -> None:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGINT, first)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _stop(pool: ProcessPoolExecutor) -> None:
    """End a pool now: pending chunks cancelled, running workers terminated (their chunks are
    lost, the finished ones are already checkpointed), nothing left to wait for at exit."""
    processes = list(getattr(pool, "_processes", {}).values())  # the executor has no public handle
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes:
        with contextlib.suppress(Exception):
            proc.terminate()
    for proc in processes:
        with contextlib.suppress(Exception):
            proc.join(timeout=2.0)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=2.0)


def _pool_context() -> multiprocessing.context.BaseContext:
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else "spawn")


class ChunkedSpec(Protocol):
    """What the runner runs: a specification split into fixed chunks, with a key naming its
    checkpoints (:class:`~hsv_casadi.sweep.grid.SweepSpec`, a Monte Carlo's specification)."""

    def chunks(self) -> list[tuple[int, int]]: ...

    def key(self) -> str: ...


#: What computes one chunk: ``solve(spec, start, stop)`` -> its arrays, with an ``index`` entry.
#: A module-level function, so that it travels to pool and Dask workers.
Solve = Callable[[Any, int, int], dict[str, np.ndarray]]


def _solve_chunk(generated_c: bool, spec: Any, start: int, stop: int,
                 solve: Solve | None = None) -> dict[str, np.ndarray]:
    """``solve`` (default :func:`~hsv_casadi.sweep.chunk.solve_chunk`) in a worker, under the
    switch of the process that submitted it (a spawned or Dask worker has its own, from its
    environment)."""
    with codegen.use_generated_c(generated_c):
        one: Solve = solve or solve_chunk
        return one(spec, start, stop)


def iterate_chunks(spec: ChunkedSpec, chunks: list[tuple[int, int]], *, workers: int | None = None,
                   scheduler: str | None = None, solve: Solve | None = None) -> Chunks:
    """(start, result) of each chunk as it completes; ``solve`` (default: a sweep's chunks,
    :func:`~hsv_casadi.sweep.chunk.solve_chunk`) computes one."""
    if not chunks:
        return
    if scheduler is not None:
        yield from _dask(spec, chunks, scheduler, solve)
        return
    n = (os.cpu_count() or 1) if workers is None else workers
    if n < 1:
        raise InputError(f"--workers {n}: at least 1")
    if n == 1 or len(chunks) == 1:
        one: Solve = solve or solve_chunk
        for start, stop in chunks:
            yield start, one(spec, start, stop)
        return
    pool = ProcessPoolExecutor(max_workers=min(n, len(chunks)), mp_context=_pool_context(),
                               initializer=_worker_init, initargs=(os.getpid(),))
    try:
        pending = {pool.submit(_solve_chunk, codegen.enabled(), spec, a, b, solve): a for a, b in chunks}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                start = pending.pop(fut)
                yield start, fut.result()
    except BaseException:  # Ctrl-C, a failed chunk, or the caller closing the generator
        _stop(pool)
        raise
    pool.shutdown(wait=True)


#: how long a refused scheduler port is tried again (a scheduler just started) before it is refused [s]
PROBE_SECONDS = 2.0


def _probe(scheduler: str) -> None:
    """Refuse a scheduler address where nothing listens (the connection refused for
    :data:`PROBE_SECONDS`): Dask's client retries such an address for its whole timeout (10 s)
    before it says so. A host that does not answer at all is left to the client's timeout."""
    host, _, port = scheduler.partition("://")[2].rpartition(":")
    deadline = time.monotonic() + PROBE_SECONDS
    while True:
        try:
            with socket.create_connection((host.strip("[]"), int(port)), timeout=PROBE_SECONDS):
                return
        except ConnectionRefusedError:
            if time.monotonic() >= deadline:
                raise InputError(f"--scheduler {scheduler}: cannot connect (nothing listens on port {port} "
                                 f"of {host}; is the Dask scheduler running?)") from None
            time.sleep(0.2)
        except (OSError, ValueError):  # unreachable or slow: the client says what happens
            return


def _dask(spec: ChunkedSpec, chunks: list[tuple[int, int]], scheduler: str,
          solve: Solve | None) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("--scheduler needs Dask: pip install 'hsv-casadi[distributed]'") from None
    from distributed.client import FutureCancelledError

    _probe(scheduler)
    try:
        client = Client(scheduler, timeout=10)
    except (OSError, TimeoutError, ValueError) as exc:
        raise InputError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    try:
        futures = [client.submit(_solve_chunk, codegen.enabled(), spec, a, b, solve, pure=False,
                                 key=f"hsv-sweep-{spec.key()}-{a}")
                   for a, b in chunks]
        start_of = {f.key: a for f, (a, _b) in zip(futures, chunks, strict=True)}
        for fut in as_completed(futures):
            yield start_of[fut.key], fut.result()
    except (FutureCancelledError, OSError) as exc:  # the scheduler (or its connection) went away
        raise ExecutionError(f"the Dask scheduler {scheduler} went away during the sweep "
                             f"({type(exc).__name__})") from None
    finally:
        client.close()


def run(spec: ChunkedSpec, *, workers: int | None = None, scheduler: str | None = None,
        store: CheckpointStore | None = None, progress: Progress | None = None,
        notice: Callable[[str], None] | None = None, solve: Solve | None = None) -> dict[int, dict[str, np.ndarray]]:
    """Every chunk's result by start index: those in ``store`` loaded, the rest computed by
    ``solve`` (default: a sweep's chunks) and saved. ``notice`` receives one line per damaged
    checkpoint discarded (default: a ``RuntimeWarning``)."""
    results: dict[int, dict[str, np.ndarray]] = {}
    chunks = spec.chunks()
    if store is not None:
        results = load_checkpoints(store, chunks, notice)
    if progress is not None and results:  # counted as done, not in the rate (LogProgress.resumed)
        getattr(progress, "resumed", progress)(sum(len(r["index"]) for r in results.values()))
    todo = [(a, b) for a, b in chunks if a not in results]
    # closed at once on any exit, so an interrupted sweep stops its pool before anything else
    with contextlib.closing(iterate_chunks(spec, todo, workers=workers, scheduler=scheduler, solve=solve)) as it:
        for start, result in it:
            if store is not None:
                store.save(start, result)
            results[start] = result
            if progress is not None:
                progress(len(result["index"]))
    return results


def load_checkpoints(store: CheckpointStore, chunks: list[tuple[int, int]],
                     notice: Callable[[str], None] | None = None) -> dict[int, dict[str, np.ndarray]]:
    """The usable checkpointed chunks of ``chunks`` by start index; a damaged one is named
    (``notice``, default a ``RuntimeWarning``), discarded and left to be computed again."""
    out: dict[int, dict[str, np.ndarray]] = {}
    done = store.done()
    for start, stop in chunks:
        if start not in done:
            continue
        try:
            out[start] = store.load(start, stop)
        except DamagedChunk as exc:
            store.discard(start)
            if notice is None:
                warnings.warn(str(exc), RuntimeWarning, stacklevel=2)
            else:
                notice(str(exc))
    return out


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

    def __init__(self, total: int, *, every: float = 5.0, stream: TextIO | None = None, command: str = "sweep",
                 unit: str = "points") -> None:
        self.total, self.done, self.every = total, 0, every
        self.skipped = 0  #: done before this run (resumed from checkpoints): not in the rate
        self.command, self.unit = command, unit
        self.stream = stream or sys.stderr
        self.t0 = self.last = time.perf_counter()
        self.bar = None
        if getattr(self.stream, "isatty", lambda: False)():
            try:
                from tqdm import tqdm

                self.bar = tqdm(total=total, unit=unit, file=self.stream, smoothing=0.1, dynamic_ncols=True)
            except ImportError:  # pragma: no cover - tqdm is in the sweep extra
                self.bar = None

    def resumed(self, n: int) -> None:
        """``n`` done by an earlier run (loaded from checkpoints): counted as done, while the rate
        and the time left come from what this run computes."""
        self.done += n
        self.skipped += n
        self.t0 = self.last = time.perf_counter()
        if self.bar is not None:
            self.bar.n = self.bar.initial = self.bar.last_print_n = self.done
            self.bar.start_t = self.bar.last_print_t = self.bar._time()  # the rate from now on
            self.bar.refresh()

    def __call__(self, n: int) -> None:
        self.done += n
        if self.bar is not None:
            self.bar.update(n)
            return
        now = time.perf_counter()
        if now - self.last >= self.every or self.done >= self.total:
            self.last = now
            rate = (self.done - self.skipped) / max(now - self.t0, 1e-9)
            eta = (self.total - self.done) / rate if rate > 0 else float("inf")
            shown = f"{rate:.0f}" if rate >= 10 else f"{rate:.2g}"
            print(f"hsv-casadi {self.command}: {self.done}/{self.total} {self.unit}, {shown} {self.unit}/s, "
                  f"ETA {eta:.0f} s", file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


__all__ = ["LogProgress", "iterate_chunks", "load_checkpoints", "merge", "one_interrupt", "run"]
