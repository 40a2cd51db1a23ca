"""The ``simulate`` command (docs/simulate.md): fly a maneuver on the nonlinear plant.

The maneuver is a file (``--maneuver``: a shipped name or a path) or a start condition with
steps (``--mach`` with ``--altitude`` or ``--dynamic-pressure``, ``--altitude-step``,
``--speed-step``, ``--perturb``). The time history is written to ``--output`` (.nc, .csv,
.npz, .mat) and drawn to ``--plot``. Exit 0 when the plant stayed in the valid region; 1
when it left it (the time, the limit and its value on stderr; the file still written, marked
``valid = no``) or when the start does not trim; 2 for bad input (nothing is computed or
written). Progress goes to the terminal (stderr, when it is one).
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import math
import sys
import time
from typing import Any, TextIO

import numpy as np

from hsv_casadi.cli.options import load_vehicle, parse_mach, parse_number
from hsv_casadi.errors import InputError
from hsv_casadi.maneuver import Maneuver, load_maneuver, step_maneuver
from hsv_casadi.model.shared import shared_model
from hsv_casadi.model.vehicle import STATE_UNITS, STATES
from hsv_casadi.output import Report, format_table
from hsv_casadi.plots.figures import check_image
from hsv_casadi.simulate import build_controller, check_output, simulate, start_trim, violation_text, write
from hsv_casadi.simulate.metrics import run_metrics
from hsv_casadi.units import parse_quantity

#: --plant-scale names -> the model's parameter names
_SCALES = {"aero": "k_aero", "thrust": "k_thrust", "exhaust": "k_exhaust"}
#: --perturb names -> (dimension, default unit) of each state
_PERTURB = {s: ({"ft": "length", "ft/s": "velocity", "rad": "angle", "rad/s": "angular_rate"}.get(u),
                {"ft": "ft", "ft/s": "ft_per_s", "rad": "deg", "rad/s": "deg_per_s"}.get(u, "-"))
            for s, u in zip(STATES, STATE_UNITS, strict=True)}
#: a Maneuver's argument names -> the flags that set them
_FLAGS = {"dt": "--dt", "duration": "--duration", "substeps": "--substeps", "h": "--altitude-step",
          "V": "--speed-step", "perturbation": "--perturb", "altitude": "--altitude", "mach": "--mach",
          "dynamic_pressure": "--dynamic-pressure", "controller": "--controller", "params": "--plant-scale"}


def _flagged(exc: InputError) -> InputError:
    """The library's message prefixed with the flag its argument comes from."""
    flag = _FLAGS.get(exc.argument or "")
    return InputError(f"{flag}: {exc}" if flag else str(exc), argument=exc.argument)


def _assignments(flag: str, texts: list[str], table: dict[str, Any], parse: Any) -> dict[str, float]:
    out: dict[str, float] = {}
    for text in texts:
        name, sep, value = (t.strip() for t in text.partition("="))
        if not sep or name not in table or not value:
            raise InputError(f"{flag} {text!r}: expected NAME=VALUE with NAME one of {', '.join(table)}")
        if name in out:
            raise InputError(f"{flag} {name} given twice; give it once")
        out[name] = parse(name, value)
    return out


def _maneuver(args: argparse.Namespace) -> Maneuver:
    def perturb(name: str, value: str) -> float:
        dimension, unit = _PERTURB[name]
        if dimension is None:
            return parse_number(f"--perturb {name}", value)
        return parse_quantity(value, dimension, unit, what=f"--perturb {name}")

    perturbation = _assignments("--perturb", args.perturb, _PERTURB, perturb)
    timing: dict[str, Any] = {}
    if args.duration is not None:
        timing["duration"] = parse_quantity(args.duration, "time", "s", what="--duration")
    if args.dt is not None:
        timing["dt"] = parse_quantity(args.dt, "time", "s", what="--dt")
    if args.substeps is not None:
        timing["substeps"] = args.substeps
    start_flags = [f for f, v in (("--mach", args.mach), ("--altitude", args.altitude),
                                  ("--dynamic-pressure", args.dynamic_pressure),
                                  ("--altitude-step", args.altitude_step), ("--speed-step", args.speed_step))
                   if v is not None]
    try:
        if args.maneuver is not None:
            if start_flags:
                raise InputError(f"--maneuver sets the start and the references; drop {', '.join(start_flags)}")
            m = load_maneuver(args.maneuver)
            changes: dict[str, Any] = dict(timing)
            if perturbation:
                changes["perturbation"] = (*m.perturbation, *perturbation.items())
            if args.case is not None:
                changes["case"] = args.case
            return dataclasses.replace(m, **changes) if changes else m
        if args.mach is None or (args.altitude is None) == (args.dynamic_pressure is None):
            raise InputError("give --maneuver, or the start as --mach with --altitude or --dynamic-pressure")
        mach = parse_mach(args.mach)
        altitude = None if args.altitude is None else parse_quantity(args.altitude, "length", "ft",
                                                                     what="--altitude")
        qbar = None if args.dynamic_pressure is None else parse_quantity(
            args.dynamic_pressure, "pressure", "psf", what="--dynamic-pressure")
        dh = 0.0 if args.altitude_step is None else parse_quantity(args.altitude_step, "length", "ft",
                                                                   what="--altitude-step")
        dV = 0.0 if args.speed_step is None else parse_quantity(args.speed_step, "velocity", "ft_per_s",
                                                                what="--speed-step")
        return step_maneuver(mach, altitude=altitude, dynamic_pressure=qbar, altitude_change=dh, speed_change=dV,
                             perturbation=perturbation, name="steps",
                             **({"duration": 60.0, **timing}),
                             **({} if args.case is None else {"case": args.case}))
    except InputError as exc:
        raise _flagged(exc) from None


