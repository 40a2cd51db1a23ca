"""The named column layouts of a sweep chunk's arrays, as :mod:`hsv_casadi.trim.layout` names
the trim's vectors: no bare ``c[:, 3]`` or ``X[:, 5]`` elsewhere.

* states X (N, 7) = [h, u, alpha, theta, q, eta, eta_dot] and controls U (N, 3) =
  [delta, A_D, T0], the paper's order: :data:`STATE`, :data:`CONTROL`;
* the batched Functions' per-point inputs c (N, 4 + n_p) = (Mach, h, gamma, the fixed
  unknown's value, the model's p) (:data:`hsv_casadi.trim.batched.POINT_INPUTS`):
  :data:`INPUT`, and :data:`INPUT_P` for the model's p;
* the unknowns of the level trim (N, 5) = (alpha, delta, A_D, T0, eta)
  (:data:`hsv_casadi.trim.batched.UNKNOWNS`): :data:`UNKNOWN`, and :data:`UNKNOWN_CONTROLS`
  for the controls among them.
"""

from __future__ import annotations

from hsv_casadi.model.vehicle import CONTROLS, STATES
from hsv_casadi.trim.batched import POINT_INPUTS, UNKNOWN

#: Column of each state in X and of each control in U.
STATE = {name: i for i, name in enumerate(STATES)}
CONTROL = {name: i for i, name in enumerate(CONTROLS)}
#: Column of each per-point input in c, and the columns of the model's p.
INPUT = {name: i for i, name in enumerate(POINT_INPUTS)}
INPUT_P = slice(len(POINT_INPUTS), None)
#: Column of each unknown of the level trim, and those of the controls (delta, A_D, T0) in order.
UNKNOWN_CONTROLS = [UNKNOWN[name] for name in CONTROLS]

__all__ = ["CONTROL", "INPUT", "INPUT_P", "STATE", "UNKNOWN", "UNKNOWN_CONTROLS"]
