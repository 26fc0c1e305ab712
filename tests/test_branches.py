"""Every IK branch, exact reach and joint-limit edges, joint types, shared state (issue 7).

References: Pinocchio's FK of the returned joint target, dense scans of t_r and t_o over the
window (the search), the independent reference of ``tests/reference.py`` (the model: its own IK,
representatives, turning rule and timing laws) and the expected values of the reproduction files
in ``tests/data/repro`` (recomputed with the reference by ``tests/data/make_repro.py``).
"""

from __future__ import annotations

import math
import sys
import threading
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from intercept import InvalidScenario, Mode, Scenario, Status, plan
from intercept.exceptions import IKModelMismatch
from intercept.models import Robot
from intercept.models.analytic_ik import AnalyticIK, branch_name

from reference import supported
from reference_checks import assert_plan

REPRO = Path(__file__).resolve().parent / "data" / "repro"
USER = REPRO / "user-robots"


def _fk(robot: Robot, q) -> pin.SE3:
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, np.asarray(q, dtype=float))
    return pin.SE3(data.oMf[robot.model.getFrameId(robot.tool_frame)])


def _dense_first_admissible(sc: Scenario, step: float = 2e-4):
    """The earliest belt point of a dense grid over the searched window where t_r <= t_o."""
    lo = max(sc.conveyor.s_min, sc.object_position(sc.t_now))
    hi = sc.conveyor.s_max
    if lo >= hi:
        return None, None
    xs = np.linspace(lo, hi, max(3, int(math.ceil((hi - lo) / step)) + 1))
    tr = sc.robot_arrival_times(xs)
    to = np.array([sc.object_arrival_time(x) for x in xs])
    ok = tr <= to
    return (float(xs[np.argmax(ok)]) if ok.any() else None), (xs, tr, to)


def _check_answer(sc: Scenario, sol, tol: float = 1e-4, step: float = 2e-4, n_ref: int = 101) -> None:
    """A catch lies in the window, its q puts the tool on the belt point (Pinocchio FK, 1e-9 m)
    within the joint limits, it is admissible, and no dense-grid point before it is admissible
    by more than tol; no catch: no dense-grid point is admissible. For a 6R arm the same against
    the reference's t_r at ``n_ref`` points (:func:`reference_checks.assert_plan`)."""
    first, (xs, tr, to) = _dense_first_admissible(sc, step)
    if supported(sc):
        assert_plan(sc, sol, n=n_ref, tol=tol)
    if not sol.found:
        assert first is None, f"{sc.name}: dense scan admissible at {first} but plan says {sol.message}"
        return
    c = sc.conveyor
    assert c.s_min - 1e-12 <= sol.s <= c.s_max + 1e-12, f"{sc.name}: catch {sol.s} outside the window"
    M = _fk(sc.robot, sol.q)
    target = c.grasp_pose(sol.s)
    np.testing.assert_allclose(M.translation, target.translation, atol=1e-9)
    np.testing.assert_allclose(M.rotation, target.rotation, atol=1e-9)
    assert sc.robot.within_limits(sol.q, margin=-1e-9)
    assert sol.robot_arrival <= sol.object_arrival + tol
    assert sol.robot_arrival >= sc.robot_arrival(sol.s).time - 1e-12  # the curve's time, never below t_r
    earlier = xs < sol.s - 1e-9
    assert not np.any((to - tr)[earlier] >= tol), f"{sc.name}: admissible at {xs[earlier][np.argmax((to - tr)[earlier])]} before {sol.s}"
    if first is not None:
        assert sol.s <= first + 1e-9 or sol.catch_time <= sc.object_arrival_time(first) + tol


# ---------------------------------------------------------------- the closed form
def test_analytic_ik_is_built_from_the_model_and_checked_at_load():
    for name in ("ur5", "irb120"):
        r = Robot.preset(name)
        assert r.analytic_ik is not None and r.analytic_ik.check_error < 1e-12
    # A solver built from another arm's geometry disagrees with this arm's FK: refused, named.
    ur5 = Robot.preset("ur5")
    other = Robot.from_urdf(USER / "urdf" / "ur10_robot.urdf", "tool0", a_max=10)
    wrong = AnalyticIK(other.model, other.tool_frame_id)
    assert wrong._self_check(ur5) > 1e-3


