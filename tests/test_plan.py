"""plan(): the earliest catch, checked against dense sampling of t_r, Pinocchio's FK and the
independent reference of ``tests/reference.py`` (its own IK, representatives, turning rule and
trapezoid: the model, not only the search)."""

from __future__ import annotations

import json
import math

import numpy as np
import pinocchio as pin
import pytest

from intercept import InvalidInput, Mode, PointMode, Scenario, Status, UnknownName, assess, plan, preset_names
from intercept.planner import search_window

from conftest import fresh, preset
from reference_checks import assert_plan

TOL = 1e-4
GRID = 2001

# Point evaluations of t_r per preset, tol = 1e-4 s: a regression guard. (table, improved
# search, bisection search): the table is one batched evaluation of every IK branch over the
# window (built once per robot, belt and start configuration, shared by every object; its count
# includes the probes looking for sub-node islands); the searches are bracketed by it and count
# every further point, exact piece edges included.
EXPECTED_EVALUATIONS = {
    "front-begin": (33, 3, 8),
    "front-center": (28, 2, 6),
    "front-end": (33, 2, 8),
    "rear-center": (28, 2, 5),
    "rear-center-cw": (28, 2, 5),
    "rear-center-ccw": (28, 2, 5),
    "rear-center-any-branch": (28, 4, 16),  # 16 curves (8 branches x 2 directions)
    "too-fast": (28, 0, 0),  # the table alone shows t_r > t_o at every node, falling nowhere
}
# Evaluations of the exact meeting after the improved and the bisection search (0 where the robot
# is not late at the answer).
EXPECTED_MEETING = {
    "front-begin": (1, 0), "front-center": (1, 0), "front-end": (1, 0), "rear-center": (0, 0),
    "rear-center-cw": (0, 0), "rear-center-ccw": (0, 1), "rear-center-any-branch": (0, 1), "too-fast": (0, 0),
}
# The newton search's evaluations on the same shared table (its first step, the root of the
# parabola through the bracket's ends and the next node, converges on most presets; front-begin
# and rear-center-any-branch search two pieces).
EXPECTED_NEWTON = {
    "front-begin": 2, "front-center": 1, "front-end": 1, "rear-center": 1, "rear-center-cw": 1,
    "rear-center-ccw": 1, "rear-center-any-branch": 2, "too-fast": 0,
}
EXPECTED_STATUS = {n: ("intercept", "optimal") for n in EXPECTED_EVALUATIONS}
EXPECTED_STATUS["too-fast"] = ("no_solution", None)


def _grid(sc: Scenario, lo: float, hi: float, n: int = GRID):
    xs = np.linspace(lo, hi, n)
    g = np.array([sc.object_arrival_time(x) - sc.robot_arrival_time(x) for x in xs])
    return xs, g


def _check_earliest(sc: Scenario, sol, tol: float = TOL):
    """The invariants of a planned catch, against a dense grid over the tracking window."""
    conv = sc.conveyor
    xs, g = _grid(sc, conv.s_min, conv.s_max)
    not_passed = xs >= sc.object_position(sc.t_now)
    if sol.status is Status.NO_SOLUTION:
        assert not np.any(g[not_passed] >= 0), f"{sc.name}: grid has admissible points but plan says none"
        return
    s = sol.s
    gs = sc.object_arrival_time(s) - sc.robot_arrival_time(s)
    if sol.mode is Mode.OPTIMAL:
        assert abs(gs) <= tol
    else:
        # Waiting at the window's start, or at the start of a reachable piece (an exact edge).
        assert gs >= 0
        if s != pytest.approx(sol.window[0]):
            before = s - 1e-8
            assert not sc.object_arrival_time(before) >= sc.robot_arrival_time(before), f"{sc.name}: waiting at {s} but admissible before"
    earlier = not_passed & (xs < s)
    assert not np.any(g[earlier] >= tol), f"{sc.name}: admissible grid point before s = {s}"
    # FK of the joint target is the belt point (Pinocchio as reference).
    data = sc.robot.model.createData()
    pin.framesForwardKinematics(sc.robot.model, data, sol.q)
    M = data.oMf[sc.robot.model.getFrameId(sc.robot.tool_frame)]
    np.testing.assert_allclose(M.translation, conv.grasp_position(s), atol=1e-9)
    np.testing.assert_allclose(M.rotation, conv.grasp_pose(s).rotation, atol=1e-9)
    assert sc.robot.within_limits(sol.q)
    assert sol.catch_time == pytest.approx(max(sol.robot_arrival, sol.object_arrival))


