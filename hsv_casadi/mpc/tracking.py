"""Controllers that track altitude and speed: gain-scheduled LQR, linear MPC, LPV MPC and RTI NMPC.

All four follow a reference ``{"h": ft, "V": ft/s, "gamma": rad, "h_dot": ft/s, "V_dot": ft/s^2}``
(missing h, V: the trim's values; missing rates: 0; missing gamma: asin(h_dot / V), the climb
the rates ask for) with integral action on the altitude and speed errors, in the scaled variables of
:mod:`hsv_casadi.mpc.scaling` about the trim they are built at. Their prediction state is
the model's seven states followed by the integrals of the scaled h and V errors,
``z_{k+1} = z_k + dt (y_k - y_ref)``; the cost (weights :class:`~hsv_casadi.mpc.settings.TrackingSettings`)
weighs the output errors (h, V = u / cos(alpha), gamma = theta - alpha), the integrals, and the
deviation of the states and inputs from a steady state (x_t, u_t) that meets the reference:

* ``"lqr"`` (:class:`ScheduledLQR`): u = u_t - K (a - a_t), the gain K of the discrete LQR
  (Riccati equation) of the augmented zero-order-hold model, designed at nodes of a Mach x
  altitude grid from the schedule's A, B and interpolated bilinearly to the current Mach and
  altitude (one gain at the trim without a schedule); the inputs clipped to their bounds. It keeps
  no validity margin: it is the classic baseline the MPCs are measured against;
* ``"mpc"`` (:class:`LinearTrackingMPC`): the trim's zero-order-hold model, condensed once;
* ``"lpv-mpc"`` (:class:`TrackingMPC` with a schedule): at every sample the schedule's trim and
  A, B at the current Mach and altitude give an affine prediction model, the margins linearised
  at the current state and last input;
* ``"nmpc"`` (:class:`TrackingMPC` without one): real-time iteration on the RK4 step of the
  nonlinear model (as ``ocp(..., method="rti")``), the margins linearised along the guess.

The target (x_t, u_t) is the state and input that meet the reference's outputs while moving at
its rates (A dx + B du = (h_dot, u_dot, 0, ...), C dx = the output errors, solved least-norm with
the continuous A, B): about the schedule's trim at the reference's Mach and altitude with the
schedule's A, B there when there is a schedule, else about the design trim. The reference's rates
are fed forward: the MPCs predict the target and the reference moving at them over the horizon,
so a ramp is followed without the lag of a steady-state target; the integrals remove what the
feedforward gets wrong. Every validity margin
and state bound named in the settings and the input bounds are hard constraints of the MPCs' QPs
(:mod:`hsv_casadi.mpc.qp`), each linearised margin held ``settings.margin_backoff`` of its scale
inside its limit (the QP puts its solution on an active constraint; the margin's curvature
would otherwise take the plant just past it). A QP without a solution does not raise: the step applies the next input
of the last plan (the last input when there is none) and says why in ``MPCStep.status``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import NamedTuple, Protocol

import casadi as ca
import numpy as np
import numpy.typing as npt
from scipy.linalg import expm, solve_discrete_are

from hsv_casadi.atmosphere import us1976
from hsv_casadi.codegen import BufferedCall, compiled
from hsv_casadi.errors import InputError, PhysicsError
from hsv_casadi.linearize import LinearModel, linearize
from hsv_casadi.model.shared import shared_graph
from hsv_casadi.model.vehicle import CONTROLS, STATES, VehicleModel
from hsv_casadi.mpc.blas import one_blas_thread, single_threaded_blas
from hsv_casadi.mpc.condense import gradient, hessian, node_rows, on_nodes, predict, state_rows, weighted
from hsv_casadi.mpc.discretize import check_sample_time, discretize_linear
from hsv_casadi.mpc.ocp import MPCStep, expand_constraints, stage_function
from hsv_casadi.mpc.qp import DenseQP, DualActiveSet, QPResult
from hsv_casadi.mpc.riccati import RiccatiQP
from hsv_casadi.mpc.scaling import Scaling, scaled_margins, scaling
from hsv_casadi.mpc.settings import DEFAULT_TRACKING_SETTINGS, SampledBySettings, TrackingSettings
from hsv_casadi.reciprocals import shared_reciprocals
from hsv_casadi.threads import serialized
from hsv_casadi.trim.result import TrimPoint

#: the signals a reference may name: altitude [ft], flight speed [ft/s], flight-path angle [rad],
#: and the rates of the altitude and speed references [ft/s, ft/s^2] (fed forward)
REFERENCE_NAMES = ("h", "V", "gamma", "h_dot", "V_dot")
_REFERENCE_SET = frozenset(REFERENCE_NAMES)
H, U_B, ALPHA, THETA = (STATES.index(n) for n in ("h", "u", "alpha", "theta"))
N_X, N_U = len(STATES), len(CONTROLS)
#: the prediction's state: the model's seven, then the integrals of the h and V errors
N_A = N_X + 2


class ScheduledPointLike(Protocol):
    """What a schedule gives at one Mach and altitude: the trim and its continuous A, B."""

    @property
    def x(self) -> np.ndarray: ...

    @property
    def u(self) -> np.ndarray: ...

    @property
    def A(self) -> np.ndarray: ...

    @property
    def B(self) -> np.ndarray: ...


class ScheduleLike(Protocol):
    """The part of :class:`hsv_casadi.schedule.Schedule` the controllers use."""

    def at(self, mach: float, altitude: float, /) -> ScheduledPointLike: ...


def flight_speed(x: npt.ArrayLike) -> float:
    """V = u / cos(alpha) [ft/s] of a state vector (docs/model.md, the body-axis speeds)."""
    x = np.asarray(x, dtype=float)
    return float(x[U_B] / math.cos(x[ALPHA]))


def speed_of_sound(h_ft: float) -> float:
    """a(h) [ft/s] of the US Standard Atmosphere 1976 (:func:`hsv_casadi.atmosphere.us1976`)."""
    return float(us1976(float(h_ft))[3])


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The exact zero-order hold of continuous (A, B): expm([[A, B], [0, 0]] dt)."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * dt)
    return E[:n, :n], E[:n, n:]


#: The margins one input sets at the current state, monotone in it, and the way that input
#: restores them, in the order they are restored (docs/mpc.md, "The input guard"): the diffuser
#: by a wider throat (A_D up, Eqs. (17)-(19); it sets M2, which the combustor's margin depends
#: on), then the combustor by less heat (T0 down, Eqs. (20)-(22)).
GUARDED: dict[str, tuple[str, float]] = {"diffuser_started": ("A_D", 1.0), "combustor_unchoked": ("T0", -1.0)}
#: What the guard leaves of a guarded margin at the applied input (its units, dimensionless).
GUARD_CUSHION = 0.01


class CondensedQP(NamedTuple):
    """min 1/2 U' H U + g' U s.t. lb <= G U <= ub; the predicted states a = free + Gam U."""

    H: np.ndarray
    g: np.ndarray
    G: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    free: np.ndarray  #: (N + 1, n_a), the states at U = 0
    Gam: np.ndarray  #: (N + 1, n_a, N m)


class _Tracking(SampledBySettings):
    """What every tracking controller shares: scaling, weights, references, targets, integrals."""

    kind = ""
    settings: TrackingSettings

    @serialized
    @one_blas_thread
    def __init__(self, model: VehicleModel, trim_point: TrimPoint,
                 settings: TrackingSettings = DEFAULT_TRACKING_SETTINGS, schedule: ScheduleLike | None = None) -> None:
        if not isinstance(settings, TrackingSettings):
            raise InputError(f"settings = {settings!r}: a TrackingSettings", argument="settings")
        if not trim_point.converged:
            raise PhysicsError(f"no converged trim to build a controller about: {trim_point.reason}", limit="trim")
        self.model, self.trim_point, self.settings, self.schedule = model, trim_point, settings, schedule
        self.p = np.asarray(trim_point.p, dtype=float)  #: the model's parameter vector, the trim's
        self.scaling: Scaling = scaling(model, trim_point.x, trim_point.u)
        sc = self.scaling
        #: the trim's outputs h [ft], V [ft/s], gamma [rad] and their scales (the scaled errors' units)
        self.y0 = np.array([trim_point.x[H], flight_speed(trim_point.x), trim_point.x[THETA] - trim_point.x[ALPHA]])
        self.s_y = np.array([sc.s_x[H], sc.s_x[U_B], sc.s_x[ALPHA]])
        self._y0_floats = tuple(float(v) for v in self.y0)  # as floats, for :meth:`reference_hat`
        self._s_y_floats = tuple(float(v) for v in self.s_y)
        self._cos_alpha_trim = math.cos(float(trim_point.x[ALPHA]))
        self.R = np.diag(settings.input_weights)
        self._r = np.array(settings.input_weights, dtype=float)  # R's diagonal, as the Riccati QP takes it
        self._weights: tuple[np.ndarray, np.ndarray] | None = None  # :meth:`weights`' fixed parts
        self.constraint_names = expand_constraints(model, settings.constraints)
        self.margin_names = tuple(n for n in self.constraint_names if n in model.constraint_names)
        self.margins_hat = scaled_margins(model, sc, self.margin_names)
        self.bounded_state_indices = [STATES.index(n) for n in self.constraint_names if n in STATES]
        sel = self.bounded_state_indices
        lo = np.array([model.bounds[STATES[i]][0] for i in sel])
        hi = np.array([model.bounds[STATES[i]][1] for i in sel])
        self.x_lo = (lo - sc.x0[sel]) / sc.s_x[sel]
        self.x_hi = (hi - sc.x0[sel]) / sc.s_x[sel]
        self.u_lo = sc.scale_u([model.bounds[n][0] for n in CONTROLS])
        self.u_hi = sc.scale_u([model.bounds[n][1] for n in CONTROLS])
        self._input_bounds = (sc.unscale_u(self.u_lo), sc.unscale_u(self.u_hi))  # internal units
        self.linear_model: LinearModel = linearize(model, trim_point)
        zd = discretize_linear(self.linear_model, self.dt)
        self.A_trim, self.B_trim = sc.scale_linear(zd.A_d, zd.B_d)
        Ac, Bc = sc.scale_linear(self.linear_model.A, self.linear_model.B)
        self.z = np.zeros(2)  # the integrals of the scaled h and V errors, the controller's own state
        #: the trim's output rows, and the least-norm map from the outputs' references to a steady state
        self.C_trim = self.output_rows(np.asarray(trim_point.x, dtype=float))[0]
        self._target_map = _target_map(Ac, Bc, self.C_trim, settings.input_weights)
        self.u_last = np.array(trim_point.u, dtype=float)
        self.last: MPCStep | None = None
        self._margins = BufferedCall(compiled(model.constraints))
        self._guards = [(model.constraint_names.index(n), CONTROLS.index(c), d) for n, (c, d) in GUARDED.items()
                        if n in self.margin_names]
        #: :meth:`solve_affine`'s QP by the Riccati recursion (the MPCs that change their model)
        self._riccati: RiccatiQP | None = None

    name = property(lambda self: self.kind, doc="the controller's kind (``controller(kind, ...)``)")

    def reset(self) -> None:
        """Forget the integral states and the warm start."""
        self.z = np.zeros(2)
        self.u_last = np.array(self.trim_point.u, dtype=float)
        self.last = None

    # outputs, weights and targets ------------------------------------------------------------
    def outputs_hat(self, x: np.ndarray) -> np.ndarray:
        """The scaled h, V and gamma errors from the trim's outputs at the state ``x`` (internal units)."""
        return np.array(self._output_terms(x)[:3])

    def _output_terms(self, x: np.ndarray) -> tuple[float, float, float, float, float]:
        """:meth:`outputs_hat` and the entries C[1, U_B], C[1, ALPHA] of :meth:`output_rows`' C,
        the two that depend on ``x`` (the others: C[0, H] = 1, C[2, THETA] and C[2, ALPHA]
        constant), as floats: the one place the outputs are defined."""
        sc, y0, s_y = self.scaling, self.y0, self.s_y
        u_b, a = float(x[U_B]), float(x[ALPHA])
        cos_a = math.cos(a)
        return ((float(x[H]) - y0[0]) / s_y[0], (u_b / cos_a - y0[1]) / s_y[1], (float(x[THETA]) - a - y0[2]) / s_y[2],
                sc.s_x[U_B] / (cos_a * s_y[1]), u_b * math.sin(a) / cos_a ** 2 * sc.s_x[ALPHA] / s_y[1])

    def output_rows(self, x: np.ndarray, x_hat: np.ndarray | None = None, y_hat: np.ndarray | None = None
                    ) -> tuple[np.ndarray, np.ndarray]:
        """``C`` (3 x 7) and ``o`` with y_hat = C x_hat + o exact at ``x`` (internal units) and
        linear about it: the scaled h, V and gamma errors from the trim's outputs (``x_hat``,
        ``y_hat``: x scaled and :meth:`outputs_hat` of x, where the caller has them)."""
        sc = self.scaling
        *y, c_u, c_a = self._output_terms(x)
        C = np.zeros((3, N_X))
        C[0, H] = 1.0
        C[1, U_B], C[1, ALPHA] = c_u, c_a
        C[2, THETA], C[2, ALPHA] = sc.s_x[THETA] / self.s_y[2], -sc.s_x[ALPHA] / self.s_y[2]
        y_hat = np.array(y) if y_hat is None else y_hat
        return C, y_hat - C @ (sc.scale_x(x) if x_hat is None else x_hat)

    def weights(self, C: np.ndarray) -> np.ndarray:
        """The weight of the augmented state's deviation from its target (N_A x N_A)."""
        if self._weights is None:  # the settings' parts, once: the outputs' weights and the diagonal
            s = self.settings
            diagonal = np.zeros(N_A)
            for n in ("alpha", "theta", "q", "eta", "eta_dot"):
                diagonal[STATES.index(n)] = s.weight(n)
            diagonal[N_X], diagonal[N_X + 1] = s.weight("h_integral"), s.weight("V_integral")
            self._weights = (np.array([s.weight(n) for n in ("h", "V", "gamma")]), np.diag(diagonal))
        w_y, Q0 = self._weights
        Q = Q0.copy()
        Q[:N_X, :N_X] += (C.T * w_y) @ C
        return Q

    def augment(self, A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A, B of the augmented scaled model (one pair): the h and V rows of ``C`` integrated."""
        Aa = np.zeros((N_A, N_A))
        Aa[:N_X, :N_X] = A
        Aa[N_X:, :N_X] = self.dt * C[:2]
        Aa[N_X:, N_X:] = np.eye(2)
        Ba = np.zeros((N_A, N_U))
        Ba[:N_X] = B
        return Aa, Ba

    def lqr(self, A: np.ndarray, B: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The discrete LQR (gain K, cost-to-go P) of the augmented model with these weights."""
        Aa, Ba = self.augment(A, B, C)
        Q = self.weights(C)
        try:
            P = solve_discrete_are(Aa, Ba, Q, self.R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise InputError(f"the Riccati equation of the tracking weights has no stabilising solution ({exc}); "
                             "weigh h, V and their integrals", argument="Q") from None
        P = 0.5 * (P + P.T)
        K = np.linalg.solve(self.R + Ba.T @ P @ Ba, Ba.T @ P @ Aa)
        return K, P

    def reference_hat(self, reference: Mapping[str, float] | None) -> tuple[np.ndarray, dict[str, float]]:
        """The scaled h, V, gamma references, and the reference complete in internal units (the
        rates 0 where not given, gamma the climb the altitude rate asks for where not given)."""
        ref = reference or {}
        if not _REFERENCE_SET.issuperset(ref):
            raise InputError(f"reference: {sorted(set(ref) - _REFERENCE_SET)[0]!r} cannot be commanded; the "
                             f"references are 'h' [ft], 'V' [ft/s], 'gamma' [rad], 'h_dot' [ft/s] and 'V_dot' "
                             f"[ft/s^2]", argument="reference")
        (h0, V0, gamma0), (s_h, s_V, s_gamma) = self._y0_floats, self._s_y_floats
        h, V = float(ref.get("h", h0)), float(ref.get("V", V0))
        h_dot, V_dot = float(ref.get("h_dot", 0.0)), float(ref.get("V_dot", 0.0))
        if "gamma" in ref:
            gamma = float(ref["gamma"])
        elif "h_dot" in ref:
            gamma = math.asin(max(-1.0, min(1.0, h_dot / V)))
        else:
            gamma = gamma0
        if not (math.isfinite(h) and math.isfinite(V) and math.isfinite(h_dot) and math.isfinite(V_dot)
                and math.isfinite(gamma)):
            raise InputError(f"reference = {dict(ref)!r}: every value must be finite", argument="reference")
        full = {"h": h, "V": V, "h_dot": h_dot, "V_dot": V_dot, "gamma": gamma}
        return np.array(((h - h0) / s_h, (V - V0) / s_V, (gamma - gamma0) / s_gamma)), full

    def reference_rates_hat(self, ref: dict[str, float]) -> np.ndarray:
        """The rates of the scaled h and V references [1/s]."""
        return np.array([ref["h_dot"], ref["V_dot"]]) / self.s_y[:2]

    def target(self, ref: dict[str, float], ref_hat: np.ndarray, x: np.ndarray, x_hat: np.ndarray | None = None,
               y_hat: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The scaled target (x_t, u_t) and the rate of x_t: the least-norm solution of
        A dx + B du = (h_dot, u_dot, 0, ...), C dx = (output errors) with the continuous scaled
        A, B and the output rows C about the schedule's trim at the reference's Mach and altitude
        (there is a schedule), else about the design trim (the offset of C exact at ``x``;
        ``x_hat``, ``y_hat``: x scaled and :meth:`outputs_hat` of x, where the caller has them)."""
        sc = self.scaling
        if self.schedule is not None:
            xdot = self.target_rates(ref)
            pt = self.schedule.at(ref["V"] / speed_of_sound(ref["h"]), ref["h"])
            xs = np.asarray(pt.x, dtype=float)
            Ac, Bc = sc.scale_linear(np.asarray(pt.A), np.asarray(pt.B))
            C, o = self.output_rows(xs)
            x_s, u_s = sc.scale_x(xs), sc.scale_u(pt.u)
            rhs = np.concatenate([xdot, ref_hat - C @ x_s - o])
            sol = _target_solution(Ac, Bc, C, self.settings.input_weights, rhs)
            return x_s + sol[:N_X], u_s + sol[N_X:], xdot
        q = self.trim_target_rhs(ref, ref_hat, x, sc.scale_x(x) if x_hat is None else x_hat, y_hat)
        sol = self._target_map @ q
        return sol[:N_X], sol[N_X:], q[:N_X]

    def target_rates(self, ref: dict[str, float]) -> np.ndarray:
        """The scaled state rates the target moves at: the reference's h_dot and V_dot."""
        xdot = np.zeros(N_X)
        xdot[H] = ref["h_dot"] / self.scaling.s_x[H]
        xdot[U_B] = ref["V_dot"] * self._cos_alpha_trim / self.scaling.s_x[U_B]
        return xdot

    def trim_target_rhs(self, ref: dict[str, float], ref_hat: np.ndarray, x: np.ndarray, x_hat: np.ndarray,
                        y_hat: np.ndarray | None = None) -> np.ndarray:
        """What the design trim's target map takes (the target (x_t, u_t) = its map times this):
        the target's state rates and the output errors, the output rows' offset exact at ``x``."""
        y_hat = self.outputs_hat(x) if y_hat is None else y_hat
        return np.concatenate([self.target_rates(ref), ref_hat - y_hat + self.C_trim @ x_hat])

    @serialized
    def step(self, x: npt.ArrayLike, reference: Mapping[str, float] | None = None) -> MPCStep:
        """The input to apply now at the measured state ``x`` (internal units), following
        ``reference`` ({"h": ft, "V": ft/s, "gamma": rad}; missing: the trim's values)."""
        t0 = time.perf_counter()
        xv = np.asarray(x, dtype=float).ravel()
        ref_hat, ref = self.reference_hat(reference)
        with single_threaded_blas():
            out = self._step(xv, ref_hat, ref)
        # the QP meets its bounds to its tolerance; the plant gets inputs inside them exactly
        lo, hi = self._input_bounds
        u, guarded = self.guard(xv, np.minimum(np.maximum(out.u, lo), hi))
        y_hat = self.outputs_hat(xv)[:2]
        self.z = self.z + self.dt * (y_hat - ref_hat[:2])
        self.u_last = u
        status = out.status if not guarded else f"{out.status}; guarded: {', '.join(guarded)}"
        self.last = out.finished(time.perf_counter() - t0, u=u, status=status)
        return self.last

    def _step(self, x: np.ndarray, ref_hat: np.ndarray, ref: dict[str, float]) -> MPCStep:
        raise NotImplementedError

    def guard(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, list[str]]:
        """The input with every guarded margin (:data:`GUARDED`) at least :data:`GUARD_CUSHION`
        at the measured state, by the exact model: the controllers hold the margins as linearised
        constraints, whose curvature (the combustor near Mach 10, or a plant whose thrust is off)
        can leave the nonlinear margin short of its bound. Where the margin is short, the one input
        that sets it moves the restoring way, by regula falsi on the exact margin (a few evaluations
        of the compiled constraints), as far as needed and no further; its bound is the farthest it
        goes. Returns the input and the margins it moved for."""
        moved: list[str] = []
        at_u = None  # every margin at u (one evaluation while no guard has moved u)
        for row, j, direction in self._guards:
            def margin(v: float, j: int = j, row: int = row, base: np.ndarray = u) -> float:
                w = base.copy()
                w[j] = v
                return float(self._margins(x, w, self.p)[0][row]) - GUARD_CUSHION
            if at_u is None:
                at_u = np.array(self._margins(x, u, self.p)[0], dtype=float)
            bad, m_bad = float(u[j]), float(at_u[row]) - GUARD_CUSHION
            if not m_bad < 0.0:
                continue
            at_u = None
            lo, hi = self.model.bounds[CONTROLS[j]]
            good = float(hi if direction > 0 else lo)
            m_good = margin(good)
            if m_good < 0.0:  # no setting of this input restores it: as far as it goes
                u = u.copy()
                u[j] = good
                moved.append(self.model.constraint_names[row])
                continue
            side = 0
            for _ in range(30):  # Illinois regula falsi, the bracket [bad, good] kept
                v = good - m_good * (good - bad) / (m_good - m_bad)
                m_v = margin(v)
                if m_v >= 0.0:
                    good, m_good = v, m_v
                    m_bad = m_bad / 2.0 if side == 1 else m_bad
                    side = 1
                    if m_v <= 1e-6:
                        break
                else:
                    bad, m_bad = v, m_v
                    m_good = m_good / 2.0 if side == -1 else m_good
                    side = -1
            u = u.copy()
            u[j] = good
            moved.append(self.model.constraint_names[row])
        return u, moved

    def _hold(self, x: np.ndarray, why: str) -> MPCStep:
        """The step when the QP has no solution: the next input of the last plan (the plan shifted
        by one sample, its last input repeated), or the last input without a plan; says why."""
        N = self.horizon
        if self.last is not None and self.last.predicted_u.shape[0] > 1:
            U = np.vstack([self.last.predicted_u[1:], self.last.predicted_u[-1:]])
            X = np.vstack([self.last.predicted_x[1:], self.last.predicted_x[-1:]])
            return MPCStep(U[0], 0.0, 0, 0, X, U, why)
        return MPCStep(self.u_last, 0.0, 0, 0, np.tile(x, (N + 1, 1)), np.tile(self.u_last, (N, 1)), why)

    # the condensed QP of an affine (time-varying) model, in absolute scaled inputs --------------
    def solve_affine(self, a0: np.ndarray, A: np.ndarray, B: np.ndarray, d: np.ndarray, Q: np.ndarray,
                     Q_N: np.ndarray, a_t: np.ndarray, u_t: np.ndarray, c0: np.ndarray, Cx: np.ndarray,
                     Cu: np.ndarray, qp: DualActiveSet | None
                     ) -> tuple[np.ndarray, np.ndarray, DualActiveSet, QPResult]:
        """min sum (a_k - a_t,k)' Q (a_k - a_t,k) (Q_N last) + (u_k - u_t)' R (u_k - u_t) (``a_t``:
        (N, n_a), the targets of the nodes k = 1..N) subject to
        a_{k+1} = A_k a_k + B_k u_k + d_k, c0_k + Cx_k x_k + Cu_k u_k >= 0, the state and input
        bounds; returns (U, predicted a), the QP solver (its working set starts the next QP) and
        its result. By the Riccati recursion over the stages (:mod:`hsv_casadi.mpc.riccati`) where
        the controller has it and the working set fits it, else condensed and solved densely."""
        N = self.horizon
        parts = (("state", a0), ("model", A), ("model", B), ("model", d), ("margins", c0), ("margins", Cx),
                 ("margins", Cu))
        # one sum first (NaN and inf carry through it; these entries are far from overflowing), each
        # part only where it is not finite, to name the one that is not
        if not math.isfinite(sum(float(v.sum()) for _name, v in parts)):
            for name, value in parts:
                if not np.isfinite(value).all():
                    raise PhysicsError(f"the MPC's QP: its {name} is not finite (NaN or inf)", limit="finite")
        active = qp.active if qp is not None else ()
        rq = self._riccati
        # the stages, unless the last QP went dense with a working set they cannot hold (it would
        # again, after as many iterations: on a stretch of such samples the dense QP alone)
        if rq is not None and not (isinstance(qp, DenseQP) and rq.crowded(active)):
            rq.active = active
            try:
                U, X, res = rq.solve(*self.riccati_inputs(a0, A, B, d, Q, Q_N, a_t, u_t, c0, Cx, Cu))
                return U, X, rq, res
            except np.linalg.LinAlgError:  # a working set the recursion cannot hold: the dense QP
                active = rq.active
            except PhysicsError:  # the stages' iteration cycled (or found no solution): the condensed QP
                active = ()
        cq = self.condensed_qp(a0, A, B, d, Q, Q_N, a_t, u_t, c0, Cx, Cu)
        dense = DenseQP(cq.H)
        dense.active = active
        res = dense.solve(cq.g, cq.lb, cq.ub, G=cq.G)
        return res.z.reshape(N, N_U), cq.free + cq.Gam @ res.z, dense, res

    def riccati_qp(self) -> RiccatiQP:
        """:meth:`solve_affine`'s QP on the Riccati recursion, with the rows' bounds as they are now
        in absolute values (the condensed QP's order: the margins held >= the back-off on the nodes
        0..N-1, the bounded states on 1..N, the inputs on 0..N-1)."""
        N, nm = self.horizon, len(self.margin_names)
        backoff = self.settings.margin_backoff
        lb = np.concatenate([np.full(N * nm, backoff), np.tile(self.x_lo, N), np.tile(self.u_lo, N)])
        ub = np.concatenate([np.full(N * nm, np.inf), np.tile(self.x_hi, N), np.tile(self.u_hi, N)])
        return RiccatiQP(N, N_A, N_U, nm, N_X, tuple(self.bounded_state_indices), lb, ub)

    def riccati_inputs(self, a0: np.ndarray, A: np.ndarray, B: np.ndarray, d: np.ndarray, Q: np.ndarray,
                       Q_N: np.ndarray, a_t: np.ndarray, u_t: np.ndarray, c0: np.ndarray, Cx: np.ndarray,
                       Cu: np.ndarray) -> tuple[np.ndarray, ...]:
        """:meth:`solve_affine`'s QP as the inputs of :meth:`hsv_casadi.mpc.riccati.RiccatiQP.solve`."""
        return (A.ravel(), B.ravel(), d.ravel(), a0, Q.ravel(), Q_N.ravel(), self._r, a_t.ravel(), u_t,
                c0.ravel(), Cx.ravel(), Cu.ravel())

    def condensed_qp(self, a0: np.ndarray, A: np.ndarray, B: np.ndarray, d: np.ndarray, Q: np.ndarray,
                     Q_N: np.ndarray, a_t: np.ndarray, u_t: np.ndarray, c0: np.ndarray, Cx: np.ndarray,
                     Cu: np.ndarray) -> CondensedQP:
        """The QP of :meth:`solve_affine` condensed into the stacked inputs (:mod:`~hsv_casadi.mpc.condense`):
        rows G of the margins on the nodes 0..N-1, the bounded states on 1..N, then the inputs."""
        N = self.horizon
        pred = predict(A, B, d)
        assert pred.Phi is not None
        free = pred.Phi @ a0 + pred.phi  # a_k at U = 0
        r = np.diag(self.R)
        Hm = hessian(pred.Gam, A, B, Q, Q_N, r)
        g = gradient(pred.Gam, Q, Q_N, free[1:] - a_t) - np.tile(r * u_t, N)
        rows, lo, hi = [], [], []
        nm = c0.shape[1]
        if nm:
            rows.append(node_rows(Cx, Cu, pred.Gam))
            lo.append(self.settings.margin_backoff - (c0 + on_nodes(Cx, free)).reshape(-1))
            hi.append(np.full(N * nm, np.inf))
        sel = self.bounded_state_indices
        if sel:
            rows.append(state_rows(pred.Gam, sel))
            lo.append((self.x_lo[None, :] - free[1:, sel]).reshape(-1))
            hi.append((self.x_hi[None, :] - free[1:, sel]).reshape(-1))
        rows.append(np.eye(N * N_U))
        lo.append(np.tile(self.u_lo, N))
        hi.append(np.tile(self.u_hi, N))
        return CondensedQP(Hm, g, np.vstack(rows), np.concatenate(lo), np.concatenate(hi), free, pred.Gam)


class ScheduledLQR(_Tracking):
    """Gain-scheduled LQR with integral action (see the module docstring)."""

    kind = "lqr"
    #: the spacing of the gain nodes in Mach and altitude [ft] when there is a schedule
    node_spacing = (0.25, 2000.0)

    @serialized
    @one_blas_thread
    def __init__(self, model: VehicleModel, trim_point: TrimPoint,
                 settings: TrackingSettings = DEFAULT_TRACKING_SETTINGS, schedule: ScheduleLike | None = None) -> None:
        super().__init__(model, trim_point, settings, schedule)
        C, _ = self.output_rows(np.asarray(trim_point.x))
        self.K_trim = self.lqr(self.A_trim, self.B_trim, C)[0]
        self._gains: dict[tuple[int, int], np.ndarray | None] = {}
        self.mach0 = flight_speed(trim_point.x) / speed_of_sound(trim_point.x[H])

    def node_gain(self, i: int, j: int) -> np.ndarray | None:
        """The LQR gain at node (i, j): Mach mach0 + i dM, altitude h0 + j dh, from the schedule's
        A, B there (None where the schedule has no trim)."""
        key = (i, j)
        if key not in self._gains:
            assert self.schedule is not None
            dm, dh = self.node_spacing
            try:
                pt = self.schedule.at(self.mach0 + i * dm, float(self.trim_point.x[H]) + j * dh)
            except InputError:
                self._gains[key] = None
                return None
            A, B = self.scaling.scale_linear(*zoh(np.asarray(pt.A), np.asarray(pt.B), self.dt))
            C, _ = self.output_rows(np.asarray(pt.x))
            self._gains[key] = self.lqr(A, B, C)[0]
        return self._gains[key]

    def gain(self, x: np.ndarray) -> np.ndarray:
        """The gain at the state's Mach and altitude: bilinear between the four nodes around it
        (those the schedule covers, their weights renormalised; the trim's gain if none)."""
        if self.schedule is None:
            return self.K_trim
        dm, dh = self.node_spacing
        s = (flight_speed(x) / speed_of_sound(x[H]) - self.mach0) / dm
        t = (float(x[H]) - float(self.trim_point.x[H])) / dh
        i, j = math.floor(s), math.floor(t)
        fs, ft = s - i, t - j
        K, total = np.zeros_like(self.K_trim), 0.0
        for di, dj, w in ((0, 0, (1 - fs) * (1 - ft)), (1, 0, fs * (1 - ft)), (0, 1, (1 - fs) * ft), (1, 1, fs * ft)):
            Kn = self.node_gain(i + di, j + dj) if w > 0.0 else None
            if Kn is not None:
                K, total = K + w * Kn, total + w
        return K / total if total > 0.0 else self.K_trim

    def _step(self, x: np.ndarray, ref_hat: np.ndarray, ref: dict[str, float]) -> MPCStep:
        x_t, u_t, _ = self.target(ref, ref_hat, x)
        a = np.concatenate([self.scaling.scale_x(x) - x_t, self.z])
        u_hat = np.clip(u_t - self.gain(x) @ a, self.u_lo, self.u_hi)
        u = self.scaling.unscale_u(u_hat)
        return MPCStep(u, 0.0, 0, 0, x[None, :], u[None, :])


class LinearTrackingMPC(_Tracking):
    """Linear MPC on the trim's zero-order-hold model, condensed once (see the module docstring).

    With the model fixed, everything a step computes before its QP is affine in one vector
    theta = (a_0, w, v, the target's rates, the output errors) (``trim_target_rhs``): the QP's
    gradient, its rows' bounds, the unconstrained minimiser and its rows' slacks, the predicted
    states. Those maps are built here; a step whose unconstrained minimiser meets every row (the
    common case: then it is the QP's solution) is a few products by them, and a step with
    active rows solves the QP from the gradient and bounds the maps give.
    """

    kind = "mpc"

    @serialized
    @one_blas_thread
    def __init__(self, model: VehicleModel, trim_point: TrimPoint,
                 settings: TrackingSettings = DEFAULT_TRACKING_SETTINGS, schedule: ScheduleLike | None = None) -> None:
        super().__init__(model, trim_point, settings, None)
        N = self.horizon
        self.C, _ = self.output_rows(np.asarray(trim_point.x))
        A, B = self.augment(self.A_trim, self.B_trim, self.C)
        Q = self.weights(self.C)
        _, Q_N = self.lqr(self.A_trim, self.B_trim, self.C)
        # a_k = Phi_k a_0 + Gam_k U + Psi_k w with w = (the offset of the integrals' rows) / dt
        E = np.zeros((N_A, 2))
        E[N_X:] = self.dt * np.eye(2)
        A_k, B_k = np.broadcast_to(A, (N, N_A, N_A)), np.broadcast_to(B, (N, N_A, N_U))
        pred = predict(A_k, B_k, np.zeros((N, N_A)))
        assert pred.Phi is not None
        # and + Psi_v v for the reference's rates: the offset on node k is w + k dt v
        Psi, Psi_v = np.zeros((N + 1, N_A, 2)), np.zeros((N + 1, N_A, 2))
        for k in range(N):
            Psi[k + 1] = A @ Psi[k] + E
            Psi_v[k + 1] = A @ Psi_v[k] + k * self.dt * E
        r = np.diag(self.R)
        Hm = hessian(pred.Gam, A_k, B_k, Q, Q_N, r)
        QGf = weighted(pred.Gam, Q, Q_N)
        # theta = (a_0, w, v, q) with q = (x_t_dot, output errors): (x_t, u_t) = T q (T the target map)
        T = self._target_map
        n_q = T.shape[1]

        def on_theta(a0: np.ndarray, w: np.ndarray, v: np.ndarray, q: np.ndarray | None = None) -> np.ndarray:
            return np.hstack([a0, w, v, np.zeros((a0.shape[0], n_q)) if q is None else q])

        # g = QG' (Phi a0 + Psi w + Psi_v v - a_t - k dt a_t_dot) - Rbar u_t
        QGk = QGf.reshape(N, N_A, -1)
        g_at = -QGk.sum(axis=0).T[:, :N_X]
        g_atdot = -np.einsum("k,kab->ba", self.dt * np.arange(1, N + 1), QGk)[:, :N_X]
        g_q = g_at @ T[:N_X] - np.kron(np.ones((N, 1)), np.diag(r)) @ T[N_X:]
        g_q[:, :N_X] += g_atdot
        self._g = on_theta(QGf.T @ pred.Phi[1:].reshape(N * N_A, N_A), QGf.T @ Psi[1:].reshape(N * N_A, 2),
                           QGf.T @ Psi_v[1:].reshape(N * N_A, 2), g_q)
        # the rows' bounds lo0 + L theta, hi0 + U theta: margins on 0..N-1, bounded states on 1..N, inputs
        c0, Cx, Cu = _margin_linearisation(self.margins_hat, self.p, np.zeros(N_X), np.zeros(N_U))
        nm = c0.size
        rows, lo0, hi0, L, Up = [], [], [], [], []
        if nm:
            Cx_k, Cu_k = np.broadcast_to(Cx, (N, nm, N_X)), np.broadcast_to(Cu, (N, nm, N_U))
            rows.append(node_rows(Cx_k, Cu_k, pred.Gam))
            lo0.append(settings.margin_backoff - np.tile(c0, N))
            hi0.append(np.full(N * nm, np.inf))
            L.append(on_theta(-on_nodes(Cx_k, pred.Phi).reshape(N * nm, N_A), -on_nodes(Cx_k, Psi).reshape(N * nm, 2),
                              -on_nodes(Cx_k, Psi_v).reshape(N * nm, 2)))
            Up.append(np.zeros_like(L[-1]))
        sel = self.bounded_state_indices
        if sel:
            rows.append(state_rows(pred.Gam, sel))
            free = -on_theta(pred.Phi[1:, sel].reshape(-1, N_A), Psi[1:, sel].reshape(-1, 2),
                             Psi_v[1:, sel].reshape(-1, 2))
            lo0.append(np.tile(self.x_lo, N))
            hi0.append(np.tile(self.x_hi, N))
            L.append(free)
            Up.append(free)
        rows.append(np.eye(N * N_U))
        lo0.append(np.tile(self.u_lo, N))
        hi0.append(np.tile(self.u_hi, N))
        L.append(np.zeros((N * N_U, self._g.shape[1])))
        Up.append(L[-1])
        self.G = np.vstack(rows)
        self.qp = DenseQP(Hm, self.G)
        self._lo0, self._hi0, self._L, self._U = np.concatenate(lo0), np.concatenate(hi0), np.vstack(L), np.vstack(Up)
        # the unconstrained minimiser z0 = Z theta and the slacks of its rows, S theta + s0 >= 0
        assert self.qp.Hinv is not None
        Z = -(self.qp.Hinv @ self._g)
        GZ = self.G @ Z
        upper = np.isfinite(self._hi0)
        S = np.vstack([GZ - self._L, (self._U - GZ)[upper]])
        self._s0 = np.concatenate([-self._lo0, self._hi0[upper]])
        # the predicted states (N + 1, n_x) at z0, and their change with z, in internal units less the
        # scaling's offsets (the scales folded into the maps)
        s_X = np.tile(self.scaling.s_x, N + 1)[:, None]
        X = on_theta(pred.Phi[:, :N_X].reshape(-1, N_A), Psi[:, :N_X].reshape(-1, 2),
                     Psi_v[:, :N_X].reshape(-1, 2)) + pred.Gam[:, :N_X].reshape(-1, N * N_U) @ Z
        self._X_z = s_X * pred.Gam[:, :N_X].reshape(-1, N * N_U)
        # three products, not one stacked: BLAS's kernels take rows in blocks, and a row's sum (so
        # its last bit) depends on where in the matrix it sits; the inputs and the slacks that
        # decide the QP keep their rows as they had them
        self._Z, self._X, self._S = Z, s_X * X, S
        sc = self.scaling
        self._x0_tiled, self._s_u_tiled, self._u0_tiled = np.tile(sc.x0, N + 1), np.tile(sc.s_u, N), np.tile(sc.u0, N)

    def theta(self, x: np.ndarray, ref_hat: np.ndarray, ref: dict[str, float]) -> np.ndarray:
        """What a step's QP is affine in: (a_0, w, v, the target's rates, the output errors): w =
        o[:2] - ref_hat[:2] with the offset o of :meth:`output_rows` (its rows h and V, y_hat -
        C x_hat, in floats from the entries of C that vary), v the references' rates, then
        :meth:`trim_target_rhs`."""
        x_hat = self.scaling.scale_x(x)
        y_h, y_v, y_g, c_u, c_a = self._output_terms(x)
        w = (y_h - x_hat[H] - ref_hat[0], y_v - (c_u * x_hat[U_B] + c_a * x_hat[ALPHA]) - ref_hat[1])
        return np.concatenate([x_hat, self.z, w, -self.reference_rates_hat(ref),
                               self.trim_target_rhs(ref, ref_hat, x, x_hat, np.array((y_h, y_v, y_g)))])

    def qp_data(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The QP's gradient and its rows' (``self.G``) lower and upper bounds at ``theta``."""
        return self._g @ theta, self._lo0 + self._L @ theta, self._hi0 + self._U @ theta

    def _step(self, x: np.ndarray, ref_hat: np.ndarray, ref: dict[str, float]) -> MPCStep:
        N = self.horizon
        theta = self.theta(x, ref_hat, ref)
        z0, X = self._Z @ theta, self._X @ theta  # X: the predicted states unscaled, less the offsets
        if float((self._S @ theta + self._s0).min()) >= -self.qp.tol:  # z0 meets every row: the solution
            self.qp.active = ()
            z, iterations, active = z0, 1, 0
        else:
            try:
                res = self.qp.solve(*self.qp_data(theta))
            except PhysicsError as exc:
                return self._hold(x, str(exc))
            z, iterations, active = res.z, res.iterations, len(res.active)
            X = X + self._X_z @ (z - z0)
        U = self._u0_tiled + self._s_u_tiled * z
        return MPCStep.owning(U[:N_U].copy(), iterations, active, (X + self._x0_tiled).reshape(N + 1, N_X),
                              U.reshape(N, N_U))


def _target_system(Ac: np.ndarray, Bc: np.ndarray, C: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[[A, B], [C, 0]] (continuous scaled A, B; output rows C) with its columns weighted by w,
    and w: the target's (dx, du) of least |dx|^2 + du' diag(r) du is w times the system's
    least-norm solution. The system has rank n_x + 2 (the altitude rate is the flight-path
    angle's): the one free direction trades the inputs that make thrust (A_D, T0), and the input
    weights ``r`` choose."""
    M = np.zeros((N_X + 3, N_X + N_U))
    M[:N_X, :N_X], M[:N_X, N_X:], M[N_X:, :N_X] = Ac, Bc, C
    w = 1.0 / np.sqrt(np.concatenate([np.ones(N_X), r]))
    return M * w[None, :], w


def _target_map(Ac: np.ndarray, Bc: np.ndarray, C: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The weighted least-norm inverse of :func:`_target_system`: maps (state rates, output
    errors) to the target's (dx, du)."""
    Mw, w = _target_system(Ac, Bc, C, r)
    return w[:, None] * np.linalg.pinv(Mw, rcond=1e-10)


def _target_solution(Ac: np.ndarray, Bc: np.ndarray, C: np.ndarray, r: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """:func:`_target_map` times ``rhs``, by one least-squares solve (half the cost of the map)."""
    Mw, w = _target_system(Ac, Bc, C, r)
    return w * np.linalg.lstsq(Mw, rhs, rcond=1e-10)[0]


def _margin_linearisation(margins_hat: ca.Function, p: np.ndarray, x_hat: np.ndarray,
                          u_hat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Scaled margins c0 + C_x x_hat + C_u u_hat, exact at (x_hat, u_hat) and linear about it."""
    if margins_hat.size1_out(0) == 0:
        return np.zeros(0), np.zeros((0, N_X)), np.zeros((0, N_U))
    xh, uh = ca.SX.sym("x_hat", N_X), ca.SX.sym("u_hat", N_U)
    c = margins_hat(xh, uh, ca.DM(p))
    jac = ca.Function("margin_jac", [xh, uh], [c, ca.jacobian(c, xh), ca.jacobian(c, uh)])
    cv, Cx, Cu = (np.asarray(v, dtype=float) for v in jac(x_hat, u_hat))
    return cv.ravel() - Cx @ x_hat - Cu @ u_hat, Cx, Cu


def tracking_stages(sc: Scaling, margins_hat: ca.Function, dt: float, horizon: int) -> ca.Function:
    """The NMPC's model over the horizon as its QP takes it:
    ``(x_bar (n_x x N), u_bar (n_u x N), p, C (2 x n_x), e (2 x N)) -> (A, B, d, c0, C_x, C_u)``,
    the augmented scaled model a_{k+1} = A_k a_k + B_k u_k + d_k affine about the guess
    (x_bar_k, u_bar_k) (:func:`~hsv_casadi.mpc.ocp.stage_function`'s RK4 step and its Jacobians,
    the integrals' rows z_{k+1} = z_k + dt C x_k + e_k) and the margins c0_k + C_x,k x_k +
    C_u,k u_k, each output one column: the nodes in turn, each node's matrix row by row (the
    (N, ...) C-ordered arrays :meth:`_Tracking.solve_affine` takes, without a transpose or a
    copy in NumPy). Its divisions by a shared denominator are products with the reciprocal
    (:func:`~hsv_casadi.reciprocals.shared_reciprocals`): the stage's values within about 1e-14
    of the model's, 5-10 % less time compiled."""
    stage = stage_function(sc, margins_hat, dt)
    xh, uh = ca.SX.sym("x_hat", N_X), ca.SX.sym("u_hat", N_U)
    p, C, e = ca.SX.sym("p", stage.size1_in(2)), ca.SX.sym("C", 2, N_X), ca.SX.sym("e", 2)
    A, B, xn, c, Cx, Cu = stage(xh, uh, p)
    Aa = ca.SX(N_A, N_A)
    Aa[:N_X, :N_X], Aa[N_X:, :N_X], Aa[N_X:, N_X:] = A, dt * C, ca.SX.eye(2)
    Ba = ca.SX(N_A, N_U)
    Ba[:N_X, :] = B
    d = ca.vertcat(xn - ca.mtimes(A, xh) - ca.mtimes(B, uh), e)
    c0 = c - ca.mtimes(Cx, xh) - ca.mtimes(Cu, uh)
    rows = [ca.vec(ca.densify(m).T) for m in (Aa, Ba)] + [d, c0] + [ca.vec(ca.densify(m).T) for m in (Cx, Cu)]
    # the model's divisions by a shared denominator as products with its reciprocal (a rounding
    # apart, a tenth off the compiled stage's time: hsv_casadi.reciprocals)
    node = shared_reciprocals(ca.Function("tracking_stage", [xh, uh, p, C, e], ca.cse(rows)))
    X, U = ca.MX.sym("x_bar", N_X, horizon), ca.MX.sym("u_bar", N_U, horizon)
    P, Cm, E = ca.MX.sym("p", p.numel()), ca.MX.sym("C", 2, N_X), ca.MX.sym("e", 2, horizon)
    outs = node.map(horizon)(X, U, P, Cm, E)
    return ca.Function("tracking_stages", [X, U, P, Cm, E], [ca.vec(o) for o in outs],
                       ["x_bar", "u_bar", "p", "C", "e"], ["A", "B", "d", "c0", "C_x", "C_u"])


class TrackingMPC(_Tracking):
    """LPV MPC (with a schedule) or RTI NMPC (without): a model that changes every sample."""

    @serialized
    @one_blas_thread
    def __init__(self, model: VehicleModel, trim_point: TrimPoint,
                 settings: TrackingSettings = DEFAULT_TRACKING_SETTINGS, schedule: ScheduleLike | None = None,
                 *, nonlinear: bool = False) -> None:
        super().__init__(model, trim_point, settings, schedule)
        self.nonlinear = nonlinear
        self.kind = "nmpc" if nonlinear else "lpv-mpc"
        if not nonlinear and schedule is None:
            raise InputError("the LPV MPC takes its models from a schedule: give schedule=", argument="schedule")
        C, _ = self.output_rows(np.asarray(trim_point.x))
        self.Q_N = self.lqr(self.A_trim, self.B_trim, C)[1]
        sc = self.scaling
        if nonlinear:
            check_sample_time(self.linear_model, self.dt)
            # traced once per case, trim, margins, dt and horizon in the process (0.7 s: shared_graph)
            key = ("tracking stages", tuple(sc.x0), tuple(sc.u0), tuple(self.margin_names), self.dt, self.horizon)
            stages = shared_graph(model, key, lambda: tracking_stages(sc, self.margins_hat, self.dt, self.horizon))
            self.stages = BufferedCall(compiled(stages))
        else:
            xh, uh = ca.SX.sym("x_hat", N_X), ca.SX.sym("u_hat", N_U)
            c = self.margins_hat(xh, uh, ca.DM(self.p))
            jac = ca.Function("margin_jac", [xh, uh], ca.cse([c, ca.jacobian(c, xh), ca.jacobian(c, uh)]))
            self._margin_jac = BufferedCall(compiled(jac))
        self._riccati = self.riccati_qp()
        self._ahead = self.dt * np.arange(self.horizon + 1)  # the time of each node from now [s]
        self._xbar = np.zeros((self.horizon + 1, N_X))
        self._ubar = np.zeros((self.horizon, N_U))
        self._qp: DualActiveSet | None = None

    def reset(self) -> None:
        super().reset()
        self._xbar[:] = 0.0
        self._ubar[:] = 0.0
        self._qp = None

    def _model(self, x: np.ndarray, x_hat: np.ndarray, C: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, ...]:
        """(A_k, B_k, d_k) of the augmented scaled model over the horizon (the integrators' rows
        from the output rows ``C`` and their offsets ``e``, (N, 2)) and the margins' (c0_k, Cx_k, Cu_k)."""
        N, sc = self.horizon, self.scaling
        nm = len(self.margin_names)
        if self.nonlinear:
            xbar = self._xbar
            xbar[0] = x_hat
            A, B, d, c0, Cx, Cu = self.stages(xbar[:N].T, self._ubar.T, self.p, C[:2], e.T)
            return (A.reshape(N, N_A, N_A), B.reshape(N, N_A, N_U), d.reshape(N, N_A), c0.reshape(N, nm),
                    Cx.reshape(N, nm, N_X), Cu.reshape(N, nm, N_U))
        assert self.schedule is not None
        pt = self.schedule.at(flight_speed(x) / speed_of_sound(x[H]), float(x[H]))
        A1, B1 = sc.scale_linear(*zoh(np.asarray(pt.A), np.asarray(pt.B), self.dt))
        xs, us = sc.scale_x(pt.x), sc.scale_u(pt.u)
        da = np.empty((N, N_A))
        da[:, :N_X] = xs - A1 @ xs - B1 @ us
        da[:, N_X:] = e
        u_hat = sc.scale_u(self.u_last)
        cv, Cx1, Cu1 = self._margin_jac(x_hat, u_hat)
        c01 = cv.ravel() - Cx1 @ x_hat - Cu1 @ u_hat
        Aa, Ba = self.augment(A1, B1, C)
        return (np.broadcast_to(Aa, (N, N_A, N_A)), np.broadcast_to(Ba, (N, N_A, N_U)), da,
                np.tile(c01, (N, 1)), np.broadcast_to(Cx1, (N, nm, N_X)), np.broadcast_to(Cu1, (N, nm, N_U)))

    def _step(self, x: np.ndarray, ref_hat: np.ndarray, ref: dict[str, float]) -> MPCStep:
        N, sc = self.horizon, self.scaling
        x_hat = sc.scale_x(x)
        y_hat = self.outputs_hat(x)
        C, o = self.output_rows(x, x_hat, y_hat)
        ahead = self._ahead
        # the integrators' offsets: z_{k+1} = z_k + dt (C x_k + o - the reference at node k)
        e = self.dt * (o[:2] - ref_hat[:2] - ahead[:N, None] * self.reference_rates_hat(ref)[None, :])
        Aa, Ba, da, c0, Cx, Cu = self._model(x, x_hat, C, e)
        x_t, u_t, xdot_t = self.target(ref, ref_hat, x, x_hat, y_hat)
        a0 = np.concatenate([x_hat, self.z])
        a_t = np.zeros((N, N_A))
        a_t[:, :N_X] = x_t[None, :] + ahead[1:, None] * xdot_t[None, :]
        try:
            U, Xa, self._qp, res = self.solve_affine(a0, Aa, Ba, da, self.weights(C), self.Q_N, a_t, u_t, c0, Cx,
                                                     Cu, self._qp)
        except PhysicsError as exc:
            self._qp = None
            held = self._hold(x, str(exc))
            if self.nonlinear:  # the next guess: the plan applied, shifted as after a solution
                self._xbar[:-1], self._xbar[-1] = self._xbar[1:].copy(), self._xbar[-1]
                self._ubar[:-1], self._ubar[-1] = self._ubar[1:].copy(), self._ubar[-1]
            return held
        X = Xa[:, :N_X]
        if self.nonlinear:  # the guess of the next sample: this plan, shifted by one
            self._xbar[:-1], self._xbar[-1] = X[1:], X[-1]
            self._ubar[:-1], self._ubar[-1] = U[1:], U[-1]
        # internal units, as sc.unscale_x / unscale_u form them (x0 + s x), without their transposes
        return MPCStep.owning(sc.u0 + sc.s_u * U[0], res.iterations, len(res.active), sc.x0 + sc.s_x * X,
                              sc.u0 + sc.s_u * U)
