"""What the phases of a chunk share: the worker's tools per vehicle, and the chunk's points.

A worker takes, per vehicle, the process's model of it (:func:`hsv_casadi.model.shared.shared_model`)
and builds its batched trim Functions, the point evaluator (generated C,
:func:`hsv_casadi.codegen.compiled`) and its single-point :class:`Trimmer` once, kept on the
model (:class:`WorkerContext`); a chunk's points (:class:`ChunkPoints`) are what every phase of
its trims reads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import hsv_casadi.codegen as codegen
from hsv_casadi.model.shared import shared_model
from hsv_casadi.model.vehicle import VehicleModel
from hsv_casadi.parameters import Vehicle
from hsv_casadi.sweep.evaluate import PointEvaluator
from hsv_casadi.sweep.feasibility import BatchedFeasibility
from hsv_casadi.sweep.grid import SweepSpec
from hsv_casadi.sweep.layout import INPUT
from hsv_casadi.trim import Trimmer, trimmer_for
from hsv_casadi.trim.batched import BatchedTrim


@dataclass
class VehicleTools:
    """What one vehicle needs, built once per worker (the single trim and the batched
    feasibility phase on first use)."""

    model: VehicleModel
    batched: BatchedTrim
    evaluator: PointEvaluator
    _trimmer: Trimmer | None = None
    _feasibility: BatchedFeasibility | None = None

    @property
    def trimmer(self) -> Trimmer:
        if self._trimmer is None:
            self._trimmer = trimmer_for(self.model)
        return self._trimmer

    @property
    def feasibility(self) -> BatchedFeasibility:
        if self._feasibility is None:
            self._feasibility = BatchedFeasibility(self.model, self.trimmer.fns)
        return self._feasibility


@dataclass
class WorkerContext:
    """A process's sweep tools: the model of a case (:func:`hsv_casadi.model.shared.shared_model`,
    keyed by the case's content) keeps its :class:`VehicleTools` (``model.derived``), one set per
    code-generation switch (:func:`hsv_casadi.codegen.enabled`).

    Keyed by content, not by model: a worker is sent the specification (the case's numbers),
    not a model, and finds the model it built for that case.
    """

    def for_vehicle(self, vehicle: Vehicle) -> VehicleTools:
        model = shared_model(vehicle, freestream="atmosphere")
        return model.derived(("sweep tools", codegen.enabled()),
                             lambda: VehicleTools(model, BatchedTrim.build(model), PointEvaluator(model)))


_CONTEXT: WorkerContext | None = None


def context() -> WorkerContext:
    """This process's WorkerContext (built on first use)."""
    global _CONTEXT
    if _CONTEXT is None:
        _CONTEXT = WorkerContext()
    return _CONTEXT


@dataclass(frozen=True, eq=False)
class ChunkPoints:
    """The points of a chunk as every phase of its trims reads them: the specification, the
    worker's tools, the grid's columns at the points (``mach``, ``altitude``, ``flight_path``,
    any swept value), the force scales k (N, 3), the model's p (N, n_p), the batched Functions' per-point inputs c
    (:data:`hsv_casadi.sweep.layout.INPUT`) and the normalised grid coordinates (N, d) that
    neighbours are found in."""

    spec: SweepSpec
    tools: VehicleTools
    cols: dict[str, np.ndarray]
    k: np.ndarray
    p: np.ndarray
    c: np.ndarray
    coords: np.ndarray

    @property
    def n(self) -> int:
        return len(self.coords)

    @property
    def model(self) -> VehicleModel:
        return self.tools.model

    @property
    def fixed_value(self) -> np.ndarray:
        """The fixed unknown's value at each point (internal units; zero with an objective)."""
        return self.c[:, INPUT["fixed"]]

    def columns_at(self, idx: np.ndarray) -> dict[str, np.ndarray]:
        """The grid's columns at the points ``idx`` of the chunk."""
        return {name: values[idx] for name, values in self.cols.items()}


__all__ = ["ChunkPoints", "VehicleTools", "WorkerContext", "context"]
