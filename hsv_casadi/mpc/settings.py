"""What defines an MPC problem about a trim: horizon, sample time, weights, terminal cost, constraints.

:class:`MPCSettings` is frozen and checks itself on construction; every controller of
:mod:`hsv_casadi.mpc.ocp` takes one. The weights are of the scaled variables
(:mod:`hsv_casadi.mpc.scaling`): ``Q`` of the scaled states and of the integral of the
alpha error (``alpha_integral``), ``R`` of the scaled inputs; both dimensionless. The
constraint names are checked against the model when a controller is built: the validity
margins differ between freestream modes, and ``"margins"`` stands for all of them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Literal, Protocol, TypeAlias

import numpy as np
import numpy.typing as npt

from hsv_casadi.errors import InputError
from hsv_casadi.model.vehicle import CONTROLS, STATES

Terminal = Literal["lqr", "none"]
#: diagonal weights: by name (merged with the defaults) or one number per variable, in order
Weights: TypeAlias = Mapping[str, float] | Sequence[float] | npt.NDArray[np.float64]

#: the states of the controllers' prediction: the model's, then the integral of the alpha error
AUGMENTED_STATES = (*STATES, "alpha_integral")
#: default weights of the scaled states and of the alpha-error integral
DEFAULT_Q: Mapping[str, float] = MappingProxyType({
    "h": 0.0, "u": 1e-4, "alpha": 100.0, "theta": 0.0, "q": 1.0, "eta": 10.0, "eta_dot": 1.0,
    "alpha_integral": 1000.0})
#: default weights of the scaled inputs
DEFAULT_R: Mapping[str, float] = MappingProxyType({"delta": 3.0, "A_D": 30.0, "T0": 30.0})
#: the name that stands for every validity margin of ``model.constraints``
MARGINS = "margins"
#: constraints kept by default: every validity margin, and the bounds of these states
DEFAULT_CONSTRAINTS = (MARGINS, "alpha", "q", "eta", "eta_dot")


def _weights(given: Weights, default: Mapping[str, float], names: tuple[str, ...],
             what: str) -> dict[str, float]:
    """Every weight by name: a mapping merged with ``default``, or one number per name."""
    if isinstance(given, Mapping):
        unknown = set(given) - set(names)
        if unknown:
            raise InputError(f"{what}: unknown name {sorted(unknown)[0]!r}; the names are {', '.join(names)}",
                             argument=what)
        merged = {**default, **given}
        w = np.array([float(merged[n]) for n in names])
    else:
        w = np.asarray(given, dtype=float).ravel()
        if w.size != len(names):
            raise InputError(f"{what}: {len(names)} diagonal weights expected ({', '.join(names)}), got {w.size}",
                             argument=what)
    if not np.all(np.isfinite(w)) or np.any(w < 0.0):
        raise InputError(f"{what}: weights must be finite and >= 0", argument=what)
    return dict(zip(names, (float(v) for v in w), strict=True))


@dataclass(frozen=True)
class MPCSettings:
    """The optimal-control problem a controller solves at every sample (docs/mpc.md).

    ``Q`` and ``R`` are stored complete, by name, whatever form they were given in.
    """

    horizon: int = 50  #: prediction horizon [samples]
    dt: float = 0.02  #: sample time [s]
    #: weights of the scaled states and of ``alpha_integral`` (:data:`AUGMENTED_STATES`)
    Q: Weights = field(default_factory=lambda: DEFAULT_Q)
    #: weights of the scaled inputs (:data:`~hsv_casadi.model.vehicle.CONTROLS`), each > 0
    R: Weights = field(default_factory=lambda: DEFAULT_R)
    #: ``"lqr"``: the discrete LQR cost-to-go of the trim's linear model on the last node
    terminal: Terminal = "lqr"
    #: validity margins (``"margins"`` for all, or by name) and states whose bounds are kept
    constraints: tuple[str, ...] = DEFAULT_CONSTRAINTS

    def __post_init__(self) -> None:
        if not (isinstance(self.horizon, int) and self.horizon >= 1):
            raise InputError(f"horizon = {self.horizon!r}: a whole number of samples >= 1", argument="horizon")
        if not (isinstance(self.dt, int | float) and math.isfinite(self.dt) and self.dt > 0.0):
            raise InputError(f"dt = {self.dt!r} s: the sample time must be a positive finite number of seconds",
                             argument="dt")
        if self.terminal not in ("lqr", "none"):
            raise InputError(f"terminal = {self.terminal!r}: use 'lqr' or 'none'", argument="terminal")
        Q = _weights(self.Q, DEFAULT_Q, AUGMENTED_STATES, "Q")
        R = _weights(self.R, DEFAULT_R, CONTROLS, "R")
        if any(v <= 0.0 for v in R.values()):
            raise InputError("R: every input weight must be > 0 (the QP needs a positive definite Hessian)",
                             argument="R")
        if isinstance(self.constraints, str) or not all(isinstance(n, str) for n in self.constraints):
            raise InputError(f"constraints = {self.constraints!r}: a tuple of names", argument="constraints")
        object.__setattr__(self, "dt", float(self.dt))
        object.__setattr__(self, "Q", MappingProxyType(Q))
        object.__setattr__(self, "R", MappingProxyType(R))
        object.__setattr__(self, "constraints", tuple(self.constraints))

    def __hash__(self) -> int:
        assert isinstance(self.Q, Mapping) and isinstance(self.R, Mapping)
        return hash((self.horizon, self.dt, tuple(self.Q.items()), tuple(self.R.items()), self.terminal,
                     self.constraints))

    @property
    def state_weights(self) -> np.ndarray:
        """The diagonal of Q, in the order of :data:`AUGMENTED_STATES`."""
        assert isinstance(self.Q, Mapping)
        return np.array([self.Q[n] for n in AUGMENTED_STATES])

    @property
    def input_weights(self) -> np.ndarray:
        """The diagonal of R, in the order of the inputs (delta, A_D, T0)."""
        assert isinstance(self.R, Mapping)
        return np.array([self.R[n] for n in CONTROLS])


#: the settings of every default (horizon 50, dt 0.02 s, DEFAULT_Q, DEFAULT_R, LQR terminal cost)
DEFAULT_SETTINGS = MPCSettings()


#: what the tracking controllers weigh (:mod:`hsv_casadi.mpc.tracking`): the errors of the tracked
#: outputs (altitude h, flight speed V, flight-path angle gamma) and of their integrals, then the
#: deviation of states from the steady state that meets the reference
TRACKING_WEIGHTS = ("h", "V", "gamma", "h_integral", "V_integral", "alpha", "theta", "q", "eta", "eta_dot")
#: default weights of the tracking controllers, of the scaled errors (h / 1e4 ft, V / 1e3 ft/s, gamma / 0.1 rad):
#: Bryson's rule about 10 ft and 3 ft/s of error, the integrals a decade slower (docs/mpc.md, "Tracking weights")
DEFAULT_TRACKING_Q: Mapping[str, float] = MappingProxyType({
    "h": 1e6, "V": 1e5, "gamma": 1e3, "h_integral": 1e4, "V_integral": 4e3, "alpha": 10.0, "theta": 0.0,
    "q": 1.0, "eta": 10.0, "eta_dot": 1.0})
#: default input weights of the tracking controllers, of the scaled deviation from the target input
#: (delta / 0.1 rad, A_D / 0.1, T0 / 1000 R): they also choose how the target shares thrust between A_D and T0
DEFAULT_TRACKING_R: Mapping[str, float] = MappingProxyType({"delta": 1.0, "A_D": 3.0, "T0": 10.0})


@dataclass(frozen=True)
class TrackingSettings:
    """The problem of a tracking controller (:func:`hsv_casadi.mpc.controller`; docs/mpc.md).

    ``Q`` weighs the scaled output errors and their integrals and the scaled deviation of states
    from the steady state that meets the reference (:data:`TRACKING_WEIGHTS`), ``R`` the scaled
    deviation of the inputs from that steady state's; both dimensionless, stored complete by name.
    The LQR uses the weights alone (no horizon, no constraints but the input bounds).
    """

    horizon: int = 50  #: prediction horizon [samples]
    dt: float = 0.02  #: sample time [s]
    Q: Weights = field(default_factory=lambda: DEFAULT_TRACKING_Q)
    R: Weights = field(default_factory=lambda: DEFAULT_TRACKING_R)
    #: validity margins (``"margins"`` for all, or by name) and states whose bounds are kept
    constraints: tuple[str, ...] = DEFAULT_CONSTRAINTS
    #: how far inside its limit each linearised margin is held, in units of its scale
    #: (``model.constraint_scales``): room for the curvature the linearisation does not see
    margin_backoff: float = 0.05

    def __post_init__(self) -> None:
        if not (isinstance(self.margin_backoff, int | float) and 0.0 <= self.margin_backoff < 1.0):
            raise InputError(f"margin_backoff = {self.margin_backoff!r}: a fraction of each margin's scale in [0, 1)",
                             argument="margin_backoff")
        base = MPCSettings(horizon=self.horizon, dt=self.dt, terminal="none", constraints=self.constraints)
        Q = _weights(self.Q, DEFAULT_TRACKING_Q, TRACKING_WEIGHTS, "Q")
        R = _weights(self.R, DEFAULT_TRACKING_R, CONTROLS, "R")
        if any(v <= 0.0 for v in R.values()):
            raise InputError("R: every input weight must be > 0 (the QP needs a positive definite Hessian)",
                             argument="R")
        object.__setattr__(self, "dt", base.dt)
        object.__setattr__(self, "Q", MappingProxyType(Q))
        object.__setattr__(self, "R", MappingProxyType(R))
        object.__setattr__(self, "constraints", base.constraints)

    def __hash__(self) -> int:
        assert isinstance(self.Q, Mapping) and isinstance(self.R, Mapping)
        return hash((self.horizon, self.dt, tuple(self.Q.items()), tuple(self.R.items()), self.constraints,
                     self.margin_backoff))

    def weight(self, name: str) -> float:
        """One weight of ``Q`` (:data:`TRACKING_WEIGHTS`) by name."""
        assert isinstance(self.Q, Mapping)
        return float(self.Q[name])

    @property
    def input_weights(self) -> np.ndarray:
        """The diagonal of R, in the order of the inputs (delta, A_D, T0)."""
        assert isinstance(self.R, Mapping)
        return np.array([self.R[n] for n in CONTROLS])


DEFAULT_TRACKING_SETTINGS = TrackingSettings()


class SampleTiming(Protocol):
    """What a controller's settings say about its sampling (:class:`MPCSettings`, :class:`TrackingSettings`)."""

    @property
    def horizon(self) -> int: ...

    @property
    def dt(self) -> float: ...


class SampledBySettings:
    """The horizon and sample time of a controller, read from its ``settings`` (one place for
    every controller class: :mod:`~hsv_casadi.mpc.ocp` and :mod:`~hsv_casadi.mpc.tracking`)."""

    settings: SampleTiming

    @property
    def horizon(self) -> int:
        """The prediction horizon [samples] (``settings.horizon``)."""
        return self.settings.horizon

    @property
    def dt(self) -> float:
        """The sample time [s] (``settings.dt``)."""
        return self.settings.dt
