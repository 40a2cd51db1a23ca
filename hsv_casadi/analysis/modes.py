"""Modal analysis of a linear model: eigenvalues, frequency, damping, doubling/halving time,
and the classification of each eigenvalue by eigenvector participation.

Eigenvectors are reported in the paper's display units (Fig. 6, docs/model/04-dynamics.md §8):
h in 1000 ft, u in 100 ft/s, angles in deg and rates in deg/s, the elastic states as
dtau1*eta in deg and dtau1*eta_dot in deg/s.

Classification (:func:`classify_modes`, docs/analysis.md §1). Each eigenvalue s_i is put in
the state group with the largest share of its *participation factors*
p_ki = |l_ik r_ki| / sum_k |l_ik r_ki| (r_i the right and l_i the left eigenvector), which,
unlike eigenvector magnitudes, do not depend on the units of the states:

* ``height``: h, u, theta (phugoid/height-like: the paper's mode 1, Fig. 6);
* ``pitch``: alpha, q (pitch/short period: the paper's real pair 2.31 and -2.45 rad/s);
* ``elastic``: eta, eta_dot (elastic bending, the paper's mode 2);
* ``zero``: |s| at round-off level (the paper's mode 3, the structural zero of Eqs. 79-81,
  docs/model/04-dynamics.md §5), whatever its eigenvector.

Poles of one class are then grouped: each complex pair is one mode; two real poles of a class
that has no complex pair form a *real pair* (the pitch mode at the paper's point); any other
real pole is a mode of its own. Every "frequency" printed is defined in the mode's
``frequency_definition``: sqrt(|s1 s2|) for a pair (for a complex pair that is |s| = omega_n),
|s| for a single real pole.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from hsv_casadi.frozen import FrozenDict, frozen_array, frozen_mapping
from hsv_casadi.linearize import LinearModel, sorted_eigenvalues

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
    for name, unit in zip(model.state_names, model.state_units, strict=True):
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
    for s, v in zip(values, vectors.T, strict=True):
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


#: State groups of the classification (state names of either coordinate system).
GROUPS: dict[str, tuple[str, ...]] = {
    "height": ("h", "u", "theta"),
    "pitch": ("alpha", "q"),
    "elastic": ("eta", "eta_dot", "dtau1_eta", "dtau1_eta_dot"),
}
#: Printed name of each class.
KIND_LABELS = {
    "height": "phugoid/height",
    "pitch": "pitch/short period",
    "elastic": "elastic bending",
    "zero": "structural zero",
}
#: A root with |s| <= ZERO_RELATIVE * max(1, ||balanced A||_inf) is the structural zero.
ZERO_RELATIVE = 1e-9
PAIR_FREQUENCY = "sqrt(|s1 s2|) of the pair (= |s| = omega_n for a complex pair)"
REAL_FREQUENCY = "|s| of the single real pole (1/time constant)"


@dataclass(frozen=True)
class ClassifiedMode:
    """One mode of the classification: a complex pair, a real pair or a single real pole.

    ``indices`` point into :attr:`ModeClassification.eigenvalues` (both members of a pair);
    ``frequency`` [rad/s] follows ``frequency_definition``; ``damping_ratio`` is
    -(s1 + s2) / (2 sqrt(s1 s2)) for a pair with s1 s2 > 0 (the usual zeta for a complex pair,
    > 1 for a stable real pair) and None otherwise (a saddle s1 s2 < 0, a single pole, s = 0).
    """

    kind: str  #: "height", "pitch", "elastic" or "zero"
    label: str  #: printed name (KIND_LABELS)
    indices: tuple[int, ...]
    eigenvalues: tuple[complex, ...]  #: [rad/s], documented order
    frequency: float | None  #: [rad/s]
    frequency_definition: str
    damping_ratio: float | None
    participation: FrozenDict[float]  #: share of each state group (sums to 1), summed over the group's poles
    modes: tuple[Mode, ...]  #: one Mode per complex pair or per real pole, with its eigenvector

    @property
    def is_real_pair(self) -> bool:
        return len(self.eigenvalues) == 2 and all(s.imag == 0.0 for s in self.eigenvalues)

    @property
    def is_complex_pair(self) -> bool:
        return len(self.eigenvalues) == 2 and any(s.imag != 0.0 for s in self.eigenvalues)


@dataclass(frozen=True, eq=False)
class ModeClassification:
    """Every eigenvalue of A (documented order) with its participation factors and class."""

    eigenvalues: np.ndarray  #: complex, docs/conventions.md order [rad/s]
    participation: np.ndarray  #: (n_states, n_eigenvalues), columns sum to 1
    kinds: tuple[str, ...]  #: class of each eigenvalue
    state_names: tuple[str, ...]
    modes: tuple[ClassifiedMode, ...]  #: ordered by their first eigenvalue

    def mode(self, kind: str, number: int = 0) -> ClassifiedMode:
        """The ``number``-th mode of a class (0 = first in the documented order)."""
        found = [m for m in self.modes if m.kind == kind]
        if number >= len(found):
            raise KeyError(f"no {KIND_LABELS.get(kind, kind)} mode number {number}: "
                           f"{len(found)} found ({', '.join(m.label for m in self.modes)})")
        return found[number]


def eigen_decomposition(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eigenvalues in the documented order with their left and right eigenvectors."""
    w, vl, vr = scipy.linalg.eig(np.asarray(A, dtype=float), left=True, right=True)
    order = np.lexsort((-np.round(w.imag, 12), -np.round(w.real, 12)))
    return w[order], vl[:, order], vr[:, order]


