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
from typing import Callable, List, Optional, Sequence, Tuple

from intercept.exceptions import InvalidInput, UnknownName

from .bisection import Evaluator, check_common
from .bracket import _INVPHI, _XTOL, METHODS, search_phase
from .result import CrossingResult, SearchStatus

__all__ = ["first_crossing_tabulated", "dip_cells", "golden_until_nonnegative"]


def dip_cells(xs: Sequence[float], g: Sequence[float], t: Optional[Sequence[float]] = None) -> List[Tuple[int, int]]:
    """Index ranges ``(i, j)`` of ``xs`` between which ``g = t_o - t_r`` (all < 0 at the nodes)
    may peak above 0 between nodes, earliest first. Signs of such a dip:

    * around the largest g, when it is within 1.5 times its change to a neighbour of 0;
    * the same around the node of smallest ``t`` (t_r's valley) if ``t`` is given;
    * a cell where the secants of the cells on either side (g rising into it, falling out of
      it) meet above 0 inside it: a kink of t_r between two nodes (the slowest joint changing,
      or a joint's travel passing through 0) that the nodes straddle.
    """
    n = len(xs)
    out: List[Tuple[int, int]] = []
    isfin = [math.isfinite(v) for v in g]
    fin = [k for k in range(n) if isfin[k]]
    if not fin:
        return out
    centres = [max(fin, key=lambda k: g[k])]
    if t is not None:
        centres.append(min(fin, key=lambda k: t[k]))
    for best in centres:
        nb = [abs(g[best] - g[k]) for k in (best - 1, best + 1) if 0 <= k < n and isfin[k]]
        if g[best] + 1.5 * (max(nb) if nb else math.inf) >= 0.0:
            out.append((max(best - 1, 0), min(best + 1, n - 1)))
    # Secant slopes of the cells (None where an end is not finite).
    slope = [(g[k + 1] - g[k]) / (xs[k + 1] - xs[k]) if isfin[k] and isfin[k + 1] else None for k in range(n - 1)]
    for i in range(n - 1):  # the cell (i, i + 1)
        if slope[i] is None:
            continue
        sl = slope[i - 1] if i >= 1 else None  # secant rising into the cell
        sr = slope[i + 1] if i + 1 < n - 1 else None  # falling out of it
        h = xs[i + 1] - xs[i]
        if sl is not None and sr is not None:
            if sl > 0.0 > sr:
                x = (g[i + 1] - g[i] + sl * xs[i] - sr * xs[i + 1]) / (sl - sr)
                if xs[i] < x < xs[i + 1] and g[i] + sl * (x - xs[i]) >= 0.0:
                    out.append((i, i + 1))
        elif sl is not None:  # the last cell: only the left secant
            if sl > 0.0 and g[i] + sl * h >= 0.0 > g[i + 1]:
                out.append((i, i + 1))
        elif sr is not None:  # the first cell: only the right secant
            if sr < 0.0 and g[i + 1] - sr * h >= 0.0 > g[i]:
                out.append((i, i + 1))
    return sorted(set(out))


def golden_until_nonnegative(f: Callable[[float], float], a: float, b: float, xtol: float,
                             slope: float = math.inf, f_a: Optional[float] = None,
                             f_b: Optional[float] = None) -> Tuple[Optional[float], dict]:
    """Golden-section search for the maximum of ``f`` on ``[a, b]``, stopped at the first probe
    where ``f >= 0``, when the bracket is narrower than ``xtol``, or when even ``slope`` (a bound
    of |f'|) cannot lift the best value found above 0 over what is left of the bracket. (No bound
    from the probes' values alone: near t_r's valley t_o - t_r can be convex or concave on either
    side, so a dip narrower than the probes' spacing stays possible until ``xtol``.)

    Returns ``(x, probes)``: the earliest probe with ``f(x) >= 0`` (None if none), and every
    probe's value (``{x: f(x)}``; ``a`` and ``b`` included if their values are given)."""
    probes = {} if f_a is None else {a: f_a}
    if f_b is not None:
        probes[b] = f_b
    lo, hi = a, b
    c, d = hi - _INVPHI * (hi - lo), lo + _INVPHI * (hi - lo)
    probes[c], probes[d] = f(c), f(d)
    while True:
        ok = [x for x in sorted(probes) if probes[x] >= 0.0]
        if ok:
            return ok[0], probes
        if hi - lo <= xtol or not lo < c < d < hi or max(probes[c], probes[d]) + slope * (hi - lo) < 0.0:
            return None, probes
        if probes[c] >= probes[d]:
            hi, d = d, c
            c = hi - _INVPHI * (hi - lo)
            probes[c] = f(c)
        else:
            lo, c = c, d
            d = lo + _INVPHI * (hi - lo)
            probes[d] = f(d)


