"""Robots, belt, grasp pose, IK and swivel choice, checked against Pinocchio's FK."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from intercept import Scenario
from intercept.exceptions import ConfigurationOutOfLimits, InvalidInput, InvalidScenario, UnknownName
from intercept.models import Conveyor, ConveyedObject, Robot, shipped_robots

from conftest import preset
from reference import reference


def _pin_fk(robot: Robot, q) -> pin.SE3:
    """Independent FK: a fresh model from the same URDF, a fresh Data."""
    model = robot.model.copy() if hasattr(robot.model, "copy") else robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    return data.oMf[model.getFrameId(robot.tool_frame)]


# ---------------------------------------------------------------- robots
def test_shipped_robots():
    assert set(shipped_robots()) >= {"ur5", "irb120"}


def test_ur5_published_zero_pose():
    """At joint zero UR5's flange sits at (-(a2+a3), -(d4+d6), d1-d5) with the published DH."""
    r = Robot.preset("ur5")
    p = r.tool_position(np.zeros(6))
    np.testing.assert_allclose(p, [-0.81725, -0.19145, 0.089159 - 0.09465], atol=1e-12)
    np.testing.assert_allclose(r.v_max, np.full(6, math.pi))
    np.testing.assert_allclose(r.q_upper, np.full(6, 2 * math.pi))


def test_irb120_published_zero_pose_and_spherical_wrist():
    r = Robot.preset("irb120")
    M = r.fk(np.zeros(6))
    np.testing.assert_allclose(M.translation, [0.302 + 0.072, 0.0, 0.29 + 0.27 + 0.07], atol=1e-12)
    np.testing.assert_allclose(M.rotation[:, 2], [1, 0, 0], atol=1e-12)  # tool z out of the flange
    # spherical wrist: axes 4, 5, 6 meet at one point, so the wrist centre does not move with q4..q6
    rng = np.random.default_rng(0)
    q = np.zeros(6)
    for _ in range(20):
        q[3:] = rng.uniform(-1.5, 1.5, 3)
        wc = r.fk(q).translation - 0.072 * r.fk(q).rotation[:, 2]
        np.testing.assert_allclose(wc, [0.302, 0, 0.63], atol=1e-12)
    np.testing.assert_allclose(np.degrees(r.v_max), [250, 250, 250, 320, 320, 420], atol=1e-4)


def test_robot_bad_inputs(tmp_path):
    with pytest.raises(UnknownName, match="unknown robot 'kuka'"):
        Robot.preset("kuka")
    r = Robot.preset("ur5")
    with pytest.raises(UnknownName, match="unknown frame 'flange'"):
        Robot(r.model, "flange", a_max=1.0)
    with pytest.raises(InvalidInput, match=r"acceleration limits\[2\] = -1.0"):
        Robot(r.model, "tool0", a_max=[1, 1, -1, 1, 1, 1])
    with pytest.raises(InvalidInput, match="does not exist"):
        Robot.from_urdf(tmp_path / "nope.urdf", "tool0", a_max=1.0)
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'/>")
    with pytest.raises(InvalidScenario, match="cannot parse URDF"):
        Robot.from_urdf(bad, "a", a_max=1.0)
    with pytest.raises(InvalidInput, match="q0 has 5 entries"):
        r.check_configuration(np.zeros(5), what="q0")
    with pytest.raises(ConfigurationOutOfLimits, match="elbow_joint"):
        r.check_configuration([0, 0, 7.0, 0, 0, 0])


