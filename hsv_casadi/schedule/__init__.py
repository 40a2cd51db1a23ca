"""Scheduled models from sweeps: trims and Jacobians as CasADi interpolants (docs/schedule.md).

:func:`schedule` (also ``hsv.schedule``) builds a :class:`Schedule` from trim sweeps over
Mach x altitude or Mach x dynamic pressure; the pieces are
:mod:`~hsv_casadi.schedule.variables` (the scheduling variables of a state),
:mod:`~hsv_casadi.schedule.table` (a sweep's Dataset as node values and the mask of trimmed
nodes), :mod:`~hsv_casadi.schedule.interpolation` (the CasADi Function),
:mod:`~hsv_casadi.schedule.result` (:class:`Schedule`, :class:`ScheduledPoint`, files) and
:mod:`~hsv_casadi.schedule.build` (the sweeps).
"""

from __future__ import annotations

from hsv_casadi.schedule.build import DEFAULT_ALTITUDE, DEFAULT_DYNAMIC_PRESSURE, DEFAULT_MACH, schedule
from hsv_casadi.schedule.interpolation import METHODS, OUTPUTS
from hsv_casadi.schedule.result import Schedule, ScheduledPoint
from hsv_casadi.schedule.variables import MACH_ALTITUDE, MACH_DYNAMIC_PRESSURE, schedule_variable

__all__ = ["DEFAULT_ALTITUDE", "DEFAULT_DYNAMIC_PRESSURE", "DEFAULT_MACH", "MACH_ALTITUDE", "MACH_DYNAMIC_PRESSURE",
           "METHODS", "OUTPUTS", "Schedule", "ScheduledPoint", "schedule", "schedule_variable"]
