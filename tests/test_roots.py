"""``intercept.search.roots``: where a function turns non-negative on a bracket (regula falsi,
Illinois), against closed-form roots and scipy's brentq."""

from __future__ import annotations

import math

import pytest


def test_nonnegative_end_lands_just_past_the_root():
    from intercept.search.roots import nonnegative_end

    calls = []

    def f(x):
        calls.append(x)
        return x ** 3 - 2.0, ("at", x)

    b, fb, payload = nonnegative_end(f, 0.0, -2.0, 2.0, 6.0, ftol=1e-12)
    assert 0.0 <= fb <= 1e-12 and b == pytest.approx(2.0 ** (1 / 3), abs=1e-12)
    assert payload == ("at", b) and len(calls) < 20


@pytest.mark.parametrize("name, fn, a, b", [
    ("cubic", lambda x: x ** 3 - 2.0, 0.0, 2.0),
    ("convex", lambda x: math.exp(3 * x) - 3.0, 0.0, 1.0),
    ("concave", lambda x: 1.0 - 0.2 / (x + 0.05), 0.0, 1.0),
    ("belt-like", lambda x: 1.25 * x - 0.3 - 0.4 * math.sqrt(abs(x) + 0.01), 0.0, 1.0),
])
def test_nonnegative_end_lands_within_ftol_past_brentqs_root(name, fn, a, b):
    """From a 1 cm bracket around scipy's brentq root (as a pick model refines) and from the
    whole interval: the answer is on the non-negative side with ``0 <= f(b) <= ftol`` (or within
    xtol of the root) and the value returned is ``f(b)``."""
    from scipy.optimize import brentq

    from intercept.search.roots import nonnegative_end

    root = brentq(fn, a, b, xtol=1e-15, rtol=1e-15)
    for lo, hi in ((root - 0.004, root + 0.006), (a, b)):
        calls = []

        def f(x):
            calls.append(x)
            return fn(x), x

        x, fx, payload = nonnegative_end(f, lo, fn(lo), hi, fn(hi), ftol=1e-12, xtol=1e-12)
        assert fx == fn(x) and payload == x
        assert 0.0 <= fx <= 1e-12 or x - root <= 1e-12, (x, fx)
        assert root - 1e-12 <= x <= root + 1e-9
        assert len(calls) < 60
