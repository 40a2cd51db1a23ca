"""Transmission zeros of chosen input -> output channels, from the Rosenbrock system matrix.

For x_dot = A x + B u, y = C x + D u the (invariant) zeros are the finite generalised
eigenvalues s of the pencil

    [A  B]       [I  0]
    [C  D]  - s  [0  0]                     (Rosenbrock system matrix)

computed with ``scipy.linalg.eig(M, N)`` (QZ). The selection must be square (as many
outputs as inputs): SISO channels such as delta -> theta, or any square MIMO choice. For a
non-minimal channel the invariant zeros include the *decoupling* zeros, which cancel a pole
of A in the transfer function; each zero says whether it coincides with an eigenvalue of A
(``cancels_pole``). A zero with Re(s) > 0 makes the channel non-minimum phase.

Outputs are state names of the model, or ``nz`` — the normal load factor at a body station
(docs/analysis.md §2), taken from the alpha_dot and q rows:

    dn_z = (V0/g) (dq - dalpha_dot) + (l/g) dq_dot,   l = x_cg - x_station  [ft, + forward]

i.e. the flight-path curvature V0 gamma_dot / g at the mass centre (equal to -dZ/(m g) in the
paper's model, Eq. 69) plus the pitch acceleration seen l ft ahead of the mass centre.
It is dimensionless (g units) and affine in A and B, which the sensitivity analysis uses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from hsv_casadi.errors import InputError
from hsv_casadi.linearize import LinearModel, sorted_eigenvalues

#: The output name of the normal load factor.
LOAD_FACTOR = "nz"
#: A generalised eigenvalue with |s| above this times max(1, ||M||) is infinite.
INFINITE = 1e8
#: A zero within this relative distance of an eigenvalue of A cancels it.
CANCEL_RELATIVE = 1e-6
#: A zero with |s| below this times max(1, ||M||) is at the origin (reported as 0).
ORIGIN_RELATIVE = 1e-11
#: Re(s) above this (relative to max(1, |s|)) counts as right-half-plane.
RHP_TOLERANCE = 1e-9

#: The paper's state names -> the model's (the same signal in either coordinate system).
_ALIASES = {"eta": ("eta", "dtau1_eta"), "eta_dot": ("eta_dot", "dtau1_eta_dot")}


@dataclass(frozen=True)
class Zero:
    """One transmission zero [rad/s]."""

    value: complex
    cancels_pole: bool  #: coincides with an eigenvalue of A (a decoupling zero)

    @property
    def right_half_plane(self) -> bool:
        """Re(s) > 0 (s = 0 excluded): the channel is non-minimum phase."""
        return self.value.real > RHP_TOLERANCE * max(1.0, abs(self.value))

    @property
    def at_origin(self) -> bool:
        """s = 0 (a zero within round-off of the origin is reported as exactly 0)."""
        return self.value == 0.0


@dataclass(frozen=True)
class Zeros:
    """The zeros of one channel, in the documented order (decreasing real, then imaginary part)."""

    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    output_units: tuple[str, ...]
    station_ft: float | None  #: body station of ``nz`` (from the nose) [ft]; None without nz
    zeros: tuple[Zero, ...]
    C: np.ndarray
    D: np.ndarray

    @property
    def values(self) -> np.ndarray:
        return np.array([z.value for z in self.zeros], dtype=complex)

    @property
    def non_minimum_phase(self) -> bool:
        return any(z.right_half_plane and not z.cancels_pole for z in self.zeros)

    @property
    def channel(self) -> str:
        return f"{','.join(self.inputs)} -> {','.join(self.outputs)}"


def _state_index(model: LinearModel, name: str) -> int:
    for alias in _ALIASES.get(name, (name,)):
        if alias in model.state_names:
            return model.state_names.index(alias)
    if name.startswith("dtau1_") and name[6:] in model.state_names:
        return model.state_names.index(name[6:])
    raise InputError(f"unknown output {name!r}; outputs are the states {', '.join(model.state_names)} and "
                     f"{LOAD_FACTOR} (normal load factor)")


def _speed(model: LinearModel) -> float:
    """V0 [ft/s] at the model's operating point: u / cos(alpha)."""
    u, alpha = model.x0[model.state_names.index("u")], model.x0[model.state_names.index("alpha")]
    V = float(u / math.cos(alpha))
    if not (math.isfinite(V) and V > 0.0):
        raise InputError("the normal load factor needs the operating point's speed; this linear model has none")
    return V


