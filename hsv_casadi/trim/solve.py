"""Trim: the public functions and the solver sequence (Newton paths, IPOPT, feasibility phase).

A trim at a flight condition tries, in order: the Newton fast paths (a warm start from a
neighbour; cold, a level or climbing trim by the compiled unrolled trims of
:mod:`hsv_casadi.trim.batched` from their seeds, else a square solve and Newton on the optimality
conditions; :mod:`hsv_casadi.trim.newton`), IPOPT from a few starts
inside the valid region (:mod:`hsv_casadi.trim.nlp`), then a feasibility phase whose point,
the valid one closest to trim, explains a failure (:mod:`hsv_casadi.trim.diagnosis`). After
IPOPT a few minimum-norm Gauss-Newton steps polish the point to round-off. Convergence is
judged on the residual of f evaluated from the model itself (docs/conventions.md).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from hsv_casadi.codegen import compiled_many, enabled, is_cached
from hsv_casadi.errors import FreestreamModeError, InputError, PhysicsError
from hsv_casadi.flight import FlightCondition, FreestreamMode
from hsv_casadi.model.params import parameter_vector
from hsv_casadi.model.vehicle import FREESTREAM, VehicleModel, build_model
from hsv_casadi.names import SWEEP_OBJECTIVES
from hsv_casadi.parameters import Vehicle
from hsv_casadi.threads import serialized
from hsv_casadi.trim.batched import (
    KKT_CONDITION_TOLERANCE,
    KKT_STATIONARITY_TOLERANCE,
    KKT_STEPS,
    SEED_T0,
    SEEDS,
    SQUARE_STEPS,
    SQUARE_TOLERANCE,
    UNKNOWN,
    UNKNOWNS,
    BatchedTrim,
    free_unknowns,
    full_unknowns,
    strict_minimum,
    within_limits,
)
from hsv_casadi.trim.layout import N_W, W
from hsv_casadi.trim.newton import WarmData, cold_newton, kkt_newton, newton
from hsv_casadi.trim.nlp import TRIM_CONSTRAINTS, TrimFunctions
from hsv_casadi.trim.result import TrimPoint, assemble, badness
from hsv_casadi.trim.spec import (
    CONDITIONS,
    VARIABLES,
    TrimSpec,
    steady_spec,
    steady_targets,
    validate,
    variable_ranges,
)
from hsv_casadi.trim.validity import (
    CHECK_STEPS,
    STAGES,
    Runs,
    check_function,
    decide,
    names_of,
    no_valid_reason,
    none_valid,
    point_inputs,
    starts,
)

#: IPOPT's statuses of a solved feasibility problem (its point honours every constraint).
SOLVED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_OBJECTIVE_WEIGHTS = {"min-control": (1.0, 0.0), "min-fuel": (0.0, 1.0), "none": (0.0, 0.0)}


def check_freestream_mode(model: VehicleModel, condition: FlightCondition) -> None:
    """Refuse a condition the model cannot fly (bad input, exit 2), saying what to build instead."""
    if model.freestream_mode is condition.source:
        return
    if model.freestream_mode is FreestreamMode.FIXED:
        raise FreestreamModeError(
            f"this model takes its freestream as parameters (freestream='fixed'), but the condition "
            f"{condition.describe()} comes from the US 1976 atmosphere; build the model with "
            "build_model(vehicle, freestream='atmosphere') to trim at an altitude")
    raise FreestreamModeError(
        f"this model takes its freestream from the atmosphere at its altitude state (freestream='atmosphere'), "
        f"but the condition {condition.describe()} sets P, T and V directly; build the model with "
        "build_model(vehicle, freestream='fixed') for a freestream set directly")


class Trimmer:
    """The trim NLP and its helper Functions for one model, built once; many trims."""

    def __init__(self, model: VehicleModel, *, scaled: bool = True, newton: bool = True) -> None:
        """``scaled``: the model's variable scales (else 1); ``newton``: the Newton fast paths
        before IPOPT (square problems, and optimality conditions where no constraint is active)."""
        self.model = model
        self.vehicle: Vehicle = model.vehicle
        self.scales = np.array([model.variable_scales[v] for v in VARIABLES]) if scaled else np.ones(N_W)
        self.use_newton = newton
        self.fns = TrimFunctions(model, self.scales)
        self._checks: dict[bool, ca.Function] = {}
        self._precompiled: set[tuple[str, str]] = set()

    # -- parameters and bounds --------------------------------------------------------------
    def model_p(self, condition: FlightCondition, params: Mapping[str, float] | None = None) -> np.ndarray:
        """The model's p of a trim at ``condition``: the condition's freestream (fixed mode), the
        case's vehicle parameters and force scales 1, with what ``params`` names set (vehicle
        parameters and force scales, :func:`~hsv_casadi.model.params.parameter_vector`; the
        freestream is the condition's, not a parameter)."""
        model = self.model
        for name in params or {}:
            if name in FREESTREAM:
                takes = ", ".join(n for n in model.p_names if n not in FREESTREAM)
                raise InputError(f"params[{name!r}]: the trim's freestream is its flight condition's, not a "
                                 f"parameter; the trim takes {takes}", argument="params", key=str(name))
        if model.freestream_mode is FreestreamMode.FIXED:
            base = model.default_p(condition.pressure, condition.temperature, condition.speed_of_sound)
        else:
            base = model.default_p()
        return parameter_vector(model, params, base=base)

    def parameters(self, condition: FlightCondition, spec: TrimSpec, p: np.ndarray | None = None) -> np.ndarray:
        """The NLP parameter vector P at a condition (:class:`~hsv_casadi.trim.layout.ParameterLayout`)
        with the model's ``p`` (default :meth:`model_p`: the case's vehicle, force scales 1)."""
        check_freestream_mode(self.model, condition)
        targets = [spec.targets.get(c, 0.0) for c in CONDITIONS]
        weights = _OBJECTIVE_WEIGHTS[spec.objective] if spec.degrees_of_freedom > 0 else (0.0, 0.0)
        p_model = self.model_p(condition) if p is None else np.asarray(p, dtype=float)
        nominal = self.vehicle.nominal.controls.as_list()
        return self.fns.layout.pack(condition.velocity, targets, nominal, weights, p_model)

    def bounds(self, spec: TrimSpec, condition: FlightCondition) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of w: the model's bounds, the speed near the condition's, fixed values pinned."""
        ranges = variable_ranges(self.vehicle, condition)
        lo = np.array([ranges[v][0] for v in VARIABLES])
        hi = np.array([ranges[v][1] for v in VARIABLES])
        for name, value in spec.fixed.items():
            lo[W[name]] = hi[W[name]] = value
        return lo, hi

    @staticmethod
    def g_bounds(spec: TrimSpec) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of the NLP's rows: targeted conditions = 0, released ones free, margins >= 0."""
        n = len(TRIM_CONSTRAINTS)
        lbg = np.concatenate([[0.0 if c in spec.targets else -np.inf for c in CONDITIONS], np.zeros(n)])
        ubg = np.concatenate([[0.0 if c in spec.targets else np.inf for c in CONDITIONS], np.full(n, np.inf)])
        return lbg, ubg

    # -- the compiled path ------------------------------------------------------------------
    def compiled_form(self, spec: TrimSpec, condition: FlightCondition) -> str | None:
        """Which compiled trim of :mod:`hsv_casadi.trim.batched` solves ``spec``: the fixed unknown
        ("T0", "A_D", ...) of a square level or climbing trim, "" for one with an objective, None
        where they do not apply (a fixed freestream, a pull-up, a released or targeted condition,
        two unknowns fixed)."""
        if self.model.freestream_mode is not FreestreamMode.ATMOSPHERE or condition.source is FreestreamMode.FIXED:
            return None
        if spec.fixed.get("q") != 0.0:
            return None
        extra = [n for n in spec.fixed if n not in ("h", "q")]
        if len(extra) > 1 or not set(extra) <= set(UNKNOWNS):
            return None
        steady = steady_targets(condition.velocity, spec.flight_path)
        if set(spec.targets) != set(steady) or any(not math.isclose(spec.targets[k], v, rel_tol=1e-12, abs_tol=1e-12)
                                                   for k, v in steady.items()):
            return None
        if extra:
            return extra[0] if spec.degrees_of_freedom == 0 else None
        return "" if spec.degrees_of_freedom == 1 and spec.objective in SWEEP_OBJECTIVES else None

    @cached_property
    def batched(self) -> BatchedTrim:
        """The sweeps' unrolled, compiled Newton and KKT trims, evaluated on a single trim's starts."""
        return BatchedTrim(self.model, block=len(SEEDS))

    def _compiled(self, condition: FlightCondition, spec: TrimSpec, P: np.ndarray, t_start: float) -> TrimPoint | None:
        """The trim by the compiled path from its seeds (the first accepted, as a sweep's first pass):
        the square Newton's residual, or the KKT conditions, within the tolerances of
        :mod:`hsv_casadi.trim.batched`, every limit held and, for an objective, a strict minimum;
        then the TrimPoint from the model itself. None where it does not apply or no seed is accepted
        (the Newton and IPOPT paths follow)."""
        form = self.compiled_form(spec, condition)
        if form is None or not self._precompile(form, spec.objective):
            return None
        n = len(SEEDS)
        value = float(spec.fixed[form]) if form else 0.0
        c = np.tile(np.concatenate([[condition.mach, condition.altitude, spec.flight_path, value],
                                    P[self.fns.layout.model]]), (n, 1))
        seeds = np.array([[a, d, ad, SEED_T0, e] for a, d, ad, e in SEEDS])
        if form:
            w, r, g = self.batched.solve_square(seeds[:, [UNKNOWN[v] for v in free_unknowns(form)]], c, False, form)
            five = full_unknowns(w, form, np.full(n, value))
            ok = (np.max(np.abs(r), axis=1) <= SQUARE_TOLERANCE) & \
                within_limits(self.model, five, g, form, strict=False)
            steps = SQUARE_STEPS
        else:
            five, _lam, F, g, H, Jr = self.batched.solve_kkt(seeds, c, spec.objective)
            k = len(UNKNOWNS)
            ok = (np.max(np.abs(F[:, k:]), axis=1) <= KKT_CONDITION_TOLERANCE) & \
                (np.max(np.abs(F[:, :k]), axis=1) <= KKT_STATIONARITY_TOLERANCE) & \
                within_limits(self.model, five, g, None, strict=True) & strict_minimum(H, Jr)
            steps = KKT_STEPS
        if not np.any(ok):
            return None
        alpha, delta, A_D, T0, eta = (float(v) for v in five[int(np.argmax(ok))])
        w_full = np.zeros(N_W)
        w_full[W["h"]], w_full[W["u"]] = condition.altitude, condition.velocity * math.cos(alpha)
        w_full[W["alpha"]], w_full[W["theta"]], w_full[W["eta"]] = alpha, alpha + spec.flight_path, eta
        w_full[W["delta"]], w_full[W["A_D"]], w_full[W["T0"]] = delta, A_D, T0
        tp = self._result(condition, spec, w_full, P, "Newton converged", steps, t_start, "newton (compiled)")
        return tp if tp.converged else None

    def _precompile(self, form: str, objective: str) -> bool:
        """Whether the compiled trim of this form can run now: its library is cached, or this is
        this model's second trim or later (then it and the report's are compiled together, in
        parallel, once: a few seconds on a new machine, which one command-line trim does not wait
        for; it takes the Python Newton path on the VM)."""
        key = (form, objective)
        if key in self._precompiled:
            return True
        point = self.batched.square_point(form) if form else self.batched.kkt_point(objective)
        if not enabled():
            return False  # the unrolled trims on the VM are slower than the Newton path
        if not (is_cached(point) or self.fns.trims > 1):
            return False
        compiled_many([point, self.fns.report.flat])
        self._precompiled.add(key)
        return True

    # -- starting points --------------------------------------------------------------------
    def _starts(self, spec: TrimSpec, condition: FlightCondition, P: np.ndarray, lo: np.ndarray,
                hi: np.ndarray) -> Iterator[np.ndarray]:
        """Starting points inside the valid region: the nominal controls pulled back from choking
        and unstart, over a few angles of attack and heat fractions."""
        nom = self.vehicle.nominal
        gamma = spec.flight_path
        for alpha0, frac in ((nom.alpha, 0.6), (0.0, 0.3), (-6 * math.pi / 180, 0.8)):
            w = np.zeros(N_W)
            w[W["h"]] = condition.altitude
            w[W["alpha"]] = alpha0
            w[W["delta"]:W["T0"] + 1] = nom.controls.as_list()
            for name, value in spec.fixed.items():
                w[W[name]] = value
            w[W["theta"]] = spec.fixed.get("theta", w[W["alpha"]] + gamma)
            w[W["u"]] = condition.velocity * math.cos(w[W["alpha"]])
            checks = self.fns.checks(self.model, w, P)
            if "A_D" not in spec.fixed:
                w[W["A_D"]] = min(max(w[W["A_D"]], 1.5 * checks["A_D_unstart"], lo[W["A_D"]]), hi[W["A_D"]])
                checks = self.fns.checks(self.model, w, P)
            if "T0" not in spec.fixed:
                w[W["T0"]] = min(w[W["T0"]], frac * max(checks["T0_choke"], 0.0), hi[W["T0"]])
            yield np.clip(w, lo, hi)

    def _result(self, condition: FlightCondition, spec: TrimSpec, w: np.ndarray, P: np.ndarray,
                solver_status: str, iterations: int, t_start: float, method: str,
                warm: WarmData | None = None) -> TrimPoint:
        return assemble(self.model, self.fns, condition, spec, w, P, solver_status, iterations, t_start, method,
                        warm)

    # -- solving ----------------------------------------------------------------------------
    @serialized
    def trim(self, condition: FlightCondition, spec: TrimSpec | None = None, *, warm_start: TrimPoint | None = None,
             params: Mapping[str, float] | None = None) -> TrimPoint:
        """Trim at ``condition``; ``spec`` defaults to level flight with the min-control objective.

        ``params``: entries of the model's p by name, the others the case's: force scales
        (``{"k_thrust": 0.9}``; :data:`~hsv_casadi.names.FORCE_SCALES`, default 1) and vehicle
        parameters (``{"x_cg": 88.0}``; :data:`~hsv_casadi.names.VEHICLE_PARAMETERS`).
        """
        spec = validate(self.vehicle, condition, spec) if spec is not None else steady_spec(self.vehicle, condition)
        p_model = self.model_p(condition, params)
        self.fns.trims += 1
        t_start = time.perf_counter()
        P = self.parameters(condition, spec, p_model)
        lo, hi = self.bounds(spec, condition)
        lbg, ubg = self.g_bounds(spec)
        s = self.scales
        best = None
        if warm_start is not None:
            if warm_start.freestream_mode != self.model.freestream_mode:
                raise FreestreamModeError(f"warm_start is from a {warm_start.freestream_mode}-freestream trim, "
                                          f"this model is {self.model.freestream_mode}")
            w0 = warm_start.w.copy()
            for name, value in spec.fixed.items():
                w0[W[name]] = value
            w0[W["u"]] = condition.velocity * math.cos(w0[W["alpha"]])
            w0 = np.clip(w0, lo, hi)
            if not self.use_newton:
                w_newton = None
            elif spec.degrees_of_freedom == 0:
                w_newton = newton(self.fns, w0 / s, P, spec, lo / s, hi / s, steps=8)
            else:
                w_newton = kkt_newton(self.fns, w0 / s, P, spec, lo / s, hi / s, steps=8,
                                      warm=warm_start.warm_data)
            if w_newton is not None:
                return self._result(condition, spec, w_newton.w_hat * s, P, "Newton converged", w_newton.steps,
                                    t_start, "newton (warm)", warm=w_newton.warm)
            starts: Iterable[np.ndarray] = [w0]
            method = "ipopt (warm)"
        else:
            if self.use_newton:
                compiled = self._compiled(condition, spec, P, t_start)
                if compiled is not None:
                    return compiled
            starts = self._starts(spec, condition, P, lo, hi)
            method = "ipopt"
        for w0 in starts:
            if warm_start is None and self.use_newton:
                w_newton = cold_newton(self.fns, w0, P, spec, lo, hi)
                if w_newton is not None:
                    return self._result(condition, spec, w_newton.w_hat * s, P, "Newton converged", w_newton.steps,
                                        t_start, "newton", warm=w_newton.warm)
            result = self._solve(w0 / s, P, spec, condition, lo, hi, lbg, ubg, t_start, method)
            if result.converged:
                return result
            if best is None or badness(result) < badness(best):
                best = result
        # feasibility phase from the best point: either it finds the trim (then the optimality
        # phase runs again from there) or it returns the closest valid point for the diagnosis
        assert best is not None  # starts is never empty
        flags = np.array([1.0 if c in spec.targets else 0.0 for c in CONDITIONS[2:]])
        sol = self.fns.feasibility(x0=best.w / s, p=np.concatenate([P, flags]), lbx=lo / s, ubx=hi / s,
                               lbg=np.concatenate([lbg[:2], lbg[len(CONDITIONS):]]),
                               ubg=np.concatenate([ubg[:2], ubg[len(CONDITIONS):]]))
        w_feas = np.asarray(sol["x"]).ravel()
        stats = self.fns.feasibility.stats()
        feasible = self._result(condition, spec, w_feas * s, P, stats["return_status"], stats["iter_count"],
                                t_start, "ipopt (feasibility)")
        if feasible.residual_norm <= 1e-6:
            result = self._solve(w_feas, P, spec, condition, lo, hi, lbg, ubg, t_start, "ipopt (after feasibility)")
            if result.converged:
                return result
            if feasible.converged:
                return feasible
        # the feasibility point honours the speed and every validity limit, so its active
        # constraints and remaining force imbalance are the physical reason there is no trim;
        # where it cannot honour them, the validity check says whether any valid point exists
        return self._no_valid(condition, spec, P, feasible, t_start) or feasible

    #: The solver status and method of a trim the validity check settles.
    NO_VALID_STATUS = "no valid point (validity check)"
    NO_VALID_METHOD = "validity check"

    def _no_valid(self, condition: FlightCondition, spec: TrimSpec, P: np.ndarray, failed: TrimPoint,
                  t_start: float) -> TrimPoint | None:
        """Where the feasibility phase of a trim with T0 fixed did not succeed (its point violates a
        validity limit, or IPOPT stopped short, e.g. off the condition's speed): the point closest
        to validity and the "no valid operating point" diagnosis if the check
        (:mod:`hsv_casadi.trim.validity`) proves that none exists; None otherwise (the feasibility
        point's diagnosis stands). With T0 free no valid point exists only where the inlet cannot
        run the engine (low Mach), and the inlet diagnosis says so."""
        square = "T0" in spec.fixed
        violates = any(failed.margins[k] < -1e-9 for k in TRIM_CONSTRAINTS)
        if not square or spec.fixed.get("q") != 0.0 or not (violates or failed.solver_status not in SOLVED):
            return None
        fn = self._checks.get(square)
        if fn is None:
            fn = self._checks[square] = check_function(self.model, square)

        def run(stage: int) -> Runs:
            c = point_inputs(condition.velocity, condition.altitude, spec.flight_path, spec.fixed.get("T0", 0.0),
                             P[self.fns.layout.model], stage)
            out = [[np.asarray(o, dtype=float).ravel() for o in fn(z0, c)] for z0 in starts(square)]
            return tuple(np.array([r[k] for r in out]) for k in range(5))  # type: ignore[return-value]

        full = run(len(STAGES) - 1)
        if not none_valid(full):
            return None
        answer = decide([run(k) for k in range(len(STAGES) - 1)] + [full])
        if answer is None:
            return None
        val = dict(zip(names_of(square), answer.w, strict=True))
        w = np.zeros(N_W)
        w[W["h"]] = condition.altitude
        w[W["u"]] = condition.velocity * math.cos(val["alpha"])
        w[W["alpha"]] = val["alpha"]
        w[W["theta"]] = val["alpha"] + spec.flight_path
        w[W["eta"]] = val["eta"]
        w[W["delta"]], w[W["A_D"]] = val["delta"], val["A_D"]
        w[W["T0"]] = spec.fixed["T0"] if square else val["T0"]
        tp = self._result(condition, spec, w, P, self.NO_VALID_STATUS, CHECK_STEPS, t_start, self.NO_VALID_METHOD)
        kind, reason = no_valid_reason(self.vehicle, condition, spec, square, answer)
        return dataclasses.replace(tp, status=kind, reason=reason, wall_time=time.perf_counter() - t_start)

    def _solve(self, w0_hat: np.ndarray, P: np.ndarray, spec: TrimSpec, condition: FlightCondition, lo: np.ndarray,
               hi: np.ndarray, lbg: np.ndarray, ubg: np.ndarray, t_start: float, method: str) -> TrimPoint:
        s = self.scales
        sol = self.fns.solver(x0=w0_hat, p=P, lbx=lo / s, ubx=hi / s, lbg=lbg, ubg=ubg)
        stats = self.fns.solver.stats()
        w_hat = np.asarray(sol["x"]).ravel()
        polished = newton(self.fns, w_hat, P, spec, lo / s, hi / s, steps=4, require=False)
        w = (w_hat if polished is None else polished.w_hat) * s
        lam = np.asarray(sol["lam_g"]).ravel()[:len(CONDITIONS)]
        return self._result(condition, spec, w, P, stats["return_status"], stats["iter_count"], t_start, method,
                            warm=WarmData(s.copy(), lam, None) if np.all(np.isfinite(lam)) else None)

