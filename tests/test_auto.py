"""plan(method="casadi"|"auto"), joint-limit gaps in the window, and the NLP fallback.

Each scenario here is built to break one assumption of the 1-D search; the references are dense
sampling of t_o - t_r (the search), the independent reference of ``tests/reference.py`` (the
model: its own IK, representatives, limits and timing) and the NLP.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile

import numpy as np
import pinocchio as pin
import pytest

from intercept import InvalidInput, Mode, Scenario, Status, plan
from intercept.models import ConveyedObject, Robot

from conftest import fresh, preset
from reference_checks import assert_plan

GRID = np.linspace(-0.4, 0.4, 8001)


def _first_admissible(sc: Scenario) -> float | None:
    g = np.array([sc.object_arrival_time(x) - sc.robot_arrival_time(x) for x in GRID])
    ok = (g >= 0) & (GRID >= sc.object_position(sc.t_now))
    return float(GRID[np.argmax(ok)]) if ok.any() else None


def _elbow_gap_scenario(s_detect: float) -> Scenario:
    """front-end with the elbow limited to [0, 2.2] rad: the grasp is out of reach for |s| < 0.127 m."""
    base = preset("front-end")
    r = base.robot
    lo, hi = r.q_lower.copy(), r.q_upper.copy()
    lo[2], hi[2] = 0.0, 2.2
    robot = Robot(r.model, r.tool_frame, a_max=r.a_max, v_max=r.v_max, q_lower=lo, q_upper=hi, name="ur5-elbow")
    return Scenario(robot, base.conveyor, ConveyedObject(s_detect, 0.0), base.q0, name=f"elbow-gap-{s_detect}",
                    branch="start")


def _narrow_window_scenario(margin: float) -> Scenario:
    """front-center with a 2 m/s belt whose t_o line clears t_r's valley by only ``margin`` s."""
    base = preset("front-center")
    tr = np.array([base.robot_arrival_time(x) for x in GRID])
    v = 2.0
    c2 = float(np.min(tr - GRID / v) + margin)
    d = base.to_dict()
    d["conveyor"]["speed"] = v
    d["object"] = {"s_detect": 0.0, "t_detect": c2}
    d["name"] = f"narrow-{margin}"
    return Scenario.from_dict(d)


@pytest.mark.parametrize("s_detect, mode", [(-0.6, Mode.OPTIMAL), (-0.455, Mode.WAITING)])
def test_joint_limit_gap_splits_the_window(s_detect, mode):
    sc = _elbow_gap_scenario(s_detect)
    expected = _first_admissible(sc)
    sol = plan(sc)
    assert sol.found and sol.mode is mode
    searched = sol.details["pieces"]  # the intervals searched, in order: none crosses the gap
    assert all(not (a < 0.0 < b) for a, b in searched)
    # no later than the grid's first admissible point, earlier by less than one grid cell
    h = float(GRID[1] - GRID[0])
    assert expected - h - 1e-9 <= sol.s <= expected + 1e-9, (sol.s, expected)
    assert sc.robot.within_limits(sol.q) and 0.0 <= sol.q[2] <= 2.2
    assert_plan(sc, sol, n=101)  # the model under the gap: the reference's t_r, with the narrowed elbow limits
    nlp = plan(sc, method="casadi", warm_start="cold")
    # the endpoint NLP is exact (no discretisation): within the search's tol on |t_o - t_r|
    assert nlp.found and nlp.catch_time == pytest.approx(sol.catch_time, abs=1e-4)
    auto = plan(sc, method="auto")
    assert auto.details["answered_by"] == "search" and auto.s == pytest.approx(sol.s)