class _TerminalProgress:
    """One line rewritten in place on a terminal (nothing elsewhere), at most every 0.2 s."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.on = bool(getattr(stream, "isatty", lambda: False)())
        self.t0 = self.last = time.perf_counter()
        self.shown = False

    def __call__(self, done: int, total: int) -> None:
        now = time.perf_counter()
        if not self.on or (now - self.last < 0.2 and done < total):
            return
        self.last = now
        rate = done / max(now - self.t0, 1e-9)
        self.stream.write(f"\rhsv-casadi simulate: {done}/{total} samples, {rate:.0f} samples/s")
        self.stream.flush()
        self.shown = True

    def close(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


def cmd_simulate(args: argparse.Namespace) -> tuple[Report, int]:
    maneuver = _maneuver(args)
    params = _assignments("--plant-scale", args.plant_scale, _SCALES,
                          lambda name, value: parse_number(f"--plant-scale {name}", value))
    for name, value in params.items():
        if not value > 0.0:
            raise InputError(f"--plant-scale {name}={value:g}: a scale factor is positive")
    if args.simulate_output is not None:
        check_output(args.simulate_output)
    if args.plot is not None:
        check_image(args.plot, what="--plot")
        if importlib.util.find_spec("matplotlib") is None:
            raise InputError("--plot needs matplotlib: pip install 'hsv-casadi[plot]'")
    vehicle = load_vehicle(maneuver.case if args.case is None else args.case)
    model = shared_model(vehicle)
    tp = start_trim(model, maneuver)
    try:
        controller = build_controller(args.controller, model, tp, dt=maneuver.dt, maneuver=maneuver)
        progress = _TerminalProgress(getattr(args, "user_stderr", sys.stderr))
        try:
            ds = simulate(model, controller, maneuver, params={_SCALES[k]: v for k, v in params.items()},
                          progress=progress, trim_point=tp)
        finally:
            progress.close()
    except InputError as exc:
        raise _flagged(exc) from None
    written = None if args.simulate_output is None else write(ds, args.simulate_output)
    if args.plot is not None:
        from hsv_casadi.plots.history import plot_history  # the plot extra

        plot_history(ds, args.plot)
    report = _report(ds, maneuver, written, args.plot)
    if ds.attrs["valid"] == "no":
        where = f"; the history is written to {written}, marked valid = no" if written else ""
        report.error = violation_text(ds) + where
        return report, 1
    return report, 0


def _report(ds: Any, maneuver: Maneuver, written: Any, plot: str | None) -> Report:
    t = ds.time.values
    m = run_metrics(ds, maneuver.settle_time)
    rows = [[r["margin"], r["value"], r["unit"], r["time_s"]] for r in m["margins"]]
    scales = {k: float(ds.attrs[k]) for k in ("k_aero", "k_thrust", "k_exhaust")}

    def finite(v: float) -> float | None:
        return None if math.isnan(v) else v

    payload = {
        "maneuver": ds.attrs["maneuver"], "controller": ds.attrs["controller"], "plant": scales,
        "valid": ds.attrs["valid"], "samples": int(t.size), "duration_s": float(t[-1]),
        "violation": None if ds.attrs["valid"] == "yes" else {
            "time_s": ds.attrs["violation_time"], "margin": ds.attrs["violation_margin"],
            "value": ds.attrs["violation_value"]},
        "worst_altitude_error_ft": m["altitude_error_ft"], "worst_speed_error_ft_per_s": m["speed_error_ft_per_s"],
        "worst_altitude_error_after_settling_ft": finite(m["late_altitude_error_ft"]),
        "worst_speed_error_after_settling_ft_per_s": finite(m["late_speed_error_ft_per_s"]),
        "step_time_median_s": finite(m["step_time_median_s"]),
        "step_time_max_s": finite(m["step_time_max_s"]),
        "wall_time_s": float(ds.attrs["wall_time"]),
        "smallest_margins": m["margins"],
        "output": None if written is None else str(written), "plot": plot,
    }
    step = ds.step_time.values[np.isfinite(ds.step_time.values)]
    lines = [
        f"simulation of {ds.attrs['maneuver']} with {ds.attrs['controller']}; plant "
        + ", ".join(f"{k} = {v:g}" for k, v in scales.items()),
        f"{t.size} samples over {t[-1]:g} s (dt = {ds.attrs['dt']:g} s, {ds.attrs['substeps']} RK4 substeps), "
        f"wall time {ds.attrs['wall_time']:.3g} s",
        "valid: yes" if ds.attrs["valid"] == "yes" else f"valid: no ({violation_text(ds)})",
        f"worst |h - h_ref| = {payload['worst_altitude_error_ft']:.4g} ft, "
        f"|V - V_ref| = {payload['worst_speed_error_ft_per_s']:.4g} ft/s",
    ]
    if step.size:
        lines.append(f"controller step time: median {np.median(step) * 1e3:.3g} ms, worst {np.max(step) * 1e3:.3g} ms")
    if written is not None:
        lines.append(f"written to {written}")
    if plot is not None:
        lines.append(f"plot written to {plot}")
    lines += ["", format_table(["limit", "smallest margin", "unit", "at t [s]"], rows)]
    return Report("\n".join(lines), payload)


__all__ = ["cmd_simulate"]
