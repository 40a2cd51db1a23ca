"""Reports and file output: one object renders as a table, JSON, CSV, NPZ or MATLAB file.

:meth:`Report.write` picks the format from the path's suffix (docs/conventions.md):
``.json``, ``.csv``, ``.npz``, ``.mat`` (scipy.io.savemat), written atomically
(:mod:`hsv_casadi.output.atomic`). A report that has no arrays cannot be written as NPZ/MAT,
and one without rows cannot be CSV; both are refused with a clear message.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hsv_casadi.errors import InputError
from hsv_casadi.output.atomic import check_target, write_atomic

SUFFIXES = (".json", ".csv", ".npz", ".mat")


@dataclass
class Report:
    """What a command produces: a readable table, a JSON payload, CSV rows and arrays."""

    table: str
    payload: dict[str, Any]
    csv_header: list[str] = field(default_factory=list)
    csv_rows: list[list[Any]] = field(default_factory=list)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    error: str = ""  #: one-line reason printed on stderr when the command has no answer (exit 1)

    def json_text(self) -> str:
        return json.dumps(jsonable(self.payload), indent=2, allow_nan=False) + "\n"

    def csv_text(self) -> str:
        if not self.csv_rows:
            raise InputError("csv: this output has no CSV form; use json")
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

    def check_path(self, path: str | Path, what: str = "output path") -> Path:
        """Refuse (InputError) a path this report cannot be written to, before any work; the
        message starts with ``what`` (the CLI: ``--output``)."""
        p = check_target(path, what)
        suffix = p.suffix.lower()
        if suffix not in SUFFIXES:
            raise InputError(f"{what} {p}: unknown suffix {p.suffix!r}; use one of {', '.join(SUFFIXES)}")
        if suffix in (".npz", ".mat") and not self.arrays:
            raise InputError(f"{what} {p}: this output has no arrays for {suffix}; use .json or .csv")
        if suffix == ".csv" and not self.csv_rows:
            raise InputError(f"{what} {p}: this output has no CSV form; use .json")
        return p

    def write(self, path: str | Path, what: str = "output path") -> Path:
        """Write the report atomically, its format from the suffix (errors start with ``what``)."""
        p = self.check_path(path, what)
        suffix = p.suffix.lower()

        def dump(tmp: Path) -> None:
            if suffix == ".json":
                tmp.write_text(self.json_text())
            elif suffix == ".csv":
                tmp.write_text(self.csv_text())
            elif suffix == ".npz":
                with open(tmp, "wb") as fh:
                    np.savez(fh, **self.arrays)  # type: ignore[arg-type]  # numpy stub: **kwds could be allow_pickle
            else:
                from scipy.io import savemat  # 50 ms to import: kept off every CLI start (--help)

                # string arrays as cell arrays of char (MATLAB cellstr), not space-padded char matrices
                savemat(tmp, {k: (v.astype(object) if v.dtype.kind == "U" and v.ndim else v)
                              for k, v in ((k, np.asarray(v)) for k, v in self.arrays.items())})

        return write_atomic(p, dump, what)


def jsonable(obj: Any) -> Any:
    """Plain JSON types; non-finite floats become null (never NaN in JSON)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def format_table(header: list[str], rows: list[list[Any]], *, floatfmt: str = "{:.6g}") -> str:
    """A plain aligned text table (right-aligned numbers)."""
    cells = [[c if isinstance(c, str) else floatfmt.format(c) for c in row] for row in rows]
    widths = [max(len(h), *(len(r[i]) for r in cells)) if cells else len(h) for i, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) if i == 0 else h.rjust(w)
                       for i, (h, w) in enumerate(zip(header, widths, strict=True)))]
    lines.append("  ".join("-" * w for w in widths))
    for r in cells:
        lines.append("  ".join(c.ljust(w) if i == 0 else c.rjust(w)
                               for i, (c, w) in enumerate(zip(r, widths, strict=True))))
    return "\n".join(lines)


__all__ = ["SUFFIXES", "Report", "format_table", "jsonable"]