@pytest.mark.parametrize("margin", [1e-3, 1e-5])
def test_the_search_finds_an_admissible_window_narrower_than_the_table(margin):
    """t_o clears t_r's valley by ``margin`` s: the admissible window (4 mm, or a fraction of a
    mm) lies between two table nodes; the search for the maximum of t_o - t_r there finds it,
    no later than a dense grid's first admissible point, and auto keeps that answer."""
    sc = _narrow_window_scenario(margin)
    expected = _first_admissible(sc)
    search = plan(sc.replace())
    assert search.found and search.mode is Mode.OPTIMAL
    assert abs(sc.object_arrival_time(search.s) - sc.robot_arrival_time(search.s)) <= 1e-4
    assert_plan(sc, search, n=101)
    if expected is not None:
        assert search.s <= expected + 1e-9
    auto = plan(sc.replace(), method="auto")
    assert auto.details["answered_by"] == "search" and auto.s == search.s
    nlp = plan(sc.replace(), method="casadi", warm_start="cold")
    if nlp.found:  # a local NLP from a cold start may miss so narrow a window; if not, it agrees
        assert nlp.catch_time >= search.catch_time - 1e-3


def test_auto_keeps_the_search_when_it_can_stand_behind_it(preset_name):
    auto = plan(fresh(preset_name), method="auto")
    search = plan(fresh(preset_name))
    assert auto.status == search.status and auto.method == "auto"
    if search.found:
        assert auto.details["answered_by"] == "search" and auto.details["fallback_reason"] == ""
        assert auto.s == search.s
    else:  # too-fast: the NLP confirms there is no catch
        assert auto.details["answered_by"] == "casadi" and auto.details["nlp_status"] == "infeasible"


@pytest.mark.parametrize("formulation", ["endpoint", "trajectory"])
def test_plan_casadi_returns_a_solution(formulation):
    sc = fresh("front-center")
    ref = plan(sc.replace(), tol=1e-7)
    sol = plan(sc, method="casadi", formulation=formulation)
    assert sol.found and sol.method == "casadi" and sol.iterations > 0
    assert sol.details["formulation"] == formulation and sol.details["solver"] == "ipopt"
    # the endpoint NLP is exact; the trajectory NLP's piecewise-constant accelerations on N
    # intervals cannot reproduce the trapezoid: up to ~1 % of the motion (intercept.verify's bound)
    assert sol.catch_time == pytest.approx(ref.catch_time, rel=1e-2 if formulation == "trajectory" else 1e-5)
    data = sc.robot.model.createData()
    pin.framesForwardKinematics(sc.robot.model, data, sol.q)
    M = data.oMf[sc.robot.model.getFrameId(sc.robot.tool_frame)]
    np.testing.assert_allclose(M.translation, sc.conveyor.grasp_position(sol.s), atol=1e-6)
    json.dumps(sol.to_dict())
    none = plan(fresh("too-fast"), method="casadi")
    assert none.status is Status.NO_SOLUTION and none.s is None


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "intercept.cli", *args], capture_output=True, text=True,
                          cwd=tempfile.gettempdir(), timeout=300)


