"""Batch sweeps over the flight envelope: trims and Jacobians on a grid (docs/sweep.md).

:func:`sweep` is the public entry point (also ``hsv.sweep``); the pieces are
:mod:`~hsv_casadi.sweep.grid` (ranges and the specification),
:mod:`~hsv_casadi.trim.batched` (the batched trim path), :mod:`~hsv_casadi.sweep.evaluate`
(the point Function, acceptance and modes), :mod:`~hsv_casadi.sweep.report` (everything reported
at a point), :mod:`~hsv_casadi.sweep.layout` (named columns), :mod:`~hsv_casadi.sweep.context`
(the worker's tools), :mod:`~hsv_casadi.sweep.chunk` (one chunk of points: batched solve,
:mod:`~hsv_casadi.sweep.active` active-set rounds, :mod:`~hsv_casadi.sweep.diagnosis` of
the failures, report),
:mod:`~hsv_casadi.sweep.runner` (local pool or Dask), :mod:`~hsv_casadi.sweep.store`
(checkpoints) and :mod:`~hsv_casadi.sweep.dataset` (the xarray Dataset and its files).
"""

from __future__ import annotations

import socket
import urllib.parse
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from hsv_casadi.case_file import load_case
from hsv_casadi.errors import Arg, ExecutionError, InputError, literal
from hsv_casadi.parameters import Vehicle
from hsv_casadi.sweep import dataset, runner
from hsv_casadi.sweep.grid import SweepSpec
from hsv_casadi.sweep.store import CheckpointStore

if TYPE_CHECKING:
    import xarray as xr


def _values(v: float | Iterable[float], what: Arg) -> tuple[float, ...]:
    """One or several numbers as a tuple of floats; bad input (exit 2) names ``what``."""
    if v is None:
        raise InputError("{0} = None: no value", what)
    shown = literal(repr(v))
    try:
        values = tuple(float(x) for x in np.atleast_1d(np.asarray(v, dtype=float)).ravel())
    except (TypeError, ValueError):
        raise InputError(f"{{0}} = {shown}: not a number or a list of numbers", what) from None
    if not all(np.isfinite(values)):
        raise InputError(f"{{0}} = {shown}: not finite", what)
    if len(set(values)) != len(values):
        raise InputError(f"{{0}} = {shown}: repeated values", what)
    return values


def make_spec(case: str | Vehicle = "chavez_schmidt_1994", *, mach: float | Iterable[float],
              altitude: float | Iterable[float], flight_path: float | Iterable[float] = 0.0,
              params: Mapping[str, float | Iterable[float]] | None = None,
              fix: Mapping[str, float | Iterable[float]] | None = None,
              objective: str | None = None, mode: str = "trim",
              point: Mapping[str, float | Iterable[float]] | None = None, chunk: int = 500,
              diagnosis: str = "full") -> SweepSpec:
    """The :class:`~hsv_casadi.sweep.grid.SweepSpec` of :func:`sweep`'s arguments (internal units)."""
    if isinstance(case, Vehicle):
        vehicle, name = case, case.name
    else:
        vehicle, name = load_case(case), str(case)
    fix = dict(fix or {})
    if mode == "fixed" and objective is not None:
        raise InputError("{0} is for {1}; {2} does not trim", Arg("objective", value=objective),
                         Arg("mode", value="trim"), Arg("mode", value="fixed"))
    if fix and objective is not None:
        raise InputError("{0} makes the trim square: there is no objective to choose ({1}); drop one",
                         Arg("fix", next(iter(fix)), form="entry"), Arg("objective", value=objective))
    return SweepSpec(vehicle, name, _values(mach, Arg("mach")), _values(altitude, Arg("altitude")),
                     _values(flight_path, Arg("flight_path")),
                     {k: _values(v, Arg("params", k)) for k, v in (params or {}).items()}, mode,
                     {k: _values(v, Arg("fix", k)) for k, v in fix.items()}, objective or "min-control",
                     {k: _values(v, Arg("point", k)) for k, v in (point or {}).items()}, chunk, diagnosis)


