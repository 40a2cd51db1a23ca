"""Scaled variables for well-conditioned OCPs: w = w0 + s * w_hat, with s the case's scales.

The unscaled linear model at Mach 8, 85,000 ft mixes ft, ft/s, rad and R: its
controllability matrix has a condition number of about 1e11. Dividing every state and
control by its typical magnitude (``model.variable_scales``, :data:`hsv_casadi.model.limits.VARIABLE_SCALES`)
and measuring it from an operating point (usually a trim) gives variables of order one.
``Scaling.f_hat`` is the model in those variables:
``x_hat_dot = f(x0 + s_x x_hat, u0 + s_u u_hat, p) / s_x``; :func:`scaled_margins` gives the
validity margins in them, each divided by its typical magnitude (``model.constraint_scales``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
import numpy.typing as npt

from hsv_casadi.errors import InputError
from hsv_casadi.frozen import frozen_array
from hsv_casadi.model.vehicle import CONTROLS, STATES, VehicleModel


@dataclass(frozen=True, eq=False)
class Scaling:
    """x = x0 + s_x * x_hat, u = u0 + s_u * u_hat (internal units; x_hat, u_hat dimensionless)."""

    x0: np.ndarray  #: the states the scaled ones are measured from [h ft, u ft/s, alpha rad, ...]
    u0: np.ndarray  #: the controls the scaled ones are measured from [delta rad, A_D -, T0 R]
    s_x: np.ndarray  #: typical magnitude of each state (internal units)
    s_u: np.ndarray  #: typical magnitude of each control (internal units)
    f_hat: ca.Function  #: f_hat(x_hat, u_hat, p) -> x_hat_dot [1/s]

    def __post_init__(self) -> None:
        for name in ("x0", "u0", "s_x", "s_u"):
            object.__setattr__(self, name, frozen_array(getattr(self, name)))

    def scale_x(self, x: npt.ArrayLike) -> np.ndarray:
        """x_hat of physical states (a vector, or one column per point)."""
        x = np.asarray(x, dtype=float)
        return (x - _col(self.x0, x)) / _col(self.s_x, x)

    def unscale_x(self, x_hat: npt.ArrayLike) -> np.ndarray:
        x_hat = np.asarray(x_hat, dtype=float)
        return _col(self.x0, x_hat) + _col(self.s_x, x_hat) * x_hat

    def scale_u(self, u: npt.ArrayLike) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        return (u - _col(self.u0, u)) / _col(self.s_u, u)

    def unscale_u(self, u_hat: npt.ArrayLike) -> np.ndarray:
        u_hat = np.asarray(u_hat, dtype=float)
        return _col(self.u0, u_hat) + _col(self.s_u, u_hat) * u_hat

    def scale_linear(self, A: npt.ArrayLike, B: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """A_hat = S_x^-1 A S_x, B_hat = S_x^-1 B S_u (continuous or discrete alike)."""
        A = np.asarray(A, dtype=float)
        B = np.asarray(B, dtype=float)
        return A * self.s_x[None, :] / self.s_x[:, None], B * self.s_u[None, :] / self.s_x[:, None]


def _col(v: np.ndarray, like: np.ndarray) -> np.ndarray:
    return v if like.ndim <= 1 else v[:, None]


def scaling(model: VehicleModel, x0: npt.ArrayLike | None = None, u0: npt.ArrayLike | None = None) -> Scaling:
    """The case's scales about (x0, u0) (default: zero offsets, pure scaling)."""
    s_x = np.array([model.variable_scales[n] for n in STATES], dtype=float)
    s_u = np.array([model.variable_scales[n] for n in CONTROLS], dtype=float)
    x0 = np.zeros(len(STATES)) if x0 is None else np.asarray(x0, dtype=float).ravel()
    u0 = np.zeros(len(CONTROLS)) if u0 is None else np.asarray(u0, dtype=float).ravel()
    if x0.shape != s_x.shape or u0.shape != s_u.shape:
        raise InputError(f"scaling: x0 needs {len(STATES)} entries and u0 {len(CONTROLS)}, "
                         f"got {x0.size} and {u0.size}", argument="x0" if x0.shape != s_x.shape else "u0")
    f = model.f
    xh = ca.SX.sym("x_hat", len(STATES))
    uh = ca.SX.sym("u_hat", len(CONTROLS))
    p = ca.SX.sym("p", f.size1_in(2))
    xdot = f(ca.DM(x0) + ca.DM(s_x) * xh, ca.DM(u0) + ca.DM(s_u) * uh, p)
    f_hat = ca.Function("f_hat", [xh, uh, p], [ca.cse(xdot / ca.DM(s_x))], ["x_hat", "u_hat", "p"],
                        ["x_hat_dot"])
    return Scaling(x0, u0, s_x, s_u, f_hat)


def scaled_margins(model: VehicleModel, sc: Scaling, names: Sequence[str]) -> ca.Function:
    """``c_hat(x_hat, u_hat, p) -> c``: the named validity margins of ``model.constraints`` at
    x = x0 + s_x x_hat, u = u0 + s_u u_hat, each divided by its typical magnitude
    (``model.constraint_scales``), so they are of order one (>= 0 where the model is valid)."""
    rows = [model.constraint_names.index(n) for n in names]
    xh = ca.SX.sym("x_hat", len(STATES))
    uh = ca.SX.sym("u_hat", len(CONTROLS))
    p = ca.SX.sym("p", model.f.size1_in(2))
    if rows:
        x = ca.DM(sc.x0) + ca.DM(sc.s_x) * xh
        u = ca.DM(sc.u0) + ca.DM(sc.s_u) * uh
        c = model.constraints(x, u, p)[rows] / ca.DM([model.constraint_scales[i] for i in rows])
    else:
        c = ca.SX(0, 1)
    return ca.Function("c_hat", [xh, uh, p], [c], ["x_hat", "u_hat", "p"], ["c"])
