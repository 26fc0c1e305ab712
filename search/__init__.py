"""Intersection searches for the robot and object arrival times (Shin et al., CIRA 2007, Sec. IV).

The object reaches position x in [m] at ``t_o(x) = c1 * x + c2`` in [s]; the robot at
``t_r(x)`` in [s], an expensive black-box callable (``+inf`` where x is unreachable). A catch
at x is admissible where ``g(x) = t_o(x) - t_r(x) >= 0``; the searches stop on ``|g| < tol``.

* :func:`bisection` - Algorithm 4.1 on a given bracket;
* :func:`improved_bisection` - Algorithm 4.2 (bisection plus chord interpolation);
* :func:`newton` - a safeguarded Newton search on a bracket, with a derivative callable;
* :func:`first_crossing` - the earliest admissible x on a window, for quasi-convex ``t_r``;
* :func:`first_crossing_tabulated` - the same when ``t_r`` is already known on a grid;
* :func:`earliest_on_pieces` - the earliest over several tabulated pieces (curves) of ``t_r``.

Every call returns a frozen result carrying its evaluation counts and iterates. These
functions know nothing of robots: they only take callables.
"""

from .bisection import bisection
from .bracket import METHODS, first_crossing
from .improved import improved_bisection
from .newton import newton
from .result import CrossingResult, SearchResult, SearchStatus
from .tabulated import first_crossing_tabulated
from .pieces import PiecesResult, earliest_on_pieces

__all__ = [
    "SearchStatus",
    "SearchResult",
    "CrossingResult",
    "bisection",
    "improved_bisection",
    "newton",
    "first_crossing",
    "first_crossing_tabulated",
    "earliest_on_pieces",
    "PiecesResult",
    "METHODS",
]