def test_mismatch_is_a_clear_error(monkeypatch):
    import intercept.models.analytic_ik as mod

    monkeypatch.setattr(mod, "_BUILT", {})  # no solver checked before
    monkeypatch.setattr(AnalyticIK, "_self_check", lambda self, robot, n=16: 3e-6)
    with pytest.raises(IKModelMismatch, match="disagrees with Pinocchio's forward kinematics by 3e-06"):
        Robot.preset("ur5")


@pytest.mark.parametrize("path, tool, kind", [
    (USER / "urdf" / "ur5_robot.urdf", "tool0", "analytic"),
    (USER / "urdf" / "ur10_robot.urdf", "tool0", "analytic"),
    (USER / "urdf" / "irb120_rosi.urdf", "tool0", "analytic"),
    (USER / "urdf" / "ur5_axis_minus_z.urdf", "tool0", "analytic"),
    (USER / "urdf" / "iiwa14.urdf", "iiwa_link_ee_kuka", "numeric"),
])
def test_public_urdfs_get_the_closed_form_where_it_applies(path, tool, kind):
    r = Robot.from_urdf(path, tool, a_max=10)
    assert (r.analytic_ik is not None) == (kind == "analytic")
    if r.analytic_ik is not None:
        rng = np.random.default_rng(5)
        for _ in range(30):
            q = rng.uniform(np.maximum(r.q_lower, -3), np.minimum(r.q_upper, 3))
            M = _fk(r, q)
            Q, labels = r.analytic_ik.solve(M.homogeneous)
            assert len(Q) >= 1
            for qs in Q:
                assert pin.log6(M.actInv(_fk(r, qs))).vector == pytest.approx(np.zeros(6), abs=1e-9)


def test_branch_names():
    assert branch_name(0) == "front/up/noflip" and branch_name(7) == "back/down/flip"
    assert branch_name(None) == "numeric"
    sol = plan(Scenario.preset("rear-center-any-branch"))
    assert sol.branch == "back/up/flip" and sol.to_dict()["branch"] == "back/up/flip"
    assert plan(Scenario.preset("rear-center")).branch == "front/up/flip"


# ---------------------------------------------------------------- reproductions
def test_reach_edge_is_exact():
    """d1: reachable from s = -0.447195 (t_r 0.697840 s), catch 1.528049 s, waiting at that edge
    (tests/data/make_repro.py)."""
    sc = Scenario.from_file(REPRO / "d1-reach-edge.json")
    sol = plan(sc)
    assert sol.found and sol.mode is Mode.WAITING
    assert sol.s == pytest.approx(-0.4471951295, abs=1e-8) and sol.catch_time == pytest.approx(1.5280487055, abs=1e-7)
    assert sol.robot_arrival == pytest.approx(0.69784016, abs=1e-5)  # its curve's time at the edge (a fold: ~sqrt)
    # The edge to 1e-9 m: on the curve at s, off it 2e-9 m before.
    key = tuple(sc.arrival_model.arrival(sol.s).key)
    assert sc.arrival_model.arrival_on(sol.s, key).reachable
    assert not sc.arrival_model.arrival_on(sol.s - 2e-9, key).reachable
    _check_answer(sc, sol)


@pytest.mark.parametrize("name", ["d1b-reach-edge-random-166", "d2-nlp-bounds-near-limit", "d4-nlp-robot-arrival",
                                  "d4b-nlp-other-branch-robot-arrival"])
def test_repro_scenarios_against_a_dense_scan(name):
    sc = Scenario.from_file(REPRO / f"{name}.json")
    for branch in ("any", "start"):
        s = sc.replace(branch=branch)
        _check_answer(s, plan(s))


