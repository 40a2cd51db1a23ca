"""The SCRAMjet: isentropic diffuser, Rayleigh combustor, isentropic internal nozzle, thrust.

Chavez & Schmidt (1994), Eqs. (17)-(25) and (37), as restated in
docs/model/02-engine.md §§5-8. Station 1 = diffuser inlet, 2 = combustor inlet, 3 = combustor
exit, e = engine exit. All Mach inversions take the supersonic branch.
"""

from __future__ import annotations

from typing import Any, NamedTuple

from hsv_casadi.model.gasdynamics import (
    area_ratio,
    isentropic_ratio,
    rayleigh_choke_value,
    rayleigh_G,
    supersonic_mach_from_area_ratio,
    supersonic_mach_from_rayleigh,
)
from hsv_casadi.parameters import Engine, Gas


class EngineState(NamedTuple):
    """Station values and the validity margins of one engine evaluation."""

    M2: Any
    P2: Any
    T2: Any
    M3: Any
    P3: Any
    T3: Any
    Me: Any
    Pe: Any
    Te: Any
    thrust: Any
    diffuser_start_margin: Any  #: A_D A(M1) - 1 > 0: the diffuser passes the flow supersonically
    choke_margin: Any  #: 1 - c / G(1) > 0: the combustor is not thermally choked
    diffuser_residual: Any  #: A(M2) / [A_D A(M1)] - 1 of the Newton inversion
    nozzle_residual: Any  #: A(Me) / [A_N A(M3)] - 1 of the Newton inversion


def engine_chain(M1: Any, P1: Any, T1: Any, A_D: Any, T0: Any, P_inf: Any, eng: Engine, gas: Gas) -> EngineState:
    """Diffuser, combustor, nozzle and thrust per unit width.

    Diffuser (Eqs. 17-19): A(M2) = A_D A(M1),  P2 = P1 r^(gamma/(gamma-1)),  T2 = T1 r,
    r = (1 + k M1^2)/(1 + k M2^2).
    Combustor (Eqs. 20-22): G(M3) = G(M2) + M2^2 T0 / [T2 (1 + gamma M2^2)^2] = c,
    P3 = P2 (1 + gamma M2^2)/(1 + gamma M3^2),  T3 = T2 [(1 + gamma M2^2)/(1 + gamma M3^2)]^2 (M3/M2)^2.
    Nozzle (Eqs. 23-25): A(Me) = A_N A(M3), isentropic Pe, Te.
    Thrust (Eq. 37): Th = [gamma Pe Me^2 + Pe - P_inf] A_e - [gamma P1 M1^2 + P1 - P_inf] A_e/(A_D A_N)
    [lb/ft], with A_e = A_e/b [ft]; T0 is the total-temperature rise [R].
    """
    g = gas.gamma
    pexp = g / (g - 1.0)

    diffuser_target = A_D * area_ratio(M1, g)
    M2, diffuser_residual = supersonic_mach_from_area_ratio(diffuser_target, g)
    r12 = isentropic_ratio(M1, M2, g)
    P2 = P1 * r12**pexp
    T2 = T1 * r12

    c2 = 1.0 + g * M2**2
    c = rayleigh_G(M2, g) + M2**2 * T0 / (T2 * c2**2)
    M3 = supersonic_mach_from_rayleigh(c, g)
    c3 = 1.0 + g * M3**2
    P3 = P2 * c2 / c3
    T3 = T2 * (c2 / c3) ** 2 * (M3 / M2) ** 2

    Me, nozzle_residual = supersonic_mach_from_area_ratio(eng.A_N * area_ratio(M3, g), g)
    r3e = isentropic_ratio(M3, Me, g)
    Pe = P3 * r3e**pexp
    Te = T3 * r3e

    exit_stream = (g * Pe * Me**2 + Pe - P_inf) * eng.A_e
    inlet_stream = (g * P1 * M1**2 + P1 - P_inf) * eng.A_e / (A_D * eng.A_N)
    return EngineState(
        M2, P2, T2, M3, P3, T3, Me, Pe, Te,
        thrust=exit_stream - inlet_stream,
        diffuser_start_margin=diffuser_target - 1.0,
        choke_margin=1.0 - c / rayleigh_choke_value(g),
        diffuser_residual=diffuser_residual,
        nozzle_residual=nozzle_residual,
    )


def thrust_loads(thrust: Any, hz: Any) -> tuple[Any, Any, Any, Any]:
    """Thrust loads (Table 3; docs/model/02-engine.md §8): X_T = Th, Z_T = 0, M_T = (h - zbar) Th, Q_T = 0.

    The thrust acts along +x through the apex, (h - zbar) [ft] below the mass centre; the
    thrust line does not rotate with eta.
    """
    return thrust, 0.0 * thrust, hz * thrust, 0.0 * thrust
