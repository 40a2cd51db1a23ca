"""The ``cache`` command: the code-generation cache shown (``--info``, the default) or emptied
(``--clear``); docs/conventions.md, "Generated-C cache"."""

from __future__ import annotations

import argparse
from typing import Any

from hsv_casadi.cli.options import add_output_options
from hsv_casadi.codegen import cache_info, clear_cache
from hsv_casadi.output.report import Report, format_table


def add_cache_command(sub: Any) -> None:
    c = sub.add_parser("cache", help="show or empty the cache of compiled generated C",
                       description="The compiled C libraries of the model's Functions are cached (one per "
                       "graph, bounded by HSV_CASADI_CACHE_MAX_MB, least recently used removed first). --info "
                       "shows where and how much; --clear removes them all (they are compiled again on use).")
    what = c.add_mutually_exclusive_group()
    what.add_argument("--info", action="store_true", help="where the cache is and what it holds (default)")
    what.add_argument("--clear", action="store_true", help="remove every cached library")
    add_output_options(c, formats=("table", "json"), suffixes=".json")
    c.set_defaults(handler=_cmd_cache)


def _cmd_cache(args: argparse.Namespace) -> tuple[Report, int]:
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


__all__ = ["add_cache_command"]
