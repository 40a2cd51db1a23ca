"""Trim: specifications, the NLP built once per model, Newton paths, results and diagnosis.

The pipeline, one module each: :mod:`~hsv_casadi.trim.spec` (what is fixed, what is
targeted), :mod:`~hsv_casadi.trim.layout` (the solver vectors), :mod:`~hsv_casadi.trim.nlp`
(IPOPT problems and helper Functions), :mod:`~hsv_casadi.trim.newton` (fast paths),
:mod:`~hsv_casadi.trim.result` (:class:`TrimPoint`), :mod:`~hsv_casadi.trim.status`
(:class:`TrimStatus`), :mod:`~hsv_casadi.trim.diagnosis` (why a trim failed) and
:mod:`~hsv_casadi.trim.solve` (the public functions).
"""

from hsv_casadi.trim.diagnosis import RESIDUAL_TOLERANCE
from hsv_casadi.trim.result import TrimPoint, margin_definitions, margin_names, margin_units
from hsv_casadi.trim.solve import Trimmer, TrimSession, require_converged, trim, trimmer_for
from hsv_casadi.trim.spec import CONDITIONS, VARIABLES, TrimSpec, steady_spec
from hsv_casadi.trim.status import TrimStatus

__all__ = [
    "CONDITIONS",
    "RESIDUAL_TOLERANCE",
    "VARIABLES",
    "TrimPoint",
    "TrimSession",
    "TrimSpec",
    "TrimStatus",
    "Trimmer",
    "margin_definitions",
    "margin_names",
    "margin_units",
    "require_converged",
    "steady_spec",
    "trim",
    "trimmer_for",
]
