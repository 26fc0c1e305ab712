"""Earliest admissible catch point on ``[lo, hi]``: bracket the first crossing, then search it.

Model assumption (needed for the answer to be the *earliest* admissible point): ``t_r`` is
quasi-convex on ``[lo, hi]``, i.e. monotone increasing, monotone decreasing, or valley-shaped
with one minimiser m (the paper's parabolic case, Fig. 5b). With ``c1 > 0``:

* left of m, ``t_r`` decreases and ``t_o`` increases, so ``g = t_o - t_r`` is increasing and
  crosses zero at most once;
* right of m we assume g is convex, which holds when ``t_r`` is an increasing concave function
  of the distance travelled (trapezoidal timing: the time grows like a square root, then
  linearly). Then ``{g < 0}`` is an interval, so g crosses zero at most once upwards there.

Any bracket ``[q, p]`` with ``g(q) < 0 <= g(p)`` between consecutive probes therefore holds a
unique crossing, and the first such pair of probes brackets the earliest one.

Resolution limit: the probes are the ends and the golden-section points. An admissible window
narrower than the probe spacing (``split_xtol`` near m, where ``t_o`` barely touches the valley
of ``t_r``) can be missed, giving ``"none"`` or a later crossing.
"""

from __future__ import annotations

import bisect
import math
from typing import List, Optional, Tuple

from intercept.exceptions import InvalidInput, UnknownName

from .bisection import ArrivalTime, Evaluator, Refine, check_common, check_real, run_bracket_search
from .improved import refine_by_chord
from .newton import run_newton_search
from .result import CrossingResult, SearchStatus

__all__ = ["first_crossing", "METHODS"]

#: Refinement step of the paper's searches (None: plain bisection).
_REFINE: "dict[str, Optional[Refine]]" = {"improved": refine_by_chord, "bisection": None}
#: Search methods of the second phase: the safeguarded Newton search, Algorithms 4.2 and 4.1.
METHODS: Tuple[str, ...] = ("newton", "improved", "bisection")


def search_phase(ev: Evaluator, a: float, b: float, tol: float, max_iter: int, xtol: float, method: str,
                 hints=(), first: Optional[float] = None, aim: float = 0.0,
                 early: Optional[float] = None):
    """Run ``method`` on the sign-change bracket ``[a, b]`` (a :class:`SearchResult`);
    ``hints``: known ``(x, t_r)`` of the curve near it, ``first``: an estimate of the crossing
    (both used by ``"newton"``, with ``aim`` and ``early``: see :func:`run_newton_search`; the paper's
    algorithms keep their own first steps)."""
    if method == "newton":
        return run_newton_search(ev, a, b, tol, max_iter, xtol, hints, first, aim, early)
    return run_bracket_search(ev, a, b, tol, max_iter, xtol, method, _REFINE[method])

_INVPHI = (math.sqrt(5.0) - 1.0) / 2.0
_XTOL = 1e-12  # [m]: bracket width at which the search phase reports BRACKET_COLLAPSED


class _Probes:
    """The x values evaluated in the bracket phase, kept sorted, with their g in [s]."""

    def __init__(self, ev: Evaluator):
        self.ev = ev
        self.xs: List[float] = []

    def add(self, x: float) -> float:
        """Evaluate ``t_r(x)`` (cached) and record x; returns ``t_r(x)`` in [s]."""
        value = self.ev.t_r(x)
        i = bisect.bisect_left(self.xs, x)
        if i == len(self.xs) or self.xs[i] != x:
            self.xs.insert(i, x)
        return value

    def first_admissible(self, limit: float = math.inf) -> Optional[Tuple[float, float]]:
        """``(q, p)``: p the first probe ``<= limit`` with ``g >= 0``, q the probe before it."""
        for i, x in enumerate(self.xs):
            if x > limit:
                return None
            if self.ev.g(x) >= 0.0:
                return (self.xs[i - 1], x) if i > 0 else None
        return None

    def best(self) -> float:
        """The probe with the smallest ``t_r`` (the leftmost among ties), in [m]."""
        return min(self.xs, key=lambda x: (self.ev.t_r(x), x))


def _bracket(ev: Evaluator, lo: float, hi: float, split_xtol: float
             ) -> Tuple[Optional[Tuple[float, float]], float]:
    """Golden-section search for m, stopped early once a left-of-m probe is admissible.

    Returns the bracket ``(q, p)`` of the first crossing (None if no probe is admissible)
    and the estimate of m. ``g(lo) < 0`` is known on entry.
    """
    probes = _Probes(ev)
    probes.add(lo)
    probes.add(hi)
    a, b = lo, hi
    c, d = b - _INVPHI * (b - a), a + _INVPHI * (b - a)
    while b - a > split_xtol and a < c < d < b:
        f_a, f_c, f_d, f_b = ev.t_r(a), probes.add(c), probes.add(d), ev.t_r(b)
        both_unreachable = math.isinf(f_c) and math.isinf(f_d)
        if f_c < f_d or (both_unreachable and f_a < f_b):   # m in [a, d]
            b, d = d, c
            c = b - _INVPHI * (b - a)
        else:                                               # m in [c, b]
            a, c = c, d
            d = a + _INVPHI * (b - a)
            # Probes <= a lie left of m, where g is increasing: the first admissible one
            # already brackets the earliest crossing, and later probes all lie right of a.
            early = probes.first_admissible(limit=a)
            if early is not None:
                return early, probes.best()
    return probes.first_admissible(), probes.best()


