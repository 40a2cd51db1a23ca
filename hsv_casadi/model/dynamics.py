"""Longitudinal rigid-body equations of motion (paper Eqs. 63-66), body axes.

Chavez & Schmidt (1994), Eqs. (63)-(66) as restated in docs/model/04-dynamics.md §1; axes and
signs of docs/model/01-geometry-aero.md §1.

States h [ft], u [ft/s] (body-axis forward speed), alpha [rad], theta [rad], q [rad/s].
The body-axis downward speed is w = u tan(alpha) and the speed V = u / cos(alpha); the
paper's linearisation (Eqs. 67-71, docs/model/04-dynamics.md §2) replaces these by u0 = V and drops w0, cos/sin theta0
terms, which the model keeps exactly.
"""

from __future__ import annotations

from typing import Any

import casadi as ca


def speed_from_state(u: Any, alpha: Any) -> Any:
    """Airspeed V = u / cos(alpha) [ft/s] (no wind)."""
    return u / ca.cos(alpha)


def rigid_body_rates(u: Any, alpha: Any, theta: Any, q: Any, X: Any, Z: Any, M: Any,
                     mass: Any, Iyy: Any, g: float) -> tuple[Any, Any, Any, Any, Any]:
    """(h_dot, u_dot, alpha_dot, theta_dot, q_dot) from Eqs. (63)-(66).

    h_dot = V sin(theta - alpha)                        (63)
    m (u_dot + w q) = X - m g sin(theta)                (64)
    m (w_dot - u q) = Z + m g cos(theta)                (65)
    Iyy q_dot = M                                       (66)
    alpha = atan(w/u)  =>  alpha_dot = (u w_dot - w u_dot) / (u^2 + w^2).
    X, Z [lb/ft], M [ft*lb/ft], m [slug/ft], Iyy [slug*ft^2/ft], g [ft/s^2]; m and Iyy are
    entries of the model's p (graph symbols), g a constant.
    """
    m = mass
    w = u * ca.tan(alpha)
    V = speed_from_state(u, alpha)
    h_dot = V * ca.sin(theta - alpha)
    u_dot = X / m - g * ca.sin(theta) - w * q
    w_dot = Z / m + g * ca.cos(theta) + u * q
    alpha_dot = (u * w_dot - w * u_dot) / (u**2 + w**2)
    return h_dot, u_dot, alpha_dot, q, M / Iyy
