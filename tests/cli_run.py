"""Running the CLI in-process for the tests: exit code, stdout and stderr."""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass

from hsv_casadi.cli import main


@dataclass(frozen=True)
class Run:
    code: int
    out: str
    err: str


def invoke(*argv: str) -> Run:
    """``main(argv)`` with stdout/stderr captured (usable in module-scoped fixtures)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return Run(code, out.getvalue(), err.getvalue())
