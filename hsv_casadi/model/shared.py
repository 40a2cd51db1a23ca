"""One model per vehicle and freestream mode in a process, built on first use.

Building the graph takes 0.06-0.2 s (idle to loaded), and the first trim on a model about 0.4 s more (its
compiled Functions found and loaded, their cache keys hashed from the serialised graphs, the
trim's Functions traced). A process that asks again for the same vehicle gets the model it built,
with every tool its ``derived`` cache holds: a sweep's worker for each of its chunks, and the
command line called in-process more than once (a test suite, a notebook or a script driving
``hsv_casadi.cli.main``). A command run from the shell builds its model once either way.

A kept model remembers how many trims it has solved (a model's second trim may take the compiled
path its first did not: the two agree to about 1e-11, docs/conventions.md "same result"); where
a result must not depend on what ran before in the process to the last bit, as a Monte Carlo's
runs must not (the same file whatever the workers), build the model afresh with ``build_model``.

Keyed by the case's content (:func:`hsv_casadi.parameters.case_hash`, not the object), the
freestream mode and the code-generation cache directory (a model's compiled tools were found
there); the :data:`MAX_MODELS` used last are kept.

:func:`shared_graph` keeps, for every model of a case, the graphs derived from it that take long
to trace: immutable CasADi Functions, so a model built afresh shares them without sharing any
state (its trimmer, evaluators and counts stay its own).
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

import hsv_casadi.codegen as codegen
from hsv_casadi.flight import FreestreamMode
from hsv_casadi.model.vehicle import VehicleModel, build_model
from hsv_casadi.parameters import Vehicle, case_hash
from hsv_casadi.threads import LOCK, serialized

#: How many models a process keeps (each about 6 MB of graph, 20-30 MB with its trim's and sweep's tools).
MAX_MODELS = 8

_MODELS: OrderedDict[tuple[str, str, str], VehicleModel] = OrderedDict()
_K = TypeVar("_K", bound=Hashable)
_G = TypeVar("_G")


def _kept(kept: OrderedDict[_K, _G], key: _K, build: Callable[[], _G], limit: int) -> _G:
    """``kept[key]``, built first if absent; the ``limit`` used last stay (the caller holds LOCK)."""
    if key in kept:
        kept.move_to_end(key)
        return kept[key]
    value = kept[key] = build()
    while len(kept) > limit:
        kept.popitem(last=False)
    return value


@serialized
def shared_model(vehicle: Vehicle, freestream: FreestreamMode | str = FreestreamMode.ATMOSPHERE) -> VehicleModel:
    """:func:`~hsv_casadi.model.vehicle.build_model` of ``vehicle``, or the model this process
    built for the same case, freestream mode and code-generation cache (see the module docstring)."""
    try:
        mode = FreestreamMode(freestream)
    except ValueError:
        return build_model(vehicle, freestream=freestream)  # refuses it, naming it
    key = (case_hash(vehicle), mode.value, str(codegen.cache_dir().resolve()))
    return _kept(_MODELS, key, lambda: build_model(vehicle, freestream=mode), MAX_MODELS)


def forget_models() -> None:
    """Drop the models and graphs this process keeps (the next :func:`shared_model` and
    :func:`shared_graph` build afresh)."""
    _MODELS.clear()
    _GRAPHS.clear()


#: How many graphs :func:`shared_graph` keeps (a case's trims and controllers need about ten).
MAX_GRAPHS = 64

_GRAPHS: OrderedDict[tuple[str, Hashable], Any] = OrderedDict()  # by (graph source, key)


def shared_graph(model: VehicleModel, key: Hashable, build: Callable[[], _G]) -> _G:
    """What ``build()`` returns for ``model``'s case and freestream mode and ``key``, built the
    first time any model of the case asks: immutable graphs only (CasADi Functions, or tuples
    of them), which depend on nothing but the model's graph and what ``key`` names. A Monte
    Carlo's context and a model per thread are built afresh, so that no result depends on what
    ran before in the process; they still need not trace the trim's KKT Function (0.1 s, and as
    long again to serialise it for its cache key) or the NMPC's stages (0.7 s) again. The
    :data:`MAX_GRAPHS` used last are kept. A model not made by ``build_model`` (its
    ``graph_source`` empty: a ``dataclasses.replace`` copy may hold other Functions) builds its own."""
    with LOCK:  # graph construction is not reentrant
        if not model.graph_source:
            return build()
        return _kept(_GRAPHS, (model.graph_source, key), build, MAX_GRAPHS)


__all__ = ["MAX_GRAPHS", "MAX_MODELS", "forget_models", "shared_graph", "shared_model"]
