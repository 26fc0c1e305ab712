"""The model against the independent reference of ``tests/reference.py`` (issue 22).

The reference shares no code with ``models/``: its own IK (Newton from many seeds), 2*pi
representatives, turning rule, timing laws (the trapezoid in closed form, Ruckig called
directly), velocity-matched target state (Pinocchio's Jacobian) and hold walk. Here t_r, the
joint targets, the IK solution counts and the plans of seeded random scenarios of both shipped
robots under both catch rules and both timing laws are checked against it; the first tests check
the reference itself against first principles.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import ruckig

from intercept import Scenario, plan
from intercept.exceptions import InterceptError
from intercept.models.random_scenarios import random_scenarios

from reference import Reference, position_range, reference, trapezoid_times
from reference_checks import assert_plan, assert_same_t_r, assert_targets


# ---------------------------------------------------------------------------------- the reference itself
def test_the_reference_grasp_pose_is_the_schemas():
    ref = Reference.from_dict({"robot": "ur5", "q0": [0.0] * 6, "conveyor": {
        "origin": [0.4, 0.1, 0.05], "direction": [0.0, 2.0, 0.0], "speed": 0.5, "window": [-0.2, 0.3],
        "grasp_height": 0.02, "grasp_yaw": 0.3}, "object": {"s_detect": -0.5}})
    M = ref.pose(0.1)
    np.testing.assert_allclose(M.translation, [0.4, 0.2, 0.07], atol=1e-15)
    np.testing.assert_allclose(M.rotation[:, 2], [0, 0, -1], atol=1e-15)  # the tool points down
    np.testing.assert_allclose(M.rotation[:, 0], [-math.sin(0.3), math.cos(0.3), 0], atol=1e-15)  # belt x turned by yaw
    assert abs(np.linalg.det(M.rotation) - 1) < 1e-12


@pytest.mark.parametrize("robot", ["ur5", "irb120"])
def test_the_reference_ik_finds_the_eight_solutions_of_a_generic_pose(robot):
    ref = Reference.from_dict({"robot": robot, "q0": [0.0] * 6, "conveyor": {
        "origin": [0.4, 0.0, 0.0], "direction": [0.0, 1.0, 0.0], "speed": 0.5, "window": [-0.2, 0.3]},
        "object": {"s_detect": -0.5}})
    rng = np.random.default_rng(11)
    for _ in range(6):
        # the arm bent in front of it, the wrist bent: every shoulder / elbow / wrist branch reaches
        q = rng.uniform([-3, -2, 1, -3, 0.5, -3], [3, -1, 2, 3, 2, 3])
        data = ref.robot.model.createData()
        pin.framesForwardKinematics(ref.robot.model, data, q)
        M = pin.SE3(data.oMf[ref.robot.fid])
        sols = ref.ik.solve(M, n_random=24)
        assert len(sols) == 8
        assert min(np.max(np.abs((s - q + math.pi) % (2 * math.pi) - math.pi)) for s in sols) < 1e-9  # q is one
        for s in sols:
            assert ref.ik.pose_error(s, M) < 1e-12
        labels = {ref.ik.label(s) for s in sols}
        assert len(labels) == 8  # one solution per shoulder / elbow / wrist branch


def test_the_reference_trapezoid_is_ruckigs_second_order_profile():
    rng = np.random.default_rng(2)
    otg = ruckig.Ruckig(1)
    for _ in range(200):
        d, v, a = rng.uniform(0, 4) * rng.choice([1, 1e-3]), rng.uniform(0.3, 4), rng.uniform(1, 20)
        inp = ruckig.InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [d]
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [math.inf]
        traj = ruckig.Trajectory(1)
        otg.calculate(inp, traj)
        assert float(trapezoid_times([d], v, a)[0]) == pytest.approx(traj.duration, rel=1e-12, abs=1e-12)


def test_the_reference_belt_state_moves_the_tool_with_the_belt():
    sc = Scenario.preset("front-center")
    ref = Reference.of(sc)
    r = ref.robot
    data = r.model.createData()
    for s in (-0.3, 0.0, 0.25):
        for t in ref.targets(s):
            qd, qdd = ref.belt_state(t.q)
            h = 1e-5
            p = []
            for k in (-1, 1):  # the tool along the second-order path q + k h qd + h^2 qdd / 2
                pin.framesForwardKinematics(r.model, data, t.q + k * h * qd + 0.5 * h * h * qdd)
                p.append(data.oMf[r.fid].copy())
            np.testing.assert_allclose((p[1].translation - p[0].translation) / (2 * h), ref.speed * ref.d, atol=1e-7)
            pin.framesForwardKinematics(r.model, data, t.q)
            mid = data.oMf[r.fid].translation
            accel = (p[1].translation - 2 * mid + p[0].translation) / h ** 2  # the tool does not accelerate
            np.testing.assert_allclose(accel, 0.0, atol=2e-4)


def test_the_reference_position_range_bounds_dense_samples():
    rng = np.random.default_rng(4)
    otg = ruckig.Ruckig(2)
    for _ in range(30):
        inp = ruckig.InputParameter(2)
        inp.current_position, inp.current_velocity = [0.0, 0.0], rng.uniform(-1, 1, 2).tolist()
        inp.target_position, inp.target_velocity = rng.uniform(-1, 1, 2).tolist(), rng.uniform(-0.8, 0.8, 2).tolist()
        inp.max_velocity, inp.max_acceleration, inp.max_jerk = [1.0, 1.5], [3.0, 4.0], [30.0, 40.0]
        traj = ruckig.Trajectory(2)
        otg.calculate(inp, traj)
        dense = np.array([traj.at_time(t)[0] for t in np.linspace(0, traj.duration, 20001)])
        lows, highs = position_range(traj, 2, np.array([-1e9, -1e9]), np.array([1e9, 1e9]))
        lo_all, hi_all = position_range(traj, 2)  # refined everywhere
        bound = 4.0 * (traj.duration / 64) ** 2 / 8  # unrefined (limits far): samples miss by at most a dt^2 / 8
        assert np.all(dense.min(axis=0) >= lows - bound) and np.all(dense.max(axis=0) <= highs + bound)
        np.testing.assert_allclose(lo_all, dense.min(axis=0), atol=1e-7)
        np.testing.assert_allclose(hi_all, dense.max(axis=0), atol=1e-7)


# ---------------------------------------------------------------------------------- the model against it
RULES = [("at-rest", "trapezoid"), ("at-rest", "ruckig"), ("velocity-matched", "trapezoid"),
         ("velocity-matched", "ruckig")]


def _scenarios(seed: int, count: int, catch: str, timing: str, hold: float = 0.0, late: bool = False) -> list:
    """``count`` seeded random scenarios (ur5 for even k, irb120 for odd k; belts all around the
    robot, start poses at their limits, every swivel and branch rule); under Ruckig at rest a
    start velocity on every other one. ``late``: the object reaches the window 0.8 to 3 s after
    the start (so most have a catch)."""
    out = []
    rng = np.random.default_rng(seed)
    for k, d in enumerate(random_scenarios(seed, count, timing)):
        d = dict(d, catch=catch, grasp_hold=hold)
        if late:
            c = d["conveyor"]
            d["object"] = {"s_detect": c["window"][0] - c["speed"] * float(rng.uniform(0.8, 3.0)), "t_detect": 0.0}
        if timing == "ruckig" and catch == "at-rest" and k % 2:
            d["start_velocity"] = (rng.uniform(-0.4, 0.4, 6) * (math.pi if k % 4 == 1 else 2.0)).tolist()
        try:
            out.append(Scenario.from_dict(d))
        except InterceptError:  # a start velocity that cannot stop inside the limits
            continue
    return out


@pytest.mark.parametrize("catch, timing", RULES)
def test_t_r_targets_and_ik_match_the_reference_on_random_scenarios(catch, timing):
    """t_r at 41 points of the window (the library's vectorised call), the joint target at 11
    (the representative and base direction), each base direction at 11, and the number of IK
    solutions: equal to the reference's."""
    finite = 0
    for sc in _scenarios(500 + RULES.index((catch, timing)), 8, catch, timing):
        ref = reference(sc)
        c = sc.conveyor
        xs = np.linspace(c.s_min, c.s_max, 41)
        want = assert_same_t_r(sc, xs, ref)
        finite += int(np.isfinite(want).sum())
        assert_targets(sc, xs[::4], ref)
        for x in xs[::4].tolist():
            assert len(sc.ik.solve(x)[0]) == len(ref.solutions(x)), (sc.name, x)
        if sc.robot.base_is_vertical and sc.swivel == "any":
            for way in ("cw", "ccw"):
                assert_same_t_r(sc, xs[::4], ref, swivel=way, what=f"{sc.name} {way}")
    assert finite >= 60  # the scenarios reach the belt, not only empty windows


def _near_scenarios(seed: int, count: int, catch: str, timing: str) -> list:
    """Random belts whose start pose is a grasp pose of the window (one of the reference's own
    IK solutions at a random belt point, each joint moved by up to 0.3 rad): short moves, where
    the trapezoid is a triangle and the switch between the two regimes lies."""
    out = []
    rng = np.random.default_rng(seed)
    for d in random_scenarios(seed, count, timing):
        d = dict(d, catch=catch, swivel="any", branch="any")
        ref = Reference.from_dict(d)
        x = float(rng.uniform(*d["conveyor"]["window"]))
        sols = [q for q in ref.solutions(x) if np.all(np.abs(q) < 2.5)]
        if not sols:
            continue
        q0 = sols[int(rng.integers(len(sols)))] + rng.uniform(-0.3, 0.3, 6)
        try:
            out.append(Scenario.from_dict(dict(d, q0=q0.tolist())))
        except InterceptError:  # a joint pushed past its limit
            continue
    return out


@pytest.mark.parametrize("catch, timing", [("at-rest", "trapezoid"), ("at-rest", "ruckig"), ("velocity-matched", "trapezoid")])
def test_t_r_from_a_start_pose_near_the_belt_matches_the_reference(catch, timing):
    """Short moves (the triangle regime of the trapezoid and its switch, Ruckig's short profiles):
    t_r at 41 points and the joint targets at 11 equal to the reference's."""
    checked = 0
    for sc in _near_scenarios(800 + len(catch) + len(timing), 10, catch, timing):
        xs = np.linspace(sc.conveyor.s_min, sc.conveyor.s_max, 41)
        want = assert_same_t_r(sc, xs)
        assert_targets(sc, xs[::4])
        checked += int(np.isfinite(want).sum())
    assert checked >= 100


@pytest.mark.parametrize("catch, timing", RULES)
def test_plans_of_random_scenarios_are_the_references_earliest_catch(catch, timing):
    found = 0
    for sc in _scenarios(600 + RULES.index((catch, timing)), 8, catch, timing, late=True):
        sol = plan(sc)
        assert_plan(sc, sol, n=81)
        found += sol.found
    assert found >= 2


@pytest.mark.parametrize("timing", ["trapezoid", "ruckig"])
def test_velocity_matched_plans_with_a_hold_against_the_references_hold(timing):
    """The hold (the tool on the moving object for 0.2 s within every limit, walked by the
    reference with its own Newton steps) of each catch is clear, and no earlier reference point
    has a timely target whose hold is clear."""
    found = 0
    for sc in _scenarios(700 + (timing == "ruckig"), 10, "velocity-matched", timing, hold=0.2, late=True):
        sol = plan(sc)
        assert_plan(sc, sol, n=61, compare=False)
        found += sol.found
    assert found >= 2


# ---------------------------------------------------------------------------------- what the reference found
# Real defects of the planner found by the reference (not fixed here: they are the planner's owners'),
# kept as strict expected failures so that a fix shows.

MISSED_STRETCH = {  # random 910, rule velocity-matched/trapezoid, #5 (the object late): found by assert_plan
    "name": "random-9102-5", "robot": "irb120",
    "q0": [0.5465541166815964, -0.9622658259407263, 0.3665110983586355, -2.1690839554204624, 1.5962952606451997,
           6.183185307179587],
    "t_now": 0.3910169940298934,
    "conveyor": {"origin": [0.23098634131105658, -0.1341473818298249, 0.3547204489502918],
                 "direction": [-0.260653368245365, -0.965432453164045, 0.0], "speed": 1.224246503941858,
                 "window": [-0.5171690510712396, 0.13919654242225], "grasp_height": 0.1552668420128307,
                 "grasp_yaw": 2.440309974927438},
    "object": {"s_detect": -3.437979936269775, "t_detect": 0.0},
    "swivel": "any", "branch": "any", "timing": "trapezoid", "catch": "velocity-matched", "grasp_hold": 0.0}


def test_a_velocity_matched_stretch_between_two_table_nodes_is_caught():
    # a 7.2 mm stretch of curve (front/up/noflip, ccw) between two 1 cm table nodes: at one node the
    # belt's velocity needs too much of a joint, at the other a joint is past its limit (an island
    # found from the limit edge, models/islands.py _matched_limit_islands)
    sc = Scenario.from_dict(MISSED_STRETCH)
    ref = reference(sc)
    assert ref.admissible(-0.3475) and not ref.admissible(-0.3478)  # the earliest catch: near -0.34762 m
    assert sc.robot_arrival_time(-0.3475) <= sc.object_arrival_time(-0.3475)  # the library's own t_r agrees
    sol = plan(sc)
    assert sol.found and sol.s <= -0.3476 + 1e-4, sol.s  # the planner answers -0.340424


LATE_HOLD = {  # random 901, rule velocity-matched/ruckig, #7, hold 0.2 s (the object late)
    "name": "random-9013-7", "robot": "irb120",
    "q0": [-2.8697932657906438, 0.1873663122286069, 0.5443500930841219, 2.7825268031909274, 1.9289235856477087,
           -6.2731853071795864],
    "t_now": 0.06708389661981734,
    "conveyor": {"origin": [-0.21452116490883447, 0.00959565616408714, -0.034976947775366946],
                 "direction": [-0.1358598696518817, 0.9907280635059116, 0.0], "speed": 0.5452903525823289,
                 "window": [-0.23330687193734556, 0.9176727424207901], "grasp_height": 0.030720844554677607,
                 "grasp_yaw": 1.3251673816511276},
    "object": {"s_detect": -1.0735953866925199, "t_detect": 0.0},
    "swivel": "ccw", "branch": "start", "timing": "ruckig", "catch": "velocity-matched", "grasp_hold": 0.2}


def test_a_hold_from_near_the_exact_edge_of_a_piece_is_caught():
    """random-9013-7: the catches between a piece's exact left edge (0.212222 m) and its first table
    node (0.213194 m) were not offered, though their hold is clear: the jerk between the walked
    path's samples there flagged the whole cell (both samples). It is now narrowed down by halving
    (models/belt_path.py _jerk_stretch): over the limit only within ~20 um of the edge, so the catch is
    0.21225 m, and its hold walked at 1 us steps stays within every limit, the jerk included."""
    from intercept.models.hold import follow_belt, hold_violation

    sc = Scenario.from_dict(LATE_HOLD)
    ref = reference(sc)
    arr = sc.robot_arrival(0.2125)
    assert arr.reachable and arr.time <= sc.object_arrival_time(0.2125)
    assert not hold_violation(sc.robot, sc.conveyor, arr.q, 0.2125, 0.2, j_max=sc.robot.j_max)
    assert ref.admissible(0.2125)
    sol = plan(sc)
    assert sol.found and 0.212222 < sol.s <= 0.2125, sol.s  # the planner answered 0.213194 (the first node)
    assert not hold_violation(sc.robot, sc.conveyor, sol.q, sol.s, 0.2, j_max=sc.robot.j_max)
    dt = 1e-6
    Q, QD, QDD = follow_belt(sc.robot, sc.conveyor, sol.q, sol.s, np.arange(2001) * dt)
    assert Q is not None
    assert np.max(np.abs(np.diff(QDD, axis=0)) / dt / sc.robot.j_max) <= 1.0
    assert np.max(np.abs(QDD) / sc.robot.a_max) <= 1.0 and np.max(np.abs(QD) / sc.robot.v_max) <= 1.0


LABEL_SWITCH_HOLDS = {  # found by a larger run of the hold check above (seeds 2300-2324, 200 scenarios)
    "random-2305-5": ({"name": "random-2305-5", "robot": "irb120",
                       "q0": [-2.7411681378581028, -0.799528406388837, 0.033408801204733996, -1.244253266936317,
                              1.3831279936510303, -3.3301344332587055],
                       "t_now": 0.06909700819588577,
                       "conveyor": {"origin": [-0.0370924347290137, 0.16232925148838057, 0.03380288537904194],
                                    "direction": [0.9862969531034532, 0.16497975723962227, 0.0],
                                    "speed": 0.8258741152376758, "window": [-0.03326818563701661, 0.6392185339175313],
                                    "grasp_height": 0.084580355469674, "grasp_yaw": 1.265998453287478},
                       "object": {"s_detect": -2.22985137764933, "t_detect": 0.0},
                       "swivel": "ccw", "branch": "any", "timing": "trapezoid", "catch": "velocity-matched",
                       "grasp_hold": 0.2}, 0.1433, 0.2139),
    "random-2302-7": ({"name": "random-2302-7", "robot": "irb120",
                       "q0": [-2.3134900525061206, 1.6179916546145021, -0.28715110241944264, -1.0165225621720415,
                              -1.8171185618352648, 4.062817914386491],
                       "t_now": 0.48584286313358965,
                       "conveyor": {"origin": [0.2536502527085043, 0.03104001124771159, -0.16823209764972064],
                                    "direction": [-0.5151781458409386, 0.8570831220178663, 0.0],
                                    "speed": 0.3105587469486027, "window": [-0.39654477997748194, -0.027278035955901447],
                                    "grasp_height": 0.14022259579990728, "grasp_yaw": -1.3689488611975558},
                       "object": {"s_detect": -1.0745312967681717, "t_detect": 0.0},
                       "swivel": "any", "branch": "start", "timing": "trapezoid", "catch": "velocity-matched",
                       "grasp_hold": 0.2}, -0.1334, -0.1171),
}


def test_a_catch_just_after_a_branch_switch_keeps_its_hold():
    """random-2302-7: the IK label's solution switches configuration between two table nodes (the
    wrist passing close to a singularity); catches on the far side of the switch, whose hold runs
    away from it, were refused up to the next node (the planner answered -0.1171 m). The hold limits
    now follow each side of the switch up to a few micrometres from it."""
    from intercept.models.hold import hold_violation

    d, x, _ = LABEL_SWITCH_HOLDS["random-2302-7"]
    sc = Scenario.from_dict(d)
    arr = sc.robot_arrival(x)
    assert arr.reachable and arr.time <= sc.object_arrival_time(x)  # the robot is there early
    assert not hold_violation(sc.robot, sc.conveyor, arr.q, x, 0.2)  # and the hold is clear
    assert reference(sc).admissible(x)
    sol = plan(sc)
    assert sol.found and sol.s <= x, sol.s
    assert not hold_violation(sc.robot, sc.conveyor, sol.q, sol.s, 0.2)
    assert reference(sc).admissible(sol.s)


def test_a_hold_across_a_wrist_switch_is_refused():
    """random-2305-5: a hold from before such a switch would follow the path across it, where the
    tracking acceleration of the wrist joints peaks far beyond their limits within micrometres (a
    walk at 0.1 um steps shows it; the reference's and the 4 ms samples step over it, so the
    reference calls s = 0.146 m admissible). The planner refuses such holds and answers the first
    catch after the switch, whose hold is clear."""
    from intercept.models.hold import follow_belt, hold_violation

    d, x, _ = LABEL_SWITCH_HOLDS["random-2305-5"]
    sc = Scenario.from_dict(d)
    sol = plan(sc)
    assert sol.found and not hold_violation(sc.robot, sc.conveyor, sol.q, sol.s, 0.2)
    assert 0.1948 < sol.s < 0.1949, sol.s  # the switch is at 0.19482 m (the planner answered 0.2140 before)
    # the hold from x crosses the switch: walked finely around it, the wrist's acceleration peaks
    v = sc.conveyor.speed
    t_sw = (0.1948203 - x) / v
    tau = np.concatenate([np.linspace(0.0, t_sw - 2e-5, 40), np.linspace(t_sw - 2e-5, t_sw + 2e-5, 4001)[1:]])
    Q, QD, QDD = follow_belt(sc.robot, sc.conveyor, sc.robot_arrival(x).q, x, tau)
    assert Q is not None
    assert np.max(np.abs(QDD) / sc.robot.a_max) > 10.0
    assert not hold_violation(sc.robot, sc.conveyor, sc.robot_arrival(x).q, x, 0.2)  # the 4 ms samples miss it


# ---------------------------------------------------------------------------------- the repro numbers
QUOTED = {  # the numbers tests/data/repro/README.md and the tests quote: (s, catch time, t_r), decimals
    "d1-reach-edge": ((-0.447195, 1.528049, 0.697840), 6),
    "d2-nlp-bounds-near-limit": ((0.058364, 2.194545, None), 6),
    "d3-nlp-joint-limit-edge": ((-0.370212, 0.765960, None), 6),
    "d4-nlp-robot-arrival": ((None, None, 0.503196), 6),
    "d4b-nlp-other-branch-robot-arrival": ((None, None, 1.016707), 6),
    "d5-sub-node-island": ((-0.553188, 1.628435, None), 6),
}


def test_the_repro_numbers_are_the_references():
    """tests/data/repro/expected.json (written by tests/data/make_repro.py with the reference) is
    what the README and the tests quote, and still holds under the reference: each catch is
    admissible, nothing 1e-8 m before it (the edges) or its t_r meets t_o (the crossing)."""
    import json
    from pathlib import Path

    repro = Path(__file__).resolve().parent / "data" / "repro"
    expected = json.loads((repro / "expected.json").read_text())
    assert set(expected) == set(QUOTED)
    for name, (numbers, digits) in QUOTED.items():
        row = expected[name]
        for quoted, key in zip(numbers, ("s", "catch_time", "robot_arrival")):
            if quoted is not None:
                assert round(row[key], digits) == pytest.approx(quoted, abs=0.6 * 10.0 ** -digits), (name, key)
        d = json.loads((repro / f"{name}.json").read_text())
        d["branch"] = row["branch"]
        ref = Reference.from_dict(d, base_dir=repro)
        s = row["s"]
        assert ref.admissible(s), name
        assert ref.time(s) == pytest.approx(row["robot_arrival"], abs=1e-9)
        assert max(ref.time(s), ref.object_time(s)) == pytest.approx(row["catch_time"], abs=1e-9)
        if row["robot_arrival"] < row["catch_time"] - 1e-6:  # waiting: at the window's start or an edge
            w = ref.window()
            assert s == pytest.approx(w[0], abs=1e-12) or not ref.admissible(s - 1e-8), name
        else:  # the crossing t_r = t_o (bisected to 1e-10 m)
            assert not ref.admissible(s - 1e-8), name
    island = expected["d5-sub-node-island"]["island"]
    assert island[0] == pytest.approx(-0.553188, abs=6e-7) and island[1] == pytest.approx(-0.552658, abs=6e-7)


# ---------------------------------------------------------------------------------- the cell's cycles
@pytest.mark.parametrize("catch, hold, timing", [("at-rest", 0.0, "trapezoid"), ("velocity-matched", 0.2, "trapezoid"),
                                                 ("velocity-matched", 0.1, "ruckig")])
def test_stream_cycles_against_the_reference(catch, hold, timing):
    """Each pick of a stream of objects (some off the belt line, turned): the joint target on the
    reference's grasp pose of the object's own line, the approach's minimum time from the place
    (or the start state) to it, the hold's end state (the reference's walk) and the carry's
    minimum time from there to the place at rest (Ruckig called directly), the catch at t_o."""
    from intercept import ConveyedObject
    from intercept.stream import simulate

    sc = Scenario.preset("front-center").replace(catch=catch, grasp_hold=hold, timing=timing)
    objs = [ConveyedObject(-0.6, 0.9 * k, offset=0.03 * (k % 2), yaw=0.2 * (k % 3 - 1)) for k in range(5)]
    res = simulate(sc, objs, policy="fifo")
    d = sc.to_dict()
    picked = 0
    for rec in res.records:
        if rec["status"] != "picked":
            continue
        start = sc.place if rec["approach_from"] == "place" else sc.q0
        ref = Reference.from_dict(dict(d, q0=np.asarray(start).tolist(), object={
            "s_detect": rec["s_detect"], "t_detect": rec["t_detect"], "offset": rec["offset"], "yaw": rec["yaw"]}))
        s, q = rec["s"], np.array(rec["q"])
        assert ref.ik.pose_error(q, ref.pose(s)) < 1e-9
        assert rec["catch_time"] == pytest.approx(ref.object_time(s), abs=1e-9)
        assert rec["approach_time"] == pytest.approx(ref.duration(q), abs=1e-8)
        assert rec["approach_start"] + rec["approach_time"] <= rec["catch_time"] + 1e-9
        end = ref.hold_end(q, s)
        assert end is not None
        q_h, qd_h = end
        assert rec["carry_time"] == pytest.approx(ref.timing.to_rest_from(q_h, qd_h, np.asarray(sc.place)), abs=1e-7)
        picked += 1
    assert picked >= 3
