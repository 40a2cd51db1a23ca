"""A schedule's Function for use outside Python: ``.casadi``, generated C or a ``.mat`` table.

:func:`export_schedule` writes one set of files into an existing directory, each atomically (a
staging directory inside the target, then one rename per file; a failure leaves nothing), with
``manifest.json`` (the variables and their units, the grid, the method, the outputs and their
sizes, the margins' names, the case and the versions), as the model's export does (docs/mpc.md):

* ``casadi``: ``schedule.casadi`` (``Function.save``; ``casadi.Function.load`` reads it without
  hsv_casadi);
* ``c``: ``hsv_schedule.c`` and ``hsv_schedule.h`` from CasADi's code generator and a
  ``Makefile`` building ``libhsv_schedule.so`` (``casadi.external("schedule", ...)`` loads it);
* ``mat``: ``schedule.mat``: the grid, the mask and the node tables x, u, A, B and margins
  (shape n1 x n2 x ...), to interpolate in another tool.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from scipy.io import savemat

from hsv_casadi.errors import InputError
from hsv_casadi.model.vehicle import CONTROL_UNITS, CONTROLS, STATE_UNITS, STATES
from hsv_casadi.mpc.export import makefile
from hsv_casadi.output.report import jsonable
from hsv_casadi.schedule import table as tables
from hsv_casadi.version import __version__

if TYPE_CHECKING:
    from hsv_casadi.schedule.result import Schedule

FORMATS = ("casadi", "c", "mat")
C_NAME = "hsv_schedule"


def _manifest(sched: Schedule, fmt: str, files: list[str]) -> dict[str, Any]:
    fn = sched.function
    return {
        "format": fmt, "files": files,
        "casadi_version": ca.CasadiMeta.version(), "hsv_casadi_version": __version__,
        "case": str(sched.data.attrs.get("case", "")), "case_hash": str(sched.data.attrs.get("case_hash", "")),
        "variables": list(sched.variables), "variable_units": list(sched.units()),
        "grid": {name: list(map(float, nodes)) for name, nodes in zip(sched.variables, sched.grid, strict=True)},
        "method": sched.method,
        "states": list(STATES), "state_units": list(STATE_UNITS),
        "controls": list(CONTROLS), "control_units": list(CONTROL_UNITS),
        "margins": list(sched.margin_names),
        "function": {"name": fn.name(),
                     "inputs": [{"name": fn.name_in(i), "size": list(fn.size_in(i))} for i in range(fn.n_in())],
                     "outputs": [{"name": fn.name_out(i), "size": list(fn.size_out(i))} for i in range(fn.n_out())]},
        "valid": "1 inside the grid where every node of the cell trimmed, else 0",
    }


def _write_casadi(tmp: Path, sched: Schedule) -> list[str]:
    sched.function.save(str(tmp / "schedule.casadi"))
    return ["schedule.casadi"]


def _write_c(tmp: Path, sched: Schedule) -> list[str]:
    gen = ca.CodeGenerator(f"{C_NAME}.c", {"with_header": True, "mex": False})
    gen.add(sched.function)
    gen.generate(str(tmp) + os.sep)
    (tmp / "Makefile").write_text(makefile(C_NAME, "a schedule exported as C"))
    return [f"{C_NAME}.c", f"{C_NAME}.h", "Makefile"]


def _write_mat(tmp: Path, sched: Schedule) -> list[str]:
    t = tables.from_dataset(sched.data, sched.variables[1])
    nan = ~t.mask
    data: dict[str, Any] = {}
    for name, values in (("x", t.x), ("u", t.u), ("A", t.A), ("B", t.B), ("margins", t.margins)):
        values = np.array(values, dtype=float)
        values[nan] = np.nan  # an untrimmed node has no numbers in the file
        data[name] = values
    data.update({sched.variables[0]: np.asarray(sched.grid[0]), sched.variables[1]: np.asarray(sched.grid[1]),
                 "mask": sched.mask.astype(np.uint8), "variables": np.array(sched.variables, dtype=object),
                 "state_names": np.array(STATES, dtype=object), "input_names": np.array(CONTROLS, dtype=object),
                 "margin_names": np.array(sched.margin_names, dtype=object), "method": sched.method})
    savemat(tmp / "schedule.mat", data)
    return ["schedule.mat"]


_WRITERS: dict[str, Callable[[Path, Schedule], list[str]]] = {"casadi": _write_casadi, "c": _write_c,
                                                               "mat": _write_mat}


def export_schedule(sched: Schedule, directory: str | os.PathLike[str], fmt: str = "casadi") -> list[Path]:
    """Write the ``fmt`` files of ``sched`` into the existing ``directory``; the paths written."""
    if fmt not in FORMATS:
        raise InputError(f"format {fmt!r}: use one of {', '.join(FORMATS)}", argument="fmt")
    target = Path(directory)
    if not target.is_dir():
        raise InputError(f"{target}: no such directory (create it first)", argument="directory")
    try:
        staging = tempfile.TemporaryDirectory(dir=target, prefix=".hsv_schedule_")
    except OSError as exc:
        raise InputError(f"directory {target}: cannot write in it ({exc.strerror or exc})",
                         argument="directory") from None
    with staging as name:
        tmp = Path(name)
        try:
            files = _WRITERS[fmt](tmp, sched)
            (tmp / "manifest.json").write_text(json.dumps(jsonable(_manifest(sched, fmt, files)), indent=2) + "\n")
            files.append("manifest.json")
            for f in files:
                os.replace(tmp / f, target / f)
        except OSError as exc:
            raise InputError(f"{target}: cannot write ({exc.strerror or exc})", argument="directory") from exc
    return [target / f for f in files]


__all__ = ["C_NAME", "FORMATS", "export_schedule"]
