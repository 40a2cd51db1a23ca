"""``simulate(model, controller, maneuver)``: fly a maneuver on the nonlinear plant.

The run starts from the trim at the maneuver's start condition (``hsv.trim`` with the
maneuver's specification, or ``trim_point``), the maneuver's perturbation added to its state.
At each sample t_k = k dt the controller sees the full state and the references
``maneuver.reference(t_k)`` with their rates (``h_dot``, ``V_dot``:
:meth:`~hsv_casadi.maneuver.Maneuver.reference_rates_at`, for feedforward) and returns the
input, held over the sample (zero-order hold);
the plant (:mod:`hsv_casadi.simulate.plant`) integrates the sample by ``maneuver.substeps``
RK4 steps with its own parameters (``params={"k_aero": 0.9}``, the others the trim's).

Before the run, the sample time is checked at the start trim
(:func:`~hsv_casadi.mpc.discretize.check_sample_time`: an RK4 substep must follow the fastest
mode), and a controller's own ``dt`` must equal the maneuver's (both bad input).

The plant's limits are evaluated at every sample. The first sample where one is negative
(or the state is not finite) ends the run: there the model is no longer physics
(docs/conventions.md, "Validity"). The Dataset still covers the whole time axis (NaN and
status ``not-simulated`` after the stop, so runs stack) and is marked ``valid = "no"`` with
the time, the limit and its value (:mod:`hsv_casadi.simulate.history`). A controller that
raises :class:`~hsv_casadi.errors.PhysicsError` (no solution) holds its previous input for
that sample, its status the reason.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

import numpy as np

from hsv_casadi.codegen import BufferedCall
from hsv_casadi.errors import InputError, PhysicsError
from hsv_casadi.linearize import linearize
from hsv_casadi.maneuver import Maneuver
from hsv_casadi.model.params import parameter_vector
from hsv_casadi.model.vehicle import CONTROLS, STATES, VehicleModel
from hsv_casadi.mpc.blas import single_threaded_blas
from hsv_casadi.mpc.discretize import check_sample_time
from hsv_casadi.simulate.controllers import SimulatedController
from hsv_casadi.simulate.history import NOT_SIMULATED, Run, history
from hsv_casadi.simulate.plant import plant_functions
from hsv_casadi.trim import TrimPoint, trim

if TYPE_CHECKING:
    import xarray as xr

#: progress(done, total): called after every sample with the samples done and their number.
Progress = Callable[[int, int], None]


def start_trim(model: VehicleModel, maneuver: Maneuver) -> TrimPoint:
    """The trim at the maneuver's start; PhysicsError (no answer) when it does not converge."""
    tp = trim(model, maneuver.condition(), maneuver.trim_spec(model.vehicle))
    if not tp.converged:
        raise PhysicsError(f"no trim at the maneuver's start ({maneuver.condition().describe()}): {tp.reason}",
                           limit="trim")
    return tp


