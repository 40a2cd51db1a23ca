"""Immutable, picklable containers for results (sweeps, Dask and MPC pass them around)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any, NoReturn, TypeVar

import numpy as np
import numpy.typing as npt

_V = TypeVar("_V")


def frozen_array(values: npt.ArrayLike) -> np.ndarray:
    """A float copy of ``values`` that cannot be written to."""
    a = np.array(values, dtype=float)
    a.setflags(write=False)
    return a


def same_arrays(a: npt.ArrayLike, b: npt.ArrayLike, rtol: float = 1e-9, atol: float = 1e-12) -> bool:
    """Equal within ``rtol`` relative and ``atol`` absolute near zero, NaN equal to NaN
    (docs/conventions.md, "same result")."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=rtol, atol=atol, equal_nan=True))


class FrozenDict(dict[str, _V]):
    """A ``dict`` that refuses changes after construction; pickles as its items."""

    def _refuse(self, *args: object, **kwargs: object) -> NoReturn:
        raise TypeError(f"{type(self).__name__} is immutable")

    __setitem__ = __delitem__ = _refuse
    clear = pop = popitem = setdefault = update = _refuse
    __ior__ = _refuse

    def __reduce__(self) -> tuple[Any, tuple[dict[str, _V]]]:
        return (type(self), (dict(self),))


def frozen_mapping(items: Mapping[str, Any] | Iterable[tuple[str, Any]], *, arrays: bool = False) -> FrozenDict[Any]:
    """A :class:`FrozenDict` of ``items``; with ``arrays`` every value becomes a read-only array."""
    pairs = dict(items)
    if arrays:
        return FrozenDict({k: frozen_array(v) for k, v in pairs.items()})
    return FrozenDict(pairs)
