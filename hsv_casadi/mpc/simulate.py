"""Closed- and open-loop simulation on the NONLINEAR model, for examples, tests and benchmarks.

The plant is ``model.f`` integrated by RK4 at a finer step than the controller's
(``substeps`` RK4 steps per sample, :func:`~hsv_casadi.mpc.discretize.step_function`), with
its own parameters, given by name (``params={"k_aero": 0.9}`` while the controller assumes 1;
:func:`~hsv_casadi.model.params.parameter_vector`). The controller sees the full state at each
sample and holds its input over the sample (zero-order hold). Every validity margin of
``model.constraints`` is evaluated at every sample (state and the input applied from it), in
one mapped call.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from hsv_casadi.codegen import BufferedCall
from hsv_casadi.frozen import frozen_array
from hsv_casadi.model.params import parameter_vector
from hsv_casadi.model.vehicle import CONTROLS, STATES, VehicleModel
from hsv_casadi.mpc.blas import single_threaded_blas
from hsv_casadi.mpc.discretize import step_function
from hsv_casadi.trim.result import TrimPoint


class Sample(Protocol):
    """What a controller's step returns (e.g. :class:`~hsv_casadi.mpc.ocp.MPCStep`): ``u``, the
    input to apply now, and ``solve_time`` [s]."""

    @property
    def u(self) -> np.ndarray: ...

    @property
    def solve_time(self) -> float: ...


class SampledController(Protocol):
    """What :func:`closed_loop` runs (the controllers of :mod:`hsv_casadi.mpc.ocp`, or any alike):
    its sample time ``dt`` [s], the parameter vector ``p`` it assumes, the ``trim_point`` it
    works about, and ``step(x, reference)``."""

    @property
    def dt(self) -> float: ...

    @property
    def p(self) -> np.ndarray: ...

    @property
    def trim_point(self) -> TrimPoint: ...

    def step(self, x: np.ndarray, reference: Mapping[str, float] | None = None) -> Sample: ...


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated run, internal units: K samples of dt [s]."""

    t: np.ndarray  #: sample times [s], K + 1
    x: np.ndarray  #: states (K + 1) x 7 [h ft, u ft/s, alpha rad, theta rad, q rad/s, eta -, eta_dot 1/s]
    u: np.ndarray  #: inputs applied K x 3 [delta rad, A_D -, T0 R]
    margins: np.ndarray  #: validity margins at (x_k, u_k), K x len(margin_names) (>= 0 valid)
    margin_names: tuple[str, ...]
    solve_times: np.ndarray  #: controller wall time per sample [s] (empty for open loop)
    p: np.ndarray  #: the plant's parameter vector
    p_names: tuple[str, ...]  #: the names of its entries (``model.p_names``)
    alpha_ref: np.ndarray  #: commanded alpha per sample [rad], K + 1

    def __post_init__(self) -> None:
        for name in ("t", "x", "u", "margins", "solve_times", "p", "alpha_ref"):
            object.__setattr__(self, name, frozen_array(getattr(self, name)))

    @property
    def params(self) -> dict[str, float]:
        """The plant's parameters by name (``{"k_aero": 0.9, ...}``)."""
        return dict(zip(self.p_names, (float(v) for v in self.p), strict=True))

    def state(self, name: str) -> np.ndarray:
        """The time series of the state ``name`` (``"alpha"``, ...), K + 1 samples."""
        return self.x[:, STATES.index(name)]

    def input(self, name: str) -> np.ndarray:
        """The time series of the input ``name`` (``"delta"``, ``"A_D"``, ``"T0"``), K samples."""
        return self.u[:, CONTROLS.index(name)]


def _finish(model: VehicleModel, t: np.ndarray, X: np.ndarray, U: np.ndarray, times: list[float],
            p: np.ndarray, aref: np.ndarray) -> Trajectory:
    K = U.shape[0]
    g = np.asarray(model.constraints.map(K)(X[:K].T, U.T, p), dtype=float).T
    return Trajectory(t, X, U, g, model.constraint_names, np.array(times), p, model.p_names, aref)


def closed_loop(model: VehicleModel, controller: SampledController, x0: npt.ArrayLike, duration: float, *,
                params: Mapping[str, float] | None = None, substeps: int = 4,
                reference: Callable[[float], Mapping[str, float]] | None = None) -> Trajectory:
    """Run ``controller.step(x, reference(t))`` against the nonlinear plant for ``duration`` [s].

    ``params``: the plant's parameters by name (``model.p_names``), the others the controller's
    own (``controller.p``, its trim's). The samples run under one hold of BLAS at one thread,
    process-wide (:func:`hsv_casadi.mpc.blas.single_threaded_blas`; docs/simulate.md §2).
    """
    dt = controller.dt
    K = round(duration / dt)
    p = parameter_vector(model, params, base=controller.p)
    F = BufferedCall(step_function(model, dt, substeps))  # every sample: no DM conversions
    X = np.zeros((K + 1, len(STATES)))
    U = np.zeros((K, len(CONTROLS)))
    X[0] = np.asarray(x0, dtype=float)
    times: list[float] = []
    aref = np.full(K + 1, float(controller.trim_point.alpha))
    with single_threaded_blas():  # once for the run: a step's own hold nested in it sets nothing
        for k in range(K):
            ref = reference(k * dt) if reference is not None else None
            if ref and "alpha" in ref:
                aref[k] = ref["alpha"]
            step = controller.step(X[k], ref)
            U[k] = step.u
            times.append(step.solve_time)
            X[k + 1] = F(X[k], U[k], p)[0]
    aref[K] = aref[K - 1]
    return _finish(model, np.arange(K + 1) * dt, X, U, times, p, aref)


def open_loop(model: VehicleModel, x0: npt.ArrayLike, u: npt.ArrayLike, duration: float, dt: float, *,
              params: Mapping[str, float] | None = None, substeps: int = 4) -> Trajectory:
    """The nonlinear plant from ``x0`` with the input held at ``u`` (e.g. the trim's).

    ``params``: the plant's parameters by name, the others ``model.default_p()`` (1 for the
    force scales; the case's nominal freestream in fixed mode).
    """
    K = round(duration / dt)
    p = parameter_vector(model, params)
    F = step_function(model, dt, substeps).mapaccum(K)
    U = np.tile(np.asarray(u, dtype=float).ravel(), (K, 1))
    traj = np.asarray(F(np.asarray(x0, dtype=float), U.T, p), dtype=float).T
    X = np.vstack([np.asarray(x0, dtype=float)[None, :], traj])
    return _finish(model, np.arange(K + 1) * dt, X, U, [], p, np.full(K + 1, np.nan))
