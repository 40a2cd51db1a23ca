"""Batch sweeps over the flight envelope (docs/sweep.md)."""