def test_joint_limit_edge_catch():
    """d3: the catch waits exactly where wrist 3's target reaches +2*pi (a limit-forced switch)."""
    sc = Scenario.from_file(REPRO / "d3-nlp-joint-limit-edge.json")
    sol = plan(sc)
    assert sol.found and sol.mode is Mode.WAITING
    assert sol.s == pytest.approx(-0.3702118826, abs=1e-8) and sol.catch_time == pytest.approx(0.7659603914, abs=1e-7)
    assert sol.q[5] == pytest.approx(2 * math.pi, abs=1e-6)
    _check_answer(sc, sol)


def test_sub_node_island_is_found():
    """d5: the base may turn ccw by only 1 mrad before its limit: the belt is reachable only on
    [-0.553188, -0.552658] m, between two table nodes. The catch waits at its start (numbers of
    tests/data/make_repro.py: the reference's island edge, to 1e-10 m)."""
    sc = Scenario.from_file(REPRO / "d5-sub-node-island.json")
    table, _ = sc.arrival_model.table()
    nodes = table.s
    sol = plan(sc)
    assert sol.found and sol.mode is Mode.WAITING
    # waiting at an exact edge (located to 1e-9 m): the reference's edge to 1e-8 m, the object there then
    assert sol.s == pytest.approx(-0.5531883051, abs=1e-8) and sol.catch_time == pytest.approx(1.6284350542, abs=1e-7)
    assert not np.any((nodes > -0.5532) & (nodes < -0.5526)), "no table node lies on the island"
    _check_answer(sc, sol, step=2e-6)
    assert plan(sc, method="auto").s == sol.s


def test_catch_is_inside_a_window_that_starts_after_a_swivel_jump():
    sc = Scenario.from_file(REPRO / "catch-before-window.json")
    sol = plan(sc)
    assert sol.found and sc.conveyor.s_min <= sol.s <= sc.conveyor.s_max
    _check_answer(sc, sol)


def test_prismatic_joints_are_never_shifted_by_2pi():
    rail = Scenario.from_file(REPRO / "rail.json")
    assert rail.robot.joint_kinds[0] == "prismatic" and rail.ik.kind == "numeric"
    sol = plan(rail)
    assert sol.found
    np.testing.assert_allclose(rail.robot.tool_position(sol.q), rail.conveyor.grasp_position(sol.s), atol=1e-9)
    gantry = Scenario.from_file(REPRO / "gantry.json")
    for s in np.linspace(3.0, 4.5, 7):
        arr = gantry.robot_arrival(s)
        assert arr.reachable and arr.q[0] == pytest.approx(s, abs=1e-6)  # the x carriage goes to the point
        np.testing.assert_allclose(gantry.robot.tool_position(arr.q), gantry.conveyor.grasp_position(s), atol=1e-9)
    none = plan(gantry)  # px at 1.5 m/s cannot reach any point before the object
    assert none.status is Status.NO_SOLUTION
    _check_answer(gantry, none, step=1e-3)


def test_mimic_joints_on_the_tool_chain_are_refused_elsewhere_ignored():
    with pytest.raises(InvalidScenario, match="'wrist_3_joint' is a mimic joint .* moves the tool"):
        Robot.from_urdf(USER / "urdf" / "ur5_mimic.urdf", "tool0", a_max=10)
    panda = Scenario.from_file(USER / "scenarios" / "panda.json")  # finger mimic joints: off the chain, held
    sol = plan(panda)
    assert sol.found and panda.robot.held_joints == ("panda_finger_joint1", "panda_finger_joint2") and sol.q.size == 7
    _check_answer(panda, sol, step=2e-3)


def test_continuous_joints_are_revolute_without_limits():
    sc = Scenario.from_file(USER / "scenarios" / "kinova.json")
    assert sc.robot.q_upper[0] >= 1e4 and sc.robot.analytic_ik is not None
    rev = Scenario.from_file(USER / "scenarios" / "kinova-revolute.json")
    for s in np.linspace(-0.2, 0.2, 5):
        assert sc.robot_arrival_time(s) <= rev.robot_arrival_time(s) + 1e-12
    _check_answer(sc, plan(sc), step=1e-3)


