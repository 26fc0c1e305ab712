"""The batched tool Jacobians and accelerations (models/kinematics.py) against Pinocchio's
computeFrameJacobian and getFrameClassicalAcceleration."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from intercept import Scenario
from intercept.models import hold
from intercept.models import kinematics as K
from intercept.models.kinematics import BatchKinematics, batch_kinematics

ROOT = Path(__file__).resolve().parent.parent


def _robots():
    return [("ur5", Scenario.preset("front-center").robot),
            ("irb120", Scenario.from_file(ROOT / "examples" / "irb120-belt.json").robot)]


def _pinocchio(model, data, fid, Q):
    return np.array([pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED) for q in Q])


@pytest.mark.parametrize("name, robot", _robots(), ids=[n for n, _ in _robots()])
def test_batched_jacobians_equal_pinocchio(name, robot):
    bk = batch_kinematics(robot)
    assert bk is not None and batch_kinematics(robot) is bk  # built once, kept on the robot
    rng = np.random.default_rng(3)
    Q = np.vstack([rng.uniform(-2 * np.pi, 2 * np.pi, (400, 6)), np.zeros((1, 6)), np.full((1, 6), np.pi / 2)])
    J = bk.jacobians(Q)
    want = _pinocchio(robot.model, robot.data, robot.tool_frame_id, Q)
    assert J.shape == want.shape == (len(Q), 6, 6)
    np.testing.assert_allclose(J, want, rtol=0, atol=1e-12)


def test_a_sample_arm_with_rotated_joint_frames_and_a_tool_offset():
    """Pinocchio's sample manipulator (RX/RY/RZ joints, non-trivial joint placements), the tool
    frame offset and turned on its last joint."""
    model = pin.buildSampleModelManipulator()
    data = model.createData()
    last = model.njoints - 1
    place = pin.SE3(pin.rpy.rpyToMatrix(0.3, -0.2, 0.5), np.array([0.05, -0.02, 0.11]))
    fid = model.addFrame(pin.Frame("tool", last, model.getFrameId(model.names[last]), place, pin.FrameType.OP_FRAME))
    data = model.createData()
    bk = BatchKinematics.of(model, fid)
    assert bk is not None
    Q = np.random.default_rng(4).uniform(-3, 3, (200, model.nq))
    np.testing.assert_allclose(bk.jacobians(Q), _pinocchio(model, data, fid, Q), rtol=0, atol=1e-12)


def _pinocchio_accelerations(model, data, fid, Q, QD):
    out = []
    for q, qd in zip(Q, QD):
        pin.forwardKinematics(model, data, q, qd, np.zeros(model.nv))
        pin.updateFramePlacements(model, data)
        a = pin.getFrameClassicalAcceleration(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        out.append(np.concatenate([a.linear, a.angular]))
    return np.array(out)


@pytest.mark.parametrize("name, robot", _robots(), ids=[n for n, _ in _robots()])
def test_batched_accelerations_equal_pinocchio(name, robot, monkeypatch):
    rng = np.random.default_rng(6)
    Q = np.vstack([rng.uniform(-2 * np.pi, 2 * np.pi, (300, 6)), np.zeros((1, 6))])
    QD = np.vstack([rng.uniform(-3, 3, (300, 6)), np.ones((1, 6))])
    want = _pinocchio_accelerations(robot.model, robot.data, robot.tool_frame_id, Q, QD)
    assert np.abs(want).max() > 1.0
    np.testing.assert_allclose(batch_kinematics(robot).accelerations(Q, QD), want, rtol=0, atol=1e-11)
    np.testing.assert_allclose(K.tool_accelerations(robot, Q, QD), want, rtol=0, atol=1e-11)
    monkeypatch.setattr(K, "MIN_ACCELERATION_BATCH", 10**9)  # Pinocchio's loop
    np.testing.assert_allclose(K.tool_accelerations(robot, Q[:5], QD[:5]), want[:5], rtol=0, atol=1e-12)
    # the one-configuration routine of the holds
    np.testing.assert_allclose(hold.tool_acceleration(robot, Q[3], QD[3]), want[3], rtol=0, atol=1e-12)


def test_sample_arm_accelerations_equal_pinocchio():
    model = pin.buildSampleModelManipulator()
    last = model.njoints - 1
    place = pin.SE3(pin.rpy.rpyToMatrix(-0.4, 0.1, 0.7), np.array([0.03, 0.04, -0.09]))
    fid = model.addFrame(pin.Frame("tool", last, model.getFrameId(model.names[last]), place, pin.FrameType.OP_FRAME))
    data = model.createData()
    rng = np.random.default_rng(7)
    Q, QD = rng.uniform(-3, 3, (200, model.nq)), rng.uniform(-2, 2, (200, model.nq))
    np.testing.assert_allclose(BatchKinematics.of(model, fid).accelerations(Q, QD),
                               _pinocchio_accelerations(model, data, fid, Q, QD), rtol=0, atol=1e-11)


def test_unsupported_models_have_no_batch():
    humanoid = pin.buildSampleModelHumanoid()  # a free-flyer: nq != nv, a tree
    assert BatchKinematics.of(humanoid, humanoid.nframes - 1) is None
    arm = pin.buildSampleModelManipulator()
    mid = arm.addFrame(pin.Frame("mid", 3, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    assert BatchKinematics.of(arm, mid) is None  # a frame on a middle joint: not the whole chain


@pytest.mark.parametrize("name, robot", _robots(), ids=[n for n, _ in _robots()])
def test_target_velocities_are_the_same_batched_and_looped(name, robot, monkeypatch):
    sc = Scenario.preset("front-center") if name == "ur5" else Scenario.from_file(ROOT / "examples" / "irb120-belt.json")
    Q = np.random.default_rng(5).uniform(-3, 3, (300, 6))
    Q[7] = Q[8]  # repeated rows
    batched = hold.target_velocities(robot, sc.conveyor, Q)
    monkeypatch.setattr(K, "MIN_BATCH", 10**9)
    looped = hold.target_velocities(robot, sc.conveyor, Q)
    np.testing.assert_array_equal(batched[1], looped[1])
    ok = batched[1]
    assert ok.sum() > 250
    np.testing.assert_allclose(batched[0][ok], looped[0][ok], rtol=1e-9, atol=1e-12)
