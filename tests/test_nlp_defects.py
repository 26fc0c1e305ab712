"""The NLP back end's seven defects of issue 9, each against an independent reference, and the
NLP built once per robot.

References: the search's catch (its own tests check it against dense scans), Pinocchio's FK,
the closed-form trapezoid time, the joint limits. Scenario files: ``tests/data/repro/`` (copies
of the reproductions the issue names).
"""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from intercept import Scenario, plan
from intercept.exceptions import InvalidInput
from intercept.models import ConveyedObject, Robot
from intercept.models.timing import trapezoid_time
from intercept.optim import available_solvers, solve_rendezvous

pytest.importorskip("casadi")

REPRO = Path(__file__).resolve().parent / "data" / "repro"
SOLVERS = [s for s in ("ipopt", "fatrop") if s in available_solvers()]


def _own_check(sc: Scenario, T: float, s: float, q: np.ndarray) -> float:
    """Independent check of a catch (T, s, q): FK on the grasp pose, limits; returns the
    closed-form synchronised trapezoid arrival time."""
    M, G = sc.robot.fk(q), sc.conveyor.grasp_pose(s)
    assert np.linalg.norm(M.translation - G.translation) < 1e-6
    assert np.linalg.norm(M.rotation - G.rotation) < 1e-6
    assert np.all(q >= sc.robot.q_lower - 1e-12) and np.all(q <= sc.robot.q_upper + 1e-12)
    assert abs(sc.object_arrival_time(s) - T) < 1e-9
    d = np.abs(np.asarray(q) - sc.q0)
    return sc.t_now + float(np.max(trapezoid_time(d, sc.robot.v_max, sc.robot.a_max)))


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("warm_start", ["search", "cold"])
def test_d1_target_more_than_pi_away_near_a_limit(solver, warm_start):
    # wrist 3 starts at 6.2 rad (limit 2 pi): on the start branch the only target within the
    # limits is 6.07 rad away; the catch is at s = 0.058364 m, t = 2.194545 s (tests/data/make_repro.py;
    # the search within its tol band: |t_o - t_r| <= 1e-4 s is ~1e-5 m here)
    sc = Scenario.from_file(REPRO / "d2-nlp-bounds-near-limit.json").replace(branch="start")
    ref = plan(sc)
    assert ref.found and abs(ref.s - 0.0583635) < 1e-5 and abs(ref.catch_time - 2.1945451) < 1e-5
    sol = plan(sc, method="casadi", solver=solver, warm_start=warm_start)
    assert sol.found, sol.message
    assert abs(sol.catch_time - ref.catch_time) < 1e-3
    assert abs(sol.q[5] - sc.q0[5]) > np.pi  # the move the old |q_f - q0| <= pi bound forbade
    assert sol.robot_arrival == pytest.approx(_own_check(sc, sol.catch_time, sol.s, np.array(sol.q)), abs=1e-9)


@pytest.mark.parametrize("solver", SOLVERS + ["sqp-osqp"])
def test_d2_catch_on_a_joint_limit_edge(solver):
    # waiting catch at s = -0.370212, t = 0.765960 with wrist 3 on its limit 2 pi (make_repro.py)
    sc = Scenario.from_file(REPRO / "d3-nlp-joint-limit-edge.json")
    sol = plan(sc, method="casadi", solver=solver)
    assert sol.found, sol.message
    assert abs(sol.s + 0.3702119) < 1e-5 and abs(sol.catch_time - 0.7659604) < 1e-5
    assert sol.mode.value == "waiting"
    assert sol.q[5] == pytest.approx(2 * np.pi, abs=1e-6) and sol.q[5] <= sc.robot.q_upper[5]
    t_r = _own_check(sc, sol.catch_time, sol.s, np.array(sol.q))
    assert sol.robot_arrival == pytest.approx(t_r, abs=1e-9) and t_r < sol.catch_time


@pytest.mark.parametrize("name, arrival", [("d4-nlp-robot-arrival", 0.503196), ("d4b-nlp-other-branch-robot-arrival", 1.016707)])
@pytest.mark.parametrize("solver", SOLVERS)
def test_d3_fields_come_from_the_answers_own_q(name, arrival, solver):
    sc = Scenario.from_file(REPRO / f"{name}.json")
    sol = plan(sc, method="casadi", solver=solver)
    assert sol.found, sol.message
    t_r = _own_check(sc, sol.catch_time, sol.s, np.array(sol.q))
    assert sol.robot_arrival == pytest.approx(t_r, abs=1e-9)
    assert sol.robot_arrival == pytest.approx(arrival, abs=2e-6)
    assert sol.mode.value == "waiting"  # 0.28 s (d4) / 0.15 s (d4b) early, not at the window start
    ref = plan(sc)
    assert abs(sol.catch_time - ref.catch_time) < 1e-3


