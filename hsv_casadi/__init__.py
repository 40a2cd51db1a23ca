"""hsv_casadi: trim and linearisation of the Chavez & Schmidt (1994) hypersonic vehicle on CasADi."""

__version__ = "0.1.0"
