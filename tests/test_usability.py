"""What a new user trips over (issue 21): pickling, gripper joints, units, the API's gaps.

References are computed without the code under test: Pinocchio's FK on a model built here from
the URDF, the scenario's own numbers, answers planned in this process."""

from __future__ import annotations

import json
import math
import pickle
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from intercept import InvalidInput, Scenario, plan
from intercept.exceptions import InvalidScenario

ROOT = Path(__file__).resolve().parent.parent
USER = Path(__file__).resolve().parent / "data" / "repro" / "user-robots"  # a copy of shared/repro/user-robots
PANDA = USER / "urdf" / "panda.urdf"


def _answer(sol) -> tuple:
    return (sol.status, sol.mode, sol.s, sol.catch_time, None if sol.q is None else tuple(sol.q), sol.swivel,
            sol.branch, sol.evaluations)


# ------------------------------------------------------------------ item 2: pickling
@pytest.mark.parametrize("name", ["front-center", "rear-center-any-branch"])
def test_scenarios_pickle_and_plan_the_same(name):
    sc = Scenario.preset(name)
    ref = plan(sc)  # the arrival table is built: the copy must not need (or carry) it
    again = pickle.loads(pickle.dumps(sc))
    assert again.robot is not sc.robot and again.robot.nq == sc.robot.nq
    assert not again.q0.flags.writeable and not again.conveyor.origin.flags.writeable
    assert _answer(plan(again)) == _answer(ref)
    np.testing.assert_array_equal(again.robot.fk(ref.q).translation, sc.robot.fk(ref.q).translation)


def test_a_urdf_robot_pickles_with_its_limits():
    from intercept import Robot

    r = Robot.from_urdf(PANDA, "panda_hand_tcp", a_max=[15, 7.5, 10, 12.5, 15, 20, 20], j_max=math.inf)
    again = pickle.loads(pickle.dumps(r))
    for k in ("a_max", "v_max", "q_lower", "q_upper", "j_max"):
        np.testing.assert_array_equal(getattr(again, k), getattr(r, k))
    assert again.joint_names == r.joint_names and again.held_joints == r.held_joints
    assert again.urdf_path == r.urdf_path and again.to_spec() == r.to_spec()


def test_a_spawn_process_pool_plans_the_same_answer():
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    sc = Scenario.preset("front-center")
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as ex:
        sol = ex.submit(plan, sc).result(timeout=120)  # the scenario and the answer cross the process boundary
    assert _answer(sol) == _answer(plan(sc))


# ------------------------------------------------------------------ item 4: gripper joints
def _panda_dict(n: int) -> dict:
    d = json.loads((USER / "scenarios" / "panda.json").read_text())
    d["robot"]["urdf"] = str(PANDA)
    for key in ("acceleration_limits", "jerk_limits"):
        d["robot"][key] = d["robot"][key][:n]
    d["q0"] = d["q0"][:n]
    return d


def test_gripper_joints_are_held_and_need_no_values():
    sc = Scenario.from_dict(_panda_dict(7))  # 7 arm joints; the 2 finger joints do not move panda_hand_tcp
    r = sc.robot
    assert r.nq == 7 and r.held_joints == ("panda_finger_joint1", "panda_finger_joint2")
    assert r.joint_names == tuple(f"panda_joint{k}" for k in range(1, 8))
    sol = plan(sc)
    assert sol.found and sol.q.size == 7
    # Pinocchio's FK of the answer on the full URDF model (fingers anywhere): the tool on the belt point
    full = pin.buildModelFromUrdf(str(PANDA))
    data = full.createData()
    fid = full.getFrameId("panda_hand_tcp")
    c = sc.conveyor
    belt_point = np.asarray(c.origin) + sol.s * np.asarray(c.direction) + np.array([0.0, 0.0, c.grasp_height])
    for fingers in ([0.0, 0.0], [0.04, 0.04]):
        pin.framesForwardKinematics(full, data, np.concatenate([sol.q, fingers]))
        np.testing.assert_allclose(data.oMf[fid].translation, belt_point, atol=1e-9)
        np.testing.assert_allclose(data.oMf[fid].rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-9)  # pointing down
    # a file with a value for every URDF joint (9) reads the same robot and plans the same catch
    nine = Scenario.from_dict(_panda_dict(9))
    assert nine.robot.nq == 7 and _answer(plan(nine)) == _answer(sol)
    np.testing.assert_array_equal(nine.robot.a_max, r.a_max)
    with pytest.raises(InvalidInput, match="q0 has 8 entries, robot 'panda' has 7 joints"):
        Scenario.from_dict(dict(_panda_dict(7), q0=_panda_dict(9)["q0"][:8]))
