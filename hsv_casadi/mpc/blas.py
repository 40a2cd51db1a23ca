"""BLAS held to one thread around the controllers' small dense products.

The QP data are small (150 x 400): a multi-threaded BLAS on a shared 2-core machine can stall
such a product for 100+ ms while its threads wait for a core, the worst case a real-time loop
cannot afford; and a product can round differently with another thread count (the linear
tracking MPC's maps did: a Monte Carlo run in a process with two BLAS threads differed in the
last bits from the same run in a Dask worker, which has one). The controllers build their
matrices and step under :func:`single_threaded_blas`, so both give the same bits.
"""

from __future__ import annotations

import contextlib
import functools
import os
import threading
from collections.abc import Callable
from typing import Any, ParamSpec, TypeVar


class _OneBLASThread:
    """Holds the BLAS libraries threadpoolctl found to one thread while entered, by their
    ``set_num_threads`` directly: a few microseconds where ``ThreadpoolController.limit`` takes
    about 15 (it inspects every library on each entry), which a sub-millisecond step notices.

    Nested entries share one hold: the first reads the counts and sets one thread, the last sets
    the counts back. The package's steps and constructors take it under the package's lock
    (:data:`hsv_casadi.threads.LOCK`), one thread at a time; holds from threads at once share it
    too, but this OpenBLAS does not reliably take or report a count one thread sets while another
    holds. A child forked during a hold starts outside it, with the counts back."""

    def __init__(self, libraries: list[Any]) -> None:
        self._libraries = libraries
        self._lock = threading.Lock()
        self._depth = 0
        self._saved: list[int] = []
        if hasattr(os, "register_at_fork"):
            os.register_at_fork(after_in_child=self._forked)

    def __enter__(self) -> None:
        with self._lock:
            if self._depth == 0:
                self._saved = [lib.get_num_threads() for lib in self._libraries]
                for lib in self._libraries:
                    lib.set_num_threads(1)
            self._depth += 1

    def __exit__(self, *exc: object) -> None:
        with self._lock:
            if self._depth == 0:  # a hold that a fork ended in this child
                return
            self._depth -= 1
            if self._depth == 0:
                self._restore()

    def _restore(self) -> None:
        for lib, n in zip(self._libraries, self._saved, strict=True):
            lib.set_num_threads(n)

    def _forked(self) -> None:
        self._lock = threading.Lock()
        if self._depth:
            self._depth = 0
            self._restore()


_BLAS: list[_OneBLASThread | None] = []
_FIND = threading.Lock()


def single_threaded_blas() -> contextlib.AbstractContextManager[object]:
    """A context holding BLAS to one thread (threadpoolctl, in the ``mpc`` extra), else a no-op
    (the libraries are found on the first call: call it once before a time-critical loop)."""
    with _FIND:
        if not _BLAS:
            try:
                from threadpoolctl import ThreadpoolController

                libraries = [lib for lib in ThreadpoolController().lib_controllers if lib.user_api == "blas"]
                _BLAS.append(_OneBLASThread(libraries) if libraries else None)
            except ImportError:  # pragma: no cover - depends on the environment
                _BLAS.append(None)
    ctl = _BLAS[0]
    return contextlib.nullcontext() if ctl is None else ctl


_P = ParamSpec("_P")
_R = TypeVar("_R")


def one_blas_thread(fn: Callable[_P, _R]) -> Callable[_P, _R]:
    """``fn`` run under :func:`single_threaded_blas` (a controller's constructor: its matrices)."""

    @functools.wraps(fn)
    def held(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        with single_threaded_blas():
            return fn(*args, **kwargs)

    return held
