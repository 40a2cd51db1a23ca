"""Options and value parsing shared by the CLI's commands."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence

from hsv_casadi.case_file import DEFAULT_CASE, load_case
from hsv_casadi.errors import Arg, InputError
from hsv_casadi.flight import check_mach
from hsv_casadi.parameters import Vehicle

#: The library's arguments (the Python parameter an error names) as the CLI's flags; a mapping
#: argument's flag is followed by the entry's name (``fix={'T0': ...}`` is ``--fix T0``).
FLAGS = {
    "fix": "--fix", "targets": "--target", "free": "--free", "params": "--param", "load_factor": "--load-factor",
    "flight_path": "--flight-path", "objective": "--objective", "mode": "--mode", "diagnosis": "--diagnosis",
    "mach": "--mach", "altitude": "--altitude", "chunk": "--chunk", "workers": "--workers",
    "scheduler": "--scheduler", "output": "--output",
}
#: The operating point's entries (argument ``point``), one flag each.
POINT_FLAGS = {"alpha": "--alpha", "delta": "--delta", "A_D": "--ad", "T0": "--t0", "eta": "--eta"}


def flag(arg: Arg) -> str:
    """An argument an error names as the command line writes it: ``--fix T0``, ``--load-factor 2``."""
    if arg.argument == "point" and arg.key in POINT_FLAGS:
        name = POINT_FLAGS[arg.key]
    elif arg.argument in FLAGS:
        name = FLAGS[arg.argument] + ("" if arg.key is None else f" {arg.key}")
    else:  # an argument no flag sets: as Python writes it
        return arg.python()
    value = arg.value_text()
    return name if value is None else f"{name} {value}"


def cli_message(exc: InputError) -> str:
    """An input error's message in the CLI's terms: every argument it names as its flag."""
    return exc.render(flag)


def parse_number(flag: str, text: str) -> float:
    """A plain finite number from the command line (dimensionless options)."""
    try:
        if "_" in text:
            raise ValueError(text)
        value = float(text)
    except ValueError:
        raise InputError(f"{flag} {text!r}: not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{flag} {text}: not a finite number")
    return value


def parse_mach(text: str) -> float:
    value = parse_number("--mach", text)
    check_mach(value, what="--mach")
    return value


def add_case_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--case", default=None, metavar="NAME|PATH",
                   help="vehicle case file: a name in trim_cases/ or a path (default: chavez_schmidt_1994)")


def add_output_options(p: argparse.ArgumentParser, formats: Sequence[str] = ("table", "json", "csv"),
                       suffixes: str = ".json, .csv") -> None:
    p.add_argument("--format", choices=formats, default="table", help="what to print on stdout (default: table)")
    p.add_argument("--output", metavar="PATH", default=None,
                   help=f"also write a file; the format follows the suffix ({suffixes})")


def load_vehicle(case: str | None) -> Vehicle:
    return load_case(DEFAULT_CASE if case is None else case)
