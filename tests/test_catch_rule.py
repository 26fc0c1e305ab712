"""The velocity-matched catch rule and the grasp hold (issue 10), against independent references:
a closed-form minimum time of the double integrator to a moving target, Pinocchio's FK
(finite differences for the tool velocity), dense scans of t_r (the search), the reference of
``tests/reference.py`` (the model: its own IK, J^+ v target state, Ruckig call and hold walk), the
NLP."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from intercept import Scenario, plan
from intercept.exceptions import InvalidInput, InvalidScenario
from intercept.models.hold import target_velocity
from intercept.models.random_scenarios import random_scenarios
from intercept.models.scenario import preset_names
from intercept.models.timing import make_timing
from intercept.optim import available_solvers

from reference import reference
from reference_checks import assert_plan

VM = "velocity-matched"
PRESETS = [n for n in preset_names() if n != "too-fast"]
NLP_SOLVERS = [s for s in ("fatrop", "ipopt") if s in available_solvers()]  # fatrop is optional


def _one_joint_time(d: float, vf: float, v: float, a: float) -> float:
    """Minimum time of a double integrator (|qd| <= v, |qdd| <= a) from rest to position ``d``
    with velocity ``vf`` (|vf| <= v), derived by hand: accelerate to a peak (or cruise) and
    brake to vf when there is room to reach vf; else back up to ``d - vf^2 / (2a)``, stop, and
    accelerate through to ``(d, vf)``."""
    if vf < 0:
        d, vf = -d, -vf
    if d >= vf * vf / (2 * a):
        vp = math.sqrt(a * d + vf * vf / 2)
        if vp <= v:
            return vp / a + (vp - vf) / a
        return v / a + (v - vf) / a + (d - v * v / (2 * a) - (v * v - vf * vf) / (2 * a)) / v
    back = abs(d - vf * vf / (2 * a))
    t_back = 2 * math.sqrt(back / a) if back < v * v / a else back / v + v / a
    return t_back + vf / a


# ------------------------------------------------------------------ timing to a moving target
def test_duration_to_state_is_the_closed_form():
    rng = np.random.default_rng(3)
    for _ in range(400):
        n = int(rng.integers(1, 7))
        v, a = rng.uniform(0.5, 3, n), rng.uniform(1, 20, n)
        q1, vf = rng.uniform(-3, 3, n), rng.uniform(-1, 1, n) * v
        law = make_timing("trapezoid", v, a)
        ref = max(_one_joint_time(q1[j], vf[j], v[j], a[j]) for j in range(n))
        assert law.duration_to_state(np.zeros(n), q1, vf) == pytest.approx(ref, rel=1e-12, abs=1e-12)


def test_duration_to_a_rest_target_is_the_trapezoid():
    rng = np.random.default_rng(4)
    for _ in range(100):
        v, a = rng.uniform(0.5, 3, 6), rng.uniform(1, 20, 6)
        q0, q1 = rng.uniform(-3, 3, 6), rng.uniform(-3, 3, 6)
        law = make_timing("trapezoid", v, a)
        assert law.duration_to_state(q0, q1, np.zeros(6)) == pytest.approx(law.duration(q0, q1), rel=1e-12)


def test_stretched_trajectory_ends_in_the_state_at_the_asked_time():
    law = make_timing("ruckig", [1.0, 2.0], [3.0, 4.0], [30.0, 40.0])
    q0, q1, vf = np.array([0.1, -0.2]), np.array([1.0, 0.4]), np.array([0.3, -0.5])
    T_min = law.duration_to_state(q0, q1, vf)
    traj = law.trajectory_to_state(q0, q1, vf, duration=T_min + 0.37)
    assert traj.duration == pytest.approx(T_min + 0.37, abs=1e-12)
    p, v, acc = traj.at_time(traj.duration)
    np.testing.assert_allclose(p, q1, atol=1e-12)
    np.testing.assert_allclose(v, vf, atol=1e-12)


def test_target_velocity_beyond_the_limit_is_refused():
    law = make_timing("trapezoid", [1.0], [2.0])
    with pytest.raises(InvalidInput, match=r"v_to\[0\] = 1.5"):
        law.duration_to_state([0.0], [1.0], [1.5])


# ------------------------------------------------------------------ the grasp state
@pytest.mark.parametrize("name", ["front-center", "rear-center", "irb120-belt"])
def test_target_velocity_moves_the_tool_with_the_belt(name):
    sc = Scenario.preset(name) if name in preset_names() else Scenario.from_dict(random_scenarios(5, 2)[1])
    r, conv = sc.robot, sc.conveyor
    data = r.model.createData()
    for s in np.linspace(conv.s_min, conv.s_max, 9):
        arr = sc.robot_arrival(float(s))
        if not arr.reachable:
            continue
        qd = target_velocity(r, conv, arr.q)
        eps = 1e-6
        pin.framesForwardKinematics(r.model, data, arr.q + eps * qd)
        Mp = data.oMf[r.tool_frame_id].copy()
        pin.framesForwardKinematics(r.model, data, arr.q - eps * qd)
        Mm = data.oMf[r.tool_frame_id].copy()
        v = (Mp.translation - Mm.translation) / (2 * eps)
        w = pin.log3(Mp.rotation @ Mm.rotation.T) / (2 * eps)
        np.testing.assert_allclose(v, conv.direction * conv.speed, atol=1e-6)
        np.testing.assert_allclose(w, 0.0, atol=1e-6)


# ------------------------------------------------------------------ the search under the rule
def _matched(d: dict, hold: float = 0.0, timing: str | None = None) -> Scenario:
    d = dict(d, catch=VM, grasp_hold=hold)
    if timing is not None:
        d["timing"] = timing
    return Scenario.from_dict(d)


def _cases(hold: float = 0.0, count: int = 16):
    out = [(n, Scenario.preset(n).replace(catch=VM, grasp_hold=hold)) for n in PRESETS]
    out += [(f"random-7-{k}", _matched(d, hold)) for k, d in enumerate(random_scenarios(7, count))]
    return out


def _dense_first(sc: Scenario, sol, hold: float, n: int = 2001, n_hold: int = 201):
    """The first admissible point of a dense scan, and the grid spacing. Without a hold: of the
    library's t_r over ``n`` points (t_r <= t_o: the search's property). With one: of the
    reference over ``n_hold`` points: a target reaching the point in time whose hold, walked by
    the reference's own Newton steps with its own J^+ v and tracking acceleration, keeps every
    limit (the model's property, not the library's hold_violation)."""
    lo, hi = sol.window if sol.window is not None else (sc.conveyor.s_min, sc.conveyor.s_max)
    if hold == 0.0:
        xs = np.linspace(lo, hi, n)
        c1, c2 = sc.object_line
        ok = xs[sc.robot_arrival_times(xs) <= c1 * xs + c2]
        return (float(ok[0]) if ok.size else None), xs[1] - xs[0]
    ref = reference(sc)
    xs = np.linspace(lo, hi, n_hold)
    ref.scan(xs)
    first = next((float(x) for x in xs if ref.admissible(float(x))), None)
    return first, xs[1] - xs[0]


@pytest.mark.parametrize("hold", [0.0, 0.2])
def test_search_finds_the_dense_scans_earliest_catch(hold):
    found = 0
    for name, sc in _cases(hold):
        sol = plan(sc)
        first, step = _dense_first(sc, sol, hold)
        assert sol.found == (first is not None), (name, sol.message)
        assert_plan(sc, sol, n=61)  # the model: t_r, the target state, the hold under the reference
        if sol.found:
            found += 1
            # never later than the scan's first admissible point; earlier by less than one cell
            assert first - step - 1e-9 <= sol.s <= first + 1e-9, (name, sol.s, first)
            assert sol.robot_arrival == sol.catch_time  # the approach ends at the catch
            assert sol.details["earliest_arrival"] <= sol.catch_time + 1e-12
            assert abs(sol.catch_time - sc.object_arrival_time(sol.s)) < 1e-9  # the meeting is exact
    assert found >= 10


def test_ruckig_law_search_matches_the_dense_scan():
    for name, sc in _cases(0.0, 10):
        sc = sc.replace(timing="ruckig")
        sol = plan(sc)
        first, step = _dense_first(sc, sol, 0.0)
        assert sol.found == (first is not None), name
        assert_plan(sc, sol, n=61)  # t_r from Ruckig called with the reference's J^+ v and tracking acceleration
        if sol.found:
            assert first - step - 1e-9 <= sol.s <= first + 1e-9, (name, sol.s, first)


def test_at_rest_is_unchanged_by_default():
    for n in PRESETS:
        sc = Scenario.preset(n)
        assert sc.catch == "at-rest" and sc.grasp_hold == 0.0
        assert "catch" not in sc.to_dict()


# ------------------------------------------------------------------ the executable trajectory
@pytest.mark.parametrize("timing", ["trapezoid", "ruckig"])
def test_velocity_matched_trajectory(timing):
    checked = 0
    for name, sc in _cases(0.3, 12):
        sc = sc.replace(timing=timing)
        sol = plan(sc)
        if not sol.found:
            continue
        tr = sol.trajectory(0.004, events=True)  # the catch instant sampled too
        r = sc.robot
        data = r.model.createData()
        assert tr.t[0] == sc.t_now
        np.testing.assert_allclose(tr.q[0], sc.q0, atol=1e-12)
        np.testing.assert_allclose(tr.qd[0], 0.0 if sc.v0 is None else sc.v0, atol=1e-12)
        assert np.all(tr.q >= r.q_lower - 1e-9) and np.all(tr.q <= r.q_upper + 1e-9), name
        assert np.all(np.abs(tr.qd) <= r.v_max * (1 + 1e-6)), name
        assert np.all(np.abs(tr.qdd) <= r.a_max * (1 + 1e-6)), name
        k = int(np.nonzero(np.isclose(tr.t, sol.catch_time, rtol=0, atol=1e-12))[0][0])
        np.testing.assert_allclose(tr.q[k], sol.q, atol=1e-9)
        J = pin.computeFrameJacobian(r.model, data, tr.q[k], r.tool_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        twist = J @ tr.qd[k]
        np.testing.assert_allclose(twist[:3], sc.conveyor.direction * sc.conveyor.speed, atol=1e-6)
        np.testing.assert_allclose(twist[3:], 0.0, atol=1e-6)
        hold = np.array(tr.phase) == "hold"
        assert tr.t[-1] == pytest.approx(sol.catch_time + 0.3, abs=1e-12)
        for t, q in zip(tr.t[hold], tr.q[hold]):
            pin.framesForwardKinematics(r.model, data, q)
            on_object = sc.conveyor.grasp_position(sc.object_position(float(t)))
            assert np.max(np.abs(data.oMf[r.tool_frame_id].translation - on_object)) < 1e-6, (name, t)
        checked += 1
    assert checked >= 6


# ------------------------------------------------------------------ the NLP under the rule
@pytest.mark.parametrize("hold", [0.0, 0.2])
def test_trajectory_nlp_agrees_with_the_search(hold):
    both = 0
    for name, sc in _cases(hold, 16):
        if sc.timing != "trapezoid":
            continue
        a = plan(sc)
        for solver in NLP_SOLVERS:
            b = plan(sc, method="casadi", solver=solver, N=40)
            assert a.found == b.found, (name, solver, a.message, b.message)
            if a.found:
                assert b.details["formulation"] == "trajectory"
                # the trajectory NLP's piecewise-constant accelerations on N = 40 intervals cannot
                # reproduce the time-optimal profile: up to 1 % of the motion (intercept.verify)
                assert abs(a.catch_time - b.catch_time) <= 0.01 * (a.catch_time - sc.t_now), (name, solver)
                both += 1
    assert both >= 8


def test_endpoint_nlp_refuses_the_moving_catch():
    sc = Scenario.preset("front-center").replace(catch=VM)
    with pytest.raises(InvalidInput, match="formulation='trajectory'"):
        plan(sc, method="casadi", formulation="endpoint")


# ------------------------------------------------------------------ inputs
@pytest.mark.parametrize("hold, match", [(-0.1, "grasp_hold = -0.1"), (float("nan"), "grasp_hold"),
                                         ("1", "grasp_hold must be a number"), (61.0, "between 0 and 60")])
def test_bad_hold_is_refused(hold, match):
    with pytest.raises(InvalidScenario, match=match):
        Scenario.preset("front-center").replace(catch=VM, grasp_hold=hold)


def test_hold_needs_the_moving_catch_and_a_known_rule():
    with pytest.raises(InvalidScenario, match="needs catch 'velocity-matched'"):
        Scenario.preset("front-center").replace(grasp_hold=0.2)
    with pytest.raises(InvalidScenario, match="catch = 'on-the-fly'"):
        Scenario.preset("front-center").replace(catch="on-the-fly")


def test_scenario_file_round_trip_and_schema():
    jsonschema = pytest.importorskip("jsonschema")
    sc = Scenario.preset("front-center").replace(catch=VM, grasp_hold=0.25)
    d = sc.to_dict()
    assert d["catch"] == VM and d["grasp_hold"] == 0.25
    again = Scenario.from_dict(d)
    assert (again.catch, again.grasp_hold) == (VM, 0.25)
    schema = Scenario.json_schema()
    jsonschema.validate(d, schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**d, "catch": "at-rest"}, schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({**d, "grasp_hold": -1}, schema)


def test_cli_catch_and_hold(tmp_path):
    out = tmp_path / "catch.json"
    run = subprocess.run([sys.executable, "-m", "intercept", "solve", "--scenario", "front-center", "--hold", "0.3",
                          "--json", "--trajectory", str(out)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    d = json.loads(run.stdout)
    assert d["details"]["catch_rule"] == VM and d["details"]["grasp_hold"] == 0.3
    traj = json.loads(out.read_text())
    assert "hold" in traj["phase"] and traj["catch"] == d["catch_time"]
    bad = subprocess.run([sys.executable, "-m", "intercept", "solve", "--scenario", "front-center", "--catch", "at-rest",
                          "--hold", "0.3"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.count("\n") == 1 and "grasp_hold = 0.3" in bad.stderr


# ------------------------------------------------------------------ review regressions
def test_hold_on_island_pieces_plans():
    # seed 21 #2: the belt is reachable only on pieces wholly between two table nodes (islands,
    # two in one cell, 2.1 mm long); a hold of 0.02 s (1.3 mm of belt travel) fits on them
    sc = _matched(random_scenarios(21, 3)[2], 0.02)
    table, _ = sc.arrival_model.table()
    islands = [p for p in table.pieces if p.island]
    assert islands and len(islands) == len(table.pieces)
    sol = plan(sc)
    assert sol.found, sol.message
    key = tuple(sol.details["curve_key"])
    assert any(p.key == key and p.lo_exact - 1e-9 <= sol.s <= p.hi_exact + 1e-9 for p in islands)  # caught on one
    assert sol.s + sc.conveyor.speed * sc.grasp_hold <= max(p.hi_exact for p in islands if p.key == key)
    first, step = _dense_first(sc, sol, 0.02, n_hold=401)
    assert first is not None and first - step - 1e-9 <= sol.s <= first + 1e-9
    assert_plan(sc, sol, n=401, compare=False)  # the hold walked by the reference is clear
    for solver in NLP_SOLVERS:  # the NLP's hold windows come from the same pieces
        b = plan(sc, method="casadi", solver=solver)
        assert b.found and abs(b.catch_time - sol.catch_time) <= 0.01 * (sol.catch_time - sc.t_now), (solver, b.message)


def test_hold_follows_the_representative_a_catch_uses():
    # seed 24 #2: a wrist's table target switches by 2*pi inside a piece; the catch at s = 0.3395
    # (t_r <= t_o, hold clear) was lost to a path walked from the other representative
    sc = _matched(random_scenarios(24, 3)[2], 0.5)
    sol = plan(sc)
    first, step = _dense_first(sc, sol, 0.5)
    assert first is not None and sol.found
    assert first - step - 1e-9 <= sol.s <= first + 1e-9
    assert_plan(sc, sol, n=101, compare=False)


def test_velocity_matched_edges_are_exact():
    # seed 21 #22: t_r ends where the fastest motion leaves a joint limit (no slack for it)
    sc = _matched(random_scenarios(21, 23)[22])
    am = sc.arrival_model
    table, _ = am.table()
    for pc in table.pieces:
        for side, out in (("left", pc.left_out), ("right", pc.right_out)):
            if pc.island or out is None:
                continue
            e = am.located_edge(pc, side, table)[0]
            step = 2e-9 if side == "left" else -2e-9
            assert am.arrival_on(e, pc.key).reachable
            beyond = am.arrival_on(e - step * 1e3, pc.key)  # 2 um outside
            inside_far = am.arrival_on(e + step * 1e4, pc.key)  # 20 um inside
            assert inside_far.reachable
            assert not beyond.reachable or np.max(np.abs(beyond.q - inside_far.q)) > 0.1


def test_very_late_catch_plans_and_waits_at_the_start():
    from intercept.models.conveyor import ConveyedObject

    sc = Scenario.preset("front-center").replace(obj=ConveyedObject(-8000.0, 0.0), catch=VM)
    sol = plan(sc)
    assert sol.found and sol.catch_time == pytest.approx(sc.object_arrival_time(sol.s), abs=1e-9)
    assert sol.details["start_delay"] > 9000.0


def test_ruckig_law_arrives_with_the_tracking_acceleration():
    sc = Scenario.preset("front-center").replace(catch=VM, grasp_hold=0.3, timing="ruckig")
    sol = plan(sc)
    tr = sol.trajectory(0.0005)
    k = int(np.argmin(np.abs(tr.t - sol.catch_time)))
    jerk = np.abs(tr.qdd[k + 1] - tr.qdd[k - 1]) / (tr.t[k + 1] - tr.t[k - 1])
    # a difference of sampled accelerations over 1 ms around the catch: an acceleration jump there
    # would show as ~|qdd| / 1 ms, far above j_max; 5 % covers the jerk's own change over the step
    assert np.all(jerk <= 1.05 * sc.robot.j_max), jerk / sc.robot.j_max


def test_nlp_motion_keeps_the_limits_between_its_samples():
    # seed 31 #13: the NLP's motion crossed a joint limit by 3 mrad between two nodes
    sc = _matched(random_scenarios(31, 14)[13])
    a = plan(sc)
    for solver in NLP_SOLVERS:
        b = plan(sc, method="casadi", solver=solver)
        # the trajectory NLP's discretisation: within 1 % of the motion (as above)
        assert b.found and abs(b.catch_time - a.catch_time) <= 0.01 * (a.catch_time - sc.t_now)
        tr = b.trajectory(0.001)
        r = sc.robot
        assert np.all(tr.q >= r.q_lower - 1e-9) and np.all(tr.q <= r.q_upper + 1e-9)


@pytest.mark.parametrize("timing", ["trapezoid", "ruckig"])
def test_at_rest_trajectory_on_random_scenarios(timing):
    checked = 0
    for k, d in enumerate(random_scenarios(7, 16)):
        sc = Scenario.from_dict(dict(d, timing=timing))
        sol = plan(sc)
        if not sol.found:
            continue
        tr = sol.trajectory(0.004, events=True)  # the arrival instant sampled too
        r = sc.robot
        assert tr.t[0] == sc.t_now and tr.t[-1] == sol.catch_time
        np.testing.assert_allclose(tr.q[0], sc.q0, atol=1e-12)
        np.testing.assert_allclose(tr.qd[0], 0.0 if sc.v0 is None else sc.v0, atol=1e-9)
        assert np.all(tr.q >= r.q_lower - 1e-9) and np.all(tr.q <= r.q_upper + 1e-9), k
        assert np.all(np.abs(tr.qd) <= r.v_max * (1 + 1e-6)) and np.all(np.abs(tr.qdd) <= r.a_max * (1 + 1e-6)), k
        at = int(np.nonzero(np.isclose(tr.t, sol.robot_arrival, rtol=0, atol=1e-12))[0][0])
        np.testing.assert_allclose(tr.q[at:], np.tile(sol.q, (len(tr) - at, 1)), atol=1e-9)  # there, then waiting
        np.testing.assert_allclose(tr.qd[at:], 0.0, atol=1e-9)
        pin_tool = r.fk(tr.q[-1]).translation
        np.testing.assert_allclose(pin_tool, sc.conveyor.grasp_position(sol.s), atol=1e-9)
        checked += 1
    assert checked >= 4


def test_second_review_cases():
    # seed 201 #22 (ruckig): target states Ruckig refuses under jerk limits are +inf, not a crash
    sc = _matched(random_scenarios(201, 23)[22], 0.1, "ruckig")
    assert_plan(sc, plan(sc), n=61)  # the reference's Ruckig refuses the same states (inf there)
    # seed 203 #10: a velocity-matched stretch of ~14 mm between two nodes of the at-rest grid
    sc = _matched(random_scenarios(203, 11)[10])
    sol = plan(sc)
    first, step = _dense_first(sc, sol, 0.0)
    assert sol.found and first - step - 1e-9 <= sol.s <= first + 1e-9
    assert_plan(sc, sol, n=101)


def test_the_holds_jerk_is_checked():
    """seed 201 #83 (ruckig, hold 0.3): the search's waiting catch has a hold needing 155.5
    rad/s^3 of joint 3 (limit 150) 4 ms in: the catch is refused (no catch is claimed, the
    documented rule), and the reference's own hold walk finds the same jerk. With jerk limits 20 %
    higher the same catch is planned, and its hold's jerk is within those limits."""
    d = dict(random_scenarios(201, 84)[83], catch=VM, grasp_hold=0.3, timing="ruckig")
    sc = Scenario.from_dict(d)
    sol = plan(sc)
    assert not sol.found and "needs jerk" in sol.message and "beyond its limit 150" in sol.message
    rejected = sol.details["rejected_catch"]
    assert reference(sc).hold_violation(np.array(rejected["q"]), rejected["s"]).startswith("jerk limit")
    desc = json.loads((Path(__file__).resolve().parent.parent / "models" / "robots" / "irb120.json").read_text())
    d["robot"] = {"urdf": "package://intercept/robots/irb120.urdf", "tool_frame": "tool0", "name": "irb120-jerk",
                  "acceleration_limits": desc["acceleration_limits"], "jerk_limits": [1.2 * j for j in desc["jerk_limits"]]}
    sc = Scenario.from_dict(d)
    sol = plan(sc)
    assert sol.found, sol.message
    tr = sol.trajectory(0.004)
    hold = np.nonzero(np.array(tr.phase) == "hold")[0]
    jerk = np.abs(np.diff(tr.qdd[hold], axis=0)) / np.diff(tr.t[hold])[:, None]
    assert np.max(jerk / np.array(desc["jerk_limits"])) > 1.0  # the old limits would refuse it
    assert np.all(jerk <= sc.robot.j_max * (1 + 1e-6))  # the check's relative tolerance
    assert_plan(sc, sol, n=81)
