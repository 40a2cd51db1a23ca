"""Embedding the model in MPC: discrete models (and, to come, OCPs and exporters)."""

from hsv_casadi.mpc.discretize import DiscreteLinearModel, DiscreteModel, discretize, discretize_linear

__all__ = ["DiscreteLinearModel", "DiscreteModel", "discretize", "discretize_linear"]
