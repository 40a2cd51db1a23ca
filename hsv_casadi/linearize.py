"""Exact linear models from algorithmic Jacobians of the nonlinear graph.

``linearize(model, trim_point)`` evaluates A = df/dx and B = df/du of ``f(x, u, p)`` at a
trim (one Function built once per model, no finite differences) and returns a
:class:`LinearModel` that carries its operating point, the names and units of its states,
inputs and outputs, and the coordinates it is in, so that a user can read
``lin.A[lin.state_index("q"), lin.state_index("alpha")]`` and know what it means.

``jacobian_model(model, x, u, p)`` does the same at any point (no trim needed), and
:func:`linearize_batch` evaluates many points in one mapped call.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

import hsv_casadi.codegen as codegen
from hsv_casadi.errors import InputError, PhysicsError
from hsv_casadi.frozen import frozen_array, same_arrays
from hsv_casadi.model.vehicle import CONTROL_UNITS, CONTROLS, STATE_UNITS, STATES, VehicleModel
from hsv_casadi.threads import serialized
from hsv_casadi.trim.result import TrimPoint

if TYPE_CHECKING:
    import control

#: The coordinates of the exact Jacobian of the nonlinear graph: the model's own states.
EXACT_JACOBIAN = "exact Jacobian df/dx, df/du of the nonlinear graph"
#: The coordinates of the paper's A_ss (Eqs. 73-81): eta scaled by dtau1, altitude only through c1.
PAPER_STATE_SPACE = "paper A_ss (Eqs. 73-81)"


@dataclass(frozen=True, eq=False)
class LinearModel:
    """x_dot = A dx + B du about an operating point, with named signals; C = I, D = 0.

    Immutable (its arrays are read-only) and picklable. ``==`` is identity; compare results
    with :meth:`same_as`. ``coordinates`` says which linear model it is: the exact Jacobian of
    the nonlinear graph (:data:`EXACT_JACOBIAN`) or the paper's A_ss (:data:`PAPER_STATE_SPACE`).
    The operating point (``x0``, ``u0``, ``p``, ``xdot0``) is in the model's internal units;
    ``xdot0`` is f(x0, u0, p), zero to round-off at a converged trim.
    """

    A: np.ndarray
    B: np.ndarray
    x0: np.ndarray = field(default_factory=lambda: frozen_array(np.full(len(STATES), np.nan)))
    u0: np.ndarray = field(default_factory=lambda: frozen_array(np.full(len(CONTROLS), np.nan)))
    p: np.ndarray = field(default_factory=lambda: frozen_array([]))
    xdot0: np.ndarray = field(default_factory=lambda: frozen_array(np.full(len(STATES), np.nan)))
    state_names: tuple[str, ...] = STATES
    state_units: tuple[str, ...] = STATE_UNITS
    input_names: tuple[str, ...] = CONTROLS
    input_units: tuple[str, ...] = CONTROL_UNITS
    coordinates: str = EXACT_JACOBIAN
    p_names: tuple[str, ...] = ()
    description: str = ""

    def __post_init__(self) -> None:
        for name in ("A", "B", "x0", "u0", "p", "xdot0"):
            object.__setattr__(self, name, frozen_array(getattr(self, name)))
        n, m = len(self.state_names), len(self.input_names)
        if self.A.shape != (n, n) or self.B.shape != (n, m):
            raise InputError(f"LinearModel: A must be {n}x{n} and B {n}x{m} for the named signals, "
                             f"got {self.A.shape} and {self.B.shape}")

    @property
    def output_names(self) -> tuple[str, ...]:
        """Output names: the states (C = I)."""
        return self.state_names

    @property
    def output_units(self) -> tuple[str, ...]:
        return self.state_units

    @property
    def C(self) -> np.ndarray:
        return frozen_array(np.eye(len(self.state_names)))

    @property
    def D(self) -> np.ndarray:
        return frozen_array(np.zeros((len(self.state_names), len(self.input_names))))

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A in the documented order (:func:`sorted_eigenvalues`)."""
        return sorted_eigenvalues(self.A)

    def same_as(self, other: LinearModel, rtol: float = 1e-9, atol: float = 1e-12) -> bool:
        """Same signals and coordinates, and every array equal within ``rtol`` (docs/conventions.md)."""
        if not isinstance(other, LinearModel):
            return False
        labels = ("state_names", "state_units", "input_names", "input_units", "coordinates", "p_names")
        if any(getattr(self, k) != getattr(other, k) for k in labels):
            return False
        return all(same_arrays(getattr(self, k), getattr(other, k), rtol, atol)
                   for k in ("A", "B", "x0", "u0", "p", "xdot0"))

    def to_control(self, name: str = "hsv") -> control.StateSpace:
        """A python-control ``StateSpace`` with the signal names kept (needs the ``control`` extra)."""
        try:
            import control
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("python-control is needed: pip install 'hsv-casadi[control]'") from exc
        return control.ss(self.A, self.B, self.C, self.D, states=list(self.state_names),
                          inputs=list(self.input_names), outputs=list(self.output_names), name=name)

    def state_index(self, name: str) -> int:
        """The index of a state by name (a row and column of A)."""
        return _index(self.state_names, name, "state")

    def input_index(self, name: str) -> int:
        """The index of an input (delta, A_D, T0) by name (a column of B)."""
        return _index(self.input_names, name, "input")


