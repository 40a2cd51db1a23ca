"""Checkpoints of a sweep: every finished chunk on disk at once, so a killed sweep resumes.

The checkpoint directory sits beside the output file, ``.<output stem>.<spec key>.sweep/``
(the key hashes the specification and the case, :meth:`hsv_casadi.sweep.grid.SweepSpec.key`),
so rerunning the same command finds it, whatever the output's suffix (a killed ``.nc`` run
resumes as ``.npz``), and a different command never mixes with it. A stem too long for one
file name is shortened and hashed. Each chunk is one ``.npz`` written to a temporary name and
renamed (a SIGKILL mid-write leaves no half chunk); a chunk that cannot be read back (damaged
on disk, from another version) is named, discarded and computed again. The directory is
removed once the final file is written.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import Protocol

import numpy as np

from hsv_casadi.errors import InputError
from hsv_casadi.output.atomic import NAME_MAX


class Keyed(Protocol):
    """A specification whose key names its checkpoints (a sweep's, a Monte Carlo's)."""

    def key(self) -> str: ...


class CheckpointError(InputError):
    """A checkpoint cannot be saved (full or read-only disk): exit 2, finished chunks kept."""


class CheckpointStore:
    """Finished chunks of one sweep under ``directory``."""

    def __init__(self, directory: Path) -> None:
        self.directory = Path(directory)

    @classmethod
    def beside(cls, output: str | os.PathLike[str], spec: Keyed) -> CheckpointStore:
        p = Path(output)
        name = f".{p.stem}.{spec.key()}.sweep"
        if len(name.encode()) > NAME_MAX:
            digest = hashlib.sha256(p.stem.encode()).hexdigest()[:12]
            name = f".{p.stem[:120]}-{digest}.{spec.key()}.sweep"
        return cls(p.parent / name)

    def _path(self, start: int) -> Path:
        return self.directory / f"chunk_{start:09d}.npz"

    def done(self) -> set[int]:
        """Start indices of the chunks on disk."""
        if not self.directory.is_dir():
            return set()
        out = set()
        for p in self.directory.glob("chunk_*.npz"):
            with contextlib.suppress(IndexError, ValueError):
                out.add(int(p.stem.split("_")[1]))
        return out

    def save(self, start: int, result: dict[str, np.ndarray]) -> None:
        """Write one chunk atomically; a full or read-only disk is one :class:`CheckpointError`."""
        tmp = None
        try:
            self.directory.mkdir(exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self.directory, prefix=".part_", suffix=".npz")
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **{k: _plain(v) for k, v in result.items()})  # type: ignore[arg-type]
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self._path(start))
        except OSError as exc:
            kept = len(self.done())
            raise CheckpointError(
                f"cannot save a checkpoint in {self.directory} ({exc.strerror or exc}); the {kept} finished "
                "chunks there are kept: make room (or fix the permissions) and rerun the same command to "
                "resume") from None
        finally:
            if tmp is not None:
                with contextlib.suppress(OSError):
                    os.unlink(tmp)

    def load(self, start: int, stop: int | None = None) -> dict[str, np.ndarray]:
        """One chunk; :class:`DamagedChunk` when it cannot be read back or does not hold the
        points [start, stop)."""
        path = self._path(start)
        try:
            with np.load(path, allow_pickle=False) as data:
                out = {k: data[k] for k in data.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as exc:
            raise DamagedChunk(path, str(exc) or type(exc).__name__) from None
        index = out.get("index")
        n = len(index) if index is not None else -1
        if index is None or (stop is not None and not np.array_equal(index, np.arange(start, stop))) or \
                any(np.shape(v)[:1] != (n,) for v in out.values()):
            raise DamagedChunk(path, "its points do not match the sweep")
        return out

    def discard(self, start: int) -> None:
        with contextlib.suppress(OSError):
            self._path(start).unlink()

    def remove(self) -> None:
        shutil.rmtree(self.directory, ignore_errors=True)


class DamagedChunk(Exception):
    """A checkpoint chunk that cannot be used; the runner discards and recomputes it."""

    def __init__(self, path: Path, why: str) -> None:
        super().__init__(f"checkpoint {path} is damaged ({why}); discarded, computing its points again")
        self.path = path


def _plain(v: np.ndarray) -> np.ndarray:
    """Object arrays of strings as unicode arrays (npz without pickle)."""
    a = np.asarray(v)
    return a.astype(str) if a.dtype == object else a


__all__ = ["CheckpointError", "CheckpointStore", "DamagedChunk"]
