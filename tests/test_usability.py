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


# ------------------------------------------------------------------ item 3: units typed wrong
@pytest.mark.parametrize("field, value, unit", [
    ("speed", 800.0, "belt speeds are in m/s (800 mm/s is 0.8 m/s)"),
    ("window", [-400.0, 400.0], "lengths are in m"),
    ("origin", [-450.0, 0.0, 0.0], "lengths are in m"),
    ("grasp_height", 100.0, "lengths are in m"),
    ("grasp_yaw", 90.0, "angles are in rad (90 degrees is 1.5708)"),
])
def test_units_typed_wrong_are_refused_naming_the_unit(field, value, unit):
    d = Scenario.preset("front-center").to_dict()
    d["conveyor"][field] = value
    with pytest.raises(InvalidScenario) as info:
        Scenario.from_dict(d)
    assert unit in str(info.value)
    # the edges of the ranges are accepted: a 20 m/s belt, a window 100 m out, one full turn of yaw
    for field, edge in (("speed", 20.0), ("window", [-100.0, 100.0]), ("grasp_yaw", -2 * math.pi)):
        ok = Scenario.preset("front-center").to_dict()
        ok["conveyor"][field] = edge
        Scenario.from_dict(ok)


def test_cli_speed_in_mm_per_s_exits_2_naming_the_unit(capfd):
    from intercept.cli import main

    assert main(["solve", "--speed", "800"]) == 2  # was: no_solution, exit 0
    out, err = capfd.readouterr()
    assert out == "" and err.count("\n") == 1
    assert err.startswith("intercept: error: --speed 800: conveyor speed = 800.0 m/s") and "m/s (800 mm/s is 0.8 m/s)" in err
    assert main(["compare", "--speed", "800", "--methods", "newton"]) == 2
    assert "belt speeds are in m/s" in capfd.readouterr().err
    assert main(["solve", "--speed", "0.8", "--json"]) == 0  # the same belt in m/s plans


def test_trajectory_dt_in_ms_is_refused():
    sol = plan(Scenario.preset("front-center"))
    with pytest.raises(InvalidInput, match=r"dt is in s \(4 ms is 0.004\)"):
        sol.trajectory(4)


# ------------------------------------------------------------------ item 7: the harness's findings
@pytest.mark.parametrize("bad, match", [("x", "time t must be a number, got str"), (float("nan"), "time t = nan must be finite"),
                                        (None, "got NoneType"), (True, "got bool"), (float("inf"), "must be finite"),
                                        (10**400, "out of bounds")])
def test_object_position_refuses_what_is_not_a_time(bad, match):
    sc = Scenario.preset("front-center")
    with pytest.raises(InvalidInput, match=match):
        sc.object_position(bad)
    c1, c2 = sc.object_line  # a time gives the object's belt coordinate, by t_o's own line
    for t in (0.25, 1, np.float64(0.7)):
        assert sc.object_position(t) == pytest.approx((float(t) - c2) / c1, abs=1e-12)


@pytest.mark.parametrize("window", [(0.0, 5e-324), (0.0, 1e-310), (0.1, 0.1 + 1e-9)])
def test_a_window_narrower_than_a_micrometre_is_a_typed_error(window):
    d = Scenario.preset("front-center").to_dict()
    d["conveyor"]["window"] = list(window)
    with pytest.raises(InvalidScenario, match="tracking window .* wide: give at least 1e-06 m"):
        Scenario.from_dict(d)  # was: ZeroDivisionError in the table's dip cells
    d["conveyor"]["window"] = [0.1, 0.1 + 2e-6]
    sol = plan(Scenario.from_dict(d))  # two micrometres: planned (no catch there: the object is late)
    assert sol.status.value in ("intercept", "no_solution")
