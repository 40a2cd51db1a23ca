"""The command line's arguments: every command, its options and its help, importable without numpy,
scipy or CasADi.

``hsv-casadi --help``, a command's ``--help`` and every argument error are answered from here
alone, before anything numerical is imported (docs/conventions.md, "Start-up"). Each command names
its handler as ``"module:function"`` in :mod:`hsv_casadi.cli`; :func:`hsv_casadi.cli.main` imports
that module only when the command runs.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any, NoReturn

from hsv_casadi.names import (
    DISTRIBUTIONS,
    FORCE_SCALES,
    INTERPOLATION_METHODS,
    SIMULATION_KINDS,
    STEP_SHAPES,
    SWEEP_OBJECTIVES,
    VEHICLE_PARAMETERS,
)
from hsv_casadi.version import __version__

PROG = "hsv-casadi"


class _StoreOnce(argparse.Action):
    """``store``, but an option given twice is an error (the last one would win silently)."""

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace, values: Any,
                 option_string: str | None = None) -> None:
        seen = namespace.__dict__.setdefault("_given", set())
        if self.dest in seen:
            parser.error(f"{option_string} given twice; give it once")
        seen.add(self.dest)
        setattr(namespace, self.dest, values)


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message and exit code 2, and no repeated options."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.register("action", None, _StoreOnce)
        self.register("action", "store", _StoreOnce)

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {one_line(message)} (see --help)\n")

    def _get_values(self, action: argparse.Action, arg_strings: list[str]) -> Any:
        # ``--mach=--`` is the value "--" (argparse drops a "--" it takes for the end of the options)
        if action.option_strings and action.nargs is None and arg_strings == ["--"]:
            value = self._get_value(action, "--")
            self._check_value(action, value)
            return value
        return super()._get_values(action, arg_strings)

    def _print_message(self, message: str, file: Any = None) -> None:
        # argparse ignores a failed write (``--help > /dev/full`` exited 0): _main reports it
        if message:
            stream = file or sys.stderr
            stream.write(message)
            stream.flush()


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description="Trim and linearisation of air-breathing hypersonic vehicles "
                     "(Chavez & Schmidt 1994 model) on CasADi.")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    add_analysis_commands(sub)
    add_trim_commands(sub)
    add_sweep_commands(sub)
    add_schedule_command(sub)
    add_export_command(sub)
    add_cache_command(sub)
    add_simulate_command(sub)
    add_montecarlo_command(sub)
    return parser


def one_line(text: object) -> str:
    """A message as one line: a line break or other control character (in a value the user gave)
    is shown escaped, as ``repr`` would."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(text))


def add_case_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--case", default=None, metavar="NAME|PATH",
                   help="vehicle case file: a name in trim_cases/ or a path (default: chavez_schmidt_1994)")


def add_output_options(p: argparse.ArgumentParser, formats: Sequence[str] = ("table", "json", "csv"),
                       suffixes: str = ".json, .csv") -> None:
    p.add_argument("--format", choices=formats, default="table", help="what to print on stdout (default: table)")
    p.add_argument("--output", metavar="PATH", default=None,
                   help=f"also write a file; the format follows the suffix ({suffixes})")


def add_force_option(p: argparse.ArgumentParser, marker: str) -> None:
    p.add_argument("--force", action="store_true",
                   help=f"write into a directory that already holds {marker} (its files are replaced)")


