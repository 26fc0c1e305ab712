"""Binary search for the intersection of the robot and object arrival times (Algorithm 4.1).

Setting (Shin et al., CIRA 2007, Sec. IV): the object reaches position x in [m] at
``t_o(x) = c1 * x + c2`` in [s]; the robot reaches it at ``t_r(x)`` in [s], a black-box
callable that may return ``+inf`` where x cannot be reached. The searches look for a zero of
``g(x) = t_o(x) - t_r(x)`` in [s] to within ``|g| < tol``; x is admissible where ``g >= 0``.

This module also holds the pieces shared with :mod:`.improved` and :mod:`.bracket`: input
validation, the counting and caching evaluator of ``t_r``, and the bracketing loop.
"""

from __future__ import annotations

import math
import operator
from typing import Callable, Dict, List, Optional, Tuple

from intercept.exceptions import InvalidInput

from .result import SearchResult, SearchStatus

__all__ = ["bisection"]

ArrivalTime = Callable[[float], float]
# refine(ev, a, b, g_a, g_b, tol) -> (a, b, g_a, g_b, root or None): narrows a sign-change
# bracket, or returns a root with |g| < tol.
Refine = Callable[["Evaluator", float, float, float, float, float],
                  Tuple[float, float, float, float, Optional[float]]]


# ----------------------------------------------------------------------------- validation


def _brief(value: object) -> str:
    """A short repr for a message (integers too long to print are summarised)."""
    try:
        text = repr(value)
    except ValueError:  # an int beyond sys.get_int_max_str_digits()
        text = f"<{type(value).__name__} too large to print>"
    return text if len(text) <= 80 else text[:77] + "..."


def check_real(name: str, value: object, *, finite: bool = True) -> float:
    """``float(value)``, or :class:`InvalidInput` naming ``name`` if it is not a real number."""
    if isinstance(value, (bool, str, bytes)):
        raise InvalidInput(f"{name} must be a real number, got {_brief(value)}")
    try:
        out = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidInput(f"{name} must be a real number, got {_brief(value)}") from None
    except OverflowError:
        raise InvalidInput(f"{name} = {_brief(value)} is too large for a float") from None
    if math.isnan(out) or (finite and math.isinf(out)):
        raise InvalidInput(f"{name} must be finite, got {value!r}")
    return out


def check_common(t_r: object, c1: object, c2: object, lo: object, hi: object, tol: object,
                 max_iter: object) -> Tuple[float, float, float, float, float, int]:
    """Validate the arguments shared by every search; returns them as floats / int."""
    if not callable(t_r):
        raise InvalidInput(f"t_r must be a callable x [m] -> time [s], got {t_r!r}")
    c1f, c2f = check_real("c1", c1), check_real("c2", c2)
    lof, hif = check_real("lo", lo), check_real("hi", hi)
    if not lof < hif:
        raise InvalidInput(f"need lo < hi, got lo={lof!r}, hi={hif!r}")
    if not math.isfinite(hif - lof):
        raise InvalidInput(
            f"bracket [lo, hi] = [{lof!r}, {hif!r}] is too wide: hi - lo overflows a float")
    for name, x in (("lo", lof), ("hi", hif)):
        if not math.isfinite(c1f * x + c2f):
            raise InvalidInput(
                f"t_o({name}) = c1 * {name} + c2 = {c1f!r} * {x!r} + {c2f!r} overflows a float")
    tolf = check_real("tol", tol)
    if tolf <= 0.0:
        raise InvalidInput(f"tol must be > 0 (a time in [s]), got {tolf!r}")
    if isinstance(max_iter, bool):
        raise InvalidInput(f"max_iter must be a positive integer, got {max_iter!r}")
    try:
        n = operator.index(max_iter)  # type: ignore[arg-type]
    except TypeError:
        raise InvalidInput(f"max_iter must be a positive integer, got {max_iter!r}") from None
    if n < 1:
        raise InvalidInput(f"max_iter must be a positive integer, got {max_iter!r}")
    return c1f, c2f, lof, hif, tolf, n


def check_known(name: str, value: object) -> Optional[float]:
    """Validate a known robot arrival time (``None``, finite or ``+inf``)."""
    if value is None:
        return None
    out = check_real(name, value, finite=False)
    if out == -math.inf:
        raise InvalidInput(f"{name} must be finite or +inf (unreachable), got {value!r}")
    return out


# ----------------------------------------------------------------------------- evaluation