def _check_against_the_reference(sc: Scenario, sol, tol: float = TOL, n: int = 101):
    """:func:`_check_earliest`, and the model under it: the library's t_r equals the reference's
    at ``n`` points of the searched window, the answer is the reference's earliest admissible
    point (no point before it admissible by tol), its target's time is the reference's."""
    _check_earliest(sc, sol, tol)
    assert_plan(sc, sol, n=n, tol=tol)


@pytest.mark.parametrize("method", ["newton", "improved", "bisection"])
def test_presets_earliest_catch(preset_name, method):
    sc = fresh(preset_name)
    sol = plan(sc, method=method, tol=TOL)
    status, mode = EXPECTED_STATUS[preset_name]
    assert sol.status.value == status
    assert (sol.mode.value if sol.mode else None) == mode
    _check_against_the_reference(sc, sol)


def test_evaluation_counts_are_a_regression_guard(preset_name):
    loaded = Scenario.preset(preset_name)  # a new table
    imp = plan(loaded, method="improved", tol=TOL)
    bis = plan(loaded.replace(), method="bisection", tol=TOL)  # the table is shared
    d_imp, d_bis = imp.details, bis.details
    assert (d_imp["table_evaluations"], d_imp["search_evaluations"], d_bis["search_evaluations"]) == EXPECTED_EVALUATIONS[preset_name]
    assert d_bis["table_evaluations"] == 0
    # an answer up to tol late is moved on to the exact meeting (robot_arrival <= object_arrival):
    # Newton steps on the same curve, counted apart
    meet = (d_imp.get("meeting_evaluations", 0), d_bis.get("meeting_evaluations", 0))
    assert meet == EXPECTED_MEETING[preset_name]
    assert imp.evaluations == d_imp["table_evaluations"] + d_imp["search_evaluations"] + meet[0]
    assert bis.evaluations == d_bis["search_evaluations"] + meet[1]
    if imp.found:
        assert imp.robot_arrival <= imp.object_arrival == imp.catch_time
        assert bis.robot_arrival <= bis.object_arrival == bis.catch_time
    if imp.found:
        assert d_imp["search_evaluations"] < d_bis["search_evaluations"]
    new = plan(loaded.replace(), method="newton", tol=TOL)
    assert new.details["table_evaluations"] == 0
    assert new.details["search_evaluations"] == EXPECTED_NEWTON[preset_name]
    assert new.evaluations == new.details["search_evaluations"] + new.details.get("meeting_evaluations", 0)
    assert new.details.get("meeting_evaluations", 0) <= 2
    assert new.details["search_evaluations"] <= d_imp["search_evaluations"]


@pytest.mark.parametrize("other", ["bisection", "newton"])
def test_methods_agree(preset_name, other):
    imp = plan(fresh(preset_name), method="improved", tol=1e-6)
    bis = plan(fresh(preset_name), method=other, tol=1e-6)
    assert imp.status == bis.status
    if imp.found:
        assert imp.s == pytest.approx(bis.s, abs=1e-5)
        assert imp.catch_time == pytest.approx(bis.catch_time, abs=1e-5)
        np.testing.assert_allclose(imp.q, bis.q, atol=1e-4)
        assert imp.swivel == bis.swivel


def test_preset_shapes_and_intersections_inside_the_window():
    """Each preset's t_r has the shape its name claims (paper Fig. 5), crossing inside the window."""
    xs = np.linspace(-0.4, 0.4, 161)

    def curve(name, swivel=None):
        sc = preset(name)
        return np.array([sc.robot_arrival_time(x, swivel) for x in xs])

    d = np.diff(curve("front-begin"))
    assert np.all(d > 0), "front-begin: t_r must increase over the window"
    d = np.diff(curve("front-end"))
    assert np.all(d < 0), "front-end: t_r must decrease over the window"
    c = curve("front-center")
    k = int(np.argmin(c))
    assert 20 < k < 140, "front-center: the minimum of t_r must be inside the window"
    assert np.all(np.diff(c[: k + 1]) < 0) and np.all(np.diff(c[k:]) > 0), "front-center: valley-shaped t_r"
    cw, ccw = curve("rear-center", "cw"), curve("rear-center", "ccw")
    fin = np.isfinite(ccw)
    assert np.all(np.isfinite(cw)) and fin.sum() > 80, "rear-center: two swivel curves"
    assert np.all(np.diff(cw) > 0) and np.all(np.diff(ccw[fin]) < 0), "rear-center: cw increasing, ccw decreasing"
    sc = preset("too-fast")
    t_o = np.array([sc.object_arrival_time(x) for x in xs])
    assert np.all(curve("too-fast") > t_o), "too-fast: t_r above t_o everywhere"
    for name in ("front-begin", "front-center", "front-end", "rear-center", "rear-center-cw", "rear-center-ccw"):
        sol = plan(fresh(name))
        assert sol.mode is Mode.OPTIMAL
        assert sol.window[0] + 0.02 < sol.s < sol.window[1] - 0.02, f"{name}: catch at a window edge"


