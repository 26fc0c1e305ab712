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


# ------------------------------------------------------------------ item 10: packaging
def test_every_source_folder_is_a_listed_package():
    """setuptools warns (and would leave out) a folder it can import that `packages` does not list:
    the data folders (robots/, scenarios/, schema/) are packages too."""
    tomllib = pytest.importorskip("tomllib")
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    for name, folder in cfg["package-dir"].items():
        for d in [ROOT / folder, *(ROOT / folder).rglob("*")]:
            if d.is_dir() and d.name != "__pycache__" and any(d.iterdir()):
                dotted = ".".join([name, *d.relative_to(ROOT / folder).parts])
                assert dotted in listed, f"{dotted} ({d}) is not in pyproject.toml packages"
    data = cfg["package-data"]
    assert "*.urdf" in data["intercept.models.robots"] and "*.json" in data["intercept.schema"]


# ------------------------------------------------------------------ item 5: verify's records file
def _verify(capfd, *args):
    from intercept.cli import main

    rc = main(["verify", "--vary", "speed=0.5:1.0", "--count", "2", "--dense", "50", "--quiet", *args])
    out, err = capfd.readouterr()
    return rc, out, err


def test_verify_refuses_to_mix_two_batches_in_one_file(tmp_path, capfd):
    from intercept.verify import read_records

    old = tmp_path / "OLD.jsonl"
    assert _verify(capfd, "--seed", "1", "-o", str(old))[0] == 0
    first = read_records(old)
    assert len(first) == 2
    rc, out, err = _verify(capfd, "--seed", "2", "-o", str(old))  # another batch, no --resume: was appended
    assert rc == 2 and out == "" and err.count("\n") == 1 and "exists (2 records)" in err and "--overwrite" in err
    rc, out, err = _verify(capfd, "--seed", "2", "-o", str(old), "--resume")  # another batch's records: refused
    assert rc == 2 and "holds a record of another batch (index 0" in err
    assert read_records(old) == first and len(old.read_text().splitlines()) == 2  # untouched
    rc, out, err = _verify(capfd, "--seed", "1", "-o", str(old), "--resume")  # the same batch: nothing to do
    assert rc == 0 and "(2 already done)" in out and len(old.read_text().splitlines()) == 2
    rc, out, err = _verify(capfd, "--seed", "2", "-o", str(old), "--overwrite")
    assert rc == 0 and len(old.read_text().splitlines()) == 2
    assert {r["hash"] for r in read_records(old)}.isdisjoint({r["hash"] for r in first})  # only the new batch
    rc, out, err = _verify(capfd, "--seed", "2", "-o", str(old), "--overwrite", "--resume")
    assert rc == 2 and "exclude each other" in err
    rc, out, err = _verify(capfd, "--seed", "2", "--resume")
    assert rc == 2 and "give -o OUT.jsonl too" in err


def test_verify_api_refuses_an_existing_file_too(tmp_path):
    from intercept.verify import variants, verify

    base = Scenario.preset("front-center").to_dict()
    a = list(variants(base, {"speed": (0.5, 1.0)}, 2, 1))
    out = tmp_path / "o.jsonl"
    verify(a, out, dense_points=50)
    with pytest.raises(InvalidInput, match="exists"):
        verify(a, out, dense_points=50)
    b = list(variants(base, {"speed": (0.5, 1.0)}, 3, 1))  # the same batch, grown: resumable
    assert verify(b, out, dense_points=50, resume=True).skipped == 2


# ------------------------------------------------------------------ item 10: the progress line is tqdm's
def test_progress_lines_are_tqdm(capsys):
    from intercept.cli import _compare_rows
    from intercept.verify import variants, verify

    base = Scenario.preset("front-center").to_dict()
    verify(list(variants(base, {}, 2, 0)), None, progress=True, dense_points=50)
    err = capsys.readouterr().err
    assert "2/2" in err and "scenario/s" in err  # tqdm's counter and rate
    rows = _compare_rows(Scenario.preset("front-center"), 1e-4, "newton,improved", progress=True)
    err = capsys.readouterr().err
    assert [r["method"] for r in rows] == ["newton", "improved"] and "improved" in err and "method/s" in err
    verify(list(variants(base, {}, 1, 0)), None, progress=False, dense_points=50)
    assert capsys.readouterr().err == ""


# ------------------------------------------------------------------ item 6: small API and CLI gaps
def test_conveyed_object_and_shipped_urdfs_from_the_top_level():
    from intercept import ConveyedObject, Robot
    from intercept.models import ConveyedObject as Same

    assert ConveyedObject is Same
    sc = Scenario.preset("front-center")
    nxt = sc.replace(obj=ConveyedObject(s_detect=-0.7, t_detect=0.0))
    assert plan(nxt).found
    r = Robot.from_urdf("package://intercept/robots/irb120.urdf", "tool0", a_max=10)
    # the shipped file, wherever the package is installed (the source tree, or site-packages)
    import intercept.models as models_pkg

    shipped = Path(models_pkg.__file__).resolve().parent / "robots" / "irb120.urdf"
    assert r.nq == 6 and Path(r.urdf_path).resolve() == shipped
    assert shipped.read_bytes() == (ROOT / "models" / "robots" / "irb120.urdf").read_bytes()
    with pytest.raises(InvalidInput, match="no shipped URDF 'package://intercept/robots/kuka.urdf'; shipped: .*irb120.urdf"):
        Robot.from_urdf("package://intercept/robots/kuka.urdf", "tool0", a_max=10)