class Evaluator:
    """Counts, caches and checks the calls of ``t_r``; computes ``g = t_o - t_r`` in [s].

    A value is computed at most once per x. ``calls`` lists the ``(x, t_r(x))`` pairs of the
    real calls in order; values given by the caller (``seed``) are cached but not listed.
    """

    def __init__(self, t_r: ArrivalTime, c1: float, c2: float, slope: Optional[Callable[[float], Optional[float]]] = None):
        self._t_r = t_r
        self.c1, self.c2 = c1, c2
        self._cache: Dict[float, float] = {}
        self.calls: List[Tuple[float, float]] = []
        self._slope = slope
        self.derivatives = 0  # calls of the slope callable (dt_r/dx), apart from ``calls``

    def set_slope(self, slope: Optional[Callable[[float], Optional[float]]]) -> None:
        """Use ``slope`` (x -> dt_r/dx in [s/m], or None where unknown) for :meth:`dg`."""
        self._slope = slope

    def dg(self, x: float) -> Optional[float]:
        """``dg/dx = c1 - dt_r/dx`` in [s/m] at x, or None without a slope (counted)."""
        if self._slope is None:
            return None
        self.derivatives += 1
        raw = self._slope(x)
        if raw is None:
            return None
        try:
            d = float(raw)
        except (TypeError, ValueError, OverflowError):
            raise InvalidInput(f"dt_r({x!r}) returned {_brief(raw)}, not a slope in [s/m]") from None
        return self.c1 - d if math.isfinite(d) else None

    def seed(self, x: float, value: Optional[float]) -> None:
        """Record an already-known ``t_r(x)`` (not counted as an evaluation)."""
        if value is not None:
            self._cache[x] = value

    def t_r(self, x: float) -> float:
        """Robot arrival time at x in [s]; raises ValueError if the callable returns NaN."""
        try:
            return self._cache[x]
        except KeyError:
            pass
        raw = self._t_r(x)
        try:
            value = float(raw)
        except (TypeError, ValueError, OverflowError):
            raise InvalidInput(f"t_r({x!r}) returned {_brief(raw)}, not a time in [s]") from None
        if math.isnan(value):
            raise InvalidInput(
                f"t_r({x!r}) returned nan; t_r must return a time in [s], or +inf where x "
                "is unreachable")
        if value == -math.inf:
            raise InvalidInput(f"t_r({x!r}) returned -inf; unreachable points must be +inf")
        self._cache[x] = value
        self.calls.append((x, value))
        return value

    def g(self, x: float) -> float:
        """``t_o(x) - t_r(x)`` in [s]; ``-inf`` where ``t_r(x)`` is ``+inf``."""
        return self.c1 * x + self.c2 - self.t_r(x)


def _sign(v: float) -> int:
    return (v > 0.0) - (v < 0.0)


# ----------------------------------------------------------------------------- bracketing loop


def run_bracket_search(ev: Evaluator, lo: float, hi: float, tol: float, max_iter: int,
                       xtol: float, method: str, refine: Optional[Refine]) -> SearchResult:
    """The loop of Algorithm 4.1, with an optional ``refine`` step inside the kept half.

    Every iteration evaluates the midpoint, stops if ``|g(x_m)| < tol``, keeps the half whose
    ends differ in sign (left half first) or stops with ``NO_SIGN_CHANGE``, then lets
    ``refine`` narrow that half further (Algorithm 4.2) or stop on a converged point.
    """
    start = len(ev.calls)
    g_lo = ev.g(lo)
    g_hi = ev.g(hi)
    iterations = 0

    def done(status: SearchStatus, root: Optional[float], residual: Optional[float]) -> SearchResult:
        calls = tuple(ev.calls[start:])
        return SearchResult(root=root, residual=residual, evaluations=len(calls),
                            iterations=iterations, status=status, iterates=calls,
                            bracket=(lo, hi), method=method)

    # Not in the paper: an end of the bracket may already be the answer (left end first).
    if abs(g_lo) < tol:
        return done(SearchStatus.CONVERGED, lo, g_lo)
    if abs(g_hi) < tol:
        return done(SearchStatus.CONVERGED, hi, g_hi)

    def unfinished(status: SearchStatus) -> SearchResult:
        if _sign(g_lo) != _sign(g_hi):
            root, residual = (lo, g_lo) if g_lo > 0.0 else (hi, g_hi)
            return done(status, root, residual)
        return done(status, None, None)

    while True:
        x_m = lo + 0.5 * (hi - lo)
        if hi - lo <= xtol or not lo < x_m < hi:
            return unfinished(SearchStatus.BRACKET_COLLAPSED)
        if iterations >= max_iter:
            return unfinished(SearchStatus.MAX_ITERATIONS)
        iterations += 1
        g_m = ev.g(x_m)                                   # step 2
        if abs(g_m) < tol:                                # step 3
            return done(SearchStatus.CONVERGED, x_m, g_m)
        if _sign(g_m) != _sign(g_lo):                     # step 4: root in [x_i, x_m]
            hi, g_hi = x_m, g_m
        elif _sign(g_m) != _sign(g_hi):                   # step 5: root in [x_m, x_f]
            lo, g_lo = x_m, g_m
        else:                                             # step 6
            return done(SearchStatus.NO_SIGN_CHANGE, None, None)
        if refine is not None:
            lo, hi, g_lo, g_hi, root = refine(ev, lo, hi, g_lo, g_hi, tol)
            if root is not None:
                return done(SearchStatus.CONVERGED, root, ev.g(root))