# ---------------------------------------------------------------- belt
def test_grasp_pose_points_down_along_belt():
    conv = Conveyor(origin=[0.4, 0.1, 0.05], direction=[1, 1, 0], speed=0.3, s_min=-0.2, s_max=0.3, grasp_height=0.02)
    M = conv.grasp_pose(0.1)
    d = np.array([1, 1, 0]) / math.sqrt(2)
    np.testing.assert_allclose(M.translation, [0.4, 0.1, 0.07] + 0.1 * d, atol=1e-15)
    np.testing.assert_allclose(M.rotation[:, 2], [0, 0, -1])
    np.testing.assert_allclose(M.rotation[:, 0], d)
    assert abs(np.linalg.det(M.rotation) - 1) < 1e-12
    assert conv.coordinate_of(conv.point(0.25)) == pytest.approx(0.25)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(speed=0.0), "speed = 0.0"),
        (dict(speed=-1.0), "speed = -1.0"),
        (dict(speed=float("nan")), "speed = nan"),
        (dict(s_min=0.5, s_max=0.5), "empty or inverted"),
        (dict(s_min=0.6, s_max=0.5), "empty or inverted"),
        (dict(direction=[0, 0, 0]), "zero length"),
        (dict(direction=[0, 1, 1]), "not horizontal"),
        (dict(origin=[0, 1]), "origin"),
    ],
)
def test_conveyor_bad_inputs(kwargs, match):
    base = dict(origin=[0.4, 0, 0], direction=[0, 1, 0], speed=0.3, s_min=-0.2, s_max=0.3)
    base.update(kwargs)
    with pytest.raises(InvalidScenario, match=match):
        Conveyor(**base)


def test_object_line_matches_arrival_time():
    obj = ConveyedObject(-0.7, 1.5)
    c1, c2 = obj.line(0.4)
    for s in (-0.5, 0.0, 0.3):
        assert c1 * s + c2 == pytest.approx(obj.arrival_time(s, 0.4))
    assert obj.arrival_time(-0.7, 0.4) == 1.5


# ---------------------------------------------------------------- IK
@pytest.mark.parametrize("name", ["front-center", "front-begin", "rear-center"])
def test_ik_round_trip_random_belt_points(name):
    """FK of every IK solution at random belt points is the grasp pose (Pinocchio FK as reference)."""
    sc = preset(name)
    assert sc.ik.kind == "analytic"
    rng = np.random.default_rng(1)
    counts = []
    for s in rng.uniform(-0.4, 0.4, 150):
        Q, labels = sc.ik.solve(s)
        counts.append(len(Q))
        assert len(set(labels.tolist())) == len(labels), "one solution per branch label"
        target = sc.conveyor.grasp_pose(s)
        for q in Q:
            M = _pin_fk(sc.robot, q)
            np.testing.assert_allclose(M.translation, target.translation, atol=1e-9)
            np.testing.assert_allclose(M.rotation, target.rotation, atol=1e-9)
    assert max(counts) == 8


def test_ik_round_trip_irb120():
    r = Robot.preset("irb120")
    assert r.analytic_ik is not None and r.analytic_ik.check_error < 1e-9
    conv = Conveyor(origin=[0.35, 0, 0.1], direction=[0, 1, 0], speed=0.3, s_min=-0.25, s_max=0.25, grasp_height=0.05)
    sc = Scenario(r, conv, ConveyedObject(-0.5), r.home)
    rng = np.random.default_rng(2)
    for s in rng.uniform(-0.25, 0.25, 100):
        Q, _ = sc.ik.solve(s)
        assert len(Q) >= 1, s
        for q in Q:
            np.testing.assert_allclose(_pin_fk(r, q).translation, conv.grasp_position(s), atol=1e-9)


def test_branch_labels_follow_the_configuration_flags():
    """Labels are the shoulder / elbow / wrist flags: random configurations get the label of
    their own solution, and the 8 solutions of a generic pose carry 8 distinct labels."""
    for name in ("ur5", "irb120"):
        r = Robot.preset(name)
        ik = r.analytic_ik
        rng = np.random.default_rng(7)
        for _ in range(200):
            q = rng.uniform(-math.pi, math.pi, 6)
            M = r.fk(q).homogeneous
            Q, labels = ik.solve(M)
            own = int(ik.labels(q[None], M)[0])
            assert own in ik.start_labels(q, M)
            k = int(np.argmin([np.max(np.abs((qs - q + math.pi) % (2 * math.pi) - math.pi)) for qs in Q]))
            assert labels[k] == own
            assert len(set(labels.tolist())) == len(labels)


def test_scalar_and_vectorised_arrival_agree():
    """robot_arrival_times (one batched call) equals robot_arrival_time point by point."""
    for name in ("front-center", "rear-center", "rear-center-any-branch"):
        sc = preset(name)
        xs = np.linspace(-0.6, 0.6, 243)
        vec = sc.robot_arrival_times(xs)
        one = np.array([sc.robot_arrival_time(x) for x in xs])
        np.testing.assert_array_equal(np.isfinite(vec), np.isfinite(one))
        fin = np.isfinite(one)
        np.testing.assert_array_equal(vec[fin], one[fin])  # the same arithmetic, bit for bit
        assert vec.shape == xs.shape and sc.robot_arrival_times(xs.reshape(3, -1)).shape == (3, 81)


