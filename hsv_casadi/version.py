"""The package's version: read once from the installed distribution's metadata (pyproject.toml).

``hsv_casadi.__version__`` is this value; modules that record the version in a file (sweep
Datasets, export manifests) import it from here, not from the package root. A source tree put
on ``sys.path`` without being installed has no metadata: its version is ``0+unknown``.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("hsv-casadi")
except PackageNotFoundError:  # pragma: no cover - an uninstalled source tree
    __version__ = "0+unknown"

__all__ = ["__version__"]
