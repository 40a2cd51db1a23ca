"""The numbers of the one-page reproduction report (docs/analysis.md §4).

:func:`reproduction` computes every number of the page through the public API and returns them
as a frozen :class:`Reproduction`; :mod:`hsv_casadi.plots.report` lays them out in ``report.md``
with the figures beside it:

1. Table 5: our total derivatives against the paper's, with relative errors;
2. the modes at the paper's point against Fig. 6 (``modes_paper.png``) and at the Mach 8,
   85,000 ft level trim (``modes_trim.png``), classified;
3. the transmission zeros of the standard channels at the paper's point (``zeros_delta_h.png``);
4. the force-uncertainty sensitivities for +-10 % aerodynamic and thrust forces under each
   reading of the paper's claim, beside the claims (34 / 14 / 50 / 11 %);
5. with a sweep file, the trimmable envelope over Mach and altitude (``envelope.png``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from hsv_casadi.analysis.modes import ModeClassification, classify_modes, pair_frequency, paper_coordinates
from hsv_casadi.analysis.paper import CLAIMS, FIG6, TABLE5
from hsv_casadi.analysis.sensitivity import (
    LinearFamily,
    family_at_trim,
    force_sensitivity,
    paper_point_family,
)
from hsv_casadi.analysis.zeros import STANDARD_CHANNELS, Zeros, transmission_zeros
from hsv_casadi.case_file import DEFAULT_CASE, load_case
from hsv_casadi.derivatives import stability_derivatives
from hsv_casadi.flight import FlightCondition
from hsv_casadi.frozen import FrozenDict, frozen_mapping
from hsv_casadi.linearize import LinearModel, linearize
from hsv_casadi.model.vehicle import build_model
from hsv_casadi.statespace import paper_state_space
from hsv_casadi.trim import require_converged, trim

#: The trim of the report: Mach 8, 85,000 ft, level (US 1976 atmosphere).
TRIM_MACH, TRIM_ALTITUDE_FT = 8.0, 85_000.0
#: The scale cases: (part, k vector, label).
CASES = (("aero", (0.9, 1.0, 1.0), "-10"), ("aero", (1.1, 1.0, 1.0), "+10"),
         ("thrust", (1.0, 0.9, 1.0), "-10"), ("thrust", (1.0, 1.1, 1.0), "+10"))
#: Quantities of the claims table, in column order.
QUANTITIES = ("short-period frequency", "elastic frequency", "elastic damping", "unstable pitch pole",
              "stable pitch pole")


@dataclass(frozen=True)
class Reading:
    """One reading of "a 10 % change in the forces": percent changes keyed (part, sign, quantity)."""

    name: str
    description: str
    values: Mapping[tuple[str, str, str], float]  #: read-only


@dataclass(frozen=True)
class Reproduction:
    """Every number of the report, from the API."""

    case: str
    table5: tuple[FrozenDict[Any], ...]  #: name, unit, paper, ours, relative_error
    paper_modes: ModeClassification
    paper_linear: LinearModel
    trim_modes: ModeClassification
    trim_linear: LinearModel
    trim_description: str
    fig6: tuple[FrozenDict[Any], ...]  #: mode, paper, ours, decimals, class
    zeros: tuple[Zeros, ...]
    readings: tuple[Reading, ...]

    @property
    def largest_table5_error(self) -> FrozenDict[Any]:
        """The Table 5 row with the largest relative error (of the rows the paper gives a non-zero value)."""
        return max(self.table5, key=lambda r: abs(r["relative_error"]) if r["paper"] else 0.0)

    def closest_reading(self) -> tuple[str, float]:
        """The reading whose magnitudes are closest to the paper's claims, and its mean |difference|
        over the claimed figures in percentage points."""
        return _closest(self.readings)


def _rel(ours: float, paper: float) -> float:
    return (ours - paper) / abs(paper) if paper != 0.0 else (0.0 if ours == 0.0 else float("inf"))


def _pitch_values(lin: LinearModel) -> dict[str, float]:
    """Short-period (pair) frequency, elastic frequency and damping, and the pitch poles."""
    cls = classify_modes(lin)
    sp, el = cls.mode("pitch"), cls.mode("elastic")
    out = {"short-period frequency": float(sp.frequency or math.nan),
           "elastic frequency": float(el.frequency or math.nan),
           "elastic damping": float(el.damping_ratio if el.damping_ratio is not None else math.nan)}
    reals = sorted((s.real for s in sp.eigenvalues), reverse=True)
    if len(reals) == 2 and all(s.imag == 0.0 for s in sp.eigenvalues):
        out["unstable pitch pole"], out["stable pitch pole"] = reals
    return out


def _literal_values(lin: LinearModel) -> dict[str, float]:
    """The literal approximations on A_ss (internal units, paper coordinates).

    omega_sp^2 ~ -M_alpha/I_yy is |A[q, alpha]| (reading "M_alpha only"); the short-period 2 x 2
    block (alpha, q) and the elastic 2 x 2 block (dtau1 eta, dtau1 eta_dot) as subsystems.
    """
    A = lin.A
    ia, iq = lin.state_names.index("alpha"), lin.state_names.index("q")
    ie = [i for i, n in enumerate(lin.state_names) if "eta" in n]
    sp = A[np.ix_([ia, iq], [ia, iq])]
    el = A[np.ix_(ie, ie)]
    s = np.linalg.eigvals(sp)
    wn_sp, _ = pair_frequency(complex(s[0]), complex(s[1]))
    e = np.linalg.eigvals(el)
    wn_el, z_el = pair_frequency(complex(e[0]), complex(e[1]))
    out = {"M_alpha only: short-period frequency": math.sqrt(abs(A[iq, ia])),
           "2x2 blocks: short-period frequency": wn_sp,
           "2x2 blocks: elastic frequency": wn_el,
           "2x2 blocks: elastic damping": float(z_el if z_el is not None else math.nan)}
    if np.all(np.abs(s.imag) == 0.0):
        out["2x2 blocks: unstable pitch pole"], out["2x2 blocks: stable pitch pole"] = sorted(s.real, reverse=True)
    return out


def _pct(new: float, old: float) -> float:
    return 100.0 * (new - old) / old if old and math.isfinite(new) and math.isfinite(old) else float("nan")


def _family_reading(name: str, description: str, family: LinearFamily) -> Reading:
    base = _pitch_values(family.linear(np.ones(3)))
    values: dict[tuple[str, str, str], float] = {}
    for part, k, sign in CASES:
        new = _pitch_values(family.linear(np.array(k)))
        for q in QUANTITIES:
            if q in base and q in new:
                values[(part, sign, q)] = _pct(new[q], base[q])
    return Reading(name, description, MappingProxyType(values))


def _first_order_reading(family: LinearFamily) -> Reading:
    values: dict[tuple[str, str, str], float] = {}
    for part, k, sign in CASES:
        res = force_sensitivity(family, k, channel=None)
        for q, row in (("short-period frequency", "pitch/short period frequency"),
                       ("elastic frequency", "elastic bending frequency"),
                       ("elastic damping", "elastic bending damping ratio")):
            values[(part, sign, q)] = res.row(row).first_order_percent
        cls = res.classification
        assert cls is not None
        pitch = cls.mode("pitch")
        poles = sorted(((s.real, i) for s, i in zip(pitch.eigenvalues, pitch.indices, strict=True)), reverse=True)
        if len(poles) == 2 and pitch.is_real_pair:
            dk = np.array(k) - 1.0
            for q, (s, i) in zip(("unstable pitch pole", "stable pitch pole"), poles, strict=True):
                values[(part, sign, q)] = 100.0 * float((res.eigenvalue_derivatives[:, i] @ dk).real) / s
    return Reading("first order (AD), paper A_ss", "eigenvalue derivatives y^H dA x / y^H x times Delta k, "
                   "at the paper's point", MappingProxyType(values))


def _literal_reading(family: LinearFamily) -> list[Reading]:
    base = _literal_values(family.linear(np.ones(3)))
    m_alpha: dict[tuple[str, str, str], float] = {}
    blocks: dict[tuple[str, str, str], float] = {}
    for part, k, sign in CASES:
        new = _literal_values(family.linear(np.array(k)))
        m_alpha[(part, sign, "short-period frequency")] = _pct(new["M_alpha only: short-period frequency"],
                                                               base["M_alpha only: short-period frequency"])
        for q in QUANTITIES:
            key = f"2x2 blocks: {q}"
            if key in base and key in new:
                blocks[(part, sign, q)] = _pct(new[key], base[key])
    return [Reading("literal: omega_sp^2 ~ -M_alpha/I_yy", "sqrt(|M_alpha|/I_yy) from the scaled derivatives, "
                    "paper's point", MappingProxyType(m_alpha)),
            Reading("literal: 2x2 blocks", "short-period block (alpha, q) and elastic block (dtau1 eta, "
                    "dtau1 eta_dot) of the scaled A_ss as separate systems, paper's point", MappingProxyType(blocks))]


def reproduction(case: str | None = None) -> Reproduction:
    """Compute every number of the report (the paper's point and the Mach 8, 85,000 ft trim)."""
    vehicle = load_case(DEFAULT_CASE if case is None else case)
    fixed = build_model(vehicle, freestream="fixed")
    point = vehicle.nominal
    d = stability_derivatives(fixed, point)
    table5 = []
    for row in d.table5():
        paper = TABLE5.get(str(row["name"]))
        if paper is None:
            continue
        ours = float(row["total"])
        table5.append(frozen_mapping({"name": row["name"], "unit": row["unit"], "paper": paper[3], "ours": ours,
                                      "relative_error": _rel(ours, paper[3])}))
    paper_lin = paper_state_space(vehicle, d)
    paper_cls = classify_modes(paper_lin)
    fig6 = []
    for name, (re, im, decimals) in FIG6.items():
        s = min(paper_cls.eigenvalues, key=lambda t: abs(t - complex(re, im)))
        fig6.append(frozen_mapping({"mode": name, "paper": complex(re, im), "ours": complex(s), "decimals": decimals,
                                    "class": paper_cls.kinds[list(paper_cls.eigenvalues).index(s)]}))
    atm = build_model(vehicle, freestream="atmosphere")
    tp = require_converged(trim(atm, FlightCondition.from_mach_altitude(TRIM_MACH, TRIM_ALTITUDE_FT)))
    trim_lin = paper_coordinates(linearize(atm, tp), vehicle.elastic.dtau1)
    trim_text = (f"level trim M = {TRIM_MACH:g}, h = {TRIM_ALTITUDE_FT:,.0f} ft (US 1976): alpha = "
                 f"{math.degrees(tp.alpha):.4g} deg, delta = {math.degrees(tp.delta):.4g} deg, A_D = {tp.A_D:.4g}, "
                 f"T0 = {tp.T0:.5g} R")
    zeros = [transmission_zeros(paper_lin, [i], [o], x_cg_ft=vehicle.geometry.x_cg, g=vehicle.mass.g)
             for i, o in STANDARD_CHANNELS]
    paper_fam = paper_point_family(fixed, point, kind="paper")
    readings = [
        _family_reading("paper A_ss, parts scaled", "Eqs. 73-81 with the aero (thrust) parts of every derivative "
                        "scaled; the paper's point (in A_ss, scaling the loads and scaling only their "
                        "derivatives are the same)", paper_fam),
        _first_order_reading(paper_fam),
        _family_reading("nonlinear graph, loads scaled, point held", "exact Jacobian of f at the paper's point "
                        "with k_aero (k_thrust) scaling the whole load part", paper_point_family(fixed, point,
                                                                                              kind="nonlinear")),
        *_literal_reading(paper_fam),
        _family_reading("trim M 8 / 85 kft, point held", "exact Jacobian (atmosphere in the graph) at the trim, "
                        "loads scaled, operating point held", family_at_trim(atm, tp, kind="nonlinear")),
        _family_reading("trim M 8 / 85 kft, re-trimmed", "exact Jacobian at the trim re-solved with the scaled "
                        "loads", family_at_trim(atm, tp, kind="nonlinear", retrim=True)),
    ]
    return Reproduction(vehicle.name, tuple(table5), paper_cls, paper_lin, classify_modes(trim_lin), trim_lin,
                        trim_text, tuple(fig6), tuple(zeros), tuple(readings))


def _closest(readings: tuple[Reading, ...]) -> tuple[str, float]:
    """The reading whose magnitudes are closest to the claims (mean |difference| in percentage points)."""
    scores = []
    for r in readings:
        diffs = []
        for (part, q), claim in CLAIMS.items():
            vals = [abs(r.values.get((part, s, q), math.nan)) for s in ("-10", "+10")]
            vals = [v for v in vals if math.isfinite(v)]
            diffs.append(abs(sum(vals) / len(vals) - claim) if vals else math.inf)
        scores.append((r.name, float(np.mean(diffs))))
    return min(scores, key=lambda t: t[1])


__all__ = ["CASES", "QUANTITIES", "TRIM_ALTITUDE_FT", "TRIM_MACH", "Reading", "Reproduction", "reproduction"]
