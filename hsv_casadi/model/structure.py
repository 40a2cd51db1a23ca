"""The elastic bending mode (paper Eq. 72; docs/model/04-dynamics.md §1)."""

from __future__ import annotations

from typing import Any


def elastic_acceleration(eta: Any, eta_dot: Any, Q: Any, omega: Any, zeta: Any, m_bar: Any) -> Any:
    """eta_ddot = -omega1^2 eta - 2 zeta1 omega1 eta_dot + Q / m_bar   (Eq. 72) [1/s^2].

    Q [ft*lb/ft] is the generalized force of the mode (Q_A + Q_T + Q_E), m_bar its
    generalized mass [slug*ft^2/ft]; eta is handled like an angle (rad). omega1 [rad/s], zeta1
    and m_bar are entries of the model's p (graph symbols).
    """
    return -(omega**2) * eta - 2.0 * zeta * omega * eta_dot + Q / m_bar
