"""One lock for what is not reentrant: CasADi graph construction, IPOPT with MUMPS, and the
buffers over generated C that a model's evaluators reuse (docs/conventions.md, "Threads").

Four threads trimming on one model used to abort the interpreter ("free(): invalid pointer")
inside IPOPT, and building models in several threads at once crashed it too. Every public
entry point that builds or calls such state takes :data:`LOCK` (re-entrant, so the entry points
call each other freely), which makes the API safe to call from threads: the calls run one at a
time, with the same results as sequential calls. Parallel speed comes from processes (the
sweep's pool, Dask), each with its own models and solvers.
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable
from typing import ParamSpec, TypeVar

#: Held while a graph is built or a solver or shared buffer is used.
LOCK = threading.RLock()

_P = ParamSpec("_P")
_R = TypeVar("_R")


def serialized(fn: Callable[_P, _R]) -> Callable[_P, _R]:
    """``fn`` run under :data:`LOCK`."""

    @functools.wraps(fn)
    def locked(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        with LOCK:
            return fn(*args, **kwargs)

    return locked


__all__ = ["LOCK", "serialized"]
