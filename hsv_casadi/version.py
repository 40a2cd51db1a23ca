"""The package's version: read once from the installed distribution's metadata (pyproject.toml).

``hsv_casadi.__version__`` is this value; modules that record the version in a file (sweep
Datasets, export manifests) import it from here, not from the package root.
"""

from importlib.metadata import version

__version__ = version("hsv-casadi")

__all__ = ["__version__"]
