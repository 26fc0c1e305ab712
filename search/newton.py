"""Safeguarded Newton search for the crossing of ``t_o`` and ``t_r`` on a sign-change bracket.

On a bracket ``[lo, hi]`` with ``g = t_o - t_r`` of opposite signs at the ends, the first point
is the root of the parabola through the ends and the nearest further known point of the curve
(the table's neighbouring node; the chord's root without one): their values are known for free.
Every later point is a Newton step ``x - g(x) / g'(x)`` from the last point, with
``g' = c1 - dt_r/dx`` from a derivative callable (where there is none, the root of the parabola
through the three latest points, Muller's step). A step is replaced by the bracket's midpoint when it leaves the bracket or
when it would not halve the step before last (the safeguard of Numerical Recipes' ``rtsafe``),
or when the bracket has not halved over the last two steps, so the bracket shrinks at least
like bisection's every other step and the search cannot leave it: on a bracket holding one crossing (what the callers hand over) it finds that crossing, never
a later one. It stops, like Algorithms 4.1 and 4.2, at the first point with ``|g| < tol``.
"""

from __future__ import annotations

import math
from typing import Callable, Optional, Sequence

from .bisection import ArrivalTime, Evaluator, _sign, prepare
from .improved import _interpolate
from .result import SearchResult, SearchStatus

__all__ = ["newton", "run_newton_search"]

Slope = Callable[[float], Optional[float]]  # x [m] -> dt_r/dx [s/m], or None where unknown


def _quadratic_root(pts, lo: float, hi: float) -> Optional[float]:
    """Root in ``(lo, hi)`` of the parabola through three points ``(x, g)`` (finite, distinct
    x), or None: the first root of ``g`` the parabola puts inside the bracket."""
    (x0, g0), (x1, g1), (x2, g2) = pts
    if len({x0, x1, x2}) < 3:
        return None
    f01 = (g1 - g0) / (x1 - x0)
    f12 = (g2 - g1) / (x2 - x1)
    f2 = (f12 - f01) / (x2 - x0)
    # g(x) = g0 + f01 (x - x0) + f2 (x - x0)(x - x1) = A t^2 + B t + g0 with t = x - x0
    A, B = f2, f01 - f2 * (x1 - x0)
    roots = []
    if abs(A) * (hi - lo) <= 1e-12 * abs(B):
        if B != 0.0:
            roots.append(-g0 / B)
    else:
        disc = B * B - 4.0 * A * g0
        if disc < 0.0:
            return None
        r = math.sqrt(disc)
        q = -0.5 * (B + math.copysign(r, B))  # the stable form of the two roots
        roots += [q / A] + ([g0 / q] if q != 0.0 else [])
    inside = sorted(x0 + t for t in roots if lo < x0 + t < hi)
    return inside[0] if inside else None


def _aimed(x: float, aim: float, dg: float, c1: float, lo: float, hi: float) -> float:
    """``x`` (a step aimed at ``g = 0``, with ``g' ~ dg`` there) moved on to aim at ``g = aim``: by
    ``aim / dg``, at most ``2 aim / c1`` (the catch time moves by at most ``2 aim``), kept inside
    the bracket."""
    if not dg > 0.0 or not lo < x < hi:
        return x
    y = x + aim / max(dg, 0.5 * c1)
    return y if y < hi else x


