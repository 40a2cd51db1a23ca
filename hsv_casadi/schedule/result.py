"""The scheduled model: :class:`Schedule` (its grid, Function and data) and :class:`ScheduledPoint`.

A :class:`Schedule` keeps the sweep's Dataset it was built from (every node's trim, A, B,
margins, status and reason), the interpolation method and the CasADi Function of
:mod:`~hsv_casadi.schedule.interpolation`. :meth:`Schedule.at` evaluates it at one point and
refuses (bad input) a point outside the grid or in a cell with an untrimmed node;
:meth:`Schedule.save` / :meth:`Schedule.load` round-trip it through NetCDF (the sweep's
atomic writer, :func:`hsv_casadi.sweep.dataset.write`), rebuilding the same Function.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from hsv_casadi.codegen import BufferedCall
from hsv_casadi.errors import InputError
from hsv_casadi.frozen import FrozenDict, frozen_array
from hsv_casadi.model.vehicle import CONTROLS, STATES
from hsv_casadi.schedule import table as tables
from hsv_casadi.schedule.export import export_schedule
from hsv_casadi.schedule.interpolation import METHODS, build_function
from hsv_casadi.schedule.variables import UNITS, check_variables, schedule_variable
from hsv_casadi.sweep import dataset as sweep_dataset

if TYPE_CHECKING:
    import xarray as xr

_SHOWN = {"mach": ("M", 1.0, ""), "altitude": ("h", 1.0, " ft"), "dynamic_pressure": ("q", 1.0, " psf")}


def _show(name: str, value: float) -> str:
    symbol, _, unit = _SHOWN[name]
    return f"{symbol} = {value:,.6g}{unit}"


@dataclass(frozen=True, eq=False)
class ScheduledPoint:
    """The schedule's values at one point (internal units)."""

    variables: tuple[str, str]  #: the scheduling variables' names
    s: np.ndarray  #: their values at this point
    x: np.ndarray  #: interpolated trim state [h, u, alpha, theta, q, eta, eta_dot]
    u: np.ndarray  #: interpolated trim inputs [delta, A_D, T0]
    A: np.ndarray  #: interpolated df/dx (7 x 7)
    B: np.ndarray  #: interpolated df/du (7 x 3)
    margins: FrozenDict[float]  #: interpolated validity margins by name (>= 0 where each holds)
    state_names: tuple[str, ...] = STATES
    input_names: tuple[str, ...] = CONTROLS