def test_two_swivel_curves_the_earlier_catch_wins():
    both = plan(fresh("rear-center"))
    cw = plan(fresh("rear-center-cw"))
    ccw = plan(fresh("rear-center-ccw"))
    assert cw.s < ccw.s
    assert both.s == pytest.approx(min(cw.s, ccw.s), abs=1e-6)
    assert both.swivel == "cw" and ccw.swivel == "ccw"
    assert ccw.q[0] > preset("rear-center").q0[0] > cw.q[0]


def _random_scenario(rng, k: int) -> Scenario:
    starts = ["front-begin", "front-center", "front-end", "rear-center"]
    d = preset(starts[k % 4]).to_dict()
    d["conveyor"]["speed"] = float(rng.uniform(0.1, 2.0))
    d["object"] = {"s_detect": float(rng.uniform(-1.8, -0.25)), "t_detect": 0.0}
    d["t_now"] = float(rng.uniform(0.0, 0.5))
    d["swivel"] = str(rng.choice(["any", "any", "cw", "ccw"]))
    d["branch"] = str(rng.choice(["any", "start"]))
    d["name"] = f"random-{k}"
    return Scenario.from_dict(d)


@pytest.mark.parametrize("seed", range(4))
def test_seeded_random_scenarios(seed):
    rng = np.random.default_rng(100 + seed)
    for k in range(8):
        sc = _random_scenario(rng, k)
        sols = [plan(sc.replace(), method=m, tol=TOL) for m in ("improved", "bisection")]
        for sol in sols:
            _check_against_the_reference(sc, sol, n=61)
        assert sols[0].status == sols[1].status
        if sols[0].found:
            a, b = sols
            if a.mode is Mode.WAITING and b.mode is Mode.WAITING:
                assert a.s == pytest.approx(b.s, abs=1e-8)  # the same exact edge (located to 1e-9 m)
            else:
                # each meets t_o within TOL, so they lie within 2 TOL / |d(t_o - t_r)/ds| of each other
                h = 1e-6
                s0 = min(a.s, b.s)
                slope = abs((sc.object_arrival_time(s0 + h) - sc.robot_arrival_time(s0 + h))
                            - (sc.object_arrival_time(s0 - h) - sc.robot_arrival_time(s0 - h))) / (2 * h)
                assert abs(a.s - b.s) <= 2 * TOL / slope + 1e-9, (a.s, b.s, slope)


def test_waiting_mode_at_window_start():
    d = preset("front-center").to_dict()
    d["conveyor"]["speed"] = 0.1
    sc = Scenario.from_dict(d)
    sol = plan(sc)
    assert sol.mode is Mode.WAITING and sol.s == pytest.approx(-0.4)
    assert sol.robot_arrival < sol.object_arrival == sol.catch_time
    assert sol.details["search_evaluations"] == 1  # the table has t_r there; one evaluation gives the joint target


def test_window_is_cut_where_the_object_has_passed():
    sc = fresh("front-begin")  # object at s = -0.3 when the robot starts
    window, _ = search_window(sc)
    assert window[0] == pytest.approx(-0.3)
    d = sc.to_dict()
    d["object"]["s_detect"] = 0.5  # already past the window
    sol = plan(Scenario.from_dict(d))
    assert sol.status is Status.NO_SOLUTION and sol.window is None
    assert "already left the tracking window" in sol.message