def test_d4_seven_joint_catch_judged_by_its_own_q():
    sc = Scenario.from_file(REPRO / "user-robots" / "scenarios" / "iiwa14.json")
    assert sc.robot.nq == 7
    sol = plan(sc, method="casadi")
    assert sol.found, sol.message
    t_r = _own_check(sc, sol.catch_time, sol.s, np.array(sol.q))
    assert sol.robot_arrival == pytest.approx(t_r, abs=1e-9) and t_r <= sol.catch_time + 1e-9
    # the NLP optimises over the redundancy the search's one numeric configuration does not
    ref = plan(sc)
    assert ref.found and sol.catch_time <= ref.catch_time + 1e-9


def _ur5_with_axis_minus_z(tmp_path: Path) -> Robot:
    import intercept.models.robot as R

    text = (R.ROBOTS_DIR / "ur5.urdf").read_text()
    i = text.index('<joint name="wrist_3_joint"')
    j = text.index('<axis xyz="0 0 1"/>', i)
    text = text[:j] + '<axis xyz="0 0 -1"/>' + text[j + len('<axis xyz="0 0 1"/>'):]
    path = tmp_path / "ur5_axis_minus_z.urdf"
    path.write_text(text)
    return Robot.from_urdf(path, "tool0", a_max=[8, 8, 8, 12, 12, 12])


def test_d5_unaligned_joint_axes(tmp_path):
    from intercept.optim.kinematics import tool_fk

    rob = _ur5_with_axis_minus_z(tmp_path)
    assert "JointModelRevoluteUnaligned" in [rob.model.joints[k].shortname() for k in range(1, rob.model.njoints)]
    fk = tool_fk(rob)
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 6)
        p, R = (np.array(v) for v in fk(q))
        M = rob.fk(q)
        np.testing.assert_allclose(p.ravel(), M.translation, atol=1e-12)
        np.testing.assert_allclose(R, M.rotation, atol=1e-12)
    sc = Scenario.preset("front-center").replace(robot=rob, q0=[-0.245, -1.4192, 2.2033, -2.3548, -1.5708, 0.245])
    ref = plan(sc)
    sol = plan(sc, method="casadi")
    assert ref.found and sol.found, sol.message
    assert abs(sol.catch_time - ref.catch_time) < 1e-3


@pytest.mark.parametrize("name", ["iiwa14", "panda", "xarm7"])
def test_casadi_kinematics_of_seven_joint_arms_match_pinocchio(name):
    from intercept.optim.kinematics import tool_fk

    sc = Scenario.from_file(REPRO / "user-robots" / "scenarios" / f"{name}.json")
    rob = sc.robot
    fk = tool_fk(rob)
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = rng.uniform(rob.q_lower, rob.q_upper)
        p, R = (np.array(v) for v in fk(q))
        M = rob.fk(q)
        np.testing.assert_allclose(p.ravel(), M.translation, atol=1e-12)
        np.testing.assert_allclose(R, M.rotation, atol=1e-12)


_INTERRUPT_SCRIPT = textwrap.dedent("""
    import os, signal, sys, threading
    from intercept import Scenario
    from intercept.optim import solve_rendezvous
    sc = Scenario.preset("rear-center")
    threading.Timer(float(sys.argv[1]), lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    try:
        res = solve_rendezvous(sc, formulation="trajectory", solver="sqp-osqp", warm_start="cold", N=200)
    except KeyboardInterrupt:
        sys.stderr.write("KeyboardInterrupt raised\\n")
        sys.exit(7)
    print("RETURNED", res.status.value, res.return_status)
""")


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_d6_ctrl_c_inside_an_osqp_solve_raises_and_prints_nothing_on_stdout():
    # OSQP's own SIGINT listener swallows the signal ("Solver interrupted") and sqpmethod goes
    # on to report success on a wrong iterate: the guard must raise KeyboardInterrupt instead.
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _INTERRUPT_SCRIPT, "1.5"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 7, (out.stdout[-500:], out.stderr[-2000:])
    assert out.stdout == ""
    assert "KeyboardInterrupt raised" in out.stderr
    assert time.perf_counter() - t0 < 9  # stopped, not run to the end (~11 s)


