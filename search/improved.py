"""Improved binary search (Algorithm 4.2 of Shin et al., CIRA 2007).

Each iteration is one bisection step followed by one interpolation step: ``t_r`` is replaced
by the piecewise-linear ``t~_r`` through ``(x_i, t_r(x_i))``, ``(x_m, t_r(x_m))``,
``(x_f, t_r(x_f))`` (Eq. 4), its intersection ``x~`` with ``t_o`` is taken in the half whose
ends differ in the sign of g (Eq. 5), ``t_r(x~)`` is evaluated, and the bracket becomes the
part of that half on which g still changes sign (steps 4-7). The new bracket always lies in the
half bisection would keep, so its width shrinks at least as fast as bisection's.
"""

from __future__ import annotations

import math
from typing import Optional, Tuple

from .bisection import ArrivalTime, Evaluator, prepare, run_bracket_search
from .result import SearchResult

__all__ = ["improved_bisection"]


def _interpolate(a: float, b: float, g_a: float, g_b: float) -> float:
    """Zero of the straight line through ``(a, g_a)``, ``(b, g_b)``, in [m].

    Since ``t_o`` is linear, this is the intersection of ``t_o`` with the chord of ``t_r``
    between a and b, i.e. Eq. (5), written in the better-conditioned regula-falsi form.
    Falls back to the midpoint when a value is infinite (the chord is undefined) or the
    intersection does not fall strictly inside ``(a, b)`` (rounding).
    """
    mid = a + 0.5 * (b - a)
    if math.isinf(g_a) or math.isinf(g_b):
        return mid
    x = a - g_a * (b - a) / (g_b - g_a)
    return x if a < x < b else mid


def refine_by_chord(ev: Evaluator, a: float, b: float, g_a: float, g_b: float, tol: float
                    ) -> Tuple[float, float, float, float, Optional[float]]:
    """Steps 2-7 of Algorithm 4.2 inside the half ``[a, b]`` already chosen (g_a, g_b differ).

    Returns the narrowed bracket with its g values, and ``x~`` as the root if
    ``|g(x~)| < tol`` in [s], else None.
    """
    x = _interpolate(a, b, g_a, g_b)
    if not a < x < b:            # the half is at floating-point resolution: nothing to refine
        return a, b, g_a, g_b, None
    g_x = ev.g(x)
    if abs(g_x) < tol:        # step 3
        return a, b, g_a, g_b, x
    if (g_x > 0.0) != (g_a > 0.0):   # steps 4 and 6: the sign change is between a and x~
        return a, x, g_a, g_x, None
    return x, b, g_x, g_b, None      # steps 5 and 7: it is between x~ and b


def improved_bisection(t_r: ArrivalTime, c1: float, c2: float, lo: float, hi: float, *,
                       tol: float = 1e-4, t_r_lo: Optional[float] = None,
                       t_r_hi: Optional[float] = None, max_iter: int = 200,
                       xtol: float = 1e-12) -> SearchResult:
    """Improved binary search for ``t_o(x) = t_r(x)`` on ``[lo, hi]`` (Algorithm 4.2).

    Assumes, as the paper does, a unique intersection in ``[lo, hi]``. Iteration k:

    1. evaluate ``t_r`` at ``x_m = (x_i + x_f) / 2``;
    2. take the half ``[x_i, x_m]`` if g changes sign on it, else ``[x_m, x_f]`` if g changes
       sign on it, else stop with ``NO_SIGN_CHANGE`` (step 8);
    3. intersect ``t_o`` with the chord of ``t_r`` over that half (Eqs. 4-5), giving ``x~``;
    4. evaluate ``t_r(x~)``; stop ``CONVERGED`` if ``|g(x~)| < tol`` (step 3);
    5. keep ``[x_i, x~]``, ``[x~, x_m]``, ``[x_m, x~]`` or ``[x~, x_f]``, whichever has the
       sign change (steps 4-7).

    Deviations from the paper: the ends are checked first (stop at an end with
    ``|g| < tol``, left end first, without iterating); ``|g(x_m)| < tol`` also stops, as the
    value is known anyway; ``NO_SIGN_CHANGE`` is decided from ``g(x_m)`` before ``x~`` is
    evaluated; where ``t_r`` is ``+inf`` at an end of the half (the chord is undefined) or the
    intersection is not strictly inside the half, ``x~`` is the half's midpoint.

    Args, returns and raises are those of :func:`bisection` (``method="improved"``); each
    iteration costs up to two evaluations of ``t_r``.
    """
    ev, lof, hif, tolf, n, xtolf = prepare(t_r, c1, c2, lo, hi, tol, t_r_lo, t_r_hi,
                                           max_iter, xtol)
    return run_bracket_search(ev, lof, hif, tolf, n, xtolf, "improved", refine_by_chord)