def add_plot_option(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument("--plot", metavar="FILE.png", default=None,
                   help=f"also draw {what} as PNG (needs the plot extra: pip install 'hsv-casadi[plot]')")


#: --fix names -> (dimension, default unit); None = dimensionless
FIX_UNITS = {
    "alpha": ("angle", "deg"), "theta": ("angle", "deg"), "delta": ("angle", "deg"),
    "q": ("angular_rate", "deg_per_s"), "eta": (None, "-"), "eta_dot": (None, "1/s"),
    "A_D": (None, "-"), "T0": ("temperature", "R"),
    # parsed so that the specification can say where they are set (the flight condition)
    "h": ("length", "ft"), "u": ("velocity", "ft_per_s"),
}


#: --target names -> (dimension, default unit)
TARGET_UNITS = {
    "h_dot": ("velocity", "ft_per_s"), "u_dot": ("acceleration", "ft_per_s2"),
    "alpha_dot": ("angular_rate", "deg_per_s"), "theta_dot": ("angular_rate", "deg_per_s"),
    "q_dot": ("angular_acceleration", "deg_per_s2"), "eta_dot": (None, "1/s"), "eta_ddot": (None, "1/s^2"),
}


def _names_with_units(table: dict[str, tuple[str | None, str]]) -> str:
    """``alpha [deg], ...``: each name with the unit a bare number is in."""
    return ", ".join(f"{n} [{u.replace('_per_', '/').replace('s2', 's^2')}]" for n, (_, u) in table.items()
                     if n not in ("h", "u"))


def add_condition_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("flight condition (one of: --mach with --altitude, --velocity with --altitude, "
                             "--mach with --dynamic-pressure, --mach with --pressure and --temperature "
                             "[and --velocity], or --case-freestream)")
    g.add_argument("--mach", help="free-stream Mach number")
    g.add_argument("--altitude", help="geometric altitude, US 1976 atmosphere, 0-86 km (bare number: ft; 25.9km)")
    g.add_argument("--velocity", help="true airspeed (bare number: ft/s; 2400m_per_s)")
    g.add_argument("--dynamic-pressure", help="q = rho V^2/2 (bare number: psf; 95kPa); sets the altitude")
    g.add_argument("--pressure", help="free-stream pressure set directly, with --mach and --temperature "
                   "(bare number: psf); optional --velocity sets V (else V = M sqrt(1.4 R T))")
    g.add_argument("--temperature", help="free-stream temperature set directly (bare number: R)")
    g.add_argument("--case-freestream", action="store_true",
                   help="the case file's freestream set directly (P, T, V), as the paper does; --mach keeps P, T, a")
    s = p.add_argument_group("trim specification")
    s.add_argument("--flight-path", default="0deg", help="flight-path angle gamma (bare number: deg), default 0")
    s.add_argument("--load-factor", default=None, help="steady pull-up at load factor n: q = g (n - cos gamma)/V")
    s.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                   help="fix a state or control; a bare number is in the unit shown: " + _names_with_units(FIX_UNITS)
                        + " (e.g. T0=2000R, A_D=0.3, alpha=-2deg)")
    s.add_argument("--free", action="append", default=[], metavar="CONDITION",
                   help="release a condition of the steady trim (e.g. u_dot for an accelerating point), or q "
                        "(then --target theta_dot=... sets the pitch rate)")
    s.add_argument("--target", action="append", default=[], metavar="NAME=VALUE",
                   help="set a derivative target; a bare number is in the unit shown: "
                        + _names_with_units(TARGET_UNITS) + " (e.g. u_dot=1ft_per_s2)")
    s.add_argument("--objective", choices=("min-control", "min-fuel", "none"), default=None,
                   help="for a trim with a free degree: min-control (closest to the case's nominal controls, "
                        "default) or min-fuel (least T0); none requires a square specification")


def add_analysis_point_options(p: argparse.ArgumentParser) -> None:
    """The case point's overrides and the trim's flight-condition and specification options."""
    add_condition_options(p)
    g = p.add_argument_group("operating point without a trim (the case's point, overridden; --mach keeps "
                             "P_inf, T_inf and the case's speed of sound)")
    g.add_argument("--alpha", default=None, help="angle of attack (bare number: deg; or 0.01rad)")
    g.add_argument("--delta", default=None, help="control-surface deflection (bare number: deg)")
    g.add_argument("--ad", default=None, help="diffuser area ratio A_D, in (0, 1)")
    g.add_argument("--t0", default=None, help="combustor total-temperature rise T0 (bare number: R; or 1111K)")
    g.add_argument("--q", default=None, help="pitch rate q (bare number: deg/s)")
    g.add_argument("--eta", default=None, help="elastic coordinate eta (dimensionless; one unit = 1 deg of ramp slope)")
    g.add_argument("--eta-dot", default=None, help="elastic rate eta_dot (1/s)")


def _model_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", choices=("paper", "nonlinear"), default="paper",
                   help="paper: A_ss of Eqs. (73)-(81) from the derivatives at the point; nonlinear: the exact "
                        "Jacobian df/dx of the full graph (at a trim: with the atmosphere in it) (default: paper)")


