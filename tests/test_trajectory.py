"""Solution.trajectory(): the sampled approach and wait of a catch, against independent
references (closed-form trapezoids, Ruckig called directly, Pinocchio's FK, numerical
integration), and its files."""

from __future__ import annotations

import csv
import json
import math
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from intercept import Scenario, plan
from intercept.exceptions import InvalidInput
from intercept.models.timing import trapezoid_time

REPRO = Path(__file__).resolve().parent / "data" / "repro"


def _closed_form_trapezoid(d, v, a, t):
    """Position of the time-optimal rest-to-rest trapezoid over distance d >= 0 at time t."""
    if d < v * v / a:  # triangle
        T = 2 * math.sqrt(d / a)
        return 0.5 * a * t * t if t <= T / 2 else d - 0.5 * a * (T - t) ** 2
    ta, T = v / a, d / v + v / a
    if t <= ta:
        return 0.5 * a * t * t
    if t <= T - ta:
        return 0.5 * a * ta * ta + v * (t - ta)
    return d - 0.5 * a * (T - t) ** 2


@pytest.mark.parametrize("name", ["front-center", "rear-center", "front-begin", "rear-center-any-branch"])
def test_trapezoid_trajectory_against_closed_forms(name):
    sc = Scenario.preset(name)
    sol = plan(sc)
    tr = sol.trajectory(dt=0.002)
    r = sc.robot
    assert tr.t[0] == sc.t_now and tr.t[-1] == sol.catch_time and np.all(np.diff(tr.t) > 0)
    assert np.all(np.diff(tr.t) <= 0.002 + 1e-12)
    np.testing.assert_allclose(tr.q[0], sc.q0, atol=1e-12)
    np.testing.assert_allclose(tr.q[-1], sol.q, atol=1e-12)
    assert np.all(np.abs(tr.qd) <= r.v_max + 1e-9) and np.all(np.abs(tr.qdd) <= r.a_max + 1e-9)
    d = np.abs(np.asarray(sol.q) - sc.q0)
    T = trapezoid_time(d, r.v_max, r.a_max)
    j = int(np.argmax(T))
    assert tr.arrival == pytest.approx(sc.t_now + T[j], abs=1e-12)  # the slowest joint decides
    for k in range(0, len(tr), 7):  # the slowest joint follows its own time-optimal trapezoid
        ref = sc.q0[j] + math.copysign(_closed_form_trapezoid(d[j], r.v_max[j], r.a_max[j], tr.t[k] - sc.t_now), sol.q[j] - sc.q0[j])
        assert tr.q[k, j] == pytest.approx(ref, abs=1e-9)
    fine = sol.trajectory(dt=1e-4)  # velocities integrate to the travel, accelerations to the velocities
    travel = np.trapezoid(fine.qd, fine.t, axis=0)
    np.testing.assert_allclose(travel, np.asarray(sol.q) - sc.q0, atol=2e-4)
    M = r.fk(tr.q[-1])
    np.testing.assert_allclose(M.translation, sc.conveyor.grasp_position(sol.s), atol=1e-9)
    np.testing.assert_allclose(tr.tool[-1], M.translation, atol=1e-12)


def test_ruckig_trajectory_is_ruckigs_own():
    import ruckig

    sc = Scenario.preset("front-center").replace(timing="ruckig")
    sol = plan(sc)
    tr = sol.trajectory(dt=0.005)
    r = sc.robot
    otg, inp, traj = ruckig.Ruckig(r.nq), ruckig.InputParameter(r.nq), ruckig.Trajectory(r.nq)
    inp.current_position, inp.current_velocity, inp.current_acceleration = list(sc.q0), [0.0] * r.nq, [0.0] * r.nq
    inp.target_position, inp.target_velocity, inp.target_acceleration = list(sol.q), [0.0] * r.nq, [0.0] * r.nq
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(r.v_max), list(r.a_max), list(r.j_max)
    otg.calculate(inp, traj)
    assert tr.arrival == pytest.approx(sc.t_now + traj.duration, abs=1e-12)
    for k in range(len(tr)):
        if tr.phase[k] != "approach":
            continue
        p, v, a = traj.at_time(tr.t[k] - sc.t_now)
        np.testing.assert_allclose(tr.q[k], p, atol=1e-12)
        np.testing.assert_allclose(tr.qd[k], v, atol=1e-12)
        np.testing.assert_allclose(tr.qdd[k], a, atol=1e-12)


def test_a_waiting_catch_holds_the_target_until_the_object_arrives():
    sc = Scenario.from_file(REPRO / "d3-nlp-joint-limit-edge.json")
    sol = plan(sc)
    assert sol.mode.value == "waiting" and sol.robot_arrival < sol.catch_time
    tr = sol.trajectory()
    wait = np.array([p == "wait" for p in tr.phase])
    assert tr.events["arrival"] == sol.robot_arrival and tr.events["catch"] == sol.catch_time
    assert wait.sum() >= 10 and 0.0 <= tr.t[wait][0] - sol.robot_arrival < tr.dt  # the first cycle after it
    np.testing.assert_allclose(tr.q[wait], np.tile(sol.q, (wait.sum(), 1)), atol=1e-12)
    assert np.all(tr.qd[wait] == 0.0) and np.all(tr.qdd[wait] == 0.0)
    ev = sol.trajectory(events=True)  # the arrival instant as an extra sample, where the wait begins
    wait = np.array([p == "wait" for p in ev.phase])
    assert len(ev) == len(tr) + 1 and ev.t[wait][0] == sol.robot_arrival


