"""The safeguarded Newton search (``method="newton"``, plan()'s default), the sub-grid dip search,
and the derivative dt_r/ds it uses, against independent references: scipy's brentq on the same
brackets, central differences of t_r, dense scans.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from intercept import Scenario, plan
from intercept.search import SearchStatus, bisection, improved_bisection, newton
from intercept.search.tabulated import golden_until_nonnegative

TOL = 1e-4

CASES = {  # name: (t_r, dt_r, c1, c2, lo, hi)
    "increasing_linear": (lambda x: 1.0 + 0.5 * x, lambda x: 0.5, 2.0, 0.2, 0.0, 1.0),
    "increasing_sqrt": (lambda x: 0.6 + 0.9 * math.sqrt(x), lambda x: 0.45 / math.sqrt(x) if x > 0 else None, 2.0, 0.1, 0.0, 1.0),
    "decreasing": (lambda x: 2.0 - 1.5 * x, lambda x: -1.5, 0.5, 0.3, 0.0, 1.0),
    "valley": (lambda x: 0.8 + 2.0 * (x - 0.6) ** 2, lambda x: 4.0 * (x - 0.6), 1.0, 0.4, 0.0, 0.5),
    "kink": (lambda x: 1.2 - 0.8 * x if x < 0.4 else 0.88 + 0.6 * (x - 0.4), lambda x: -0.8 if x < 0.4 else 0.6, 1.5, 0.3, 0.0, 1.0),
}


def _reference(t_r, c1, c2, lo, hi):
    return brentq(lambda x: c1 * x + c2 - t_r(x), lo, hi, xtol=1e-14, rtol=1e-14)


class Counted:
    def __init__(self, f):
        self.f, self.n = f, 0

    def __call__(self, x):
        self.n += 1
        return self.f(x)


@pytest.mark.parametrize("name", sorted(CASES))
@pytest.mark.parametrize("with_slope", [True, False])
def test_newton_converges_to_the_crossing_in_fewer_evaluations(name, with_slope):
    t_r, dt_r, c1, c2, lo, hi = CASES[name]
    ref = _reference(t_r, c1, c2, lo, hi)
    counted = Counted(t_r)
    slope = Counted(dt_r) if with_slope else None
    r = newton(counted, c1, c2, lo, hi, dt_r=slope, tol=TOL)
    assert r.status is SearchStatus.CONVERGED and r.method == "newton"
    assert abs(c1 * r.root + c2 - t_r(r.root)) < TOL
    slope_g = abs(c1 - (dt_r(ref) or 0.0)) or 1.0
    assert abs(r.root - ref) <= 2 * TOL / slope_g + 1e-12
    assert r.evaluations == counted.n == len(r.iterates)  # the ends included: nothing given
    assert r.derivatives == (slope.n if slope else 0)
    for other in (improved_bisection, bisection):
        assert r.evaluations <= other(t_r, c1, c2, lo, hi, tol=TOL).evaluations


def test_the_safeguard_keeps_a_misleading_derivative_inside_the_bracket():
    t_r, _, c1, c2, lo, hi = CASES["increasing_sqrt"]
    rng = np.random.default_rng(3)
    for _ in range(50):
        liar = lambda x, k=float(rng.uniform(-50, 50)): k  # noqa: E731 (a wrong slope)
        r = newton(t_r, c1, c2, lo, hi, dt_r=liar, tol=TOL)
        assert r.status is SearchStatus.CONVERGED and lo <= r.root <= hi
        assert abs(c1 * r.root + c2 - t_r(r.root)) < TOL
        assert r.evaluations <= 2 * bisection(t_r, c1, c2, lo, hi, tol=TOL).evaluations + 2


def test_newton_never_leaves_a_bracket_for_a_later_crossing():
    # two crossings in [0, 1]: g < 0 at 0, > 0 at 0.5, < 0 again at 1; on the bracket [0, 0.5]
    # the search must return the first one, whatever the steps do outside
    t_r = lambda x: 1.0 + 3.0 * (x - 0.5) ** 2  # noqa: E731
    c1, c2 = 1.0, 0.6
    first = brentq(lambda x: c1 * x + c2 - t_r(x), 0.0, 0.5)
    r = newton(t_r, c1, c2, 0.0, 0.5, dt_r=lambda x: 6.0 * (x - 0.5), tol=TOL)
    assert r.converged and r.root <= 0.5 and abs(r.root - first) < 1e-3


def test_no_sign_change_is_reported():
    r = newton(lambda x: 5.0, 1.0, 0.0, 0.0, 1.0, tol=TOL)
    assert r.status is SearchStatus.NO_SIGN_CHANGE and r.root is None


def test_golden_dip_search_finds_a_narrow_dip():
    # a dip reaching 1e-5 above 0 at x = 0.0545 in a 3 cm cell is found
    def dip(top):
        return lambda x: top - 0.35 * (0.0545 - x) if x <= 0.0545 else top - 1.6 * (x - 0.0545) ** 0.8
    f = dip(1e-5)
    x, probes = golden_until_nonnegative(f, 0.03, 0.06, 1e-7, f_a=f(0.03), f_b=f(0.06))
    assert x is not None and f(x) >= 0.0


def test_a_dip_window_of_micrometres_is_found():
    # a review's case: t_o clears t_r's valley on 8 um of belt only; a bound from the probes'
    # values (t_o - t_r concave where it rises) stopped the dip search before it (wrong model)
    import json

    sc = Scenario.from_dict(json.loads((Path(__file__).resolve().parent / "data" / "review" / "dip-8um.json").read_text()))
    xs = np.linspace(-0.4, 0.4, 200001)
    c1, c2 = sc.object_line
    ok = np.nonzero(sc.robot_arrival_times(xs) <= c1 * xs + c2)[0]
    assert ok.size >= 1  # the dense scan sees it
    for method in ("newton", "improved"):
        sol = plan(sc.replace(), method=method)
        assert sol.found and sol.s <= xs[ok[0]] + 1e-6


@pytest.mark.parametrize("name", ["front-center", "rear-center-any-branch", "front-begin", "front-end"])
def test_the_derivative_of_t_r_matches_central_differences(name):
    sc = Scenario.preset(name)
    am = sc.arrival_model
    table, _ = am.table()
    checked = 0
    for pc in table.pieces:
        xs = table.s_list[pc.first:pc.last + 1]
        for x in xs[1:-1:4]:
            x += 0.0013  # between nodes
            d = am.slope_on(x, pc.key)
            if d is None:
                continue
            h = 1e-6
            fd = (am.arrival_on(x + h, pc.key).time - am.arrival_on(x - h, pc.key).time) / (2 * h)
            assert d == pytest.approx(fd, rel=1e-5, abs=1e-6), (pc.key, x)
            checked += 1
    assert checked >= 5


def test_ruckig_has_no_derivative_and_newton_still_converges():
    sc = Scenario.preset("front-center").replace(timing="ruckig")
    am = sc.arrival_model
    table, _ = am.table()
    assert am.slope_on(table.s_list[5], table.pieces[0].key) is None
    sol = plan(sc)
    ref = plan(sc.replace(), method="improved")
    assert sol.method == "newton" and sol.found and abs(sol.catch_time - ref.catch_time) < 2e-4
    assert sol.details["derivative_evaluations"] == 0


def test_newton_is_the_default_and_reports_derivatives_beside_evaluations():
    sc = Scenario.preset("front-begin")
    sol = plan(sc)
    assert sol.method == "newton"
    d = sol.details
    assert sol.evaluations == d["table_evaluations"] + d["search_evaluations"]
    assert "derivative_evaluations" in d and d["derivative_evaluations"] >= 0
    assert d["search_evaluations"] == d["iterate_phases"].count("search") + d["iterate_phases"].count("bracket") + d["edge_evaluations"]


# ------------------------------------------------------------------ the first step and the aim
def _tabulated_case(t_r, dt_r, c1, c2, xs):
    from intercept.search.tabulated import first_crossing_tabulated

    def run(**kw):
        f = Counted(t_r)
        res = first_crossing_tabulated(f, c1, c2, xs, [t_r(x) for x in xs], tol=TOL, method="newton", dt_r=dt_r, **kw)
        return res, f.n
    return run


def test_the_first_step_is_the_cubic_through_both_neighbouring_nodes():
    """A cubic t_r: the cubic through the bracket's ends and the nodes on either side of it is
    t_r itself, so Newton's first point is the crossing (to rounding): g there is ~1e-15 s, where
    the parabola through three of the points misses by ~1e-4 s."""
    t_r = lambda x: 1.4 - 0.9 * x + 0.6 * x ** 2 - 0.5 * x ** 3  # noqa: E731
    c1, c2 = 1.2, 0.3
    xs = np.linspace(0.0, 1.0, 11).tolist()
    res, _ = _tabulated_case(t_r, None, c1, c2, xs)()
    root = _reference(t_r, c1, c2, 0.0, 1.0)
    first = res.search.iterates[0][0]
    assert abs(first - root) < 1e-12
    assert res.search.evaluations == 1 and abs(res.root - root) < 1e-12


@pytest.mark.parametrize("aim", [2e-7, 1e-6])
def test_aimed_steps_land_a_little_early_and_never_late(aim):
    """g = t_o - t_r concave (t_r convex, not a polynomial): Newton's answers aimed at g = 0 are
    late (g < 0) on some grids; aimed at ``aim`` (above the first step's error on a 1 cm grid) every
    one is admissible (0 <= g), early by less than ``early``, and the catch time is within
    ``2 early`` of the crossing's. (Where the model errs by more than the aim, an answer may still
    be late by less than tol: plan() moves it on to the meeting.)"""
    t_r = lambda x: 1.0 + 0.3 * math.exp(1.5 * x) - x  # noqa: E731
    dt_r = lambda x: 0.45 * math.exp(1.5 * x) - 1.0  # noqa: E731
    c1 = 1.1
    c2 = t_r(0.7) - c1 * 0.7  # the first crossing at 0.7 m (the second one past 1 m)
    root = _reference(t_r, c1, c2, 0.0, 1.0)
    early = 5.0 * aim
    late = 0
    for shift in np.linspace(0.0, 0.009, 10):  # the crossing at other places in its cell
        xs = (np.linspace(0.0, 1.0, 101) + shift).tolist()
        plain, _ = _tabulated_case(t_r, dt_r, c1, c2, xs)()
        late += plain.residual < 0.0
        res, n = _tabulated_case(t_r, dt_r, c1, c2, xs)(aim=aim, early=early)
        g = c1 * res.root + c2 - t_r(res.root)
        assert 0.0 <= g < early, (shift, g)
        assert abs(c1 * (res.root - root)) <= 2.0 * early
        assert n <= 3
    assert late >= 3  # the test can fail: unaimed answers are late here


def test_aim_and_early_out_of_range_are_refused():
    from intercept.exceptions import InvalidInput

    run = _tabulated_case(lambda x: 2.0 - x, None, 1.0, 0.5, [0.0, 0.5, 1.0, 1.5])
    for kw in ({"aim": TOL}, {"aim": -1e-9}, {"aim": 1e-6, "early": 1e-7}, {"aim": 0.0, "early": 2 * TOL}):
        with pytest.raises(InvalidInput, match="aim|early"):
            run(**kw)