def test_cli_solve_casadi_and_compare():
    r = _cli("solve", "--method", "casadi", "--formulation", "trajectory", "--solver", "ipopt", "-N", "20", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["method"] == "casadi" and d["details"]["formulation"] == "trajectory" and d["status"] == "intercept"
    r = _cli("compare", "--scenario", "front-end", "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)["rows"]
    methods = [row["method"] for row in rows]
    assert methods[:3] == ["newton", "improved", "bisection"] and "casadi endpoint/ipopt" in methods and methods[-1].startswith("auto")
    times = [row["catch_time"] for row in rows if row["status"] == "intercept"]
    assert len(times) == len(rows)
    # the searches (tol 1e-4 s on |t_o - t_r|) and the endpoint NLPs are exact: within 2 tol of
    # each other; a trajectory NLP within 1 % of the motion (its discretisation, as above)
    exact = [row["catch_time"] for row in rows if "trajectory" not in row["method"]]
    assert max(exact) - min(exact) < 2e-4, exact
    assert max(times) - min(times) < 0.01 * min(times)
    r = _cli("compare", "--scenario", "front-end")
    assert r.returncode == 0 and "casadi endpoint/sqp-osqp" in r.stdout
    r = _cli("solve", "--method", "casadi", "--solver", "snopt")
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1


DATA = __import__("pathlib").Path(__file__).resolve().parent / "data"


@pytest.mark.parametrize("name", ["forced-swivel-jump", "reach-edge-sliver", "two-pieces"])
def test_discontinuous_t_r_is_searched_piece_by_piece(name):
    """Review cases: a forced swivel whose target crosses the start angle (t_r jumps by a near
    full base turn), an admissible sliver between the last IK table node and the edge of reach,
    and a window cut in two pieces. The answer is the earliest admissible point on a dense grid."""
    sc = Scenario.from_file(DATA / f"{name}.json")
    c = sc.conveyor
    xs = np.linspace(c.s_min, c.s_max, 20001)
    g = np.array([sc.object_arrival_time(x) - sc.robot_arrival_time(x) for x in xs])
    ok = (g >= 0) & (xs >= sc.object_position(sc.t_now))
    expected = float(xs[np.argmax(ok)])
    h = float(xs[1] - xs[0])
    for method in ("improved", "bisection"):
        sol = plan(sc.replace(), method=method)
        assert sol.found
        gap = sc.object_arrival_time(sol.s) - sc.robot_arrival_time(sol.s)
        # not before the grid's first admissible point by a cell or more; after it only within
        # the search's tol band (|t_o - t_r| <= 1e-4 s at an optimal catch)
        assert expected - h - 1e-9 <= sol.s, (sol.s, expected)
        assert sol.s <= expected + 1e-9 or abs(gap) <= 1e-4, (sol.s, expected, gap)
        assert abs(gap) <= 1e-4 or sol.mode is Mode.WAITING
        assert_plan(sc, sol, n=101)


def test_window_without_a_table_node_inside():
    d = preset("front-center").to_dict()
    c0 = 0.0
    d["conveyor"]["window"] = [c0 + 0.045, c0 + 0.049]  # narrower than the IK table spacing
    sc = Scenario.from_dict(d)
    sol = plan(sc)
    assert sol.found and sol.mode is Mode.WAITING and sol.s == pytest.approx(0.045)


def test_nlp_refuses_jerk_limited_timing_and_auto_says_why():
    sc = preset("front-center").replace(timing="ruckig")
    with pytest.raises(InvalidInput, match="trapezoid timing law"):
        plan(sc, method="casadi")
    # the window made narrow for the trapezoid's t_r: under Ruckig's slower t_r there is no catch,
    # the search finds no sign change and would call the NLP, which cannot model Ruckig: auto
    # answers with the search and says why
    narrow = _narrow_window_scenario(0.001).replace(timing="ruckig")
    auto = plan(narrow, method="auto")
    assert auto.details["answered_by"] == "search" and not auto.found
    assert "no sign change" in auto.details["fallback_reason"] and "not available" in auto.details["fallback"]
    assert_plan(narrow, auto, n=101)  # and there is indeed none (the reference's Ruckig t_r)
    # made narrow for Ruckig's own t_r (1 ms margin): the search stands behind its catch
    base = preset("front-center").replace(timing="ruckig")
    xs = GRID[::10]
    c2 = float(np.min(np.array([base.robot_arrival_time(x) for x in xs]) - xs / 2.0) + 1e-3)
    d = base.to_dict()
    d["conveyor"]["speed"] = 2.0
    d["object"] = {"s_detect": 0.0, "t_detect": c2}
    ok = Scenario.from_dict(d)
    auto = plan(ok, method="auto")
    assert auto.found and auto.details["answered_by"] == "search" and auto.details["fallback_reason"] == ""
    assert ok.robot_arrival_time(auto.s) <= auto.catch_time + 1e-9
    assert_plan(ok, auto, n=101)


def test_assess_rejects_non_scenarios():
    with pytest.raises(InvalidInput, match="needs a Scenario"):
        __import__("intercept").assess("front-center", 0.1)
    with pytest.raises(InvalidInput, match="must be a number"):
        __import__("intercept").assess(preset("front-center"), "0.1")


def test_cli_compare_on_a_ruckig_scenario(tmp_path):
    d = preset("front-center").to_dict()
    d["timing"] = "ruckig"
    f = tmp_path / "rk.json"
    f.write_text(json.dumps(d))
    r = _cli("compare", "--scenario", str(f), "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)["rows"]
    assert [row["method"].split()[0] for row in rows] == ["newton", "improved", "bisection", "auto"]
