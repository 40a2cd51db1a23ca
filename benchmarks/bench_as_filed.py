"""The real-time steps against the code as the faster-steps targets were set: one command, two trees.

The targets (benchmarks/README.md) ask the tracking RTI NMPC's step for at most a quarter of the old
RTI path's and the tracking linear MPC's for at most half of the old linear path's, *as they ran
when the targets were set*. ``bench_mpc.py`` measures the old paths as they run now, and they
share what made the new ones faster (the dense QP, the BLAS hold, the stages' sensitivities; it
rebuilds only the old stages). This one measures the old paths of the code the targets were set
against (``--commit``, default :data:`AS_FILED`: main before the tracking controllers, the commit
the 2026-12-17 work forked from), checked out in a temporary git worktree, against today's tree:

* each round runs ``_as_filed_probe.py`` in a fresh interpreter on each tree (its package first
  on ``PYTHONPATH``), the old tree first in odd rounds and today's first in even ones, so the
  shared machine's drift falls on both alike; ``--rounds`` rounds (default 3);
* the probe: the median step of ``ocp(method="linear")`` and ``ocp(method="rti")`` on the 1 deg
  alpha perturbation and command step (5 s each, nonlinear plant), and on today's tree the
  tracking linear MPC and NMPC on the first 2 s of the climb and acceleration (``bench_mpc.py``'s
  rows);
* the ratios: today's tracking step over the same round's old step, per round and of the medians
  over the rounds. Today's steps are timed inside ``closed_loop``'s run-wide BLAS hold (a step's
  own hold nested in it sets nothing); the old paths took theirs every step. A step called alone,
  outside such a loop, pays its hold: about 4-16 us on this machine.

Needs git and a checkout that holds the commit (a shallow clone does not: it says so, exit 2).
``python benchmarks/bench_as_filed.py [--rounds N] [--commit REV] [--output results.json]``.
Nothing is asserted; read the ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from _common import check_output, fmt_time, machine, print_table, write_json

#: the code the faster-steps targets were set against: main before the tracking controllers, the
#: commit (2026-12-15 21:08) the branches of 2026-12-17 forked from
AS_FILED = "d27c881"
ROOT = Path(__file__).resolve().parents[1]
PROBE = Path(__file__).resolve().parent / "_as_filed_probe.py"
#: today's tracking step, the as-filed step it is held against, and the target of their ratio
PAIRS = (("mpc", "old linear", 0.5), ("nmpc", "old RTI", 0.25))


#: the longest one probe may take [s] (it takes 15-40 s)
PROBE_TIMEOUT_S = 600.0


def _probe(tree: Path) -> dict[str, float]:
    path = os.pathsep.join([str(tree), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env = {**os.environ, "PYTHONPATH": path}
    done = subprocess.run([sys.executable, str(PROBE), str(tree)], env=env, capture_output=True, text=True, cwd=tree,
                          timeout=PROBE_TIMEOUT_S)
    lines = done.stdout.strip().splitlines()
    if done.returncode != 0 or not lines:
        raise RuntimeError(f"the probe on {tree} failed (exit {done.returncode}):\n{done.stderr[-2000:]}")
    return dict(json.loads(lines[-1]))


def _git(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True)


def _check_commit(commit: str) -> None:
    """SystemExit(2), said on stderr, where git or the commit is missing."""
    if shutil.which("git") is None:
        print("bench_as_filed: git is not installed", file=sys.stderr)
        raise SystemExit(2)
    if _git("cat-file", "-e", f"{commit}^{{commit}}").returncode != 0:
        print(f"bench_as_filed: commit {commit} is not in this checkout (a shallow clone? "
              "'git fetch --unshallow' brings the history)", file=sys.stderr)
        raise SystemExit(2)


def run(rounds: int = 3, commit: str = AS_FILED) -> dict[str, Any]:
    _check_commit(commit)
    rounds_out: list[dict[str, dict[str, float]]] = []
    with tempfile.TemporaryDirectory(prefix="hsv_as_filed_") as tmp:
        tree = Path(tmp) / "as_filed"
        try:  # the worktree's registration in .git goes with it, however the run ends
            added = _git("worktree", "add", "--detach", "-q", str(tree), commit)
            if added.returncode != 0:
                raise RuntimeError(f"git worktree add {commit} failed: {added.stderr.strip()}")
            for r in range(rounds):
                if r % 2 == 0:
                    old, now = _probe(tree), _probe(ROOT)
                else:
                    now, old = _probe(ROOT), _probe(tree)
                rounds_out.append({"as filed": old, "today": now})
                print(f"round {r + 1}/{rounds}: as filed {', '.join(f'{k} {fmt_time(v)}' for k, v in old.items())}; "
                      f"today {', '.join(f'{k} {fmt_time(v)}' for k, v in now.items())}", flush=True)
        finally:
            _git("worktree", "remove", "--force", str(tree))
            _git("worktree", "prune")
    rows, ratios = [], {}
    for kind, old, target in PAIRS:
        per = [r["today"][kind] / r["as filed"][old] for r in rounds_out]
        of_medians = statistics.median(r["today"][kind] for r in rounds_out) / statistics.median(
            r["as filed"][old] for r in rounds_out)
        ratios[f"{kind} / as-filed {old}"] = {"per_round": per, "of_medians": of_medians, "target": target,
                                             "met_by_medians": of_medians <= target}
        rows.append([f"{kind} / {old} as filed", ", ".join(f"{v:.3f}" for v in per), f"{of_medians:.3f}", target,
                     of_medians <= target])
    print_table(f"Today's tracking steps over the old paths as filed ({commit[:10]}), {rounds} rounds",
                ["ratio", "per round", "of the medians", "target", "met"], rows)
    return {"machine": machine(), "commit": commit, "rounds": rounds_out, "ratios": ratios}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rounds", type=int, default=3, help="probes on each tree, in turn (default 3)")
    p.add_argument("--commit", default=AS_FILED, help="the tree the old paths run from (default: as filed)")
    p.add_argument("--output", metavar="PATH", default=None, help="also write the results as JSON (.json)")
    args = p.parse_args(argv)
    check_output(args.output)
    if args.rounds < 1:
        print(f"--rounds {args.rounds}: at least 1", file=sys.stderr)
        return 2
    results = run(args.rounds, args.commit)
    if args.output:
        write_json(args.output, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
