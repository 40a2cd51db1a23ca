"""The ``cache`` command: the code-generation cache shown (``--info``, the default) or emptied
(``--clear``); docs/conventions.md, "Generated-C cache"."""

from __future__ import annotations

import argparse
from typing import Any

from hsv_casadi.codegen import cache_info, clear_cache
from hsv_casadi.output.report import Report, format_table


def cmd_cache(args: argparse.Namespace) -> tuple[Report, int]:
    removed = clear_cache() if args.clear else None
    info = cache_info()
    rows = [["directory", info["directory"]], ["libraries", info["libraries"]],
            ["size", f"{info['bytes'] / 2**20:.1f} MB"], ["size bound", f"{info['limit_bytes'] / 2**20:.0f} MB"]]
    if removed is not None:
        rows.insert(0, ["removed", f"{removed} libraries"])
    payload: dict[str, Any] = {"directory": info["directory"], "libraries": info["libraries"],
                               "size_bytes": info["bytes"], "limit_bytes": info["limit_bytes"]}
    if removed is not None:
        payload["removed_libraries"] = removed
    return Report(format_table(["code-generation cache", ""], rows), payload), 0


__all__ = ["cmd_cache"]
