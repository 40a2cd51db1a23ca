"""Exceptions shared by the package; the CLI maps them to exit codes (docs/conventions.md).

Bad input (exit code 2) raises a ``ValueError`` subclass: ``InputError`` here, and
``UnitError``, ``ParameterError``, ``CaseFileError``, ``AtmosphereError`` in their modules.
A computation with no answer (exit code 1) raises ``PhysicsError``.
"""

from __future__ import annotations


class InputError(ValueError):
    """An argument the user gave is malformed or contradictory (exit code 2).

    ``argument`` names the offending Python parameter or case-file key (``"dt"``, ``"params"``;
    empty where no single one is at fault), so a caller maps it without parsing the message.
    """

    def __init__(self, message: str, argument: str = "") -> None:
        super().__init__(message)
        self.argument = argument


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
