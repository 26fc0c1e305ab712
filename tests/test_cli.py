"""The command line: real runs in a subprocess; bad input exits 2 with one line on stderr."""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from conftest import preset

from intercept import Scenario

ROOT = Path(__file__).resolve().parent.parent


def run(*args, cwd=None):
    """Run the CLI as an installed user would, from outside the source tree."""
    cwd = cwd or tempfile.gettempdir()
    return subprocess.run([sys.executable, "-m", "intercept.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=120)


def test_solve_default_scenario_json():
    r = run("solve", "--json")
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    assert d["scenario"] == "front-center" and d["status"] == "intercept" and d["mode"] == "optimal"
    sc = preset("front-center")
    assert abs(sc.object_arrival_time(d["s"]) - sc.robot_arrival_time(d["s"])) <= 1e-4


def test_solve_text_and_options():
    r = run("solve", "--scenario", "rear-center", "--method", "bisection", "--timing", "ruckig", "--tol", "1e-3")
    assert r.returncode == 0, r.stderr
    assert "status          intercept" in r.stdout and "method bisection" in r.stdout and "timing ruckig" in r.stdout
    r = run("solve", "--scenario", "too-fast")
    assert r.returncode == 0 and "no_solution" in r.stdout


def test_solve_at_point_reports_tracking_and_waiting():
    d = json.loads(run("solve", "--at", "-0.3", "--json").stdout)
    assert d["mode"] == "tracking" and d["lateness"] > 0
    d = json.loads(run("solve", "--at", "0.3", "--json").stdout)
    assert d["mode"] == "waiting" and d["wait"] > 0


def test_solve_from_example_file():
    r = run("solve", "--scenario", str(ROOT / "examples" / "irb120-belt.json"), "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["status"] == "intercept"


def test_scenarios_lists_every_preset():
    from intercept import preset_names

    r = run("scenarios")
    assert r.returncode == 0
    lines = r.stdout.strip().splitlines()
    assert [line.split()[0] for line in lines] == list(preset_names())


def _bad_file(tmp_path, mutate):
    d = preset("front-center").to_dict()
    mutate(d)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    return str(p)


def _del(path):
    def f(d):
        *head, last = path
        for k in head:
            d = d[k]
        del d[last]
    return f


def _set(path, value):
    def f(d):
        *head, last = path
        for k in head:
            d = d[k]
        d[last] = value
    return f


BAD_FILES = {
    "speed zero": (_set(["conveyor", "speed"], 0), "speed = 0.0"),
    "speed negative": (_set(["conveyor", "speed"], -0.5), "speed = -0.5"),
    "speed nan": (_set(["conveyor", "speed"], float("nan")), "speed = nan"),
    "window inverted": (_set(["conveyor", "window"], [0.4, -0.4]), "empty or inverted"),
    "window empty": (_set(["conveyor", "window"], [0.1, 0.1]), "empty or inverted"),
    "window malformed": (_set(["conveyor", "window"], [0.1]), "conveyor.window"),
    "q0 wrong length": (_set(["q0"], [0.0, 0.0]), "q0 has 2 entries"),
    "q0 out of limits": (_set(["q0"], [0.0, 0.0, 7.0, 0.0, 0.0, 0.0]), "elbow_joint"),
    "unknown robot": (_set(["robot"], "kuka"), "unknown robot 'kuka'"),
    "unknown frame": (_set(["robot"], {"urdf": str(ROOT / "models/robots/ur5.urdf"), "tool_frame": "gripper", "acceleration_limits": 5}), "unknown frame 'gripper'"),
    "missing speed": (_del(["conveyor", "speed"]), "missing key conveyor.speed"),
    "missing object": (_del(["object"]), "missing key object"),
    "missing q0": (_del(["q0"]), "missing key q0"),
    "speed as string": (_set(["conveyor", "speed"], "fast"), "conveyor.speed has the wrong type"),
    "bad swivel": (_set(["swivel"], "left"), "swivel = 'left'"),
    "bad timing": (_set(["timing"], "scurve"), "unknown timing law 'scurve'"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_scenario_files_exit_2_with_one_line(tmp_path, case):
    mutate, message = BAD_FILES[case]
    r = run("solve", "--scenario", _bad_file(tmp_path, mutate))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], r.stderr
    assert "Traceback" not in r.stderr and r.stdout == ""


@pytest.mark.parametrize(
    "args, message",
    [
        (["solve", "--scenario", "nope"], "unknown preset 'nope'"),
        (["solve", "--scenario", "missing.json"], "cannot read scenario file"),
        (["solve", "--tol", "0"], "tol = 0.0"),
        (["solve", "--tol", "-1"], "tol = -1.0"),
        (["solve", "--tol", "nan"], "tol = nan"),
        (["solve", "--tol", "abc"], "--tol"),
        (["solve", "--method", "brent"], "--method"),
        (["solve", "--timing", "fast"], "--timing"),
        (["solve", "--at", "nan"], "s = nan"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(args, message):
    r = run(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], r.stderr


def test_malformed_json_file(tmp_path):
    p = tmp_path / "broken.json"
    p.write_text('{"robot": "ur5", ')
    r = run("solve", "--scenario", str(p))
    assert r.returncode == 2 and "not valid JSON" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_plot_writes_a_png(tmp_path):
    out = tmp_path / "fig.png"
    r = run("plot", "--scenario", "rear-center", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000
    r = run("plot", "-o", str(tmp_path / "missing" / "fig.png"))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "does not exist" in r.stderr


def test_exceptions_survive_pickling():
    """multiprocessing sends a worker's exception back pickled: every library exception must
    come back equal in type and message (a failed unpickle hangs Pool.map)."""
    import pickle

    from intercept import exceptions as E

    samples = [E.InterceptError("x"), E.InvalidInput("bad"), E.InvalidScenario("bad"), E.ScenarioFileError("bad"),
               E.UnknownName("preset", "nope", ["a", "b"]), E.ConfigurationOutOfLimits("j1", 7.0, -6.0, 6.0),
               E.SolverNotFound("s"), E.MissingDependency("m"), E.IKModelMismatch("arm", "6R", 1e-3, 1e-9)]
    for exc in samples:
        back = pickle.loads(pickle.dumps(exc))
        assert type(back) is type(exc) and str(back) == str(exc)


def test_no_command_is_one_line_and_exit_2():
    r = run()
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "no command" in r.stderr


def test_ctrl_c_is_exit_130_with_one_line(tmp_path):
    """SIGINT while planning: no traceback, one line, exit 130 (the NLP's own swallowing of
    Ctrl-C inside CasADi is a separate issue)."""
    import signal

    script = tmp_path / "slow.py"
    script.write_text(
        "import sys, time\n"
        "import intercept.cli as cli\n"
        "def slow(args):\n"
        "    print('ready', flush=True)\n"
        "    time.sleep(30)\n"
        "    return 0\n"
        "cli._cmd_scenarios = slow\n"
        "sys.exit(cli.main(['scenarios']))\n"
    )
    p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 130 and err.strip() == "intercept: interrupted"


def test_broken_pipe_is_quiet():
    p = subprocess.Popen([sys.executable, "-m", "intercept.cli", "scenarios"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()  # the reader goes away before the output is written
    _, err = p.communicate(timeout=60)
    assert b"Traceback" not in err


def test_python_dash_m_and_version():
    from intercept import __version__

    r = subprocess.run([sys.executable, "-m", "intercept", "--version"], capture_output=True, text=True, cwd="/tmp", timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == f"intercept {__version__}"
    r = subprocess.run([sys.executable, "-m", "intercept", "scenarios"], capture_output=True, text=True, cwd="/tmp", timeout=60)
    assert r.returncode == 0 and "front-center" in r.stdout
    r = run("solve", "--help")
    assert "Alg. 4.2" in r.stdout


# ------------------------------------------------------------------ conventions (issue 13)
def test_what_if_overrides_match_an_edited_scenario(tmp_path):
    import json as _json

    d = Scenario.preset("front-center").to_dict()
    d["conveyor"]["speed"] = 1.2
    d["object"] = {"s_detect": -0.5, "t_detect": 0.1}
    d["t_now"] = 0.05
    f = tmp_path / "edited.json"
    f.write_text(_json.dumps(d))
    a = run("solve", "--speed", "1.2", "--detect", "-0.5", "0.1", "--t-now", "0.05", "--json")
    b = run("solve", "--scenario", str(f), "--json")
    assert a.returncode == 0 and b.returncode == 0, (a.stderr, b.stderr)
    ja, jb = _json.loads(a.stdout), _json.loads(b.stdout)
    assert ja["catch_time"] == pytest.approx(jb["catch_time"], abs=1e-12) and ja["s"] == pytest.approx(jb["s"], abs=1e-12)
    for args, msg in [(("solve", "--speed", "0"), "--speed"), (("solve", "--speed", "-1e-3"), "--speed"),
                      (("solve", "--detect", "1", "nan"), "t_detect"), (("solve", "--t-now", "inf"), "t_now")]:
        r = run(*args)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and msg in r.stderr, (args, r.stderr)


def test_json_outputs_carry_schema_version_scenario_and_units():
    import json as _json

    for args in (("solve", "--json"), ("solve", "--at", "-0.3", "--json"), ("compare", "--json")):
        r = run(*args)
        assert r.returncode == 0, r.stderr
        d = _json.loads(r.stdout)
        assert d["schema_version"] == 1 and d["scenario"] == "front-center" and d["units"]["catch_time"] == "s", args
    r = run("scenarios", "--json")
    names = [x["name"] for x in _json.loads(r.stdout)["scenarios"]]
    assert r.returncode == 0 and "front-center" in names and "too-fast" in names


def test_scenarios_dump_is_a_template_that_loads_back(tmp_path):
    r = run("scenarios", "--dump", "rear-center")
    assert r.returncode == 0
    f = tmp_path / "mine.json"
    f.write_text(r.stdout)
    a, b = run("solve", "--scenario", str(f), "--json"), run("solve", "--scenario", "rear-center", "--json")
    import json as _json

    ja, jb = _json.loads(a.stdout), _json.loads(b.stdout)
    assert ja["catch_time"] == jb["catch_time"] and ja["q"] == jb["q"]
    bad = run("scenarios", "--dump", "nope")
    assert bad.returncode == 2 and "unknown preset 'nope'" in bad.stderr


def test_replace_takes_object_as_the_json_key_is_named():
    from intercept.exceptions import InvalidInput
    from intercept.models import ConveyedObject

    sc = Scenario.preset("front-center")
    o = ConveyedObject(-0.5, 0.0)
    assert sc.replace(object=o).obj == o == sc.replace(obj=o).obj
    with pytest.raises(InvalidInput, match="not both"):
        sc.replace(obj=o, object=o)
    with pytest.raises(InvalidInput, match="fields: robot, conveyor, obj"):
        sc.replace(objekt=o)


def test_the_readme_lists_every_flag_of_the_cli():
    from pathlib import Path

    from intercept.cli import build_parser

    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    section = readme[readme.index("## Command line"):readme.index("## Methods")]
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    missing = []
    for name, p in sub.choices.items():
        assert f"intercept {name}" in section, name
        for action in p._actions:
            for flag in action.option_strings:
                if flag in ("-h", "--help"):
                    continue
                if flag not in section:
                    missing.append(f"{name} {flag}")
    assert not missing, missing


def test_compare_methods_selection_and_at_with_method():
    import json as _json

    r = run("compare", "--methods", "improved,endpoint/fatrop", "--json")
    assert r.returncode == 0, r.stderr
    methods = [row["method"] for row in _json.loads(r.stdout)["rows"]]
    assert methods[0] == "newton" and "improved" in methods and len(methods) == 3  # the reference first
    bad = run("compare", "--methods", "brent")
    assert bad.returncode == 2 and "unknown method 'brent'" in bad.stderr and "known:" in bad.stderr
    at = run("solve", "--at", "0.1", "--method", "improved")
    assert at.returncode == 2 and "--at" in at.stderr and len(at.stderr.strip().splitlines()) == 1
