"""Bad input: a typed InterceptError naming the value in Python; exit 2 and one line on stderr
in the CLI (never a traceback, never a silent wrong answer)."""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

from conftest import preset
from intercept import InterceptError, Scenario
from intercept.cli import main
from intercept.exceptions import InvalidInput, InvalidScenario, ScenarioFileError, UnknownName
from intercept.models import Conveyor, ConveyedObject, Robot
from intercept.models.timing import RuckigTiming, TrapezoidTiming, trapezoid_reach, trapezoid_time
from intercept.search import bisection, first_crossing, improved_bisection

ROOT = Path(__file__).resolve().parent.parent
UR5_URDF = ROOT / "models" / "robots" / "ur5.urdf"
HUGE = 10**400  # a JSON integer no float holds


# ----------------------------------------------------------------------------- helpers


def cli(capfd, *args) -> tuple[int, str, str]:
    """Run the CLI in this process; (exit code, stdout, stderr) with stderr captured at fd 2."""
    capfd.readouterr()
    try:
        rc = main(list(args))
    except SystemExit as exc:  # argparse's own errors
        rc = exc.code
    out, err = capfd.readouterr()
    return rc, out, err


def assert_cli_error(capfd, args, *fragments) -> str:
    rc, out, err = cli(capfd, *args)
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def scenario_dict(**robot) -> dict:
    d = preset("front-center").to_dict()
    if robot:
        d["robot"] = {"urdf": str(UR5_URDF), "tool_frame": "tool0", "acceleration_limits": 8.0, **robot}
    return d


def write(tmp_path: Path, content, name: str = "s.json") -> str:
    p = tmp_path / name
    if isinstance(content, bytes):
        p.write_bytes(content)
    elif isinstance(content, str):
        p.write_text(content)
    else:
        p.write_text(json.dumps(content))
    return str(p)


def put(d: dict, path: str, value) -> dict:
    """Set ``d[a][b]`` (or a list entry, ``q0.0``) from the dotted ``path``."""
    *head, last = path.split(".")
    for k in head:
        d = d[int(k)] if isinstance(d, list) else d[k]
    if isinstance(d, list):
        d[int(last)] = value
    else:
        d[last] = value
    return d


# ----------------------------------------------------------------------------- 1. files


@pytest.mark.parametrize("where, name", [
    ("t_now", "t_now"),
    ("conveyor.speed", "conveyor.speed"),
    ("conveyor.window.0", "conveyor.window[0]"),
    ("conveyor.origin.1", "conveyor.origin[1]"),
    ("conveyor.grasp_height", "conveyor.grasp_height"),
    ("object.s_detect", "object.s_detect"),
    ("object.t_detect", "object.t_detect"),
    ("q0.2", "q0[2]"),
    ("robot.acceleration_limits", "robot.acceleration_limits"),
])
def test_huge_json_integers_are_named(tmp_path, capfd, where, name):
    d = scenario_dict(acceleration_limits=8.0) if where.startswith("robot") else scenario_dict()
    put(d, where, HUGE)
    line = assert_cli_error(capfd, ["solve", "--scenario", write(tmp_path, d)], name, "401-digit integer")
    assert len(line) < 300


def test_huge_integer_in_start_velocity_is_named(tmp_path):
    d = scenario_dict()
    d["timing"], d["start_velocity"] = "ruckig", [0.0, HUGE, 0.0, 0.0, 0.0, 0.0]
    with pytest.raises(ScenarioFileError, match=r"start_velocity\[1\]"):
        Scenario.from_file(write(tmp_path, d))


def test_non_utf8_and_binary_files(tmp_path, capfd):
    latin1 = write(tmp_path, '{"name": "caf\u00e9"}'.encode("latin-1"), "latin1.json")
    assert_cli_error(capfd, ["solve", "--scenario", latin1], "not UTF-8", "0xe9")
    binary = write(tmp_path, bytes(range(256)) * 4, "bin.json")
    assert_cli_error(capfd, ["solve", "--scenario", binary], "not UTF-8")
    with pytest.raises(ScenarioFileError, match="not UTF-8"):
        Scenario.from_file("/bin/ls")


def test_utf8_bom_is_accepted(tmp_path):
    p = write(tmp_path, b"\xef\xbb\xbf" + json.dumps(scenario_dict()).encode())
    assert Scenario.from_file(p).conveyor.speed == 0.8