def _cubic_root(pts, lo: float, hi: float, x: float) -> Optional[float]:
    """Root in ``(lo, hi)`` of the cubic through four points ``(x, g)`` (distinct x) found by
    Newton's method on it from ``x`` (the parabola's root), with the cubic's slope there, or None."""
    (x0, g0), (x1, g1), (x2, g2), (x3, g3) = pts
    if len({x0, x1, x2, x3}) < 4:
        return None
    # Newton's divided differences: g = g0 + d1 (t - x0) + d2 (t - x0)(t - x1) + d3 (t - x0)(t - x1)(t - x2)
    f01, f12, f23 = (g1 - g0) / (x1 - x0), (g2 - g1) / (x2 - x1), (g3 - g2) / (x3 - x2)
    f012, f123 = (f12 - f01) / (x2 - x0), (f23 - f12) / (x3 - x1)
    d1, d2, d3 = f01, f012, (f123 - f012) / (x3 - x0)
    for _ in range(8):
        a, b, c = x - x0, x - x1, x - x2
        v = g0 + a * (d1 + b * (d2 + c * d3))
        dv = d1 + d2 * (a + b) + d3 * (a * b + a * c + b * c)
        if not dv > 0.0:  # g rises through the crossing
            return None
        step = v / dv
        x -= step
        if not lo < x < hi:
            return None
        if abs(step) <= 1e-15 * (1.0 + abs(x)):
            break
    return x


def run_newton_search(ev: Evaluator, lo: float, hi: float, tol: float, max_iter: int, xtol: float,
                      hints: Sequence[tuple] = (), first: Optional[float] = None, aim: float = 0.0,
                      early: Optional[float] = None) -> SearchResult:
    """The safeguarded Newton loop on ``[lo, hi]`` (see the module docstring). ``hints``:
    further known points ``(x, t_r(x))`` of the same curve near the bracket (the table's
    neighbouring nodes): the first step is the root of the cubic through the bracket's ends and
    the two nearest of them (one on each side), else of the parabola through the ends and the
    nearest, free information, instead of the chord's. ``first``: the caller's estimate of the
    crossing (a model of the curve), tried first where it lies in the bracket. ``aim`` [s]
    (0 <= aim < tol): the steps aim at ``g = aim``, just on the admissible side, where the
    caller prefers an answer a little early to one a little late (every step moves the catch
    time by at most ``2 aim`` from the step aimed at 0). ``early`` [s] (aim < early <= tol,
    default tol): an admissible point counts as converged only where ``g < early`` (a late one
    where ``g > -tol``, as before): an answer early by at most that."""
    start, d_start = len(ev.calls), ev.derivatives
    g_lo, g_hi = ev.g(lo), ev.g(hi)
    iterations = 0

    def done(status: SearchStatus, root: Optional[float], residual: Optional[float]) -> SearchResult:
        calls = tuple(ev.calls[start:])
        return SearchResult(root=root, residual=residual, evaluations=len(calls), iterations=iterations,
                            status=status, iterates=calls, bracket=(lo, hi), method="newton",
                            derivatives=ev.derivatives - d_start)

    early = tol if early is None else early

    def converged(g: float) -> bool:
        return -tol < g < early

    if converged(g_lo):
        return done(SearchStatus.CONVERGED, lo, g_lo)
    if converged(g_hi):
        return done(SearchStatus.CONVERGED, hi, g_hi)
    if _sign(g_lo) == _sign(g_hi):
        return done(SearchStatus.NO_SIGN_CHANGE, None, None)

    def unfinished(status: SearchStatus) -> SearchResult:
        root, residual = (lo, g_lo) if g_lo > 0.0 else (hi, g_hi)
        return done(status, root, residual)

    x = _interpolate(lo, hi, g_lo, g_hi)
    if math.isfinite(g_lo) and math.isfinite(g_hi):
        near = sorted(((min(abs(hx - lo), abs(hx - hi)), hx, ev.c1 * hx + ev.c2 - ht) for hx, ht in hints
                       if ht is not None and math.isfinite(ht) and not lo <= hx <= hi), key=lambda h: h[0])
        if near:
            q = _quadratic_root([(lo, g_lo), (hi, g_hi), (near[0][1], near[0][2])], lo, hi)
            if q is not None:
                x = q
                if len(near) >= 2 and (near[0][1] < lo) != (near[1][1] < lo):
                    cub = _cubic_root([(lo, g_lo), (hi, g_hi)] + [(h[1], h[2]) for h in near[:2]], lo, hi, q)
                    x = q if cub is None else cub
    if first is not None and lo < first < hi:
        x = first
    elif aim > 0.0 and math.isfinite(g_lo) and math.isfinite(g_hi):
        x = _aimed(x, aim, (g_hi - g_lo) / (hi - lo), ev.c1, lo, hi)
    step_old = step = hi - lo  # |last step| and |the one before|, for the safeguard
    widths = [hi - lo]  # bracket widths, for the second safeguard
    seen = [(lo, g_lo), (hi, g_hi)]  # evaluated points in order, for Muller's step
    last: Optional[tuple] = None  # the previous point (x, g) for a secant
    while True:
        if hi - lo <= xtol or not lo < x < hi:
            return unfinished(SearchStatus.BRACKET_COLLAPSED)
        if iterations >= max_iter:
            return unfinished(SearchStatus.MAX_ITERATIONS)
        iterations += 1
        g_x = ev.g(x)
        if converged(g_x):
            return done(SearchStatus.CONVERGED, x, g_x)
        if _sign(g_x) == _sign(g_lo):
            lo, g_lo = x, g_x
        else:
            hi, g_hi = x, g_x
        dg = ev.dg(x) if math.isfinite(g_x) else None
        cand = None
        if dg is not None and dg != 0.0 and math.isfinite(dg):
            cand = x - g_x / dg
            if aim > 0.0:
                cand = _aimed(cand, aim, dg, ev.c1, lo, hi)
        elif math.isfinite(g_x):
            # no derivative: the parabola through the three latest points (Muller's step),
            # else the secant through the latest two
            recent = [p for p in seen[-2:] if math.isfinite(p[1])] + [(x, g_x)]
            if len(recent) == 3:
                cand = _quadratic_root(sorted(recent), lo, hi)
            if cand is None and last is not None and math.isfinite(last[1]) and last[1] != g_x:
                cand = x - g_x * (x - last[0]) / (g_x - last[1])  # secant
        seen.append((x, g_x))
        last = (x, g_x)
        mid = lo + 0.5 * (hi - lo)
        widths.append(hi - lo)
        # rtsafe's safeguard: inside the bracket, and at most half the step before last; and
        # the bracket must halve every two steps (a misleading derivative gives small steps
        # that all pass the first test): otherwise bisect
        if cand is not None and (not lo < cand < hi or abs(cand - x) > 0.5 * step_old
                                 or (len(widths) >= 3 and widths[-1] > 0.5 * widths[-3])):
            cand = None
        if cand is None:
            cand = mid
        step_old, step = step, abs(cand - x)
        x = cand


