"""Tests of intercept.search: a named catalogue of arrival-time functions, checked against an
independent reference (dense sampling + scipy.optimize.brentq), with exact evaluation counts as
a regression guard, plus input validation and a property test on random instances.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from intercept.exceptions import InvalidInput, UnknownName
from intercept.search import (
    METHODS,
    CrossingResult,
    SearchResult,
    SearchStatus,
    bisection,
    first_crossing,
    improved_bisection,
)

TOL = 1e-4  # [s]
N_GRID = 5000


@dataclass(frozen=True)
class Case:
    """One catalogue entry: robot arrival time t_r [s] and t_o(x) = c1 x + c2 on [lo, hi] [m]."""

    t_r: Callable[[float], float]
    c1: float
    c2: float
    lo: float = 0.0
    hi: float = 1.0
    kind: str = "crossing"

    def g(self, x: float) -> float:
        return self.c1 * x + self.c2 - self.t_r(x)


def _unreachable_start(x: float) -> float:
    return math.inf if x < 0.25 else 0.9 + 0.4 * (x - 0.25)


def _unreachable_end(x: float) -> float:
    return math.inf if x > 0.8 else 2.0 - 1.5 * x


CATALOGUE = {
    # monotone increasing t_r (Fig. 5a)
    "increasing_linear": Case(lambda x: 1.0 + 0.5 * x, c1=2.0, c2=0.2),
    "increasing_sqrt": Case(lambda x: 0.6 + 0.9 * math.sqrt(x), c1=2.0, c2=0.1),
    # monotone decreasing t_r (Fig. 5c)
    "decreasing": Case(lambda x: 2.0 - 1.2 * x + 0.3 * x * x, c1=2.0, c2=0.0),
    # valley-shaped t_r (Fig. 5b), crossing left of the minimiser
    "valley_abs_sqrt": Case(lambda x: 0.5 + 0.8 * math.sqrt(abs(x - 0.4)), c1=2.0, c2=-0.2),
    "valley_parabola": Case(lambda x: 0.6 + 2.5 * (x - 0.5) ** 2, c1=2.0, c2=-0.3),
    # valley whose right branch holds the only crossing
    "valley_right_branch": Case(lambda x: 0.5 + 0.8 * math.sqrt(abs(x - 0.3)), c1=2.0, c2=-0.5),
    # +inf (unreachable) at one end of the window
    "unreachable_start": Case(_unreachable_start, c1=2.0, c2=0.0),
    "unreachable_end": Case(_unreachable_end, c1=2.0, c2=-0.5),
    # the robot is early at lo already
    "waiting_at_lo": Case(lambda x: 0.3 + 0.5 * x, c1=2.0, c2=0.5, kind="waiting"),
    # t_r > t_o everywhere (Fig. 5e)
    "no_solution": Case(lambda x: 2.0 + 0.5 * (x - 0.5) ** 2, c1=1.0, c2=0.0, kind="none"),
}

# Exact t_r evaluation counts of first_crossing (total, of which bracket phase), per method.
# A change that makes a method slower (or faster) must update this table on purpose.
COUNTS = {
    #  name:                 (improved total, bisection total, bracket phase)
    "decreasing":           (10, 17, 6),
    "increasing_linear":    (15, 24, 13),
    "increasing_sqrt":      (17, 23, 13),
    "no_solution":          (13, 13, 13),
    "unreachable_end":      (10, 14, 8),
    "unreachable_start":    (15, 21, 13),
    "valley_abs_sqrt":      (15, 20, 11),
    "valley_parabola":      (11, 15, 7),
    "valley_right_branch":  (17, 24, 13),
    "waiting_at_lo":        (1, 1, 1),
}


class Counted:
    """Wraps a t_r and counts its calls, independently of the library's own count."""

    def __init__(self, f: Callable[[float], float]):
        self.f, self.n, self.xs = f, 0, []

    def __call__(self, x: float) -> float:
        self.n += 1
        self.xs.append(x)
        return self.f(x)