def test_deeply_nested_json(tmp_path, capfd):
    p = write(tmp_path, "[" * 200_000 + "]" * 200_000)
    assert_cli_error(capfd, ["solve", "--scenario", p], "nested too deeply")


def test_integer_with_too_many_digits_for_python(tmp_path, capfd):
    p = write(tmp_path, '{"t_now": 1' + "0" * 5000 + "}")
    assert_cli_error(capfd, ["solve", "--scenario", p], "not usable JSON")


def test_start_velocity_strings(tmp_path, capfd):
    d = scenario_dict()
    d["timing"], d["start_velocity"] = "ruckig", ["a"] * 6
    assert_cli_error(capfd, ["solve", "--scenario", write(tmp_path, d)], "start_velocity[0]", "'a'")
    with pytest.raises(InvalidScenario, match="start_velocity"):
        Scenario.from_dict({**scenario_dict(), "start_velocity": "abc"})


@pytest.mark.parametrize("where, value, fragments", [
    ("conveyor.window", [-1e308, 1e308], ["window s_min", "-1e+308", "100 m"]),
    ("conveyor.window", [-0.4, 2e4], ["window s_max", "20000.0"]),
    ("conveyor.origin", [1e5, 0.0, 0.0], ["conveyor origin[0]", "100000.0"]),
    ("conveyor.grasp_height", 1e300, ["grasp_height", "1e+300", "10 m"]),
    ("conveyor.grasp_yaw", 1e300, ["grasp_yaw", "1e+300"]),
    ("conveyor.speed", 2e3, ["conveyor speed", "2000.0", "20 m/s", "belt speeds are in m/s"]),
    ("conveyor.speed", 5e-324, ["conveyor speed = 5e-324"]),
    ("object.s_detect", -1e308, ["s_detect", "-1e+308"]),
    ("object.t_detect", 1e308, ["t_detect", "1e+308", "1e+09 s"]),
    ("t_now", -1e10, ["t_now", "-10000000000.0", "1e+09 s"]),
])
def test_physical_bounds_name_key_and_value(tmp_path, capfd, where, value, fragments):
    d = put_copy(where, value)
    assert_cli_error(capfd, ["solve", "--scenario", write(tmp_path, d)], *fragments)


def put_copy(where: str, value) -> dict:
    d = scenario_dict()
    put(d, where, value)
    return d


def test_huge_direction_is_normalised_robustly():
    base = dict(origin=[-0.45, 0, 0], speed=0.8, s_min=-0.4, s_max=0.4)
    for direction in ([1e308, 1e308, 0], [1e-300, 1e-300, 0.0], [3.0, 3.0, 0.0]):
        c = Conveyor(direction=direction, **base)
        np.testing.assert_allclose(c.direction, [2**-0.5, 2**-0.5, 0.0], rtol=1e-15)
    with pytest.raises(InvalidScenario, match="zero length"):
        Conveyor(direction=[0.0, 0.0, 0.0], **base)


def test_plot_unsupported_format(tmp_path, capfd):
    out = tmp_path / "x.xyz"
    assert_cli_error(capfd, ["plot", "-o", str(out)], "'.xyz'", ".png", ".svg", ".pdf")
    assert not out.exists()


BAD_URDF = """<robot name="nolimit"><link name="l0"/><link name="l1"/><link name="tool0"/>
<joint name="j0" type="revolute"><parent link="l0"/><child link="l1"/><axis xyz="0 0 1"/></joint>
<joint name="tj" type="fixed"><parent link="l1"/><child link="tool0"/></joint></robot>"""


def test_urdf_parse_failure_is_one_line(tmp_path, capfd):
    urdf = tmp_path / "nolimit.urdf"
    urdf.write_text(BAD_URDF)
    d = scenario_dict()
    d["robot"] = {"urdf": "nolimit.urdf", "tool_frame": "tool0", "acceleration_limits": 5.0}
    d["q0"] = [0.0]
    # urdfdom writes to fd 2 itself; capfd sees anything that leaks past the redirection.
    assert_cli_error(capfd, ["solve", "--scenario", write(tmp_path, d)], "cannot parse URDF", "does not specify limits")
    with pytest.raises(InvalidScenario, match="cannot parse URDF") as info:
        Robot.from_urdf(urdf, "tool0", a_max=1.0)
    assert "\n" not in str(info.value)
    assert capfd.readouterr().err == ""


