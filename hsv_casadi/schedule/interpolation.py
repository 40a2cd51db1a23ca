"""The schedule as one CasADi Function over its two scheduling variables (docs/schedule.md).

``schedule(s[2]) -> (x_trim[7], u_trim[3], A[7x7], B[7x3], margins[m], valid)``: one
``casadi.interpolant`` over every node's vector (x*, u*, A, B column-major, margins), and a
linear interpolant of the mask of usable nodes (:func:`valid_nodes`). ``valid`` is 1 where s
lies in the grid and every node of its cell is usable (the mask's linear interpolant is 1 there
and below 1 in any cell that touches an unusable node), else 0.

Methods: ``linear`` (the default) interpolates each cell from its four nodes: exact at the
nodes, no overshoot (a margin never crosses zero between two nodes where it holds), and a
cell's values depend only on its own nodes, so masking is exact; its derivatives are
piecewise constant. ``bspline`` (cubic, CasADi's) is smooth with continuous derivatives but
global: every value depends on the data of nearby cells, the filled values of untrimmed nodes
included, so it masks one more ring of nodes around each untrimmed one. docs/schedule.md gives
the measured errors of both against exact trims.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
from scipy.ndimage import binary_erosion

from hsv_casadi.errors import InputError
from hsv_casadi.names import INTERPOLATION_METHODS
from hsv_casadi.schedule.table import N_U, N_X, Table

METHODS = INTERPOLATION_METHODS
#: The mask's interpolant is 1 in a fully trimmed cell (to rounding), below 1 - 1/4 otherwise.
_FULL = 1.0 - 1e-9
#: Output names of the schedule Function, in order.
OUTPUTS = ("x_trim", "u_trim", "A", "B", "margins", "valid")


def check_method(method: str, grid: tuple[np.ndarray, np.ndarray],
                 variables: tuple[str, str] = ("mach", "altitude")) -> str:
    """The interpolation method, refused (bad input) when unknown or when an axis has too few nodes."""
    if method not in METHODS:
        raise InputError(f"method={method!r}: use {' or '.join(METHODS)}", argument="method")
    need = 4 if method == "bspline" else 2
    for name, nodes in zip(variables, grid, strict=True):
        if len(nodes) < need:
            raise InputError(f"{name}: {len(nodes)} node(s); {method} interpolation needs at least {need} "
                             "per scheduling variable", argument=name)
    return method


def valid_nodes(mask: np.ndarray, method: str) -> np.ndarray:
    """The nodes a cell may use: the trimmed ones (linear); for the B-spline only those whose
    neighbours (one node in every direction, diagonals included) trimmed too, so that a cell
    next to an untrimmed node is masked as well (docs/schedule.md §3: the spline's values there
    depend on the filled values of that node)."""
    if method == "linear":
        return np.asarray(mask, dtype=bool)
    return binary_erosion(mask, structure=np.ones((3, 3), dtype=bool), border_value=1)


def _flat(values: np.ndarray) -> np.ndarray:
    """(n1, n2, k) node vectors in CasADi's order: the output index fastest, then the first axis."""
    return np.ascontiguousarray(values.transpose(2, 0, 1)).ravel(order="F")


def build_function(table: Table, method: str = "linear", name: str = "schedule") -> ca.Function:
    """The named Function of a table (see the module docstring)."""
    check_method(method, table.grid, ("mach", "second variable"))
    grid = [np.asarray(g, dtype=float) for g in table.grid]
    vectors = table.node_vectors()
    values = ca.interpolant(f"{name}_values", method, grid, _flat(vectors))
    usable = valid_nodes(table.mask, method).astype(float)
    cells = ca.interpolant(f"{name}_cells", "linear", grid, _flat(usable[:, :, None]))
    s = ca.MX.sym("s", 2)
    v = values(s)
    m = table.margins.shape[2]
    k = 0
    parts = []
    for size in (N_X, N_U, N_X * N_X, N_X * N_U, m):
        parts.append(v[k:k + size])
        k += size
    inside = ca.logic_and(ca.logic_and(s[0] >= grid[0][0], s[0] <= grid[0][-1]),
                          ca.logic_and(s[1] >= grid[1][0], s[1] <= grid[1][-1]))
    valid = ca.if_else(ca.logic_and(inside, cells(s) >= _FULL), 1.0, 0.0)
    return ca.Function(name, [s], [parts[0], parts[1], ca.reshape(parts[2], N_X, N_X),
                                   ca.reshape(parts[3], N_X, N_U), parts[4], valid], ["s"], list(OUTPUTS))


__all__ = ["METHODS", "OUTPUTS", "build_function", "check_method", "valid_nodes"]
