"""The controllers a simulation can fly, by kind: ``lqr``, ``mpc``, ``lpv-mpc``, ``nmpc`` or ``none``.

:func:`build_controller` builds them through the tracking-controller factory
:func:`hsv_casadi.mpc.controller` (docs/mpc.md, "Tracking controllers"), with the maneuver's
sample time; ``none`` holds the trim's inputs (no controller: :func:`hsv_casadi.simulate.simulate`
takes ``None``). The scheduled kinds (``lqr``, ``lpv-mpc``) need a schedule: given, or built by
:func:`schedule_for` over the maneuver's path.

A controller :func:`~hsv_casadi.simulate.simulate` flies is anything with ``dt`` [s],
``reset()`` and ``step(x, reference)`` returning an object with ``u``, ``solve_time`` [s] and,
optionally, ``status`` ("ok" when absent); an optional ``name`` labels the run.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, cast

import numpy as np

from hsv_casadi.errors import InputError
from hsv_casadi.flight import FlightCondition
from hsv_casadi.maneuver import Maneuver
from hsv_casadi.model.vehicle import VehicleModel
from hsv_casadi.mpc.controllers import Kind, controller
from hsv_casadi.mpc.settings import TrackingSettings
from hsv_casadi.names import SIMULATION_KINDS
from hsv_casadi.schedule import Schedule, schedule
from hsv_casadi.trim.result import TrimPoint

#: The kinds a simulation can be flown with (``--controller``).
KINDS = SIMULATION_KINDS
#: The kinds that take their model from a schedule.
SCHEDULED = ("lqr", "lpv-mpc")
#: The schedule's spacing around a maneuver's path: Mach and altitude [ft] (docs/schedule.md).
SCHEDULE_SPACING = (0.25, 2000.0)


class ControllerStep(Protocol):
    """What a controller's ``step`` returns."""

    @property
    def u(self) -> np.ndarray: ...

    @property
    def solve_time(self) -> float: ...


class SimulatedController(Protocol):
    """What :func:`~hsv_casadi.simulate.simulate` flies (see the module docstring)."""

    @property
    def dt(self) -> float: ...

    def reset(self) -> None: ...

    def step(self, x: np.ndarray, reference: Mapping[str, float]) -> ControllerStep: ...


def schedule_for(model: VehicleModel, maneuver: Maneuver, trim_point: TrimPoint, *,
                 workers: int | None = None) -> Schedule:
    """A schedule (Mach x altitude) covering the maneuver's reference path with one node of margin
    on every side, at :data:`SCHEDULE_SPACING`, trimmed as the start trim is (its objective), on
    ``workers`` processes (default: all cores; 1 inside a worker of its own)."""
    refs = maneuver.references_at(np.linspace(0.0, maneuver.duration, 201))
    mach = np.array([FlightCondition.from_velocity_altitude(v, h).mach for v, h in zip(refs["V"], refs["h"],
                                                                                     strict=True)])
    dm, dh = SCHEDULE_SPACING
    m_nodes = np.arange(np.floor(mach.min() / dm) - 1, np.ceil(mach.max() / dm) + 2) * dm
    h_nodes = np.arange(np.floor(refs["h"].min() / dh) - 1, np.ceil(refs["h"].max() / dh) + 2) * dh
    return schedule(model.vehicle, mach=m_nodes.tolist(), altitude=h_nodes.tolist(),
                    objective=trim_point.spec.objective if trim_point.spec.degrees_of_freedom else None,
                    workers=workers)


def build_controller(kind: str, model: VehicleModel, trim_point: TrimPoint, *, dt: float,
                     schedule: Schedule | None = None, maneuver: Maneuver | None = None) -> Any:
    """The controller of ``kind`` (:data:`KINDS`) about ``trim_point``, sampling every ``dt`` [s]
    (None for ``"none"``: hold the trim's inputs). The scheduled kinds take ``schedule``, or one
    built over ``maneuver``'s path (:func:`schedule_for`)."""
    if kind not in KINDS:
        raise InputError(f"controller {kind!r}: unknown; use one of {', '.join(KINDS)}", argument="controller")
    if kind == "none":
        return None
    if kind in SCHEDULED and schedule is None:
        if maneuver is None:
            raise InputError(f"controller {kind!r} needs a schedule (or the maneuver to build one over)",
                             argument="schedule")
        schedule = schedule_for(model, maneuver, trim_point)
    return controller(cast(Kind, kind), model, trim_point, schedule=schedule, settings=TrackingSettings(dt=dt))


__all__ = ["KINDS", "SCHEDULED", "SCHEDULE_SPACING", "ControllerStep", "SimulatedController", "build_controller",
           "schedule_for"]
