"""The earliest admissible point over several pieces of t_r, each tabulated and quasi-convex.

``t_r`` may be the minimum of several curves (IK branches, base turning directions), each finite
and continuous only on some stretches of the belt: *pieces*. On one piece the first crossing of
``t_o`` and that curve is found by :func:`~intercept.search.tabulated.first_crossing_tabulated`;
the earliest catch overall is the smallest of them (``t_o`` increases along the belt, so the
earliest point is the earliest time). Pieces are taken in the order of a lower bound of their
first admissible point read off the table, and the walk stops as soon as no remaining piece can
start before the best point found.

A piece's ends are either known numbers (the window's bounds) or exact edges located on demand
by a callable (an edge costs evaluations, so it is located only where the catch can lie next to
it: at a left end when the robot is already early at the first node or t_r falls towards that
end, at a right end only when nothing earlier was admissible and t_o - t_r rises towards it).
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence, Tuple

from .result import CrossingResult
from .tabulated import dip_cells, first_crossing_tabulated

__all__ = ["Piece", "PiecesResult", "earliest_on_pieces"]

Edge = Callable[[], tuple]  # -> (exact end [m], evaluations spent[, t_r there [s] or None])


@dataclass
class Piece:
    """One curve's stretch of belt for :func:`earliest_on_pieces`.

    Attributes:
        t_r: the curve's arrival time x [m] -> [s] (+inf off the piece).
        xs: tabulated belt coordinates [m] on the piece inside the searched window (its bounds
            included), increasing (may be empty for a piece narrower than the table's spacing).
        values: ``t_r`` at ``xs`` [s].
        start: the piece's first point [m] if known, else None (``locate_start`` gives it).
        start_bound: a lower bound [m] of its first point (the node before it, or the window's
            start).
        locate_start: callable returning ``(exact start [m], evaluations)`` or ``(start,
            evaluations, t_r there [s] or None)``; used if ``start`` is None.
        end, end_bound, locate_end: the same for the last point (``end_bound`` an upper bound).
        probe: a point [m] known to lie on the piece (a piece between two nodes), or None.
        tag: anything identifying the piece for the caller.
        dt_r: the curve's derivative x [m] -> [s/m] (None where unknown), for ``"newton"``.
        memo: a dict the caller keeps with the piece's tabulated ``xs`` and ``values`` (the same
            numbers every time it is passed): what the outlook of the piece needs per slope
            ``c1`` is kept there, so that for a new object (a new ``c2``) it is a few bisections
            instead of a pass over the nodes (:func:`_outlook`; same decisions up to rounding).
        memo_shift: how much ``values`` exceed the values the memo was made for (a start time
            added to tabulated durations), so one memo serves every start time.
        dip_bound: the curve's bound of ``t_o - t_r`` between known points, ``(three points,
            a, b, c1, c2) -> (x, bound, dip start or None)`` or None (see
            :func:`~intercept.search.tabulated.first_crossing_tabulated`).
    """

    t_r: Callable[[float], float]
    xs: Sequence[float]
    values: Sequence[float]
    start: Optional[float]
    start_bound: float
    locate_start: Optional[Edge]
    end: Optional[float]
    end_bound: float
    locate_end: Optional[Edge]
    probe: Optional[float] = None
    tag: object = None
    dt_r: Optional[Callable[[float], Optional[float]]] = None
    memo: Optional[dict] = None
    memo_shift: float = 0.0
    dip_bound: Optional[Callable] = None


@dataclass(frozen=True)
class PiecesResult:
    """Result of :func:`earliest_on_pieces`.

    Attributes:
        root: the earliest admissible belt coordinate [m], or None.
        result: the :class:`CrossingResult` of the piece it lies on (None if nothing found).
        piece: that :class:`Piece` (None if nothing found).
        edge_evaluations: evaluations spent locating exact ends.
        evaluations: every evaluation spent (the searches' and the edges').
        searched: the intervals [m] handed to the per-piece searches, in order.
        iterates: ``(x, t_r(x))`` of the searches' evaluations, in order (the edges' are
            counted in ``edge_evaluations``, not listed).
        phases: for each iterate, "bracket" (finding a sign change in a piece: its ends, a dip
            search) or "search" (Algorithm 4.1 / 4.2 inside the bracket).
    """

    root: Optional[float]
    result: Optional[CrossingResult]
    piece: Optional[Piece]
    edge_evaluations: int
    evaluations: int
    searched: Tuple[Tuple[float, float], ...]
    iterates: Tuple[Tuple[float, float], ...]
    phases: Tuple[str, ...] = ()


def _dip_entries(xs: List[float], v: List[float], h: List[float]) -> List[Tuple[float, int, int]]:
    """:func:`~intercept.search.tabulated.dip_cells` as thresholds on ``c2``: with
    ``g = h + c2`` (``h = c1 x - t_r``) below 0 at every node, each sign of a dip holds exactly
    when ``c2`` reaches its threshold (the signs' positions and slopes do not depend on ``c2``).
    Returns ``(threshold, first index, last index of its cells)`` triples."""
    n = len(xs)
    out: List[Tuple[float, int, int]] = []
    for best in (max(range(n), key=lambda k: h[k]), min(range(n), key=lambda k: v[k])):
        nb = [abs(h[best] - h[k]) for k in (best - 1, best + 1) if 0 <= k < n]
        out.append((-(h[best] + 1.5 * (max(nb) if nb else math.inf)), max(best - 1, 0), min(best + 1, n - 1)))
    slope = [(h[k + 1] - h[k]) / (xs[k + 1] - xs[k]) for k in range(n - 1)]
    for i in range(n - 1):
        sl = slope[i - 1] if i >= 1 else None
        sr = slope[i + 1] if i + 1 < n - 1 else None
        w = xs[i + 1] - xs[i]
        if sl is not None and sr is not None:
            if sl > 0.0 > sr:
                x = (h[i + 1] - h[i] + sl * xs[i] - sr * xs[i + 1]) / (sl - sr)
                if xs[i] < x < xs[i + 1]:
                    out.append((-(h[i] + sl * (x - xs[i])), i, i + 1))
        elif sl is not None:
            if sl > 0.0:
                out.append((-(h[i] + sl * w), i, i + 1))
        elif sr is not None:
            if sr < 0.0:
                out.append((-(h[i + 1] - sr * w), i, i + 1))
    return out


def _prefix_dips(p: Piece, c1: float, c2: float, k: int) -> Optional[List[Tuple[int, int]]]:
    """``dip_cells`` of the piece's first ``k`` tabulated points for the line ``(c1, c2)``
    (g below 0 at all of them), from the thresholds the piece's memo keeps per ``k`` (None
    without a memo)."""
    m = _memo_for(p, c1) if p.memo is not None else None
    if m is None:
        return None
    c2m = c2 - p.memo_shift
    return sorted({(i, j) for t, i, j in m.entries(k) if t <= c2m})


class _Memo:
    """A piece's outlook data for one slope ``c1``: ``h = c1 x - t_r`` at its nodes (durations
    without the start time), its prefix maxima, and (each computed when first needed) the dip
    signs of its first k nodes as thresholds on ``c2``, and those of all nodes sorted."""

    __slots__ = ("xs", "v", "h", "prefix_max", "_entries", "_thresholds")

    def __init__(self, xs: List[float], v: List[float], c1: float):
        self.xs, self.v = xs, v
        self.h = [c1 * x - t for x, t in zip(xs, v)]
        self.prefix_max = list(itertools.accumulate(self.h, max))
        self._entries: dict = {}
        self._thresholds = None

    def entries(self, k: int) -> List[Tuple[float, int, int]]:
        """:func:`_dip_entries` of the first ``k`` nodes."""
        hit = self._entries.get(k)
        if hit is None:
            hit = self._entries[k] = _dip_entries(self.xs[:k], self.v[:k], self.h[:k]) if k >= 1 else []
        return hit

    def thresholds(self) -> Tuple[List[float], List[int]]:
        """(sorted thresholds of all nodes, the earliest cell start among the first k of them)."""
        if self._thresholds is None:
            th = sorted((t, i) for t, i, _ in self.entries(len(self.xs)))
            self._thresholds = ([t for t, _ in th], list(itertools.accumulate((i for _, i in th), min)))
        return self._thresholds


def _memo_for(p: Piece, c1: float) -> Optional[_Memo]:
    """The piece's outlook data for slope ``c1`` (kept in ``p.memo``), or None if its
    tabulated values are not all finite."""
    hit = p.memo.get(c1)
    if hit is None:
        xs, v = list(p.xs), [t - p.memo_shift for t in p.values]
        if not all(math.isfinite(t) for t in v):
            hit = p.memo[c1] = False
        else:
            hit = p.memo[c1] = _Memo(xs, v, c1)
    return hit or None


def _outlook(p: Piece, c1: float, c2: float):
    """(lower bound [m] of the piece's first admissible point, search the start cell?, search
    the end cell?, the first node the search needs (0: all; the node before the bracket's left
    node where nothing earlier is admissible, the last node where only the end cell may be))
    read off its table, or None if the piece cannot hold a catch (t_r
    quasi-convex on it: before its minimum t_o - t_r increases, so an admissible point before
    the first node needs t_r falling towards the start)."""
    xs, v = p.xs, p.values
    if not xs:
        return (p.start_bound if p.start is None else p.start, True, True, 0)
    m = _memo_for(p, c1) if p.memo is not None else None
    if m is not None:
        h, prefix_max = m.h, m.prefix_max
        c2m = c2 - p.memo_shift  # the memo's g is h + c2m for values without the shift
        lb0 = p.start_bound if p.start is None else p.start
        end_cell = p.end != xs[-1] and (len(xs) == 1 or h[-1] >= h[-2])
        if h[0] + c2m >= 0 or (p.start != xs[0] and (len(xs) == 1 or v[0] <= v[1])):
            return (lb0, True, end_cell, 0)
        first_ok = bisect.bisect_left(prefix_max, -c2m)
        if first_ok < len(xs):
            lb, skip = xs[first_ok - 1], max(first_ok - 2, 0)
            if first_ok >= 3:  # an admissible dip at t_r's valley before the first admissible node?
                dips = _prefix_dips(p, c1, c2, first_ok)
                if dips and dips[0][1] < first_ok - 1:
                    lb, skip = (xs[dips[0][0]] if dips[0][0] > 0 else lb0), 0
            return (lb, False, end_cell, skip)
        else:
            thresholds, first_cells = m.thresholds()
            k = bisect.bisect_right(thresholds, c2m)
            if k > 0:
                i0 = first_cells[k - 1]
                return (xs[i0] if i0 > 0 else lb0, False, end_cell, 0)
            return (xs[-1], False, True, len(xs) - 1) if end_cell else None
    g = [c1 * x + c2 - t for x, t in zip(xs, v)]
    # A cell between the piece's end and its outermost node (none if that end is a node).
    start_cell = g[0] >= 0 or (p.start != xs[0] and (len(xs) == 1 or v[0] <= v[1]))
    end_cell = p.end != xs[-1] and (len(xs) == 1 or g[-1] >= g[-2])  # t_o - t_r rises towards the end
    first_ok = next((k for k, gk in enumerate(g) if gk >= 0), None)
    lb0 = p.start_bound if p.start is None else p.start
    if start_cell:
        return (lb0, True, end_cell, 0)
    if first_ok is not None:
        lb, skip = xs[first_ok - 1], max(first_ok - 2, 0)
        if first_ok >= 3:  # an admissible dip at t_r's valley before the first admissible node?
            dips = dip_cells(xs[:first_ok], g[:first_ok], v[:first_ok])
            if dips and dips[0][1] < first_ok - 1:
                lb, skip = (xs[dips[0][0]] if dips[0][0] > 0 else lb0), 0
        return (lb, False, end_cell, skip)
    dips = dip_cells(xs, g, v)  # a dip narrower than the table's spacing may reach t_o
    if dips:
        return (xs[dips[0][0]] if dips[0][0] > 0 else lb0, False, end_cell, 0)
    if end_cell:
        return (xs[-1], False, True, len(xs) - 1)
    return None


def _edge(locate: Edge, known: dict) -> Tuple[float, int]:
    """Call an edge locator; a t_r value it knows at the edge joins ``known`` (free)."""
    out = locate()
    if len(out) > 2 and out[2] is not None:
        known[out[0]] = out[2]
    return out[0], out[1]


def earliest_on_pieces(pieces: Sequence[Piece], c1: float, c2: float, *, tol: float = 1e-4,
                       method: str = "improved", aim: float = 0.0, early: Optional[float] = None) -> PiecesResult:
    """The earliest admissible point (``c1 x + c2 >= t_r(x)``) over ``pieces``.

    Args:
        pieces: the curves' pieces inside the searched window (see :class:`Piece`).
        c1, c2: the object line ``t_o(x) = c1 x + c2`` in [s/m] and [s], c1 > 0.
        tol: tolerance on ``|t_o - t_r|`` [s] of a crossing.
        method: "newton" (safeguarded Newton with the pieces' ``dt_r``), "improved" (Algorithm
            4.2) or "bisection" (Algorithm 4.1) for the search phase.
        aim: for "newton", the ``g = t_o - t_r`` [s] its steps aim at, 0 <= aim < tol (see
            :func:`~.newton.run_newton_search`).
        early: for "newton", an admissible point converges only where ``g < early`` [s]
            (aim < early <= tol; default tol): an answer early by at most that.
    """
    plans = []
    for p in pieces:
        o = _outlook(p, c1, c2)
        if o is not None:
            est = p.values[0] if p.xs else math.inf  # ties: the fastest curve there first
            plans.append((o[0], est, len(plans), p, o))
    plans.sort(key=lambda x: (x[0], x[1], x[2]))
    best: Optional[Tuple[float, CrossingResult, Piece]] = None
    edge_evals = 0
    spent = 0
    searched: List[Tuple[float, float]] = []
    iterates: List[Tuple[float, float]] = []
    phases: List[str] = []

    def search(p: Piece, xs: List[float], values: List[Optional[float]]) -> Optional[CrossingResult]:
        nonlocal spent
        if len(xs) < 2 or not xs[-1] > xs[0]:
            return None
        if len(xs) == 2 and values[0] is not None and values[1] is not None:
            g = [c1 * x + c2 - t for x, t in zip(xs, values)]
            if g[0] < 0.0 and g[1] < 0.0 and not dip_cells(xs, g, values):
                searched.append((xs[0], xs[-1]))  # a known cell with no sign of a dip: what the search would say
                return None
        # the dip cells of the piece's own nodes, from its memo (the same as dip_cells would give)
        dips = (lambda k: _prefix_dips(p, c1, c2, k)) if p.memo is not None and xs == list(p.xs) else None
        res = first_crossing_tabulated(p.t_r, c1, c2, xs, values, tol=tol, method=method, dt_r=p.dt_r,
                                       dip_bound=p.dip_bound, dips=dips, aim=aim, early=early)
        spent += res.evaluations
        searched.append((xs[0], xs[-1]))
        iterates.extend(res.iterates)
        phases.extend(["bracket"] * res.bracket_evaluations + ["search"] * (res.evaluations - res.bracket_evaluations))
        return res if res.kind != "none" and res.root is not None else None

    for lb, _, _, p, (_, start_cell, end_cell, skip) in plans:
        if best is not None and lb >= best[0]:
            break
        known = dict(zip(p.xs, p.values))
        start = p.start
        if skip:
            # nothing admissible before node skip + 1 (and no dip: t_r quasi-convex on the
            # piece): the search starts at node skip, keeping the node before the bracket that
            # Newton's first step uses (the same search, without the nodes before)
            start = p.xs[skip] if start is None else max(start, p.xs[skip])
        elif start is None:
            if start_cell or not p.xs:
                start, n = _edge(p.locate_start, known)
                edge_evals += n
            else:
                start = p.xs[0]
        inner = [x for x in (list(p.xs) if p.xs else [p.probe] if p.probe is not None else []) if x >= start]
        if p.end is not None:
            end, pending = p.end, False
        elif not inner or p.probe is not None:
            end, n = _edge(p.locate_end, known)
            edge_evals += n
            pending = False
        else:
            end, pending = inner[-1], end_cell  # the end cell only if nothing earlier is admissible
        pts = [start] + [x for x in inner if start < x < end] + ([end] if end > start else [])
        res = search(p, pts, [known.get(x) for x in pts])
        if res is None and pending:
            e, n = _edge(p.locate_end, known)
            edge_evals += n
            if e > end:
                res = search(p, [end, e], [known.get(end), known.get(e)])
        if res is not None and (best is None or res.root < best[0]):
            best = (res.root, res, p)
    total = spent + edge_evals
    if best is None:
        return PiecesResult(None, None, None, edge_evals, total, tuple(searched), tuple(iterates), tuple(phases))
    return PiecesResult(best[0], best[1], best[2], edge_evals, total, tuple(searched), tuple(iterates), tuple(phases))
