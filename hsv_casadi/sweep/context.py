"""What the phases of a chunk share: the worker's tools per vehicle, and the chunk's points.

A worker builds, per vehicle, the model, its batched trim Functions, the point evaluator
(generated C, :func:`hsv_casadi.codegen.compiled`) and its single-point :class:`Trimmer`
once (:class:`WorkerContext`); a chunk's points (:class:`ChunkPoints`) are what every phase of
its trims reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hsv_casadi.model.vehicle import VehicleModel, build_model
from hsv_casadi.parameters import Vehicle
from hsv_casadi.sweep.batched import BatchedTrim
from hsv_casadi.sweep.evaluate import PointEvaluator
from hsv_casadi.sweep.feasibility import BatchedFeasibility
from hsv_casadi.sweep.grid import SweepSpec, case_hash
from hsv_casadi.sweep.layout import INPUT
from hsv_casadi.trim import Trimmer, trimmer_for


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
            self._feasibility = BatchedFeasibility(self.model, self.trimmer.fns, self.batched.use_c)
        return self._feasibility


@dataclass
class WorkerContext:
    """Per-process cache of :class:`VehicleTools`, keyed by the case's hash."""

    use_c: bool = True
    tools: dict[str, VehicleTools] = field(default_factory=dict)

    def for_vehicle(self, vehicle: Vehicle) -> VehicleTools:
        key = case_hash(vehicle)
        t = self.tools.get(key)
        if t is None:
            model = build_model(vehicle, freestream="atmosphere")
            t = VehicleTools(model, BatchedTrim.build(model, use_c=self.use_c),
                             PointEvaluator(model, use_c=self.use_c))
            self.tools[key] = t
        return t


_CONTEXT: WorkerContext | None = None


def context(use_c: bool = True) -> WorkerContext:
    """This process's WorkerContext (built on first use)."""
    global _CONTEXT
    if _CONTEXT is None or _CONTEXT.use_c != use_c:
        _CONTEXT = WorkerContext(use_c)
    return _CONTEXT


@dataclass(frozen=True, eq=False)
class ChunkPoints:
    """The points of a chunk as every phase of its trims reads them: the specification, the
    worker's tools, the grid's columns at the points (``mach``, ``altitude``, ``flight_path``,
    any swept value), the force scales k (N, 3), the batched Functions' per-point inputs c
    (:data:`hsv_casadi.sweep.layout.INPUT`) and the normalised grid coordinates (N, d) that
    neighbours are found in."""

    spec: SweepSpec
    tools: VehicleTools
    cols: dict[str, np.ndarray]
    k: np.ndarray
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
