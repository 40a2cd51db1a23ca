"""Start-up: the command line answers ``--help`` and argument errors, and ``import hsv_casadi``
returns, without loading numpy, scipy or CasADi (docs/conventions.md, "Start-up"); what is loaded
later is loaded when a name or a command is used. Timings are in benchmarks/bench_model.py.
"""

from __future__ import annotations

import argparse
import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

import hsv_casadi
from hsv_casadi import cli

HEAVY = ("numpy", "scipy", "casadi")
ROOT = Path(hsv_casadi.__file__)


def _loaded(code: str) -> dict:
    """Run ``code`` in a new interpreter; it prints a JSON object, which is returned with the
    heavy modules loaded by the end under the key "heavy"."""
    script = (f"import json, sys\n{code}\n"
              f"out['heavy'] = [m for m in {HEAVY!r} if m in sys.modules]\nprint(json.dumps(out))")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=120)
    return json.loads(run.stdout.strip().splitlines()[-1])


def test_help_and_argument_errors_load_nothing_numerical():
    out = _loaded("import contextlib, io\nfrom hsv_casadi.cli import main\nout = {'codes': []}\n"
                  "for argv in (['--help'], ['trim', '--help'], ['simulate', '--help'], ['trim', '--bogus'],\n"
                  "             ['simulate', '--controller', 'pid'], ['sweep', '--mach'], ['nonsense']):\n"
                  "    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
                  "        out['codes'].append(main(argv))")
    assert out["codes"] == [0, 0, 0, 2, 2, 2, 2]
    assert out["heavy"] == [], f"--help or an argument error imported {out['heavy']}"


def test_a_command_that_runs_loads_what_it_needs():
    out = _loaded("import contextlib, io\nfrom hsv_casadi.cli import main\n"
                  "with contextlib.redirect_stdout(io.StringIO()):\n"
                  "    out = {'code': main(['cache', '--info', '--format', 'json'])}")
    assert out["code"] == 0 and "casadi" in out["heavy"]


def test_derivatives_at_the_case_point_starts_without_scipy():
    """Table 5 needs the model and its Jacobian, not the analysis package: ``derivatives`` imports
    neither scipy nor hsv_casadi.analysis (0.9 s of a start without a bytecode cache); ``modes``
    does."""
    code = ("import contextlib, io\nfrom hsv_casadi.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    out = {{'code': main([{argv}])}}\n"
            "out['analysis'] = 'hsv_casadi.analysis' in sys.modules")
    table5 = _loaded(code.format(argv="'derivatives', '--format', 'json'"))
    assert table5["code"] == 0 and table5["heavy"] == ["numpy", "casadi"] and not table5["analysis"], table5
    modes = _loaded(code.format(argv="'modes', '--format', 'json'"))
    assert modes["code"] == 0 and "scipy" in modes["heavy"] and modes["analysis"]


def test_import_hsv_casadi_is_lazy():
    out = _loaded("import hsv_casadi\nout = {'before': [m for m in ('numpy', 'scipy', 'casadi') if m in sys.modules]}\n"
                  "hsv_casadi.build_model\nout['version'] = hsv_casadi.__version__")
    assert out["before"] == [], f"import hsv_casadi imported {out['before']}"
    assert "casadi" in out["heavy"] and out["version"] == hsv_casadi.__version__


def test_every_public_name_resolves():
    for name in hsv_casadi.__all__:
        value = getattr(hsv_casadi, name)
        assert value is not None, name
    assert set(hsv_casadi.__all__) <= set(dir(hsv_casadi))
    from hsv_casadi import TrimPoint, trim  # the from-import form goes through the same lookup

    assert trim.__module__.startswith("hsv_casadi.trim") and TrimPoint.__name__ == "TrimPoint"
    with pytest.raises(AttributeError, match="no attribute 'trimm'"):
        hsv_casadi.trimm  # noqa: B018


def test_lazy_names_agree_with_the_type_checking_imports_and_all():
    """One name, one module: the lazy table, the imports type checkers read and ``__all__`` list
    the same names (a name added to one and not the others would fail at run or check time)."""
    tree = ast.parse(ROOT.read_text(encoding="utf-8"))
    block = next(n for n in tree.body if isinstance(n, ast.If) and "TYPE_CHECKING" in ast.unparse(n.test))
    typed = {node.module: tuple(a.name for a in node.names) for node in block.body
             if isinstance(node, ast.ImportFrom)}
    assert typed == hsv_casadi._EXPORTS
    names = [n for group in typed.values() for n in group]
    assert len(names) == len(set(names))
    assert sorted(hsv_casadi.__all__) == sorted([*names, "__version__"])


def test_every_command_names_a_handler_that_exists():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert len(sub.choices) >= 12
    for command, subparser in sub.choices.items():
        name = subparser.get_default("handler")
        assert isinstance(name, str) and ":" in name, command
        assert callable(cli.handler(name)), (command, name)


def test_the_parser_is_built_once_and_one_command_leaves_nothing_for_the_next(cli):
    """``main`` parses with one parser per process; an option given twice in one command is
    refused, and the same option given once in the next is taken."""
    assert hsv_casadi.cli._parser() is hsv_casadi.cli._parser()
    twice = cli("trim", "--mach", "8", "--mach", "9", "--altitude", "85kft")
    assert twice.code == 2 and "given twice" in twice.err
    once = cli("trim", "--mach", "8", "--altitude", "85kft", "--format", "json")
    assert once.code == 0 and json.loads(once.out)["status"] == "converged"


def test_long_commands_say_what_they_compile_and_others_hold_it_back(cli, tmp_path, monkeypatch):
    """A sweep (or schedule, montecarlo) says on stderr which generated C it compiles and where it
    is cached, terminal or not; a short command off a terminal keeps stderr for its one line."""
    import casadi as ca

    import hsv_casadi.cli.sweep as cli_sweep
    import hsv_casadi.cli.trim as cli_trim
    from hsv_casadi import codegen
    from hsv_casadi.output import Report

    if codegen.find_compiler() is None:
        pytest.skip("no C compiler")
    monkeypatch.setenv("HSV_CASADI_CACHE", str(tmp_path / "cache"))
    x = ca.SX.sym("x")

    def compiling(name):
        def handler(args):
            codegen.compiled(ca.Function(name, [x], [ca.cos(x) + len(name)]))
            return Report("done", {}), 0
        return handler

    monkeypatch.setattr(cli_sweep, "cmd_sweep", compiling("swept"))
    run = cli("sweep", "--mach", "8", "--altitude", "85kft", "--output", str(tmp_path / "s.nc"))
    assert run.code == 0 and "compiling generated C for swept" in run.err and str(tmp_path / "cache") in run.err
    monkeypatch.setattr(cli_trim, "cmd_trim", compiling("trimmed"))
    run = cli("trim", "--mach", "8", "--altitude", "85kft")
    assert run.code == 0 and run.err == ""
