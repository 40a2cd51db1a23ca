"""File output: reports rendered as tables, JSON, CSV, NPZ, MAT, written atomically."""

from hsv_casadi.output.atomic import check_target, write_atomic
from hsv_casadi.output.report import Report, format_table

__all__ = ["Report", "check_target", "format_table", "write_atomic"]