def test_ik_is_deterministic_under_shuffled_queries():
    sc = preset("front-center")
    ss = np.linspace(-0.4, 0.4, 200)
    first = {s: sc.robot_arrival(s).q for s in ss}
    again = Scenario.preset("front-center")
    rng = np.random.default_rng(3)
    for s in rng.permutation(ss):
        np.testing.assert_array_equal(again.robot_arrival(s).q, first[s])


def test_start_branch_keeps_the_start_configuration_flags():
    """branch "start": every target has q0's shoulder / elbow / wrist flags (elbow and wrist
    signs written out for the UR5: sin q3 and sin q5); branch "any" is never slower."""
    for name in ("front-center", "rear-center"):
        sc = preset(name)
        assert sc.branch == "start"
        anyb = sc.replace(branch="any")
        for s in np.linspace(-0.4, 0.4, 41):
            arr = sc.robot_arrival(s)
            assert arr.q is not None and arr.branch == sc.robot_arrival(-0.4).branch
            assert np.sign(math.sin(arr.q[2])) == np.sign(math.sin(sc.q0[2]))  # elbow up/down
            assert np.sign(math.sin(arr.q[4])) == np.sign(math.sin(sc.q0[4]))  # wrist flip
            assert anyb.robot_arrival_time(s) <= arr.time + 1e-12


def test_every_branch_is_the_minimum_over_solutions():
    """t_r with branch "any" is the minimum over every IK solution and 2*pi representative,
    recomputed here by brute force from the reference's own IK solutions (Newton from many seeds,
    tests/reference.py, not the library's closed form) and the trapezoid written out."""
    sc = preset("rear-center-any-branch")
    r = sc.robot
    ref = reference(sc)
    xs = np.linspace(-0.4, 0.4, 17)
    ref.scan(xs)
    for s in xs:
        Q = ref.solutions(float(s))
        assert len(Q) == len(sc.ik.solve(s)[0])
        best = math.inf
        for q in Q:
            reps = [[v + 2 * math.pi * k for k in range(-3, 4) if r.q_lower[j] - 1e-12 <= v + 2 * math.pi * k <= r.q_upper[j] + 1e-12]
                    for j, v in enumerate(q)]
            if any(not c for c in reps):
                continue
            # trapezoid: per joint the nearest representative is the fastest; the base may go either way
            target = [min(c, key=lambda x, j=j: abs(x - sc.q0[j])) for j, c in enumerate(reps)]
            for base in reps[0]:
                t = np.array([base] + target[1:])
                d = np.abs(t - sc.q0)
                tt = np.where(d < r.v_max**2 / r.a_max, 2 * np.sqrt(d / r.a_max), d / r.v_max + r.v_max / r.a_max)
                best = min(best, float(tt.max()))
        got = sc.robot_arrival_time(s)
        # the planner takes the nearest base representative in each direction: never slower than one further away
        assert got == pytest.approx(sc.t_now + best, abs=1e-12)


def test_unreachable_points_give_inf_not_exception():
    sc = preset("front-center")
    far = Conveyor(origin=[-3.0, 0, 0], direction=[0, 1, 0], speed=0.3, s_min=-0.4, s_max=0.4)
    sc_far = Scenario(sc.robot, far, ConveyedObject(-1.0), sc.q0)
    assert sc_far.robot_arrival_time(0.0) == math.inf
    assert sc.robot_arrival_time(5.0) == math.inf  # far beyond the table
    assert not sc.robot_arrival(5.0).reachable


