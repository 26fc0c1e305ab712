"""A pick-and-place cell on a stream of objects (issue 20): every pick checked by independent
computation (Pinocchio FK of the joint target on the object's grasp point, the joint limits, the
catch rule, the approach / hold / carry times against the closed-form trapezoid or Ruckig called
directly), the cycles' order, the whole run's trajectory; the ``cycle`` rule's catch point."""

from __future__ import annotations

import functools
import math

import numpy as np
import pinocchio as pin
import pytest

from intercept import Scenario, plan
from intercept.models.cell import Cell
from intercept.models.conveyor import ConveyedObject
from intercept.stream import ModelCache, periodic_arrivals, poisson_arrivals, simulate

POLICIES = ("fifo", "spt", "cycle", "optimal")


@functools.lru_cache(maxsize=None)
def cell(kind: str) -> Scenario:
    """The cells under test: the UR5 preset front-center (place away from the belt's centre,
    release 0.1 s), the IRB 120 example, and front-center velocity-matched with a 0.2 s hold."""
    if kind == "irb120":
        sc = Scenario.from_file(_root() / "examples" / "irb120-belt.json")
        return sc.replace(cell=Cell(release_time=0.05))
    sc = Scenario.preset("front-center")
    place = sc.q0 + np.array([0.5, 0.1, -0.1, 0.0, 0.0, 0.3])
    sc = sc.replace(cell=Cell(place=place, release_time=0.1))
    if kind == "matched":
        sc = sc.replace(catch="velocity-matched", grasp_hold=0.2)
    return sc


def _root():
    from pathlib import Path

    return Path(__file__).resolve().parent.parent


@functools.lru_cache(maxsize=None)
def runs(kind: str):
    sc = cell(kind)
    objs = poisson_arrivals(sc, rate=1.6, count=24 if kind == "matched" else 36, seed=7,
                            offset_spread=0.0 if kind == "matched" else 0.16, yaw_spread=0.6)
    cache = ModelCache(sc)
    return sc, objs, {p: simulate(sc, objs, policy=p, horizon=6, cache=cache) for p in POLICIES}


# ------------------------------------------------------------------ independent references
def _trapezoid(d, v, a) -> float:
    """Synchronised rest-to-rest time: the slowest joint's closed-form trapezoid."""
    d = np.abs(np.asarray(d, dtype=float))
    t = np.where(d < v * v / a, 2.0 * np.sqrt(d / a), d / v + v / a)
    return float(t.max())


def _ruckig(q0, v0, q1, v1, robot) -> float:
    """Ruckig's time-optimal synchronised duration with unlimited jerk (the trapezoid law's
    state-to-state motion), called directly."""
    import ruckig

    n = robot.nq
    otg, inp, out = ruckig.Ruckig(n), ruckig.InputParameter(n), ruckig.Trajectory(n)
    inp.current_position, inp.current_velocity, inp.current_acceleration = list(q0), list(v0), [0.0] * n
    inp.target_position, inp.target_velocity, inp.target_acceleration = list(q1), list(v1), [0.0] * n
    inp.max_velocity, inp.max_acceleration = robot.v_max.tolist(), robot.a_max.tolist()
    inp.max_jerk = [math.inf] * n
    assert otg.calculate(inp, out) in (ruckig.Result.Working, ruckig.Result.Finished)
    return float(out.duration)


def _grasp_pose(sc: Scenario, rec: dict, t: float):
    """Where the object's grasp is at time ``t``, from the scenario's numbers: the belt point
    plus the lateral offset (to the left of the belt direction) and the grasp height; the tool's
    z axis down, its x axis at grasp_yaw + yaw from the belt direction."""
    c = sc.conveyor
    d = np.asarray(c.direction)
    left = np.array([-d[1], d[0], 0.0])
    s = rec["s_detect"] + c.speed * (t - rec["t_detect"])
    p = np.asarray(c.origin) + s * d + rec["offset"] * left + np.array([0.0, 0.0, c.grasp_height])
    psi = c.grasp_yaw + rec["yaw"]
    x = math.cos(psi) * d + math.sin(psi) * left
    z = np.array([0.0, 0.0, -1.0])
    return s, p, np.column_stack([x, np.cross(z, x), z])


