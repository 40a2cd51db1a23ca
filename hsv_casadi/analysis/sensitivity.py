"""Force-uncertainty sensitivity: how the poles and zeros move when the force parts are scaled.

The scale factors k = (k_aero, k_thrust, k_exhaust) multiply the aerodynamic, engine-thrust
and exhaust-gas parts of every load (docs/conventions.md §1; they are the last three entries
of ``p``). Two ways of measuring a change Delta k (docs/analysis.md §3):

* **re-evaluation**: the linear model rebuilt at k + Delta k, its eigenvalues and zeros
  recomputed and matched one to one to the nominal ones (least total distance,
  ``scipy.optimize.linear_sum_assignment``); the operating point is held, or re-trimmed
  (``retrim=True`` in :func:`family_at_trim`);
* **first order, by AD**: dA/dk and dB/dk exact (CasADi's Jacobian of the Jacobian w.r.t. p
  for the nonlinear graph; for the paper's A_ss of Eqs. 79-81, which is linear in the
  derivative parts, dA/dk_i = [T2][c1 S_i.1 | S_i][T3] exactly), then
  ds = y^H dA x / (y^H x) for each simple eigenvalue (x right, y left eigenvector) and
  dz = y^H dM x / (y^H N x) for each zero of the Rosenbrock pencil (M, N). The first-order
  figures are always at the *held* operating point (the derivative of a re-trim is not formed).

Reported in percent of the nominal value: each classified mode's frequency (sqrt(|s1 s2|),
see :mod:`hsv_casadi.analysis.modes`) and damping ratio, each real pole, and each zero of
the chosen channel (a real zero by its value, a complex pair by |z| and its damping).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
from scipy.optimize import linear_sum_assignment

from hsv_casadi.analysis.modes import (
    ModeClassification,
    classify_modes,
    eigen_decomposition,
    pair_frequency,
    paper_coordinates,
)
from hsv_casadi.analysis.zeros import Zeros, output_matrices, pencil_zeros, system_pencil, transmission_zeros
from hsv_casadi.derivatives import Derivatives, stability_derivatives
from hsv_casadi.errors import InputError, PhysicsError
from hsv_casadi.linearize import LinearModel, jacobian_function, jacobian_model, linearize
from hsv_casadi.model.vehicle import VehicleModel, vehicle_values
from hsv_casadi.names import FORCE_SCALES, VEHICLE_PARAMETERS
from hsv_casadi.parameters import EvaluationPoint, Vehicle
from hsv_casadi.statespace import nonlinear_state_space, paper_state_space
from hsv_casadi.trim import TrimPoint, require_converged, trim
from hsv_casadi.trim.result import trim_operating_point

#: Command-line names of the scale factors, in p's order.
SCALE_NAMES = ("aero", "thrust", "exhaust")


def scale_vector(scales: dict[str, float]) -> np.ndarray:
    """(k_aero, k_thrust, k_exhaust) from ``{"aero": 0.9, ...}`` (missing names stay 1)."""
    k = np.ones(3)
    for name, value in scales.items():
        if name not in SCALE_NAMES:
            raise InputError(f"unknown force part {name!r}; the parts are {', '.join(SCALE_NAMES)}")
        if not (math.isfinite(value) and value > 0.0):
            raise InputError(f"scale {name}={value:g}: a force scale factor must be a positive finite number")
        k[SCALE_NAMES.index(name)] = float(value)
    return k


@dataclass(frozen=True)
class LinearFamily:
    """Linear models as a function of the force scales k, with their exact k-derivatives.

    ``linear(k)`` is the model at k (paper coordinates: dtau1 eta, dtau1 eta_dot);
    ``derivative(k)`` is (dA/dk (3, n, n), dB/dk (3, n, m)) at k, operating point held.
    """

    linear: Callable[[np.ndarray], LinearModel]
    derivative: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    description: str
    retrim: bool = False


def paper_family(vehicle: Vehicle, derivatives: Derivatives, *, retrim: Callable[[np.ndarray], Derivatives]
                 | None = None) -> LinearFamily:
    """The paper's A_ss (Eqs. 79-81) with the derivative parts scaled: S = k_a A + k_t T + k_e E.

    A_ss is affine in the derivatives, so dA/dk_i is A_ss of part i alone minus A_ss of none.
    ``retrim(k)`` (optional) gives the derivatives at a re-trimmed point for the re-evaluation.
    """
    d0 = derivatives

    def scaled(d: Derivatives, k: np.ndarray) -> Derivatives:
        return Derivatives(d.point, k[0] * d.aero, k[1] * d.thrust, k[2] * d.exhaust)

    def linear(k: np.ndarray) -> LinearModel:
        base = d0 if retrim is None or np.all(k == 1.0) else retrim(k)
        return paper_state_space(vehicle, scaled(base, k))

    zero = paper_state_space(vehicle, scaled(d0, np.zeros(3)))

    def derivative(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        parts = [paper_state_space(vehicle, scaled(d0, np.eye(3)[i])) for i in range(3)]
        return (np.array([p.A - zero.A for p in parts]), np.array([p.B - zero.B for p in parts]))

    return LinearFamily(linear, derivative, "paper A_ss (Eqs. 73-81) with the derivative parts scaled",
                        retrim is not None)


def scale_jacobian_function(model: VehicleModel) -> ca.Function:
    """``f_jac_k(x, u, p) -> dA_dk, dB_dk``: d vec(A)/dk, d vec(B)/dk (column-major vec), built
    once and kept on the model."""

    def build() -> ca.Function:
        f = model.f
        x, u, p = (ca.SX.sym(n, f.size1_in(i)) for i, n in enumerate(("x", "u", "p")))
        A, B, _ = jacobian_function(model)(x, u, p)
        # p's last three entries are the scales: differentiate w.r.t. p and keep those columns
        dA = ca.jacobian(ca.vec(A), p)[:, p.numel() - 3:]
        dB = ca.jacobian(ca.vec(B), p)[:, p.numel() - 3:]
        return ca.Function("f_jac_k", [x, u, p], [ca.cse(dA), ca.cse(dB)], ["x", "u", "p"], ["dA_dk", "dB_dk"])

    return model.derived("f_jac_k", build)


def graph_family(model: VehicleModel, x: np.ndarray, u: np.ndarray, p: np.ndarray, *,
                 description: str = "", retrim: Callable[[np.ndarray], LinearModel] | None = None) -> LinearFamily:
    """df/dx, df/du of the nonlinear graph at (x, u) with p's scales replaced by k (paper coordinates).

    ``retrim(k)`` (optional) gives the re-trimmed linear model for the re-evaluation.
    """
    x, u, p = (np.asarray(v, dtype=float).ravel() for v in (x, u, p))
    if len(p) < 3 or model.p_names[-3:] != FORCE_SCALES:
        raise InputError(f"graph_family: p must end with {', '.join(FORCE_SCALES)}")
    dtau1 = model.vehicle.elastic.dtau1
    n, m = len(x), len(u)
    s = np.array([dtau1 if i >= 5 else 1.0 for i in range(n)])

    def p_at(k: np.ndarray) -> np.ndarray:
        return np.concatenate([p[:-3], k])

    def held(k: np.ndarray) -> LinearModel:
        return paper_coordinates(jacobian_model(model, x, u, p_at(k), description=description), dtau1)

    def linear(k: np.ndarray) -> LinearModel:
        if retrim is not None and not np.all(k == p[-3:]):
            return retrim(k)
        return held(k)

    def derivative(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dA, dB = (np.asarray(v, dtype=float) for v in scale_jacobian_function(model)(x, u, p_at(k)))
        dA = dA.reshape(n, n, 3, order="F").transpose(2, 0, 1)
        dB = dB.reshape(n, m, 3, order="F").transpose(2, 0, 1)
        return (s[None, :, None] * dA) / s[None, None, :], s[None, :, None] * dB

    return LinearFamily(linear, derivative, description or "exact Jacobian of the nonlinear graph",
                        retrim is not None)


def paper_point_family(model: VehicleModel, point: EvaluationPoint, *, kind: str = "paper") -> LinearFamily:
    """The family at a case operating point (no trim): ``kind`` "paper" (A_ss) or "nonlinear" (graph)."""
    if kind == "paper":
        return paper_family(model.vehicle, stability_derivatives(model, point))
    model.evaluate(point)
    lin = nonlinear_state_space(model, point)
    dtau1 = model.vehicle.elastic.dtau1
    x = lin.x0 / np.array([1, 1, 1, 1, 1, dtau1, dtau1])
    return graph_family(model, x, lin.u0, lin.p, description=lin.description)


@dataclass(frozen=True)
class SensitivityRow:
    """One quantity: nominal value, re-evaluated value and the changes in percent."""

    quantity: str  #: e.g. "pitch/short period frequency"
    unit: str
    nominal: float
    scaled: float  #: re-evaluated at the scaled forces (nan if it has no counterpart)
    change_percent: float  #: 100 (scaled - nominal) / nominal (a relative change: a pole's magnitude)
    first_order_percent: float  #: 100 (dq/dk . Delta k) / nominal, by AD at the held point
    definition: str = ""

    @property
    def as_dict(self) -> dict[str, object]:
        return {"quantity": self.quantity, "unit": self.unit, "nominal": self.nominal, "scaled": self.scaled,
                "change_percent": self.change_percent, "first_order_percent": self.first_order_percent,
                "definition": self.definition}


@dataclass(frozen=True, eq=False)
class Sensitivity:
    """The result of :func:`force_sensitivity`."""

    scales: np.ndarray  #: k of the scaled case (k_aero, k_thrust, k_exhaust)
    description: str
    retrim: bool
    rows: tuple[SensitivityRow, ...]
    eigenvalues: np.ndarray  #: nominal, documented order [rad/s]
    scaled_eigenvalues: np.ndarray  #: matched one to one to ``eigenvalues`` [rad/s]
    eigenvalue_derivatives: np.ndarray  #: (3, n) ds/dk_i [rad/s per unit k]
    zeros: Zeros | None
    scaled_zeros: np.ndarray = field(default_factory=lambda: np.zeros(0, complex))
    zero_derivatives: np.ndarray = field(default_factory=lambda: np.zeros((3, 0), complex))
    classification: ModeClassification | None = None

    def row(self, quantity: str) -> SensitivityRow:
        for r in self.rows:
            if r.quantity == quantity:
                return r
        raise KeyError(f"no row {quantity!r}; rows are {', '.join(r.quantity for r in self.rows)}")


def eigenvalue_derivatives(A: np.ndarray, dA: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(eigenvalues in the documented order, ds_j/dk_i = y_j^H dA_i x_j / (y_j^H x_j), shape (3, n))."""
    w, vl, vr = eigen_decomposition(A)
    den = np.einsum("ij,ij->j", vl.conj(), vr)
    num = np.einsum("ij,kil,lj->kj", vl.conj(), dA, vr)
    return w, num / den[None, :]


