"""The controllers a simulation can fly, by kind: ``lqr``, ``mpc``, ``lpv-mpc``, ``nmpc`` or ``none``.

:func:`build_controller` builds them through the tracking-controller factory
``hsv_casadi.mpc.controller(kind, model, trim_point, schedule=..., settings=...)`` when the
package has it. Without it, ``mpc`` and ``nmpc`` are the existing
:func:`hsv_casadi.mpc.ocp` controllers (``method="linear"`` and ``"rti"``), which regulate
to the start trim (they track an alpha reference only: the h and V references are not
followed, see :class:`TrimRegulator`), and ``lqr`` and ``lpv-mpc`` are refused. ``none``
holds the trim's inputs (no controller: :func:`hsv_casadi.simulate.simulate` takes ``None``).

A controller :func:`~hsv_casadi.simulate.simulate` flies is anything with ``dt`` [s],
``reset()`` and ``step(x, reference)`` returning an object with ``u``, ``solve_time`` [s] and,
optionally, ``status`` ("ok" when absent); an optional ``name`` labels the run.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from hsv_casadi.errors import InputError
from hsv_casadi.model.vehicle import VehicleModel
from hsv_casadi.trim.result import TrimPoint

if TYPE_CHECKING:
    from hsv_casadi.mpc.ocp import Controller

#: The kinds a simulation can be flown with (``--controller``).
KINDS = ("lqr", "mpc", "lpv-mpc", "nmpc", "none")
#: What the existing ocp controllers stand in for until the tracking factory is there.
_OCP_METHODS = {"mpc": "linear", "nmpc": "rti"}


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


class TrimRegulator:
    """An existing :func:`~hsv_casadi.mpc.ocp` controller regulating to its trim: it is stepped
    without a reference (its alpha reference is the trim's), so the h and V references of a
    maneuver are not tracked."""

    def __init__(self, inner: Controller, kind: str) -> None:
        self.inner, self.kind = inner, kind
        self.name = f"{kind} (ocp method={inner.method!r}, regulating to the start trim)"

    @property
    def dt(self) -> float:
        return self.inner.dt

    def reset(self) -> None:
        self.inner.reset()

    def step(self, x: np.ndarray, reference: Mapping[str, float]) -> ControllerStep:
        return self.inner.step(x)


def build_controller(kind: str, model: VehicleModel, trim_point: TrimPoint, *, dt: float,
                     schedule: Any = None) -> SimulatedController | None:
    """The controller of ``kind`` (:data:`KINDS`) about ``trim_point``, sampling every ``dt`` [s]
    (None for ``"none"``: hold the trim's inputs). See the module docstring."""
    if kind not in KINDS:
        raise InputError(f"controller {kind!r}: unknown; use one of {', '.join(KINDS)}", argument="controller")
    if kind == "none":
        return None
    import hsv_casadi.mpc as mpc_package  # loaded when a controller is built
    from hsv_casadi.mpc.ocp import ocp
    from hsv_casadi.mpc.settings import DEFAULT_SETTINGS

    factory = getattr(mpc_package, "controller", None)
    settings = replace(DEFAULT_SETTINGS, dt=dt)
    if callable(factory):
        built: SimulatedController = factory(kind, model, trim_point, schedule=schedule, settings=settings)
        return built
    if kind in _OCP_METHODS:
        return TrimRegulator(ocp(model, trim_point, settings, method=_OCP_METHODS[kind]), kind)  # type: ignore[arg-type]
    raise InputError(f"controller {kind!r} needs the tracking controllers (hsv_casadi.mpc.controller), which this "
                     "installation does not have; use mpc, nmpc or none", argument="controller")


__all__ = ["KINDS", "ControllerStep", "SimulatedController", "TrimRegulator", "build_controller"]
