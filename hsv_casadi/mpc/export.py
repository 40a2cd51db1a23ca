"""Export the model for MPC code outside Python: serialized Functions, C, acados inputs, A/B.

:func:`export` writes one of four sets of files into an existing directory, every file
atomically (a temporary directory inside the target, then one rename per file; a failure
leaves nothing behind, docs/conventions.md §8), each set with ``manifest.json`` recording
the CasADi and hsv_casadi versions, the case's name and hash, dt, the trim point and, for
every Function, its inputs and outputs with sizes and units:

* ``casadi``: ``<name>.casadi`` files (``Function.save``) of ``f``, the RK4 step ``F`` and
  its Jacobians ``F_jac``, ``f_jac`` (A, B, xdot), the outputs ``y`` and ``constraints``; they
  load with plain CasADi, ``casadi.Function.load("F.casadi")``, without hsv_casadi;
* ``c``: ``hsv_model.c`` and ``hsv_model.h`` from CasADi's code generator with the same
  Functions, and a ``Makefile`` building ``libhsv_model.so`` (``make``; load it with
  ``casadi.external("F", "./libhsv_model.so")`` or through the header from C);
* ``acados``: ``f_expl.casadi`` (x, u, p -> xdot), ``f_impl.casadi``
  (xdot, x, u, p -> xdot - f) and ``con_h.casadi`` (x, u, p -> margins), which an
  ``AcadosModel`` takes as ``f_expl_expr = f_expl(x, u, p)`` etc. after loading, and
  ``acados.json`` with the names, units and bounds (``lh = 0`` for the margins);
* ``mat``: ``linear_model.mat`` and ``linear_model.json``: A, B (continuous, exact
  Jacobian) and A_d, B_d (zero-order hold over dt) at the trim, with state and control names
  and units and the operating point.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import casadi as ca
import numpy as np
from scipy.io import savemat

from hsv_casadi.errors import InputError
from hsv_casadi.linearize import jacobian_function, linearize
from hsv_casadi.model.vehicle import CONTROL_UNITS, CONTROLS, STATE_UNITS, STATES, VehicleModel
from hsv_casadi.mpc.discretize import check_sample_time, discretize, discretize_linear
from hsv_casadi.mpc.forms import acados_model
from hsv_casadi.mpc.outputs import OUTPUT_UNITS, output_function, output_names
from hsv_casadi.output.report import jsonable
from hsv_casadi.parameters import case_hash
from hsv_casadi.trim.result import TrimPoint
from hsv_casadi.version import __version__

Format = Literal["casadi", "c", "acados", "mat"]
FORMATS = ("casadi", "c", "acados", "mat")
#: outputs of the exported y(x, u, p), in order
Y_OUTPUTS = ("alpha", "q", "load_factor", "thrust", "dynamic_pressure", "mach", "margins")
C_NAME = "hsv_model"


@dataclass(frozen=True)
class Exported:
    """What :func:`export` wrote."""

    directory: Path
    files: tuple[str, ...]
    manifest: dict[str, Any]


def model_functions(model: VehicleModel, dt: float, substeps: int = 1) -> dict[str, ca.Function]:
    """The Functions every export carries: f, F, F_jac, f_jac, y, constraints."""
    disc = discretize(model, dt, substeps=substeps)
    return {"f": model.f, "F": disc.F, "F_jac": disc.F_jac, "f_jac": jacobian_function(model),
            "y": output_function(model, Y_OUTPUTS), "constraints": model.constraints}


def _signature(fn: ca.Function) -> dict[str, Any]:
    return {"inputs": [{"name": fn.name_in(i), "size": list(fn.size_in(i))} for i in range(fn.n_in())],
            "outputs": [{"name": fn.name_out(i), "size": list(fn.size_out(i))} for i in range(fn.n_out())]}


def _manifest(model: VehicleModel, point: TrimPoint, dt: float, fmt: str, fns: dict[str, ca.Function],
              substeps: int) -> dict[str, Any]:
    return {
        "format": fmt,
        "casadi_version": ca.CasadiMeta.version(),
        "hsv_casadi_version": __version__,
        "case": model.vehicle.name,
        "case_hash": case_hash(model.vehicle),
        "freestream_mode": model.freestream_mode.value,
        "dt_s": dt,
        "rk4_substeps": substeps,
        "states": list(STATES), "state_units": list(STATE_UNITS),
        "controls": list(CONTROLS), "control_units": list(CONTROL_UNITS),
        "parameters": list(model.p_names),
        "constraints": list(model.constraint_names), "constraint_units": list(model.constraint_units),
        "y_rows": list(output_names(model, Y_OUTPUTS)),
        "y_units": [u for _, u in _y_units(model)],
        "operating_point": {"x": point.x.tolist(), "u": point.u.tolist(), "p": point.p.tolist(),
                            "mach": point.mach, "altitude_ft": float(point.x[0])},
        "bounds": {k: list(v) for k, v in model.bounds.items()},
        "functions": {name: _signature(fn) for name, fn in fns.items()},
    }


def _y_units(model: VehicleModel) -> list[tuple[str, str]]:
    rows: list[tuple[str, str]] = []
    for n in Y_OUTPUTS:
        if n == "margins":
            rows.extend(zip(model.constraint_names, model.constraint_units, strict=True))
        else:
            rows.append((n, OUTPUT_UNITS[n]))
    return rows


def _write_casadi(tmp: Path, fns: dict[str, ca.Function]) -> list[str]:
    names = []
    for name, fn in fns.items():
        fn.save(str(tmp / f"{name}.casadi"))
        names.append(f"{name}.casadi")
    return names


MAKEFILE = """# Builds lib{name}.so from the CasADi-generated {name}.c ({what}).
CC ?= gcc
CFLAGS ?= -O2 -fPIC -fno-math-errno