def zero_derivatives(M: np.ndarray, N: np.ndarray, dM: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(finite zeros, dz_j/dk_i = y^H dM_i x / (y^H N x), shape (3, n_z)) of the pencil (M, N)."""
    z, vl, vr = pencil_zeros(M, N)
    den = np.einsum("ij,ik,kj->j", vl.conj(), N, vr)
    num = np.einsum("ij,kil,lj->kj", vl.conj(), dM, vr)
    return z, num / den[None, :]


def match(reference: np.ndarray, other: np.ndarray) -> np.ndarray:
    """``other`` reordered to pair one to one with ``reference`` (least total distance; nan if missing)."""
    out = np.full(len(reference), np.nan + 0j, dtype=complex)
    if len(reference) and len(other):
        cost = np.abs(reference[:, None] - other[None, :])
        rows, cols = linear_sum_assignment(cost)
        out[rows] = other[cols]
    return out


def _pct(new: float, old: float) -> float:
    return 100.0 * (new - old) / old if old != 0.0 and math.isfinite(new) else float("nan")


def _pair(s1: complex, s2: complex) -> tuple[float, float]:
    """:func:`~hsv_casadi.analysis.modes.pair_frequency` with NaN for a damping ratio it has not."""
    wn, zeta = pair_frequency(s1, s2)
    return wn, math.nan if zeta is None else zeta


def force_sensitivity(family: LinearFamily, scales: np.ndarray | Sequence[float], *,
                      nominal_scales: Sequence[float] = (1.0, 1.0, 1.0),
                      channel: tuple[Sequence[str], Sequence[str]] | None = ("delta", "theta"),
                      x_cg_ft: float = 0.0, g: float = 32.2, station_ft: float | None = None) -> Sensitivity:
    """Percent changes of modes, real poles and zeros from ``nominal_scales`` to ``scales``.

    ``channel`` = (inputs, outputs) of the zeros to follow (strings for SISO), or None.
    """
    k0 = np.asarray(nominal_scales, dtype=float)
    k1 = np.asarray(scales, dtype=float)
    dk = k1 - k0
    lin0, lin1 = family.linear(k0), family.linear(k1)
    dA, dB = family.derivative(k0)
    w0, dw = eigenvalue_derivatives(lin0.A, dA)
    cls = classify_modes(lin0)
    w0 = cls.eigenvalues
    w1 = match(w0, eigen_decomposition(lin1.A)[0])
    rows: list[SensitivityRow] = []
    label_of = {i: m.label for m in cls.modes for i in m.indices}
    count: dict[str, int] = {}
    for mode in cls.modes:
        if mode.kind == "zero":
            continue
        count[mode.label] = count.get(mode.label, 0) + 1
        name = mode.label if count[mode.label] == 1 else f"{mode.label} ({count[mode.label]})"
        if len(mode.indices) == 2:
            a, b = mode.indices
            wn0, z0 = _pair(w0[a], w0[b])
            wn1, z1 = _pair(w1[a], w1[b])
            dln = 0.5 * (dw[:, a] / w0[a] + dw[:, b] / w0[b]).real @ dk
            rows.append(SensitivityRow(f"{name} frequency", "rad/s", wn0, wn1, _pct(wn1, wn0), 100.0 * dln,
                                       mode.frequency_definition))
            if math.isfinite(z0):
                dz = -((dw[:, a] + dw[:, b]).real @ dk) / (2.0 * wn0) - z0 * dln
                rows.append(SensitivityRow(f"{name} damping ratio", "-", z0, z1, _pct(z1, z0), 100.0 * dz / z0,
                                           "-(s1 + s2) / (2 sqrt(s1 s2))"))
    for j, s in enumerate(w0):
        if s.imag == 0.0 and cls.kinds[j] != "zero":
            ds = float((dw[:, j] @ dk).real)
            rows.append(SensitivityRow(f"real pole {s.real:.4g}", "rad/s", s.real, float(w1[j].real),
                                       _pct(float(w1[j].real), s.real), 100.0 * ds / s.real,
                                       f"a pole of the {label_of[j]} mode"))
    zeros = None
    z1m = np.zeros(0, complex)
    dz_all = np.zeros((3, 0), complex)
    if channel is not None:
        ins, outs = ((c,) if isinstance(c, str) else tuple(c) for c in channel)
        zeros = transmission_zeros(lin0, ins, outs, x_cg_ft=x_cg_ft, g=g, station_ft=station_ft)
        zeros1 = transmission_zeros(lin1, ins, outs, x_cg_ft=x_cg_ft, g=g, station_ft=station_ft)
        cols = [lin0.input_index(u) for u in ins]
        lever = x_cg_ft - (x_cg_ft if station_ft is None else station_ft)
        C0, D0 = output_matrices(lin0, outs, g=g, lever_ft=lever, A=np.zeros_like(lin0.A), B=np.zeros_like(lin0.B))
        M, N = system_pencil(lin0.A, lin0.B[:, cols], zeros.C, zeros.D)
        dM = []
        for i in range(3):
            dC, dD = output_matrices(lin0, outs, g=g, lever_ft=lever, A=dA[i], B=dB[i])
            dM.append(np.block([[dA[i], dB[i][:, cols]], [dC - C0, (dD - D0)[:, cols]]]))
        zr, dzr = zero_derivatives(M, N, np.array(dM))
        # the derivatives in the order of zeros.values
        order = linear_sum_assignment(np.abs(zeros.values[:, None] - zr[None, :]))[1] if len(zr) else []
        dz_all = dzr[:, order] if len(zr) else dz_all
        z0s = zeros.values
        z1m = match(z0s, zeros1.values)
        for j, z in enumerate(zeros.zeros):
            s = z.value
            if z.at_origin or s.imag < 0.0:
                continue
            tag = " (cancels a pole)" if z.cancels_pole else ""
            dzj = complex(dz_all[:, j] @ dk)
            if s.imag == 0.0:
                rows.append(SensitivityRow(f"zero {s.real:.4g} of {zeros.channel}{tag}", "rad/s", s.real,
                                           float(z1m[j].real), _pct(float(z1m[j].real), s.real),
                                           100.0 * dzj.real / s.real, "real zero"))
            else:
                r0, r1 = abs(s), abs(z1m[j])
                dr = (s.conjugate() * dzj).real / r0
                rows.append(SensitivityRow(f"zero |z| {r0:.4g} of {zeros.channel}{tag}", "rad/s", r0, r1,
                                           _pct(r1, r0), 100.0 * dr / r0, "|z| of the complex zero pair"))
                zeta0, zeta1 = -s.real / r0, -z1m[j].real / r1
                dzeta = -dzj.real / r0 - zeta0 * dr / r0
                rows.append(SensitivityRow(f"zero damping {zeta0:.4g} of {zeros.channel}{tag}", "-", zeta0,
                                           zeta1, _pct(zeta1, zeta0), 100.0 * dzeta / zeta0,
                                           "-Re z / |z| of the complex zero pair"))
    return Sensitivity(k1, family.description, family.retrim, tuple(rows), w0, w1, dw, zeros, z1m, dz_all, cls)


def family_at_trim(model: VehicleModel, tp: TrimPoint, *, kind: str = "nonlinear", retrim: bool = False
                   ) -> LinearFamily:
    """The family at a converged trim: ``kind`` "nonlinear" (exact Jacobian) or "paper" (A_ss from
    the derivatives at the trim's operating point); with ``retrim`` the re-evaluation re-trims
    at the scaled forces (same condition and specification), else the point is held."""
    require_converged(tp)
    dtau1 = model.vehicle.elastic.dtau1
    # the trim's own vehicle parameters (its p may set them: hsv.trim(params={"x_cg": ...}))
    vehicle = {n: float(tp.p[model.p_index(n)]) for n in VEHICLE_PARAMETERS}

    def retrimmed(k: np.ndarray) -> TrimPoint:
        new = trim(model, tp.condition, tp.spec,
                   params={**vehicle, **dict(zip(FORCE_SCALES, map(float, k), strict=True))})
        if not new.converged:
            raise PhysicsError(f"no trim at the scaled forces k = ({k[0]:g}, {k[1]:g}, {k[2]:g}): {new.reason}",
                               limit=new.status)
        return new

    where = f"at the trim M = {tp.mach:.4g}, h = {tp.condition.altitude:,.0f} ft"
    held_or_re = "re-trimmed at the scaled forces" if retrim else "operating point held"
    if kind == "paper":
        if vehicle != dict(zip(VEHICLE_PARAMETERS, vehicle_values(model.vehicle), strict=True)):
            raise InputError("model 'paper': the paper's linear model is the case's vehicle; this trim's p sets "
                             "vehicle parameters of its own (use the nonlinear model, or a case with them)",
                             argument="kind")
        d = stability_derivatives(model, trim_operating_point(tp))
        fam = paper_family(model.vehicle, d, retrim=(lambda k: stability_derivatives(
            model, trim_operating_point(retrimmed(k)))) if retrim else None)
        return replace(fam, description=f"{fam.description}, {where}, {held_or_re}")
    if kind != "nonlinear":
        raise InputError(f"model {kind!r}: use 'paper' or 'nonlinear'")
    return graph_family(model, tp.x, tp.u, tp.p,
                        description=f"exact Jacobian of the nonlinear graph {where}, {held_or_re}",
                        retrim=(lambda k: paper_coordinates(linearize(model, retrimmed(k)), dtau1)) if retrim else None)