def test_urdf_parse_failure_in_a_subprocess(tmp_path):
    (tmp_path / "nolimit.urdf").write_text(BAD_URDF)
    d = scenario_dict()
    d["robot"] = {"urdf": "nolimit.urdf", "tool_frame": "tool0", "acceleration_limits": 5.0}
    d["q0"] = [0.0]
    r = subprocess.run([sys.executable, "-m", "intercept.cli", "solve", "--scenario", write(tmp_path, d)],
                       capture_output=True, text=True, cwd=tempfile.gettempdir(), timeout=120)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and "cannot parse URDF" in lines[0], r.stderr


def test_a_good_urdf_still_loads_quietly(capfd):
    robot = Robot.from_urdf(UR5_URDF, "tool0", a_max=8.0)
    assert robot.nq == 6 and capfd.readouterr().err == ""


# ----------------------------------------------------------------------------- 2. strict schema


@pytest.mark.parametrize("level, key, allowed", [
    ("", "extra", "start_velocity"),
    ("conveyor", "speeed", "grasp_yaw"),
    ("object", "s_detected", "t_detect"),
    ("robot", "home", "jerk_limits"),
])
def test_unknown_keys_at_every_level(level, key, allowed):
    d = scenario_dict(acceleration_limits=8.0)
    (d[level] if level else d)[key] = 1
    with pytest.raises(ScenarioFileError, match=f"unknown key '{key}'") as info:
        Scenario.from_dict(d)
    assert allowed in str(info.value)


def test_unknown_key_in_cli(tmp_path, capfd):
    d = scenario_dict()
    d["t_nwo"] = 1.0
    assert_cli_error(capfd, ["solve", "--scenario", write(tmp_path, d)], "unknown key 't_nwo'", "t_now")


def test_duplicate_keys_are_refused(tmp_path):
    text = json.dumps(scenario_dict())[:-1] + ', "t_now": 5.0}'
    with pytest.raises(ScenarioFileError, match="'t_now' appears twice"):
        Scenario.from_file(write(tmp_path, text))


@pytest.mark.parametrize("where, value, fragment", [
    ("conveyor.direction", [False, True, False], r"conveyor.direction\[0\] has the wrong type \(bool\)"),
    ("conveyor.origin", [[0.1, 0.0, 0.0]], r"conveyor.origin must be a list of 3 numbers, got 1"),
    ("conveyor.origin", ["x", 0, 0], r"conveyor.origin\[0\] has the wrong type \(str\)"),
    ("conveyor.origin", [0, 0], r"conveyor.origin must be a list of 3 numbers, got 2"),
    ("conveyor.window", [False, True], r"conveyor.window\[0\] has the wrong type \(bool\)"),
    ("conveyor.window", [0.1, 0.2, 0.3], r"conveyor.window must be \[s_min, s_max\]"),
    ("conveyor.speed", True, r"conveyor.speed has the wrong type \(bool\)"),
    ("conveyor.grasp_yaw", "0", r"conveyor.grasp_yaw has the wrong type \(str\)"),
    ("q0", [True, False, True, False, True, False], r"q0\[0\] has the wrong type \(bool\)"),
    ("q0", [[0.1, 0.2, 0.3], [0.1, 0.2, 0.3]], r"q0\[0\] has the wrong type \(list\)"),
    ("q0", ["0.1"] * 6, r"q0\[0\] has the wrong type \(str\)"),
    ("t_now", True, r"t_now has the wrong type \(bool\)"),
    ("object.s_detect", None, r"object.s_detect has the wrong type \(NoneType\)"),
])
def test_vectors_and_numbers_are_strict(where, value, fragment):
    with pytest.raises(ScenarioFileError, match=fragment):
        Scenario.from_dict(put_copy(where, value))


@pytest.mark.parametrize("key, value, fragment", [
    ("acceleration_limits", True, r"robot.acceleration_limits has the wrong type \(bool\)"),
    ("acceleration_limits", [True] * 6, r"robot.acceleration_limits\[0\] has the wrong type \(bool\)"),
    ("acceleration_limits", [[8.0] * 3, [8.0] * 3], r"robot.acceleration_limits\[0\]"),
    ("acceleration_limits", "8", r"robot.acceleration_limits has the wrong type \(str\)"),
    ("jerk_limits", ["a"] * 6, r"robot.jerk_limits\[0\] has the wrong type \(str\)"),
])
def test_robot_object_limits_are_strict(key, value, fragment):
    with pytest.raises(ScenarioFileError, match=fragment):
        Scenario.from_dict(scenario_dict(**{key: value}))


