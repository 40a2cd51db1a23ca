"""README.md's "Python API" section is runnable: every ```python block, in order, in one namespace.

The blocks run in a fresh interpreter (a subprocess), as a user would run them: the lazy
exports of ``hsv_casadi`` depend on what was imported before, and the rest of the test session
imports the submodules directly. A failing block is reported with its number and first line.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SECTION = "## Python API"

_RUNNER = """
import json, sys, traceback
blocks = json.loads(sys.stdin.read())
namespace = {"__name__": "__readme__"}
for i, block in enumerate(blocks, 1):
    try:
        exec(compile(block, f"README.md, Python API block {i}", "exec"), namespace)
    except BaseException:
        print(f"block {i} failed: {block.strip().splitlines()[0]!r}", file=sys.stderr)
        traceback.print_exc()
        sys.exit(1)
print(f"ran {len(blocks)} blocks")
"""


def api_blocks(text: str, section_title: str = SECTION) -> list[str]:
    """The ```python blocks between a level-2 heading and the next one."""
    start = text.index(section_title)
    end = text.find("\n## ", start + len(section_title))
    section = text[start:] if end < 0 else text[start:end]
    return re.findall(r"^```python\n(.*?)^```", section, flags=re.S | re.M)


def test_api_section_uses_only_the_public_names():
    blocks = api_blocks((ROOT / "README.md").read_text())
    assert blocks, "README.md has no ```python block in its Python API section"
    code = "\n".join(blocks)
    assert "import hsv_casadi as hsv" in code
    assert not re.search(r"from hsv_casadi|import hsv_casadi\.", code), "only `hsv.name` may be used"





@pytest.mark.parametrize("section", [SECTION, "## MPC"])
def test_readme_sections_run(section):
    """The Python API section, and the MPC section's closed loop, run as printed."""
    blocks = api_blocks((ROOT / "README.md").read_text(), section)
    assert blocks, f"README.md has no ```python block in its {section!r} section"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    result = subprocess.run([sys.executable, "-c", _RUNNER], input=json.dumps(blocks), cwd=ROOT, env=env,
                            capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stderr[-4000:]
    assert f"ran {len(blocks)} blocks" in result.stdout


def test_the_readme_layout_lists_every_module():
    """The README's Layout block names every package and module of hsv_casadi."""
    import re

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = text.split("## Layout", 1)[1].split("```", 2)[1]
    words = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*/?", block))
    package = ROOT / "hsv_casadi"
    missing = []
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package)
        for part in rel.parts[:-1]:
            if f"{part}/" not in words:
                missing.append(f"{part}/")
        if path.stem not in ("__init__", "__main__") and path.stem not in words:
            missing.append(str(rel))
    assert not missing, f"README.md's Layout does not list: {sorted(set(missing))}"