lib{name}.so: {name}.c {name}.h
\t$(CC) $(CFLAGS) -shared {name}.c -o $@ -lm

clean:
\trm -f lib{name}.so

.PHONY: clean
"""


def makefile(name: str, what: str) -> str:
    """The Makefile beside exported C: builds ``lib<name>.so`` from ``<name>.c``; ``what`` says
    in its first line where the C came from."""
    return MAKEFILE.format(name=name, what=what)


def _write_c(tmp: Path, fns: dict[str, ca.Function]) -> list[str]:
    gen = ca.CodeGenerator(f"{C_NAME}.c", {"with_header": True, "mex": False})
    for fn in fns.values():
        gen.add(fn)
    gen.generate(str(tmp) + os.sep)
    (tmp / "Makefile").write_text(makefile(C_NAME, "the model and its discrete steps exported as C"))
    return [f"{C_NAME}.c", f"{C_NAME}.h", "Makefile"]


def _write_acados(tmp: Path, model: VehicleModel, point: TrimPoint) -> tuple[list[str], dict[str, ca.Function]]:
    a = acados_model(model)
    fns = {
        "f_expl": ca.Function("f_expl", [a.x, a.u, a.p], [a.f_expl_expr], ["x", "u", "p"], ["f_expl"]),
        "f_impl": ca.Function("f_impl", [a.xdot, a.x, a.u, a.p], [a.f_impl_expr], ["xdot", "x", "u", "p"],
                              ["f_impl"]),
        "con_h": ca.Function("con_h", [a.x, a.u, a.p], [a.con_h_expr], ["x", "u", "p"], ["con_h"]),
    }
    names = _write_casadi(tmp, fns)
    info = {
        "name": a.name, "x": list(a.state_names), "x_units": list(a.state_units), "u": list(a.input_names),
        "u_units": list(a.input_units), "p": list(a.p_names),
        "parameter_values": np.asarray(point.p, dtype=float).tolist(),  # ocp.parameter_values: the trim's p
        "con_h": list(a.constraint_names),
        "con_h_units": list(model.constraint_units), "lh": [0.0] * len(a.constraint_names),
        "lbu": [model.bounds[n][0] for n in CONTROLS], "ubu": [model.bounds[n][1] for n in CONTROLS],
        "usage": "f = casadi.Function.load('f_expl.casadi'); model.f_expl_expr = f(model.x, model.u, model.p)",
    }
    (tmp / "acados.json").write_text(json.dumps(_finite(info), indent=2) + "\n")
    return [*names, "acados.json"], fns


def linear_export(model: VehicleModel, point: TrimPoint, dt: float) -> dict[str, Any]:
    """A, B, A_d, B_d at the trim with names, units and the operating point (for .mat and JSON)."""
    lin = linearize(model, point)
    zoh = discretize_linear(lin, dt)
    return {
        "A": lin.A, "B": lin.B, "A_d": zoh.A_d, "B_d": zoh.B_d, "dt_s": dt,
        "states": list(STATES), "state_units": list(STATE_UNITS),
        "controls": list(CONTROLS), "control_units": list(CONTROL_UNITS),
        "x0": lin.x0, "u0": lin.u0, "p": lin.p, "p_names": list(model.p_names),
        "mach": point.mach, "altitude_ft": float(point.x[0]),
        "coordinates": lin.coordinates,
        "note": "x_dot = A (x - x0) + B (u - u0); x_next - x0 = A_d (x - x0) + B_d (u - u0), zero-order hold",
    }


def _write_mat(tmp: Path, data: dict[str, Any]) -> list[str]:
    mat = {k: (np.asarray(v, dtype=object) if isinstance(v, list) and v and isinstance(v[0], str) else v)
           for k, v in data.items()}
    savemat(tmp / "linear_model.mat", mat)
    (tmp / "linear_model.json").write_text(json.dumps(_finite(data), indent=2) + "\n")
    return ["linear_model.mat", "linear_model.json"]


def _finite(obj: object) -> object:
    """``obj`` as JSON takes it: arrays as lists, non-finite numbers as null."""
    return jsonable(obj)


def check_directory(directory: str | os.PathLike[str]) -> Path:
    """The export directory: it must exist and be writable (hsv_casadi creates no directories)."""
    d = Path(directory)
    if not d.is_dir():
        raise InputError(f"--output {d}: no such directory (create it first; hsv_casadi does not create directories)")
    if not os.access(d, os.W_OK | os.X_OK):
        raise InputError(f"--output {d}: the directory is not writable")
    return d


def export(model: VehicleModel, point: TrimPoint, directory: str | os.PathLike[str], fmt: Format = "casadi",
           dt: float = 0.02, substeps: int = 1) -> Exported:
    """Write the ``fmt`` files (see the module docstring) into the existing ``directory``.

    Refuses a ``dt`` at which the RK4 step cannot follow the fastest mode at ``point``
    (:func:`~hsv_casadi.mpc.discretize.check_sample_time`), before anything is written.
    """
    if fmt not in FORMATS:
        raise InputError(f"format {fmt!r}: use one of {', '.join(FORMATS)}", argument="fmt")
    target = check_directory(directory)
    check_sample_time(linearize(model, point), dt, substeps)
    try:  # a place to write before any work (root passes the access checks of /proc, for one)
        staging = tempfile.TemporaryDirectory(dir=target, prefix=".hsv_export_")
    except OSError as exc:
        raise InputError(f"directory {target}: cannot write in it ({exc.strerror or exc})") from None
    fns = model_functions(model, dt, substeps)
    writers: dict[str, Callable[[Path], list[str]]] = {
        "casadi": lambda tmp: _write_casadi(tmp, fns),
        "c": lambda tmp: _write_c(tmp, fns),
        "mat": lambda tmp: _write_mat(tmp, linear_export(model, point, dt)),
    }
    manifest_fns = fns
    with staging as tmp_name:
        tmp = Path(tmp_name)
        try:
            if fmt == "acados":
                files, manifest_fns = _write_acados(tmp, model, point)
            else:
                files = writers[fmt](tmp)
            manifest = _manifest(model, point, dt, fmt, manifest_fns, substeps)
            manifest["files"] = files
            (tmp / "manifest.json").write_text(json.dumps(_finite(manifest), indent=2) + "\n")
            files = [*files, "manifest.json"]
            for name in files:
                os.replace(tmp / name, target / name)
        except OSError as exc:
            raise InputError(f"--output {target}: cannot write ({exc.strerror or exc})") from exc
    return Exported(target, tuple(files), manifest)


def build_c(directory: str | os.PathLike[str], make: str | None = None, cflags: str | None = None) -> Path:
    """Run ``make`` in an exported C directory; returns the shared library (raises on failure).
    ``cflags`` replaces the Makefile's CFLAGS (``-O2 -fPIC -fno-math-errno``; keep ``-fPIC``), and
    the library is rebuilt with them: ``-O0`` builds the model's C in a fifth of the time, where
    its speed does not matter."""
    d = Path(directory)
    make = make or shutil.which("make")
    if make is None:
        raise InputError("make is not installed")
    flags = [] if cflags is None else ["-B", f"CFLAGS={cflags}"]
    result = subprocess.run([make, "-s", "-C", str(d), *flags], capture_output=True, text=True, check=False)
    if result.returncode != 0:
        raise InputError(f"building {d / ('lib' + C_NAME + '.so')} failed: {result.stderr.strip()[-300:]}")
    return d / f"lib{C_NAME}.so"

