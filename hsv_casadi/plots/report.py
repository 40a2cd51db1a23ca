"""The one-page reproduction report: Markdown with PNG figures (docs/analysis.md §4).

:func:`write_report` lays out the numbers of :func:`hsv_casadi.analysis.report.reproduction`
in ``report.md`` and draws the figures beside it (each file written atomically):
``modes_paper.png``, ``modes_trim.png``, ``zeros_delta_h.png`` and, with a sweep file,
``envelope.png`` (the map of :func:`hsv_casadi.plots.envelope.envelope_figure`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hsv_casadi.analysis.modes import ModeClassification, modal_analysis
from hsv_casadi.analysis.paper import CLAIMS
from hsv_casadi.analysis.report import Reading, reproduction
from hsv_casadi.errors import InputError
from hsv_casadi.output.atomic import write_atomic
from hsv_casadi.plots.envelope import envelope_figure, load_sweep, trimmed_mask
from hsv_casadi.plots.figures import save_png
from hsv_casadi.plots.modes import modes_figure, zeros_figure

if TYPE_CHECKING:
    import xarray as xr


@dataclass(frozen=True)
class ReportFiles:
    """What :func:`write_report` wrote: the page, every file, and a summary of the numbers."""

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


def _claims_table(readings: tuple[Reading, ...]) -> list[str]:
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


def _envelope(sweep: Path, directory: Path, ds: xr.Dataset) -> tuple[list[str], Path]:
    ok = trimmed_mask(ds)
    mach = np.asarray(ds["mach"].values, dtype=float)
    alt = np.asarray(ds["altitude"].values, dtype=float)
    unit = str(ds["altitude"].attrs.get("units", "ft"))
    png = save_png(envelope_figure(ds, "trimmable"), directory / "envelope.png", what="report figure")
    text = [f"{int(ok.sum())} of {ok.size} points trimmed (`{sweep.name}`: Mach {mach.min():g}–{mach.max():g}, "
            f"altitude {alt.min():g}–{alt.max():g} {unit}).", "", "![trimmable envelope](envelope.png)"]
    return text, png


def write_report(directory: str | Path, *, case: str | None = None, sweep: str | Path | None = None) -> ReportFiles:
    """Compute the reproduction and write ``report.md`` and its PNGs into ``directory`` (must exist)."""
    directory = Path(directory)
    if not directory.is_dir():
        raise InputError(f"report directory {directory}: does not exist (hsv_casadi does not create directories)")
    sweep_data = None if sweep is None else load_sweep(Path(sweep), what=f"sweep file {sweep}")  # before any write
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
    worst = rep.largest_table5_error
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
    best = rep.closest_reading()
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


__all__ = ["ReportFiles", "pct", "write_report"]
