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


def mat_strings(array) -> list[str]:
    """A list of strings from a loaded .mat cellstr (object array of char arrays) or char matrix."""
    import numpy as np

    out = []
    for item in np.asarray(array, dtype=object).ravel():
        if isinstance(item, np.ndarray):
            item = item.ravel()[0] if item.size else ""
        out.append(str(item).strip())
    return out
