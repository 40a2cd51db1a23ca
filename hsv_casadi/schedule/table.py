"""A sweep's Dataset as the schedule's table: the values at every node and which nodes trimmed.

Per node (Mach x altitude or Mach x dynamic pressure): the trim's state x* = [h, u, alpha,
theta, q, eta, eta_dot] (level or steady flight: q = eta_dot = 0; u = V cos(alpha) with
V = M a(h), docs/model), its inputs u* = [delta, A_D, T0], the exact Jacobians A, B and every
validity margin, and the mask of the nodes whose trim converged. A node that did not trim has
no numbers (NaN in the sweep); the table fills it with its nearest trimmed node's values so
that the interpolant's data are finite (the fill is never reported: the validity output and
:meth:`~hsv_casadi.schedule.result.Schedule.at` refuse every cell that touches such a node).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.ndimage import distance_transform_edt

from hsv_casadi.atmosphere import us1976
from hsv_casadi.errors import InputError, PhysicsError
from hsv_casadi.trim.status import TrimStatus

if TYPE_CHECKING:
    import xarray as xr

N_X, N_U = 7, 3


@dataclass(frozen=True, eq=False)
class Table:
    """The gridded values, shape (n_mach, n_second, ...) each, internal units."""

    grid: tuple[np.ndarray, np.ndarray]  #: the node values of the two scheduling variables
    x: np.ndarray  #: (n1, n2, 7) trim states
    u: np.ndarray  #: (n1, n2, 3) trim inputs
    A: np.ndarray  #: (n1, n2, 7, 7) df/dx
    B: np.ndarray  #: (n1, n2, 7, 3) df/du
    margins: np.ndarray  #: (n1, n2, m) validity margins (>= 0 where each holds)
    margin_names: tuple[str, ...]  #: the margins' names (without the ``margin_`` prefix)
    mask: np.ndarray  #: (n1, n2) True where the node's trim converged

    def node_vectors(self) -> np.ndarray:
        """(n1, n2, 80 + m): x, u, A and B column-major, margins: one vector per node."""
        n1, n2 = self.mask.shape
        return np.concatenate([self.x, self.u, self.A.transpose(0, 1, 3, 2).reshape(n1, n2, -1),
                               self.B.transpose(0, 1, 3, 2).reshape(n1, n2, -1), self.margins], axis=2)


def margin_names(ds: xr.Dataset) -> tuple[str, ...]:
    """The names of the Dataset's margins, in its order."""
    return tuple(str(n)[len("margin_"):] for n in ds.data_vars if str(n).startswith("margin_"))


def altitude_grid(ds: xr.Dataset, second: str) -> np.ndarray:
    """(n1, n2) altitude [ft] of every node: the coordinate, or the variable of a q-bar grid."""
    n1, n2 = ds.sizes["mach"], ds.sizes[second]
    if second == "altitude":
        return np.broadcast_to(ds["altitude"].values[None, :], (n1, n2)).astype(float)
    return np.asarray(ds["altitude"].transpose("mach", second).values, dtype=float)


def from_dataset(ds: xr.Dataset, second: str) -> Table:
    """The table of a trim sweep's Dataset over (mach, ``second``); PhysicsError when no node trimmed."""
    dims = ("mach", second)
    needed = ("status", "reason", "alpha", "theta", "eta", "delta", "A_D", "T0", "A", "B")
    missing = [n for n in needed if n not in ds.variables]
    if missing or "status" not in ds or set(ds["status"].dims) != set(dims):
        shown = f"lacks {', '.join(missing)}" if missing else f"is over {', '.join(map(str, ds['status'].dims))}"
        raise InputError(f"the Dataset {shown}: a schedule is built from a trim sweep over {' x '.join(dims)} "
                         "(mode='trim', one value of every other axis)", argument="ds")
    grid = (np.asarray(ds["mach"].values, dtype=float), np.asarray(ds[second].values, dtype=float))
    mask = np.asarray(ds["status"].transpose(*dims).values, dtype=str) == TrimStatus.CONVERGED
    if not mask.any():
        raise PhysicsError("no node of the grid trims: there is nothing to schedule")
    h = altitude_grid(ds, second)
    mach = np.broadcast_to(grid[0][:, None], h.shape)

    def values(name: str, *extra: str) -> np.ndarray:
        return np.asarray(ds[name].transpose(*dims, *extra).values, dtype=float)

    alpha = values("alpha")
    a = np.asarray(us1976(h)[3], dtype=float)
    body_speed = mach * a * np.cos(alpha)  # u = V cos(alpha), V = M a(h)
    zero = np.zeros_like(alpha)
    x = np.stack([h, body_speed, alpha, values("theta"), zero, values("eta"), zero], axis=2)
    u = np.stack([values("delta"), values("A_D"), values("T0")], axis=2)
    names = margin_names(ds)
    margins = np.stack([values(f"margin_{n}") for n in names], axis=2) if names else np.zeros((*h.shape, 0))
    A = values("A", "state", "state_in")
    B = values("B", "state", "control")
    # fill the nodes that did not trim with the nearest trimmed node's values (finite data)
    _, (i1, i2) = distance_transform_edt(~mask, return_indices=True)
    return Table(grid, x[i1, i2], u[i1, i2], A[i1, i2], B[i1, i2], margins[i1, i2], names, mask)


__all__ = ["N_U", "N_X", "Table", "altitude_grid", "from_dataset", "margin_names"]
