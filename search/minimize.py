"""The minimum of a function on an interval from a bracketing point: Brent's method (parabolic
interpolation through the three best points, a golden-section step where a parabola would not
help), as scipy's ``fminbound`` without scipy; values may be ``inf`` (no answer
there)."""

from __future__ import annotations

import math
from typing import Any, Callable, Tuple

__all__ = ["brent_minimum"]

_CGOLD = 0.5 * (3.0 - math.sqrt(5.0))  # 0.381966...
_SQRT_EPS = math.sqrt(2.2e-16)  # as scipy's fminbound


def brent_minimum(f: Callable[[float], Tuple[float, Any]], a: float, b: float, xtol: float,
                  x: float | None = None, fx: float | None = None, payload: Any = None,
                  max_iter: int = 100) -> Tuple[float | None, float, Any, int]:
    """Minimise ``f`` on ``[a, b]`` to ``xtol`` [the units of x] by Brent's method.

    Args:
        f: ``x -> (value, payload)``; ``inf`` where there is no value (never taken as a parabola
            point: a golden-section step follows).
        a, b: the interval (``a < b``); the ends themselves are not evaluated.
        xtol: absolute tolerance on the minimiser (the search stops when the bracket around the
            best point is within ``2 xtol``).
        x, fx, payload: a known interior point, its value and payload (e.g. a grid node below both
            ends' values); default: the first golden-section point is evaluated.
        max_iter: evaluations at most.

    Returns:
        ``(x, f(x), payload, evaluations)`` of the smallest value seen (``x`` None if every
        value seen was ``inf``).
    """
    spent = 0
    if x is None or not a < x < b:
        x = a + _CGOLD * (b - a)
        fx = None
    if fx is None:
        fx, payload = f(x)
        spent += 1
    best = (x, fx, payload) if fx < math.inf else (None, math.inf, None)
    w = v = x
    fw = fv = fx
    d = e = 0.0
    while spent < max_iter:
        xm = 0.5 * (a + b)
        tol1 = _SQRT_EPS * abs(x) + xtol / 3.0
        tol2 = 2.0 * tol1
        if abs(x - xm) <= tol2 - 0.5 * (b - a):
            break
        golden = True
        if abs(e) > tol1 and math.isfinite(fx) and math.isfinite(fw) and math.isfinite(fv):
            r = (x - w) * (fx - fv)  # the parabola through x, w, v
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            e_prev, e = e, d
            if abs(p) < abs(0.5 * q * e_prev) and q * (a - x) < p < q * (b - x):
                d = p / q
                u = x + d
                if u - a < tol2 or b - u < tol2:  # not too near an end
                    d = tol1 if xm >= x else -tol1
                golden = False
        if golden:
            e = (a - x) if x >= xm else (b - x)
            d = _CGOLD * e
        u = x + (d if abs(d) >= tol1 else (tol1 if d >= 0 else -tol1))
        fu, pu = f(u)
        spent += 1
        if fu < best[1]:
            best = (u, fu, pu)
        if fu <= fx:
            if u >= x:
                a = x
            else:
                b = x
            v, fv, w, fw = w, fw, x, fx
            x, fx = u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v == x or v == w:
                v, fv = u, fu
    return best[0], best[1], best[2], spent