def first_crossing(t_r: ArrivalTime, c1: float, c2: float, lo: float, hi: float, *,
                   tol: float = 1e-4, method: str = "improved",
                   split_xtol: Optional[float] = None, max_iter: int = 200) -> CrossingResult:
    """Earliest x in ``[lo, hi]`` where the robot is not later than the object (``g >= 0``).

    Assumes ``t_r`` quasi-convex on ``[lo, hi]`` with g convex right of its minimiser (see the
    module docstring). Steps:

    1. evaluate ``g(lo)``; if ``g(lo) >= 0`` the answer is lo, kind ``"waiting"`` (the robot
       waits for the object at the start of the window);
    2. golden-section search for the minimiser m of ``t_r`` down to ``split_xtol``, with hi
       evaluated too; it stops early as soon as a probe known to lie left of m is admissible;
    3. bracket ``[q, p]``: p the first probe (in x) with ``g(p) >= 0``, q the probe before it
       (``g(q) < 0``). Under the model this is the first admissible probe left of m if there
       is one, else the first right of m. No such probe: kind ``"none"``;
    4. run ``method`` on ``[q, p]`` with the known ``t_r(q)``, ``t_r(p)``; kind ``"crossing"``.

    ``t_r`` is evaluated at most once per x (cached); ``+inf`` counts as inadmissible.
    The root of a converged search may be late by less than ``tol`` (``|g| < tol``).

    Args:
        t_r: robot arrival time x [m] -> [s]; ``+inf`` where unreachable. NaN raises
            ValueError naming x.
        c1: slope of ``t_o(x) = c1 * x + c2`` in [s/m] (1 / belt speed), > 0.
        c2: offset of ``t_o`` in [s].
        lo, hi: the catch window in [m], finite, ``lo < hi``.
        tol: tolerance on ``|t_o - t_r|`` in [s], > 0.
        method: ``"newton"`` (safeguarded secant steps here: no derivative is given),
            ``"improved"`` (Algorithm 4.2) or ``"bisection"`` (Algorithm 4.1).
        split_xtol: width in [m] at which the golden-section search for m stops;
            default 1 % of ``hi - lo``.
        max_iter: maximum iterations of the search phase.

    Returns:
        A :class:`CrossingResult`.

    Raises:
        InvalidInput: bad arguments (named in the message); ``UnknownName`` (an InvalidInput)
            for an unknown method; InvalidInput (a ValueError) if ``t_r`` returns NaN.
    """
    c1f, c2f, lof, hif, tolf, n = check_common(t_r, c1, c2, lo, hi, tol, max_iter)
    if c1f <= 0.0:
        raise InvalidInput(f"c1 must be > 0 (1 / belt speed, in [s/m]), got {c1f!r}")
    if not isinstance(method, str) or method not in METHODS:
        raise UnknownName("method", repr(method) if not isinstance(method, str) else method,
                          METHODS)
    if split_xtol is None:
        split = 0.01 * (hif - lof)
    else:
        split = check_real("split_xtol", split_xtol)
        if split <= 0.0:
            raise InvalidInput(f"split_xtol must be > 0 (a length in [m]), got {split!r}")

    ev = Evaluator(t_r, c1f, c2f)
    g_lo = ev.g(lof)
    if g_lo >= 0.0:
        calls = tuple(ev.calls)
        return CrossingResult(kind="waiting", root=lof, t_r_root=ev.t_r(lof), residual=g_lo,
                              status=SearchStatus.CONVERGED, split=None, bracket=None,
                              bracket_evaluations=len(calls), search=None,
                              evaluations=len(calls), iterates=calls, method=method)

    bracket, m = _bracket(ev, lof, hif, split)
    n_bracket = len(ev.calls)
    if bracket is None:
        calls = tuple(ev.calls)
        return CrossingResult(kind="none", root=None, t_r_root=None, residual=None,
                              status=SearchStatus.NO_SIGN_CHANGE, split=m, bracket=None,
                              bracket_evaluations=n_bracket, search=None,
                              evaluations=len(calls), iterates=calls, method=method)

    search = search_phase(ev, bracket[0], bracket[1], tolf, n, _XTOL, method)
    calls = tuple(ev.calls)
    root = search.root
    return CrossingResult(kind="crossing", root=root,
                          t_r_root=None if root is None else ev.t_r(root),
                          residual=search.residual, status=search.status, split=m,
                          bracket=bracket, bracket_evaluations=n_bracket, search=search,
                          evaluations=len(calls), iterates=calls, method=method)