def check_scheduler(address: str) -> str:
    """A Dask scheduler address the sweep can use, refused (bad input) at once otherwise:
    ``tcp://HOST:PORT`` or ``HOST:PORT`` with the port in 1-65535 and a host name that resolves
    (``socket.getaddrinfo``; an unknown host is refused here, not after Dask's 10-s connection
    timeout). ``tls://`` needs security
    settings the sweep does not take, and an ``inproc://`` scheduler lives in another process."""
    name = Arg("scheduler", value=address, shown=repr(address))
    form = "give the Dask scheduler's address as tcp://HOST:PORT"
    if not isinstance(address, str):
        raise InputError(f"{{0}}: not a string; {form}", name)
    scheme, sep, rest = address.strip().partition("://")
    if not sep:
        scheme, rest = "tcp", address.strip()
    if scheme != "tcp":
        raise InputError(f"{{0}}: the sweep connects over tcp only; {form}", name)
    try:
        parts = urllib.parse.urlsplit(f"tcp://{rest}")
        host, port = parts.hostname, parts.port
    except ValueError as exc:
        raise InputError(f"{{0}}: not an address ({literal(str(exc))}); {form}", name) from None
    if not host or port is None or port == 0 or parts.path or parts.query or parts.fragment:
        raise InputError(f"{{0}}: {form}", name)
    try:  # a name that does not resolve is a typo, not a scheduler to wait 10 s for
        socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise InputError(f"{{0}}: the host {host!r} is not known ({literal(str(exc))}); {form}", name) from None
    return f"tcp://{rest}"


def run_spec(spec: SweepSpec, *, workers: int | None = None, scheduler: str | None = None,
             output: str | None = None, progress: Callable[[int], None] | None = None) -> xr.Dataset:
    """Run a specification; with ``output`` checkpoint beside it, resume, and write it atomically."""
    store = None
    if scheduler is not None:
        scheduler = check_scheduler(scheduler)
    dataset.require_extra(Path(output).suffix.lower() if output is not None else "")
    if output is not None:
        dataset.check_output(output)
        store = CheckpointStore.beside(output, spec)
    try:
        results = runner.run(spec, workers=workers, scheduler=scheduler, store=store, progress=progress)
    except ExecutionError as exc:
        if store is None:
            raise
        raise ExecutionError(f"{exc}; the finished chunks are kept in {store.directory}: run the same sweep "
                             "again to resume") from None
    ds = dataset.build(spec, runner.merge(spec, results))
    if output is not None and store is not None:
        dataset.write(ds, output)
        store.remove()
    return ds


def sweep(case: str | Vehicle = "chavez_schmidt_1994", *, mach: float | Iterable[float],
          altitude: float | Iterable[float], flight_path: float | Iterable[float] = 0.0,
          params: Mapping[str, float | Iterable[float]] | None = None,
              fix: Mapping[str, float | Iterable[float]] | None = None,
          objective: str | None = None, mode: str = "trim", point: Mapping[str, float | Iterable[float]] | None = None,
          workers: int | None = None, scheduler: str | None = None, output: str | None = None,
          chunk: int = 500, diagnosis: str = "full") -> xr.Dataset:
    """Trims and Jacobians (``mode="trim"``) or Jacobians at a given point (``mode="fixed"``) over
    a grid of Mach x altitude x flight path x parameters; returns an ``xarray.Dataset``.

    Internal units (ft, rad, R). ``fix={"T0": 2000.0}`` trims square with T0 fixed (or any one
    of alpha, delta, A_D, T0, eta; several values make it a dimension, e.g.
    ``fix={"T0": [1800.0, 2000.0]}``); otherwise ``objective`` (``"min-control"``, the default,
    or ``"min-fuel"``) chooses the trim. ``params`` sweeps ``k_aero``, ``k_thrust``, ``k_exhaust`` (in p)
    or vehicle parameters (``Iyy``, ``mass``, ``x_cg``, ...; entries of p too: one model per value
    with the case's graph, its compiled libraries shared). ``point``
    (fixed mode) sets alpha, delta, A_D, T0, eta (default: the case's nominal point).
    ``workers`` local processes (default: all cores), or ``scheduler`` a Dask address.
    ``output`` (``.nc``, ``.npz``, ``.mat``, ``.csv``) checkpoints as chunks finish, resumes a
    killed run of the same sweep, and is written atomically. A failed point is data.
    ``diagnosis="quick"`` records the points the batched path does not settle as ``untrimmed``
    without IPOPT (a fast map); ``"full"`` (default) gives each the status and reason of ``hsv.trim``.
    """
    spec = make_spec(case, mach=mach, altitude=altitude, flight_path=flight_path, params=params, fix=fix,
                     objective=objective, mode=mode, point=point, chunk=chunk,
                     diagnosis=diagnosis)
    return run_spec(spec, workers=workers, scheduler=scheduler, output=output)


__all__ = ["check_scheduler", "make_spec", "run_spec", "sweep"]
