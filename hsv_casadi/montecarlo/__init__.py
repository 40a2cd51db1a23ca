"""Closed-loop robustness by Monte Carlo: drawn plants flying a maneuver (docs/montecarlo.md).

* :mod:`~hsv_casadi.montecarlo.spec`: the uncertain parameters, the specification and its draws;
* :mod:`~hsv_casadi.montecarlo.chunk`: a chunk of runs in one process;
* :mod:`~hsv_casadi.montecarlo.result`: the Dataset over runs and its summary;
* :mod:`~hsv_casadi.montecarlo.run`: ``montecarlo(...)``, through the sweep's runner;
* :mod:`~hsv_casadi.montecarlo.search`: ``worst_case(spec, ds)``, the worst plant in the box.
"""

from hsv_casadi.montecarlo.result import summary, wilson
from hsv_casadi.montecarlo.run import make_spec, montecarlo, run_spec
from hsv_casadi.montecarlo.search import worst_case
from hsv_casadi.montecarlo.spec import DISTRIBUTIONS, UNCERTAIN_NAMES, MonteCarloSpec, Uncertain, parse_uncertain

__all__ = ["DISTRIBUTIONS", "UNCERTAIN_NAMES", "MonteCarloSpec", "Uncertain", "make_spec", "montecarlo",
           "parse_uncertain", "run_spec", "summary", "wilson", "worst_case"]