def _index(names: tuple[str, ...], name: str, what: str) -> int:
    if name not in names:
        raise InputError(f"unknown {what} {name!r}; the {what}s are {', '.join(names)}")
    return names.index(name)


def sorted_eigenvalues(A: np.ndarray) -> np.ndarray:
    """Eigenvalues of A in the one order used everywhere: by decreasing real part, then by
    decreasing imaginary part (a pair lists +j first); documented in docs/conventions.md.
    A may be a stack of matrices (..., n, n): each one's eigenvalues are sorted, (..., n)."""
    ev = np.linalg.eigvals(np.asarray(A, dtype=float))
    order = np.lexsort((-np.round(ev.imag, 12), -np.round(ev.real, 12)), axis=-1)
    return np.take_along_axis(ev, order, axis=-1)


def jacobian_function(model: VehicleModel) -> ca.Function:
    """The named Function ``f_jac(x, u, p) -> (A, B, xdot)`` of a model, built once and kept on the model."""

    def build() -> ca.Function:
        f = model.f
        x, u, p = (ca.SX.sym(n, f.size1_in(i)) for i, n in enumerate(("x", "u", "p")))
        xdot = f(x, u, p)
        return ca.Function("f_jac", [x, u, p], [ca.jacobian(xdot, x), ca.jacobian(xdot, u), xdot],
                           ["x", "u", "p"], ["A", "B", "xdot"])

    return model.derived("f_jac", build)


#: Points per call of the compiled map; larger batches are evaluated in blocks of this size.
_BATCH_BLOCK = 1024


def _batch_evaluator(model: VehicleModel, threads: int, block: int = _BATCH_BLOCK) -> codegen.BlockEvaluator:
    """The model's (A, B, xdot) behind a :class:`~hsv_casadi.codegen.BlockEvaluator` (a
    FunctionBuffer over generated C, the VM without a compiler or with generated C off), kept on
    the model per code-generation switch, thread count and block size.
    ``block=1`` is the single-point path of :func:`jacobian_model`: a buffer call skips most of
    the overhead of a plain Python call of a casadi Function with numpy arguments
    (benchmarks/README.md, bench_linearize.py)."""
    return model.derived(("f_jac evaluator", codegen.enabled(), threads, block),
                         lambda: codegen.BlockEvaluator(jacobian_function(model), block=block, threads=threads))