def reference(case: Case):
    """Independent reference: (kind, root) from a 5000-point grid and brentq on g."""
    xs = np.linspace(case.lo, case.hi, N_GRID)
    gs = np.array([case.g(float(x)) for x in xs])
    if gs[0] >= 0.0:
        return "waiting", case.lo
    idx = np.flatnonzero(gs >= 0.0)
    if idx.size == 0:
        return "none", None
    i = int(idx[0])
    return "crossing", brentq(case.g, float(xs[i - 1]), float(xs[i]), xtol=1e-14, rtol=1e-14)


def x_error_bound(case: Case, root: float) -> float:
    """x-error implied by |g| < TOL at a root of slope g'(root): 2 TOL / |g'| (+ rounding)."""
    h = 1e-7
    slope = (case.g(root + h) - case.g(root - h)) / (2 * h)
    return 2.0 * TOL / abs(slope) + 1e-9


def check_earliest(case: Case, result: CrossingResult) -> None:
    kind, ref = reference(case)
    assert result.kind == kind
    if kind == "none":
        assert result.root is None and not result.found
        assert result.status is SearchStatus.NO_SIGN_CHANGE
        return
    assert result.found
    root = result.root
    assert result.residual == pytest.approx(case.g(root), abs=1e-15)
    assert result.t_r_root == case.t_r(root)
    if kind == "waiting":  # the robot is early at lo: g(lo) >= 0, not necessarily small
        assert root == case.lo and result.residual >= 0.0
        return
    assert abs(result.residual) <= TOL
    assert result.status is SearchStatus.CONVERGED
    err = x_error_bound(case, ref)
    assert abs(root - ref) <= err
    xs = np.linspace(case.lo, case.hi, N_GRID)
    left = [float(x) for x in xs if x < root]
    gs = np.array([case.g(x) for x in left])
    assert np.all(gs <= TOL), "an earlier admissible point exists"
    far = np.array([x < root - err for x in left], dtype=bool)
    assert np.all(gs[far] < 0.0), "an earlier admissible point exists"


# ----------------------------------------------------------------------------- catalogue


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_catalogue_earliest_crossing(name: str, method: str) -> None:
    case = CATALOGUE[name]
    counted = Counted(case.t_r)
    result = first_crossing(counted, case.c1, case.c2, case.lo, case.hi, tol=TOL, method=method)
    assert isinstance(result, CrossingResult)
    assert result.kind == case.kind
    check_earliest(case, result)
    # the library's counts are the true counts, and no x is evaluated twice
    assert result.evaluations == counted.n == len(result.iterates)
    assert len(set(counted.xs)) == counted.n
    assert [x for x, _ in result.iterates] == counted.xs
    if result.search is not None:
        assert result.evaluations == result.bracket_evaluations + result.search.evaluations
        assert result.search.method == method
        q, p = result.bracket
        assert case.g(q) < 0.0 <= case.g(p)


@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_catalogue_counts(name: str) -> None:
    case = CATALOGUE[name]
    runs = {m: first_crossing(case.t_r, case.c1, case.c2, case.lo, case.hi, tol=TOL, method=m)
            for m in METHODS}
    imp, bis = runs["improved"], runs["bisection"]
    assert (imp.evaluations, bis.evaluations, imp.bracket_evaluations) == COUNTS[name]
    assert imp.bracket_evaluations == bis.bracket_evaluations
    if case.kind == "crossing":
        assert imp.evaluations < bis.evaluations
        assert imp.bracket == bis.bracket
    else:  # no search phase: both methods do the same work
        assert imp.evaluations == bis.evaluations


# ----------------------------------------------------------------------------- bracket searches

