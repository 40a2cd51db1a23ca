"""Closed- and open-loop simulation on the NONLINEAR model, for examples, tests and benchmarks.

The plant is ``model.f`` integrated by RK4 at a finer step than the controller's
(``substeps`` RK4 steps per sample, :func:`~hsv_casadi.mpc.discretize.discretize`), with
its own parameters (``p_plant``: e.g. k_aero = 0.9 while the controller assumes 1). The
controller sees the full state at each sample and holds its control over the sample
(zero-order hold). Every validity margin of ``model.constraints`` is evaluated at every
sample (state and the control applied from it), in one mapped call.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from hsv_casadi.frozen import frozen_array
from hsv_casadi.model.vehicle import CONTROLS, STATES, VehicleModel
from hsv_casadi.mpc.discretize import step_function


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated run, internal units: K samples of dt [s]."""

    t: np.ndarray  #: sample times [s], K + 1
    x: np.ndarray  #: states (K + 1) x 7 [h ft, u ft/s, alpha rad, theta rad, q rad/s, eta -, eta_dot 1/s]
    u: np.ndarray  #: controls applied K x 3 [delta rad, A_D -, T0 R]
    margins: np.ndarray  #: validity margins at (x_k, u_k), K x len(margin_names) (>= 0 valid)
    margin_names: tuple[str, ...]
    solve_times: np.ndarray  #: controller wall time per sample [s] (empty for open loop)
    p_plant: np.ndarray
    alpha_ref: np.ndarray  #: commanded alpha per sample [rad], K + 1

    def __post_init__(self) -> None:
        for name in ("t", "x", "u", "margins", "solve_times", "p_plant", "alpha_ref"):
            object.__setattr__(self, name, frozen_array(getattr(self, name)))

    def state(self, name: str) -> np.ndarray:
        return self.x[:, STATES.index(name)]

    def control(self, name: str) -> np.ndarray:
        return self.u[:, CONTROLS.index(name)]


def _plant(model: VehicleModel, dt: float, substeps: int) -> Any:
    return step_function(model, dt, substeps)


def _finish(model: VehicleModel, t: np.ndarray, X: np.ndarray, U: np.ndarray, times: list[float],
            p: np.ndarray, aref: np.ndarray) -> Trajectory:
    K = U.shape[0]
    g = np.asarray(model.constraints.map(K)(X[:K].T, U.T, p), dtype=float).T
    return Trajectory(t, X, U, g, model.constraint_names, np.array(times), p, aref)


def closed_loop(model: VehicleModel, controller: Any, x0: Any, duration: float, *, p_plant: Any = None,
                substeps: int = 4, reference: Callable[[float], Mapping[str, float]] | None = None) -> Trajectory:
    """Run ``controller.step(x, reference(t))`` against the nonlinear plant for ``duration`` [s]."""
    dt = controller.dt
    K = round(duration / dt)
    p = np.asarray(controller.p if p_plant is None else p_plant, dtype=float)
    F = _plant(model, dt, substeps)
    X = np.zeros((K + 1, len(STATES)))
    U = np.zeros((K, len(CONTROLS)))
    X[0] = np.asarray(x0, dtype=float)
    times: list[float] = []
    aref = np.full(K + 1, float(controller.trim_point.alpha))
    for k in range(K):
        ref = reference(k * dt) if reference is not None else None
        if ref:
            aref[k] = ref["alpha"]
        step = controller.step(X[k], ref)
        U[k] = step.u
        times.append(step.solve_time)
        X[k + 1] = np.asarray(F(X[k], U[k], p), dtype=float).ravel()
    aref[K] = aref[K - 1]
    return _finish(model, np.arange(K + 1) * dt, X, U, times, p, aref)


def open_loop(model: VehicleModel, x0: Any, u: Any, duration: float, dt: float, *, p: Any,
              substeps: int = 4) -> Trajectory:
    """The nonlinear plant from ``x0`` with the control held at ``u`` (e.g. the trim's)."""
    K = round(duration / dt)
    p = np.asarray(p, dtype=float)
    F = _plant(model, dt, substeps).mapaccum(K)
    U = np.tile(np.asarray(u, dtype=float).ravel(), (K, 1))
    traj = np.asarray(F(np.asarray(x0, dtype=float), U.T, p), dtype=float).T
    X = np.vstack([np.asarray(x0, dtype=float)[None, :], traj])
    return _finish(model, np.arange(K + 1) * dt, X, U, [], p, np.full(K + 1, np.nan))