def test_a_start_state_that_cannot_stop_inside_the_limits_is_refused():
    d = {"robot": "irb120", "q0": [0.0, 0.0, 0.0, 0.0, 2.0, 0.0],
         "conveyor": {"origin": [0.35, 0.0, 0.1], "direction": [0.0, 1.0, 0.0], "speed": 0.8, "window": [-0.25, 0.25],
                      "grasp_height": 0.05},
         "object": {"s_detect": -0.5}, "timing": "ruckig", "start_velocity": [0, 0, 0, 0, 5.0, 0]}
    with pytest.raises(InvalidScenario, match="joint 'joint_5' cannot stop inside its limits"):
        Scenario.from_dict(d)
    d["start_velocity"] = [0, 0, 0, 0, -5.0, 0]  # moving away from the limit: fine
    assert Scenario.from_dict(d).v0[4] == -5.0


@pytest.mark.parametrize("name", ["iiwa14", "xarm7", "ur10", "irb120-rosi", "ur5-erd-ruckig-v0"])
def test_user_robots_plan(name):
    sc = Scenario.from_file(USER / "scenarios" / f"{name}.json")
    sol = plan(sc)
    assert sol.found
    _check_answer(sc, sol, step=2e-3)


# ---------------------------------------------------------------- shared state
def test_threads_on_one_scenario_give_the_sequential_answers():
    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        for timing in ("trapezoid", "ruckig"):
            ref = plan(Scenario.preset("rear-center-any-branch").replace(timing=timing))
            xs = np.linspace(-0.4, 0.4, 200)
            want = Scenario.preset("front-center").replace(timing=timing).robot_arrival_times(xs)
            shared = Scenario.preset("rear-center-any-branch").replace(timing=timing)
            curves = Scenario.preset("front-center").replace(timing=timing)
            out, got = [None] * 4, {}
            go = threading.Barrier(4)

            def work(i):
                go.wait()
                out[i] = plan(shared)
                for x in xs[i::4]:
                    got[float(x)] = curves.robot_arrival_time(x)

            ts = [threading.Thread(target=work, args=(i,)) for i in range(4)]
            [t.start() for t in ts]
            [t.join() for t in ts]
            assert all(o.catch_time == ref.catch_time and o.s == ref.s for o in out)
            np.testing.assert_array_equal([got[float(x)] for x in xs], want)
    finally:
        sys.setswitchinterval(old)


def test_caches_are_bounded_in_a_replanning_loop():
    from intercept.models.arrival import CACHE_SIZE

    base = Scenario.preset("front-begin")
    plan(base)
    for k in range(1, 3001):
        sc = base.replace(t_now=base.t_now + 1e-6 * k)
        plan(sc)
    assert len(base._shared["tables"]) == 1, "one table for every t_now"
    sc = base.replace()
    for x in np.linspace(-0.4, 0.4, CACHE_SIZE + 500):
        sc.robot_arrival_time(x)
    assert len(sc.arrival_model._cache) <= CACHE_SIZE


