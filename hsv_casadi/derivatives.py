"""Stability and control derivatives from algorithmic Jacobians of the nonlinear loads.

The paper's 20 stability derivatives (X, Z, M, Q w.r.t. M_inf, alpha, q, eta, eta_dot) and
12 control derivatives (w.r.t. delta, A_D, T0), each split into aerodynamic, engine-thrust
and exhaust-gas parts (Chavez & Schmidt 1994, Eqs. 14-16, 50-52, 58-62, Table 5), are the
columns of ``casadi.jacobian`` of the model's ``forces`` Function; nothing is differenced.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hsv_casadi.model.vehicle import LOAD_UNITS, LOADS, PARTS, VehicleModel, point_args
from hsv_casadi.parameters import EvaluationPoint
from hsv_casadi.threads import serialized

#: Columns of the 4x8 derivative arrays: the five stability variables z, then the controls u.
COLUMNS = ("M", "alpha", "q", "eta", "eta_dot", "delta", "A_D", "T0")
#: Row-name spelling of each column (X_M, X_alpha, X_q, X_eta, X_etadot, X_delta, X_AD, X_T0).
COLUMN_LABELS = ("M", "alpha", "q", "eta", "etadot", "delta", "AD", "T0")
#: Internal value x this factor = Table 5 value ("per deg", "per deg/s" for angle-like inputs).
TABLE5_FACTOR = np.array([1.0, *(5 * [math.pi / 180.0]), 1.0, 1.0])
_PER = ("", "/deg", "/(deg/s)", "/deg", "/(deg/s)", "/deg", "", "/R")
_LOAD_UNIT = dict(zip(LOADS, LOAD_UNITS, strict=True))


def row_order() -> list[tuple[int, int]]:
    """(load, column) indices in Table 5's order: 20 stability rows, then 12 control rows."""
    stab = [(r, c) for r in range(4) for c in range(5)]
    ctrl = [(r, c) for r in range(4) for c in range(5, 8)]
    return stab + ctrl


def row_name(r: int, c: int) -> str:
    return f"{LOADS[r]}_{COLUMN_LABELS[c]}"


def row_unit(r: int, c: int) -> str:
    """Table 5 unit of a row, e.g. ``(lb/ft)/deg``; per unit Mach and per unit A_D carry none."""
    base = _LOAD_UNIT[LOADS[r]]
    return f"({base}){_PER[c]}" if _PER[c] else base


@dataclass(frozen=True)
class Derivatives:
    """The 4x8 derivative arrays (rows X, Z, M, Q; columns COLUMNS) in internal units.

    Internal units: per unit Mach, per rad, per rad/s, per unit eta (handled as rad), per
    unit A_D, per R. ``table5()`` converts to the paper's display units.
    """

    point: EvaluationPoint
    aero: np.ndarray
    thrust: np.ndarray
    exhaust: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.aero + self.thrust + self.exhaust

    def part(self, name: str) -> np.ndarray:
        return self.total if name == "total" else getattr(self, name)

    def stability_matrix(self) -> np.ndarray:
        """[S] = [A] + [T] + [E] (Eq. 74), 4x5, internal units."""
        return self.total[:, :5]

    def control_matrix(self) -> np.ndarray:
        """[S_c] = [A_c] + [T_c] + [E_c] (Eq. 75), 4x3, internal units."""
        return self.total[:, 5:]

    def table5(self) -> list[dict]:
        """Rows in Table 5's order and units: name, unit, aero, thrust, exhaust, total."""
        rows = []
        for r, c in row_order():
            fac = TABLE5_FACTOR[c]
            entry: dict[str, str | float] = {"name": row_name(r, c), "unit": row_unit(r, c)}
            for p in (*PARTS, "total"):
                entry[p] = float(self.part(p)[r, c] * fac)
            rows.append(entry)
        return rows


@serialized
def stability_derivatives(model: VehicleModel, point: EvaluationPoint, *, check: bool = True) -> Derivatives:
    """Algorithmic Jacobians of the aero, thrust and exhaust loads at ``point``.

    With ``check`` the point is first evaluated and a PhysicsError raised where the model is
    not valid (unstarted diffuser, choked combustor, over-expanded plume, theta_L <= 0).
    """
    if check:
        model.evaluate(point)
    J = [np.asarray(v, dtype=float) for v in model.forces_jacobian(*point_args(point), model.vehicle.geometry.x_cg)]
    parts = [np.hstack([J[2 * i], J[2 * i + 1]]) for i in range(3)]
    return Derivatives(point, *parts)
