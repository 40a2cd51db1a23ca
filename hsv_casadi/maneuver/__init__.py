"""Maneuvers as data: a start trim, reference signals for h, V and gamma, a duration and a sample time.

* :mod:`~hsv_casadi.maneuver.signals`: steps, ramps, rate-limited first-order filters, and the
  altitude of constant dynamic pressure along a speed reference;
* :mod:`~hsv_casadi.maneuver.definition`: :class:`Maneuver` (``reference(t) -> {"h", "V"}``) and
  :func:`step_maneuver`, a climb and an acceleration from a trim;
* :mod:`~hsv_casadi.maneuver.file`: ``load_maneuver(name_or_path)``, the TOML files of
  ``trim_cases/maneuvers/``.

User documentation: docs/simulate.md.
"""

from hsv_casadi.maneuver.definition import OBJECTIVES, STEP_SHAPES, Maneuver, step_maneuver
from hsv_casadi.maneuver.file import list_maneuvers, load_maneuver
from hsv_casadi.maneuver.signals import SHAPES, SIGNALS, ConstantDynamicPressure, Reference, Signal

__all__ = ["OBJECTIVES", "SHAPES", "SIGNALS", "STEP_SHAPES", "ConstantDynamicPressure", "Maneuver", "Reference",
           "Signal", "list_maneuvers", "load_maneuver", "step_maneuver"]
