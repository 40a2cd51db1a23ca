"""Running the CLI in-process for the tests: exit code, stdout and stderr."""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass

import numpy as np

from hsv_casadi.cli import main
from hsv_casadi.sweep import runner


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


def interrupt_sweep_after(monkeypatch, chunks: int) -> None:
    """Ctrl-C in the sweep once ``chunks`` chunks have come back: KeyboardInterrupt where the
    runner asks for the next one."""
    real = runner.iterate_chunks

    def interrupted(*args, **kwargs):
        for n, item in enumerate(real(*args, **kwargs)):
            if n == chunks:
                raise KeyboardInterrupt
            yield item

    monkeypatch.setattr(runner, "iterate_chunks", interrupted)


def mat_strings(array) -> list[str]:
    """A list of strings from a loaded .mat cellstr (object array of char arrays) or char matrix."""
    out = []
    for item in np.asarray(array, dtype=object).ravel():
        if isinstance(item, np.ndarray):
            item = item.ravel()[0] if item.size else ""
        out.append(str(item).strip())
    return out


def assert_one_line_failure(run: Run, code: int, *words: str) -> str:
    """Exit ``code``, nothing on stdout, exactly one stderr line containing every word."""
    assert "Traceback" not in run.err, run.err
    assert run.code == code, (run.code, run.err)
    assert run.out == "", run.out[:300]
    lines = run.err.splitlines()
    assert len(lines) == 1, run.err
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]