def test_files_round_trip(tmp_path):
    sol = plan(Scenario.preset("front-center"))
    tr = sol.trajectory()
    with tr.write(tmp_path / "t.csv").open() as f:
        lines = f.read().splitlines()
    comments = [x for x in lines if x.startswith("#")]
    assert lines[:len(comments)] == comments  # the metadata first
    assert f"# event arrival [s]: {sol.robot_arrival!r}" in comments and f"# event catch [s]: {sol.catch_time!r}" in comments
    assert "# dt [s]: 0.004" in comments
    rows = list(csv.reader(lines[len(comments):]))
    header = rows[0]
    assert header[0] == "t [s]" and header[1] == "q_shoulder_pan_joint [rad]" and header[-1] == "phase"
    assert "qdd_wrist_3_joint [rad/s^2]" in header and "tool_z [m]" in header
    data = np.array([[float(x) for x in r[:-1]] for r in rows[1:]])
    np.testing.assert_array_equal(data[:, 0], tr.t)
    np.testing.assert_array_equal(data[:, 1:7], tr.q)
    np.testing.assert_array_equal(np.loadtxt(tmp_path / "t.csv", delimiter=",", skiprows=len(comments) + 1,
                                             usecols=range(len(header) - 1)), data)  # numpy skips the comments
    d = json.loads(tr.write(tmp_path / "t.json").read_text())
    assert d["units"]["qd"] == "rad/s" and len(d["t"]) == len(tr) and d["phase"][0] == "approach"
    assert d["events"] == {"arrival": sol.robot_arrival, "catch": sol.catch_time} and d["t_now"] == 0.0
    with pytest.raises(InvalidInput, match=".csv or .json"):
        tr.write(tmp_path / "t.txt")


def test_bad_dt_and_no_catch_are_clear_errors():
    sol = plan(Scenario.preset("front-center"))
    for dt in (0, -1, float("nan"), float("inf"), "4ms", True):
        with pytest.raises(InvalidInput, match="dt"):
            sol.trajectory(dt)
    with pytest.raises(InvalidInput, match=r"dt = 4.0 s is longer than any controller cycle .* dt is in s \(4 ms is 0.004\)"):
        sol.trajectory(4)  # 4 ms typed as 4
    with pytest.raises(InvalidInput, match="events"):
        sol.trajectory(0.004, events="yes")
    with pytest.raises(InvalidInput, match="samples"):
        sol.trajectory(1e-9)
    none = plan(Scenario.preset("too-fast"))
    with pytest.raises(InvalidInput, match="no catch"):
        none.trajectory()
    again = pickle.loads(pickle.dumps(sol))  # pickled without its scenario (models, locks, caches)
    assert again.to_dict() == sol.to_dict()
    with pytest.raises(InvalidInput, match="no scenario"):
        again.trajectory()


def _cli(*args):
    exe = Path(sys.executable).with_name("intercept")
    return ([str(exe)] if exe.exists() else [sys.executable, "-m", "intercept"]) + list(args)