def trimmer_for(model: VehicleModel) -> Trimmer:
    """The Trimmer of a model (one NLP per model and code-generation setting: its Functions bind
    compiled C or the VM once), kept on the model (``model.derived``)."""
    return model.derived(("trimmer", enabled()), lambda: Trimmer(model))


def trim(model: VehicleModel, condition: FlightCondition, spec: TrimSpec | None = None, *,
         warm_start: TrimPoint | None = None, params: Mapping[str, float] | None = None,
         **spec_options: Any) -> TrimPoint:
    """Trim ``model`` at ``condition``: ``spec`` or the options of :func:`steady_spec`.

    ``params``: the model's parameters by name (:meth:`Trimmer.trim`): force scales
    (uncertainty studies, ``{"k_aero": 0.9}``) and vehicle parameters (``{"x_cg": 88.0}``); those
    not given are 1 and the case's.
    """
    if spec is None:
        spec = steady_spec(model.vehicle, condition, **spec_options)
    elif spec_options:
        raise InputError(f"trim(): give either spec or the steady_spec options ({', '.join(spec_options)}), "
                         "not both")
    return trimmer_for(model).trim(condition, spec, warm_start=warm_start, params=params)


def require_converged(tp: TrimPoint) -> TrimPoint:
    """Raise PhysicsError with the reason unless the trim converged."""
    if not tp.converged:
        raise PhysicsError(tp.reason, limit=tp.status)
    return tp


@dataclass
class TrimSession:
    """Models for both freestream modes of one vehicle, built on first use."""

    vehicle: Vehicle

    @cached_property
    def atmosphere_model(self) -> VehicleModel:
        return build_model(self.vehicle, freestream="atmosphere")

    @cached_property
    def fixed_model(self) -> VehicleModel:
        return build_model(self.vehicle, freestream="fixed")

    def model_for(self, condition: FlightCondition) -> VehicleModel:
        """The model whose freestream mode fits the condition."""
        return self.fixed_model if condition.source is FreestreamMode.FIXED else self.atmosphere_model
