"""Checkpoints of a sweep: every finished chunk on disk at once, so a killed sweep resumes.

The checkpoint directory sits beside the output file, ``.<output name>.<spec key>.sweep/``
(the key hashes the specification and the case, :meth:`hsv_casadi.sweep.grid.SweepSpec.key`),
so rerunning the same command finds it and a different command never mixes with it. Each
chunk is one ``.npz`` written to a temporary name and renamed (a SIGKILL mid-write leaves
no half chunk); the directory is removed once the final file is written.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from hsv_casadi.sweep.grid import SweepSpec


class CheckpointStore:
    """Finished chunks of one sweep under ``directory``."""

    def __init__(self, directory: Path) -> None:
        self.directory = Path(directory)

    @classmethod
    def beside(cls, output: str | os.PathLike[str], spec: SweepSpec) -> CheckpointStore:
        p = Path(output)
        return cls(p.parent / f".{p.name}.{spec.key()}.sweep")

    def _path(self, start: int) -> Path:
        return self.directory / f"chunk_{start:09d}.npz"

    def done(self) -> set[int]:
        """Start indices of the chunks on disk."""
        if not self.directory.is_dir():
            return set()
        return {int(p.stem.split("_")[1]) for p in self.directory.glob("chunk_*.npz")}

    def save(self, start: int, result: dict[str, np.ndarray]) -> None:
        self.directory.mkdir(exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.directory, prefix=".part_", suffix=".npz")
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, **{k: _plain(v) for k, v in result.items()})  # type: ignore[arg-type]
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self._path(start))
        finally:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)

    def load(self, start: int) -> dict[str, np.ndarray]:
        with np.load(self._path(start), allow_pickle=False) as data:
            return {k: data[k] for k in data.files}

    def remove(self) -> None:
        shutil.rmtree(self.directory, ignore_errors=True)


def _plain(v: np.ndarray) -> np.ndarray:
    """Object arrays of strings as unicode arrays (npz without pickle)."""
    a = np.asarray(v)
    return a.astype(str) if a.dtype == object else a


__all__ = ["CheckpointStore"]