def _channel_options(p: argparse.ArgumentParser, default_help: str) -> None:
    p.add_argument("--input", action="append", default=[], metavar="NAME",
                   help="input of the channel: delta, A_D or T0 (repeat for MIMO)")
    p.add_argument("--output-signal", action="append", default=[], metavar="NAME",
                   help="output of the channel: a state (h, u, alpha, theta, q, eta, eta_dot) or nz, the normal "
                        "load factor at --station (repeat for MIMO; as many as inputs). " + default_help)
    p.add_argument("--station", default=None,
                   help="body station of nz, aft of the nose (bare number: ft; default: the mass centre)")


def add_analysis_commands(sub: Any) -> None:
    """Register derivatives, modes, zeros, sensitivity and report."""
    d = sub.add_parser("derivatives", help="stability and control derivatives in Table 5's layout",
                       description="Stability and control derivatives (Table 5 layout: aero / thrust / exhaust / "
                       "total, per deg, per deg/s, per R) from algorithmic Jacobians at the case's nominal "
                       "point, an overridden one, or a trim (give a flight condition).")
    add_case_option(d)
    add_analysis_point_options(d)
    add_output_options(d, suffixes=".json, .csv, .npz, .mat")
    d.set_defaults(handler="derivatives:cmd_derivatives")

    m = sub.add_parser("modes", help="open-loop modes: classified, with frequency, damping and eigenvectors",
                       description="Open-loop modes of the linear model (Eqs. 73-81 by default) at the case's "
                       "nominal point, an overridden one, or a trim: eigenvalues, omega_n, zeta, time to double "
                       "or halve, eigenvectors in Fig. 6's display units, and each mode classified by "
                       "participation (phugoid/height, pitch/short period, elastic bending, structural zero).")
    add_case_option(m)
    add_analysis_point_options(m)
    _model_option(m)
    add_plot_option(m, "the pole map and one eigenvector bar chart per mode (like Fig. 6)")
    add_output_options(m, suffixes=".json, .csv, .npz, .mat")
    m.set_defaults(handler="analysis:cmd_modes")

    z = sub.add_parser("zeros", help="transmission zeros of input -> output channels, RHP zeros flagged",
                       description="Transmission zeros from the generalised eigenvalues of the Rosenbrock system "
                       "matrix, at the case's point or a trim. Without --input/--output-signal: delta -> alpha, "
                       "theta, h, q, nz; T0 -> u; A_D -> u.")
    add_case_option(z)
    add_analysis_point_options(z)
    _model_option(z)
    _channel_options(z, "")
    add_plot_option(z, "the pole-zero map of the channel")
    add_output_options(z, suffixes=".json, .csv")
    z.set_defaults(handler="analysis:cmd_zeros")

    s = sub.add_parser("sensitivity", help="percent change of modes, poles and zeros for scaled force parts",
                       description="Scale the aerodynamic, thrust and exhaust loads (--scale aero=0.9 ...) and "
                       "report the percent change of each classified mode's frequency and damping, each real "
                       "pole and each zero of a channel (default delta -> theta): re-evaluated (operating point "
                       "held, or re-trimmed with --retrim) and to first order by AD.")
    add_case_option(s)
    add_analysis_point_options(s)
    _model_option(s)
    s.add_argument("--scale", action="append", default=[], metavar="PART=FACTOR",
                   help="scale factor of a force part: aero, thrust or exhaust (repeat for several)")
    s.add_argument("--retrim", action="store_true", help="re-trim at the scaled forces (needs a flight condition)")
    _channel_options(s, "Default: delta -> theta.")
    add_output_options(s, suffixes=".json, .csv")
    s.set_defaults(handler="analysis:cmd_sensitivity")

    r = sub.add_parser("report", help="one-page Markdown reproduction report with PNG figures",
                       description="Write report.md and its PNGs into a directory (created if its parent "
                       "exists): Table 5 against the paper, the modes against Fig. 6, the zeros, the force "
                       "sensitivities beside the paper's claims, and a trimmable-envelope map if --sweep gives a "
                       "sweep file.")
    add_case_option(r)
    r.add_argument("--output", dest="directory", required=True, metavar="DIR",
                   help="directory to write report.md and the figures into (created if its parent exists)")
    add_force_option(r, "report.md")
    r.add_argument("--sweep", default=None, metavar="FILE.nc",
                   help="a sweep file (hsv-casadi sweep: status over mach and altitude) for the envelope map")
    r.add_argument("--format", choices=("table", "json"), default="table", help="what to print on stdout")
    r.set_defaults(handler="analysis:cmd_report", output=None)


