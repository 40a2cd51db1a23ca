"""The paper's closed-form stability and control derivatives (Tables 1-4), in plain numpy.

Chavez & Schmidt (1994), Eqs. (7)-(9), (17)-(62), Tables 1-4.  This module is the
independent cross-check of the algorithmic derivatives of the model graph: it never imports
``hsv_casadi.model`` or casadi, and it evaluates the printed closed forms (as repaired in
docs/model/) with ordinary floating point.  The area-Mach inversions use
``scipy.optimize.brentq`` on the supersonic bracket; being a reference, robustness matters
more here than a code-generable graph.

Everything is in the internal units of :mod:`hsv_casadi.parameters`: ft, s, slug, lbf, degree
Rankine, psf, angles in rad, per ft of width.  The derivative arrays have rows ``ROWS``
(X, Z, M, Q) and columns ``COLUMNS``; they are per unit Mach, per rad (alpha, eta, delta),
per rad/s (q, eta_dot), per unit A_D and per degree R (T0).  :func:`to_table5_units` converts
them to the paper's Table 5 units (per deg, per deg/s).

The "nominal quantities" of the closed forms (M_inf, alpha_0, delta_0, A_D, T0, P_inf,
T_inf, V_inf) are replaced by the operating point's own values, so the arrays are the exact
first derivatives of the nonlinear loads at any point with q = eta = eta_dot = 0.  At a
nonzero q, eta or eta_dot the printed forms do not hold and the functions raise ValueError.
The geometry is the derived one (h = l1 sin tau1 = l2 sin tau2, L1 = l1 cos tau1,
L2 = l2 cos tau2), which makes the printed h, L1, L2 of Tables 1-4 equal the exact integrals.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
from scipy.optimize import brentq

from hsv_casadi.parameters import EvaluationPoint, Vehicle

PARTS = ("aero", "thrust", "exhaust")
ROWS = ("X", "Z", "M", "Q")
COLUMNS = ("M", "alpha", "q", "eta", "eta_dot", "delta", "A_D", "T0")

#: Columns that Table 5 quotes per deg or per deg/s (internal: per rad, per rad/s).
PER_DEGREE_COLUMNS = ("alpha", "q", "eta", "eta_dot", "delta")

_DEG = math.pi / 180.0
#: |P - 1| below which the plume functions are evaluated by their series (docs/model/03-external-nozzle.md §3).
PLUME_SERIES_RADIUS = 0.05
#: Terms kept in each plume series (truncation error below 1e-13 at the radius).
PLUME_SERIES_TERMS = 10


# ------------------------------------------------------------------------------------------
# Pure gas-dynamic relations
# ------------------------------------------------------------------------------------------

class Station(NamedTuple):
    """Static state of one engine station."""

    M: float  #: Mach number [-]
    P: float  #: static pressure [psf]
    T: float  #: static temperature [R]


class EngineStations(NamedTuple):
    """Stations 1 (inlet), 2 (diffuser exit), 3 (combustor exit), e (engine exit)."""

    s1: Station
    s2: Station
    s3: Station
    se: Station


def area_ratio(M: float, gamma: float) -> float:
    """Isentropic area function A/A* = (1/M) [2/(gamma+1) (1 + k M^2)]^((gamma+1)/(2(gamma-1))).

    docs/model/02-engine.md §5 (the paper's Eqs. (17), (23) are its square); k = (gamma-1)/2, M the Mach number.
    """
    k = 0.5 * (gamma - 1.0)
    return (2.0 / (gamma + 1.0) * (1.0 + k * M * M)) ** ((gamma + 1.0) / (2.0 * (gamma - 1.0))) / M


def supersonic_mach(area: float, gamma: float) -> float:
    """Supersonic root M > 1 of A(M)/A* = ``area`` (brentq on [1, asymptotic upper bound]).

    The large-M asymptote A ~ C M^(2/(gamma-1)), C = [(gamma-1)/(gamma+1)]^((gamma+1)/(2(gamma-1))),
    lies below A(M) everywhere, so M0 = (area/C)^((gamma-1)/2) is above the root (docs/model/02-engine.md §5).
    Raises ValueError when ``area`` <= 1 (no supersonic solution: unstart or choking).
    """
    if not area > 1.0:
        raise ValueError(f"area ratio A/A* = {area!r} <= 1: no supersonic solution")
    C = ((gamma - 1.0) / (gamma + 1.0)) ** ((gamma + 1.0) / (2.0 * (gamma - 1.0)))
    M_hi = 1.01 * max((area / C) ** (0.5 * (gamma - 1.0)), 1.0) + 0.01
    return brentq(lambda M: area_ratio(M, gamma) - area, 1.0, M_hi,
                  xtol=1e-15, rtol=4.0 * np.finfo(float).eps, maxiter=200)


def rayleigh_G(M: float, gamma: float) -> float:
    """Rayleigh-line function G(M) = M^2 (1 + k M^2) / (1 + gamma M^2)^2 (docs/model/02-engine.md §6)."""
    k = 0.5 * (gamma - 1.0)
    return M * M * (1.0 + k * M * M) / (1.0 + gamma * M * M) ** 2


# ------------------------------------------------------------------------------------------
# Nonlinear engine chain, Eqs. (7)-(9), (17)-(25), (37)
# ------------------------------------------------------------------------------------------

def inlet_conditions(M_inf: float, theta_L: float, P_inf: float, T_inf: float,
                     gamma: float, C_pN: float) -> Station:
    """Newtonian fore-body flow at the engine inlet, Eqs. (7)-(9).

    P1 = P_inf [1 + gamma/2 M_inf^2 C_pN sin^2 theta_L],
    T1 = T_inf [1 + k M_inf^2 sin^2 theta_L],
    M1 = M_inf cos theta_L / [1 + k M_inf^2 sin^2 theta_L]^(1/2),  k = (gamma-1)/2;
    theta_L [rad] is the local flow deflection at the apex, P_inf [psf], T_inf [R].
    """
    k = 0.5 * (gamma - 1.0)
    s2 = math.sin(theta_L) ** 2
    D_theta = 1.0 + k * M_inf**2 * s2
    return Station(M=M_inf * math.cos(theta_L) / math.sqrt(D_theta),
                   P=P_inf * (1.0 + 0.5 * gamma * M_inf**2 * C_pN * s2),
                   T=T_inf * D_theta)


def diffuser(s1: Station, A_D: float, gamma: float) -> Station:
    """Isentropic diffuser, Eqs. (17)-(19): A(M2) = A_D A(M1), supersonic root.

    P2 = P1 [(1 + k M1^2)/(1 + k M2^2)]^(gamma/(gamma-1)), T2 = T1 (1 + k M1^2)/(1 + k M2^2).
    Raises ValueError on unstart (A_D A(M1) <= 1).
    """
    k = 0.5 * (gamma - 1.0)
    target = A_D * area_ratio(s1.M, gamma)
    if not target > 1.0:
        raise ValueError(f"diffuser unstart: A_D * A(M1)/A* = {target!r} <= 1")
    M2 = supersonic_mach(target, gamma)
    ratio = (1.0 + k * s1.M**2) / (1.0 + k * M2**2)
    return Station(M=M2, P=s1.P * ratio ** (gamma / (gamma - 1.0)), T=s1.T * ratio)


def combustor(s2: Station, T0: float, gamma: float) -> Station:
    """Constant-area Rayleigh combustor, Eqs. (20)-(22), closed-form supersonic root (docs/model/02-engine.md §6).

    c = G(M2) + M2^2 T0 / (T2 (1 + gamma M2^2)^2);
    M3^2 = 2c / [(1 - 2 gamma c) - sqrt(1 - 2 (gamma+1) c)];
    P3 = P2 c2/c3, T3 = T2 (c2/c3)^2 (M3/M2)^2, c_i = 1 + gamma M_i^2; T0 [R] is the rise of
    total temperature.  Raises ValueError at or beyond thermal choking (c >= G(1)).
    """
    M2, P2, T2 = s2
    c2 = 1.0 + gamma * M2**2
    c = rayleigh_G(M2, gamma) + M2**2 * T0 / (T2 * c2**2)
    disc = 1.0 - 2.0 * (gamma + 1.0) * c
    if not disc > 0.0:
        raise ValueError(f"thermal choking: G(M3) = {c!r} >= G(1) = {1.0 / (2.0 * (gamma + 1.0))!r}")
    M3 = math.sqrt(2.0 * c / ((1.0 - 2.0 * gamma * c) - math.sqrt(disc)))
    c3 = 1.0 + gamma * M3**2
    return Station(M=M3, P=P2 * c2 / c3, T=T2 * (c2 / c3) ** 2 * (M3 / M2) ** 2)


def internal_nozzle(s3: Station, A_N: float, gamma: float) -> Station:
    """Isentropic internal nozzle, Eqs. (23)-(25): A(Me) = A_N A(M3), supersonic root.

    Pe = P3 [(1 + k M3^2)/(1 + k Me^2)]^(gamma/(gamma-1)), Te = T3 (1 + k M3^2)/(1 + k Me^2).
    """
    k = 0.5 * (gamma - 1.0)
    Me = supersonic_mach(A_N * area_ratio(s3.M, gamma), gamma)
    ratio = (1.0 + k * s3.M**2) / (1.0 + k * Me**2)
    return Station(M=Me, P=s3.P * ratio ** (gamma / (gamma - 1.0)), T=s3.T * ratio)


def engine_stations(vehicle: Vehicle, M_inf: float, theta_L: float, A_D: float, T0: float,
                    P_inf: float, T_inf: float) -> EngineStations:
    """Stations 1, 2, 3, e of the SCRAMjet for inlet deflection ``theta_L`` [rad] (docs/model/02-engine.md §§4-7)."""
    gamma = vehicle.gas.gamma
    s1 = inlet_conditions(M_inf, theta_L, P_inf, T_inf, gamma, vehicle.gas.C_pN)
    s2 = diffuser(s1, A_D, gamma)
    s3 = combustor(s2, T0, gamma)
    se = internal_nozzle(s3, vehicle.engine.A_N, gamma)
    return EngineStations(s1, s2, s3, se)


def thrust(vehicle: Vehicle, stations: EngineStations, A_D: float, P_inf: float) -> float:
    """Thrust per unit width Th [lb/ft], Eq. (37).

    Th = [gamma Pe Me^2 + (Pe - P_inf)] A_e/b - [gamma P1 M1^2 + (P1 - P_inf)] A_e/(A_D A_N b).
    """
    gamma, A_N, A_e = vehicle.gas.gamma, vehicle.engine.A_N, vehicle.engine.A_e
    M1, P1, _ = stations.s1
    Me, Pe, _ = stations.se
    return ((gamma * Pe * Me**2 + (Pe - P_inf)) * A_e
            - (gamma * P1 * M1**2 + (P1 - P_inf)) * A_e / (A_D * A_N))


def inlet_flow_angle(vehicle: Vehicle, point: EvaluationPoint) -> float:
    """theta_L = tau1 + dtau1 eta + atan2(w, u) at the inlet [rad] (docs/model/02-engine.md §4.1).

    u = V cos(alpha) + q (h - zbar), w = V sin(alpha) + q (L1 - xbar), V = M_inf a_inf.
    """
    g = vehicle.geometry
    V, alpha, q = point.freestream.velocity, point.alpha, point.q
    u = V * math.cos(alpha) + q * (g.height - g.z_cg)
    w = V * math.sin(alpha) + q * (g.L1 - g.x_cg)
    return g.tau1 + vehicle.elastic.dtau1 * point.eta + math.atan2(w, u)


def dtheta_L_dq(vehicle: Vehicle, point: EvaluationPoint) -> float:
    """d theta_L / d q at the inlet = -[(h - zbar) sin alpha - (L1 - xbar) cos alpha] / V_inf [s].

    Tables 3, 4 (docs/model/02-engine.md §4.1, docs/model/03-external-nozzle.md §5); evaluated at the point's
    alpha and V_inf.
    """
    return -_K(vehicle, point.alpha) / point.freestream.velocity


# ------------------------------------------------------------------------------------------
# Sensitivity matrices, Eqs. (26)-(49), Table 2
# ------------------------------------------------------------------------------------------

def inlet_sensitivities(M_inf: float, theta_L: float, P_inf: float, T_inf: float,
                        gamma: float, C_pN: float) -> tuple[np.ndarray, np.ndarray]:
    """d(M1, P1, T1)/dM_inf and d(M1, P1, T1)/dtheta_L, Eqs. (47)-(49) (the latter two with 1/2).

    dM1/dM_inf = cos(theta_L)/D^(3/2), dM1/dtheta_L = -M_inf (1 + k M_inf^2) sin(theta_L)/D^(3/2),
    D = 1 + k M_inf^2 sin^2 theta_L; dP1/dM_inf = P_inf gamma M_inf C_pN sin^2 theta_L,
    dP1/dtheta_L = 1/2 P_inf gamma M_inf^2 C_pN sin 2theta_L; dT1/dM_inf = T_inf (gamma-1) M_inf
    sin^2 theta_L, dT1/dtheta_L = 1/2 T_inf (gamma-1) M_inf^2 sin 2theta_L.
    """
    k = 0.5 * (gamma - 1.0)
    M = M_inf
    s, c = math.sin(theta_L), math.cos(theta_L)
    s2t = math.sin(2.0 * theta_L)
    D32 = (1.0 + k * M**2 * s**2) ** 1.5
    d_dM = np.array([c / D32,
                     P_inf * gamma * M * C_pN * s**2,
                     T_inf * (gamma - 1.0) * M * s**2])
    d_dtheta = np.array([-M * (1.0 + k * M**2) * s / D32,
                         0.5 * P_inf * gamma * M**2 * C_pN * s2t,
                         0.5 * T_inf * (gamma - 1.0) * M**2 * s2t])
    return d_dM, d_dtheta


def _a(M: float, k: float) -> float:
    """a(M) = M / (1 + k M^2), the notation of docs/model/02-engine.md §9."""
    return M / (1.0 + k * M * M)


def diffuser_matrices(s1: Station, s2: Station, A_D: float, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """[D] (3x3) and [D_c] (3x1): d(M2, P2, T2)/d(M1, P1, T1) and /dA_D, Eqs. (26)-(28).

    dM2/dM1 = M2 (1 + k M2^2)(M1^2 - 1) / [M1 (1 + k M1^2)(M2^2 - 1)],
    dM2/dA_D = M2 (1 + k M2^2) / [A_D (M2^2 - 1)],
    dP2/dM1 = gamma P2 [a(M1) - a(M2) dM2/dM1], dP2/dP1 = P2/P1, dP2/dA_D = -gamma P2 a(M2) dM2/dA_D,
    dT2/dM1 = (gamma-1) T2 [a(M1) - a(M2) dM2/dM1], dT2/dT1 = T2/T1,
    dT2/dA_D = -(gamma-1) T2 a(M2) dM2/dA_D (docs/model/02-engine.md §9.1).
    """
    k = 0.5 * (gamma - 1.0)
    M1, P1, T1 = s1
    M2, P2, T2 = s2
    dM2_dM1 = M2 * (1.0 + k * M2**2) * (M1**2 - 1.0) / (M1 * (1.0 + k * M1**2) * (M2**2 - 1.0))
    dM2_dAD = M2 * (1.0 + k * M2**2) / (A_D * (M2**2 - 1.0))
    bracket = _a(M1, k) - _a(M2, k) * dM2_dM1
    D = np.array([
        [dM2_dM1, 0.0, 0.0],
        [gamma * P2 * bracket, P2 / P1, 0.0],
        [(gamma - 1.0) * T2 * bracket, 0.0, T2 / T1],
    ])
    D_c = np.array([
        [dM2_dAD],
        [-gamma * P2 * _a(M2, k) * dM2_dAD],
        [-(gamma - 1.0) * T2 * _a(M2, k) * dM2_dAD],
    ])
    return D, D_c


def combustor_matrices(s2: Station, s3: Station, T0: float, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """[B] (3x3) and [B_c] (3x1): d(M3, P3, T3)/d(M2, P2, T2) and /dT0, Eqs. (29)-(31).

    With c2 = 1 + gamma M2^2, c3 = 1 + gamma M3^2 (docs/model/02-engine.md §9.2):
    dM3/dM2 = M2 c3^3 [(M2^2 - 1) + (gamma M2^2 - 1) T0/T2] / [M3 c2^3 (M3^2 - 1)],
    dM3/dT2 = M2^2 c3^3 T0 / [2 M3 (M3^2 - 1) c2^2 T2^2], dM3/dT0 = -(T2/T0) dM3/dT2
    (written here as M2^2 c3^3 / [2 M3 (M3^2 - 1) c2^2 T2] with the sign, valid at T0 = 0 too),
    dP3/dM2 = P3 [2 gamma M2/c2 - 2 gamma M3/c3 dM3/dM2], dP3/dP2 = P3/P2,
    dP3/dT2 = -2 gamma M3 P3/c3 dM3/dT2, dP3/dT0 = -2 gamma M3 P3/c3 dM3/dT0,
    dT3/dM2 = T3 [2 (gamma M2^2 - 1)/(M2 c2) - 2 (gamma M3^2 - 1)/(M3 c3) dM3/dM2],
    dT3/dT2 = T3/T2 - 2 (gamma M3^2 - 1) T3/(M3 c3) dM3/dT2,
    dT3/dT0 = -2 (gamma M3^2 - 1) T3/(M3 c3) dM3/dT0.
    """
    M2, P2, T2 = s2
    M3, P3, T3 = s3
    c2 = 1.0 + gamma * M2**2
    c3 = 1.0 + gamma * M3**2
    dM3_dM2 = (M2 * c3**3 * ((M2**2 - 1.0) + (gamma * M2**2 - 1.0) * T0 / T2)
               / (M3 * c2**3 * (M3**2 - 1.0)))
    dM3_dT2 = M2**2 * c3**3 * T0 / (2.0 * M3 * (M3**2 - 1.0) * c2**2 * T2**2)
    dM3_dT0 = -M2**2 * c3**3 / (2.0 * M3 * (M3**2 - 1.0) * c2**2 * T2)
    p_fac = 2.0 * gamma * M3 / c3  # d ln P3 / d M3 (with the minus sign applied below)
    t_fac = 2.0 * (gamma * M3**2 - 1.0) / (M3 * c3)  # -d ln T3 / d M3
    B = np.array([
        [dM3_dM2, 0.0, dM3_dT2],
        [P3 * (2.0 * gamma * M2 / c2 - p_fac * dM3_dM2), P3 / P2, -p_fac * P3 * dM3_dT2],
        [T3 * (2.0 * (gamma * M2**2 - 1.0) / (M2 * c2) - t_fac * dM3_dM2), 0.0,
         T3 / T2 - t_fac * T3 * dM3_dT2],
    ])
    B_c = np.array([[dM3_dT0], [-p_fac * P3 * dM3_dT0], [-t_fac * T3 * dM3_dT0]])
    return B, B_c


def nozzle_matrix(s3: Station, se: Station, gamma: float) -> np.ndarray:
    """[N] (3x3): d(Me, Pe, Te)/d(M3, P3, T3), Eqs. (32)-(33) (docs/model/02-engine.md §9.3).

    dMe/dM3 = Me (1 + k Me^2)(M3^2 - 1) / [M3 (1 + k M3^2)(Me^2 - 1)],
    dPe/dM3 = gamma Pe [a(M3) - a(Me) dMe/dM3], dPe/dP3 = Pe/P3,
    dTe/dM3 = (gamma-1) Te [a(M3) - a(Me) dMe/dM3], dTe/dT3 = Te/T3.
    """
    k = 0.5 * (gamma - 1.0)
    M3, P3, T3 = s3
    Me, Pe, Te = se
    dMe_dM3 = Me * (1.0 + k * Me**2) * (M3**2 - 1.0) / (M3 * (1.0 + k * M3**2) * (Me**2 - 1.0))
    bracket = _a(M3, k) - _a(Me, k) * dMe_dM3
    return np.array([
        [dMe_dM3, 0.0, 0.0],
        [gamma * Pe * bracket, Pe / P3, 0.0],
        [(gamma - 1.0) * Te * bracket, 0.0, Te / T3],
    ])


@dataclass(frozen=True)
class EngineSensitivities:
    """The engine chain at one point and its sensitivity matrices (docs/model/02-engine.md §9, Table 2).

    Rows and columns of the 3-vectors and matrices are ordered (M, P, T).  [E] = [N][B][D],
    [E_c] = [[N][B][D_c], [N][B_c]] (Eqs. (34)-(36)); [F] = [T_i] + [T_e][E],
    [F_c] = [T_c] + [T_e][E_c] (Eqs. (39)-(44)); the chain to the flight variables is
    Eqs. (45)-(46) and, for the exit pressure, Eqs. (61)-(62).
    """

    stations: EngineStations
    Th: float  #: thrust per unit width [lb/ft], Eq. (37)
    dz1_dM: np.ndarray  #: d(M1, P1, T1)/dM_inf, Eqs. (47a)-(49a)
    dz1_dtheta: np.ndarray  #: d(M1, P1, T1)/dtheta_L [per rad], Eqs. (47b)-(49b)
    D: np.ndarray
    D_c: np.ndarray
    B: np.ndarray
    B_c: np.ndarray
    N: np.ndarray
    E: np.ndarray
    E_c: np.ndarray
    T_i: np.ndarray  #: df_Th/d(M1, P1, T1) (1x3)
    T_e: np.ndarray  #: df_Th/d(Me, Pe, Te) (1x3)
    T_c: np.ndarray  #: df_Th/d(A_D, T0) (1x2) at fixed stations
    F: np.ndarray  #: dTh/d(M1, P1, T1) (1x3)
    F_c: np.ndarray  #: dTh/d(A_D, T0) (1x2)

    @property
    def dTh_dM(self) -> float:
        """dTh/dM_inf [lb/ft], Eq. (45)."""
        return float(self.F[0] @ self.dz1_dM)

    @property
    def dTh_dtheta_L(self) -> float:
        """dTh/dtheta_L [lb/ft per rad], Eq. (46)."""
        return float(self.F[0] @ self.dz1_dtheta)

    @property
    def dTh_dA_D(self) -> float:
        """dTh/dA_D [lb/ft]."""
        return float(self.F_c[0, 0])

    @property
    def dTh_dT0(self) -> float:
        """dTh/dT0 [lb/ft per R]."""
        return float(self.F_c[0, 1])

    @property
    def dPe_dM(self) -> float:
        """dPe/dM_inf [psf], Eq. (61): second row of [E] times d(M1, P1, T1)/dM_inf."""
        return float(self.E[1] @ self.dz1_dM)

    @property
    def dPe_dtheta_L(self) -> float:
        """dPe/dtheta_L [psf per rad], Eq. (61)."""
        return float(self.E[1] @ self.dz1_dtheta)

    @property
    def dPe_dA_D(self) -> float:
        """dPe/dA_D [psf], Eq. (62)."""
        return float(self.E_c[1, 0])

    @property
    def dPe_dT0(self) -> float:
        """dPe/dT0 [psf per R], Eq. (62)."""
        return float(self.E_c[1, 1])


def engine_sensitivities(vehicle: Vehicle, M_inf: float, theta_L: float, A_D: float, T0: float,
                         P_inf: float, T_inf: float) -> EngineSensitivities:
    """Stations, thrust and every sensitivity matrix of docs/model/02-engine.md §9 at one engine input.

    [T_i] = [-2 gamma P1 M1 A1/b, -(gamma M1^2 + 1) A1/b, 0], A1/b = (A_e/b)/(A_D A_N);
    [T_e] = [2 gamma Pe Me A_e/b, (gamma Me^2 + 1) A_e/b, 0];
    [T_c] = [(gamma P1 M1^2 + P1 - P_inf) A_e/(A_D^2 A_N b), 0] (Eqs. (39)-(44)).
    """
    gamma, C_pN = vehicle.gas.gamma, vehicle.gas.C_pN
    A_N, A_e = vehicle.engine.A_N, vehicle.engine.A_e
    st = engine_stations(vehicle, M_inf, theta_L, A_D, T0, P_inf, T_inf)
    (M1, P1, _), s2, s3, (Me, Pe, _) = st
    dz1_dM, dz1_dtheta = inlet_sensitivities(M_inf, theta_L, P_inf, T_inf, gamma, C_pN)
    D, D_c = diffuser_matrices(st.s1, s2, A_D, gamma)
    B, B_c = combustor_matrices(s2, s3, T0, gamma)
    N = nozzle_matrix(s3, st.se, gamma)
    E = N @ B @ D
    E_c = np.hstack([N @ B @ D_c, N @ B_c])
    A1 = A_e / (A_D * A_N)
    T_i = np.array([[-2.0 * gamma * P1 * M1 * A1, -(gamma * M1**2 + 1.0) * A1, 0.0]])
    T_e = np.array([[2.0 * gamma * Pe * Me * A_e, (gamma * Me**2 + 1.0) * A_e, 0.0]])
    T_c = np.array([[(gamma * P1 * M1**2 + P1 - P_inf) * A_e / (A_D**2 * A_N), 0.0]])
    F = T_i + T_e @ E
    F_c = T_c + T_e @ E_c
    return EngineSensitivities(
        stations=st, Th=thrust(vehicle, st, A_D, P_inf), dz1_dM=dz1_dM, dz1_dtheta=dz1_dtheta,
        D=D, D_c=D_c, B=B, B_c=B_c, N=N, E=E, E_c=E_c, T_i=T_i, T_e=T_e, T_c=T_c, F=F, F_c=F_c,
    )


# ------------------------------------------------------------------------------------------
# Exhaust plume functions and loads, Eqs. (53)-(57)
# ------------------------------------------------------------------------------------------

class PlumeFunctions(NamedTuple):
    """The pressure-ratio functions of docs/model/03-external-nozzle.md §3 at P = Pe/P_inf."""

    F: float  #: P ln P / (P - 1)
    J: float  #: P [(P - 1) - ln P] / (P - 1)^2
    I_P: float  #: dF/dP = [(P - 1) - ln P] / (P - 1)^2 (the paper's I)
    L_P: float  #: dJ/dP = [(P + 1) ln P - 2 (P - 1)] / (P - 1)^3 (the paper's L)


def plume_functions(P: float, method: Literal["auto", "series", "direct"] = "auto") -> PlumeFunctions:
    """F, J, I_P, L_P of the exhaust pressure ratio P = Pe/P_inf, docs/model/03-external-nozzle.md §3 (Eqs. (54)-(62)).

    ``"auto"`` uses the power series in eps = P - 1 (``PLUME_SERIES_TERMS`` terms) for
    |eps| < ``PLUME_SERIES_RADIUS`` (the removable 0/0 at P = 1) and the direct formulas
    otherwise; ``"series"`` and ``"direct"`` force one of them.  Raises ValueError for P <= 0.
    """
    if not P > 0.0:
        raise ValueError(f"exhaust pressure ratio Pe/P_inf = {P!r} must be > 0")
    if method not in ("auto", "series", "direct"):
        raise ValueError(f"method = {method!r}: must be 'auto', 'series' or 'direct'")
    eps = P - 1.0
    use_series = method == "series" or (method == "auto" and abs(eps) < PLUME_SERIES_RADIUS)
    if use_series:
        n = np.arange(PLUME_SERIES_TERMS, dtype=float)
        sign = (-1.0) ** n
        pw = eps**n  # eps^n, n = 0 .. terms-1
        # F = 1 + sum_{n>=1} (-1)^(n+1) eps^n / (n (n+1)), J likewise with (n+1)(n+2)
        m = n + 1.0
        F = 1.0 + float(np.sum(sign * eps * pw / (m * (m + 1.0))))
        J = 0.5 + float(np.sum(sign * eps * pw / ((m + 1.0) * (m + 2.0))))
        I_P = float(np.sum(sign * pw / (n + 2.0)))
        L_P = float(np.sum(sign * (n + 1.0) * pw / ((n + 2.0) * (n + 3.0))))
        return PlumeFunctions(F, J, I_P, L_P)
    ln_P = math.log(P)
    return PlumeFunctions(
        F=P * ln_P / eps,
        J=P * (eps - ln_P) / eps**2,
        I_P=(eps - ln_P) / eps**2,
        L_P=((P + 1.0) * ln_P - 2.0 * eps) / eps**3,
    )


def exhaust_loads(vehicle: Vehicle, Pe: float, P_inf: float, eta: float = 0.0) -> np.ndarray:
    """(X_E, Z_E, M_E, Q_E) [lb/ft, lb/ft, lb, lb], Eqs. (54)-(57) with r2 at tau2 + dtau2 eta.

    X_E = P_inf l2 F sin tau2', Z_E = -P_inf l2 F cos tau2', M_E = P_inf [l2 r2 F - l2^2 J],
    r2 = (h - zbar) sin tau2' - (L1 - xbar) cos tau2', Q_E = dtau2 P_inf l2^2 J, tau2' = tau2 + dtau2 eta.
    """
    g = vehicle.geometry
    dtau2 = vehicle.elastic.dtau2
    l2 = g.l2
    tau2p = g.tau2 + dtau2 * eta
    pf = plume_functions(Pe / P_inf)
    r2 = (g.height - g.z_cg) * math.sin(tau2p) - (g.L1 - g.x_cg) * math.cos(tau2p)
    return np.array([
        P_inf * l2 * pf.F * math.sin(tau2p),
        -P_inf * l2 * pf.F * math.cos(tau2p),
        P_inf * (l2 * r2 * pf.F - l2**2 * pf.J),
        dtau2 * P_inf * l2**2 * pf.J,
    ])


# ------------------------------------------------------------------------------------------
# Derivative tables
# ------------------------------------------------------------------------------------------

def _K(vehicle: Vehicle, alpha: float) -> float:
    """K = (h - zbar) sin alpha - (L1 - xbar) cos alpha [ft] (Table 1 shorthand)."""
    g = vehicle.geometry
    return (g.height - g.z_cg) * math.sin(alpha) - (g.L1 - g.x_cg) * math.cos(alpha)


def _require_nominal_rates(point: EvaluationPoint) -> None:
    if point.q != 0.0 or point.eta != 0.0 or point.eta_dot != 0.0:
        raise ValueError(
            "the closed-form derivatives hold only at q = eta = eta_dot = 0; "
            f"got q = {point.q!r}, eta = {point.eta!r}, eta_dot = {point.eta_dot!r}"
        )


def _col(name: str) -> int:
    return COLUMNS.index(name)


def aero_derivatives(vehicle: Vehicle, point: EvaluationPoint) -> np.ndarray:
    """Region-I (fore-body and control surface) derivatives, Table 1 (Eqs. (14)-(16)); 4x8.

    Shorthand (docs/model/01-geometry-aero.md §8): theta = tau1 + alpha, sigma = alpha + delta,
    K = (h - zbar) sin alpha - (L1 - xbar) cos alpha, R = l1^2/2 - (L1 - xbar) L1 - (h - zbar) h,
    R' = 2/3 l1^2 - (L1 - xbar) L1 - (h - zbar) h, Lambda = L1 (L1 - xbar) + h (h - zbar),
    rho_cs = x_cs cos delta - z_cs sin delta, S = S_cs/b, q_inf = gamma/2 M_inf^2 P_inf,
    V = V_inf.  The A_D and T0 columns are zero.
    """
    _require_nominal_rates(point)
    g = vehicle.geometry
    h, L1, l1 = g.height, g.L1, g.l1
    xbar, zbar, x_cs, z_cs, S = g.x_cg, g.z_cg, g.x_cs, g.z_cs, g.S_cs
    dtau1 = vehicle.elastic.dtau1
    gamma, C_pN = vehicle.gas.gamma, vehicle.gas.C_pN
    M, P, V = point.freestream.mach, point.freestream.pressure, point.freestream.velocity
    alpha, delta = point.alpha, point.controls.delta

    theta = g.tau1 + alpha
    sigma = alpha + delta
    q_inf = 0.5 * gamma * M**2 * P
    dq_dM = gamma * M * P  # d q_inf / d M_inf
    K = _K(vehicle, alpha)
    R = 0.5 * l1**2 - (L1 - xbar) * L1 - (h - zbar) * h
    Rp = 2.0 / 3.0 * l1**2 - (L1 - xbar) * L1 - (h - zbar) * h
    Lam = L1 * (L1 - xbar) + h * (h - zbar)
    rho_cs = x_cs * math.cos(delta) - z_cs * math.sin(delta)
    s2th, sin2th, cth = math.sin(theta) ** 2, math.sin(2.0 * theta), math.cos(theta)
    s2sg, sin2sg = math.sin(sigma) ** 2, math.sin(2.0 * sigma)
    sd, cd = math.sin(delta), math.cos(delta)
    qC = q_inf * C_pN
    half_l1c = 0.5 * l1 * cth

    A = np.zeros((4, len(COLUMNS)))
    iX, iZ, iM, iQ = range(4)
    jM, ja, jq, je, jed, jd = (_col(c) for c in ("M", "alpha", "q", "eta", "eta_dot", "delta"))
    # X force
    A[iX, jM] = -dq_dM * C_pN * (s2th * h + s2sg * sd * S)
    A[iX, ja] = -qC * (sin2th * h + sin2sg * sd * S)
    A[iX, jq] = qC * sin2th * h / V * (K + half_l1c)
    A[iX, je] = -dtau1 * (P * L1 + qC * (s2th * L1 + sin2th * h))
    A[iX, jed] = dtau1 * qC * sin2th * h / V * half_l1c
    A[iX, jd] = -qC * (sin2sg * sd + s2sg * cd) * S
    # Z force
    A[iZ, jM] = -dq_dM * C_pN * (s2th * L1 + s2sg * cd * S)
    A[iZ, ja] = -qC * (sin2th * L1 + sin2sg * cd * S)
    A[iZ, jq] = qC * sin2th * L1 / V * (K + half_l1c)
    A[iZ, je] = dtau1 * (P * h + qC * (s2th * h - sin2th * L1))
    A[iZ, jed] = dtau1 * qC * sin2th * L1 / V * half_l1c
    A[iZ, jd] = -qC * (sin2sg * cd - s2sg * sd) * S
    # pitching moment
    A[iM, jM] = dq_dM * C_pN * (s2th * R + s2sg * rho_cs * S)
    A[iM, ja] = qC * (sin2th * R + sin2sg * rho_cs * S)
    A[iM, jq] = -0.5 * qC * sin2th * (l1**2 / V * (2.0 / 3.0 * l1 * cth + K)
                                      - 2.0 / V * Lam * (half_l1c + K))
    A[iM, je] = dtau1 * ((P + qC * s2th) * ((L1 - xbar) * h - (h - zbar) * L1) + qC * sin2th * R)
    A[iM, jed] = -dtau1 * qC * sin2th * l1 * cth / (2.0 * V) * Rp
    A[iM, jd] = A[iX, jd] * z_cs - A[iZ, jd] * x_cs
    # generalized elastic force
    A[iQ, jM] = dtau1 * dq_dM * C_pN * s2th * 0.5 * l1**2
    A[iQ, ja] = dtau1 * qC * sin2th * 0.5 * l1**2
    A[iQ, jq] = -0.5 * dtau1 * qC * sin2th * l1**2 / V * (2.0 / 3.0 * l1 * cth + K)
    A[iQ, je] = dtau1**2 * qC * sin2th * 0.5 * l1**2
    A[iQ, jed] = -dtau1**2 * qC * sin2th * l1**3 * cth / (3.0 * V)
    # (Q_A)_delta = 0
    return A


def _engine_at(vehicle: Vehicle, point: EvaluationPoint) -> EngineSensitivities:
    fs, c = point.freestream, point.controls
    return engine_sensitivities(vehicle, fs.mach, inlet_flow_angle(vehicle, point), c.A_D, c.T0,
                                fs.pressure, fs.temperature)


def thrust_derivatives(vehicle: Vehicle, point: EvaluationPoint,
                       engine: EngineSensitivities | None = None) -> np.ndarray:
    """Engine-thrust derivatives, Table 3 (Eqs. (50)-(52)); 4x8.

    (X_T)_M = dTh/dM_inf, (X_T)_alpha = dTh/dtheta_L, (X_T)_q = dtheta_L/dq dTh/dtheta_L,
    (X_T)_eta = dtau1 dTh/dtheta_L, (X_T)_{A_D, T0} = [F_c]; (M_T) = (h - zbar) (X_T) in every
    column; the Z_T and Q_T rows and the eta_dot and delta columns are zero.
    """
    _require_nominal_rates(point)
    eng = _engine_at(vehicle, point) if engine is None else engine
    g = vehicle.geometry
    dTh_dth = eng.dTh_dtheta_L
    T = np.zeros((4, len(COLUMNS)))
    T[0, _col("M")] = eng.dTh_dM
    T[0, _col("alpha")] = dTh_dth
    T[0, _col("q")] = dtheta_L_dq(vehicle, point) * dTh_dth
    T[0, _col("eta")] = vehicle.elastic.dtau1 * dTh_dth
    T[0, _col("A_D")] = eng.dTh_dA_D
    T[0, _col("T0")] = eng.dTh_dT0
    T[2] = (g.height - g.z_cg) * T[0]
    return T


def exhaust_derivatives(vehicle: Vehicle, point: EvaluationPoint,
                        engine: EngineSensitivities | None = None) -> np.ndarray:
    """Exhaust-plume (region II) derivatives, Table 4 (Eqs. (58)-(62)); 4x8.

    With P = Pe/P_inf and the pressure coefficients c_X = h I_P, c_Z = -L2 I_P,
    c_M = [(h - zbar) h - (L1 - xbar) L2] I_P - l2^2 L_P, c_Q = dtau2 l2^2 L_P and the
    geometric terms g_X = dtau2 L2 P_inf F, g_Z = dtau2 h P_inf F,
    g_M = dtau2 P_inf F [(h - zbar) L2 + (L1 - xbar) h], g_Q = 0 (docs/model/03-external-nozzle.md §5):
    Y_M = c_Y dPe/dM_inf, Y_alpha = c_Y dPe/dtheta_L, Y_q = c_Y dtheta_L/dq dPe/dtheta_L,
    Y_eta = c_Y dtau1 dPe/dtheta_L + g_Y, Y_{A_D, T0} = c_Y dPe/d(A_D, T0); eta_dot, delta: 0.
    """
    _require_nominal_rates(point)
    eng = _engine_at(vehicle, point) if engine is None else engine
    g = vehicle.geometry
    h, L1, L2, l2, xbar, zbar = g.height, g.L1, g.L2, g.l2, g.x_cg, g.z_cg
    dtau1, dtau2 = vehicle.elastic.dtau1, vehicle.elastic.dtau2
    P_inf = point.freestream.pressure
    pf = plume_functions(eng.stations.se.P / P_inf)
    c_Y = np.array([
        h * pf.I_P,
        -L2 * pf.I_P,
        ((h - zbar) * h - (L1 - xbar) * L2) * pf.I_P - l2**2 * pf.L_P,
        dtau2 * l2**2 * pf.L_P,
    ])
    g_Y = np.array([
        dtau2 * L2 * P_inf * pf.F,
        dtau2 * h * P_inf * pf.F,
        dtau2 * P_inf * pf.F * ((h - zbar) * L2 + (L1 - xbar) * h),
        0.0,
    ])
    dPe_dth = eng.dPe_dtheta_L
    Ex = np.zeros((4, len(COLUMNS)))
    Ex[:, _col("M")] = c_Y * eng.dPe_dM
    Ex[:, _col("alpha")] = c_Y * dPe_dth
    Ex[:, _col("q")] = c_Y * dtheta_L_dq(vehicle, point) * dPe_dth
    Ex[:, _col("eta")] = c_Y * dtau1 * dPe_dth + g_Y
    Ex[:, _col("A_D")] = c_Y * eng.dPe_dA_D
    Ex[:, _col("T0")] = c_Y * eng.dPe_dT0
    return Ex


def closed_form_derivatives(vehicle: Vehicle, point: EvaluationPoint) -> dict[str, np.ndarray]:
    """{"aero", "thrust", "exhaust"} -> 4x8 derivative arrays (rows ROWS, columns COLUMNS).

    Tables 1, 3 and 4 of Chavez & Schmidt (1994) evaluated at the point's own M_inf, alpha,
    delta, A_D, T0 and freestream, in internal units.  Raises ValueError if q, eta or eta_dot
    is nonzero (the printed closed forms hold only at q = eta = eta_dot = 0).
    """
    _require_nominal_rates(point)
    eng = _engine_at(vehicle, point)
    return {
        "aero": aero_derivatives(vehicle, point),
        "thrust": thrust_derivatives(vehicle, point, eng),
        "exhaust": exhaust_derivatives(vehicle, point, eng),
    }


def to_table5_units(array: np.ndarray) -> np.ndarray:
    """A copy with the alpha, q, eta, eta_dot and delta columns times pi/180 (Table 5: per deg)."""
    out = np.array(array, dtype=float)
    if out.shape[-1] != len(COLUMNS):
        raise ValueError(f"expected {len(COLUMNS)} columns {COLUMNS}, got shape {out.shape}")
    for name in PER_DEGREE_COLUMNS:
        out[..., _col(name)] *= _DEG
    return out
