"""Evaluation counts of a general root finder (scipy's ``brentq``, ``toms748``, ...) on the same
bracket and stopping rule as the searches: the reference peers of benchmarks and notebooks
(scipy itself is never imported here)."""

from __future__ import annotations

from typing import Callable, Optional

__all__ = ["peer_evaluations"]


class _Within(Exception):
    pass


def peer_evaluations(solver: Callable, g: Callable[[float], float], a: float, b: float, g_a: float, g_b: float,
                     tol: float, *, xtol: float = 1e-12, maxiter: int = 200, on_error: Optional[int] = None) -> int:
    """Evaluations of ``g`` that ``solver(f, a, b, xtol=..., maxiter=...)`` makes on ``[a, b]``
    until ``|g| < tol`` (the first such point stops it, as the searches stop); ``g_a``, ``g_b``:
    the bracket's end values, given, so not counted. ``on_error``: returned if the solver raises
    ValueError or RuntimeError (by default those propagate)."""
    known = {a: g_a, b: g_b}
    count = [0]

    def f(x):
        if x in known:
            return known[x]
        count[0] += 1
        v = g(x)
        if abs(v) < tol:
            raise _Within
        return v

    try:
        solver(f, a, b, xtol=xtol, maxiter=maxiter)
    except _Within:
        pass
    except (ValueError, RuntimeError):
        if on_error is None:
            raise
        return on_error
    return count[0]