@dataclass(frozen=True, eq=False)
class Schedule:
    """Trims and Jacobians interpolated over Mach x altitude or Mach x dynamic pressure.

    ``function``: ``schedule(s[2]) -> (x_trim[7], u_trim[3], A[7x7], B[7x3], margins[m], valid)``
    (MX; differentiable, embeds in any CasADi graph, saves with ``Function.save``).
    """

    variables: tuple[str, str]  #: ("mach", "altitude") or ("mach", "dynamic_pressure")
    grid: tuple[np.ndarray, np.ndarray]  #: node values of each variable (internal units)
    method: str  #: "linear" or "bspline"
    margin_names: tuple[str, ...]  #: the names of the ``margins`` output, in order
    mask: np.ndarray  #: (n1, n2) True where the node's trim converged
    data: xr.Dataset = field(repr=False)  #: the sweep's Dataset over the two variables
    function: ca.Function = field(repr=False)
    #: ``function`` through a FunctionBuffer, made on first use (:meth:`at`; not pickled)
    _call: BufferedCall | None = field(default=None, init=False, repr=False, compare=False)

    def __getstate__(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k != "_call"}

    @classmethod
    def from_dataset(cls, ds: xr.Dataset, variables: tuple[str, str], method: str = "linear") -> Schedule:
        """The schedule of a trim sweep's Dataset over ``variables`` (PhysicsError when nothing trimmed)."""
        first, second = check_variables(variables)
        if method not in METHODS:
            raise InputError(f"method={method!r}: use {' or '.join(METHODS)}", argument="method")
        table = tables.from_dataset(ds, second)
        function = build_function(table, method)
        grid = (frozen_array(table.grid[0]), frozen_array(table.grid[1]))
        mask = np.array(table.mask, dtype=bool)
        mask.setflags(write=False)
        return cls((first, second), grid, method, table.margin_names, mask, ds, function)

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.grid[0]), len(self.grid[1])

    def variable(self, x: Any) -> Any:
        """This schedule's variables of a state x, numbers or a CasADi expression
        (:func:`~hsv_casadi.schedule.variables.schedule_variable`)."""
        return schedule_variable(x, self.variables)

    def at(self, mach: float, value: float) -> ScheduledPoint:
        """The interpolated trim, A, B and margins at Mach ``mach`` and altitude [ft] or
        dynamic pressure [psf] ``value``; bad input outside the grid or in a cell with an
        untrimmed node (``argument`` names the variable)."""
        s = []
        for name, v, nodes in zip(self.variables, (mach, value), self.grid, strict=True):
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise InputError(f"{name} = {v!r}: not a number", argument=name) from None
            if not (math.isfinite(v) and nodes[0] <= v <= nodes[-1]):
                raise InputError(f"{_show(name, v)} is outside the schedule's grid "
                                 f"[{nodes[0]:,.6g}, {nodes[-1]:,.6g}]{_SHOWN[name][2]}", argument=name)
            s.append(v)
        call = self._call
        if call is None:
            call = BufferedCall(self.function)
            object.__setattr__(self, "_call", call)
        x, u, A, B, margins, valid = call(s)
        if float(valid[0]) < 0.5:
            raise InputError(self._untrimmed_cell(s), argument=self.variables[0])
        return ScheduledPoint(self.variables, frozen_array(s), frozen_array(x), frozen_array(u), frozen_array(A),
                              frozen_array(B), FrozenDict(zip(self.margin_names, (float(m) for m in margins),
                                                              strict=True)))

    def _untrimmed_cell(self, s: list[float]) -> str:
        """Which node of the cell around s did not trim, and why (from the sweep)."""
        corners = []
        for v, nodes in zip(s, self.grid, strict=True):
            j = int(np.clip(np.searchsorted(nodes, v, side="right") - 1, 0, len(nodes) - 2))
            on = [k for k in (j, j + 1) if math.isclose(v, nodes[k], rel_tol=1e-12)]  # on a grid line
            corners.append(on or [j, j + 1])
        spline = self.method != "linear"
        if spline:  # a B-spline cell is masked by an untrimmed node next to one of its nodes too
            corners = [sorted({min(max(k + d, 0), len(g) - 1) for k in c for d in (-1, 0, 1)})
                       for c, g in zip(corners, self.grid, strict=True)]
        bad = [(i, j) for i in corners[0] for j in corners[1] if not self.mask[i, j]]
        i, j = bad[0] if bad else (corners[0][0], corners[1][0])
        node = self.data.isel({self.variables[0]: i, self.variables[1]: j})
        where = ", ".join(_show(n, float(g[k])) for n, g, k in zip(self.variables, self.grid, (i, j), strict=True))
        note = " (in or next to the cell: a B-spline masks both)" if spline else ""
        return (f"{_show(self.variables[0], s[0])}, {_show(self.variables[1], s[1])} is in an untrimmable cell "
                f"of the schedule: the node {where}{note} is {node['status'].item()} ({node['reason'].item()})")

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the schedule as NetCDF (``.nc``), atomically; :meth:`load` reads it back."""
        p = Path(path)
        if p.suffix.lower() != ".nc":
            raise InputError(f"--output {p}: a schedule is saved as NetCDF (.nc)", argument="output")
        ds = self.data.copy()
        ds.attrs = {**ds.attrs, "schedule_variables": ", ".join(self.variables), "schedule_method": self.method}
        return sweep_dataset.write(ds, p)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Schedule:
        """A schedule written by :meth:`save` (the same grid, data, method and Function)."""
        import xarray as xr

        p = Path(path)
        if not p.is_file():
            raise InputError(f"{p}: no such file", argument="path")
        try:
            with xr.open_dataset(p, **sweep_dataset.NETCDF) as opened:
                ds = opened.load()
        except (OSError, ValueError, RuntimeError) as exc:  # netCDF-C: RuntimeError on bad data
            raise InputError(f"{p}: not a NetCDF file ({exc})", argument="path") from None
        text = str(ds.attrs.get("schedule_variables", ""))
        if not text:
            raise InputError(f"{p}: not a schedule (no schedule_variables attribute)", argument="path")
        variables = check_variables(tuple(t.strip() for t in text.split(",")))
        return cls.from_dataset(ds, variables, str(ds.attrs.get("schedule_method", "linear")))

    def export(self, directory: str | os.PathLike[str], fmt: str = "casadi") -> list[Path]:
        """Write the Function as ``.casadi``, generated C or a ``.mat`` table into an existing
        directory (:func:`~hsv_casadi.schedule.export.export_schedule`); the paths written."""
        return export_schedule(self, directory, fmt)

    def units(self) -> tuple[str, str]:
        """The internal unit of each scheduling variable."""
        return UNITS[self.variables[0]], UNITS[self.variables[1]]


__all__ = ["Schedule", "ScheduledPoint"]
