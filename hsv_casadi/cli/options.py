"""Options and value parsing shared by the CLI's commands."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence

from hsv_casadi.case_file import DEFAULT_CASE, load_case
from hsv_casadi.errors import InputError
from hsv_casadi.flight import check_mach
from hsv_casadi.parameters import Vehicle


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
