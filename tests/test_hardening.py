"""Hardening (issue 12): no traceback, hang or silent loss on any input, signal or load."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from intercept import InvalidInput, Scenario, UnknownName, plan, preset_names, search_window
from intercept.exceptions import InterceptError, InvalidScenario, ScenarioFileError
from intercept.models import Robot
from intercept.models.timing import trapezoid_time

from reference import Reference, RefRobot

REPRO = Path(__file__).resolve().parent / "data" / "repro"
ROOT = Path(__file__).resolve().parent.parent


def cli(*args, cwd=None, timeout=120):
    return subprocess.run([sys.executable, "-m", "intercept.cli", *args], capture_output=True, text=True,
                          cwd=cwd or "/tmp", timeout=timeout)


def one_line_error(r, needle: str):
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr and needle in lines[0], r.stderr


# 1. limit ranges
@pytest.mark.parametrize("name, key", [("ruckig-tiny-velocity", "velocity limits"), ("ruckig-huge-jerk", "jerk limits")])
def test_limits_outside_their_range_are_refused_at_load(name, key):
    with pytest.raises(InvalidInput, match=key):
        Scenario.from_file(REPRO / f"{name}.json")
    one_line_error(cli("solve", "--scenario", str(REPRO / f"{name}.json")), key)


def test_limit_range_bounds():
    r = Robot.preset("ur5")
    for what, kw in (("velocity limits", {"v_max": 5e-4}), ("acceleration limits", {"a_max": 1e7}),
                     ("jerk limits", {"j_max": 1e10})):
        with pytest.raises(InvalidInput, match=what):
            Robot(r.model, r.tool_frame, **{"a_max": 10, **kw})
    Robot(r.model, r.tool_frame, a_max=10, j_max=math.inf)  # infinite jerk: the trapezoid


# 2. one joint
def test_one_joint_urdf_is_a_clear_error():
    with pytest.raises(InvalidScenario, match="has 1 joint"):
        Scenario.from_file(REPRO / "one-joint.json")


# 3. long path components, unwritable outputs
def test_long_path_components_exit_2(tmp_path):
    long = "x" * 300
    one_line_error(cli("solve", "--scenario", f"{long}.json"), "scenario")
    one_line_error(cli("compare", "--scenario", f"{long}.json"), "scenario")
    r = cli("plot", "-o", str(tmp_path / f"{long}.png"))
    assert r.returncode == 2 and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


# 4. surrogate names
def test_a_lone_surrogate_in_the_name_prints_escaped():
    r = cli("solve", "--scenario", str(REPRO / "surrogate-name.json"))
    assert r.returncode == 0 and "\\ud800" in r.stdout and "Traceback" not in r.stderr


# 5. public methods check their arguments
@pytest.mark.parametrize("bad", [None, [], 10**400, "", "0.1", float("nan"), float("inf")])
def test_public_scenario_methods_refuse_bad_arguments(bad):
    sc = Scenario.preset("front-center")
    with pytest.raises(InvalidInput):
        sc.robot_arrival_time(bad)
    with pytest.raises(InvalidInput):
        sc.object_arrival_time(bad)


def test_more_public_arguments():
    sc = Scenario.preset("front-center")
    with pytest.raises(InvalidInput, match="swivel = 'left'"):
        sc.robot_arrival_time(0.0, swivel="left")
    with pytest.raises(InvalidInput, match="needs a Scenario"):
        search_window(None)
    with pytest.raises(InvalidInput, match="NUL"):
        Scenario.from_file("a\0b")
    with pytest.raises(InvalidInput, match="base_dir"):
        Scenario.from_dict(sc.to_dict(), base_dir=5)
    with pytest.raises(UnknownName):
        Robot.preset("../scenarios/index")
    with pytest.raises(InvalidInput):
        sc.robot_arrival_times(["a", "b"])


# 6. non-regular files and sizes
def test_devices_pipes_and_huge_files_are_refused(tmp_path):
    with pytest.raises(ScenarioFileError, match="not a regular file"):
        Scenario.from_file("/dev/zero")
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    with pytest.raises(ScenarioFileError, match="not a regular file"):
        Scenario.from_file(fifo)  # returns at once: a FIFO is never opened
    d = Scenario.preset("irb120-belt" if "irb120-belt" in preset_names() else "front-center").to_dict()
    d["robot"] = {"urdf": str(fifo), "tool_frame": "tool0", "acceleration_limits": 10}
    with pytest.raises(InvalidInput, match="not a regular file"):
        Scenario.from_dict(d)
    big = tmp_path / "big.json"
    big.write_text(" " * 1_000_001 + "{}")
    with pytest.raises(ScenarioFileError, match="more than the 1000000"):
        Scenario.from_file(big)
    one_line_error(cli("solve", "--scenario", "/dev/zero"), "not a regular file")


# 7. exceptions reach the parent of a process pool
def _plan_by_name(name):
    return plan(Scenario.preset(name)).status.value


def test_a_worker_exception_reaches_the_pool_caller():
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(1) as pool:
        r = pool.map_async(_plan_by_name, ["no-such-preset"])
        with pytest.raises(UnknownName, match="no-such-preset"):
            r.get(timeout=120)


def test_a_worker_exception_reaches_a_process_pool_executor():
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as ex:
        fut = ex.submit(_plan_by_name, "no-such-preset")
        with pytest.raises(UnknownName, match="no-such-preset"):
            fut.result(timeout=120)


# 9. to_dict / from_dict round trip
def _round_trip_plans_identically(sc: Scenario, tmp_path=None):
    back = Scenario.from_dict(json.loads(json.dumps(sc.to_dict())))
    a, b = plan(sc), plan(back)
    assert a.status == b.status and a.s == b.s and a.catch_time == b.catch_time
    np.testing.assert_array_equal(back.robot.a_max, sc.robot.a_max)
    np.testing.assert_array_equal(back.robot.q_lower, sc.robot.q_lower)


def test_round_trip_presets_example_and_random():
    for name in preset_names():
        _round_trip_plans_identically(Scenario.preset(name))
    _round_trip_plans_identically(Scenario.from_file(ROOT / "examples" / "irb120-belt.json"))
    rng = np.random.default_rng(12)
    for k in range(6):
        d = Scenario.preset(preset_names()[k % len(preset_names())]).to_dict()
        d["conveyor"]["speed"] = float(rng.uniform(0.2, 1.5))
        d["object"]["s_detect"] = float(rng.uniform(-1.5, -0.3))
        _round_trip_plans_identically(Scenario.from_dict(d))


def test_round_trip_keeps_a_users_limits():
    """An irb120 URDF with 5 rad/s^2 limits: written by name only it came back with the shipped
    limits and a different answer."""
    d = json.loads((ROOT / "examples" / "irb120-belt.json").read_text())
    d["robot"]["acceleration_limits"] = 5
    sc = Scenario.from_dict(d, base_dir=ROOT / "examples")
    spec = sc.to_dict()["robot"]
    assert isinstance(spec, dict) and spec["acceleration_limits"] == [5.0] * 6
    _round_trip_plans_identically(sc)
    r = sc.robot
    lo = r.q_lower.copy()
    lo[0] = -1.0
    narrow = Robot.from_urdf(r.urdf_path, r.tool_frame, a_max=5, q_lower=lo, q_upper=r.q_upper)
    sc2 = Scenario(narrow, sc.conveyor, sc.obj, sc.q0)
    assert sc2.to_dict()["robot"]["position_limits"][0][0] == -1.0
    _round_trip_plans_identically(sc2)
    built = Robot(r.model, r.tool_frame, a_max=5)
    with pytest.raises(InvalidInput, match="built from a pinocchio.Model"):
        Scenario(built, sc.conveyor, sc.obj, sc.q0).to_dict()


# 10. frozen arrays, overflow-free trapezoid
def test_frozen_arrays_and_the_trapezoid_of_a_tiny_acceleration():
    sc = Scenario.preset("front-center")
    for arr in (sc.robot.q_lower, sc.robot.q_upper, sc.robot.v_max, sc.robot.a_max, sc.conveyor.origin,
                sc.conveyor.direction, sc.q0):
        with pytest.raises(ValueError):
            arr[0] = 1.0
    with pytest.raises(InvalidInput, match="a_max = 1e-310 is below 1e-06"):  # issue 21: not a limit, refused
        trapezoid_time(1.0, 1.0, 1e-310)
    assert trapezoid_time(1.0, 1.0, 1e-6) == pytest.approx(2e3)  # the smallest limit taken: a triangle, finite


# 3b. a full disk (or any OSError) in the CLI is one line, exit 2
def test_an_oserror_in_the_cli_is_one_line(monkeypatch, capsys):
    import errno

    import intercept.cli as cli_mod

    def full(args):
        raise OSError(errno.ENOSPC, "No space left on device", "/tmp/out.png")

    monkeypatch.setattr(cli_mod, "_cmd_scenarios", full)
    assert cli_mod.main(["scenarios"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left on device" in err[0] and "/tmp/out.png" in err[0]


# 11. long unknown keys, symlinked scenario files
def test_a_huge_unknown_key_is_not_echoed_whole():
    d = Scenario.preset("front-center").to_dict()
    d["k" * 1_000_000] = 1
    with pytest.raises(ScenarioFileError) as info:
        Scenario.from_dict(d)
    assert len(str(info.value)) < 500


def test_a_symlinked_scenario_resolves_urdf_paths_from_the_links_folder(tmp_path):
    """The rule (README): a relative URDF path is relative to the folder of the scenario file as
    named, a symbolic link's own folder, not its target's."""
    real = tmp_path / "real"
    link_dir = tmp_path / "links"
    real.mkdir()
    link_dir.mkdir()
    d = json.loads((ROOT / "examples" / "irb120-belt.json").read_text())
    d["robot"]["urdf"] = "irb120.urdf"
    (real / "cell.json").write_text(json.dumps(d))
    (link_dir / "irb120.urdf").write_text((ROOT / "models" / "robots" / "irb120.urdf").read_text())
    (link_dir / "cell.json").symlink_to(real / "cell.json")
    sc = Scenario.from_file(link_dir / "cell.json")
    assert sc.robot.urdf_path == (link_dir / "irb120.urdf").resolve()
    with pytest.raises(InvalidInput, match="does not exist"):
        Scenario.from_file(real / "cell.json")  # no URDF next to the target


# The property-based test: every numeric field of a scenario file, and the public functions.
hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-2.0, max_value=2.0),
    st.integers(min_value=-10**30, max_value=10**30),
    st.sampled_from([0, 1e-300, -1e-300, 1e308, -1e308, 5e-324, 1e4, -1e4, 1e9]),
)
FIELDS = [("t_now",), ("conveyor", "speed"), ("conveyor", "grasp_height"), ("conveyor", "grasp_yaw"),
          ("object", "s_detect"), ("object", "t_detect"), ("conveyor", "origin", 0), ("conveyor", "origin", 2),
          ("conveyor", "direction", 0), ("conveyor", "direction", 2), ("conveyor", "window", 0),
          ("conveyor", "window", 1), ("q0", 0), ("q0", 4)]
BASE = {name: Scenario.preset(name).to_dict() for name in ("front-center", "rear-center-any-branch")}


def _set(d, path, value):
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


def _check_solution(sc: Scenario, sol) -> None:
    ref = Reference.of(sc)
    if not sol.found:
        # no catch: none at 7 points of the searched window under the reference's t_r either
        w = ref.window()
        if w is not None and math.isfinite(w[1] - w[0]):
            for x in np.linspace(w[0], w[1], 7).tolist():
                assert not ref.time(x) <= ref.object_time(x), f"admissible at s = {x} under the reference: {sol.message}"
        return
    c = sc.conveyor
    for v in (sol.s, sol.catch_time, sol.robot_arrival, sol.object_arrival):
        assert math.isfinite(v)
    assert c.s_min - 1e-9 <= sol.s <= c.s_max + 1e-9
    assert sol.s >= sc.object_position(sc.t_now) - 1e-9  # ahead of the object
    assert sol.robot_arrival <= sol.object_arrival + 1e-4
    np.testing.assert_allclose(sc.robot.tool_position(sol.q), c.grasp_position(sol.s), atol=1e-6 * max(1.0, abs(sol.s)))
    # under the reference (its grasp pose from the file's numbers, its closed-form trapezoid)
    np.testing.assert_allclose(sc.robot.tool_position(sol.q), ref.pose(sol.s).translation, atol=1e-6 * max(1.0, abs(sol.s)))
    assert ref.t_now + ref.duration(sol.q) == pytest.approx(sol.robot_arrival, abs=1e-8)


_LIMITS = RefRobot.shipped("ur5")  # the URDF's joint limits, read by Pinocchio


def _valid(d: dict) -> bool:
    """Is the scenario dict valid by the documented bounds (the Conveyor and ConveyedObject
    docstrings' ranges, read as the public constants of intercept.models.conveyor): numbers that
    are not booleans, finite, clock times within T_LIMIT, the detection within X_LIMIT, the origin
    and the window within CELL_LIMIT and at least MIN_WINDOW wide, the grasp height within
    HEIGHT_LIMIT, the yaw within GRASP_YAW_LIMIT, the speed in [SPEED_MIN, BELT_SPEED_MAX], a
    horizontal non-zero direction, q0 within the URDF's limits? Written from the bounds, not
    from the code that checks them."""
    from intercept.models import conveyor as K

    def real(v, bound):
        if isinstance(v, bool):
            return False
        try:
            x = float(v)
        except OverflowError:
            return False
        return math.isfinite(x) and abs(x) <= bound

    c, o = d["conveyor"], d["object"]
    if not (real(d["t_now"], K.T_LIMIT) and real(o["t_detect"], K.T_LIMIT) and real(o["s_detect"], K.X_LIMIT)):
        return False
    if not (real(c["grasp_height"], K.HEIGHT_LIMIT) and real(c["grasp_yaw"], K.GRASP_YAW_LIMIT)
            and real(c["speed"], K.BELT_SPEED_MAX) and float(c["speed"]) >= K.SPEED_MIN):
        return False
    if not all(real(x, K.CELL_LIMIT) for x in c["origin"]) or not all(real(x, K.CELL_LIMIT) for x in c["window"]):
        return False
    if not float(c["window"][1]) - float(c["window"][0]) >= K.MIN_WINDOW:
        return False
    if not all(real(x, math.inf) for x in c["direction"]):
        return False
    dvec = np.array([float(x) for x in c["direction"]])
    scale = float(np.max(np.abs(dvec)))
    if scale == 0.0 or abs(dvec[2] / scale) / float(np.linalg.norm(dvec / scale)) > 1e-6:
        return False
    q0 = d["q0"]
    return all(real(x, math.inf) and _LIMITS.lo[j] - 1e-12 <= float(x) <= _LIMITS.hi[j] + 1e-12 for j, x in enumerate(q0))


# 2000 examples in the suite; a release check runs more: INTERCEPT_PROPERTY_EXAMPLES=50000 pytest -k property
EXAMPLES = int(os.environ.get("INTERCEPT_PROPERTY_EXAMPLES", "2000"))


@settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck))
@given(base=st.sampled_from(sorted(BASE)), changes=st.lists(st.tuples(st.sampled_from(FIELDS), NUMBERS), min_size=1, max_size=3),
       s=NUMBERS, method=st.sampled_from(["improved", "bisection"]))
def test_property_scenario_numbers_and_public_functions(base, changes, s, method):
    d = json.loads(json.dumps(BASE[base]))
    for path, value in changes:
        _set(d, path, value)
    if not _valid(d):
        with pytest.raises(InterceptError):  # refused with a typed error naming the value
            Scenario.from_dict(d)
        return
    sc = Scenario.from_dict(d)  # valid by construction: never refused
    sol = plan(sc, method=method)
    _check_solution(sc, sol)
    try:
        t = sc.robot_arrival_time(s)
    except InvalidInput:
        return
    assert t == math.inf or math.isfinite(t)