def simulate(model: VehicleModel, controller: SimulatedController | None, maneuver: Maneuver, *,
             params: Mapping[str, float] | None = None, progress: Progress | None = None,
             trim_point: TrimPoint | None = None, plant_model: VehicleModel | None = None) -> xr.Dataset:
    """Fly ``maneuver`` on the nonlinear plant of ``model`` with ``controller`` (None: hold the
    trim's inputs); returns the time history as an ``xarray.Dataset`` (see the module docstring
    and :func:`hsv_casadi.simulate.history.history`).

    ``params``: the plant's parameters by name (``model.p_names``, e.g. ``{"k_aero": 0.9}``), the
    others the start trim's; ``progress``: :data:`Progress`; ``trim_point``: the start trim, if
    already computed (else it is trimmed here); ``plant_model``: the plant's own model where its
    vehicle differs from the controller's in what p does not hold (its geometry, its engine: the
    vehicle parameters mass, Iyy, x_cg, omega, zeta and m_bar are entries of p, given in
    ``params``), built with the same freestream mode; it starts from the same state and its graph
    runs on CasADi's virtual machine (a graph per vehicle is not worth compiling). The samples
    run under one hold of BLAS at one thread, process-wide (docs/simulate.md §2).
    """
    if not isinstance(maneuver, Maneuver):
        raise InputError(f"maneuver = {maneuver!r}: a Maneuver (hsv.load_maneuver)", argument="maneuver")
    dt, K = maneuver.dt, maneuver.samples
    plant_functions(model, dt, maneuver.substeps, generated=False)  # refuses a fixed-freestream model first
    own = plant_model if plant_model is not None and plant_model is not model else None
    if own is not None:
        plant_functions(own, dt, maneuver.substeps, generated=False)
    tp = start_trim(model, maneuver) if trim_point is None else trim_point
    # the plant's p: its own vehicle's parameters (those of its own model, if given), the start
    # trim's force scales, then what ``params`` names
    base = np.asarray(tp.p, dtype=float) if own is None else np.concatenate([own.default_p()[:-3], tp.p[-3:]])
    p = parameter_vector(own or model, params, base=base)
    check_sample_time(linearize(model, tp), dt, maneuver.substeps)
    plant = plant_functions(own or model, dt, maneuver.substeps, generated=own is None)
    if controller is not None:
        c_dt = float(getattr(controller, "dt", math.nan))
        if not math.isclose(c_dt, dt, rel_tol=1e-9, abs_tol=0.0):
            raise InputError(f"controller: it samples every {c_dt:g} s, the maneuver every {dt:g} s; build it with "
                             f"dt = {dt:g} s", argument="controller")
        controller.reset()
    times = maneuver.times()
    refs = maneuver.references_at(times)
    commanded = {**refs, **maneuver.reference_rates_at(times)}  # what the controller sees: with the rates
    n_lim = len(plant.limit_names)
    X = np.full((K + 1, len(STATES)), np.nan)
    U = np.full((K + 1, len(CONTROLS)), np.nan)
    G = np.full((K + 1, n_lim), np.nan)
    step_time = np.full(K + 1, np.nan)
    status = np.full(K + 1, NOT_SIMULATED, dtype=object)
    X[0] = maneuver.initial_state(tp.x)
    u_prev = np.asarray(tp.u, dtype=float)
    violation: tuple[float, str, float] | None = None
    sample = BufferedCall(plant.sample)  # called every sample: its results without DM conversions
    wall = time.perf_counter()
    last = 0
    # BLAS at one thread for the whole flight, process-wide (docs/simulate.md §2): the controllers'
    # steps hold it each, which costs a step 4-16 us; nested in this hold, nothing
    with single_threaded_blas():
        for k in range(K + 1):
            x = X[k]
            last = k
            if controller is None:
                u, status[k] = u_prev, "ok"
            elif k == K:  # the last sample: no step follows it, the input is the one held into it
                u, status[k] = u_prev, "held"
            else:
                ref = {name: float(values[k]) for name, values in commanded.items()}
                try:
                    out = controller.step(x, ref)
                    u, step_time[k] = np.asarray(out.u, dtype=float).ravel(), float(out.solve_time)
                    status[k] = str(getattr(out, "status", "ok"))
                except PhysicsError as exc:
                    u, status[k] = u_prev, f"failed: {exc}"
            U[k] = u
            x_next = np.full(len(STATES), np.nan)
            if np.all(np.isfinite(x)) and np.all(np.isfinite(u)):
                g, x_next = sample(x, u, p)
                G[k] = g
            broken = ~(G[k] >= 0.0)
            if not np.all(np.isfinite(x)):
                violation = (float(times[k]), "state", math.nan)
            elif np.any(broken):
                j = int(np.argmax(broken))
                violation = (float(times[k]), plant.limit_names[j], float(G[k, j]))
            if progress is not None:
                progress(k + 1, K + 1)
            if violation is not None:
                break
            if k < K:
                X[k + 1] = x_next
            u_prev = u
    n = last + 1
    Y = np.full((K + 1, 5), np.nan)
    rows = np.flatnonzero(np.all(np.isfinite(X[:n]), axis=1) & np.all(np.isfinite(U[:n]), axis=1))
    if rows.size:
        mapped = plant.outputs.map(rows.size)(X[rows].T, U[rows].T, p)
        Y[rows] = np.column_stack([np.asarray(v, dtype=float).ravel() for v in mapped])
    run = Run(maneuver=maneuver, times=times, x=X, u=U, outputs=Y, limits=G, references=refs,
              step_time=step_time, status=status, p=p, p_names=model.p_names, plant=plant,
              controller=_name(controller), violation=violation, wall_time=time.perf_counter() - wall,
              case=model.vehicle.name)
    return history(run)


def _name(controller: SimulatedController | None) -> str:
    if controller is None:
        return "none (the trim's inputs held)"
    return str(getattr(controller, "name", type(controller).__name__))


__all__ = ["Progress", "simulate", "start_trim"]