@serialized
def jacobian_model(model: VehicleModel, x: ArrayLike, u: ArrayLike, p: ArrayLike, description: str = "") -> LinearModel:
    """A = df/dx, B = df/du of the nonlinear model at (x, u, p), by algorithmic differentiation.

    Any point will do (no trim needed); ``xdot0`` records f there.
    """
    sizes = {"x": (np.size(x), len(STATES)), "u": (np.size(u), len(CONTROLS)), "p": (np.size(p), len(model.p_names))}
    for name, (got, want) in sizes.items():
        if got != want:
            what = f" (the model's p: {', '.join(model.p_names)}; model.default_p() gives the case's)" \
                if name == "p" else ""
            raise InputError(f"jacobian_model: {name} must have {want} entries{what}; got {got}", argument=name)
    ev = _batch_evaluator(model, 1, block=1)
    w = np.concatenate([np.ravel(x), np.ravel(u), np.ravel(p)])[None, :]
    A, B, xdot = ev.split(ev(w))
    nx, nu = len(STATES), len(CONTROLS)
    # each output column-major: A[i, j] at j * 7 + i
    A, B = A.reshape(nx, nx, order="F"), B.reshape(nx, nu, order="F")
    return LinearModel(A, B, x0=np.ravel(x), u0=np.ravel(u), p=np.ravel(p), xdot0=xdot.ravel(),
                       p_names=model.p_names, description=description)


@serialized
def linearize(model: VehicleModel, trim_point: TrimPoint, *, allow_unconverged: bool = False) -> LinearModel:
    """A = df/dx, B = df/du at a trim point (algorithmic Jacobians), with named signals.

    A trim that did not converge is refused with a :class:`~hsv_casadi.errors.PhysicsError`
    naming its status, unless ``allow_unconverged=True`` (then the model is linearised where
    the trim stopped, and ``xdot0`` shows how far from equilibrium that is).
    """
    tp = trim_point
    if tp.freestream_mode != model.freestream_mode:
        raise InputError(f"linearize(model, trim_point): the trim point is from a {tp.freestream_mode}-freestream "
                         f"model, this model is {model.freestream_mode}; linearise with the model that trimmed it")
    if not tp.converged and not allow_unconverged:
        raise PhysicsError(f"linearize(model, trim_point): the trim did not converge (status {str(tp.status)!r}: "
                           f"{tp.reason}); pass allow_unconverged=True to linearise there anyway",
                           limit=tp.status)
    text = (f"df/dx, df/du at the {tp.spec.mode} trim, M = {tp.mach:.4g}, h = {tp.condition.altitude:,.0f} ft "
            f"({model.freestream_mode} freestream)")
    return jacobian_model(model, tp.x, tp.u, tp.p, description=text)


@serialized
def linearize_batch(model: VehicleModel, X: ArrayLike, U: ArrayLike, P: ArrayLike, *,
                    threads: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """A and B at N points in one mapped call: X (N, 7), U (N, 3), P (N, n_p) or (n_p,).

    Returns arrays of shape (N, 7, 7) and (N, 7, 3), internal units. Points are evaluated in
    blocks through a FunctionBuffer over generated C (:class:`hsv_casadi.codegen.BlockEvaluator`)
    on ``threads`` threads (default: every core) where a C compiler exists and generated C is on
    (:func:`hsv_casadi.codegen.use_generated_c`), else on CasADi's virtual machine; both give
    the same result.
    """
    X = np.atleast_2d(np.asarray(X, dtype=float))
    U = np.atleast_2d(np.asarray(U, dtype=float))
    n = X.shape[0]
    n_p = model.f.size1_in(2)
    P = np.asarray(P, dtype=float)
    nx, nu = len(STATES), len(CONTROLS)
    if P.ndim == 1 and P.shape != (n_p,):
        raise InputError(f"linearize_batch: P must be (N, {n_p}) or ({n_p},) (the model's p: "
                         f"{', '.join(model.p_names)}); got {P.shape}")
    P = np.broadcast_to(P, (n, n_p)) if P.ndim == 1 else np.atleast_2d(P)
    if X.shape != (n, nx) or U.shape != (n, nu) or P.shape != (n, n_p):
        raise InputError(f"linearize_batch: X must be (N, {nx}), U (N, {nu}) and P (N, {n_p}) or ({n_p},); "
                         f"got {X.shape}, {U.shape}, {P.shape}")
    if n == 0:
        return np.zeros((0, nx, nx)), np.zeros((0, nx, nu))
    if threads is None:
        threads = os.cpu_count() or 1
    ev = _batch_evaluator(model, threads)
    A, B, _ = ev.split(ev(np.hstack([X, U, P])))
    # each output column-major per point: A[i, j] at j * 7 + i
    return A.reshape(n, nx, nx).transpose(0, 2, 1), B.reshape(n, nu, nx).transpose(0, 2, 1)