def prepare(t_r: object, c1: object, c2: object, lo: object, hi: object, tol: object,
            t_r_lo: object, t_r_hi: object, max_iter: object, xtol: object
            ) -> Tuple[Evaluator, float, float, float, int, float]:
    """Validate the public arguments of a bracket search and build its evaluator."""
    c1f, c2f, lof, hif, tolf, n = check_common(t_r, c1, c2, lo, hi, tol, max_iter)
    xtolf = check_real("xtol", xtol)
    if xtolf < 0.0:
        raise InvalidInput(f"xtol must be >= 0 (a length in [m]), got {xtolf!r}")
    ev = Evaluator(t_r, c1f, c2f)  # type: ignore[arg-type]
    ev.seed(lof, check_known("t_r_lo", t_r_lo))
    ev.seed(hif, check_known("t_r_hi", t_r_hi))
    return ev, lof, hif, tolf, n, xtolf


# ----------------------------------------------------------------------------- public


def bisection(t_r: ArrivalTime, c1: float, c2: float, lo: float, hi: float, *,
              tol: float = 1e-4, t_r_lo: Optional[float] = None, t_r_hi: Optional[float] = None,
              max_iter: int = 200, xtol: float = 1e-12) -> SearchResult:
    """Binary search for ``t_o(x) = t_r(x)`` on ``[lo, hi]`` (Algorithm 4.1 of Shin et al.).

    Assumes, as the paper does, a unique intersection in ``[lo, hi]``. Each iteration halves
    the bracket at ``x_m = (x_i + x_f) / 2`` (step 2), stops if ``|g(x_m)| < tol`` (step 3),
    keeps ``[x_i, x_m]`` if g changes sign there (step 4), else ``[x_m, x_f]`` if it changes
    sign there (step 5), else stops with ``NO_SIGN_CHANGE`` (step 6).

    Deviation from the paper: the ends are checked first, and if ``|g(lo)| < tol`` (else
    ``|g(hi)| < tol``) the search stops ``CONVERGED`` at that end without iterating.

    Args:
        t_r: robot arrival time x [m] -> [s]; ``+inf`` where unreachable (``g = -inf``).
            A NaN raises ValueError naming x.
        c1: slope of the object arrival time ``t_o(x) = c1 * x + c2`` in [s/m].
        c2: offset of ``t_o`` in [s].
        lo, hi: the initial bracket ``[x_i1, x_f1]`` in [m], finite, ``lo < hi``.
        tol: tolerance delta on ``|t_o - t_r|`` in [s], > 0.
        t_r_lo, t_r_hi: already-known ``t_r(lo)``, ``t_r(hi)`` in [s]; not re-evaluated and
            not counted.
        max_iter: maximum number of midpoints.
        xtol: stop with ``BRACKET_COLLAPSED`` once ``hi - lo <= xtol`` in [m].

    Returns:
        A :class:`SearchResult` (``method="bisection"``).

    Raises:
        InvalidInput: bad arguments (the message names the value), or ``t_r`` returned NaN.
    """
    ev, lof, hif, tolf, n, xtolf = prepare(t_r, c1, c2, lo, hi, tol, t_r_lo, t_r_hi,
                                           max_iter, xtol)
    return run_bracket_search(ev, lof, hif, tolf, n, xtolf, "bisection", None)
