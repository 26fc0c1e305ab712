"""Where a function changes sign on a bracket (Illinois regula falsi): the first point where it
is no longer negative, to a tolerance on its value or on the bracket."""

from __future__ import annotations

import math
from typing import Any, Callable, Tuple

__all__ = ["nonnegative_end", "sign_boundary"]


def nonnegative_end(f: Callable[[float], Tuple[float, Any]], a: float, fa: float, b: float, fb: float,
                    ftol: float = 1e-12, xtol: float = 1e-15, max_iter: int = 60, payload: Any = None
                    ) -> Tuple[float, float, Any]:
    """Shrink ``[a, b]`` (``f(a) < 0 <= f(b)``) by the Illinois variant of regula falsi until
    ``0 <= f(b) <= ftol`` or ``b - a <= xtol``: a point just on the non-negative side of the root.

    Args:
        f: ``x -> (value, payload)``: the payload (anything the caller wants back, e.g. the
            record of the evaluation) is returned with the final point.
        a, fa, b, fb: the bracket and its values; ``payload`` is ``b``'s.

    Returns:
        ``(b, f(b), payload of b)``.
    """
    side = 0
    for _ in range(max_iter):
        if fb <= ftol or b - a <= xtol:
            break
        x = b - fb * (b - a) / (fb - fa)
        if not a < x < b:
            x = 0.5 * (a + b)
        fx, px = f(x)
        if fx >= 0.0:
            b, fb, payload = x, fx, px
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            a, fa = x, fx
            if side == -1:
                fb *= 0.5
            side = -1
    return b, fb, payload


def sign_boundary(f: Callable[[float], float], a: float, fa: float, b: float, fb: float, xtol: float,
                  max_iter: int = 200, bisect_every: int = 4) -> Tuple[float, float, int]:
    """Shrink ``[a, b]`` (either order; ``f(a) >= 0 > f(b)``) to within ``xtol`` of where ``f``
    changes sign, by the Illinois variant of regula falsi with a bisection step every
    ``bisect_every`` steps (so a discontinuous ``f`` converges like bisection), steps kept at least
    ``0.45 xtol`` from the ends.

    Returns:
        ``(a, b, evaluations)``: the last point known ``>= 0`` and the first known ``< 0``.
    """
    side, spent = 0, 0
    for k in range(max_iter):
        if abs(b - a) <= xtol:
            break
        x = b - fb * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        step = 0.45 * xtol
        if (k % bisect_every == bisect_every - 1) or not (min(a, b) < x < max(a, b)):
            x = 0.5 * (a + b)
        if abs(x - a) < step:
            x = a + math.copysign(step, b - a)
        elif abs(x - b) < step:
            x = b - math.copysign(step, b - a)
        fx = f(x)
        spent += 1
        if not fx == fx:  # NaN: treated as outside
            fx = -1.0
        if fx >= 0.0:
            a, fa = x, fx
            if side == 1:
                fb *= 0.5
            side = 1
        else:
            b, fb = x, fx
            if side == -1:
                fa *= 0.5
            side = -1
    return a, b, spent
