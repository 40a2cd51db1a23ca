"""Figures (matplotlib, the optional ``plot`` extra: ``pip install 'hsv-casadi[plot]'``).

* :mod:`~hsv_casadi.plots.figures`: a Figure without pyplot state, and its atomic writing;
* :mod:`~hsv_casadi.plots.modes`: Fig. 6-style pole maps and eigenvector bar charts;
* :mod:`~hsv_casadi.plots.envelope`: maps of a sweep over Mach x altitude;
* :mod:`~hsv_casadi.plots.history`: a simulation's time histories against references and limits;
* :mod:`~hsv_casadi.plots.report`: the reproduction report's Markdown page with its PNGs.

Each module imports matplotlib only when a figure is drawn, and says how to install it when
it is missing.
"""