def test_cli_writes_the_trajectory_and_the_joint_plot(tmp_path):
    out = tmp_path / "t.csv"
    r = subprocess.run(_cli("solve", "--trajectory", str(out), "--dt", "0.01"), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and out.exists() and "samples every 0.01 s" in r.stderr, r.stderr
    bad = subprocess.run(_cli("solve", "--trajectory", str(tmp_path / "t.xyz")), capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and ".csv or .json" in bad.stderr
    none = subprocess.run(_cli("solve", "--scenario", "too-fast", "--trajectory", str(out)), capture_output=True, text=True, timeout=120)
    assert none.returncode == 2 and "no catch" in none.stderr
    pytest.importorskip("matplotlib")
    png = tmp_path / "j.png"
    r = subprocess.run(_cli("plot", "--joints", "-o", str(png)), capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and png.stat().st_size > 10_000, r.stderr


def test_synchronised_trapezoid_given_too_little_time_is_a_consistent_triangle():
    from intercept.models.timing import synchronised_trapezoid

    q0, q1, v, a = np.array([0.0]), np.array([2.0]), np.array([1.0]), np.array([4.0])
    own = float(trapezoid_time(2.0, 1.0, 4.0))  # 2.25 s, with a cruise at 1 rad/s
    T = 0.9 * own
    tau = np.linspace(0.0, T, 2001)
    q, qd, qdd = synchronised_trapezoid(q0, q1, T, v, a, tau)
    assert q[-1, 0] == 2.0 and np.all(np.diff(q[:, 0]) >= -1e-15)  # monotone, no jump
    np.testing.assert_allclose(np.trapezoid(qd[:, 0], tau), 2.0, atol=1e-5)  # velocities integrate to it


# ------------------------------------------------------------------ the controller's grid (issue 21, item 1)
def _check_grid(tr, t_now, dt, t_end):
    """Every sample but the last exactly at t_now + k*dt, the last at the end, a step of at most dt to it."""
    k = np.arange(len(tr) - 1)
    np.testing.assert_array_equal(tr.t[:-1], t_now + dt * k)
    assert tr.t[-1] == t_end and 0.0 < tr.t[-1] - tr.t[-2] <= dt
    assert len(tr) == int(math.ceil((t_end - t_now) / dt - 1e-9)) + 1  # no cycle skipped, none added


def test_at_rest_samples_are_on_the_grid_and_events_exact():
    sc = Scenario.preset("front-center")  # the case: 0.480, then 0.483177 and 0.483212 were inserted
    sol = plan(sc)
    tr = sol.trajectory(dt=0.004)
    _check_grid(tr, sc.t_now, 0.004, sol.catch_time)
    assert dict(tr.events) == {"arrival": sol.robot_arrival, "catch": sol.catch_time}
    assert sol.robot_arrival not in tr.t and tr.t[-2] == 0.48  # 0.480, then the catch
    assert tr.phase[-2] == "approach" and tr.phase[-1] == "wait"
    ev = sol.trajectory(dt=0.004, events=True)
    np.testing.assert_array_equal(ev.t, np.sort(np.append(tr.t, sol.robot_arrival)))
    k = int(np.nonzero(ev.t == sol.robot_arrival)[0][0])
    np.testing.assert_allclose(ev.q[k], sol.q, atol=1e-12)  # at the target, at rest, exactly then
    np.testing.assert_allclose(ev.qd[k], 0.0, atol=1e-12)
    same = np.isin(ev.t, tr.t)
    np.testing.assert_array_equal(ev.q[same], tr.q)  # the grid samples are the same either way


@pytest.mark.parametrize("timing", ["trapezoid", "ruckig"])
def test_velocity_matched_samples_are_on_the_grid_through_the_hold(timing):
    # the front-end velocity-matched case: 0.876, 0.880, then 0.884 was missing
    sc = Scenario.preset("front-end").replace(catch="velocity-matched", grasp_hold=0.3, timing=timing)
    sol = plan(sc)
    tr = sol.trajectory(dt=0.004)
    end = sol.catch_time + 0.3
    _check_grid(tr, sc.t_now, 0.004, end)
    assert dict(tr.events) == {"arrival": sol.catch_time, "catch": sol.catch_time, "hold_end": end}
    for t in (0.876, 0.880, 0.884):
        assert t in tr.t
    hold = np.array(tr.phase) == "hold"
    assert np.all(tr.t[hold] > sol.catch_time) and np.all(tr.t[~hold] < sol.catch_time)
    r = sc.robot
    for i in np.nonzero(hold)[0][::10]:  # on the object, by Pinocchio's FK, at the grid's instants
        on_object = sc.conveyor.grasp_position(sc.object_position(float(tr.t[i])))
        np.testing.assert_allclose(r.fk(tr.q[i]).translation, on_object, atol=1e-6)
    ev = sol.trajectory(dt=0.004, events=True)
    assert len(ev) == len(tr) + 1  # the catch (= arrival); the hold's end is the last sample anyway
    k = int(np.nonzero(ev.t == sol.catch_time)[0][0])
    np.testing.assert_allclose(ev.q[k], sol.q, atol=1e-12)
    J = r.model.createData()
    import pinocchio as pin

    Jac = pin.computeFrameJacobian(r.model, J, ev.q[k], r.tool_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    np.testing.assert_allclose((Jac @ ev.qd[k])[:3], sc.conveyor.direction * sc.conveyor.speed, atol=1e-6)
    assert ev.phase[k] == "approach" and ev.phase[k + 1] == "hold"


def test_a_start_wait_has_its_event():
    from intercept import ConveyedObject

    sc = Scenario.preset("front-center").replace(obj=ConveyedObject(-8000.0, 0.0), catch="velocity-matched")
    sol = plan(sc)
    tr = sol.trajectory(dt=1.0)  # ~2.5 h of motion, the longest cycle accepted
    _check_grid(tr, sc.t_now, 1.0, sol.catch_time)
    assert list(tr.events) == ["approach_start", "arrival", "catch"]
    start = tr.events["approach_start"]
    assert sc.t_now + 9000.0 < start < sol.catch_time < start + 5.0  # waits ~2.8 h, then the fastest approach
    waiting = np.array(tr.phase) == "start-wait"
    assert np.all(tr.t[waiting] < start) and np.all(tr.t[~waiting] >= start)
    np.testing.assert_array_equal(tr.q[waiting], np.tile(sc.q0, (waiting.sum(), 1)))
    ev = sol.trajectory(dt=1.0, events=True)
    assert start in ev.t and ev.t[-1] == sol.catch_time and len(ev) == len(tr) + 1  # the catch is the end
