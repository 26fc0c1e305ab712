"""Input checks of the timing laws: float arrays, positive finite limits, readable messages."""

from __future__ import annotations

from typing import Any

import numpy as np

from intercept.exceptions import InvalidInput

def _first_bad(mask: np.ndarray) -> tuple[int, ...]:
    """Index (as a tuple) of the first True entry of ``mask``."""
    return tuple(int(i) for i in np.argwhere(mask)[0])


def _fmt_index(name: str, index: tuple[int, ...]) -> str:
    return f"{name}[{', '.join(map(str, index))}]" if index else name


def _as_floats(name: str, value: Any, *, ndmin: int = 0, copy: bool = False) -> np.ndarray:
    """``value`` as a float array, or :class:`InvalidInput` naming ``name`` if it is not numbers
    (strings, ragged nesting, None entries, integers too large for a float)."""
    if isinstance(value, (str, bytes)):
        raise InvalidInput(f"{name} must be numbers, got {type(value).__name__}: {_brief(value)}")
    try:
        if copy or ndmin:
            return np.array(value, dtype=float, ndmin=ndmin)
        return np.asarray(value, dtype=float)
    except OverflowError:
        raise InvalidInput(f"{name} holds a number too large for a float: {_brief(value)}") from None
    except (TypeError, ValueError):
        raise InvalidInput(f"{name} must be numbers, got {_brief(value)}") from None


def _brief(value: Any) -> str:
    """A short repr for a message (integers too long to print are summarised)."""
    try:
        text = repr(value)
    except ValueError:  # an int beyond sys.get_int_max_str_digits()
        text = f"<{type(value).__name__} too large to print>"
    return text if len(text) <= 80 else text[:77] + "..."


def _broadcast(*named: "tuple[str, np.ndarray]") -> None:
    """:class:`InvalidInput` if the arrays do not broadcast together (names and shapes given)."""
    try:
        np.broadcast_shapes(*(arr.shape for _, arr in named))
    except ValueError:
        shapes = ", ".join(f"{name} {arr.shape}" for name, arr in named)
        raise InvalidInput(f"shapes do not broadcast together: {shapes}") from None


#: Smallest joint limit (velocity, acceleration) a timing law takes, per s^k: a joint limited to
#: less than a micro-unit per second is not limited but stopped (a turn takes 72 days), and
#: limits near the smallest floats overflow the closed forms (trapezoid_time(1, 1e-310, 1) = inf).
MIN_LIMIT = 1e-6


def _positive_finite(name: str, value: Any) -> np.ndarray:
    """``value`` as a float array, every entry finite and at least :data:`MIN_LIMIT`, else
    :class:`InvalidInput` naming the entry."""
    arr = _as_floats(name, value)
    bad = ~(np.isfinite(arr) & (arr > 0.0))
    if bad.any():
        idx = _first_bad(bad) if arr.ndim else ()
        raise InvalidInput(
            f"{_fmt_index(name, idx)} = {float(arr[idx])!r} must be positive and finite"
        )
    small = arr < MIN_LIMIT
    if small.any():
        idx = _first_bad(small) if arr.ndim else ()
        raise InvalidInput(
            f"{_fmt_index(name, idx)} = {float(arr[idx])!r} is below {MIN_LIMIT:g} per s^k: a limit that small is "
            "not a limit (give the joint's real limit)"
        )
    return arr


def _finite(name: str, value: Any) -> np.ndarray:
    arr = _as_floats(name, value)
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = _first_bad(bad) if arr.ndim else ()
        raise InvalidInput(f"{_fmt_index(name, idx)} = {float(arr[idx])!r} must be finite")
    return arr


def _as_float_or_array(x: np.ndarray) -> "np.ndarray | float":
    return float(x) if np.ndim(x) == 0 else x

