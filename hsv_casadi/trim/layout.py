"""The named layout of the trim solver's vectors: no bare ``P[1:9]`` or ``w[8]`` elsewhere.

* the decision vector w = [h, u, alpha, theta, q, eta, eta_dot, delta, A_D, T0] (states,
  then controls), scaled as w = s * w_hat with the model's variable scales;
* the NLP parameter P = [V_c, targets (one per condition), nominal controls, objective
  weights (min-control, min-fuel), the model's p].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from hsv_casadi.model.vehicle import CONTROLS, STATES
from hsv_casadi.trim.spec import CONDITIONS, VARIABLES

#: Index of each variable in w.
W = {name: i for i, name in enumerate(VARIABLES)}
N_W = len(VARIABLES)
STATE_SLICE = slice(0, len(STATES))
CONTROL_SLICE = slice(len(STATES), len(STATES) + len(CONTROLS))


def split_w(w: Any) -> tuple[Any, Any]:
    """(x, u) of a decision vector (numbers or symbols)."""
    return w[STATE_SLICE], w[CONTROL_SLICE]


@dataclass(frozen=True)
class ParameterLayout:
    """Where each block of the NLP parameter P sits, for a model with ``n_model_p`` parameters."""

    n_model_p: int

    speed = slice(0, 1)
    targets = slice(1, 1 + len(CONDITIONS))
    nominal = slice(1 + len(CONDITIONS), 1 + len(CONDITIONS) + len(CONTROLS))
    weights = slice(nominal.stop, nominal.stop + 2)

    @property
    def model(self) -> slice:
        return slice(self.weights.stop, self.weights.stop + self.n_model_p)

    @property
    def size(self) -> int:
        return self.weights.stop + self.n_model_p

    def pack(self, speed: float, targets: npt.ArrayLike, nominal: npt.ArrayLike, weights: npt.ArrayLike,
             model_p: npt.ArrayLike) -> np.ndarray:
        """P from its blocks (internal units)."""
        P = np.concatenate([[speed], targets, nominal, weights, model_p]).astype(float)
        if P.size != self.size:
            raise ValueError(f"trim parameter vector has {P.size} entries, the layout {self.size}")
        return P