def participation_factors(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(eigenvalues in the documented order, |p_ki| normalised so each column sums to 1).

    A is one matrix (n, n) or a stack (N, n, n) (one batched LAPACK call); the left
    eigenvectors are the rows of R^-1 (R the right ones), so p_ki = |(R^-1)_ik R_ki|.
    """
    A = np.asarray(A, dtype=float)
    w, vr = np.linalg.eig(A)
    order = np.lexsort((-np.round(w.imag, 12), -np.round(w.real, 12)), axis=-1)
    w = np.take_along_axis(w, order, axis=-1)
    vr = np.take_along_axis(vr, order[..., None, :], axis=-1)
    P = np.abs(np.swapaxes(np.linalg.inv(vr), -1, -2) * vr)
    return w, P / P.sum(axis=-2, keepdims=True)


def _group_of(state: str) -> str:
    for kind, names in GROUPS.items():
        if state in names:
            return kind
    raise ValueError(f"state {state!r} belongs to no group of {sorted(GROUPS)}")


def pair_frequency(s1: complex, s2: complex) -> tuple[float, float | None]:
    """(sqrt(|s1 s2|), -(s1 + s2)/(2 sqrt(s1 s2)) if s1 s2 > 0 else None) of two roots."""
    prod = (s1 * s2).real
    wn = math.sqrt(abs(prod))
    zeta = -(s1 + s2).real / (2.0 * wn) if prod > 0.0 and wn > 0.0 else None
    return wn, zeta


def _classes(A: np.ndarray, state_names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(eigenvalues, participation, class of each eigenvalue) of A (n, n) or a stack (N, n, n):
    the documented order, a root with |Im s| <= 1e-12 max(|s|, 1) made real; the class with the
    largest participation share, "zero" where |s| <= ZERO_RELATIVE max(1, ||balanced A||_inf)."""
    A = np.asarray(A, dtype=float)
    w, P = participation_factors(A)
    w = np.where(np.abs(w.imag) <= 1e-12 * np.maximum(np.abs(w), 1.0), w.real + 0j, w + 0j)
    # the norm of the balanced A, so the threshold does not depend on the units of the states
    # (LAPACK's gebal, the balancing of scipy.linalg.matrix_balance(permute=False), called directly
    # for each matrix of a stack)
    flat = A.reshape(-1, *A.shape[-2:])
    norms = np.array([np.abs(scipy.linalg.lapack.dgebal(a, scale=1, permute=0)[0]).sum(axis=1).max() for a in flat])
    tol = ZERO_RELATIVE * np.maximum(1.0, norms).reshape(A.shape[:-2])
    member = np.array([[_group_of(n) == kind for kind in GROUPS] for n in state_names], dtype=float)
    share = np.einsum("...ki,kg->...ig", P, member)
    kinds = np.array(list(GROUPS))[np.argmax(share, axis=-1)]
    kinds = np.where(np.abs(w) <= tol[..., None], "zero", kinds)
    return w, P, kinds


def _mode_sets(values: np.ndarray, kinds: tuple[str, ...]) -> list[tuple[str, tuple[int, ...]]]:
    """The modes of one classified spectrum as (class, eigenvalue indices), by first index: each
    complex pair; two real poles of a class without a complex pair; any other real pole alone."""
    w = [complex(s) for s in values]
    used: set[int] = set()
    sets: list[tuple[str, tuple[int, ...]]] = []
    for i, s in enumerate(w):
        if i in used or s.imag <= 0.0:
            continue
        j = min((j for j in range(len(w)) if j not in used and j != i and w[j].imag < 0.0),
                key=lambda j: abs(w[j] - s.conjugate()))
        used.update((i, j))
        sets.append((kinds[i], (i, j)))
    for kind in (*GROUPS, "zero"):
        reals = [i for i in range(len(w)) if i not in used and kinds[i] == kind and w[i].imag == 0.0]
        has_pair = any(k == kind for k, _ in sets)
        if kind != "zero" and len(reals) == 2 and not has_pair:
            sets.append((kind, (reals[0], reals[1])))
        else:
            sets.extend((kind, (i,)) for i in reals)
        used.update(reals)
    sets.sort(key=lambda t: t[1][0])
    return sets


def classify_modes(model: LinearModel) -> ModeClassification:
    """Classify every eigenvalue of ``model.A`` by participation and group them into modes."""
    w, P, kind_array = _classes(model.A, tuple(model.state_names))
    kinds = tuple(kind_array.tolist())
    groups = [_group_of(n) for n in model.state_names]
    sets = _mode_sets(w, kinds)
    all_modes = {complex(m.eigenvalue): m for m in modal_analysis(model)}
    out = []
    for kind, idx in sets:
        eigs = tuple(complex(w[i]) for i in idx)
        if kind == "zero":
            freq, zeta, definition = None, None, "none (s = 0)"
        elif len(idx) == 2:
            freq, zeta = pair_frequency(eigs[0], eigs[1])
            definition = PAIR_FREQUENCY
        else:
            freq, zeta, definition = abs(eigs[0]), None, REAL_FREQUENCY
        share = {k: float(sum(P[j, i] for i in idx for j, g in enumerate(groups) if g == k)) / len(idx)
                 for k in GROUPS}
        modes = tuple(_nearest_mode(all_modes, s) for s in eigs if s.imag >= 0.0)
        out.append(ClassifiedMode(kind, KIND_LABELS[kind], idx, eigs, freq, definition, zeta,
                                  frozen_mapping(share), modes))
    return ModeClassification(w, frozen_array(P), kinds, tuple(model.state_names), tuple(out))


def pair_frequencies(A: np.ndarray, state_names: tuple[str, ...]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """For a stack of state matrices A (N, n, n) with states ``state_names``: the frequency and
    damping ratio of each class's first pair (complex or real; :func:`classify_modes`'s modes,
    computed in one batch), {class: (frequency (N,) [rad/s], damping ratio (N,))}; NaN where
    A is not finite or the class has no pair, the damping NaN where :func:`pair_frequency`
    gives none (a real pair of opposite signs)."""
    A = np.asarray(A, dtype=float)
    n = len(A)
    out = {kind: (np.full(n, np.nan), np.full(n, np.nan)) for kind in GROUPS}
    ok = np.flatnonzero(np.all(np.isfinite(A.reshape(n, -1)), axis=1))
    if ok.size == 0:
        return out
    w, _P, kinds = _classes(A[ok], state_names)
    for row, i in enumerate(ok):
        found: set[str] = set()
        for kind, idx in _mode_sets(w[row], tuple(kinds[row].tolist())):
            if kind not in out or len(idx) != 2 or kind in found:
                continue
            found.add(kind)
            freq, damping = pair_frequency(complex(w[row, idx[0]]), complex(w[row, idx[1]]))
            out[kind][0][i] = freq
            out[kind][1][i] = np.nan if damping is None else damping
    return out


def _nearest_mode(modes: dict[complex, Mode], s: complex) -> Mode:
    return modes[min(modes, key=lambda t: abs(t - s))]


def paper_coordinates(model: LinearModel, dtau1: float) -> LinearModel:
    """The same linear model with eta, eta_dot replaced by dtau1 eta, dtau1 eta_dot (the
    paper's elastic states, docs/model/04-dynamics.md §3), so Fig. 6's display units apply.
    A model already in those coordinates is returned unchanged."""
    if "eta" not in model.state_names:
        return model
    s = np.array([dtau1 if n in ("eta", "eta_dot") else 1.0 for n in model.state_names])
    names = tuple(f"dtau1_{n}" if n in ("eta", "eta_dot") else n for n in model.state_names)
    units = tuple("rad" if n == "eta" else "rad/s" if n == "eta_dot" else u
                  for n, u in zip(model.state_names, model.state_units, strict=True))
    return LinearModel((s[:, None] * model.A) / s[None, :], s[:, None] * model.B, x0=s * model.x0, u0=model.u0,
                       p=model.p, xdot0=s * model.xdot0, state_names=names, state_units=units,
                       input_names=model.input_names, input_units=model.input_units,
                       coordinates=f"{model.coordinates}, eta scaled by dtau1 as in the paper", p_names=model.p_names,
                       description=model.description)


__all__ = [
    "DISPLAY_UNITS",
    "GROUPS",
    "KIND_LABELS",
    "ZERO_TOLERANCE",
    "ClassifiedMode",
    "Mode",
    "ModeClassification",
    "classify_modes",
    "eigen_decomposition",
    "modal_analysis",
    "pair_frequencies",
    "pair_frequency",
    "paper_coordinates",
    "participation_factors",
    "sorted_eigenvalues",
]
