"""Region II: the external nozzle / afterbody exhaust plume (paper Eqs. 53-57).

Chavez & Schmidt (1994), Eqs. (53)-(57) as restated in docs/model/03-external-nozzle.md.
The afterbody pressure falls from the engine-exit pressure Pe to P_inf along the ramp,
p(s2) = Pe / [1 + (s2/l2)(Pe/P_inf - 1)] (Eq. 53); its integrals give the pressure-ratio
functions F(P) and J(P) of P = Pe/P_inf.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from hsv_casadi.parameters import ElasticMode, Geometry

#: |P - 1| below which the power series replaces the 0/0 direct formulas (docs/model/03-external-nozzle.md §3).
SERIES_SWITCH = 0.05
_SERIES_TERMS = 10


def plume_functions(P: Any) -> tuple[Any, Any]:
    """F(P) = P ln P / (P - 1) and J(P) = P/(P - 1) [1 - ln P / (P - 1)] (docs/model/03-external-nozzle.md §3).

    Both are 0/0 at P = 1 (removable). For |P - 1| < 0.05 the series
    F = 1 + sum (-1)^(n+1) e^n / (n (n+1)),  J = 1/2 + sum (-1)^(n+1) e^n / ((n+1)(n+2)),
    e = P - 1, ten terms (truncation < 1e-13), is selected by a conditional node. The direct
    branch gets a substituted safe P there so that neither branch, nor its AD derivative,
    is ever evaluated at 0/0 (casadi evaluates and differentiates both branches).
    """
    e = P - 1.0
    near = ca.fabs(e) < SERIES_SWITCH
    P_safe = ca.if_else(near, 1.0 + 2.0 * SERIES_SWITCH, P)
    e_safe = P_safe - 1.0
    lnP = ca.log(P_safe)
    F_direct = P_safe * lnP / e_safe
    J_direct = P_safe / e_safe * (1.0 - lnP / e_safe)

    F_series = 1.0
    J_series = 0.5
    for n in range(1, _SERIES_TERMS + 1):
        sign = 1.0 if n % 2 else -1.0
        F_series += sign * e**n / (n * (n + 1))
        J_series += sign * e**n / ((n + 1) * (n + 2))
    return ca.if_else(near, F_series, F_direct), ca.if_else(near, J_series, J_direct)


def exhaust_loads(Pe: Any, P_inf: Any, eta: Any, geo: Geometry, el: ElasticMode, *,
                  x_cg: Any = None) -> tuple[Any, Any, Any, Any]:
    """Exhaust X_E, Z_E, M_E, Q_E (Eqs. 54-57) [lb/ft, lb/ft, ft*lb/ft, ft*lb/ft].

    X_E = P_inf l2 F sin tau2',  Z_E = -P_inf l2 F cos tau2',
    M_E = P_inf [l2 r2 F - l2^2 J],  r2 = (h - zbar) sin tau2' - (L1 - xbar) cos tau2',
    Q_E = dtau2 P_inf l2^2 J,  with tau2' = tau2 + dtau2 eta (the elastic rotation enters r2).
    ``x_cg``: xbar [ft], default the geometry's (it may be a graph symbol, the model's p).
    """
    F, J = plume_functions(Pe / P_inf)
    l2 = geo.l2
    tau2 = geo.tau2 + el.dtau2 * eta
    r2 = (geo.height - geo.z_cg) * ca.sin(tau2) - (geo.L1 - (geo.x_cg if x_cg is None else x_cg)) * ca.cos(tau2)
    X_E = P_inf * l2 * F * ca.sin(tau2)
    Z_E = -P_inf * l2 * F * ca.cos(tau2)
    M_E = P_inf * (l2 * r2 * F - l2**2 * J)
    Q_E = el.dtau2 * P_inf * l2**2 * J
    return X_E, Z_E, M_E, Q_E
