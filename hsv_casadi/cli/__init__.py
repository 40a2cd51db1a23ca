"""Command-line interface: a thin layer over the public API.

It parses, calls what a user would import, prints, and returns exit codes
(docs/conventions.md): 0 success, 1 the computation has no answer (with the reason),
2 bad input (one-line message). Never a traceback for either; a computation with no
answer writes no file; Ctrl-C prints one line. What CasADi or IPOPT print or warn (on
stdout or stderr) while the command runs is held back (it is not the user's output).
Every message is one line (a line break in a value is shown escaped), and an input error's
arguments are spelled as flags (:func:`hsv_casadi.cli.options.cli_message`). The ``--output``
file is written before stdout: a stdout that cannot be written (a full device) exits 1 with
one line giving the reason and what was written.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import importlib
import io
import os
import re
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from collections.abc import Set as AbstractSet
from pathlib import Path
from typing import Any

from hsv_casadi.cli.arguments import PROG, build_parser, one_line
from hsv_casadi.errors import ExecutionError, InputError, Interrupted, PhysicsError

__all__ = ["PROG", "build_parser", "main", "one_line"]


def _value_options(parser: argparse.ArgumentParser) -> set[str]:
    """Every option string, in any subcommand, that takes a value."""
    out: set[str] = set()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub in action.choices.values():
                out |= _value_options(sub)
        elif action.option_strings and action.nargs != 0:
            out.update(action.option_strings)
    return out


@functools.cache
def _parser() -> tuple[argparse.ArgumentParser, frozenset[str]]:
    """The parser and its options that take a value, built once per process: parsing does not
    change an argparse parser, and building this one (some 250 arguments) takes about 6 ms, which
    a program calling :func:`main` many times would otherwise pay on every call."""
    parser = build_parser()
    return parser, frozenset(_value_options(parser))


def _join_negative_values(argv: Sequence[str], options: AbstractSet[str]) -> list[str]:
    """``--alpha -1deg`` -> ``--alpha=-1deg``: argparse takes '-1deg' for an option otherwise."""
    out: list[str] = []
    args = list(argv)
    i = 0
    while i < len(args):
        token = args[i]
        if token in options and i + 1 < len(args) and re.match(r"^-\.?\d", args[i + 1]):
            out.append(f"{token}={args[i + 1]}")
            i += 2
            continue
        out.append(token)
        i += 1
    return out


#: Exceptions that mean bad input (exit code 2): every error of hsv_casadi.errors' InputError tree;
#: anything else is a bug and is not disguised.
INPUT_ERRORS = (InputError,)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0, 1 no answer, 2 bad input, 130 interrupted)."""
    try:
        code = _main(argv)
    except KeyboardInterrupt:
        _say(f"{PROG}: interrupted")
        code = 130
    if code == 130 and argv is None:  # the command line itself, not a caller in the same process
        _ignore_further_interrupts()
    return code


def _ignore_further_interrupts() -> None:
    """After an interrupt has been answered (the partial file written, the line said): a further
    Ctrl-C while the interpreter shuts down (a second or more of it with CasADi and a pool) would
    end the process by the signal instead of with exit code 130. Main thread only."""
    if threading.current_thread() is threading.main_thread():
        with contextlib.suppress(ValueError, OSError):
            signal.signal(signal.SIGINT, signal.SIG_IGN)


#: Commands that report progress on stderr, terminal or not (and so say what they compile).
LONG_COMMANDS = ("sweep", "schedule", "montecarlo")


def _is_terminal(stream: object) -> bool:
    try:
        return bool(stream.isatty())  # type: ignore[attr-defined]
    except (AttributeError, ValueError, OSError):
        return False


def _say(line: str) -> None:
    print(one_line(line), file=sys.stderr)


def _quiet_stdout() -> None:
    """After a failed write to stdout: point its descriptor at /dev/null, so that the flush at
    exit cannot print a second error."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # not a file (captured output)
        return
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, fd)
    os.close(null)


def _written(args: argparse.Namespace) -> str | None:
    """The file or directory a successful command has written, if any."""
    for name in ("output", "sweep_output", "montecarlo_output", "plot_output", "directory"):
        value = getattr(args, name, None)
        if value is not None:
            return str(value)
    return None


def _main(argv: Sequence[str] | None) -> int:
    parser, options = _parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = parser.parse_args(_join_negative_values(argv, options))
    except SystemExit as exc:
        return int(exc.code or 0)
    except OSError as exc:  # --help or --version on a stdout that takes nothing (a full device)
        _quiet_stdout()
        _say(f"{PROG}: cannot write to stdout ({exc.strerror or exc})")
        return 1
    prefix = f"{PROG} {args.command}"
    held_back = io.StringIO()
    try:
        writes_directory = getattr(args, "output_is_directory", False)  # export writes its own files
        if args.output is not None and not writes_directory:
            check_output_path(args.output)  # refused before any work
        # CasADi prints and warns through Python's sys.stdout and sys.stderr: neither is shown
        args.user_stderr = sys.stderr  # for progress a long command shows; everything else is held back
        run = handler(args.handler)  # imports what the command needs
        from hsv_casadi.codegen import notices_to

        # what is being compiled (once; where it is cached): said on a terminal, and always by the
        # long commands, whose progress lines go to stderr anyway
        talk = args.command in LONG_COMMANDS or _is_terminal(sys.stderr)
        with contextlib.redirect_stdout(held_back), contextlib.redirect_stderr(held_back), \
                notices_to(args.user_stderr if talk else held_back):
            report, code = run(args)
        text = report.render("table" if writes_directory else args.format)
        if args.output is not None and code == 0 and not writes_directory:
            report.write(args.output, what="--output")  # atomic; the result is kept if stdout fails below
        try:
            sys.stdout.write(text.rstrip("\n") + "\n")
            sys.stdout.flush()
        except OSError as exc:
            _quiet_stdout()
            reason = f"cannot write to stdout ({exc.strerror or exc})"
            if code and report.error:
                _say(f"{prefix}: no answer: {report.error}; and {reason}")
                return code
            written = _written(args) if code == 0 else None
            _say(f"{prefix}: {reason}" + (f"; the result was written to {written}" if written else ""))
            return 1
        if code and report.error:
            _say(f"{prefix}: no answer: {report.error}")
        return code
    except PhysicsError as exc:
        _say(f"{prefix}: no answer: {exc}")
        return 1
    except ExecutionError as exc:
        _say(f"{prefix}: {exc}")
        return 1
    except INPUT_ERRORS as exc:
        from hsv_casadi.cli.options import cli_message

        _say(f"{prefix}: error: {cli_message(exc)}")
        return 2
    except KeyboardInterrupt as exc:
        _say(f"{prefix}: {exc}" if isinstance(exc, Interrupted) else f"{prefix}: interrupted")
        return 130


def handler(name: str) -> Callable[[argparse.Namespace], tuple[Any, int]]:
    """A command's handler from its ``"module:function"`` name (:mod:`hsv_casadi.cli.arguments`):
    its module, and what it needs (numpy, CasADi, the model), imported now that the command runs."""
    module, _, function = name.partition(":")
    return getattr(importlib.import_module(f"hsv_casadi.cli.{module}"), function)


def check_output_path(path: str) -> None:
    """Refuse an --output path that cannot be written, before the computation (exit 2)."""
    from hsv_casadi.output.atomic import check_target
    from hsv_casadi.output.report import SUFFIXES

    p = check_target(path, what="--output")
    if p.suffix.lower() not in SUFFIXES:
        raise InputError(f"--output {p}: unknown suffix {Path(path).suffix!r}; use one of {', '.join(SUFFIXES)}")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
