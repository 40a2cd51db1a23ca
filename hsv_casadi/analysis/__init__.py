"""Dynamic analysis of linear models: classified modes, transmission zeros, force-uncertainty
sensitivity and the one-page reproduction report (docs/analysis.md).

* :mod:`~hsv_casadi.analysis.modes`: eigenvalues, frequency, damping, eigenvectors in Fig. 6's
  display units, and the classification by participation factors;
* :mod:`~hsv_casadi.analysis.zeros`: transmission zeros from the Rosenbrock system matrix;
* :mod:`~hsv_casadi.analysis.sensitivity`: changes of poles and zeros under scaled force parts
  (k_aero, k_thrust, k_exhaust), re-evaluated and to first order by AD;
* :mod:`~hsv_casadi.analysis.report`: the numbers of the reproduction report (the page itself:
  :mod:`hsv_casadi.plots.report`).
"""

from hsv_casadi.analysis.modes import (
    DISPLAY_UNITS,
    GROUPS,
    KIND_LABELS,
    ZERO_TOLERANCE,
    ClassifiedMode,
    Mode,
    ModeClassification,
    classify_modes,
    modal_analysis,
    paper_coordinates,
    participation_factors,
)

__all__ = [
    "DISPLAY_UNITS",
    "GROUPS",
    "KIND_LABELS",
    "ZERO_TOLERANCE",
    "ClassifiedMode",
    "Mode",
    "ModeClassification",
    "classify_modes",
    "modal_analysis",
    "paper_coordinates",
    "participation_factors",
]
