"""``intercept.search.minimize.brent_minimum``: the minimum on an interval (Brent's method, as a
pick model's refinement of a cycle end uses it), against scipy's ``fminbound``, closed-form
minimisers and a dense scan; a golden-section search's evaluation count for comparison."""

from __future__ import annotations

import math

import numpy as np
import pytest

from intercept.search.minimize import brent_minimum

FUNCTIONS = [
    ("quadratic", lambda x: (x - 0.3) ** 2 + 1.0, 0.0, 1.0, 0.3),
    ("quartic", lambda x: (x - 0.7) ** 4 - x * 1e-3, 0.0, 1.0, None),
    ("cosine", lambda x: -math.cos(3.0 * x - 1.0), 0.0, 1.0, 1.0 / 3.0),
    # a cycle end: the belt's time plus the slowest of two joints' carries (a kink at the minimum)
    ("kinked", lambda x: 1.25 * x + max(0.4 - 2.0 * x, 0.1 + 0.5 * x), -0.05, 0.3, 0.12),
    ("kinked-curved", lambda x: 1.25 * x + max(2.0 * math.sqrt(abs(0.35 - x) / 8.0), 0.2 + 0.8 * x * x), 0.0, 0.35, None),
]


def _golden_count(f, a, b, xtol):
    g = 0.5 * (math.sqrt(5.0) - 1.0)
    x1, x2 = b - g * (b - a), a + g * (b - a)
    f1, f2, n = f(x1), f(x2), 2
    while b - a > xtol:
        if f1 <= f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - g * (b - a)
            f1 = f(x1)
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + g * (b - a)
            f2 = f(x2)
        n += 1
    return n


@pytest.mark.parametrize("name, fn, a, b, exact", FUNCTIONS, ids=[f[0] for f in FUNCTIONS])
def test_brent_minimum_finds_scipys_minimiser(name, fn, a, b, exact):
    from scipy.optimize import fminbound

    xtol = 1e-5
    x, fx, payload, n = brent_minimum(lambda u: (fn(u), ("at", u)), a, b, xtol)
    ref = fminbound(fn, a, b, xtol=xtol)
    assert payload == ("at", x) and fx == fn(x)
    assert abs(x - ref) <= 2 * xtol
    if exact is not None:
        assert abs(x - exact) <= 2 * xtol
    grid = np.linspace(a, b, 20001)  # a dense scan: nothing on it is lower (beyond the tolerance's worth)
    lowest = min(fn(float(u)) for u in grid)
    slope = 4.0  # |f'| bound of these functions near their minima
    assert fx <= lowest + slope * 2 * xtol
    assert n <= _golden_count(fn, a, b, xtol)


def test_brent_minimum_from_a_known_point_and_with_holes():
    """A known interior point (a grid node below both ends) is its start and may be the answer
    (payload None: not evaluated again); ``inf`` values (no catch there) are stepped over."""
    calls = []

    def f(u):
        calls.append(u)
        return (math.inf if u < 0.25 else (u - 0.3) ** 2), u

    x, fx, payload, n = brent_minimum(f, 0.0, 1.0, 1e-6, x=0.4, fx=0.01)
    assert abs(x - 0.3) < 2e-6 and payload == x and n == len(calls)
    x, fx, payload, n = brent_minimum(lambda u: ((u - 0.5) ** 2 + 1.0, "new"), 0.49, 0.51, 0.05, x=0.5, fx=0.5)
    assert (x, fx, payload) == (0.5, 0.5, None)  # the given point stays the best: nothing better seen
    x, fx, payload, n = brent_minimum(lambda u: (math.inf, None), 0.0, 1.0, 1e-3)
    assert x is None and fx == math.inf and n <= 100
    calls.clear()
    x, fx, payload, n = brent_minimum(f, 0.0, 1.0, 1e-6, x=0.4)  # a start point without its value: evaluated first
    assert calls[0] == 0.4 and abs(x - 0.3) < 2e-6 and n == len(calls)