def test_compare_method_is_honoured(capfd):
    from intercept.cli import main

    assert main(["compare", "--method", "improved", "--json"]) == 0
    rows = json.loads(capfd.readouterr().out)["rows"]
    assert [r["method"] for r in rows] == ["newton", "improved"]  # the reference, then the one asked for
    assert main(["compare", "--method", "golden"]) == 2
    assert "unknown method 'golden'" in capfd.readouterr().err


def test_error_lines_cut_long_names(capfd):
    from intercept.cli import main

    name = "x" * 5000
    assert main(["solve", "--scenario", name]) == 2
    out, err = capfd.readouterr()
    assert out == "" and err.count("\n") == 1 and len(err) < 400
    assert "unknown preset" in err and "(5003 characters)" in err and "known: front-begin" in err  # the name cut, not the rest
    with pytest.raises(SystemExit) as info:  # argparse's own error lines too
        main(["solve", "--timing", "y" * 5000])
    assert info.value.code == 2
    err = capfd.readouterr().err
    assert err.count("\n") == 1 and len(err) < 400 and "characters)" in err


def test_plot_defaults_to_solves_method():
    from intercept.cli import build_parser

    args = build_parser().parse_args(["plot", "-o", "x.png"])
    assert args.method == "newton"
    from intercept.plotting import plot_scenario, save_scenario_plot
    import inspect

    for f in (plot_scenario, save_scenario_plot):
        assert inspect.signature(f).parameters["method"].default == "newton"


# ------------------------------------------------------------------ item 7: Ctrl-C in the early phase
_EARLY_CTRL_C = """
import os, signal, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)  # as a `&` job of a non-interactive shell starts
import intercept.planner as planner
from intercept.cli import main

def interrupted_plan(*args, **kwargs):  # a Ctrl-C before any NLP solve's guard, then a long step
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(30)
    print("NOT STOPPED")

planner.plan = interrupted_plan
rc = main(["solve", "--method", "casadi", "--formulation", "trajectory", "--solver", "sqp-osqp"])
print("SIGINT restored:", signal.getsignal(signal.SIGINT) is signal.SIG_IGN, file=sys.stderr)
sys.exit(rc)
"""


@pytest.mark.skipif(not hasattr(__import__("signal"), "SIGKILL"), reason="POSIX signals")
def test_ctrl_c_before_the_solver_stops_the_run():
    import subprocess
    import sys
    import time

    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", _EARLY_CTRL_C], capture_output=True, text=True, timeout=60)
    assert r.returncode == 130 and r.stdout == "", (r.returncode, r.stdout, r.stderr[-500:])
    assert r.stderr.splitlines() == ["intercept: interrupted", "SIGINT restored: True"]
    assert time.perf_counter() - t0 < 20  # stopped in the sleep, not after it


def _sigint_caught(status: Path) -> bool:
    """Whether the process of this /proc status file has a handler for SIGINT (bit 1 of SigCgt)."""
    try:
        for line in status.read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) >> 1 & 1)
    except (OSError, ValueError):
        pass
    return False


@pytest.mark.skipif(not hasattr(__import__("signal"), "SIGKILL"), reason="POSIX signals")
def test_ctrl_c_into_an_sqp_osqp_run_started_with_sigint_ignored():
    import signal
    import subprocess
    import sys
    import time

    exe = Path(sys.executable).with_name("intercept")
    cmd = ([str(exe)] if exe.exists() else [sys.executable, "-m", "intercept"]) + [
        "solve", "--scenario", "rear-center", "--method", "casadi", "--formulation", "trajectory", "--solver", "sqp-osqp"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    # A Ctrl-C while the interpreter starts and imports (before the command's first instruction)
    # cannot be taken: wait until the command has put its SIGINT handler in place (the caught-signal
    # mask in /proc; a fixed 1.5 s sleep was not enough under load, the signal came in the imports),
    # then give it a second to be inside the sqp-osqp solve.
    status = Path(f"/proc/{p.pid}/status")
    if status.exists():
        deadline = time.perf_counter() + 60
        while p.poll() is None and time.perf_counter() < deadline and not _sigint_caught(status):
            time.sleep(0.02)
        assert p.poll() is None and _sigint_caught(status), "the command never took Ctrl-C"
        time.sleep(1.0)
    else:  # no /proc: the old fixed wait
        time.sleep(1.5)
    assert p.poll() is None, "the run ended before the Ctrl-C: nothing tested"
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130 and out == "" and err.strip().splitlines()[-1] == "intercept: interrupted", err[-500:]


@pytest.mark.parametrize("args, name", [((1.0, 1e-310, 1.0), "v_max"), ((1.0, 1.0, 1e-310), "a_max"),
                                        ((1.0, [1.0, 1e-9], 1.0), r"v_max\[1\]")])
def test_limits_that_small_are_not_limits(args, name):
    from intercept.models.timing import trapezoid_time

    with pytest.raises(InvalidInput, match=rf"{name} = .* is below 1e-06 .*not a limit"):
        trapezoid_time(*args)  # was: inf
    assert trapezoid_time(1.0, 1.0, 1.0) == 2.0  # d = v^2/a: cruise reached, T = d/v + v/a
    assert trapezoid_time(1.0, 1e-6, 1.0) == pytest.approx(1e6 + 1e-6, rel=1e-12)  # the smallest limit taken