def newton(t_r: ArrivalTime, c1: float, c2: float, lo: float, hi: float, *, dt_r: Optional[Slope] = None,
           tol: float = 1e-4, t_r_lo: Optional[float] = None, t_r_hi: Optional[float] = None,
           max_iter: int = 200, xtol: float = 1e-12) -> SearchResult:
    """Safeguarded Newton search for ``t_o(x) = t_r(x)`` on ``[lo, hi]``.

    Args:
        t_r: robot arrival time x [m] -> [s]; ``+inf`` where unreachable.
        dt_r: its derivative x [m] -> [s/m] (None, or returning None: secant steps instead).
            Derivatives are counted in the result's ``derivatives``, apart from ``evaluations``.
        c1, c2, lo, hi, tol, t_r_lo, t_r_hi, max_iter, xtol: as for :func:`bisection`.

    Returns:
        A :class:`SearchResult` (``method="newton"``); ``NO_SIGN_CHANGE`` if g has the same sign
        at both ends.
    """
    ev, lof, hif, tolf, n, xtolf = prepare(t_r, c1, c2, lo, hi, tol, t_r_lo, t_r_hi, max_iter, xtol)
    if dt_r is not None:
        if not callable(dt_r):
            from intercept.exceptions import InvalidInput

            raise InvalidInput(f"dt_r must be a callable x [m] -> dt_r/dx [s/m] or None, got {dt_r!r}")
        ev.set_slope(dt_r)
    return run_newton_search(ev, lof, hif, tolf, n, xtolf)
