"""Everything a sweep reports at a point, from one mapped call of the model's own Functions.

``point_function(model)`` is ``sweep_point(x, u, p) -> v``: one flat vector per point with
f, the validity margins, Mach, V, the freestream, the exact A = df/dx and B = df/du, and
the 32 stability and control derivatives split into aerodynamic, thrust and exhaust parts
(the columns of the model's ``forces_jacobian``, Table 5's layout, scaled by the force
factors k of p; ``hsv_casadi/derivatives.py``). It is mapped and compiled
(:func:`hsv_casadi.codegen.compiled`) and evaluated on whole arrays.

:func:`judge` decides from these numbers, never from a solver's status, whether a point is a
trim: the scaled residual of every condition (docs/conventions.md §4) at most 1e-9, every
validity margin of the trim >= 0 (to 1e-9 scaled, as :func:`hsv_casadi.trim.result.assemble`)
and every bound held.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from hsv_casadi.analysis.modes import pair_frequencies
from hsv_casadi.codegen import BlockEvaluator
from hsv_casadi.derivatives import row_name, row_order, row_unit
from hsv_casadi.linearize import sorted_eigenvalues
from hsv_casadi.model.vehicle import CONTROLS, PARTS, STATES, VehicleModel
from hsv_casadi.trim.diagnosis import RESIDUAL_TOLERANCE
from hsv_casadi.trim.nlp import trim_rows

#: Names and (internal) units of the 32 split derivatives, Table 5's order.
DERIVATIVE_NAMES = tuple(row_name(r, c) for r, c in row_order())
#: Internal units: per rad where Table 5 says per deg.
DERIVATIVE_UNITS = tuple(row_unit(r, c).replace("/deg R", "/R").replace("/(deg/s)", "/(rad/s)")
                         .replace("/deg", "/rad") for r, c in row_order())

NX, NU = len(STATES), len(CONTROLS)


@dataclass(frozen=True)
class Layout:
    """Slices of the flat point vector."""

    n_g: int

    def slices(self) -> dict[str, slice]:
        sizes = {"xdot": NX, "g": self.n_g, "mach": 1, "V": 1, "fs": 3, "A": NX * NX, "B": NX * NU,
                 "derivatives": 3 * 32}
        out, k = {}, 0
        for name, n in sizes.items():
            out[name] = slice(k, k + n)
            k += n
        return out


def point_function(model: VehicleModel) -> ca.Function:
    """``sweep_point(x, u, p) -> v`` (see the module docstring), built once per model."""
    f = model.f
    x, u, p = (ca.SX.sym(n, f.size1_in(i)) for i, n in enumerate(("x", "u", "p")))
    xdot = f(x, u, p)
    g = model.constraints(x, u, p)
    out = dict(zip(model.outputs.name_out(), model.outputs(x, u, p), strict=True))
    mach, fs = out["mach"], out["fs"]
    z = ca.vertcat(mach, x[2], x[4], x[5], x[6])
    jac = model.forces_jacobian(z, u, fs, p[model.p_index("x_cg")])
    k = p[p.numel() - 3:]
    parts = []
    rows = row_order()
    for i in range(3):
        full = ca.horzcat(jac[2 * i], jac[2 * i + 1]) * k[i]
        parts.append(ca.vertcat(*(full[r, c] for r, c in rows)))
    A = ca.jacobian(xdot, x)
    B = ca.jacobian(xdot, u)
    # A and B row-major (A[i, j] at i * 7 + j) so numpy reshapes them directly
    v = ca.vertcat(xdot, g, mach, out["V"], fs, ca.vec(A.T), ca.vec(B.T), *parts)
    return ca.Function("sweep_point", [x, u, p], [ca.cse(v)], ["x", "u", "p"], ["v"])


class PointEvaluator:
    """The compiled, mapped point Function of one model and the reading of its output."""

    BLOCK = 512

    def __init__(self, model: VehicleModel, *, threads: int = 1) -> None:
        self.model = model
        self.fn = point_function(model)
        self.layout = Layout(model.constraints.size1_out(0)).slices()
        # blocks through a FunctionBuffer over the compiled point (no numpy <-> casadi conversions)
        self.evaluator = BlockEvaluator(self.fn, block=self.BLOCK, threads=threads)

    def __call__(self, X: np.ndarray, U: np.ndarray, P: np.ndarray) -> dict[str, np.ndarray]:
        """The named outputs at N points: X (N, 7), U (N, 3), P (N, n_p)."""
        n = len(X)
        width = self.fn.size1_out(0)
        flat = np.zeros((0, width)) if n == 0 else self.evaluator(np.hstack([X, U, P]))
        lay = self.layout
        return {
            "xdot": flat[:, lay["xdot"]], "g": flat[:, lay["g"]], "mach": flat[:, lay["mach"]][:, 0],
            "V": flat[:, lay["V"]][:, 0], "fs": flat[:, lay["fs"]],
            "A": flat[:, lay["A"]].reshape(n, NX, NX), "B": flat[:, lay["B"]].reshape(n, NX, NU),
            "derivatives": flat[:, lay["derivatives"]].reshape(n, 3, 32).transpose(0, 2, 1),
        }


def scaled_residual(model: VehicleModel, xdot: np.ndarray, V: np.ndarray, V_target: np.ndarray,
                    gamma: np.ndarray, P: np.ndarray) -> np.ndarray:
    """The scaled residual of every condition of the steady trim (docs/conventions.md §4), (N, 7):
    speed, h_dot, u_dot, alpha_dot, q_dot, eta_dot, eta_ddot, in the order of the trim NLP
    (m, Iyy, omega1 of each point's p, P (N, n_p))."""
    v = model.vehicle
    g = v.mass.g
    mass, Iyy, omega = (P[:, model.p_index(n)] for n in ("mass", "Iyy", "omega"))
    return np.column_stack([
        (V - V_target) / V_target,
        (xdot[:, 0] - V_target * np.sin(gamma)) / V_target,
        xdot[:, 1] / g,
        V_target * xdot[:, 2] / g,
        xdot[:, 4] * Iyy / (mass * g * v.geometry.length),
        xdot[:, 5] / omega,
        xdot[:, 6] / omega**2,
    ])


def judge(model: VehicleModel, residual: np.ndarray, g: np.ndarray, bounds: dict[str, np.ndarray],
          fixed: tuple[str, ...] = ()) -> np.ndarray:
    """Converged: residual max-norm <= 1e-9, the trim's validity margins >= -1e-9 (scaled),
    every free variable inside its bounds to 1e-9 (scaled; IPOPT, behind ``hsv.trim``, may end
    within its bound relaxation, e.g. T0 = -5e-10 R at a min-fuel trim on T0 >= 0), everything
    finite."""
    rows, scales = trim_rows(model)
    rnorm = np.max(np.abs(residual), axis=1)
    valid = np.all(g[:, rows] / scales >= -1e-9, axis=1)
    inside = np.ones(len(g), dtype=bool)
    for k, v in bounds.items():
        var = k.rsplit("_", 1)[0]
        if var not in fixed:
            inside &= v / model.variable_scales[var] >= -1e-9
    finite = np.isfinite(rnorm) & np.all(np.isfinite(g), axis=1)
    return finite & (rnorm <= RESIDUAL_TOLERANCE) & valid & inside


#: The mode variables of a sweep and the class of :func:`hsv_casadi.analysis.modes.classify_modes`
#: each is read from: ``short_period_frequency`` is the pitch class's pair, and so on.
MODE_CLASSES = {"short_period": "pitch", "elastic": "elastic", "phugoid": "height"}


def mode_frequencies(A: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Frequency [rad/s] and damping ratio [-] of each mode of :data:`MODE_CLASSES` at N points
    (A (N, 7, 7)): the class's pair in the one classification, by participation factors, that
    ``hsv-casadi modes`` prints (:func:`hsv_casadi.analysis.modes.pair_frequencies`, the modes of
    :func:`~hsv_casadi.analysis.modes.classify_modes` in one batch): sqrt(|s1 s2|) and
    -(s1 + s2) / (2 sqrt(s1 s2)). NaN where A is not finite or the class has no pair; the
    damping NaN for a real pair of opposite signs (the paper's unstable short period)."""
    pairs = pair_frequencies(A, STATES)
    return {name: pairs[kind] for name, kind in MODE_CLASSES.items()}


def time_to_double(eigenvalues: np.ndarray) -> np.ndarray:
    """ln 2 / max Re(lambda) of the fastest-growing mode [s]; inf when none grows (Re <= 1e-9)."""
    re = np.max(np.asarray(eigenvalues).real, axis=1)
    with np.errstate(divide="ignore"):
        return np.where(re > 1e-9, math.log(2.0) / np.where(re > 1e-9, re, 1.0), np.inf)


def eigenvalues(A: np.ndarray) -> np.ndarray:
    """Eigenvalues of each A (N, 7, 7) in the documented order
    (:func:`hsv_casadi.linearize.sorted_eigenvalues`); NaN where A is not finite."""
    n = len(A)
    out = np.full((n, NX), np.nan + 0j)
    ok = np.all(np.isfinite(A.reshape(n, -1)), axis=1)
    if np.any(ok):
        out[ok] = sorted_eigenvalues(A[ok])
    return out


__all__ = ["DERIVATIVE_NAMES", "DERIVATIVE_UNITS", "MODE_CLASSES", "PARTS", "PointEvaluator", "eigenvalues", "judge",
           "mode_frequencies", "point_function", "scaled_residual", "time_to_double"]
