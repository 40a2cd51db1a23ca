"""The elastic bending mode (paper Eq. 72; docs/model/04-dynamics.md §1)."""

from __future__ import annotations

from typing import Any

from hsv_casadi.parameters import ElasticMode


def elastic_acceleration(eta: Any, eta_dot: Any, Q: Any, el: ElasticMode) -> Any:
    """eta_ddot = -omega1^2 eta - 2 zeta1 omega1 eta_dot + Q / m_bar   (Eq. 72) [1/s^2].

    Q [ft*lb/ft] is the generalized force of the mode (Q_A + Q_T + Q_E), m_bar its
    generalized mass [slug*ft^2/ft]; eta is handled like an angle (rad).
    """
    return -(el.omega**2) * eta - 2.0 * el.zeta * el.omega * eta_dot + Q / el.m_bar
