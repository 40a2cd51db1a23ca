"""Run every benchmark in one process and write benchmarks/results/latest.json.

``python benchmarks/run.py [--output PATH] [--repeat N]``. Each benchmark prints its tables;
the JSON holds the machine description once and each benchmark's results under its name.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import bench_linearize
import bench_model
import bench_mpc
import bench_trim
from _common import check_output, machine, parser, write_json

LATEST = Path(__file__).resolve().parent / "results" / "latest.json"


def main(argv: list[str] | None = None) -> int:
    p = parser(__doc__.splitlines()[0])
    p.set_defaults(output=str(LATEST))
    args = p.parse_args(argv)
    check_output(args.output)
    results = {"machine": machine()}
    t0 = time.perf_counter()
    for name, module in (("model", bench_model), ("trim", bench_trim), ("linearize", bench_linearize),
                         ("mpc", bench_mpc)):
        print(f"\n=== {name} ===")
        t = time.perf_counter()
        results[name] = module.run(args.repeat)
        results[name]["wall_time_s"] = time.perf_counter() - t
    results["wall_time_s"] = time.perf_counter() - t0
    write_json(args.output, results)
    print(f"\nwrote {args.output} ({results['wall_time_s']:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