# ---------------------------------------------------------------- seeded random scenarios
def _random_scenario(rng, k: int) -> Scenario | None:
    robot = "ur5" if k % 2 == 0 else "irb120"
    r = Robot.preset(robot)
    reach = 0.45 if robot == "ur5" else 0.35
    side = ["front", "beside", "behind"][k % 3]
    az = {"front": math.pi, "beside": math.pi / 2, "behind": 0.0}[side] + rng.uniform(-0.4, 0.4)
    dist = reach * rng.uniform(0.7, 1.3)
    origin = [dist * math.cos(az), dist * math.sin(az), float(rng.uniform(-0.1, 0.2) if robot == "ur5" else rng.uniform(0.0, 0.2))]
    direction = [-math.sin(az), math.cos(az), 0.0]
    lo = float(rng.uniform(-0.5, -0.1))
    window = [lo, lo + float(rng.uniform(0.2, 0.8))]
    q0 = rng.uniform(np.maximum(r.q_lower, -math.pi), np.minimum(r.q_upper, math.pi))
    for j in rng.choice(6, size=2, replace=False):  # two joints near a limit
        q0[j] = (r.q_upper[j] - 0.03) if rng.random() < 0.5 else (r.q_lower[j] + 0.03)
    timing = "ruckig" if k % 5 == 4 else "trapezoid"
    d = {
        "name": f"random-{k}", "robot": robot, "q0": q0.tolist(), "t_now": float(rng.uniform(0, 0.3)),
        "conveyor": {"origin": origin, "direction": direction, "speed": float(rng.uniform(0.1, 1.0)), "window": window,
                     "grasp_height": float(rng.uniform(0.0, 0.15)), "grasp_yaw": float(rng.uniform(-1.5, 1.5))},
        "object": {"s_detect": float(window[0] - rng.uniform(0.0, 1.5)), "t_detect": 0.0},
        "swivel": str(rng.choice(["any", "any", "cw", "ccw"])), "branch": str(rng.choice(["any", "any", "start"])),
        "timing": timing,
    }
    if timing == "ruckig":
        d["start_velocity"] = (rng.uniform(-0.3, 0.3, 6) * r.v_max).tolist()
    try:
        return Scenario.from_dict(d)
    except InvalidScenario:
        return None  # a start state that cannot stop inside the limits


@pytest.mark.parametrize("seed", range(6))
def test_seeded_random_scenarios_match_a_dense_scan_over_every_branch(seed):
    """Both robots, belts in front of, beside and behind the robot, start poses near joint
    limits, every swivel and branch rule, trapezoid and Ruckig with start velocities: the
    answer is never later than the earliest admissible point of a dense scan, lies in the
    window, and its q puts the tool frame on the belt point."""
    rng = np.random.default_rng(7000 + seed)
    found = 0
    for k in range(10):
        sc = _random_scenario(rng, 10 * seed + k)
        if sc is None:
            continue
        sol = plan(sc)
        found += sol.found
        _check_answer(sc, sol, step=5e-4 if sc.timing == "trapezoid" else 2e-3, n_ref=41)
    assert found >= 1


# ---------------------------------------------------------------- review cases
REVIEW = Path(__file__).resolve().parent / "data" / "review"


@pytest.mark.parametrize("path", sorted(REVIEW.glob("*.json")), ids=lambda p: p.stem)
def test_review_cases_against_a_dense_scan(path):
    """Scenarios a review found answered late or not at all (end cells where t_o - t_r rises,
    islands cut at their probe, kinks and sub-grid windows, slivers on other 2*pi multiples
    before a reach or limit edge, a dip at t_r's valley before a later crossing): the answer
    is never later than the first admissible point of a 4000-point scan (beyond the scan's
    spacing and tol), and no scan point is admissible when there is no answer."""
    import json

    sc = Scenario.from_dict(json.loads(path.read_text()))
    sol = plan(sc)
    assert_plan(sc, sol, n=101)  # the model: the reference's t_r at 101 points, the answer under it
    lo = max(sc.conveyor.s_min, sc.object_position(sc.t_now))
    xs = np.linspace(lo, sc.conveyor.s_max, 4000)
    tr = sc.robot_arrival_times(xs)
    to = np.array([sc.object_arrival_time(x) for x in xs])
    ok = tr <= to
    if not sol.found:
        assert not ok.any(), f"admissible from {xs[np.argmax(ok)]} but {sol.message}"
        return
    first = float(xs[np.argmax(ok)]) if ok.any() else None
    h = xs[1] - xs[0]
    if first is not None:
        assert sol.s <= first + h or sol.catch_time <= sc.object_arrival_time(first) + 1e-4
    assert sol.robot_arrival <= sol.object_arrival + 1e-4
    np.testing.assert_allclose(sc.robot.tool_position(sol.q), sc.conveyor.grasp_position(sol.s), atol=1e-9)
