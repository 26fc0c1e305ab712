"""The first point where a function is no longer negative, on a bracket (Illinois regula falsi)."""

from __future__ import annotations

from typing import Any, Callable, Tuple

__all__ = ["nonnegative_end"]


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