def add_trim_commands(sub: Any) -> None:

    t = sub.add_parser("trim", help="trim at a flight condition (IPOPT) and show the linear modes",
                       description="Trim the vehicle at a flight condition: level flight by default, climb/descent "
                       "with --flight-path, pull-up with --load-factor, or a custom specification with --fix, "
                       "--free and --target. Exit code 1 with the physical reason when no trim exists.")
    add_case_option(t)
    add_condition_options(t)
    add_output_options(t, formats=("table", "json", "csv"), suffixes=".json, .csv, .npz, .mat")
    t.add_argument("--plot", metavar="FILE.png", default=None,
                   help="also draw the modes at the trim (pole map, one eigenvector bar chart per mode, like "
                        "Fig. 6) as PNG; needs the plot extra")
    t.set_defaults(handler="trim:cmd_trim")

    lz = sub.add_parser("linearize", help="trim, then write A, B (C = I, D = 0) with names and units",
                        description="Trim at the flight condition, then linearize there with algorithmic Jacobians. "
                        "--output writes JSON, NPZ, MATLAB .mat or CSV by the suffix.")
    add_case_option(lz)
    add_condition_options(lz)
    add_output_options(lz, formats=("table", "json", "csv"), suffixes=".json, .npz, .mat, .csv")
    lz.set_defaults(handler="trim:cmd_linearize")


def add_sweep_commands(sub: Any) -> None:
    s = sub.add_parser("sweep", help="trims and Jacobians over a Mach x altitude grid, to a NetCDF/NPZ/MAT/CSV file",
                       description="Sweep the flight envelope: --mode trim trims and linearises at every point "
                       "(batched Newton, IPOPT and the full diagnosis where it does not settle); --mode fixed "
                       "evaluates A, B and the 32 split derivatives at a given operating point. Ranges are "
                       "start:stop:step (stop included) or comma lists, each value with an optional unit. "
                       "Checkpoints as it goes: rerun a killed sweep with the same command to resume.")
    add_case_option(s)
    s.add_argument("--mach", required=True, help="Mach range, e.g. 5:12:0.25 or 6,8,10")
    s.add_argument("--altitude", required=True, help="altitude range (bare number: ft), e.g. 60kft:110kft:2kft")
    s.add_argument("--flight-path", default="0deg", help="flight-path angles (bare number: deg), e.g. 0deg,2deg")
    s.add_argument("--param", action="append", default=[], metavar="NAME=RANGE",
                   help="sweep a parameter: " + ", ".join((*FORCE_SCALES, *VEHICLE_PARAMETERS))
                   + " (internal units), e.g. Iyy=0.8e6,1e6,1.2e6")
    s.add_argument("--mode", choices=("trim", "fixed"), default="trim", help="trim (default) or fixed")
    s.add_argument("--fix", action="append", default=[], metavar="NAME=RANGE",
                   help="trim square with one of alpha, delta, A_D, T0, eta fixed, e.g. T0=2000R; a range "
                   "(T0=1800R:2200R:100R) is a dimension of the grid; default: the --objective")
    s.add_argument("--objective", choices=SWEEP_OBJECTIVES, default=None,
                   help="what chooses the trim when nothing is fixed: min-control (the default; closest to the "
                   "case's nominal controls) or min-fuel (least T0)")
    g = s.add_argument_group("operating point of --mode fixed (each a value or a range; default: the case's "
                             "nominal point)")
    g.add_argument("--alpha", dest="point_alpha", default=None, help="angle of attack (bare number: deg)")
    g.add_argument("--delta", dest="point_delta", default=None, help="control-surface deflection (bare number: deg)")
    g.add_argument("--ad", dest="point_ad", default=None, help="diffuser area ratio A_D")
    g.add_argument("--t0", dest="point_t0", default=None, help="combustor temperature rise (bare number: R)")
    g.add_argument("--eta", dest="point_eta", default=None, help="elastic coordinate eta")
    s.add_argument("--output", dest="sweep_output", required=True, metavar="PATH",
                   help="the result: .nc (NetCDF4), .npz, .mat or .csv (one row per point)")
    s.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    s.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed cluster, e.g. tcp://HOST:8786 (extra hsv-casadi[distributed])")
    s.add_argument("--diagnosis", choices=("full", "quick"), default="full",
                   help="full (default): points the batched path leaves get hsv.trim's IPOPT solve and physical "
                   "diagnosis; quick: they are recorded as untrimmed without IPOPT (a fast map)")
    s.add_argument("--chunk", type=int, default=500, help="points per chunk (checkpoint unit; default 500)")
    s.add_argument("--format", choices=("table", "json"), default="table", help="the summary on stdout")
    s.set_defaults(handler="sweep:cmd_sweep", output=None)

    p = sub.add_parser("plot", help="a map of a sweep over Mach x altitude, or a Monte Carlo's runs (PNG, PDF, SVG)",
                       description="Filled map of a sweep's variable over Mach x altitude; untrimmable areas "
                       "hatched and labelled with their reason. Of a Monte Carlo file: its runs over two drawn "
                       "parameters (pass/fail or the smallest margin) or its error histograms. Needs matplotlib "
                       "(extra hsv-casadi[plot]).")
    p.add_argument("input", help="a sweep's or a Monte Carlo's .nc file")
    p.add_argument("--what", default="trimmable",
                   help="a sweep: trimmable, alpha, delta, A_D, T0, short-period, elastic, time-to-double or "
                   "margin:NAME; a Monte Carlo: success (default), margin or error")
    p.add_argument("--parameters", default=None, metavar="X,Y",
                   help="a Monte Carlo: the two drawn parameters to plot over (default: the first two)")
    p.add_argument("--output", dest="plot_output", required=True, metavar="PATH", help="image file (.png, .pdf, .svg)")
    p.add_argument("--format", choices=("table", "json"), default="table", help="the summary on stdout")
    p.set_defaults(handler="sweep:cmd_plot", output=None)


