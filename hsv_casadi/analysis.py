"""Modal analysis of a linear model: eigenvalues, frequency, damping, doubling/halving time.

Eigenvectors are reported in the paper's display units (Fig. 6): h in 1000 ft, u in
100 ft/s, angles in deg and rates in deg/s, the elastic states as dtau1*eta in deg and
dtau1*eta_dot in deg/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hsv_casadi.linearize import LinearModel

#: Display unit and factor (internal x factor = display) per state name.
DISPLAY_UNITS: dict[str, tuple[str, float]] = {
    "h": ("1000 ft", 1e-3),
    "u": ("100 ft/s", 1e-2),
    "alpha": ("deg", 180.0 / math.pi),
    "theta": ("deg", 180.0 / math.pi),
    "q": ("deg/s", 180.0 / math.pi),
    "dtau1_eta": ("deg", 180.0 / math.pi),
    "dtau1_eta_dot": ("deg/s", 180.0 / math.pi),
}

#: |eigenvalue| below which a root is reported as a structural zero [rad/s].
ZERO_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Mode:
    """One eigenvalue (one of each complex pair, Im >= 0) with its characteristics."""

    eigenvalue: complex  #: [rad/s]
    natural_frequency: float  #: omega_n = |s| [rad/s]
    damping_ratio: float  #: zeta = -Re(s)/|s| (nan for s = 0)
    time_to_double: float | None  #: ln 2 / Re(s) for Re(s) > 0 [s]
    time_to_half: float | None  #: ln 2 / -Re(s) for Re(s) < 0 [s]
    eigenvector: np.ndarray  #: display units, scaled so the largest |component| is 1 (real positive)
    display_units: tuple[str, ...]

    @property
    def stable(self) -> bool:
        return self.eigenvalue.real < 0.0

    @property
    def is_pair(self) -> bool:
        return abs(self.eigenvalue.imag) > 0.0

    @property
    def stability(self) -> str:
        if abs(self.eigenvalue) < ZERO_TOLERANCE:
            return "neutral (structural zero)"
        if self.eigenvalue.real < 0:
            return "stable"
        return "unstable" if self.eigenvalue.real > 0 else "neutral"


def _display(model: LinearModel) -> tuple[np.ndarray, tuple[str, ...]]:
    factors, units = [], []
    for name, unit in zip(model.states, model.state_units):
        if name in DISPLAY_UNITS:
            u, fac = DISPLAY_UNITS[name]
        elif name in ("eta", "eta_dot"):
            u, fac = ("eta" if name == "eta" else "eta/s"), 1.0
        else:
            u, fac = unit, 1.0
        factors.append(fac)
        units.append(u)
    return np.array(factors), tuple(units)


def modal_analysis(model: LinearModel) -> list[Mode]:
    """Modes of ``model.A`` in the documented eigenvalue order (one entry per complex pair, its
    +j member): decreasing real part, then decreasing imaginary part, as
    :func:`hsv_casadi.linearize.sorted_eigenvalues`."""
    values, vectors = np.linalg.eig(model.A)
    factors, units = _display(model)
    modes = []
    for s, v in zip(values, vectors.T):
        if s.imag < 0.0:
            continue
        s = complex(s.real, s.imag) if abs(s.imag) > 1e-12 * max(abs(s), 1.0) else complex(s.real, 0.0)
        w = v * factors
        k = int(np.argmax(np.abs(w)))
        w = w / w[k]
        wn = abs(s)
        re = s.real
        modes.append(Mode(
            eigenvalue=s,
            natural_frequency=wn,
            damping_ratio=(-re / wn) if wn > ZERO_TOLERANCE else float("nan"),
            time_to_double=math.log(2.0) / re if re > ZERO_TOLERANCE else None,
            time_to_half=math.log(2.0) / -re if re < -ZERO_TOLERANCE else None,
            eigenvector=w,
            display_units=units,
        ))
    # docs/conventions.md order, rounded as sorted_eigenvalues does
    modes.sort(key=lambda m: (-round(m.eigenvalue.real, 12), -round(m.eigenvalue.imag, 12)))
    return modes