# Exact counts of the bracket searches called directly on a bracket (ends evaluated by the
# call): name -> (lo, hi, (improved evaluations, bisection evaluations)).
DIRECT_COUNTS = {
    "decreasing": (0.0, 1.0, (8, 16)),
    "increasing_linear": (0.0, 1.0, (4, 15)),
    "increasing_sqrt": (0.0, 1.0, (8, 15)),
    "valley_parabola": (0.0, 0.5, (10, 14)),
    "unreachable_start": (0.1, 0.95, (6, 15)),   # t_r(lo) = +inf: chord undefined, midpoint used
    "unreachable_end": (0.5, 0.95, (4, 15)),    # t_r(hi) = +inf, g(lo) < 0 too: sign change inside
}

SEARCHES = {"bisection": bisection, "improved": improved_bisection}


@pytest.mark.parametrize("name", sorted(DIRECT_COUNTS))
def test_direct_searches_counts_and_accuracy(name: str) -> None:
    case = CATALOGUE[name]
    lo, hi, expected = DIRECT_COUNTS[name]
    _, ref = reference(case)
    results = {}
    for method, search in SEARCHES.items():
        counted = Counted(case.t_r)
        r = search(counted, case.c1, case.c2, lo, hi, tol=TOL)
        assert isinstance(r, SearchResult) and r.converged and r.method == method
        assert abs(r.residual) < TOL and r.residual == case.g(r.root)
        assert abs(r.root - ref) <= x_error_bound(case, ref)
        assert r.evaluations == counted.n == len(r.iterates) == len(set(counted.xs))
        assert r.bracket[0] <= r.root <= r.bracket[1]
        results[method] = r
    counts = (results["improved"].evaluations, results["bisection"].evaluations)
    assert counts == expected
    assert counts[0] < counts[1]


def test_bisection_follows_algorithm_4_1() -> None:
    case = CATALOGUE["increasing_sqrt"]
    r = bisection(case.t_r, case.c1, case.c2, 0.0, 1.0, tol=TOL)
    xs = [x for x, _ in r.iterates]
    assert xs[:2] == [0.0, 1.0]  # the ends, then one midpoint per iteration
    assert xs[2:5] == [0.5, 0.75, 0.625]
    assert r.iterations == r.evaluations - 2
    assert r.bracket[1] - r.bracket[0] == pytest.approx(2.0 ** -(r.iterations - 1))


@pytest.mark.parametrize("k", [1, 2, 3, 5, 8])
@pytest.mark.parametrize("name", ["increasing_sqrt", "valley_abs_sqrt", "unreachable_start"])
def test_improved_bracket_never_wider_than_bisection(name: str, k: int) -> None:
    case = CATALOGUE[name]
    _, ref = reference(case)
    lo, hi = case.lo, ref + 0.2718  # a bracket with a unique crossing, off the dyadic grid
    runs = [s(case.t_r, case.c1, case.c2, lo, hi, tol=1e-15, max_iter=k)
            for s in (bisection, improved_bisection)]
    widths = []
    for r in runs:
        a, b = r.bracket
        assert a <= ref <= b
        if r.status is SearchStatus.MAX_ITERATIONS:
            assert r.root in r.bracket and r.residual >= 0.0  # the admissible end
        widths.append(b - a)
    bis, imp = runs
    assert bis.status is SearchStatus.MAX_ITERATIONS
    assert widths[0] == pytest.approx((hi - lo) * 2.0 ** -k)
    if imp.status is SearchStatus.MAX_ITERATIONS:  # else it converged within k iterations
        assert widths[1] <= widths[0]
    else:
        assert imp.converged and imp.iterations <= k


@pytest.mark.parametrize("search", SEARCHES.values())
def test_known_end_values_are_not_evaluated(search) -> None:
    case = CATALOGUE["increasing_sqrt"]
    counted = Counted(case.t_r)
    r = search(counted, case.c1, case.c2, 0.0, 1.0, tol=TOL,
               t_r_lo=case.t_r(0.0), t_r_hi=case.t_r(1.0))
    assert 0.0 not in counted.xs and 1.0 not in counted.xs
    assert r.evaluations == counted.n
    full = search(case.t_r, case.c1, case.c2, 0.0, 1.0, tol=TOL)
    assert full.evaluations == r.evaluations + 2 and full.root == r.root