def test_joint_targets_respect_limits_and_swivel_directions():
    sc = preset("rear-center")
    for s in np.linspace(-0.4, 0.4, 21):
        for sw in ("cw", "ccw"):
            arr = sc.robot_arrival(s, sw)
            if not arr.reachable:
                continue
            assert sc.robot.within_limits(arr.q)
            dq0 = arr.q[0] - sc.q0[0]
            assert (dq0 <= 1e-12) if sw == "cw" else (dq0 >= -1e-12)
            assert arr.swivel in (sw, "none")
            # the target is the same pose whatever the direction
            np.testing.assert_allclose(sc.robot.tool_position(arr.q), sc.conveyor.grasp_position(s), atol=1e-9)
        both = [sc.robot_arrival_time(s, sw) for sw in ("cw", "ccw")]
        assert sc.robot_arrival_time(s, "any") == pytest.approx(min(both))


def test_tightened_base_limit_removes_a_direction():
    sc = preset("rear-center")
    r = sc.robot
    lower = r.q_lower.copy()
    lower[0] = sc.q0[0] - 0.1  # the base may not turn cw more than 0.1 rad
    r2 = Robot(r.model, r.tool_frame, a_max=r.a_max, v_max=r.v_max, q_lower=lower, q_upper=r.q_upper, name="ur5-tight")
    sc2 = Scenario(r2, sc.conveyor, sc.obj, sc.q0, branch="start")
    for s in np.linspace(-0.4, 0.4, 9):
        assert sc2.robot_arrival_time(s, "cw") == math.inf
        assert sc2.robot_arrival_time(s, "ccw") == pytest.approx(sc.robot_arrival_time(s, "ccw"))


def test_robot_arrival_time_is_synchronised_trapezoid():
    """t_r = t_now + max_j trapezoid(|dq_j|) with the closed form written out here."""
    sc = preset("front-begin")
    r = sc.robot
    for s in (-0.3, 0.0, 0.35):
        arr = sc.robot_arrival(s)
        d = np.abs(arr.q - sc.q0)
        t = np.where(d < r.v_max**2 / r.a_max, 2 * np.sqrt(d / r.a_max), d / r.v_max + r.v_max / r.a_max)
        assert arr.time == pytest.approx(sc.t_now + t.max(), abs=1e-12)


def test_ruckig_timing_with_jerk_is_slower_and_start_velocity_works():
    sc = preset("front-center")
    rk = sc.replace(timing="ruckig")
    for s in (-0.3, 0.2):
        assert rk.robot_arrival_time(s) > sc.robot_arrival_time(s)
    v0 = np.zeros(6)
    v0[0] = 1.0
    moving = sc.replace(timing="ruckig", v0=v0)
    assert math.isfinite(moving.robot_arrival_time(-0.3))
    with pytest.raises(InvalidScenario, match="needs timing 'ruckig'"):
        sc.replace(v0=v0)
    with pytest.raises(InvalidScenario, match="exceeds the velocity limit"):
        sc.replace(timing="ruckig", v0=np.full(6, 10.0))


def test_scenario_bad_inputs():
    sc = preset("front-center")
    with pytest.raises(InvalidInput, match="q0 has 5 entries"):
        Scenario(sc.robot, sc.conveyor, sc.obj, np.zeros(5))
    with pytest.raises(ConfigurationOutOfLimits):
        Scenario(sc.robot, sc.conveyor, sc.obj, [0, 0, 0, 0, 0, 9.0])
    with pytest.raises(InvalidScenario, match="swivel = 'left'"):
        sc.replace(swivel="left")
    with pytest.raises(UnknownName, match="timing law"):
        sc.replace(timing="s-curve")
    with pytest.raises(UnknownName, match="unknown preset 'nope'"):
        Scenario.preset("nope")


def test_ik_from_a_singular_start_configuration():
    """IRB 120 at joint zero has its wrist stretched (q5 = 0): both wrist flags are the start
    branch's, and the whole belt is reachable on it."""
    r = Robot.preset("irb120")
    conv = Conveyor(origin=[0.45, 0, 0], direction=[0, 1, 0], speed=0.6, s_min=-0.3, s_max=0.3, grasp_height=0.05)
    sc = Scenario(r, conv, ConveyedObject(-0.6), np.zeros(6), branch="start")
    assert len(sc.arrival_model.start_labels) == 2
    for s in np.linspace(-0.3, 0.3, 13):
        arr = sc.robot_arrival(s)
        assert arr.reachable
        np.testing.assert_allclose(_pin_fk(r, arr.q).translation, conv.grasp_position(s), atol=1e-9)
