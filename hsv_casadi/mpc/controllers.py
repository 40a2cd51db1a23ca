"""One interface for the controllers that fly the vehicle, and the factory that builds them.

``controller(kind, model, trim_point, *, schedule=None, settings=None)`` returns a
:class:`TrackingController`: ``step(x, reference)`` gives the input to apply now as an
:class:`~hsv_casadi.mpc.ocp.MPCStep` (``u``, ``solve_time`` [s], ``status``: ``"ok"`` or the
solver's words), following ``reference = {"h": ft, "V": ft/s, "gamma": rad}`` (missing keys:
the trim's values). The kinds (:mod:`hsv_casadi.mpc.tracking`, docs/mpc.md):

* ``"lqr"``: gain-scheduled LQR with integral action (gains at the schedule's nodes; one gain
  at the trim without a schedule);
* ``"mpc"``: linear MPC about the trim;
* ``"lpv-mpc"``: MPC on the schedule's model and trim at the current Mach and altitude (needs
  ``schedule``);
* ``"nmpc"``: real-time-iteration NMPC on the nonlinear model.

``schedule``: anything with ``at(mach, altitude) -> point`` with ``x``, ``u``, ``A``, ``B``
(:class:`hsv_casadi.schedule.Schedule`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy.typing as npt

from hsv_casadi.errors import InputError
from hsv_casadi.model.vehicle import VehicleModel
from hsv_casadi.mpc.ocp import MPCStep
from hsv_casadi.mpc.settings import DEFAULT_TRACKING_SETTINGS, TrackingSettings
from hsv_casadi.mpc.tracking import LinearTrackingMPC, ScheduledLQR, ScheduleLike, TrackingMPC
from hsv_casadi.names import CONTROLLER_KINDS, Kind
from hsv_casadi.trim.result import TrimPoint

KINDS = CONTROLLER_KINDS


@runtime_checkable
class TrackingController(Protocol):
    """What every controller of :func:`controller` is (and what ``hsv.simulate`` runs)."""

    @property
    def name(self) -> str: ...

    @property
    def dt(self) -> float: ...

    def reset(self) -> None: ...

    def step(self, x: npt.ArrayLike, reference: Mapping[str, float] | None = None) -> MPCStep: ...


def controller(kind: Kind, model: VehicleModel, trim_point: TrimPoint, *, schedule: ScheduleLike | None = None,
               settings: TrackingSettings | None = None) -> TrackingController:
    """A tracking controller of ``kind`` built at ``trim_point`` (see the module docstring)."""
    if kind not in KINDS:
        raise InputError(f"controller: unknown kind {kind!r}; use {', '.join(map(repr, KINDS))}", argument="kind")
    s = DEFAULT_TRACKING_SETTINGS if settings is None else settings
    if kind == "lqr":
        return ScheduledLQR(model, trim_point, s, schedule)
    if kind == "mpc":
        return LinearTrackingMPC(model, trim_point, s)
    if kind == "lpv-mpc":
        if schedule is None:
            raise InputError("controller('lpv-mpc'): the LPV MPC takes its models from a schedule; give schedule=",
                             argument="schedule")
        return TrackingMPC(model, trim_point, s, schedule)
    return TrackingMPC(model, trim_point, s, schedule, nonlinear=True)
