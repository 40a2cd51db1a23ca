"""Atomic file writes: a temporary file beside the target, then a rename (docs/conventions.md).

A write that fails or is interrupted midway leaves no truncated file and never damages a
file already at the path; a missing parent directory, a directory given as the path and an
unwritable place are bad input with one clear line.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from hsv_casadi.errors import InputError

#: The longest file name most file systems take (NAME_MAX).
NAME_MAX = 255


def temp_prefix(p: Path) -> str:
    """The prefix of a temporary file beside ``p``: ``.<name>.``, the name cut short enough that
    the temporary name (prefix, 8 random characters, a suffix) still fits in NAME_MAX."""
    room = NAME_MAX - 40
    name = p.name if len(p.name.encode()) <= room else p.name.encode()[:room].decode(errors="ignore")
    return f".{name}."


def check_target(path: str | os.PathLike[str], what: str = "output path") -> Path:
    """The path, refused (InputError) when it cannot be a new or replaced regular file."""
    text = os.fspath(path)
    if not str(text).strip():
        raise InputError(f"{what}: empty path")
    p = Path(text)
    if str(text).endswith(("/", os.sep)):
        raise InputError(f"{what} {text}: ends with a path separator, so it names a directory; give a file name")
    long = next((part for part in p.parts if len(part.encode()) > NAME_MAX), None)
    if long is not None:
        raise InputError(f"{what}: {'the file name' if long == p.name else 'a directory name'} is "
                         f"{len(long.encode())} bytes long; at most {NAME_MAX}")
    parent = p.parent
    try:  # the checks themselves can fail (a path longer than the system takes, a loop of links)
        if p.is_dir():
            raise InputError(f"{what} {p}: is a directory; give a file name")
        if not parent.is_dir():
            raise InputError(f"{what} {p}: the directory {parent} does not exist")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise InputError(f"{what} {p}: the directory {parent} is not writable")
        if p.exists() and not p.is_file():
            raise InputError(f"{what} {p}: not a regular file")
    except OSError as exc:
        raise InputError(f"{what} {p}: {exc.strerror or exc}") from None
    try:  # the access check passes for root everywhere: try a temporary file beside the target
        fd, probe = tempfile.mkstemp(prefix=temp_prefix(p), suffix=".probe", dir=parent)
    except OSError as exc:
        raise InputError(f"{what} {p}: cannot write in the directory {parent} ({exc.strerror or exc})") from None
    os.close(fd)
    with contextlib.suppress(OSError):
        os.unlink(probe)
    return p


def partial_path(output: str | os.PathLike[str]) -> Path:
    """Where an interrupted run writes its partial file: ``output`` itself, unless a file is
    already there (a finished earlier run must not be replaced by a partial one): then
    ``<stem>.partial<suffix>`` beside it."""
    out = Path(output)
    return out if not out.exists() else out.with_name(f"{out.stem}.partial{out.suffix}")


def write_atomic(path: str | os.PathLike[str], write: Callable[[Path], None], what: str = "output path") -> Path:
    """Run ``write(tmp)`` on a temporary file beside ``path``, then rename it onto ``path``.

    On any failure (an exception inside ``write``, Ctrl-C) the temporary file is removed and
    ``path`` is untouched. OSErrors become one-line :class:`InputError`s.
    """
    p = check_target(path, what)
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=temp_prefix(p), suffix=".part" + p.suffix, dir=p.parent)
    except OSError as exc:
        raise InputError(f"{what} {p}: cannot write ({exc.strerror or exc})") from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        write(tmp)
        if p.exists():
            with contextlib.suppress(OSError):
                os.chmod(tmp, p.stat().st_mode & 0o777)
        else:
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, p)
    except OSError as exc:
        raise InputError(f"{what} {p}: cannot write ({exc.strerror or exc})") from exc
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
    return p
