"""The package's exceptions, one hierarchy; the CLI maps them to exit codes (docs/conventions.md).

* :class:`InputError` (a ``ValueError``): bad input, exit code 2. ``argument`` names what the
  input concerns, as the caller wrote it: a Python parameter (``"mach"``, ``"fix"``), a
  case-file key (``"geometry.forebody_angle_deg"``) or a parameter field; ``key`` the entry
  of a mapping argument (``fix={"T0": ...}``: argument ``"fix"``, key ``"T0"``). A message
  that names arguments is a template with one :class:`Arg` per placeholder: ``str(exc)``
  spells them as Python does (``fix={'T0': ...}``, ``load_factor=2``), and
  :meth:`InputError.render` lets the CLI spell them as its flags (``--fix T0``,
  ``--load-factor 2``) from one table, without reading the message.

  * :class:`UnitError`: a value whose unit is missing, unknown or of the wrong dimension;
  * :class:`ParameterError`: a parameter outside its physical range (with the range);
  * :class:`CaseFileError`: a case file that cannot be found, read or turned into a vehicle;
  * :class:`AtmosphereError`: an altitude outside the US 1976 atmosphere;
  * :class:`FreestreamModeError`: work for one freestream mode given to a model of the other.

* :class:`PhysicsError` (a ``RuntimeError``): the model has no valid answer here, exit code 1.
* :class:`ExecutionError` (a ``RuntimeError``): the work could not be carried out where it was
  sent (a Dask scheduler that went away), exit code 1.
* :class:`Interrupted` (a ``KeyboardInterrupt``): Ctrl-C during long work that saved what it had.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any


class _NoValue:
    def __repr__(self) -> str:
        return "NO_VALUE"

    def __reduce__(self) -> str:  # one object, also after pickling
        return "NO_VALUE"


#: ``Arg.value`` when the message shows no value
NO_VALUE: Any = _NoValue()


@dataclass(frozen=True)
class Arg:
    """One argument a message names, filled into its template's placeholder.

    ``argument`` the Python parameter (``"fix"``), ``key`` the entry of a mapping argument
    (``"T0"``), ``value`` what was given, when the message shows it. ``form`` is how Python
    writes an entry: ``"index"`` ``fix['T0']``, ``"entry"`` ``fix={'T0': ...}``, ``"tuple"``
    ``free=('q',)``, ``"bare"`` the key alone (``alpha`` among the operating point's
    entries). ``fmt`` formats the value (default: ``repr`` in Python, ``str`` on the command
    line); ``shown`` replaces the value on the command line when it is written otherwise
    there (``flight_path=0.05 rad (2.86 deg)`` is ``--flight-path 2.86deg``).
    """

    argument: str
    key: str | None = None
    value: Any = NO_VALUE
    form: str = "index"
    fmt: str = ""
    shown: str | None = None

    def python(self) -> str:
        """The argument as a Python call writes it."""
        if self.key is None:
            name = self.argument
        elif self.form == "bare":
            name = self.key
        elif self.form == "entry":
            name = f"{self.argument}={{{self.key!r}: ...}}"
        elif self.form == "tuple":
            name = f"{self.argument}=({self.key!r},)"
        else:
            name = f"{self.argument}[{self.key!r}]"
        if self.value is NO_VALUE:
            return name
        return f"{name}={format(self.value, self.fmt) if self.fmt else repr(self.value)}"

    def value_text(self) -> str | None:
        """The value as the command line writes it (None: the message shows none)."""
        if self.shown is not None:
            return self.shown
        if self.value is NO_VALUE:
            return None
        return format(self.value, self.fmt) if self.fmt else str(self.value)


def literal(text: str) -> str:
    """``text`` (user input) put into a template as it is: its braces doubled."""
    return text.replace("{", "{{").replace("}", "}}")


_FIRST: Any = object()


def _restore(cls: type[BaseException], args: tuple[Any, ...], state: dict[str, Any]) -> BaseException:
    exc = cls.__new__(cls)
    exc.args = args
    exc.__dict__.update(state)
    return exc


class InputError(ValueError):
    """An argument the user gave is malformed or contradictory (exit code 2).

    ``argument``: the Python parameter, case-file key or parameter field concerned (None when
    the message concerns no single one; by default the first of ``names``); ``key``: the entry
    of a mapping argument, if any. With ``names``, ``message`` is a template with one
    placeholder (``{0}``, ``{1}``, ...) per :class:`Arg`.
    """

    def __init__(self, message: str, *names: Arg, argument: str | None = _FIRST,
                 key: str | None = _FIRST) -> None:
        self.template = message
        self.names = names
        super().__init__(message.format(*(a.python() for a in names)) if names else message)
        first = names[0] if names else None
        self.argument = (first.argument if first else None) if argument is _FIRST else argument
        self.key = (first.key if first else None) if key is _FIRST else key

    def render(self, spell: Callable[[Arg], str]) -> str:
        """The message with each named argument spelled by ``spell`` (the CLI: as its flag)."""
        return self.template.format(*(spell(a) for a in self.names)) if self.names else str(self)

    def __reduce__(self) -> tuple[Any, ...]:  # keyword-only fields survive a process pool
        return _restore, (type(self), self.args, dict(self.__dict__))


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
        super().__init__(message, argument=argument, key=None)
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

    def __reduce__(self) -> tuple[Any, ...]:
        return _restore, (type(self), self.args, dict(self.__dict__))


class ExecutionError(RuntimeError):
    """The work could not be carried out where it was sent (a Dask scheduler went away), exit
    code 1; the message says what was kept and how to resume."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during long work that saved what it had: the message says what and how to resume."""


__all__ = ["Arg", "AtmosphereError", "CaseFileError", "ExecutionError", "FreestreamModeError", "InputError",
           "Interrupted", "ParameterError", "PhysicsError", "UnitError", "literal"]
