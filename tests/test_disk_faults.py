"""Sweeps on full, read-only and damaged disks: one clear line and no leftover temporary file,
damaged checkpoints named, discarded and recomputed, checkpoints reused whatever the output's
suffix, and output names as long as the file system allows."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_run import assert_one_line_failure, interrupt_sweep_after

from hsv_casadi.errors import InputError
from hsv_casadi.sweep import dataset, store
from hsv_casadi.sweep.dataset import NETCDF

xr = pytest.importorskip("xarray")

ROOT = Path(__file__).resolve().parents[1]
GRID = ["--mach", "7,8,9", "--altitude", "85kft", "--fix", "T0=2000R", "--workers", "1", "--chunk", "1"]


@contextlib.contextmanager
def small_disk(path: Path, size_kb: int):
    """A tmpfs of ``size_kb`` at ``path`` (root only; else the test is skipped)."""
    path.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(path)],
                                           capture_output=True, check=False).returncode != 0:
        pytest.skip("needs root to mount a small tmpfs")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True, check=False)


def _leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if ".part" in p.name or p.name.endswith(".probe"))


@pytest.mark.parametrize(("fill_kb", "fails_at"), [(0, "cannot save a checkpoint"), (70, "--output")])
def test_a_full_disk_is_one_line_and_leaves_no_temporary_file(tmp_path, fill_kb, fails_at):
    """With no room at all the checkpoint fails; with room for the checkpoints (70 KB) the final
    .nc does (h5py writing there crashed the interpreter; netCDF-C's "HDF error" is said as the
    full disk it is)."""
    with small_disk(tmp_path / "disk", 512) as disk:
        filler = disk / "filler"
        with open(filler, "wb") as fh:  # leave fill_kb free
            while True:
                free = os.statvfs(disk).f_bavail * os.statvfs(disk).f_frsize
                if free <= fill_kb * 1024:
                    break
                try:
                    fh.write(b"\0" * min(4096, free - fill_kb * 1024))
                    fh.flush()
                except OSError:
                    break
        out = disk / "envelope.nc"
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        proc = subprocess.run([sys.executable, "-m", "hsv_casadi", "sweep", *GRID, "--output", str(out)],
                              capture_output=True, text=True, env=env, check=False)
        assert proc.returncode == 2, proc.stderr
        lines = proc.stderr.strip().splitlines()  # a progress line before, where the sweep got to its end
        assert "Traceback" not in proc.stderr and [ln for ln in lines if "error:" in ln] == lines[-1:], proc.stderr
        assert "No space left on device" in lines[-1] and fails_at in lines[-1], proc.stderr
        assert not out.exists() and _leftovers(disk) == []


def test_a_checkpoint_that_cannot_be_saved_is_one_line(cli, tmp_path, monkeypatch):
    def refuse(*args, **kwargs):
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr(store.np, "savez", refuse)
    out = tmp_path / "envelope.nc"
    line = assert_one_line_failure(cli("sweep", *GRID, "--output", str(out)), 2, "cannot save a checkpoint",
                                   "Read-only file system", "rerun the same command to resume")
    assert str(tmp_path) in line and not out.exists() and _leftovers(tmp_path) == []


def test_a_damaged_checkpoint_is_named_discarded_and_recomputed(cli, tmp_path, monkeypatch):
    out = tmp_path / "envelope.nc"
    interrupt_sweep_after(monkeypatch, chunks=2)
    assert cli("sweep", *GRID, "--output", str(out)).code == 130
    monkeypatch.undo()
    out.unlink()  # the partial file
    chunks = sorted(tmp_path.glob(".envelope.*.sweep/chunk_*.npz"))
    assert len(chunks) == 2
    chunks[0].write_bytes(b"not a zip file")
    run = cli("sweep", *GRID, "--output", str(out))
    assert run.code == 0, run.err
    assert f"checkpoint {chunks[0]} is damaged" in run.err and "computing its points again" in run.err
    whole = tmp_path / "whole.nc"
    assert cli("sweep", *GRID, "--output", str(whole)).code == 0

    a, b = (xr.open_dataset(p, **NETCDF).load() for p in (out, whole))
    assert dataset.same_result(a, b) == []


def test_a_killed_nc_sweep_resumes_as_npz(cli, tmp_path, monkeypatch):
    interrupt_sweep_after(monkeypatch, chunks=2)
    assert cli("sweep", *GRID, "--output", str(tmp_path / "envelope.nc")).code == 130
    monkeypatch.undo()
    run = cli("sweep", *GRID, "--output", str(tmp_path / "envelope.npz"))
    assert run.code == 0 and "resumed from 2 checkpointed chunks" in run.out
    with np.load(tmp_path / "envelope.npz") as data:
        assert list(data["status"].ravel()) == ["converged"] * 3


@pytest.mark.parametrize("length", [232, 239, 250])
def test_long_output_names_that_pass_the_check_also_checkpoint(cli, tmp_path, length):
    out = tmp_path / ("e" * (length - 3) + ".nc")
    run = cli("sweep", *GRID, "--output", str(out))
    assert run.code == 0, run.err
    assert out.exists() and not list(tmp_path.glob(".*.sweep"))


def test_a_netcdf_library_error_with_room_on_the_disk_is_one_line_naming_it(tmp_path, monkeypatch):
    """netCDF-C's failures come as RuntimeError ("NetCDF: HDF error"); with room on the disk it is
    said as what it is, an input error for the --output path, and nothing is left behind."""
    xr = pytest.importorskip("xarray")

    def failing(self, *args, **kwargs):
        raise RuntimeError("NetCDF: HDF error")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", failing)
    with pytest.raises(InputError, match=r"--output .*x\.nc: cannot write \(NetCDF: HDF error\)"):
        dataset.write(xr.Dataset({"a": ("x", [1.0])}), tmp_path / "x.nc")
    assert list(tmp_path.iterdir()) == []
