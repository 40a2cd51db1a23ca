"""Model graph benchmark: build, evaluate, differentiate, batch, and the CLI start-up.

Measured at the case's nominal point (Chavez & Schmidt 1994, Table 5: M 8, alpha -2 deg,
delta 30.02 deg, A_D 0.1482, T0 2000 R, the paper's fixed freestream):

* graph build time of ``build_model`` (fixed and atmosphere freestream);
* one evaluation of ``forces``, ``forces_jacobian`` and ``f`` (both modes);
* the full ``stability_derivatives`` call (validity check + Jacobian + result object);
* ``hsv-casadi derivatives`` as a subprocess (wall time, Python start-up and imports included),
  also with an empty bytecode cache (every module compiled: the worst case of a fresh install);
* start-up: ``import hsv_casadi``, ``hsv-casadi --help`` and an argument error, each as a
  subprocess, against ``import casadi`` in the same run (targets: the import at most 1.5x
  ``import casadi``, ``--help`` and the argument error at most 0.3 s);
* baseline, same run: the central finite-difference Jacobian of ``forces`` (16 evaluations,
  what a hand-rolled FD Jacobian pays), its accuracy against the algorithmic one, and a
  Python loop of 1000 ``forces`` calls against ``forces.map(1000)``.

Run ``python benchmarks/bench_model.py [--output results.json] [--repeat N]``. Nothing is
asserted: the machine is shared, so read the ratios (see benchmarks/README.md).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from _common import Timing, bench_main, fmt_time, machine, measure, print_table, ratio

from hsv_casadi.case_file import load_case
from hsv_casadi.derivatives import COLUMNS, row_name, stability_derivatives
from hsv_casadi.model.vehicle import PARTS, build_model

CASE = "chavez_schmidt_1994"
N_BATCH = 1000
#: The target for ``hsv-casadi derivatives`` on a fresh install [s] (benchmarks/README.md, Targets).
CLI_TARGET_S = 2.0
#: Start-up targets: ``import hsv_casadi`` / ``import casadi``, and ``--help`` / an argument error [s].
IMPORT_RATIO_TARGET = 1.5
HELP_TARGET_S = 0.3
#: Relative FD steps: central cbrt(eps) (truncation ~ rounding), forward sqrt(eps).
EPS = np.finfo(float).eps
#: An AD entry below this fraction of the largest entry of its load row and part is compared
#: against that floor rather than against itself (a relative error of a structural zero means nothing).
ZERO_FLOOR = 1e-12


def _cli_command() -> list[str]:
    """The installed console script next to this interpreter, else ``python -m hsv_casadi``."""
    script = Path(sys.executable).parent / "hsv-casadi"
    if script.exists():
        return [str(script), "derivatives"]
    return [sys.executable, "-m", "hsv_casadi", "derivatives"]


def _run(cmd: list[str], env: dict[str, str] | None = None) -> int:
    return subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False,
                          env=env).returncode


def _run_without_bytecode(cmd: list[str]) -> int:
    """Run with an empty bytecode cache (PYTHONPYCACHEPREFIX = a new directory): every imported
    module is compiled, as on the first start after an install that wrote no .pyc files. An upper
    bound for a fresh install (pip normally compiles site-packages at install time)."""
    with tempfile.TemporaryDirectory() as cache:
        return _run(cmd, env={**os.environ, "PYTHONPYCACHEPREFIX": cache})


def _as_parts(values) -> np.ndarray:
    """forces_jacobian outputs (aero_z, aero_u, thrust_z, ...) -> array (part, load, column) = (3, 4, 8)."""
    J = [np.asarray(v, dtype=float) for v in values]
    return np.stack([np.hstack([J[2 * i], J[2 * i + 1]]) for i in range(3)])


def fd_jacobian(forces, z: np.ndarray, u: np.ndarray, fs: np.ndarray, x_cg: float, *,
                central: bool = True) -> np.ndarray:
    """Finite-difference Jacobian of the aero, thrust and exhaust loads w.r.t. (z, u): (3, 4, 8).

    Central: 16 evaluations, step cbrt(eps) max(1, |x_j|). Forward (one-sided, as
    python-control's ``linearize``): 9 evaluations, step sqrt(eps) max(1, |x_j|).
    """
    base = np.concatenate([z, u])
    J = np.empty((3, 4, base.size))
    if not central:
        f0 = forces(z, u, fs, x_cg)
        y0 = np.stack([np.asarray(f0[k], dtype=float).ravel() for k in range(3)])
    for j in range(base.size):
        h = (EPS ** (1 / 3) if central else EPS**0.5) * max(1.0, abs(base[j]))
        xp = base.copy()
        xp[j] += h
        h_p = xp[j] - base[j]  # the step actually taken (exact in binary)
        op = forces(xp[:5], xp[5:], fs, x_cg)
        yp = np.stack([np.asarray(op[k], dtype=float).ravel() for k in range(3)])
        if central:
            xm = base.copy()
            xm[j] -= h
            om = forces(xm[:5], xm[5:], fs, x_cg)
            ym = np.stack([np.asarray(om[k], dtype=float).ravel() for k in range(3)])
            J[:, :, j] = (yp - ym) / (h_p + (base[j] - xm[j]))
        else:
            J[:, :, j] = (yp - y0) / h_p
    return J


def deviation(fd: np.ndarray, ad: np.ndarray) -> dict[str, Any]:
    """Relative deviation |FD - AD| / max(|AD|, floor) entry by entry: max, median and the worst entry."""
    floor = ZERO_FLOOR * np.max(np.abs(ad), axis=2, keepdims=True)
    rel = np.abs(fd - ad) / np.maximum(np.abs(ad), np.maximum(floor, np.finfo(float).tiny))
    k, r, c = np.unravel_index(np.argmax(rel), rel.shape)
    return {"max_rel": float(rel.max()), "median_rel": float(np.median(rel)),
            "worst_entry": f"{PARTS[k]} {row_name(r, c)}", "worst_ad": float(ad[k, r, c]),
            "worst_fd": float(fd[k, r, c])}


def run(repeat: int | None = None) -> dict[str, Any]:
    """Measure everything; print the tables; return the JSON-ready results."""
    def n(default: int) -> int:
        return default if repeat is None else repeat

    vehicle = load_case(CASE)
    point = vehicle.nominal
    fsm = point.freestream
    z = np.array(point.z, dtype=float)
    u = np.array(point.controls.as_list(), dtype=float)
    fs = np.array([fsm.pressure, fsm.temperature, fsm.speed_of_sound])

    timings: list[Timing] = []

    def add(t: Timing) -> Timing:
        timings.append(t)
        return t

    t_build_fixed = add(measure("build_model (fixed freestream)", lambda: build_model(vehicle, freestream="fixed"),
                                repeat=n(7)))
    t_build_atm = add(measure("build_model (atmosphere)", lambda: build_model(vehicle, freestream="atmosphere"),
                              repeat=n(7)))
    model = build_model(vehicle, freestream="fixed")
    model_atm = build_model(vehicle, freestream="atmosphere")
    forces, jac = model.forces, model.forces_jacobian
    xc = vehicle.geometry.x_cg  # the mass centre, an input of forces

    t_forces = add(measure("forces (1 eval)", lambda: forces(z, u, fs, xc), repeat=n(21), number=100))
    t_jac = add(measure("forces_jacobian (1 eval)", lambda: jac(z, u, fs, xc), repeat=n(21), number=100))
    t_ad = add(measure("AD Jacobian -> numpy (3x4x8)", lambda: _as_parts(jac(z, u, fs, xc)), repeat=n(21), number=50))
    t_fd = add(measure("FD central Jacobian -> numpy (16 forces evals)", lambda: fd_jacobian(forces, z, u, fs, xc),
                       repeat=n(21), number=10))
    x_fixed = np.array([0.0, fsm.velocity * math.cos(point.alpha), point.alpha, point.alpha,
                        point.q, point.eta, point.eta_dot])
    x_atm = x_fixed.copy()
    x_atm[0] = vehicle.altitude or 85000.0
    p_fixed, p_atm = model.default_p(), model_atm.default_p()
    add(measure("f (1 eval, fixed)", lambda: model.f(x_fixed, u, p_fixed), repeat=n(21), number=100))
    add(measure("f (1 eval, atmosphere)", lambda: model_atm.f(x_atm, u, p_atm), repeat=n(21), number=100))
    t_sd = add(measure("stability_derivatives (full call)", lambda: stability_derivatives(model, point),
                       repeat=n(21), number=20))

    # batched: N_BATCH points around the nominal (alpha -4..0 deg, Mach 7.5..8.5)
    Z = np.tile(z[:, None], (1, N_BATCH))
    Z[0] = np.linspace(7.5, 8.5, N_BATCH)
    Z[1] = np.radians(np.linspace(-4.0, 0.0, N_BATCH))
    U = np.tile(u[:, None], (1, N_BATCH))
    FS = np.tile(fs[:, None], (1, N_BATCH))
    XC = np.full((1, N_BATCH), xc)
    cols = [(np.ascontiguousarray(Z[:, i]), np.ascontiguousarray(U[:, i]), np.ascontiguousarray(FS[:, i]), xc)
            for i in range(N_BATCH)]
    t_map_build = add(measure(f"forces.map({N_BATCH}) construction", lambda: forces.map(N_BATCH), repeat=n(7)))
    fmap = forces.map(N_BATCH)
    fmap2 = forces.map(N_BATCH, "thread", 2)
    t_map = add(measure(f"forces.map({N_BATCH}) (1 call)", lambda: fmap(Z, U, FS, XC), repeat=n(21)))
    t_map2 = add(measure(f"forces.map({N_BATCH}, 'thread', 2) (1 call)", lambda: fmap2(Z, U, FS, XC), repeat=n(21)))
    t_loop = add(measure(f"Python loop of {N_BATCH} forces calls", lambda: [forces(*c) for c in cols],
                         repeat=n(7)))
    batched = [np.asarray(v, dtype=float) for v in fmap(Z, U, FS, XC)]
    looped = [forces(*c) for c in cols]
    batch_dev = max(float(np.max(np.abs(batched[k][:, i] - np.asarray(looped[i][k], dtype=float).ravel())
                                 / np.maximum(np.abs(batched[k][:, i]), 1e-300)))
                    for k in range(len(batched)) for i in range(N_BATCH) if batched[k].size)

    # the CLI as a user starts it, against bare interpreter start-up and the casadi import
    cli = _cli_command()
    cli_rc = _run(cli)
    t_cli = add(measure("hsv-casadi derivatives (subprocess, wall)", lambda: _run(cli), repeat=n(5)))
    t_cli_fresh = add(measure("hsv-casadi derivatives, empty bytecode cache (wall)",
                              lambda: _run_without_bytecode(cli), repeat=n(3), warmup=0))
    t_py = add(measure("python -c pass (subprocess, wall)", lambda: _run([sys.executable, "-c", "pass"]),
                       repeat=n(5)))
    t_import = add(measure("python -c 'import casadi, numpy' (wall)",
                           lambda: _run([sys.executable, "-c", "import casadi, numpy"]), repeat=n(5)))

    # start-up: the package import and the parser alone, against the casadi import
    t_casadi = add(measure("python -c 'import casadi' (wall)", lambda: _run([sys.executable, "-c", "import casadi"]),
                           repeat=n(7)))
    t_package = add(measure("python -c 'import hsv_casadi' (wall)",
                            lambda: _run([sys.executable, "-c", "import hsv_casadi"]), repeat=n(7)))
    t_help = add(measure("hsv-casadi --help (wall)", lambda: _run([*cli[:-1], "--help"]), repeat=n(7)))
    t_bad = add(measure("hsv-casadi trim --mach (argument error, wall)",
                        lambda: _run([*cli[:-1], "trim", "--mach"]), repeat=n(7)))

    # accuracy: what exactness buys
    ad = _as_parts(jac(z, u, fs, xc))
    acc_central = deviation(fd_jacobian(forces, z, u, fs, xc), ad)
    acc_forward = deviation(fd_jacobian(forces, z, u, fs, xc, central=False), ad)
    sd = stability_derivatives(model, point)
    sd_dev = float(np.max(np.abs(np.stack([sd.aero, sd.thrust, sd.exhaust]) - ad)))

    ratios = {
        "AD_jacobian / FD_central_jacobian": ratio(t_ad, t_fd),
        "forces_jacobian / forces": ratio(t_jac, t_forces),
        "FD_central_jacobian / (16 x forces)": {k: v / 16 for k, v in ratio(t_fd, t_forces).items()},
        f"map({N_BATCH}) / loop({N_BATCH})": ratio(t_map, t_loop),
        f"map({N_BATCH}, thread 2) / loop({N_BATCH})": ratio(t_map2, t_loop),
        f"map({N_BATCH}) / {N_BATCH} x forces": {k: v / N_BATCH for k, v in ratio(t_map, t_forces).items()},
        "cli_derivatives / python_startup": ratio(t_cli, t_py),
        "cli_derivatives_empty_bytecode_cache / cli_derivatives": ratio(t_cli_fresh, t_cli),
        "cli_derivatives / import_casadi_numpy": ratio(t_cli, t_import),
        "import_hsv_casadi / import_casadi": ratio(t_package, t_casadi),
        "cli_help / import_casadi": ratio(t_help, t_casadi),
        "build_atmosphere / build_fixed": ratio(t_build_atm, t_build_fixed),
        "stability_derivatives / forces_jacobian": ratio(t_sd, t_jac),
    }

    info = machine()
    print(f"bench_model: {vehicle.name}, nominal point (Table 5), {N_BATCH}-point batch; "
          f"{info['cpu_count']} CPUs, load average {info.get('load_average_1min', float('nan')):.2f}")
    print_table("Timings (per call; repeat x number calls, median and min)", ["operation", "median", "min", "samples"],
                [[t.name, fmt_time(t.median), fmt_time(t.min), f"{len(t.samples)} x {t.number}"] for t in timings])
    print_table("Ratios (same run; < 1 means the first is faster)", ["ratio", "median", "min"],
                [[name, f"{r['median']:.4g}", f"{r['min']:.4g}"] for name, r in ratios.items()])
    print_table("Accuracy of finite differences against the algorithmic Jacobian (3 parts x 4 loads x 8 columns)",
                ["method", "evals", "max rel. dev. [-]", "median rel. dev. [-]", "worst entry", "AD", "FD"],
                [[name, evals, f"{a['max_rel']:.2e}", f"{a['median_rel']:.2e}", a["worst_entry"],
                  f"{a['worst_ad']:.6g}", f"{a['worst_fd']:.6g}"]
                 for name, evals, a in (("central FD, h = cbrt(eps) max(1,|x|)", 16, acc_central),
                                        ("forward FD, h = sqrt(eps) max(1,|x|)", 9, acc_forward))])
    met = t_cli.median < CLI_TARGET_S
    met_fresh = t_cli_fresh.median < CLI_TARGET_S
    print(f"\nCLI 'hsv-casadi derivatives' (exit code {cli_rc}): median {fmt_time(t_cli.median)}, "
          f"{fmt_time(t_cli_fresh.median)} with an empty bytecode cache; target < {CLI_TARGET_S:g} s: "
          f"{'met' if met and met_fresh else 'NOT met'} on this machine")
    import_ratio = t_package.median / t_casadi.median
    print(f"start-up: import hsv_casadi {fmt_time(t_package.median)} = {import_ratio:.2f} x import casadi "
          f"(target <= {IMPORT_RATIO_TARGET:g}); --help {fmt_time(t_help.median)}, argument error "
          f"{fmt_time(t_bad.median)} (target <= {HELP_TARGET_S:g} s)")
    print(f"batched equals looped: max relative difference {batch_dev:.1e}; "
          f"stability_derivatives equals forces_jacobian: max abs difference {sd_dev:.1e}")

    return {
        "benchmark": "model",
        "case": CASE,
        "machine": info,
        "timings": [t.as_json() for t in timings],
        "ratios": ratios,
        "accuracy": {"columns": list(COLUMNS), "central_fd_vs_ad": acc_central, "forward_fd_vs_ad": acc_forward,
                     "stability_derivatives_vs_forces_jacobian_max_abs": sd_dev},
        "batch": {"n": N_BATCH, "map_vs_loop_max_rel": batch_dev},
        "cli": {"command": cli, "exit_code": cli_rc, "median_s": t_cli.median, "min_s": t_cli.min,
                "target_s": CLI_TARGET_S, "target_met": bool(met),
                "empty_bytecode_cache_median_s": t_cli_fresh.median,
                "empty_bytecode_cache_target_met": bool(met_fresh)},
        "map_construction_ms": 1e3 * t_map_build.median,
        "startup": {"import_ratio": import_ratio, "import_ratio_target": IMPORT_RATIO_TARGET,
                    "help_s": t_help.median, "argument_error_s": t_bad.median, "help_target_s": HELP_TARGET_S},
    }


def main(argv: list[str] | None = None) -> int:
    return bench_main(__doc__, run, argv)


if __name__ == "__main__":
    sys.exit(main())