@pytest.mark.parametrize("search", SEARCHES.values())
def test_end_within_tolerance_stops_at_once(search) -> None:
    # g(lo) = -TOL/2: the left end is already within tolerance
    r = search(lambda x: 1.0 + 0.5 * x, 2.0, 1.0 - 0.5 * TOL, 0.0, 1.0, tol=TOL)
    assert r.converged and r.root == 0.0 and r.iterations == 0 and r.evaluations == 2
    r = search(lambda x: 1.0 + 0.5 * x, 2.0, -0.5 + 0.5 * TOL, 0.0, 1.0, tol=TOL, t_r_lo=1.0,
               t_r_hi=1.5)
    assert r.converged and r.root == 1.0 and r.evaluations == 0 and r.iterates == ()


@pytest.mark.parametrize("search", SEARCHES.values())
def test_no_sign_change(search) -> None:
    # g < 0 at both ends and at the midpoint (Fig. 5e): step 6 / step 8
    r = search(lambda x: 3.0, 1.0, 0.0, 0.0, 1.0, tol=TOL)
    assert r.status is SearchStatus.NO_SIGN_CHANGE and not r.converged
    assert r.root is None and r.residual is None
    assert r.evaluations == 3 and r.iterations == 1 and r.bracket == (0.0, 1.0)


@pytest.mark.parametrize("search", SEARCHES.values())
def test_jump_collapses_to_admissible_end(search) -> None:
    # unreachable left of 0.4, then early by 0.3 s: g jumps from -inf to > 0 at x = 0.4
    t_r = lambda x: math.inf if x < 0.4 else 0.5
    r = search(t_r, 2.0, 0.0, 0.0, 1.0, tol=TOL, xtol=1e-9)
    assert r.status is SearchStatus.BRACKET_COLLAPSED and not r.converged
    a, b = r.bracket
    assert b - a <= 1e-9 and a < 0.4 <= b and r.root == b and r.residual > 0.0


def test_first_crossing_at_reach_boundary() -> None:
    t_r = lambda x: math.inf if x < 0.4 else 0.5
    for method in METHODS:
        r = first_crossing(t_r, 2.0, 0.0, 0.0, 1.0, method=method)
        assert r.kind == "crossing" and not r.found  # |g| < tol cannot be reached at a jump
        assert r.status is SearchStatus.BRACKET_COLLAPSED
        assert 0.4 <= r.root < 0.4 + 1e-11 and r.residual > 0.0 and r.t_r_root == 0.5


def test_result_types_are_frozen() -> None:
    case = CATALOGUE["decreasing"]
    r = first_crossing(case.t_r, case.c1, case.c2, 0.0, 1.0)
    with pytest.raises(AttributeError):
        r.root = 0.0  # type: ignore[misc]
    with pytest.raises(AttributeError):
        r.search.root = 0.0  # type: ignore[misc, union-attr]
    assert SearchStatus.CONVERGED == "converged"


# ----------------------------------------------------------------------------- errors


def _nan_beyond(x0: float) -> Callable[[float], float]:
    return lambda x: math.nan if x >= x0 else 1.0 + 0.5 * x


@pytest.mark.parametrize("method", METHODS)
def test_nan_from_t_r_names_x_first_crossing(method: str) -> None:
    with pytest.raises(ValueError, match=r"t_r\(1\.0\) returned nan"):
        first_crossing(_nan_beyond(0.9), 2.0, 0.2, 0.0, 1.0, method=method)


@pytest.mark.parametrize("search", SEARCHES.values())
def test_nan_from_t_r_names_x_searches(search) -> None:
    with pytest.raises(ValueError, match=r"t_r\(0\.5\) returned nan"):
        search(_nan_beyond(0.5), 2.0, 0.2, 0.0, 1.0, t_r_hi=1.5)
    with pytest.raises(InvalidInput, match=r"t_r\(0\.0\) returned -inf"):
        search(lambda x: -math.inf, 2.0, 0.2, 0.0, 1.0)


