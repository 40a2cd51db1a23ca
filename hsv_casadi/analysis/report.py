"""The one-page reproduction report: Markdown with PNG figures (docs/analysis.md §4).

:func:`reproduction` computes every number of the page through the public API; :func:`write_report`
lays them out in ``report.md`` and draws the figures beside it (each file written atomically):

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
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hsv_casadi.analysis.modes import ModeClassification, classify_modes, modal_analysis, pair_frequency
from hsv_casadi.analysis.paper import CLAIMS, FIG6, TABLE5
from hsv_casadi.analysis.sensitivity import (
    LinearFamily,
    family_at_trim,
    force_sensitivity,
    paper_point_family,
)
from hsv_casadi.analysis.zeros import STANDARD_CHANNELS, Zeros, transmission_zeros
from hsv_casadi.errors import InputError
from hsv_casadi.linearize import LinearModel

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
    values: dict[tuple[str, str, str], float]


@dataclass(frozen=True)
class Reproduction:
    """Every number of the report, from the API."""

    case: str
    table5: list[dict[str, Any]]
    paper_modes: ModeClassification
    paper_linear: LinearModel
    trim_modes: ModeClassification
    trim_linear: LinearModel
    trim_description: str
    fig6: list[dict[str, Any]]
    zeros: list[Zeros]
    readings: list[Reading]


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
    values = {}
    for part, k, sign in CASES:
        new = _pitch_values(family.linear(np.array(k)))
        for q in QUANTITIES:
            if q in base and q in new:
                values[(part, sign, q)] = _pct(new[q], base[q])
    return Reading(name, description, values)


def _first_order_reading(family: LinearFamily) -> Reading:
    values = {}
    for part, k, sign in CASES:
        res = force_sensitivity(family, k, channel=None)
        for q, row in (("short-period frequency", "pitch/short period frequency"),
                       ("elastic frequency", "elastic bending frequency"),
                       ("elastic damping", "elastic bending damping ratio")):
            values[(part, sign, q)] = res.row(row).first_order_percent
        cls = res.classification
        assert cls is not None
        pitch = cls.mode("pitch")
        poles = sorted(((s.real, i) for s, i in zip(pitch.eigenvalues, pitch.indices)), reverse=True)
        if len(poles) == 2 and pitch.is_real_pair:
            dk = np.array(k) - 1.0
            for q, (s, i) in zip(("unstable pitch pole", "stable pitch pole"), poles):
                values[(part, sign, q)] = 100.0 * float((res.eigenvalue_derivatives[:, i] @ dk).real) / s
    return Reading("first order (AD), paper A_ss", "eigenvalue derivatives y^H dA x / y^H x times Delta k, "
                   "at the paper's point", values)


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
                    "paper's point", m_alpha),
            Reading("literal: 2x2 blocks", "short-period block (alpha, q) and elastic block (dtau1 eta, "
                    "dtau1 eta_dot) of the scaled A_ss as separate systems, paper's point", blocks)]


def reproduction(case: str | None = None) -> Reproduction:
    """Compute every number of the report (the paper's point and the Mach 8, 85,000 ft trim)."""
    import hsv_casadi as hsv
    from hsv_casadi.analysis.modes import paper_coordinates
    from hsv_casadi.case_file import DEFAULT_CASE

    vehicle = hsv.load_case(DEFAULT_CASE if case is None else case)
    fixed = hsv.build_model(vehicle, freestream="fixed")
    point = vehicle.nominal
    d = hsv.stability_derivatives(fixed, point)
    table5 = []
    for row in d.table5():
        paper = TABLE5.get(str(row["name"]))
        if paper is None:
            continue
        ours = float(row["total"])
        table5.append({"name": row["name"], "unit": row["unit"], "paper": paper[3], "ours": ours,
                       "relative_error": _rel(ours, paper[3])})
    paper_lin = hsv.paper_state_space(vehicle, d)
    paper_cls = classify_modes(paper_lin)
    fig6 = []
    for name, (re, im, decimals) in FIG6.items():
        s = min(paper_cls.eigenvalues, key=lambda t: abs(t - complex(re, im)))
        fig6.append({"mode": name, "paper": complex(re, im), "ours": complex(s), "decimals": decimals,
                     "class": paper_cls.kinds[list(paper_cls.eigenvalues).index(s)]})
    atm = hsv.build_model(vehicle, freestream="atmosphere")
    tp = hsv.require_converged(hsv.trim(atm, hsv.FlightCondition.from_mach_altitude(TRIM_MACH, TRIM_ALTITUDE_FT)))
    trim_lin = paper_coordinates(hsv.linearize(atm, tp), vehicle.elastic.dtau1)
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
    return Reproduction(vehicle.name, table5, paper_cls, paper_lin, classify_modes(trim_lin), trim_lin, trim_text,
                        fig6, zeros, readings)


@dataclass(frozen=True)
class ReportFiles:
    page: Path
    files: tuple[Path, ...]
    summary: dict[str, Any] = field(default_factory=dict)


def pct(v: float) -> str:
    """A percentage as printed in the page."""
    return "–" if not math.isfinite(v) else f"{v:+.2f}"


def _num(v: float) -> str:
    return f"{v:.6g}"


def _pole(s: complex) -> str:
    return f"{s.real:.4g} ± j{abs(s.imag):.4g}" if s.imag else f"{s.real:.4g}"


def _modes_table(cls: ModeClassification) -> list[str]:
    lines = ["| class | poles [rad/s] | frequency [rad/s] | ζ | frequency definition |", "|---|---|---|---|---|"]
    for m in cls.modes:
        poles = ", ".join(_pole(s) for s in m.eigenvalues if s.imag >= 0.0)
        freq = "–" if m.frequency is None else f"{m.frequency:.4g}"
        zeta = "–" if m.damping_ratio is None else f"{m.damping_ratio:.4g}"
        definition = m.frequency_definition.replace("|", "\\|")  # a literal | inside a Markdown table cell
        lines.append(f"| {m.label} | {poles} | {freq} | {zeta} | {definition} |")
    return lines


def _claims_table(readings: list[Reading]) -> list[str]:
    cols = [("aero", "short-period frequency"), ("aero", "elastic frequency"), ("aero", "elastic damping"),
            ("thrust", "short-period frequency"), ("thrust", "unstable pitch pole"), ("thrust", "stable pitch pole")]
    head = "| reading | " + " | ".join(f"{q} ({p} ∓10 %)" for p, q in cols) + " |"
    lines = [head, "|---|" + "---|" * len(cols)]
    claim = [f"{CLAIMS[c]:g}" if c in CLAIMS else "–" for c in cols]
    lines.append("| **paper's claim** (magnitude) | " + " | ".join(claim) + " |")
    for r in readings:
        cells = []
        for p, q in cols:
            lo, hi = r.values.get((p, "-10", q), math.nan), r.values.get((p, "+10", q), math.nan)
            cells.append(f"{pct(lo)} / {pct(hi)}")
        lines.append(f"| {r.name} | " + " | ".join(cells) + " |")
    return lines


def _read_sweep(sweep: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """(trimmed mask over altitude x Mach, Mach, altitude, altitude unit) of a sweep file, or a
    one-line InputError: checked before the report writes anything."""
    try:
        import xarray as xr
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise InputError("sweep file: reading it needs xarray: pip install 'hsv-casadi[sweep]'") from exc
    try:
        ds = xr.open_dataset(sweep)
    except (OSError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"sweep file {sweep}: cannot read it as a NetCDF sweep file ({first})") from None
    with ds:
        if "status" not in ds or not {"mach", "altitude"} <= set(ds["status"].dims):
            raise InputError(f"sweep file {sweep}: needs a variable 'status' over the dimensions mach and altitude")
        status = ds["status"].transpose("altitude", "mach", ...)
        values = np.asarray(status.values)
        if values.ndim != 2:
            raise InputError(f"sweep file {sweep}: 'status' must have only the dimensions mach and altitude")
        if values.dtype.kind in "USO":
            ok = np.vectorize(lambda s: (s.decode() if isinstance(s, bytes) else str(s)) == "converged")(values)
        else:
            raise InputError(f"sweep file {sweep}: 'status' must hold the status strings ('converged', ...)")
        mach = np.asarray(ds["mach"].values, dtype=float)
        alt = np.asarray(ds["altitude"].values, dtype=float)
        unit = str(ds["altitude"].attrs.get("units", "ft"))
    return ok, mach, alt, unit


def _envelope(sweep: Path, directory: Path, data: tuple[np.ndarray, np.ndarray, np.ndarray, str]
              ) -> tuple[list[str], Path]:
    from hsv_casadi.plots.modes import _figure, save_png

    ok, mach, alt, unit = data
    fig = _figure(7.0, 5.0)
    ax = fig.add_subplot(1, 1, 1)
    ax.pcolormesh(mach, alt, ok.astype(float), shading="nearest", cmap="RdYlGn", vmin=0.0, vmax=1.0)
    ax.set_xlabel("Mach number")
    ax.set_ylabel(f"altitude [{unit}]")
    ax.set_title(f"trimmable envelope (green: converged), {int(ok.sum())} of {ok.size} points")
    fig.tight_layout()
    png = save_png(fig, directory / "envelope.png", what="report figure")
    text = [f"{int(ok.sum())} of {ok.size} points trimmed (`{sweep.name}`: Mach {mach.min():g}–{mach.max():g}, "
            f"altitude {alt.min():g}–{alt.max():g} {unit}).", "", "![trimmable envelope](envelope.png)"]
    return text, png


def write_report(directory: str | Path, *, case: str | None = None, sweep: str | Path | None = None) -> ReportFiles:
    """Compute the reproduction and write ``report.md`` and its PNGs into ``directory`` (must exist)."""
    from hsv_casadi.output.atomic import write_atomic
    from hsv_casadi.plots.modes import modes_figure, save_png, zeros_figure

    directory = Path(directory)
    if not directory.is_dir():
        raise InputError(f"report directory {directory}: does not exist (hsv_casadi does not create directories)")
    sweep_data = None if sweep is None else _read_sweep(Path(sweep))  # refused before anything is written
    rep = reproduction(case)
    units = modal_analysis(rep.paper_linear)[0].display_units
    theta = next(z for z in rep.zeros if z.outputs == ("theta",))
    files = [
        save_png(modes_figure(rep.paper_modes, units, title="paper's point, A_ss of Eqs. 73-81 (compare Fig. 6); "
                              "o: zeros of delta -> theta", zeros=theta), directory / "modes_paper.png",
                 what="report figure"),
        save_png(modes_figure(rep.trim_modes, units, title=f"exact Jacobian at the {rep.trim_description}"),
                 directory / "modes_trim.png", what="report figure"),
        save_png(zeros_figure(rep.paper_modes, next(z for z in rep.zeros if z.outputs == ("h",)),
                              title="delta -> h at the paper's point"), directory / "zeros_delta_h.png",
                 what="report figure"),
    ]
    worst = max(rep.table5, key=lambda r: abs(r["relative_error"]) if r["paper"] else 0.0)
    md = [f"# hsv_casadi reproduction of Chavez & Schmidt (1994): case `{rep.case}`", "",
          "Every number on this page is computed by hsv_casadi's API (`hsv_casadi.analysis.report.reproduction`); "
          "units are the paper's (docs/conventions.md §3). Eigenvalues in rad/s.", "",
          "## 1. Table 5: total stability and control derivatives", "",
          f"Largest relative error: {worst['name']} {100 * worst['relative_error']:+.3f} %.", "",
          "| derivative | unit | paper | ours | relative error [%] |", "|---|---|---|---|---|"]
    for r in rep.table5:
        err = "–" if r["paper"] == 0.0 else f"{100 * r['relative_error']:+.3f}"
        md.append(f"| {r['name']} | {r['unit']} | {_num(r['paper'])} | {_num(r['ours'])} | {err} |")
    md += ["", "## 2. Open-loop modes against Fig. 6", "",
           "| Fig. 6 | paper [rad/s] | ours [rad/s] | class |", "|---|---|---|---|"]
    for f in rep.fig6:
        md.append(f"| {f['mode']} | {_pole(f['paper'])} | {_pole(f['ours'])} | {f['class']} |")
    md += ["", "Classified at the paper's point (A_ss of Eqs. 73-81):", "", *_modes_table(rep.paper_modes), "",
           "![modes at the paper's point](modes_paper.png)", "",
           f"Classified at the {rep.trim_description} (exact Jacobian, atmosphere in the graph):", "",
           *_modes_table(rep.trim_modes), "", "![modes at the trim](modes_trim.png)", "",
           "## 3. Transmission zeros at the paper's point", "",
           "From the Rosenbrock system matrix; nz is the normal load factor at the mass centre, "
           "(V0/g)(q − α̇). RHP: right half plane (non-minimum phase); 'cancels' marks a decoupling zero.", "",
           "| channel | zeros [rad/s] | non-minimum phase |", "|---|---|---|"]
    for z in rep.zeros:
        text = ", ".join(_pole(x.value) + (" (RHP)" if x.right_half_plane else "") + (" (cancels)" if x.cancels_pole
                                                                                     else "")
                         for x in z.zeros if x.value.imag >= 0.0)
        md.append(f"| {z.channel} | {text or 'none'} | {'yes' if z.non_minimum_phase else 'no'} |")
    md += ["", "![zeros of delta -> h](zeros_delta_h.png)", "",
           "## 4. Force-uncertainty sensitivity beside the paper's claims", "",
           "Percent change for k = 0.9 / k = 1.1 of the aerodynamic (thrust) load parts. Short-period frequency: "
           "sqrt(|s1 s2|) of the pitch pair; elastic frequency and damping: ω_n and ζ of the bending pair. "
           "The paper's claims are quoted as magnitudes for 'a 10 % change'.", "",
           *_claims_table(rep.readings), "", "Readings:", ""]
    md += [f"* **{r.name}**: {r.description}." for r in rep.readings]
    best = _closest(rep.readings)
    md += ["", f"No reading reproduces the claims: the closest, {best[0]}, is off by {best[1]:.1f} percentage "
           "points on average over the four claimed figures." if best[1] > 2.0 else
           f"The reading {best[0]} reproduces the claims within {best[1]:.1f} percentage points on average.", ""]
    if sweep is not None:
        assert sweep_data is not None
        envelope, png = _envelope(Path(sweep), directory, sweep_data)
        files.append(png)
        md += ["## 5. Trimmable envelope", "", *envelope, ""]
    page = directory / "report.md"
    content = "\n".join(md) + "\n"

    def dump(tmp: Path) -> None:
        tmp.write_text(content, encoding="utf-8")

    write_atomic(page, dump, what="report page")
    summary = {"largest_table5_error": {"name": worst["name"], "relative_error": worst["relative_error"]},
               "closest_reading": best[0], "closest_reading_mean_abs_difference_pp": best[1]}
    return ReportFiles(page, tuple(files), summary)


def _closest(readings: list[Reading]) -> tuple[str, float]:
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
