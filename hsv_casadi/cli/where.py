"""Where an analysis command works: the case's (overridden) operating point, or a converged
trim at a flight condition (``resolve``). Kept apart from :mod:`hsv_casadi.cli.analysis` so that
``derivatives`` starts without the analysis package (scipy.linalg and scipy.optimize: about 0.9 s
of a start without a bytecode cache)."""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, replace
from typing import Any

from hsv_casadi.cli.conditions import flight_condition, trim_spec
from hsv_casadi.cli.options import load_vehicle, parse_mach, parse_number
from hsv_casadi.cli.reports import condition_json, point_json
from hsv_casadi.errors import InputError
from hsv_casadi.model import VehicleModel
from hsv_casadi.model.shared import shared_model
from hsv_casadi.parameters import Controls, EvaluationPoint, Vehicle
from hsv_casadi.trim import TrimPoint, require_converged, trim
from hsv_casadi.trim.result import trim_operating_point
from hsv_casadi.units import parse_quantity

#: Options that make a command trim first (a flight condition).
_CONDITION_DESTS = ("altitude", "velocity", "dynamic_pressure", "pressure", "temperature")
#: Trim-specification options, meaningful only with a flight condition.
_SPEC_DESTS = ("flight_path", "load_factor", "objective")
#: Point overrides of the case's operating point (no trim).
_POINT_FLAGS = {"alpha": "--alpha", "delta": "--delta", "ad": "--ad", "t0": "--t0", "q": "--q", "eta": "--eta",
                "eta_dot": "--eta-dot"}


def _given(args: argparse.Namespace, dest: str) -> bool:
    return dest in getattr(args, "_given", set())


def wants_trim(args: argparse.Namespace) -> bool:
    """A flight condition was given (so the command trims first)."""
    return any(getattr(args, d) is not None for d in _CONDITION_DESTS) or bool(args.case_freestream)


def case_point(vehicle: Vehicle, args: argparse.Namespace) -> EvaluationPoint:
    """The case's nominal point with --mach, --alpha, ..., --eta-dot applied (validated)."""
    nominal = vehicle.nominal
    fs = nominal.freestream
    if args.mach is not None:
        fs = fs.with_mach(parse_mach(args.mach))
    alpha = nominal.alpha if args.alpha is None else parse_quantity(args.alpha, "angle", "deg", what="--alpha")
    c = nominal.controls
    delta = c.delta if args.delta is None else parse_quantity(args.delta, "angle", "deg", what="--delta")
    A_D = c.A_D if args.ad is None else parse_number("--ad", args.ad)
    T0 = c.T0 if args.t0 is None else parse_quantity(args.t0, "temperature", "R", what="--t0")
    if not 0.0 < A_D < 1.0:
        raise InputError(f"--ad {A_D:g}: the diffuser area ratio A_D must be in (0, 1)")
    if T0 < 0.0:
        raise InputError(f"--t0 {T0:g} R: the total-temperature rise T0 must be >= 0")
    if not abs(delta) < math.pi / 2:
        raise InputError(f"--delta {math.degrees(delta):g} deg: must be within (-90, 90) deg")
    if not abs(alpha) < math.pi / 2:
        raise InputError(f"--alpha {math.degrees(alpha):g} deg: must be within (-90, 90) deg")
    point = replace(nominal, freestream=fs, alpha=alpha, controls=Controls(delta, A_D, T0))
    q = point.q if args.q is None else parse_quantity(args.q, "angular_rate", "deg_per_s", what="--q")
    eta = point.eta if args.eta is None else parse_number("--eta", args.eta)
    eta_dot = point.eta_dot if args.eta_dot is None else parse_number("--eta-dot", args.eta_dot)
    return replace(point, q=q, eta=eta, eta_dot=eta_dot)


@dataclass(frozen=True)
class Where:
    """Where a command analyses: the case point (``trim`` None) or a converged trim."""

    vehicle: Vehicle
    model: VehicleModel  #: the fixed-freestream model at the case point; the trim's model otherwise
    point: EvaluationPoint
    trim: TrimPoint | None

    def describe(self) -> str:
        if self.trim is None:
            return "at the case's operating point (no trim; freestream set directly as in the paper)"
        tp = self.trim
        return (f"at the {tp.spec.mode} trim {tp.condition.describe()}: alpha = {math.degrees(tp.alpha):.4g} deg, "
                f"delta = {math.degrees(tp.delta):.4g} deg, A_D = {tp.A_D:.4g}, T0 = {tp.T0:.5g} R, "
                f"eta = {tp.eta:.4g} (residual {tp.residual_norm:.1e})")

    def json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"operating_point": point_json(self.point)}
        if self.trim is not None:
            out["trim"] = {"flight_condition": condition_json(self.trim.condition), "mode": self.trim.spec.mode,
                           "residual_norm": self.trim.residual_norm}
        return out


def resolve(args: argparse.Namespace) -> Where:
    """Trim first when a flight condition is given, else the case's (overridden) point."""
    vehicle = load_vehicle(args.case)
    if not wants_trim(args):
        spec_given = [f"--{d.replace('_', '-')}" for d in _SPEC_DESTS if _given(args, d)]
        spec_given += [f"--{d}" for d in ("fix", "free", "target") if getattr(args, d)]
        if spec_given:
            raise InputError(f"{', '.join(spec_given)} specify a trim; give its flight condition too "
                             "(e.g. --mach 8 --altitude 85000ft)")
        return Where(vehicle, shared_model(vehicle, freestream="fixed"), case_point(vehicle, args), None)
    overrides = [flag for dest, flag in _POINT_FLAGS.items() if getattr(args, dest) is not None]
    if overrides:
        raise InputError(f"{', '.join(overrides)}: overrides of the case's point (no trim); at a trim fix a "
                         "variable with --fix NAME=VALUE instead (e.g. --fix alpha=-2deg)")
    condition = flight_condition(vehicle, args)
    spec = trim_spec(vehicle, condition, args)
    model = shared_model(vehicle, freestream=condition.source)
    tp = require_converged(trim(model, condition, spec))
    return Where(vehicle, model, trim_operating_point(tp), tp)


__all__ = ["Where", "case_point", "resolve", "wants_trim"]
