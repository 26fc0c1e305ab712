"""Earliest admissible point of a quasi-convex ``t_r`` whose values are already known on a grid.

When ``t_r`` has been tabulated (one batched evaluation over the window, shared by every object
that comes along the same belt), the first crossing of ``t_o`` and ``t_r`` is bracketed by the
table for free; only the search phase (Algorithm 4.1 or 4.2) evaluates ``t_r``.

Model (as in :mod:`.bracket`): on ``[xs[0], xs[-1]]`` ``t_r`` is quasi-convex, so the admissible
set ``{g >= 0}`` (``g = t_o - t_r``) is one interval. If a node lies in it, the first admissible
node ``x_k`` and the node before it bracket its start. If none does, the interval (if any) is
narrower than the node spacing and lies around the node where g is largest: a golden-section
search for the maximum of g (t_r convex there makes g concave) over the two cells around that
node looks for it, unless g there is
so far below 0 that no such dip is plausible (g_max + 1.5 * the largest change of g to a
neighbouring node < 0).
"""

from __future__ import annotations

import math
from typing import Callable, Optional, Sequence

from intercept.exceptions import InvalidInput, UnknownName

from .bisection import Evaluator, check_common, run_bracket_search
from .bracket import _INVPHI, _REFINE, _XTOL, METHODS
from .result import CrossingResult, SearchStatus

__all__ = ["first_crossing_tabulated"]


def _max_g(ev: Evaluator, a: float, b: float, xtol: float):
    """Golden-section search for the maximum of g on [a, b] (g(a) < 0 known), stopped at the
    first admissible probe p: returns ``((q, p), x)`` with q the nearest probe left of p with
    g(q) < 0, or ``(None, argmax)`` if no probe is admissible."""
    inv = _INVPHI
    probes = {a: ev.g(a)}
    c, d = b - inv * (b - a), a + inv * (b - a)
    probes[c], probes[d] = ev.g(c), ev.g(d)
    lo, hi = a, b
    while True:
        ok = [x for x in sorted(probes) if probes[x] >= 0.0]
        if ok:
            p = ok[0]
            q = max(x for x in probes if x < p)
            return (q, p), p
        if hi - lo <= xtol or not lo < c < d < hi:
            return None, max(probes, key=probes.get)
        if probes[c] >= probes[d]:
            hi, d = d, c
            c = hi - inv * (hi - lo)
            probes[c] = ev.g(c)
        else:
            lo, c = c, d
            d = lo + inv * (hi - lo)
            probes[d] = ev.g(d)


def first_crossing_tabulated(t_r: Callable[[float], float], c1: float, c2: float, xs: Sequence[float],
                             values: Sequence[Optional[float]], *, tol: float = 1e-4,
                             method: str = "improved", valley_xtol: float = 1e-7,
                             max_iter: int = 200) -> CrossingResult:
    """Earliest x in ``[xs[0], xs[-1]]`` with ``g(x) = c1 x + c2 - t_r(x) >= 0``.

    Args:
        t_r: robot arrival time x [m] -> [s] (+inf where unreachable).
        c1, c2: the object line ``t_o(x) = c1 x + c2`` in [s/m] and [s]; c1 > 0.
        xs: increasing belt coordinates [m]; the ends are the interval's bounds.
        values: ``t_r`` at ``xs`` in [s] where known (None: evaluated when needed, counted).
        tol: tolerance on ``|t_o - t_r|`` in [s].
        method: ``"improved"`` (Algorithm 4.2) or ``"bisection"`` (Algorithm 4.1).
        valley_xtol: resolution [m] of the search for a sub-grid admissible dip.

    Returns:
        A :class:`CrossingResult`: kind ``"waiting"`` (admissible at ``xs[0]``), ``"crossing"``
        or ``"none"``; its evaluations count only the calls made here (known values are free).
    """
    if len(xs) < 2 or len(values) != len(xs):
        raise InvalidInput(f"xs needs at least 2 increasing points and values one per point, got {len(xs)} and {len(values)}")
    c1f, c2f, lof, hif, tolf, n = check_common(t_r, c1, c2, xs[0], xs[-1], tol, max_iter)
    if c1f <= 0.0:
        raise InvalidInput(f"c1 must be > 0 (1 / belt speed, in [s/m]), got {c1f!r}")
    if not isinstance(method, str) or method not in _REFINE:
        raise UnknownName("method", method if isinstance(method, str) else repr(method), METHODS)
    xs = [float(x) for x in xs]
    if any(b <= a for a, b in zip(xs, xs[1:])):
        raise InvalidInput("xs must be strictly increasing")
    ev = Evaluator(t_r, c1f, c2f)
    for x, v in zip(xs, values):
        if v is not None:
            ev.seed(x, float(v))

    def result(kind, root, status, bracket, n_bracket, search=None, split=None):
        calls = tuple(ev.calls)
        return CrossingResult(kind=kind, root=root, t_r_root=None if root is None else ev.t_r(root),
                              residual=None if root is None else ev.g(root), status=status, split=split,
                              bracket=bracket, bracket_evaluations=n_bracket, search=search,
                              evaluations=len(calls), iterates=calls, method=method)

    if ev.g(xs[0]) >= 0.0:
        return result("waiting", xs[0], SearchStatus.CONVERGED, None, len(ev.calls))
    known = [i for i, v in enumerate(values) if v is not None or i == 0]
    first = next((i for i in known if ev.g(xs[i]) >= 0.0), None)
    if first is None and values[-1] is None:
        # The right end is an exact edge beyond the last node: needed if g rises towards it.
        inner = [i for i in known if i < len(xs) - 1]
        if len(inner) < 2 or ev.g(xs[inner[-1]]) >= ev.g(xs[inner[-2]]):
            known.append(len(xs) - 1)
            if ev.g(xs[-1]) >= 0.0:
                first = len(xs) - 1
    if first is not None:
        prev = max(i for i in known if i < first)
        bracket = (xs[prev], xs[first])
        n_bracket = len(ev.calls)
        search = run_bracket_search(ev, bracket[0], bracket[1], tolf, n, _XTOL, method, _REFINE[method])
        return result("crossing", search.root, search.status, bracket, n_bracket, search)
    # No admissible node: look for a dip narrower than the grid around the best node.
    gs = [(ev.g(xs[i]), i) for i in known]
    g_best, i_best = max(gs)
    pos = [i for _, i in gs].index(i_best)
    neighbours = [gs[j][0] for j in (pos - 1, pos + 1) if 0 <= j < len(gs) and math.isfinite(gs[j][0])]
    change = max((abs(g_best - g) for g in neighbours), default=math.inf)
    n_bracket = len(ev.calls)
    if not math.isfinite(g_best) or g_best + 1.5 * change < 0.0:
        return result("none", None, SearchStatus.NO_SIGN_CHANGE, None, n_bracket)
    i_lo = known[max(pos - 1, 0)]
    i_hi = known[min(pos + 1, len(known) - 1)]
    a, b = xs[i_lo], xs[i_hi]
    if ev.g(a) >= 0.0:
        return result("waiting" if i_lo == 0 else "crossing", a, SearchStatus.CONVERGED, None, len(ev.calls))
    bracket, m = _max_g(ev, a, b, valley_xtol)
    n_bracket = len(ev.calls)
    if bracket is None:
        return result("none", None, SearchStatus.NO_SIGN_CHANGE, None, n_bracket, split=m)
    search = run_bracket_search(ev, bracket[0], bracket[1], tolf, n, _XTOL, method, _REFINE[method])
    return result("crossing", search.root, search.status, bracket, n_bracket, search, split=m)