def _max_g(ev: Evaluator, a: float, b: float, xtol: float):
    """Golden-section search for the maximum of g on [a, b] (g(a) < 0 known), stopped at the
    first admissible probe p: returns ``((q, p), x)`` with q the nearest probe left of p with
    g(q) < 0, or ``(None, argmax)`` if no probe is admissible."""
    p, probes = golden_until_nonnegative(ev.g, a, b, xtol, f_a=ev.g(a), f_b=ev.g(b))
    if p is None:
        return None, max(probes, key=probes.get)
    return (max(x for x in probes if x < p), p), p


# (three points around a span, a, b, c1, c2) -> (x, upper bound of g on [a, b], dip start or None)
DipBound = Callable[[Tuple[float, float, float], float, float, float, float],
                    Optional[Tuple[float, float, Optional[float]]]]


def _dip(ev: Evaluator, pts: List[float], lo_k: int, hi_k: int, xtol: float, dip_bound: Optional[DipBound]):
    """An admissible point between ``pts[lo_k]`` and ``pts[hi_k]`` (g < 0 at every known point
    there), as :func:`_max_g` returns it. With ``dip_bound`` (the caller's model of the curve:
    ``(three points around the span, a, b, c1, c2) -> (x, upper bound of g on [a, b], the
    model's first crossing or None)`` or None), a bound below 0 rules the dip out with no evaluation, and a bound above 0 names the
    point to try first; the golden-section search runs only where the model has no answer or
    its point is not admissible. Returns ``(bracket, x, start)``: ``start`` the model's
    estimate of where the dip begins (for the search phase's first step), or None."""
    a, b = pts[lo_k], pts[hi_k]
    if dip_bound is not None:
        extra: List[float] = []
        if hi_k - lo_k == 2:
            trio: Optional[Tuple[float, float, float]] = (a, pts[lo_k + 1], b)
        elif hi_k - lo_k == 1 and lo_k >= 1:
            trio = (pts[lo_k - 1], a, b)
        elif hi_k - lo_k == 1 and hi_k + 1 < len(pts):
            trio = (a, b, pts[hi_k + 1])
        elif hi_k - lo_k == 1:  # a piece of two points: its midpoint is the third
            m = 0.5 * (a + b)
            if ev.g(m) >= 0.0:
                return (a, m), m, None
            trio, extra = (a, m, b), [m]
        else:
            trio = None
        est = dip_bound(trio, a, b, ev.c1, ev.c2) if trio is not None else None
        if est is not None:
            x, top, start = est
            if top < 0.0:
                return None, x, None
            if a < x < b and ev.g(x) >= 0.0:
                left = max(p for p in pts[lo_k:hi_k + 1] + extra if p < x)
                return (left, x), x, start
    return _max_g(ev, a, b, xtol) + (None,)


