"""The package's exceptions, one hierarchy; the CLI maps them to exit codes (docs/conventions.md).

* :class:`InputError` (a ``ValueError``): bad input, exit code 2. ``argument`` names what the
  input concerns, as the caller wrote it: a Python parameter (``"mach"``, ``"fix"``), a
  case-file key (``"geometry.forebody_angle_deg"``) or a parameter field; ``key`` the entry
  of a mapping argument (``fix={"T0": ...}``: argument ``"fix"``, key ``"T0"``). The CLI maps
  ``argument`` to its flag with a table, not by reading the message.

  * :class:`UnitError`: a value whose unit is missing, unknown or of the wrong dimension;
  * :class:`ParameterError`: a parameter outside its physical range (with the range);
  * :class:`CaseFileError`: a case file that cannot be found, read or turned into a vehicle;
  * :class:`AtmosphereError`: an altitude outside the US 1976 atmosphere;
  * :class:`FreestreamModeError`: work for one freestream mode given to a model of the other.

* :class:`PhysicsError` (a ``RuntimeError``): the model has no valid answer here, exit code 1.
* :class:`Interrupted` (a ``KeyboardInterrupt``): Ctrl-C during long work that saved what it had.
"""

from __future__ import annotations


class InputError(ValueError):
    """An argument the user gave is malformed or contradictory (exit code 2).

    ``argument``: the Python parameter, case-file key or parameter field concerned (None when
    the message concerns no single one); ``key``: the entry of a mapping argument, if any.
    """

    def __init__(self, message: str, *, argument: str | None = None, key: str | None = None) -> None:
        super().__init__(message)
        self.argument = argument
        self.key = key


class UnitError(InputError):
    """A value whose unit is missing, unknown or of the wrong dimension (``argument``: what was read)."""


class ParameterError(InputError):
    """A parameter outside its physical range; the message names it and the range.

    ``argument`` is the parameter's name (``geometry.length``); ``value``, ``low``, ``high`` and
    ``unit`` (internal) let a caller restate the range in the units the user wrote, and
    ``reason`` is the message without its leading ``name = value`` (the case-file loader puts
    the key and the value as written in front of it).
    """

    def __init__(self, message: str, *, argument: str | None = None, reason: str = "", value: float | None = None,
                 low: float | None = None, high: float | None = None, unit: str = "") -> None:
        super().__init__(message, argument=argument)
        self.reason = reason or message
        self.value, self.low, self.high, self.unit = value, low, high, unit


class CaseFileError(InputError):
    """A case file that cannot be found, read or turned into a valid vehicle (one-line message).

    ``argument`` is the offending key (``geometry.forebody_angle_deg``) when there is one.
    """


class AtmosphereError(InputError):
    """An altitude outside the range of the standard atmosphere; the message names it and the range."""


class FreestreamModeError(InputError):
    """A model built for one freestream mode was given work for the other (exit code 2).

    The message says which model to build instead (``build_model(vehicle, freestream=...)``).
    """


class PhysicsError(RuntimeError):
    """The model has no valid answer at this point: the physics is out of range (exit code 1).

    ``limit`` names the physical limit (e.g. ``"combustor thermal choking"``).
    """

    def __init__(self, message: str, limit: str = "") -> None:
        super().__init__(message)
        self.limit = limit


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during long work that saved what it had: the message says what and how to resume."""


__all__ = ["AtmosphereError", "CaseFileError", "FreestreamModeError", "InputError", "Interrupted", "ParameterError",
           "PhysicsError", "UnitError"]