def add_schedule_command(sub: Any) -> None:
    s = sub.add_parser("schedule", help="trims and A, B over Mach x altitude or dynamic pressure, interpolated "
                       "(a scheduled model, .nc)",
                       description="Build a scheduled model: a trim sweep over Mach x altitude or Mach x dynamic "
                       "pressure, then CasADi interpolants of the trim, A, B and the margins over it (docs/"
                       "schedule.md). Ranges are start:stop:step (stop included) or comma lists, each value with "
                       "an optional unit. Nodes that do not trim are masked.")
    add_case_option(s)
    s.add_argument("--mach", default="5:12:0.25", help="Mach range (default 5:12:0.25)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--altitude", default="60kft:110kft:2kft",
                   help="altitude range (bare number: ft; default 60kft:110kft:2kft)")
    g.add_argument("--dynamic-pressure", default=None,
                   help="dynamic-pressure range q = rho V^2/2 (bare number: psf), e.g. 1000psf:2000psf:100psf; "
                   "the altitude of each node from the US 1976 atmosphere")
    s.add_argument("--method", choices=INTERPOLATION_METHODS, default="linear",
                   help="interpolation: linear (default; local, exact masking) or bspline (cubic, smooth)")
    s.add_argument("--flight-path", default="0deg", help="flight-path angle of every trim (bare number: deg)")
    s.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter for every trim: " + ", ".join((*FORCE_SCALES, *VEHICLE_PARAMETERS))
                   + ", e.g. k_aero=0.9")
    s.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                   help="trim square with one of alpha, delta, A_D, T0, eta fixed, e.g. T0=2000R; default: the "
                   "--objective")
    s.add_argument("--objective", choices=SWEEP_OBJECTIVES, default=None,
                   help="what chooses the trim when nothing is fixed: min-control (default) or min-fuel")
    s.add_argument("--diagnosis", choices=("full", "quick"), default="full",
                   help="full (default): every untrimmed node with hsv.trim's status and reason; quick: without")
    s.add_argument("--output", dest="schedule_output", required=True, metavar="PATH",
                   help="the schedule: .nc (NetCDF4)")
    s.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    s.add_argument("--format", choices=("table", "json"), default="table", help="the summary on stdout")
    s.set_defaults(handler="schedule:cmd_schedule", output=None)


