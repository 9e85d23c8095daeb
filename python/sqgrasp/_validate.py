"""Argument checks shared by the public API: every failure is a ValueError or TypeError that names
the parameter, the value it got and what is allowed."""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np
from numpy.typing import NDArray


def real(name: str, value: Any, *, low: float | None = None, high: float | None = None,
         low_open: bool = False, high_open: bool = False) -> float:
    """Return `value` as a finite float within the given bounds, or raise naming `name`."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    v = float(value)
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    allowed = f"{lo} {'<' if low_open or low is None else '<='} {name} {'<' if high_open or high is None else '<='} {hi}"
    ok = np.isfinite(v)
    if ok and low is not None:
        ok = v > low if low_open else v >= low
    if ok and high is not None:
        ok = v < high if high_open else v <= high
    if not ok:
        raise ValueError(f"{name} = {v!r} is out of range: allowed {allowed}")
    return v


def as_float(name: str, value: Any) -> float:
    """`value` as a float (any real number, inf and nan included: a range rule elsewhere judges it), or
    TypeError naming `name`."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__} {value!r}")
    return float(value)


def as_int(name: str, value: Any) -> int:
    """`value` as an int that fits a C++ int, or TypeError (not an integer) / ValueError (too large) naming
    `name`; its range rule is judged elsewhere."""
    v = integer(name, value)
    if not -2**31 <= v < 2**31:
        raise ValueError(f"{name} = {v} is out of range: it does not fit a 32-bit int")
    return v


def integer(name: str, value: Any, *, low: int | None = None, high: int | None = None) -> int:
    """Return `value` as an int within [low, high], or raise naming `name`."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)):
        raise TypeError(f"{name} must be an integer, got {type(value).__name__} {value!r}")
    v = int(value)
    if (low is not None and v < low) or (high is not None and v > high):
        lo = "-inf" if low is None else str(low)
        hi = "inf" if high is None else str(high)
        raise ValueError(f"{name} = {v} is out of range: allowed {lo} <= {name} <= {hi}")
    return v


def finite_array(name: str, value: Any, *, dtype: type = np.float64, shape: tuple[int | None, ...] | None = None,
                 ndim: int | None = None) -> NDArray[Any]:
    """Return `value` as a C-contiguous array of `dtype`, checking it is numeric, finite and shaped.

    `shape` may hold None for "any length" in that axis.
    """
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise TypeError(f"{name} must be array-like of numbers: {exc}") from None
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_):
        raise TypeError(f"{name} must be numeric, got dtype {arr.dtype}")
    if np.issubdtype(arr.dtype, np.complexfloating):
        raise TypeError(f"{name} must be real, got dtype {arr.dtype}")
    if np.issubdtype(dtype, np.integer) and not (np.issubdtype(arr.dtype, np.integer) or arr.size == 0):
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise TypeError(f"{name} must hold integers, got dtype {arr.dtype}")
    arr = np.asarray(arr, dtype=dtype, order="C")  # keeps 0-d input 0-d, unlike ascontiguousarray
    if ndim is not None and arr.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimension(s), got shape {arr.shape}")
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
            raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if np.issubdtype(arr.dtype, np.floating) and not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(f"{name} must be finite, got {arr[tuple(bad)]!r} at index {tuple(int(i) for i in bad)}")
    return arr


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity; every core off Linux): the one default for thread
    counts and worker pools."""
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


LENGTH_UNITS: dict[str, float] = {"mm": 1.0, "cm": 10.0, "m": 1000.0}
"""Millimetres per unit of each length unit a mesh or a point cloud may come in (sqgrasp works in mm)."""


def length_factor(units: Any, scale: Any = None) -> float:
    """The factor that takes coordinates in `units` ("mm", "cm" or "m"), first multiplied by `scale`
    (a positive number, None for 1), to millimetres."""
    if not isinstance(units, str) or units not in LENGTH_UNITS:
        raise ValueError(f"units = {units!r} is not a length unit: allowed {', '.join(repr(u) for u in LENGTH_UNITS)}")
    factor = LENGTH_UNITS[units]
    if scale is not None:
        factor *= real("scale", scale, low=0.0, low_open=True)
    return factor