def first_crossing_tabulated(t_r: Callable[[float], float], c1: float, c2: float, xs: Sequence[float],
                             values: Sequence[Optional[float]], *, tol: float = 1e-4,
                             method: str = "improved", valley_xtol: float = 1e-7,
                             max_iter: int = 200, dt_r: Optional[Callable[[float], Optional[float]]] = None,
                             dip_bound: Optional[DipBound] = None,
                             dips: Optional[Callable[[int], Optional[List[Tuple[int, int]]]]] = None,
                             aim: float = 0.0, early: Optional[float] = None) -> CrossingResult:
    """Earliest x in ``[xs[0], xs[-1]]`` with ``g(x) = c1 x + c2 - t_r(x) >= 0``.

    Args:
        t_r: robot arrival time x [m] -> [s] (+inf where unreachable).
        c1, c2: the object line ``t_o(x) = c1 x + c2`` in [s/m] and [s]; c1 > 0.
        xs: increasing belt coordinates [m]; the ends are the interval's bounds.
        values: ``t_r`` at ``xs`` in [s] where known (None: evaluated when needed, counted).
        tol: tolerance on ``|t_o - t_r|`` in [s].
        method: ``"newton"`` (safeguarded Newton, :mod:`.newton`), ``"improved"`` (Algorithm
            4.2) or ``"bisection"`` (Algorithm 4.1).
        valley_xtol: resolution [m] of the search for a sub-grid admissible dip.
        dt_r: derivative of ``t_r`` x [m] -> [s/m] (or None where unknown), for ``"newton"``.
        dip_bound: the caller's bound of ``g`` between known points (see :func:`_dip`), used
            by every method to rule out or locate a dip narrower than the grid; None: the
            golden-section search alone.
        dips: the caller's :func:`dip_cells` of the first ``k`` points of ``xs`` (all with
            known values below ``t_o``), ``k -> cells`` or None where it has none (a memo kept
            across objects); None: computed here.
        aim: for ``"newton"``, the g [s] its steps aim at (0 <= aim < tol; see
            :func:`~.newton.run_newton_search`): an answer a little early rather than a little late.
        early: for ``"newton"``, an admissible point converges only where ``g < early`` [s]
            (aim < early <= tol; default tol).

    Returns:
        A :class:`CrossingResult`: kind ``"waiting"`` (admissible at ``xs[0]``), ``"crossing"``
        or ``"none"``; its evaluations count only the calls made here (known values are free).
    """
    if len(xs) < 2 or len(values) != len(xs):
        raise InvalidInput(f"xs needs at least 2 increasing points and values one per point, got {len(xs)} and {len(values)}")
    c1f, c2f, lof, hif, tolf, n = check_common(t_r, c1, c2, xs[0], xs[-1], tol, max_iter)
    if c1f <= 0.0:
        raise InvalidInput(f"c1 must be > 0 (1 / belt speed, in [s/m]), got {c1f!r}")
    if not (isinstance(aim, (int, float)) and 0.0 <= aim < tolf):
        raise InvalidInput(f"aim must be a number in [0, tol) [s], got {aim!r} (tol = {tolf!r})")
    if early is not None and not (isinstance(early, (int, float)) and aim < early <= tolf):
        raise InvalidInput(f"early must be a number in (aim, tol] [s], got {early!r} (aim = {aim!r}, tol = {tolf!r})")
    if not isinstance(method, str) or method not in METHODS:
        raise UnknownName("method", method if isinstance(method, str) else repr(method), METHODS)
    xs = [float(x) for x in xs]
    if any(b <= a for a, b in zip(xs, xs[1:])):
        raise InvalidInput("xs must be strictly increasing")
    ev = Evaluator(t_r, c1f, c2f, dt_r if method == "newton" else None)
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
        # t_r quasi-convex and g convex right of t_r's valley: an admissible dip before the
        # first admissible node can only lie at the valley; look there first.
        pre = [i for i in known if i <= prev]
        if len(pre) >= 3:
            xp = [xs[i] for i in pre]
            cells = dips(len(pre)) if dips is not None and pre[-1] == len(pre) - 1 else None
            if cells is None:
                cells = dip_cells(xp, [ev.g(xs[i]) for i in pre], [ev.t_r(xs[i]) for i in pre])
            for lo_k, hi_k in cells:
                if pre[hi_k] >= prev:
                    continue  # next to the bracket: its search finds the first crossing anyway
                bracket, m, start = _dip(ev, xp, lo_k, hi_k, valley_xtol, dip_bound)
                if bracket is not None:
                    n_bracket = len(ev.calls)
                    search = search_phase(ev, bracket[0], bracket[1], tolf, n, _XTOL, method, first=start, aim=aim, early=early)
                    return result("crossing", search.root, search.status, bracket, n_bracket, search, split=m)
        bracket = (xs[prev], xs[first])
        n_bracket = len(ev.calls)
        # the known nodes next to the bracket, for the first step of "newton"
        hints = [(xs[i], values[i]) for i in (prev - 1, first + 1) if 0 <= i < len(xs) and values[i] is not None]
        search = search_phase(ev, bracket[0], bracket[1], tolf, n, _XTOL, method, hints, aim=aim, early=early)
        return result("crossing", search.root, search.status, bracket, n_bracket, search)
    # No admissible node: look for a dip narrower than the grid (see dip_cells).
    gk = [ev.g(xs[i]) for i in known]
    n_bracket = len(ev.calls)
    m = None
    xk = [xs[i] for i in known]
    cells = dips(len(known)) if dips is not None and known[-1] == len(known) - 1 else None
    if cells is None:
        cells = dip_cells(xk, gk, [ev.t_r(xs[i]) for i in known])
    for lo_k, hi_k in cells:
        bracket, m, start = _dip(ev, xk, lo_k, hi_k, valley_xtol, dip_bound)
        n_bracket = len(ev.calls)
        if bracket is None:
            continue
        search = search_phase(ev, bracket[0], bracket[1], tolf, n, _XTOL, method, first=start, aim=aim, early=early)
        return result("crossing", search.root, search.status, bracket, n_bracket, search, split=m)
    return result("none", None, SearchStatus.NO_SIGN_CHANGE, None, n_bracket, split=m)