def add_export_command(sub: Any) -> None:
    e = sub.add_parser("export", help="trim, then export the model for MPC tools (casadi, C, acados, .mat)",
                       description="Trim at the flight condition, then write into DIR: serialized CasADi "
                       "Functions (casadi), generated C with a header and Makefile (c), the acados model "
                       "Functions (acados), or A, B continuous and discrete as .mat and JSON (mat); each with "
                       "manifest.json (versions, case hash, operating point, units).")
    add_case_option(e)
    add_condition_options(e)
    e.add_argument("--format", choices=("casadi", "c", "acados", "mat"), default="casadi",
                   help="what to write (default: casadi)")
    e.add_argument("--dt", default="0.02s", help="sample time of the discrete model (bare number: s), default 0.02s")
    e.add_argument("--output", metavar="DIR", required=True,
                   help="directory to write into (created if its parent exists)")
    add_force_option(e, "manifest.json")
    e.set_defaults(handler="export:cmd_export", output_is_directory=True)


def add_cache_command(sub: Any) -> None:
    c = sub.add_parser("cache", help="show or empty the cache of compiled generated C",
                       description="The compiled C libraries of the model's Functions are cached (one per "
                       "graph, bounded by HSV_CASADI_CACHE_MAX_MB, least recently used removed first). --info "
                       "shows where and how much; --clear removes them all (they are compiled again on use).")
    what = c.add_mutually_exclusive_group()
    what.add_argument("--info", action="store_true", help="where the cache is and what it holds (default)")
    what.add_argument("--clear", action="store_true", help="remove every cached library")
    add_output_options(c, formats=("table", "json"), suffixes=".json")
    c.set_defaults(handler="cache:cmd_cache")


def add_simulate_command(sub: Any) -> None:
    s = sub.add_parser("simulate", help="fly a maneuver on the nonlinear plant, to a NetCDF/CSV/NPZ time history",
                       description="Fly a maneuver (a file, or a trim with altitude and speed steps or a "
                       "perturbation) with a controller on the nonlinear model (RK4 with substeps); writes the "
                       "time history (states, inputs, references, outputs, every margin, the controller's step "
                       "time and status). Exit 0: the plant stayed valid; 1: it left the valid region (time, "
                       "margin and value on stderr, the file written and marked); 2: bad input.")
    add_case_option(s)
    g = s.add_argument_group("the maneuver: --maneuver, or a start condition with steps")
    g.add_argument("--maneuver", metavar="NAME|FILE",
                   help="a maneuver file: a name in trim_cases/maneuvers/ (climb_and_accelerate, envelope_transit) "
                   "or a path")
    g.add_argument("--mach", help="the start trim's Mach number")
    g.add_argument("--altitude", help="the start trim's altitude (bare number: ft; 26km)")
    g.add_argument("--dynamic-pressure", help="the start trim's dynamic pressure instead (bare number: psf)")
    (h_rate, h_tau), (v_rate, v_tau) = STEP_SHAPES["h"], STEP_SHAPES["V"]
    g.add_argument("--altitude-step", help="commanded altitude change (bare number: ft), a smooth ramp (S-curve) "
                   f"from t = 1 s, at most {h_rate:g} ft/s, its rate ramping in and out over {h_tau:g} s")
    g.add_argument("--speed-step", help="commanded speed change (bare number: ft/s), a smooth ramp from t = 1 s, "
                   f"at most {v_rate:g} ft/s^2, ramping in and out over {v_tau:g} s")
    g.add_argument("--perturb", action="append", default=[], metavar="NAME=VALUE",
                   help="add to the trimmed state at t = 0 (e.g. alpha=1deg, q=0.5deg_per_s, h=10ft)")
    s.add_argument("--controller", required=True, choices=SIMULATION_KINDS,
                   help="lqr, mpc, lpv-mpc, nmpc, or none (hold the trim's inputs)")
    s.add_argument("--duration", default=None, help="the run's length (bare number: s; default: the maneuver's, "
                   "60 s with steps)")
    s.add_argument("--dt", default=None, help="the sample time (bare number: s; default: the maneuver's, 0.02 s)")
    s.add_argument("--substeps", type=int, default=None, help="RK4 steps of the plant per sample (default 4)")
    s.add_argument("--plant-scale", action="append", default=[], metavar="NAME=VALUE",
                   help="the plant's force scale, the controller's stays 1: aero, thrust or exhaust (e.g. aero=0.9)")
    s.add_argument("--output", dest="simulate_output", default=None, metavar="PATH",
                   help="the time history: .nc (NetCDF4), .csv (with a units row), .npz or .mat")
    s.add_argument("--plot", default=None, metavar="FILE",
                   help="draw the time histories against the references and the margins against their limits "
                   "(.png, .pdf, .svg; needs the plot extra: pip install 'hsv-casadi[plot]')")
    s.add_argument("--format", choices=("table", "json"), default="table", help="the summary on stdout")
    s.set_defaults(handler="simulate:cmd_simulate", output=None)