def _fk(robot, q):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, np.asarray(q, dtype=float))
    M = data.oMf[robot.tool_frame_id]
    return M.translation.copy(), M.rotation.copy()


def _tool_velocity(robot, q, qd):
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, np.asarray(q, float), np.asarray(qd, float))
    pin.updateFramePlacements(robot.model, data)
    v = pin.getFrameVelocity(robot.model, data, robot.tool_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    return v.linear.copy(), v.angular.copy()


# ------------------------------------------------------------------ every pick
@pytest.mark.parametrize("kind", ["ur5", "irb120", "matched"])
@pytest.mark.parametrize("policy", POLICIES)
def test_every_pick_is_valid_by_independent_computation(kind, policy):
    sc, objs, res = runs(kind)
    run = res[policy]
    robot, conv = sc.robot, sc.conveyor
    place = np.asarray(sc.place)
    release = sc.cell.release_time
    hold = sc.grasp_hold
    matched = sc.catch == "velocity-matched"
    picks = run.picks
    assert picks, "nothing picked"
    assert run.summary["picked"] == len(picks) and run.summary["objects"] == len(objs)
    prev_end = sc.t_now
    for k, r in enumerate(picks):
        start = np.asarray(sc.q0) if r["approach_from"] == "start" else place
        assert r["approach_from"] == ("start" if k == 0 and run.home is None and not np.array_equal(sc.q0, place)
                                      else "place")
        # the grasp: FK of q on the object's grasp point (offset, yaw) at catch_time
        s, p, R = _grasp_pose(sc, r, r["catch_time"])
        pos, rot = _fk(robot, r["q"])
        assert np.max(np.abs(pos - p)) < 1e-9 and np.max(np.abs(rot - R)) < 1e-9
        assert r["s"] == pytest.approx(s, abs=1e-9)
        # inside the window, the hold too; within the joint limits
        assert conv.s_min - 1e-9 <= s and s + conv.speed * hold <= conv.s_max + 1e-9
        q = np.asarray(r["q"])
        assert np.all(q >= robot.q_lower - 1e-12) and np.all(q <= robot.q_upper + 1e-12)
        # cycles never overlap, in order
        assert r["approach_start"] >= prev_end - 1e-12
        assert r["t_detect"] <= r["approach_start"] + 1e-12  # it was seen when the robot chose it
        if not matched:
            d = _trapezoid(q - start, robot.v_max, robot.a_max)
            assert r["approach_time"] == pytest.approx(d, abs=1e-9)
            assert r["arrival"] - r["approach_start"] == pytest.approx(d, abs=1e-9)
            assert r["arrival"] <= r["catch_time"] + 1e-9  # at rest: early and waits, or on time
            assert r["grasp_end"] == r["catch_time"]
            carry = _trapezoid(place - q, robot.v_max, robot.a_max)
        else:
            J = pin.computeFrameJacobian(robot.model, robot.model.createData(), q, robot.tool_frame_id,
                                         pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            qd = np.linalg.solve(J, np.concatenate([conv.direction * conv.speed, np.zeros(3)]))
            d = _ruckig(start, np.zeros(robot.nq), q, qd, robot)
            assert r["approach_time"] == pytest.approx(d, abs=1e-7)
            assert r["catch_time"] - r["approach_start"] >= d - 1e-9  # the approach fits
            assert r["arrival"] == r["catch_time"]
            assert r["grasp_end"] - r["catch_time"] == pytest.approx(hold, abs=1e-12)
            cyc = next(c for c in run.cycles if c["id"] == r["id"])
            qh, qdh = np.asarray(cyc["q_hold"]), np.asarray(cyc["qd_hold"])
            _, p_end, R_end = _grasp_pose(sc, r, r["grasp_end"])
            pos_h, rot_h = _fk(robot, qh)
            assert np.max(np.abs(pos_h - p_end)) < 1e-9 and np.max(np.abs(rot_h - R_end)) < 1e-9
            lin, ang = _tool_velocity(robot, qh, qdh)
            assert np.max(np.abs(lin - conv.direction * conv.speed)) < 1e-9 and np.max(np.abs(ang)) < 1e-9
            carry = _ruckig(qh, qdh, place, np.zeros(robot.nq), robot)
        assert r["carry_time"] == pytest.approx(carry, abs=1e-7)
        assert r["carry_end"] - r["grasp_end"] == pytest.approx(carry, abs=1e-7)
        assert r["release_end"] - r["carry_end"] == pytest.approx(release, abs=1e-12)
        prev_end = r["release_end"]
    for r in run.records:
        assert r["status"] in ("picked", "lost")
        if r["status"] == "lost":  # lost when the robot was free and no catch remained
            assert r["lost_at"] >= r["t_detect"] - 1e-12


@pytest.mark.parametrize("kind", ["ur5", "matched"])
def test_the_whole_run_trajectory_is_continuous_and_within_limits(kind):
    sc, _, res = runs(kind)
    run = res["optimal"]
    robot = sc.robot
    dt = 0.004
    tr = run.trajectory(dt)
    t, q, qd, qdd = tr.t, tr.q, tr.qd, tr.qdd
    h = np.diff(t)[:, None]
    assert np.all(h > 0) and np.max(h) <= dt + 1e-12
    # continuous q and qd: no step larger than the limits allow over one sample
    assert np.all(np.abs(np.diff(q, axis=0)) <= robot.v_max * h * (1 + 1e-6) + 1e-9)
    assert np.all(np.abs(np.diff(qd, axis=0)) <= robot.a_max * h * (1 + 1e-6) + 1e-9)
    assert np.all(q >= robot.q_lower - 1e-9) and np.all(q <= robot.q_upper + 1e-9)
    assert np.all(np.abs(qd) <= robot.v_max * (1 + 1e-9)) and np.all(np.abs(qdd) <= robot.a_max * (1 + 1e-6))
    # at each catch the sampled pose is the record's, on the object
    for r in run.picks:
        k = int(np.argmin(np.abs(t - r["catch_time"])))
        assert t[k] == pytest.approx(r["catch_time"], abs=1e-12)
        assert np.max(np.abs(q[k] - np.asarray(r["q"]))) < 1e-9
        assert tr.object_id[k] == r["id"]
        _, p, _ = _grasp_pose(sc, r, t[k])
        assert np.max(np.abs(tr.tool[k] - p)) < 1e-8
    phases = set(tr.phase)
    assert {"approach", "carry", "release"} <= phases
    assert ("hold" in phases) == (kind == "matched")
    # the robot is at the place, at rest, during every release
    rel = np.array([ph == "release" for ph in tr.phase])
    assert np.max(np.abs(q[rel] - np.asarray(sc.place))) < 1e-12 and np.max(np.abs(qd[rel])) == 0.0


def test_cycle_policy_catches_later_to_end_sooner():
    """The cycle rule's catch point minimises the cycle end, not the catch time: on
    front-center from the place at rest the earliest catch (the planner's) and the cycle-optimal
    catch differ, and the later catch ends its cycle sooner (a regression case: the path taken
    is the golden-section refinement between nodes, not the admissible boundary)."""
    sc = Scenario.preset("front-center")
    cache = ModelCache(sc)
    obj = sc.obj
    m = cache.get("place", obj)
    c1, c2 = sc.object_line
    early = m.refine(m.best_row(c2, 0.0, "earliest"), c2, 0.0, "earliest")
    cyc = m.refine(m.best_row(c2, 0.0, "cycle"), c2, 0.0, "cycle")
    ref = plan(sc, tol=1e-6)
    assert c1 * early.s + c2 == pytest.approx(ref.catch_time, abs=1e-5)  # the planner's earliest catch
    assert cyc.s > early.s + 0.05
    end_early = c1 * early.s + c2 + _trapezoid(sc.q0 - early.q, sc.robot.v_max, sc.robot.a_max)
    end_cycle = c1 * cyc.s + c2 + _trapezoid(sc.q0 - cyc.q, sc.robot.v_max, sc.robot.a_max)
    assert end_cycle < end_early - 0.03  # 39 ms sooner
    assert not np.isclose(cyc.s, m.s).any()  # between nodes: refined
    run = simulate(sc, [obj], policy="cycle")
    assert run.records[0]["catch_time"] + run.records[0]["carry_time"] == pytest.approx(end_cycle, abs=1e-9)


@pytest.mark.parametrize("name", ["front-center", "front-begin", "rear-center", "front-end"])
def test_spt_first_pick_is_the_planners_earliest_catch(name):
    """One object, the robot at the place (q0): spt's catch is plan()'s (which searches the
    same t_r exactly) within its tolerance, never earlier."""
    sc = Scenario.preset(name)
    ref = plan(sc, tol=1e-6)
    run = simulate(sc, [sc.obj], policy="spt")
    rec = run.records[0]
    if not ref.found:
        assert rec["status"] == "lost"
        return
    assert rec["status"] == "picked"
    assert rec["catch_time"] >= ref.catch_time - 1e-5
    assert rec["catch_time"] == pytest.approx(ref.catch_time, abs=2e-3)


def test_an_object_past_the_window_is_lost_and_nothing_is_picked_after_it_left():
    sc = Scenario.preset("front-center")
    c = sc.conveyor
    gone = ConveyedObject(c.s_max + 0.01, 0.0, id="gone")  # already past the window when seen
    late = ConveyedObject(c.s_max - 0.01, 0.0, id="late")  # leaves the window before the robot can get there
    ok = ConveyedObject(-0.6, 0.0, id="ok")
    run = simulate(sc, [gone, late, ok], policy="fifo")
    st = {r["id"]: r["status"] for r in run.records}
    assert st == {"gone": "lost", "late": "lost", "ok": "picked"}


def test_periodic_stream_and_release_time_set_the_pace():
    """Objects on the belt line every 0.5 m at 0.8 m/s: a steady cycle (each pick the same
    motion from the place): the picks repeat with the same catch point and cycle time."""
    sc = Scenario.preset("front-center").replace(cell=Cell(release_time=0.2))
    objs = periodic_arrivals(sc, pitch=1.2, count=8, seed=0)
    run = simulate(sc, objs, policy="cycle")
    picks = run.picks
    assert len(picks) == 8
    later = picks[1:]
    assert max(r["s"] for r in later) - min(r["s"] for r in later) < 1e-9
    assert all(r["release_end"] - r["carry_end"] == pytest.approx(0.2) for r in picks)
    period = 1.2 / sc.conveyor.speed
    assert run.summary["picks_per_min"] == pytest.approx(60.0 / period, rel=0.2)


def test_the_first_approach_starts_from_the_scenarios_state_and_later_ones_from_the_place():
    """Objects seen at t_now: the first approach leaves from (q0, at rest) at t_now, the next
    ones from the place; the first approach's and every carry's times are the closed-form
    trapezoids; the whole run is continuous (no jump between the first state and the place)."""
    sc = cell("ur5")
    objs = [ConveyedObject(-0.6, 0.0, 0.05, 0.1, "a"), ConveyedObject(-0.9, 0.0, -0.05, 0.0, "b"),
            ConveyedObject(-1.4, 0.2, 0.0, -0.2, "c")]
    run = simulate(sc, objs, policy="optimal")
    picks = run.picks
    assert run.home is None and [p["approach_from"] for p in picks] == ["start"] + ["place"] * (len(picks) - 1)
    assert len(picks) >= 2 and picks[0]["approach_start"] == sc.t_now
    robot = sc.robot
    d0 = _trapezoid(np.asarray(picks[0]["q"]) - sc.q0, robot.v_max, robot.a_max)
    assert picks[0]["approach_time"] == pytest.approx(d0, abs=1e-9)
    tr = run.trajectory(0.004)
    h = np.diff(tr.t)[:, None]
    assert np.all(np.abs(np.diff(tr.q, axis=0)) <= robot.v_max * h * (1 + 1e-6) + 1e-9)
    assert np.max(np.abs(tr.q[0] - sc.q0)) == 0.0


def test_a_first_state_away_from_the_place_with_nothing_to_catch_goes_home():
    sc = cell("ur5")
    run = simulate(sc, [ConveyedObject(-0.6, 2.0, id="late")], policy="fifo")
    assert run.home is not None and run.home[0] == sc.t_now
    d = _trapezoid(np.asarray(sc.place) - sc.q0, sc.robot.v_max, sc.robot.a_max)
    assert run.home[1] - run.home[0] == pytest.approx(d, abs=1e-9)
    assert run.records[0]["approach_from"] == "place" and run.records[0]["approach_start"] >= run.home[1]
    tr = run.trajectory(0.01)
    assert "home" in tr.phase and np.max(np.abs(tr.q[-1] - sc.place)) < 1e-12


@pytest.mark.parametrize("kind", ["ur5", "irb120", "matched"])
def test_a_model_built_for_its_detection_point_answers_as_the_whole_grids(kind):
    """ModelCache builds a class's model leaving out the catches no object detected at or after
    its detection point can make in time (g < c1 s_detect): every query from a start at or
    after detection, and every refinement, equals the whole grid's model's."""
    from intercept.models.pick import PickModel

    sc = cell(kind)
    cache = ModelCache(sc)
    rng = np.random.default_rng(4)
    c1 = 1.0 / sc.conveyor.speed
    fewer = 0
    for o in poisson_arrivals(sc, rate=1.0, count=3, seed=1, offset_spread=0.2, yaw_spread=0.6):
        part = cache.get("place", o)
        whole = PickModel(part.scenario, sc.place, sc.cell.release_time)
        assert part.s_from == o.s_detect and whole.s_from is None
        fewer += len(part) < len(whole)
        c2 = o.t_detect - o.s_detect * c1
        assert part.latest_start(c2) == whole.latest_start(c2)
        for t in o.t_detect + np.concatenate([[0.0], rng.uniform(0.0, 1.2, 40)]):
            assert part.finish(c2, t) == whole.finish(c2, t)
            assert part.earliest(c2, t) == whole.earliest(c2, t)
            for rule in ("cycle", "earliest"):
                ra, rb = part.best_row(c2, t, rule), whole.best_row(c2, t, rule)
                assert (ra is None) == (rb is None)
                if ra is None:
                    continue
                pa, pb = part.refine(ra, c2, t, rule), whole.refine(rb, c2, t, rule)
                assert (pa.s, pa.key, pa.approach, pa.carry) == (pb.s, pb.key, pb.approach, pb.carry)
                np.testing.assert_array_equal(pa.q, pb.q)
    assert fewer  # the detection point left some catches out
    o = poisson_arrivals(sc, rate=1.0, count=1, seed=1, offset_spread=0.2, yaw_spread=0.6)[0]
    up = ConveyedObject(o.s_detect - 0.3, o.t_detect, offset=o.offset, yaw=o.yaw)
    assert cache.get("place", up).s_from == up.s_detect  # detected further upstream: rebuilt for it
    assert cache.get("place", o).s_from == up.s_detect  # and that one serves the first


@pytest.mark.parametrize("kind", ["ur5", "irb120", "matched", "matched-ruckig"])
def test_models_built_together_equal_each_built_alone(kind, monkeypatch):
    """PickModel.many (the classes' grid IK, approach times and carries in one call each, as
    simulate builds the coming detections' models) gives every class the rows it gets alone,
    bitwise; classes from another start state go in their own group. The stacked calls are the
    ones taken: one closed-form IK call for every class's grid, velocity-matched one slack batch
    for several curves."""
    from intercept.models.hold_limits import CurveLimits
    from intercept.models.pick import PickModel

    sc = cell("matched") if kind.startswith("matched") else cell(kind)
    if kind == "matched-ruckig":  # jerk-limited: the screened holds, Ruckig's carries
        sc = sc.replace(timing="ruckig")
    cache = ModelCache(sc)
    objs = poisson_arrivals(sc, rate=1.0, count=4 if kind == "matched-ruckig" else 6, seed=2,
                            offset_spread=0.2, yaw_spread=0.6)
    starts = ["place", "initial"] * len(objs)
    scs = [cache.start_scenario(st, o) for st, o in zip(starts, objs)]
    s_from = [o.s_detect if i % 3 else None for i, o in enumerate(objs)]
    solver = sc.robot.analytic_ik
    ik_calls, slack_rows = [], []
    real_ik, real_slacks = solver.solve_flat, CurveLimits._va_slacks
    monkeypatch.setattr(solver, "solve_flat", lambda P: ik_calls.append(len(P)) or real_ik(P))
    monkeypatch.setattr(CurveLimits, "_va_slacks", lambda self, Q, **k: slack_rows.append(len(Q)) or real_slacks(self, Q, **k))
    together = PickModel.many(scs, sc.place, sc.cell.release_time, s_from=s_from)
    monkeypatch.undo()
    assert ik_calls[0] == sum(len(m.nodes) for m in together)  # every class's grid poses in one call
    if kind == "matched":
        per_curve = max(len(cl._slack_rows) for m in together for cl in m.holds._curves.values() if cl is not None)
        assert max(slack_rows) > per_curve  # the node slacks of several curves in one batch
    fields = ("nodes", "s", "targets", "labels", "dcodes", "D", "C", "node", "q_hold", "qd_hold", "g", "f")
    for m, s2, sf in zip(together, scs, s_from):
        alone = PickModel(s2, sc.place, sc.cell.release_time, s_from=sf)
        assert len(alone) > 0 and m.evaluations == alone.evaluations
        for name in fields:
            np.testing.assert_array_equal(getattr(m, name), getattr(alone, name), err_msg=name)
        assert m._f_min == alone._f_min and m._f_arg == alone._f_arg and m._s_arg == alone._s_arg
        if m.holds is not None:  # the hold limits' curves, their node slacks filled in one batch
            assert set(m.holds._curves) == set(alone.holds._curves)
            for lab, cl in m.holds._curves.items():
                if cl is not None:
                    np.testing.assert_array_equal(cl.slack, alone.holds._curves[lab].slack)
    if kind == "ur5":
        from intercept.exceptions import InvalidInput

        with pytest.raises(InvalidInput, match="s_from has 2 entries for 1 scenarios"):
            PickModel.many(scs[:1], sc.place, s_from=[0.0, 0.0])


def test_a_model_built_for_a_detection_point_refuses_starts_before_it():
    from intercept.exceptions import InvalidInput

    sc = cell("ur5")
    o = poisson_arrivals(sc, rate=1.0, count=1, seed=1, offset_spread=0.2)[0]
    m = ModelCache(sc).get("place", o)
    c2 = o.t_detect - o.s_detect / sc.conveyor.speed
    assert math.isfinite(m.finish(c2, o.t_detect))
    for query in (m.finish, m.earliest, lambda c, t: m.best_row(c, t, "cycle")):
        with pytest.raises(InvalidInput, match=r"a start at t = .* comes before the detection"):
            query(c2, o.t_detect - 0.01)


def test_a_class_rebuilt_for_an_upstream_detection_refuses_what_was_refused():
    """One model per class: rebuilt for an object detected further upstream, it drops the
    catches the execution check refused for the model it replaces; a small cache builds each
    class about once (the look-ahead no larger than the cache), with the same records."""
    sc = cell("ur5")
    c1, s0 = 1.0 / sc.conveyor.speed, sc.conveyor.s_min
    cache = ModelCache(sc)
    a = ConveyedObject(s0 + 0.2, 0.0, offset=0.05, yaw=0.1)
    m1 = cache.get("place", a)
    row = m1.best_row(a.t_detect - a.s_detect * c1, 0.0, "cycle")
    key = (int(m1.node[row]), int(m1.labels[row]), int(m1.dcodes[row]))
    m1.drop(row)
    assert key in m1.dropped and key not in set(zip(m1.node.tolist(), m1.labels.tolist(), m1.dcodes.tolist()))
    m2 = cache.get("place", ConveyedObject(s0, 1.0, offset=0.05, yaw=0.1))
    assert m2 is not m1 and m2.s_from == s0 and key in m2.dropped
    assert key not in set(zip(m2.node.tolist(), m2.labels.tolist(), m2.dcodes.tolist()))
    assert cache.get("place", a) is m2  # the class's one model serves the first object too

    objs = poisson_arrivals(sc, rate=1.0, count=40, seed=3, offset_spread=0.2, yaw_spread=0.6)
    ref = simulate(sc, objs, policy="cycle", cache=ModelCache(sc))
    small = ModelCache(sc, size=8)
    assert simulate(sc, objs, policy="cycle", cache=small).records == ref.records
    assert small.built <= 45  # 40 classes (was ~300: a look-ahead of 16 evicted from 8)