def _has_loaded(maps: Path, name: str) -> bool:
    """Whether the process of this /proc maps file has a shared library with ``name`` mapped."""
    try:
        return name in maps.read_text()
    except OSError:
        return False


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_d6_ctrl_c_in_the_cli_exits_130_without_an_answer():
    exe = Path(sys.executable).with_name("intercept")
    cmd = [str(exe) if exe.exists() else sys.executable, *([] if exe.exists() else ["-m", "intercept"]),
           "solve", "--scenario", "rear-center", "--method", "casadi", "--formulation", "trajectory",
           "--solver", "sqp-osqp", "-N", "200", "--json"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # not during the interpreter's imports (a Ctrl-C there is Python's own KeyboardInterrupt,
    # before the command runs): wait until the command has loaded CasADi (imported when the
    # solve starts), then give it a second to be inside the solve
    maps = Path(f"/proc/{p.pid}/maps")
    if maps.exists():
        deadline = time.perf_counter() + 60
        while p.poll() is None and time.perf_counter() < deadline and not _has_loaded(maps, "casadi"):
            time.sleep(0.05)
        time.sleep(1.0)
    else:
        time.sleep(3.0)
    assert p.poll() is None, "the run ended before the Ctrl-C: nothing tested"
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err[-2000:]
    assert out == ""
    assert err.strip().splitlines() == ["intercept: interrupted"]  # no solver output after a Ctrl-C


def test_d7_N_is_bounded():
    sc = Scenario.preset("front-center")
    for N in (401, 3000, 10**9):
        with pytest.raises(InvalidInput, match=r"N = .* from 2 to 400"):
            solve_rendezvous(sc, formulation="trajectory", N=N)
        with pytest.raises(InvalidInput, match=r"N = "):
            plan(sc, method="casadi", formulation="trajectory", N=N)


def test_d7_cli_N_out_of_range_is_one_line_exit_2():
    exe = Path(sys.executable).with_name("intercept")
    cmd = [str(exe) if exe.exists() else sys.executable, *([] if exe.exists() else ["-m", "intercept"]),
           "solve", "--scenario", "front-center", "--method", "casadi", "--formulation", "trajectory", "-N", "3000"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and out.stdout == ""
    assert len(out.stderr.strip().splitlines()) == 1 and "3000" in out.stderr


# ------------------------------------------------------------------ built once per robot
@pytest.mark.parametrize("formulation", ["endpoint", "trajectory"])
def test_the_nlp_is_built_once_and_reused_across_objects_and_reloads(formulation):
    from intercept.optim import cache

    cache.clear()
    sc = Scenario.preset("front-center")
    first = solve_rendezvous(sc, formulation=formulation)
    assert first.success and first.details["built"] and first.details["build_time_s"] > 0
    for ds in (0.02, -0.03):
        nxt = sc.replace(obj=ConveyedObject(sc.obj.s_detect + ds, sc.obj.t_detect))
        res = solve_rendezvous(nxt, formulation=formulation)
        assert res.success and not res.details["built"]
        ref = plan(nxt)
        # the endpoint NLP is exact: within the search's tol (1e-4 s on |t_o - t_r|); the
        # trajectory NLP's piecewise-constant accelerations: within 1 % of the motion (intercept.verify)
        bound = 1e-4 if formulation == "endpoint" else 0.01 * (ref.catch_time - nxt.t_now)
        assert abs(res.catch_time - ref.catch_time) < bound
    again = solve_rendezvous(Scenario.preset("rear-center"), formulation=formulation)  # same robot, reloaded
    assert again.success and not again.details["built"]
    other = solve_rendezvous(Scenario.from_file(REPRO.parent.parent.parent / "examples" / "irb120-belt.json"), formulation=formulation)
    assert other.details["built"]  # another robot builds its own
    assert len(cache._cache) <= cache.MAX_BUILT


def test_a_built_nlp_is_shared_by_threads():
    from concurrent.futures import ThreadPoolExecutor

    sc = Scenario.preset("front-center")
    objs = [ConveyedObject(sc.obj.s_detect + 0.01 * k, sc.obj.t_detect) for k in range(8)]
    seq = [solve_rendezvous(sc.replace(obj=o)).catch_time for o in objs]
    with ThreadPoolExecutor(4) as ex:
        par = list(ex.map(lambda o: solve_rendezvous(sc.replace(obj=o)).catch_time, objs))
    assert par == seq


def test_solver_output_never_reaches_stdout(capfd):
    # an infeasible sqp-osqp trajectory solve makes OSQP and sqpmethod print
    res = solve_rendezvous(Scenario.preset("too-fast"), formulation="trajectory", solver="sqp-osqp", N=10)
    assert not res.success
    out, _ = capfd.readouterr()
    assert out == ""


# ------------------------------------------------------------------ agreement on random scenarios
def _random_cases(count: int):
    from intercept import InterceptError
    from intercept.models.random_scenarios import random_scenarios

    out = []
    for d in random_scenarios(2, count):
        try:
            sc = Scenario.from_dict(d)
        except InterceptError:  # a start state that cannot stop within the limits
            continue
        out.append(sc)
    return out


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("warm_start", ["search", "cold"])
def test_endpoint_nlp_agrees_with_the_search_on_seeded_random_scenarios(solver, warm_start):
    # both robots, belts all around them, start poses at their limits, every swivel and branch
    # rule (benchmarks/bench_optim.py runs 1,000 of them); agreement = catch times within 1e-3 s
    # or neither finds a catch, and every NLP catch is valid by its own q
    from intercept.verify import disagreement

    cases = _random_cases(60)
    found = 0
    for sc in cases:
        ref = plan(sc)
        sol = plan(sc.replace(), method="casadi", solver=solver, warm_start=warm_start)
        assert disagreement(ref, sol) == "", sc.name
        if sol.found:
            found += 1
            t_r = _own_check(sc, sol.catch_time, sol.s, np.array(sol.q))
            assert sol.robot_arrival == pytest.approx(t_r, abs=1e-9) and t_r <= sol.catch_time + 1e-6
            assert sol.mode.value == ("waiting" if t_r < sol.catch_time - 1e-4 else "optimal")
    assert found >= 15  # the set has catches, not only empty windows
