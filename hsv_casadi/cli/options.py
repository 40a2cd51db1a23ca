"""Options and value parsing shared by the CLI's commands."""

from __future__ import annotations

import contextlib
import math
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from hsv_casadi.case_file import DEFAULT_CASE, load_case
from hsv_casadi.errors import Arg, InputError
from hsv_casadi.flight import check_mach
from hsv_casadi.output.atomic import NAME_MAX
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


def load_vehicle(case: str | None) -> Vehicle:
    if case is not None:
        readable(case, "--case")
    return load_case(DEFAULT_CASE if case is None else case)


def readable(path: str, what: str) -> None:
    """Refuse a file name the system cannot even look up (too long, a loop of links): one line
    naming ``what``, instead of the OSError of the first look-up; a missing file is the reader's
    to report."""
    too_long = next((part for part in Path(path).parts if len(part.encode()) > NAME_MAX), None)
    if too_long is not None:
        raise InputError(f"{what}: a name in the path is {len(too_long.encode())} bytes long; at most {NAME_MAX}")
    try:
        os.stat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise InputError(f"{what} {path}: {exc.strerror or exc}") from None


def check_output_directory(path: str, marker: str, force: bool) -> bool:
    """Refuse (exit 2), before any work, an ``--output DIR`` the command cannot write into: a
    missing parent, a file in the way, or (without ``force``) a directory that already holds
    what the command writes (``marker``: its ``report.md``, ``manifest.json``). True when the
    directory is still to be created (by :func:`output_directory`)."""
    if not str(path).strip():
        raise InputError("--output: empty path")
    readable(path, "--output")
    d = Path(path)
    try:
        if d.exists() or d.is_symlink():
            if not d.is_dir():
                raise InputError(f"--output {d}: not a directory (a file is in the way)")
            if not os.access(d, os.W_OK | os.X_OK):
                raise InputError(f"--output {d}: the directory is not writable")
            if (d / marker).exists() and not force:
                raise InputError(f"--output {d}: already holds {marker}; give --force to replace its files, "
                                 "or another directory")
            return False
        parent = d.parent
        if not parent.is_dir():
            raise InputError(f"--output {d}: no such directory {parent} to create it in")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise InputError(f"--output {d}: cannot create it: the directory {parent} is not writable")
    except OSError as exc:
        raise InputError(f"--output {d}: {exc.strerror or exc}") from None
    return True


@contextlib.contextmanager
def output_directory(path: str, create: bool) -> Iterator[Path]:
    """The output directory, created first when ``create``; removed again, with what was written
    into it, if the work inside fails or is interrupted (a failure leaves no directory behind)."""
    d = Path(path)
    if create:
        try:
            d.mkdir()
        except OSError as exc:
            raise InputError(f"--output {d}: cannot create the directory ({exc.strerror or exc})") from None
    try:
        yield d
    except BaseException:
        if create:
            shutil.rmtree(d, ignore_errors=True)
        raise
