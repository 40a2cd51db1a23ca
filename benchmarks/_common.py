"""Shared helpers of the benchmarks: repeated timing, tables, JSON, machine description.

Timings follow benchmarks/README.md: a warm-up call first, then ``repeat`` samples taken
with ``time.perf_counter``; a sample is the mean of ``number`` back-to-back calls (``number``
> 1 only for operations of a few microseconds, whose single-call timings are dominated by the
clock). Medians and minima are reported; nothing is asserted.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi
import numpy
import scipy


@dataclass(frozen=True)
class Timing:
    """Per-call times of one measured operation [s]."""

    name: str
    samples: tuple[float, ...]  #: per-call time of each sample [s]
    number: int  #: calls per sample

    @property
    def median(self) -> float:
        return statistics.median(self.samples)

    @property
    def min(self) -> float:
        return min(self.samples)

    def as_json(self) -> dict[str, Any]:
        return {"name": self.name, "median_ms": 1e3 * self.median, "min_ms": 1e3 * self.min,
                "repeat": len(self.samples), "number": self.number}


def measure(name: str, fn: Callable[[], object], *, repeat: int, number: int = 1, warmup: int = 1) -> Timing:
    """Time ``fn()``: ``warmup`` untimed calls, then ``repeat`` samples of ``number`` calls each."""
    for _ in range(warmup):
        fn()
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        samples.append((time.perf_counter() - t0) / number)
    return Timing(name, tuple(samples), number)


def ratio(a: Timing, b: Timing) -> dict[str, float]:
    """a / b of the medians and of the minima (dimensionless)."""
    return {"median": a.median / b.median, "min": a.min / b.min}


def fmt_time(seconds: float) -> str:
    """A time with a unit chosen for it: us, ms or s."""
    if seconds < 1e-3:
        return f"{seconds * 1e6:.1f} us"
    if seconds < 1.0:
        return f"{seconds * 1e3:.3f} ms"
    return f"{seconds:.3f} s"


def print_table(title: str, header: Sequence[str], rows: Sequence[Sequence[object]]) -> None:
    """A plain-text table: the first column left-aligned, the others right-aligned."""
    cells = [[str(c) for c in header]] + [[_cell(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]

    def line(r: Sequence[str]) -> str:
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths, strict=True)))

    print(f"\n{title}")
    print(line(cells[0]))
    print("  ".join("-" * w for w in widths))
    for r in cells[1:]:
        print(line(r))


def _cell(value: object) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def machine() -> dict[str, Any]:
    """Where and when the figures were taken (the machine is shared: load average included)."""
    info: dict[str, Any] = {
        "date_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu_count": os.cpu_count(),
        "casadi": casadi.__version__,
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
    }
    try:
        import control

        info["control"] = control.__version__
    except ImportError:  # the control extra is optional; bench_trim needs it, bench_model does not
        info["control"] = None
    if hasattr(os, "getloadavg"):
        info["load_average_1min"] = os.getloadavg()[0]
    return info


def parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--output", metavar="PATH", default=None, help="also write the results as JSON (.json)")
    p.add_argument("--repeat", type=int, default=None,
                   help="samples per timing (default: per benchmark, chosen to finish in well under 60 s)")
    return p


def check_output(path: str | os.PathLike[str] | None) -> None:
    """Refuse an --output the benchmarks cannot write, before anything is measured (exit code 2)."""
    if path is not None and Path(path).suffix != ".json":
        print(f"--output {path}: only .json is written by the benchmarks", file=sys.stderr)
        sys.exit(2)


def write_json(path: str | os.PathLike[str], data: dict[str, Any]) -> None:
    check_output(path)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, default=_jsonable) + "\n")


def _jsonable(value: object) -> object:
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")


def bench_main(doc: str, run, argv: list[str] | None = None) -> int:
    """The command line of a benchmark script: ``--repeat N``, ``--output results.json``."""
    args = parser(doc.splitlines()[0]).parse_args(argv)
    check_output(args.output)
    results = run(args.repeat)
    if args.output:
        write_json(args.output, results)
    return 0