def add_montecarlo_command(sub: Any) -> None:
    s = sub.add_parser("montecarlo", help="many drawn plants fly a maneuver: success rate, worst margins, to .nc",
                       description="Monte Carlo of a maneuver: --runs plants drawn from the --uncertain parameters "
                       "(force scales k_aero, k_thrust, k_exhaust; vehicle parameters " + ", ".join(VEHICLE_PARAMETERS)
                       + ") fly it with the controller on the nominal model. Writes one row per run (drawn values, "
                       "pass/fail, worst errors, first violation, smallest margin, step times) and prints the "
                       "success rate with its 95 % interval, the worst runs and what the failures go with. "
                       "Checkpoints as it goes: rerun a killed Monte Carlo with the same command to resume.")
    add_case_option(s)
    s.add_argument("--maneuver", required=True, metavar="NAME|FILE",
                   help="a maneuver file: a name in trim_cases/maneuvers/ or a path")
    s.add_argument("--controller", required=True, choices=SIMULATION_KINDS, help="lpv-mpc, nmpc, mpc, lqr or none")
    s.add_argument("--runs", type=int, default=100, help="how many plants to draw (default 100)")
    s.add_argument("--uncertain", action="append", default=[], metavar="NAME=LOW:HIGH|NAME=+-P%",
                   help="a drawn parameter (repeat): " + ", ".join((*FORCE_SCALES, *VEHICLE_PARAMETERS))
                   + "; e.g. k_aero=0.9:1.1, Iyy=+-10%%")
    s.add_argument("--distribution", choices=DISTRIBUTIONS, default="uniform",
                   help="uniform (default), normal (centred, sd a quarter of the range, truncated to it) or lhs "
                   "(Latin hypercube)")
    s.add_argument("--seed", type=int, default=1, help="seed of the draws (default 1): the same seed, the same file")
    s.add_argument("--output", dest="montecarlo_output", required=True, metavar="PATH",
                   help="the result: .nc (NetCDF4), .npz, .mat or .csv (one row per run)")
    s.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    s.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask distributed cluster, e.g. tcp://HOST:8786 (extra hsv-casadi[distributed])")
    s.add_argument("--chunk", type=int, default=1, help="runs per chunk (the checkpoint unit; default 1)")
    s.add_argument("--keep-histories", action="store_true",
                   help="also keep every run's time history in the file, over (run, time): states, inputs, "
                   "references, outputs, margins (about 1 MB per run of a 60-s maneuver)")
    s.add_argument("--search", choices=("worst",), default=None,
                   help="worst: then search the uncertain box for the worst plant (Nelder-Mead from the worst "
                   "draws) and say whether the controller survives it")
    s.add_argument("--search-aim", choices=("margin", "criteria"), default=None,
                   help="what the search makes worst: margin, the smallest validity margin (default); criteria, "
                   "the headroom of the tracking criterion closest to its limit")
    s.add_argument("--search-budget", type=int, default=None, help="runs the --search may fly (default 24)")
    s.add_argument("--format", choices=("table", "json"), default="table", help="the summary on stdout")
    s.set_defaults(handler="montecarlo:cmd_montecarlo", output=None)


__all__ = ["PROG", "build_parser", "one_line"]
