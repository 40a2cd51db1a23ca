"""The status of a trim, or of a sweep's point: one enum, one spelling each.

Every status a :class:`~hsv_casadi.trim.TrimPoint` or a sweep's Dataset carries is a member
of :class:`TrimStatus`. A ``StrEnum``, like :class:`~hsv_casadi.flight.FreestreamMode`: a member
equals its string (``TrimStatus.CONVERGED == "converged"``), and a Dataset's ``status``
variable holds the strings.
"""

from __future__ import annotations

from enum import StrEnum


class TrimStatus(StrEnum):
    """Why a point is, or is not, a trim (docs/conventions.md, "Vocabulary").

    ``CONVERGED`` is a trim; the failure kinds name the physics that stops one, the
    dominant first (:func:`hsv_casadi.trim.diagnosis.diagnose`); the last four are a sweep's.
    """

    #: the scaled residual of f is at most 1e-9 and every validity margin holds
    CONVERGED = "converged"
    #: the engine-inlet flow is not supersonic (M1 <= 1)
    INLET_SUBSONIC = "inlet-subsonic"
    #: the diffuser (and with it the inlet) unstarts: M2 cannot be held at 1 + its margin
    DIFFUSER_UNSTART = "diffuser-unstart"
    #: lift cannot carry the weight within the alpha limits (too little dynamic pressure)
    LIFT_LIMIT = "lift-limit"
    #: the combustor chokes thermally before the forces balance
    COMBUSTOR_CHOKED = "combustor-choked"
    #: the exhaust is over-expanded (Pe/P_inf at its limit)
    EXHAUST_OVER_EXPANDED = "exhaust-over-expanded"
    #: the control surface is at a deflection limit
    CONTROL_LIMIT = "control-limit"
    #: another limit (a bound or a Newtonian-surface margin) stops the trim
    LIMIT = "limit"
    #: no limit is active, but the forces cannot be balanced
    NO_BALANCE = "no-balance"
    #: the solver found no trim and no physics explains it
    NOT_CONVERGED = "not-converged"
    #: a validity sweep's point inside every validity limit
    VALID = "valid"
    #: a validity sweep's point outside a validity limit
    INVALID = "invalid"
    #: a quick sweep's point its batched path did not settle (no diagnosis run)
    UNTRIMMED = "untrimmed"
    #: a sweep's point not computed (the sweep was interrupted)
    NOT_COMPUTED = "not-computed"


__all__ = ["TrimStatus"]
