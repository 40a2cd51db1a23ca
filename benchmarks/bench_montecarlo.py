"""Monte Carlo benchmark: runs per minute of the 60-s climb-and-accelerate maneuver.

For the LPV MPC and the RTI NMPC, in one run of this script:

* **baseline**: a Python loop of ``hsv.simulate`` calls, one controller built once, each run's
  plant drawn as the Monte Carlo draws it (k_aero, k_thrust in [0.9, 1.1], Iyy +-10 %, omega
  +-5 %, seed 1), in this process;
* ``hsv.montecarlo`` with 1 worker (this process) and with 2 workers (a process pool), the same
  draws, from the start: each process builds its model, trim, schedule and controller once.

Reported: wall time and runs per minute of each, and the ratios against the loop (> 1 means
the Monte Carlo is faster). Target: >= 200 runs per minute with the
LPV MPC on the 2-core machine. ``python benchmarks/bench_montecarlo.py [--repeat N]`` (N runs per
configuration, default 4; 2 workers fly 2 N). Nothing is asserted.
"""

from __future__ import annotations

import time
from typing import Any

from _common import bench_main, machine, print_table

from hsv_casadi.montecarlo import make_spec, montecarlo
from hsv_casadi.montecarlo.chunk import context, fly

MANEUVER = "climb_and_accelerate"
UNCERTAIN = ["k_aero=0.9:1.1", "k_thrust=0.9:1.1", "Iyy=+-10%", "omega=+-5%"]
TARGET_PER_MIN = 200.0


def _loop(kind: str, runs: int) -> float:
    """Wall time [s] of ``runs`` simulate calls, one after another in this process, after the model,
    trim, schedule and controller are built (:func:`hsv_casadi.montecarlo.chunk.fly`, one run each)."""
    spec = make_spec(MANEUVER, kind, UNCERTAIN, runs=runs)
    context(spec)
    t0 = time.perf_counter()
    for values in spec.draws():
        fly(spec, values)
    return time.perf_counter() - t0


def _montecarlo(kind: str, runs: int, workers: int) -> float:
    t0 = time.perf_counter()
    montecarlo(MANEUVER, kind, UNCERTAIN, runs=runs, seed=1, workers=workers, chunk=max(1, runs // workers))
    return time.perf_counter() - t0


def run(repeat: int | None = None) -> dict[str, Any]:
    n = 4 if repeat is None else max(1, int(repeat))
    rows, results = [], {}
    for kind in ("lpv-mpc", "nmpc"):
        cases = {"loop of simulate (1 process)": (n, _loop(kind, n)),
                 "montecarlo, 1 worker": (n, _montecarlo(kind, n, 1)),
                 "montecarlo, 2 workers": (2 * n, _montecarlo(kind, 2 * n, 2))}
        base = cases["loop of simulate (1 process)"]
        base_rate = 60.0 * base[0] / base[1]
        for name, (runs, wall) in cases.items():
            rate = 60.0 * runs / wall
            rows.append([kind, name, runs, f"{wall:.1f} s", f"{rate:.2f}", f"{rate / base_rate:.2f}"])
            results[f"{kind} {name}"] = {"runs": runs, "wall_s": wall, "runs_per_min": rate,
                                         "vs_loop": rate / base_rate}
    info = machine()
    print(f"bench_montecarlo: {MANEUVER} (60 s, 3,000 samples), {n} runs per configuration; "
          f"{info['cpu_count']} CPUs, load average {info.get('load_average_1min', float('nan')):.2f}")
    print_table("Runs per minute (wall time includes each process's model, trim, schedule and controller)",
                ["controller", "how", "runs", "wall", "runs/min", "vs loop"], rows)
    best = results["lpv-mpc montecarlo, 2 workers"]["runs_per_min"]
    print(f"\ntarget >= {TARGET_PER_MIN:g} runs/min with the LPV MPC on 2 workers: {best:.1f} runs/min, "
          f"{'met' if best >= TARGET_PER_MIN else 'NOT met'}")
    return {"benchmark": "montecarlo", "maneuver": MANEUVER, "runs": n, "machine": info, "results": results,
            "target_runs_per_min": TARGET_PER_MIN}


def main(argv: list[str] | None = None) -> int:
    return bench_main(__doc__, run, argv)


if __name__ == "__main__":
    raise SystemExit(main())
