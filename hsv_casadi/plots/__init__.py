"""Figures (matplotlib, the optional ``plot`` extra: ``pip install 'hsv-casadi[plot]'``).

Each module imports matplotlib only when a figure is drawn, and says how to install it when
it is missing.
"""
