"""ruff is part of the test command: a lint finding fails the suite."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_is_clean():
    ruff = shutil.which("ruff")
    if ruff is None:
        pytest.fail("ruff is not installed: it is part of the [test] extra")
    result = subprocess.run([ruff, "check", "hsv_casadi", "tests", "benchmarks", "examples"], cwd=ROOT,
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_is_clean():
    """``mypy hsv_casadi`` (settings in pyproject.toml: every def annotated) finds nothing."""
    pytest.importorskip("mypy")  # part of the [test] extra
    result = subprocess.run([sys.executable, "-m", "mypy", "hsv_casadi"], cwd=ROOT,
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stdout + result.stderr


def test_package_does_not_read_shared_folder():
    """The project is self-contained: nothing in it reads a folder outside the repository
    (the steering folder beside the clone), and citations point at docs/."""
    for path in [*ROOT.joinpath("hsv_casadi").rglob("*.py"), *ROOT.joinpath("tests").rglob("*.py")]:
        if path.name == "test_style.py":
            continue
        text = path.read_text()
        assert "shared/" not in text, path
        assert "CONVENTIONS" + ".md" not in text, path
    assert sys.version_info >= (3, 11)