def test_exceptions_from_t_r_propagate() -> None:
    def broken(x: float) -> float:
        raise ZeroDivisionError("inverse kinematics failed")

    with pytest.raises(ZeroDivisionError):
        first_crossing(broken, 2.0, 0.2, 0.0, 1.0)


_T = lambda x: 1.0 + 0.5 * x  # noqa: E731

BAD_SEARCH_ARGS = [
    (dict(lo=1.0, hi=1.0), "lo < hi"),
    (dict(lo=1.0, hi=0.0), "lo < hi"),
    (dict(lo=math.nan), "lo must be finite"),
    (dict(hi=math.nan), "hi must be finite"),
    (dict(hi=math.inf), "hi must be finite"),
    (dict(lo="0"), "lo must be a real number"),
    (dict(tol=0.0), "tol must be > 0"),
    (dict(tol=-1e-3), "tol must be > 0"),
    (dict(tol=math.nan), "tol must be finite"),
    (dict(c1=math.nan), "c1 must be finite"),
    (dict(c2=math.inf), "c2 must be finite"),
    (dict(max_iter=0), "max_iter must be a positive integer"),
    (dict(max_iter=2.5), "max_iter must be a positive integer"),
    (dict(t_r=1.0), "t_r must be a callable"),
]


@pytest.mark.parametrize("search", SEARCHES.values())
@pytest.mark.parametrize("bad, message", BAD_SEARCH_ARGS + [
    (dict(xtol=-1.0), "xtol must be >= 0"),
    (dict(t_r_lo=math.nan), "t_r_lo must be finite"),
    (dict(t_r_hi=-math.inf), "t_r_hi must be finite or \\+inf"),
])
def test_bad_search_arguments(search, bad: dict, message: str) -> None:
    args = dict(t_r=_T, c1=2.0, c2=0.2, lo=0.0, hi=1.0)
    args.update(bad)
    kwargs = {k: args.pop(k) for k in list(args) if k not in ("t_r", "c1", "c2", "lo", "hi")}
    counted = Counted(args["t_r"]) if callable(args["t_r"]) else args["t_r"]
    with pytest.raises(InvalidInput, match=message):
        search(counted, args["c1"], args["c2"], args["lo"], args["hi"], **kwargs)
    assert not callable(counted) or counted.n == 0  # validated before any evaluation


@pytest.mark.parametrize("bad, message", BAD_SEARCH_ARGS + [
    (dict(c1=0.0), "c1 must be > 0"),
    (dict(c1=-2.0), "c1 must be > 0"),
    (dict(split_xtol=0.0), "split_xtol must be > 0"),
    (dict(method="brent"), "unknown method 'brent'; known: newton, improved, bisection"),
    (dict(method=None), "unknown method"),
])
def test_bad_first_crossing_arguments(bad: dict, message: str) -> None:
    args = dict(t_r=_T, c1=2.0, c2=0.2, lo=0.0, hi=1.0)
    args.update(bad)
    kwargs = {k: args.pop(k) for k in list(args) if k not in ("t_r", "c1", "c2", "lo", "hi")}
    with pytest.raises(InvalidInput, match=message):
        first_crossing(args["t_r"], args["c1"], args["c2"], args["lo"], args["hi"], **kwargs)


def test_unknown_method_is_unknown_name() -> None:
    with pytest.raises(UnknownName) as info:
        first_crossing(_T, 2.0, 0.2, 0.0, 1.0, method="Improved")
    assert info.value.known == ("newton", "improved", "bisection")