def test_robot_object_still_loads():
    sc = Scenario.from_dict(scenario_dict(acceleration_limits=[8.0] * 6, jerk_limits=80, name="my-ur5"))
    assert sc.robot.name == "my-ur5" and sc.robot.j_max.tolist() == [80.0] * 6


def test_python_api_keeps_numpy_numbers():
    c = Conveyor(origin=np.array([-0.45, 0, 0]), direction=np.array([0, 1, 0]), speed=np.float64(0.8),
                 s_min=np.float32(-0.4), s_max=np.int64(1), grasp_height=np.array(0.1))
    assert c.speed == 0.8 and c.s_max == 1.0 and c.grasp_height == 0.1
    assert ConveyedObject(np.float64(-0.6), np.int32(0)).s_detect == -0.6
    d = scenario_dict()
    d["conveyor"]["speed"] = np.float64(0.5)  # a numpy float is a float
    assert Scenario.from_dict(d).conveyor.speed == 0.5


@pytest.mark.parametrize("kwargs, fragment", [
    (dict(speed=True), "conveyor speed must be a number, got bool"),
    (dict(s_min="-0.4"), "window s_min must be a number, got str"),
    (dict(grasp_height=np.bool_(True)), "grasp_height must be a number"),
    (dict(origin="abc"), "conveyor origin must be 3 numbers"),
    (dict(s_max=HUGE), "window s_max = 100... (401-digit integer) is out of bounds"),
])
def test_conveyor_refuses_booleans_strings_and_huge_integers(kwargs, fragment):
    base = dict(origin=[-0.45, 0, 0], direction=[0, 1, 0], speed=0.8, s_min=-0.4, s_max=0.4)
    base.update(kwargs)
    with pytest.raises(InvalidScenario) as info:
        Conveyor(**base)
    assert fragment in str(info.value)


# ----------------------------------------------------------------------------- 3. Python API


def test_scenario_constructor_checks_its_parts():
    sc = preset("front-center")
    r, c, o, q0 = sc.robot, sc.conveyor, sc.obj, sc.q0
    for bad, name in [((r, None, o, q0), "conveyor"), ((r, {"speed": 1}, o, q0), "conveyor"),
                      ((r, c, None, q0), "obj"), ((r, c, -0.6, q0), "obj")]:
        with pytest.raises(InvalidScenario, match=f"^{name} must be a"):
            Scenario(*bad)
    with pytest.raises(InvalidScenario, match="^conveyor must be a Conveyor"):
        sc.replace(conveyor=None)
    with pytest.raises(InvalidScenario, match="^obj must be a ConveyedObject"):
        sc.replace(obj="x")
    with pytest.raises(InvalidScenario, match="start_velocity must be 6 numbers"):
        Scenario(r, c, o, q0, v0="abc")
    with pytest.raises(InvalidScenario, match="start_velocity must be 6 numbers"):
        Scenario(r, c, o, q0, v0=[HUGE] * 6, timing="ruckig")
    with pytest.raises(InvalidScenario, match=r"t_now = 100\.\.\. \(401-digit integer\)"):
        Scenario(r, c, o, q0, t_now=HUGE)
    with pytest.raises(InvalidScenario, match="t_now must be a number, got bool"):
        Scenario(r, c, o, q0, t_now=True)
    with pytest.raises(InvalidScenario, match="t_now must be a number, got str"):
        Scenario(r, c, o, q0, t_now="1.5")
    with pytest.raises(InvalidScenario, match="swivel = None"):
        Scenario(r, c, o, q0, swivel=None)
    with pytest.raises(UnknownName, match="timing law"):
        Scenario(r, c, o, q0, timing=["ruckig"])
    with pytest.raises(InvalidScenario, match="name must be a str"):
        Scenario(r, c, o, q0, name=None)
    with pytest.raises(InvalidInput, match="q0 must be a list of 6 joint angles"):
        Scenario(r, c, o, [HUGE] * 6)
    assert Scenario(r, c, o, np.asarray(q0), t_now=np.float64(0.5), v0=np.zeros(6)).t_now == 0.5


