"""Reports and file output: one object renders as a table, JSON, CSV, NPZ or MATLAB file.

``--output PATH`` picks the format from the suffix (CONVENTIONS.md): ``.json``, ``.csv``,
``.npz``, ``.mat`` (scipy.io.savemat). A report that has no arrays cannot be written as
NPZ/MAT, and one without rows cannot be CSV; both are refused with a clear message.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hsv_casadi.errors import InputError

SUFFIXES = (".json", ".csv", ".npz", ".mat")


@dataclass
class Report:
    """What a command produces: a readable table, a JSON payload, CSV rows and arrays."""

    table: str
    payload: dict
    csv_header: list[str] = field(default_factory=list)
    csv_rows: list[list] = field(default_factory=list)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    error: str = ""  #: one-line reason printed on stderr when the command has no answer (exit 1)

    def json_text(self) -> str:
        return json.dumps(_jsonable(self.payload), indent=2, allow_nan=False) + "\n"

    def csv_text(self) -> str:
        if not self.csv_rows:
            raise InputError("--format/--output csv: this output has no CSV form; use json")
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(self.csv_header)
        writer.writerows(self.csv_rows)
        return buf.getvalue()

    def render(self, fmt: str) -> str:
        if fmt == "json":
            return self.json_text()
        if fmt == "csv":
            return self.csv_text()
        return self.table

    def write(self, path: str | Path) -> Path:
        if not str(path).strip():
            raise InputError("--output: empty path")
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in SUFFIXES:
            raise InputError(f"--output {path}: unknown suffix {path.suffix!r}; use one of {', '.join(SUFFIXES)}")
        if suffix in (".npz", ".mat") and not self.arrays:
            raise InputError(f"--output {path}: this output has no arrays for {suffix}; use .json or .csv")
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            if suffix == ".json":
                path.write_text(self.json_text())
            elif suffix == ".csv":
                path.write_text(self.csv_text())
            elif suffix == ".npz":
                np.savez(path, **self.arrays)
            else:
                from scipy.io import savemat

                # string arrays as cell arrays of char (MATLAB cellstr), not space-padded char matrices
                savemat(path, {k: (v.astype(object) if v.dtype.kind == "U" and v.ndim else v)
                               for k, v in ((k, np.asarray(v)) for k, v in self.arrays.items())})
        except OSError as exc:
            raise InputError(f"--output {path}: cannot write ({exc.strerror})") from exc
        return path


def _jsonable(obj):
    """Plain JSON types; non-finite floats become null (never NaN in JSON)."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def format_table(header: list[str], rows: list[list], *, floatfmt: str = "{:.6g}") -> str:
    """A plain aligned text table (right-aligned numbers)."""
    cells = [[c if isinstance(c, str) else floatfmt.format(c) for c in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) if i == 0 else h.rjust(w) for i, (h, w) in enumerate(zip(header, widths)))]
    lines.append("  ".join("-" * w for w in widths))
    for r in cells:
        lines.append("  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))))
    return "\n".join(lines)