def test_search_imports_nothing_but_numpy_stdlib_and_exceptions() -> None:
    import ast
    import pathlib
    import sys

    import intercept.search as pkg

    allowed = set(sys.stdlib_module_names) | {"numpy", "intercept"}
    for path in pathlib.Path(pkg.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
                if names[0].startswith("intercept"):
                    assert names[0] == "intercept.exceptions", (path.name, names)
            else:
                continue
            for name in names:
                assert name.split(".")[0] in allowed, (path.name, name)
    assert set(pkg.__all__) >= {"SearchStatus", "SearchResult", "CrossingResult", "bisection",
                                "improved_bisection", "first_crossing"}


# ----------------------------------------------------------------------------- property test


def _valley(t0: float, m: float, k_left: float, p_left: float, k_right: float, p_right: float):
    """Quasi-convex t_r [s]: any power law left of m, concave (p_right <= 1) right of it."""
    def t_r(x: float) -> float:
        if x < m:
            return t0 + k_left * (m - x) ** p_left
        return t0 + k_right * (x - m) ** p_right
    return t_r


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(
    width=st.floats(0.3, 2.0),
    m_frac=st.floats(-0.3, 1.3),           # clipped to [0, 1]: monotone cases included
    t0=st.floats(0.1, 2.0),
    k_left=st.floats(0.1, 3.0), p_left=st.floats(0.5, 2.0),
    k_right=st.floats(0.1, 3.0), p_right=st.floats(0.3, 1.0),
    c1=st.floats(0.5, 4.0), c2=st.floats(-3.0, 1.5),
    method=st.sampled_from(METHODS),
)
def test_random_quasi_convex_instances(width, m_frac, t0, k_left, p_left, k_right, p_right,
                                       c1, c2, method) -> None:
    m = width * min(max(m_frac, 0.0), 1.0)
    case = Case(_valley(t0, m, k_left, p_left, k_right, p_right), c1=c1, c2=c2, lo=0.0,
                hi=width)
    xs = np.linspace(0.0, width, N_GRID)
    g_max = max(case.g(float(x)) for x in xs)
    # Away from the resolution limit: an admissible window too thin to be seen by the probes
    # (t_o barely touching the valley of t_r) is a documented limitation.
    assume(abs(g_max) > 0.01)
    counted = Counted(case.t_r)
    result = first_crossing(counted, c1, c2, 0.0, width, tol=TOL, method=method)
    check_earliest(case, result)
    assert result.evaluations == counted.n == len(set(counted.xs))
    assert result.evaluations <= 40


def test_piece_outlook_memo_decides_as_the_full_pass():
    """The outlook of a piece from its memo (thresholds on c2, computed once per slope) equals
    the pass over its nodes, for every object line (random valleys, kinks, monotone pieces)."""
    import random

    from intercept.search.pieces import Piece, _outlook

    rng = random.Random(5)
    cases = 0
    for _ in range(400):
        n = rng.randint(1, 30)
        x0, step = rng.uniform(-1, 0), rng.uniform(0.005, 0.05)
        xs = [x0 + k * step for k in range(n)]
        shift = rng.uniform(0, 5)
        centre, curv, kink = rng.uniform(-1, 1), rng.uniform(0, 30), rng.uniform(-2, 2)
        base = [0.3 + curv * (x - centre) ** 2 + abs(kink * (x - centre)) + rng.uniform(0, 1e-3) for x in xs]
        values = [shift + b for b in base]
        start = rng.choice([None, xs[0], xs[0] - step / 2])
        end = rng.choice([None, xs[-1], xs[-1] + step / 2])
        kw = dict(t_r=lambda x: 0.0, xs=xs, values=values, start=start, start_bound=xs[0] - step,
                  locate_start=None, end=end, end_bound=xs[-1] + step, locate_end=None)
        plain, memo = Piece(**kw), Piece(**kw, memo={}, memo_shift=shift)
        c1 = rng.uniform(0.5, 5)
        for _ in range(20):
            c2 = shift + rng.uniform(-2, 2) - c1 * xs[0]
            assert _outlook(memo, c1, c2) == _outlook(plain, c1, c2)
            cases += 1
    assert cases == 8000
