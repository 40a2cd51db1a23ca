"""Embedding the model in MPC: discrete models, forms for MPC tools, outputs, scaling, OCPs, export.

* :mod:`~hsv_casadi.mpc.discretize`: ``discretize(model, dt)`` (RK4 step F and its Jacobians),
  ``discretize_linear(lin, dt)`` (exact zero-order hold), ``check_sample_time(lin, dt)``;
* :mod:`~hsv_casadi.mpc.forms`: the model for acados, do-mpc, rockit/Opti;
* :mod:`~hsv_casadi.mpc.outputs`: named output Functions y(x, u, p) for path constraints;
* ``parameter_vector(model, params)`` (:mod:`hsv_casadi.model.params`), p from parameters by name;
* :mod:`~hsv_casadi.mpc.scaling`: scaled variables about a trim;
* :mod:`~hsv_casadi.mpc.settings`: ``MPCSettings`` (horizon, dt, weights, terminal cost, constraints);
* :mod:`~hsv_casadi.mpc.condense`: the multiple-shooting QP condensed in the inputs;
* :mod:`~hsv_casadi.mpc.ocp`: ``ocp(model, trim_point, settings, method=...)``, a ready
  linear, real-time-iteration or IPOPT MPC;
* :mod:`~hsv_casadi.mpc.tracking`, :mod:`~hsv_casadi.mpc.controllers`: ``controller(kind, model,
  trim_point, schedule=..., settings=...)``, altitude and speed tracking (LQR, linear MPC, LPV MPC,
  RTI NMPC) behind one ``TrackingController`` interface;
* :mod:`~hsv_casadi.mpc.simulate`: closed and open loop on the nonlinear plant;
* :mod:`~hsv_casadi.mpc.export`: serialized Functions, C with a Makefile, A/B as .mat and JSON.

User documentation: docs/mpc.md.
"""

from hsv_casadi.model.params import parameter_vector
from hsv_casadi.mpc.controllers import TrackingController, controller
from hsv_casadi.mpc.discretize import (
    DiscreteLinearModel,
    DiscreteModel,
    check_sample_time,
    discretize,
    discretize_linear,
)
from hsv_casadi.mpc.forms import AcadosFields, acados_model, dompc_model, dompc_rhs, rhs_function, symbols
from hsv_casadi.mpc.ocp import Controller, IpoptMPC, LinearMPC, MPCStep, NonlinearMPC, ocp
from hsv_casadi.mpc.outputs import OUTPUT_UNITS, output_function, output_functions
from hsv_casadi.mpc.scaling import Scaling, scaling
from hsv_casadi.mpc.settings import MPCSettings, TrackingSettings
from hsv_casadi.mpc.simulate import Trajectory, closed_loop, open_loop

__all__ = [
    "OUTPUT_UNITS",
    "AcadosFields",
    "Controller",
    "DiscreteLinearModel",
    "DiscreteModel",
    "IpoptMPC",
    "LinearMPC",
    "MPCSettings",
    "MPCStep",
    "NonlinearMPC",
    "Scaling",
    "TrackingController",
    "TrackingSettings",
    "Trajectory",
    "acados_model",
    "check_sample_time",
    "closed_loop",
    "controller",
    "discretize",
    "discretize_linear",
    "dompc_model",
    "dompc_rhs",
    "ocp",
    "open_loop",
    "output_function",
    "output_functions",
    "parameter_vector",
    "rhs_function",
    "scaling",
    "symbols",
]