def test_robot_constructor_checks_its_arguments():
    r = preset("front-center").robot
    m = r.model
    for model in (None, "ur5", r):
        with pytest.raises(InvalidInput, match="model must be a pinocchio.Model"):
            Robot(model, "tool0", a_max=8.0)
    for frame in (None, 5):
        with pytest.raises(InvalidInput, match="tool_frame must be a frame name"):
            Robot(m, frame, a_max=8.0)
    with pytest.raises(InvalidInput, match="q_lower must be a list of 6 joint positions"):
        Robot(m, "tool0", a_max=8.0, q_lower=["a"] * 6)
    with pytest.raises(InvalidInput, match="need finite lower < upper"):
        Robot(m, "tool0", a_max=8.0, q_lower=r.q_upper, q_upper=r.q_lower)
    with pytest.raises(InvalidInput, match="acceleration limits must be a number"):
        Robot(m, "tool0", a_max=True)
    with pytest.raises(InvalidInput, match="acceleration limits must be a number or a list"):
        Robot(m, "tool0", a_max="abc")
    with pytest.raises(InvalidInput, match="velocity limits must be a number or a list"):
        Robot(m, "tool0", a_max=8.0, v_max=[HUGE] * 6)
    assert Robot(m, "tool0", a_max=np.full(6, 8.0), q_lower=np.full(6, -3.0), q_upper=np.full(6, 3.0)).nq == 6


@pytest.mark.parametrize("path", [None, 5, b"/tmp/x.urdf", ["x.urdf"]])
def test_from_urdf_and_from_file_refuse_non_paths(path):
    with pytest.raises(InvalidInput, match="URDF path must be a str or os.PathLike"):
        Robot.from_urdf(path, "tool0", a_max=8.0)
    with pytest.raises(InvalidInput, match="scenario path must be a str or os.PathLike"):
        Scenario.from_file(path)


def test_from_file_on_a_directory_or_missing_file(tmp_path):
    with pytest.raises(ScenarioFileError, match="is a directory"):
        Scenario.from_file(tmp_path)
    with pytest.raises(ScenarioFileError, match="cannot read scenario file"):
        Scenario.from_file(tmp_path / "missing.json")


def test_timing_laws_refuse_non_numbers():
    for cls in (TrapezoidTiming, RuckigTiming):
        with pytest.raises(InvalidInput, match="v_max must be numbers"):
            cls(["a"], ["b"])
        with pytest.raises(InvalidInput, match="v_max holds a number too large"):
            cls([HUGE], [1.0])
        with pytest.raises(InvalidInput, match="j_max must be numbers"):
            cls([1.0, 1.0], [1.0, 1.0], j_max="x")
        law = cls([1.0, 1.0], [1.0, 1.0])
        with pytest.raises(InvalidInput, match="q_from must be numbers"):
            law.duration(["a", "b"], [0.0, 0.0])
        with pytest.raises(InvalidInput, match="q_to must be numbers"):
            law.joint_durations([0.0, 0.0], [[1.0], [1.0, 2.0]])
        with pytest.raises(InvalidInput, match="q_from holds a number too large"):
            law.duration([HUGE, 0.0], [0.0, 0.0])
        with pytest.raises(InvalidInput, match="v_from must be numbers"):
            law.duration([0.0, 0.0], [1.0, 1.0], v_from=["a", "b"])


def test_ruckig_failure_message_is_one_line():
    law = RuckigTiming([1.0, 1.0], [1.0, 1.0])
    with pytest.raises(InterceptError, match="ruckig") as info:
        law.duration([0.0, 0.0], [1.0, 1.0], v_from=[1e10, 0.0])
    assert "\n" not in str(info.value)


def test_trapezoid_functions_refuse_bad_shapes_and_values():
    with pytest.raises(InvalidInput, match=r"shapes do not broadcast together: distance \(3,\), v_max \(2,\)"):
        trapezoid_time([1.0, 2.0, 3.0], [1.0, 2.0], 1.0)
    with pytest.raises(InvalidInput, match="shapes do not broadcast together"):
        trapezoid_reach([1.0, 2.0], 1.0, [1.0, 2.0, 3.0])
    with pytest.raises(InvalidInput, match="distance must be numbers"):
        trapezoid_time("abc", 1.0, 1.0)
    with pytest.raises(InvalidInput, match="distance holds a number too large"):
        trapezoid_time(HUGE, 1.0, 1.0)
    with pytest.raises(InvalidInput, match="a_max holds a number too large"):
        trapezoid_reach(1.0, 1.0, HUGE)
    assert trapezoid_time(np.ones((4, 2)), [1.0, 2.0], 1.0).shape == (4, 2)


