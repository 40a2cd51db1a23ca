"""A sweep on a process pool, killed or interrupted at random moments, in a subprocess: its
workers end with it, any number of Ctrl-Cs end in bounded time with a valid partial file and the
resume line, and a finished file already at ``--output`` is never replaced by a partial one."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hsv_casadi.cli import main
from hsv_casadi.sweep.dataset import NETCDF

xr = pytest.importorskip("xarray")

ROOT = Path(__file__).resolve().parents[1]
#: 24 points with eta fixed (each failure goes to the single-point trim): slow enough to interrupt
ARGS = ["--mach", "5:12:1", "--altitude", "60kft:110kft:25kft", "--fix", "eta=0.001", "--workers", "2",
        "--chunk", "2"]


def _children(pid: int) -> set[int]:
    out = set()
    for status in Path("/proc").glob("[0-9]*/status"):
        try:
            text = status.read_text()
        except OSError:
            continue
        if f"\nPPid:\t{pid}\n" in text:
            out.add(int(status.parent.name))
    return out


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/status").read_text().split("\nState:\t", 1)[1][0]
        except (OSError, IndexError):
            continue
        if state != "Z":
            alive.add(pid)
    return alive


def _start(output: Path) -> tuple[subprocess.Popen[bytes], set[int]]:
    """The sweep running with both workers up and at least one chunk checkpointed."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-m", "hsv_casadi", "sweep", *ARGS, "--output", str(output)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 180
    workers: set[int] = set()
    while time.monotonic() < deadline and proc.poll() is None:
        workers |= _children(proc.pid)
        if len(workers) >= 2 and list(output.parent.glob(f".{output.stem}.*.sweep/chunk_*.npz")):
            return proc, workers
        time.sleep(0.05)
    proc.kill()
    pytest.fail("the sweep finished (or never started its pool) before it could be interrupted")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_a_killed_sweep_takes_its_workers_with_it(tmp_path, sig):
    proc, workers = _start(tmp_path / "killed.nc")
    os.kill(proc.pid, sig)
    proc.communicate(timeout=30)  # the workers held stdout/stderr open: this hung before
    deadline = time.monotonic() + 10
    while _alive(workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(workers), f"workers {_alive(workers)} outlived their killed parent"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize(("count", "gap"), [(3, 0.03), (2, 1.5)])
def test_any_number_of_interrupts_ends_with_a_partial_file_and_keeps_a_finished_one(tmp_path, count, gap):
    out = tmp_path / "envelope.nc"
    assert main(["sweep", "--mach", "8", "--altitude", "85kft", "--fix", "T0=2000R", "--workers", "1",
                 "--output", str(out)]) == 0  # a finished sweep of another grid
    before = out.read_bytes()
    proc, workers = _start(out)
    for _ in range(count):
        os.kill(proc.pid, signal.SIGINT)
        time.sleep(gap)
    _, err = proc.communicate(timeout=60)
    message = err.decode().strip().splitlines()[-1]
    assert proc.returncode == 130, err.decode()
    assert out.read_bytes() == before, "the finished file was replaced"
    partial = tmp_path / "envelope.partial.nc"
    assert f"written to {partial}" in message and "rerun the same command to resume" in message
    ds = xr.open_dataset(partial, **NETCDF).load()
    assert ds.attrs["complete"] == "no" and ds.sizes["mach"] == 8
    assert "not-computed" in set(ds.status.values.ravel())
    assert not _alive(workers)
    assert not list(tmp_path.glob("*.part*.nc.*")) and not list(tmp_path.glob(".*.part.*"))
