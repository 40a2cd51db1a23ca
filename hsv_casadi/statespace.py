"""The paper's linear state-space model, Eqs. (73)-(81), and the exact Jacobian beside it.

Chavez & Schmidt (1994), Eqs. (73)-(81) as restated in docs/model/04-dynamics.md §§3-5.

``paper_state_space`` builds A_ss and B_ss exactly as Chavez & Schmidt (1994) do, from the
total stability and control derivatives: x = [dh, du, dalpha, dtheta, dq, dtau1 deta,
dtau1 deta_dot], u = [ddelta, dA_D, dT0],

    x_dot = [T1] x + [T2] F,   F = [c1 S_.1 | S] [T3] x + [S_c] u     (Eqs. 73, 76)
    A_ss = [T1] + [T2] [c1 S_.1 | S] [T3],   B_ss = [T2] [S_c]      (Eqs. 80, 81)

with c1 = -M_inf g / (2 R T_inf) (Eq. 78, hydrostatic dP/dh) and u0 = M_inf a_inf.

How it differs from ``nonlinear_state_space`` (df/dx, df/du of the full graph at the same
point, in the same coordinates):

* altitude: the paper's h column is c1 times the Mach column (every Mach effect scaled as if
  altitude changed only q_inf); the fixed-freestream graph has no altitude dependence
  (zero h column) and the atmosphere graph has the exact US 1976 one;
* kinematics: the paper drops w0 q, uses -g for -g cos(theta0), 1/(m u0) for the alpha_dot
  force coefficient and ignores g sin(theta0)/u0; the graph keeps them, with u the body-axis
  speed (V = u / cos alpha);
* equilibrium: the paper's point is not an equilibrium (it lifts 2.4 times the weight,
  docs/model/00-summary.md §9), so the graph's alpha_dot row carries the nonzero u_dot, w_dot
  terms of d[(u w_dot - w u_dot)/V^2] that the paper's perturbation equations omit.

The q_dot and eta_ddot rows, which have no kinematic terms, agree to round-off in the q,
theta, eta and eta_dot columns; their u column agrees after the factor dV/du = 1/cos(alpha0),
and their alpha column differs by the Mach change M tan(alpha0) dF/dM that a change of alpha
at constant body-axis u implies (tested).
"""

from __future__ import annotations

import math

import numpy as np

from hsv_casadi.derivatives import Derivatives
from hsv_casadi.errors import FreestreamModeError
from hsv_casadi.flight import FreestreamMode
from hsv_casadi.linearize import PAPER_STATE_SPACE, LinearModel, jacobian_model
from hsv_casadi.model.vehicle import VehicleModel
from hsv_casadi.parameters import EvaluationPoint, Vehicle

PAPER_STATES = ("h", "u", "alpha", "theta", "q", "dtau1_eta", "dtau1_eta_dot")
PAPER_STATE_UNITS = ("ft", "ft/s", "rad", "rad", "rad/s", "rad", "rad/s")


def altitude_factor(vehicle: Vehicle, point: EvaluationPoint) -> float:
    """c1 = (M_inf / 2 P_inf) dP_inf/dh = -M_inf g / (2 R T_inf) [1/ft] (Eqs. 77-78)."""
    fs = point.freestream
    return -fs.mach * vehicle.mass.g / (2.0 * vehicle.gas.R * fs.temperature)


def paper_state_space(vehicle: Vehicle, derivatives: Derivatives) -> LinearModel:
    """A_ss, B_ss of Eqs. (79)-(81) from the total derivatives (internal units)."""
    point = derivatives.point
    m, Iyy, g = vehicle.mass.mass, vehicle.mass.Iyy, vehicle.mass.g
    el = vehicle.elastic
    fs = point.freestream
    u0 = fs.mach * fs.speed_of_sound
    T1 = np.zeros((7, 7))
    T1[0, 2], T1[0, 3] = -u0, u0
    T1[1, 3] = -g
    T1[2, 4] = T1[3, 4] = 1.0
    T1[5, 6] = 1.0
    T1[6, 5], T1[6, 6] = -el.omega**2, -2.0 * el.zeta * el.omega
    T2 = np.zeros((7, 4))
    T2[1, 0] = 1.0 / m
    T2[2, 1] = 1.0 / (m * u0)
    T2[4, 2] = 1.0 / Iyy
    T2[6, 3] = el.dtau1 / el.m_bar
    T3 = np.zeros((6, 7))
    T3[0, 0] = 1.0
    T3[1, 1] = 1.0 / fs.speed_of_sound
    T3[2, 2] = 1.0
    T3[3, 4] = 1.0
    T3[4, 5] = T3[5, 6] = 1.0 / el.dtau1
    S = derivatives.stability_matrix()
    c1 = altitude_factor(vehicle, point)
    SS = np.hstack([c1 * S[:, :1], S])
    A = T1 + T2 @ SS @ T3
    B = T2 @ derivatives.control_matrix()
    dtau1 = el.dtau1
    x0 = [0.0, u0 * math.cos(point.alpha), point.alpha, point.alpha, point.q, dtau1 * point.eta, dtau1 * point.eta_dot]
    return LinearModel(A, B, x0=np.array(x0), u0=np.array(point.controls.as_list()), state_names=PAPER_STATES,
                       state_units=PAPER_STATE_UNITS, coordinates=PAPER_STATE_SPACE,
                       description="Chavez & Schmidt (1994) Eqs. (73)-(81)")


def nonlinear_state_space(model: VehicleModel, point: EvaluationPoint, *, altitude: float = 0.0) -> LinearModel:
    """df/dx, df/du of the fixed-freestream graph at the paper's point, in the paper's coordinates.

    The point is taken as level (theta = alpha); x = [h, u = V cos(alpha), alpha, theta, q,
    eta, eta_dot] is mapped to the paper's [.., dtau1 eta, dtau1 eta_dot] by scaling the
    elastic rows and columns. ``altitude`` is irrelevant in the fixed-freestream graph.
    """
    if model.freestream_mode is not FreestreamMode.FIXED:
        raise FreestreamModeError("nonlinear_state_space compares with the paper's fixed-freestream model; "
                                  "build it with build_model(vehicle, freestream='fixed')")
    fs = point.freestream
    V = fs.mach * fs.speed_of_sound
    x = [altitude, V * np.cos(point.alpha), point.alpha, point.alpha, point.q, point.eta, point.eta_dot]
    p = model.default_p(fs.pressure, fs.temperature, fs.speed_of_sound)
    lin = jacobian_model(model, x, point.controls.as_list(), p)
    s = np.array([1, 1, 1, 1, 1, model.vehicle.elastic.dtau1, model.vehicle.elastic.dtau1])
    A = (s[:, None] * lin.A) / s[None, :]
    B = s[:, None] * lin.B
    x0 = s * lin.x0
    return LinearModel(A, B, x0=x0, u0=lin.u0, p=lin.p, xdot0=s * lin.xdot0, state_names=PAPER_STATES,
                       state_units=PAPER_STATE_UNITS, p_names=lin.p_names,
                       coordinates="exact Jacobian of the nonlinear graph, eta scaled by dtau1 as in the paper",
                       description="df/dx, df/du of the nonlinear graph (fixed freestream)")
