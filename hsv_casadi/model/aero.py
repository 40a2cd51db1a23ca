"""Region I: Newtonian fore-body, upper surface and control surface (paper Eqs. 7-13).

Chavez & Schmidt (1994), Eqs. (7)-(13) with the local flow angle of Fig. 5 as reconstructed
in docs/model/01-geometry-aero.md §§4-6. Body axes at the mass centre, x forward,
z down, moment positive nose-up; everything per unit width.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from hsv_casadi.parameters import ElasticMode, Gas, Geometry

#: Gauss-Legendre nodes for the fore-body integrals I0, I1. The integrand sin^2 theta_L(s1)
#: is a ratio of quadratics in s1 whose poles lie ~V/|q| away from the surface, so 16 nodes
#: reach round-off; at q = eta_dot = 0 it is constant and the rule is exact, as are its
#: first derivatives there (polynomials of degree <= 2 in s1).
FOREBODY_QUADRATURE_NODES = 16


def forebody_flow(V: Any, alpha: Any, q: Any, eta: Any, eta_dot: Any, s1: Any, geo: Geometry,
                  el: ElasticMode, *, x_cg: Any = None) -> tuple[Any, Any]:
    """Relative-wind components normal and tangential to the fore-body at s1 (docs/model/01-geometry-aero.md §4).

    v_n(s1) = V sin(alpha + tau) + q [(h - zbar) sin tau + (L1 - xbar) cos tau - s1] - dtau1 eta_dot s1
    v_t     = V cos(alpha + tau) + q [(h - zbar) cos tau - (L1 - xbar) sin tau]
    with tau = tau1 + dtau1 eta; theta_L = atan2(v_n, v_t). s1 [ft] is measured from the apex.
    ``x_cg`` (xbar [ft], default the geometry's) may be a graph symbol: the mass centre is a
    parameter of the model (its p), not a constant of the graph.
    """
    tau = geo.tau1 + el.dtau1 * eta
    hz = geo.height - geo.z_cg
    lx = geo.L1 - (geo.x_cg if x_cg is None else x_cg)
    v_n = V * ca.sin(alpha + tau) + q * (hz * ca.sin(tau) + lx * ca.cos(tau) - s1) - el.dtau1 * eta_dot * s1
    v_t = V * ca.cos(alpha + tau) + q * (hz * ca.cos(tau) - lx * ca.sin(tau))
    return v_n, v_t


def region1_loads(mach: Any, V: Any, alpha: Any, q: Any, eta: Any, eta_dot: Any, delta: Any, P_inf: Any,
                  geo: Geometry, el: ElasticMode, gas: Gas, *, x_cg: Any = None) -> tuple[Any, Any, Any, Any]:
    """Aerodynamic X_A, Z_A, M_A, Q_A (Eqs. 10a-13, 10b-12b) [lb/ft, lb/ft, ft*lb/ft, ft*lb/ft].

    F1 = P_inf l1 + q_inf C_pN I0,  G1 = P_inf l1^2 / 2 + q_inf C_pN I1 with
    I0 = int_0^l1 sin^2 theta_L ds1, I1 = int_0^l1 s1 sin^2 theta_L ds1 (Newtonian, Eq. 7);
    X_A = -F1 sin tau + X_cs,  Z_A = P_inf L - F1 cos tau + Z_cs,
    M_A = G1 - [(h - zbar) sin tau + (L1 - xbar) cos tau] F1 - P_inf L (xbar - L/2) + M_cs,
    Q_A = dtau1 G1. The control surface is a Newtonian flat plate at alpha + delta:
    X_cs = -q_inf C_pN sin^2(alpha + delta) sin delta S_cs,
    Z_cs = -q_inf C_pN sin^2(alpha + delta) cos delta S_cs,  M_cs = X_cs z_cs - Z_cs x_cs.
    ``x_cg``: xbar [ft], default the geometry's (see :func:`forebody_flow`); x_cs, z_cs stay
    measured from the mass centre.
    """
    g, C_pN = gas.gamma, gas.C_pN
    L, l1 = geo.length, geo.l1
    xbar = geo.x_cg if x_cg is None else x_cg
    hz, lx = geo.height - geo.z_cg, geo.L1 - xbar
    q_inf = 0.5 * g * mach**2 * P_inf
    tau = geo.tau1 + el.dtau1 * eta

    nodes, weights = np.polynomial.legendre.leggauss(FOREBODY_QUADRATURE_NODES)
    I0 = 0.0
    I1 = 0.0
    for xi, w in zip(nodes, weights, strict=True):
        s1 = 0.5 * l1 * (xi + 1.0)
        v_n, v_t = forebody_flow(V, alpha, q, eta, eta_dot, s1, geo, el, x_cg=xbar)
        sin2 = v_n**2 / (v_n**2 + v_t**2)
        I0 += 0.5 * l1 * w * sin2
        I1 += 0.5 * l1 * w * s1 * sin2

    F1 = P_inf * l1 + q_inf * C_pN * I0
    G1 = 0.5 * P_inf * l1**2 + q_inf * C_pN * I1

    plate = q_inf * C_pN * ca.sin(alpha + delta) ** 2 * geo.S_cs
    X_cs = -plate * ca.sin(delta)
    Z_cs = -plate * ca.cos(delta)
    M_cs = X_cs * geo.z_cs - Z_cs * geo.x_cs

    X_A = -F1 * ca.sin(tau) + X_cs
    Z_A = P_inf * L - F1 * ca.cos(tau) + Z_cs
    M_A = G1 - (hz * ca.sin(tau) + lx * ca.cos(tau)) * F1 - P_inf * L * (xbar - 0.5 * L) + M_cs
    Q_A = el.dtau1 * G1
    return X_A, Z_A, M_A, Q_A


def inlet_conditions(mach: Any, V: Any, alpha: Any, q: Any, eta: Any, P_inf: Any, T_inf: Any, geo: Geometry,
                     el: ElasticMode, gas: Gas, *, x_cg: Any = None) -> tuple[Any, Any, Any, Any]:
    """Engine-inlet state at the apex, s1 = 0 (Eqs. 7-9 with the theta_L of docs/model/02-engine.md §4.1).

    P1 = P_inf [1 + gamma M^2 C_pN sin^2 theta_L / 2],  T1 = T_inf [1 + k M^2 sin^2 theta_L],
    M1 = M cos theta_L / sqrt(1 + k M^2 sin^2 theta_L),  k = (gamma - 1)/2.
    The inlet sits at the apex, so eta_dot does not enter. Returns (theta_L, M1, P1, T1).
    ``x_cg``: xbar [ft], default the geometry's (see :func:`forebody_flow`).
    """
    g = gas.gamma
    k = 0.5 * (g - 1.0)
    v_n, v_t = forebody_flow(V, alpha, q, eta, 0.0, 0.0, geo, el, x_cg=x_cg)
    theta_L = ca.atan2(v_n, v_t)
    sin2 = v_n**2 / (v_n**2 + v_t**2)
    cos_t = v_t / ca.sqrt(v_n**2 + v_t**2)
    D = 1.0 + k * mach**2 * sin2
    P1 = P_inf * (1.0 + 0.5 * g * mach**2 * gas.C_pN * sin2)
    T1 = T_inf * D
    M1 = mach * cos_t / ca.sqrt(D)
    return theta_L, M1, P1, T1