@pytest.mark.parametrize("search", [bisection, improved_bisection, first_crossing])
def test_searches_refuse_brackets_whose_width_overflows(search):
    with pytest.raises(InvalidInput, match=r"bracket \[lo, hi\] = \[-1e\+308, 1e\+308\] is too wide"):
        search(lambda x: 1.0, 1.0, 0.0, -1e308, 1e308)
    with pytest.raises(InvalidInput, match="lo = 100... is too large|lo = 1000"):
        search(lambda x: 1.0, 1.0, 0.0, HUGE, HUGE + 1)
    with pytest.raises(InvalidInput, match="overflows a float"):
        search(lambda x: 1.0, 1e308, 0.0, 0.0, 10.0)


def test_belt_speed_denormal_names_the_speed():
    with pytest.raises(InvalidScenario, match=r"conveyor speed = 5e-324 m/s is out of bounds"):
        Conveyor(origin=[0.4, 0, 0], direction=[0, 1, 0], speed=5e-324, s_min=-0.2, s_max=0.3)


def test_object_bounds():
    with pytest.raises(InvalidScenario, match=r"object t_detect = 10000000000.0 s is out of bounds"):
        ConveyedObject(-0.6, 1e10)
    with pytest.raises(InvalidScenario, match="object s_detect must be a number, got bool"):
        ConveyedObject(True)


# ----------------------------------------------------------------------------- 4. CLI


def test_negative_numbers_in_scientific_notation(capfd):
    rc, out, err = cli(capfd, "solve", "--at", "-1e-3", "--json")
    assert rc == 0, err
    assert json.loads(out)["s"] == pytest.approx(-1e-3)
    assert_cli_error(capfd, ["solve", "--tol", "-1e-3"], "tol = -0.001")
    rc, out, err = cli(capfd, "solve", "--at=-2E-1", "--tol", "1e-3")
    assert rc == 0 and "s = -0.2000 m" in out, err


def test_negative_numbers_in_a_real_subprocess():
    r = subprocess.run([sys.executable, "-m", "intercept.cli", "solve", "--at", "-1e-1", "--json"],
                       capture_output=True, text=True, cwd=tempfile.gettempdir(), timeout=120)
    assert r.returncode == 0 and json.loads(r.stdout)["s"] == pytest.approx(-0.1), r.stderr


def test_plot_without_extension_says_what_it_wrote(tmp_path, capfd, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = cli(capfd, "plot", "--scenario", "rear-center", "-o", "noext")
    assert rc == 0, err
    assert out.startswith("wrote noext.png (no extension given") and "saved as PNG" in out
    assert (tmp_path / "noext.png").read_bytes()[:4] == b"\x89PNG" and not (tmp_path / "noext").exists()
    assert_cli_error(capfd, ["plot", "-o", str(tmp_path)], "is a directory")


def test_empty_scenario_name(capfd):
    assert_cli_error(capfd, ["solve", "--scenario", ""], "empty scenario name")
    assert_cli_error(capfd, ["plot", "--scenario", " ", "-o", "x.png"], "empty scenario name")


def test_urdf_path_that_is_a_directory_or_empty(tmp_path, capfd):
    d = scenario_dict()
    d["robot"] = {"urdf": str(tmp_path), "tool_frame": "tool0", "acceleration_limits": 5.0}
    assert_cli_error(capfd, ["solve", "--scenario", write(tmp_path, d)], "is a directory, not a URDF file")
    d["robot"]["urdf"] = ""
    assert_cli_error(capfd, ["solve", "--scenario", write(tmp_path, d)], "empty URDF path")
    with pytest.raises(InvalidInput, match="empty URDF path"):
        Robot.from_urdf("", "tool0", a_max=1.0)
    with pytest.raises(InvalidInput, match="is a directory, not a URDF file"):
        Robot.from_urdf(tmp_path, "tool0", a_max=1.0)


def test_the_example_loads_from_any_folder_through_its_package_urdf(tmp_path):
    import json as _json
    import shutil

    from intercept import Scenario, plan
    from intercept.exceptions import ScenarioFileError

    src = Path(__file__).resolve().parent.parent / "examples" / "irb120-belt.json"
    copy = tmp_path / "cell.json"
    shutil.copy(src, copy)  # far from the checkout's models/robots
    sc = Scenario.from_file(copy)
    assert sc.robot.name == "irb120" and plan(sc).found
    d = _json.loads(src.read_text())
    for bad in ("package://intercept/robots/nope.urdf", "package://intercept/robots/../robots/ur5.urdf"):
        d["robot"]["urdf"] = bad
        with pytest.raises(ScenarioFileError, match="shipped: package://intercept/robots/irb120.urdf"):
            Scenario.from_dict(d)