def test_ruckig_timing_plans_a_later_catch():
    trap = plan(fresh("front-center"))
    rk = plan(preset("front-center").replace(timing="ruckig"))
    assert rk.found and rk.catch_time > trap.catch_time
    sc = preset("front-center").replace(timing="ruckig")
    assert abs(sc.object_arrival_time(rk.s) - sc.robot_arrival_time(rk.s)) <= TOL


def test_assess_modes_at_chosen_points():
    sc = fresh("front-center")
    sol = plan(sc, tol=1e-6)
    on = assess(sc, sol.s, tol=1e-5)
    assert on.mode is PointMode.ON_TIME
    early = assess(sc, 0.3)  # downstream: the robot is there long before the object
    assert early.mode is PointMode.WAITING and early.wait == pytest.approx(early.object_arrival - early.robot_arrival)
    late = assess(sc, -0.39)  # upstream of the optimum: the object has gone by
    assert late.mode is PointMode.TRACKING and late.lateness > 0
    assert late.tracking_distance == pytest.approx(late.lateness * sc.conveyor.speed)
    assert assess(sc, 3.0).mode is PointMode.UNREACHABLE
    with pytest.raises(InvalidInput, match="s = nan"):
        assess(sc, float("nan"))


def test_solution_is_frozen_and_json_ready():
    sol = plan(fresh("front-center"))
    d = json.loads(json.dumps(sol.to_dict()))
    for key in ("status", "mode", "s", "catch_time", "position", "q", "robot_arrival", "object_arrival",
                "swivel", "evaluations", "method", "solve_time_s", "window"):
        assert key in d
    assert d["status"] == "intercept" and d["method"] == "newton" and len(d["q"]) == 6
    with pytest.raises(AttributeError):
        sol.s = 0.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        sol.q[0] = 1.0
    none = plan(fresh("too-fast")).to_dict()
    assert none["status"] == "no_solution" and none["s"] is None


@pytest.mark.parametrize("tol", [0.0, -1e-3, float("nan"), float("inf"), "abc", True, 0.5, 10**400])
def test_bad_tolerance(tol):
    with pytest.raises(InvalidInput, match="tol"):
        plan(preset("front-center"), tol=tol)


def test_bad_method_and_scenario():
    with pytest.raises(UnknownName, match="unknown method 'brent'"):
        plan(preset("front-center"), method="brent")
    with pytest.raises(InvalidInput, match="needs a Scenario"):
        plan("front-center")  # type: ignore[arg-type]


def test_every_preset_is_listed_and_loads():
    assert set(preset_names()) == set(EXPECTED_EVALUATIONS)
    for n in preset_names():
        assert preset(n).name == n
        assert math.isfinite(preset(n).object_arrival_time(0.0))


def test_edge_evaluations_add_up_on_a_shared_table():
    # every point a plan evaluates is in one of its phases: bracket, search or exact edges
    for name in ("rear-center-ccw", "rear-center-any-branch", "front-begin"):
        base = Scenario.preset(name)
        for method in ("newton", "improved", "bisection"):
            sol = plan(base.replace(), method=method)
            d = sol.details
            ph = d.get("iterate_phases", [])
            assert d["search_evaluations"] == ph.count("bracket") + ph.count("search") + d.get("edge_evaluations", 0), (name, method)


def test_the_next_object_shares_the_arrival_model_only_while_its_rules_and_clock_match():
    """replace(obj=...) hands the arrival model (and its t_r values) to the copy; an attribute
    set on the copy afterwards (a real-time loop moving the clock) gets a model of its own, the
    same answer as a scenario built from scratch (a review's case: the stale model answered
    0.6025 s where 0.7832 s is right)."""
    from intercept.models import ConveyedObject

    base = Scenario.preset("front-center")
    plan(base)
    nxt = base.replace(obj=ConveyedObject(-0.6, 0.3))
    assert nxt.arrival_model is base.arrival_model
    nxt = base.replace(obj=ConveyedObject(-0.6, 0.3))
    nxt.t_now = 0.3
    ref = Scenario.from_dict({**base.to_dict(), "object": {"s_detect": -0.6, "t_detect": 0.3}, "t_now": 0.3})
    got, want = plan(nxt), plan(ref)
    assert nxt.arrival_model is not base.arrival_model and nxt.arrival_model.t_now == 0.3
    assert got.found and got.catch_time == pytest.approx(want.catch_time, abs=1e-12) and got.s == pytest.approx(want.s, abs=1e-12)