def output_matrices(model: LinearModel, outputs: Sequence[str], *, g: float, lever_ft: float = 0.0,
                    A: np.ndarray | None = None, B: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(C, D) of the outputs; ``A``, ``B`` default to the model's (affine in them for nz).

    ``lever_ft`` is l = x_cg - x_station [ft], positive ahead of the mass centre; ``g`` [ft/s^2].
    """
    A = model.A if A is None else A
    B = model.B if B is None else B
    n, m = A.shape[0], B.shape[1]
    C, D = np.zeros((len(outputs), n)), np.zeros((len(outputs), m))
    for r, name in enumerate(outputs):
        if name == LOAD_FACTOR:
            ia, iq = model.state_names.index("alpha"), model.state_names.index("q")
            V = _speed(model)
            e_q = np.zeros(n)
            e_q[iq] = 1.0
            C[r] = (V / g) * (e_q - A[ia]) + (lever_ft / g) * A[iq]
            D[r] = (V / g) * (-B[ia]) + (lever_ft / g) * B[iq]
        else:
            C[r, _state_index(model, name)] = 1.0
    return C, D


def output_unit(model: LinearModel, name: str) -> str:
    if name == LOAD_FACTOR:
        return "g"
    return model.state_units[_state_index(model, name)]


def pencil_zeros(M: np.ndarray, N: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Finite generalised eigenvalues of (M, N) with their left and right eigenvectors."""
    ab, vl, vr = scipy.linalg.eig(M, N, left=True, right=True, homogeneous_eigvals=True)
    alpha, beta = ab
    big = INFINITE * max(1.0, float(np.linalg.norm(M, np.inf)))
    finite = np.abs(alpha) < big * np.abs(beta)
    z = alpha[finite] / beta[finite]
    return z, vl[:, finite], vr[:, finite]


def system_pencil(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The Rosenbrock pencil (M, N) = ([[A, B], [C, D]], [[I, 0], [0, 0]])."""
    n = A.shape[0]
    M = np.block([[A, B], [C, D]])
    N = np.zeros_like(M)
    N[:n, :n] = np.eye(n)
    return M, N


def _order(z: np.ndarray) -> np.ndarray:
    z = np.array([complex(s.real, 0.0) if abs(s.imag) <= 1e-10 * max(1.0, abs(s)) else s for s in z], dtype=complex)
    return z[np.lexsort((-np.round(z.imag, 12), -np.round(z.real, 12)))] if len(z) else z


def transmission_zeros(model: LinearModel, inputs: Sequence[str], outputs: Sequence[str], *,
                       station_ft: float | None = None, x_cg_ft: float | None = None,
                       g: float | None = None) -> Zeros:
    """The zeros of the channel ``inputs`` -> ``outputs`` of ``model`` (square selection).

    For the normal load factor ``nz``: ``g`` [ft/s^2] scales it to g units and ``station_ft``
    is its body station measured aft of the nose [ft] (default: the mass centre), which needs
    the mass centre ``x_cg_ft`` [ft aft of the nose]; take both from the case
    (``vehicle.mass.g``, ``vehicle.geometry.x_cg``). They are refused where they mean nothing.
    """
    inputs, outputs = tuple(inputs), tuple(outputs)
    if LOAD_FACTOR in outputs:
        if g is None:
            raise InputError("transmission_zeros(..., 'nz'): give g (the case's vehicle.mass.g) to scale nz to g units")
        if station_ft is not None and x_cg_ft is None:
            raise InputError("transmission_zeros(station_ft=...): give x_cg_ft (the case's vehicle.geometry.x_cg) "
                             "so the station's lever arm is known")
    elif station_ft is not None:
        raise InputError(f"station_ft={station_ft!r}: a body station applies to the output nz only")
    g_value = 1.0 if g is None else float(g)
    x_cg = 0.0 if x_cg_ft is None else float(x_cg_ft)
    if not inputs or not outputs:
        raise InputError("transmission zeros need at least one input and one output")
    for seq, what in ((inputs, "input"), (outputs, "output")):
        if len(set(seq)) != len(seq):
            raise InputError(f"an {what} is named twice: {', '.join(seq)}")
    if len(inputs) != len(outputs):
        raise InputError(f"transmission zeros are computed for square channels: {len(inputs)} input(s) "
                         f"({', '.join(inputs)}) but {len(outputs)} output(s) ({', '.join(outputs)}); "
                         "give as many outputs as inputs")
    cols = [model.input_index(u) for u in inputs]
    station = x_cg if station_ft is None else float(station_ft)
    C, D = output_matrices(model, outputs, g=g_value, lever_ft=x_cg - station)
    M, N = system_pencil(model.A, model.B[:, cols], C, D[:, cols])
    z, _, _ = pencil_zeros(M, N)
    poles = sorted_eigenvalues(model.A)
    origin = ORIGIN_RELATIVE * max(1.0, float(np.linalg.norm(M, np.inf)))
    found = []
    for s in _order(z):
        s = 0j if abs(s) <= origin else complex(s)
        cancels = bool(float(np.min(np.abs(poles - s))) <= CANCEL_RELATIVE * max(1.0, abs(s)))
        found.append(Zero(s, cancels))
    units = tuple(output_unit(model, o) for o in outputs)
    return Zeros(inputs, outputs, units, station if LOAD_FACTOR in outputs else None, tuple(found), C, D[:, cols])


#: The standard channels (docs/analysis.md §2): SISO pairs, nz at the mass centre.
STANDARD_CHANNELS: tuple[tuple[str, str], ...] = (
    ("delta", "alpha"), ("delta", "theta"), ("delta", "h"), ("delta", "q"), ("delta", LOAD_FACTOR),
    ("T0", "u"), ("A_D", "u"),
)
