"""The fast paths of a stream's velocity-matched pick models against the sampled and called
references they replace: the hold certified by the located hold limits of its IK curve against
the hold sampled every 4 ms (`hold_path`) and a dense 0.25 mm walk of the same IK curve; the
hold's end state against the sampled hold's last sample; the carry from a moving state in
closed form against the timing law (Ruckig); an object's grasp line against the validated
Conveyor; the executed catch's closed-form approach check against Ruckig's trajectory."""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

from intercept import Scenario
from intercept.models.cell import (
    carry_duration,
    lateral_direction,
    moving_carry_duration,
    moving_carry_durations,
    object_conveyor,
)
from intercept.models.pick import PickModel
from intercept.models.tracking import hold_path, tracking_states
from intercept.models.trajectory import matched_approach
from intercept.stream import ModelCache, poisson_arrivals, simulate

TWO_PI = 2.0 * math.pi


def _root():
    from pathlib import Path

    return Path(__file__).resolve().parent.parent


@functools.lru_cache(maxsize=None)
def matched(robot: str) -> Scenario:
    sc = (Scenario.preset("front-center") if robot == "ur5"
          else Scenario.from_file(_root() / "examples" / "irb120-belt.json"))
    return sc.replace(catch="velocity-matched", grasp_hold=0.2)


def _class_model(sc: Scenario, offset: float, yaw: float) -> PickModel:
    cls = sc.replace(conveyor=object_conveyor(sc.conveyor, offset, yaw), q0=sc.place, v0=None, t_now=0.0, cell=None)
    return PickModel(cls, sc.place)


def _dense_hold_ok(sc: Scenario, q, label: int, s: float, hold: float, step: float = 2.5e-4) -> bool:
    """The hold walked on the catch configuration's own IK every ``step`` [m] (the 2*pi
    representative continued from ``q``): positions, |qd| and |qdd| within the limits."""
    robot, conv = sc.robot, sc.conveyor
    end = s + conv.speed * hold
    if end > conv.s_max + 1e-12:
        return False
    xs = np.linspace(s, end, max(2, int(math.ceil((end - s) / step)) + 1))
    Q, L, own = sc.ik.solve_flat(xs[1:])
    rev = np.asarray(robot.revolute, dtype=bool)
    path = [np.asarray(q, dtype=float)]
    for k in range(len(xs) - 1):
        sel = np.nonzero((own == k) & (L == label))[0]
        if not len(sel):
            return False
        raw = Q[sel[0]]
        nxt = np.where(rev, raw + TWO_PI * np.round((path[-1] - raw) / TWO_PI), raw)
        if np.max(np.abs(nxt - path[-1])) > 0.25:  # a jump: the branch is not followed
            return False
        path.append(nxt)
    P = np.array(path)
    QD, QDD = tracking_states(robot, conv, P)
    with np.errstate(invalid="ignore"):
        return bool(np.all((P >= robot.q_lower) & (P <= robot.q_upper))
                    and np.all(np.abs(QD) <= robot.v_max) and np.all(np.abs(QDD) <= robot.a_max))


@pytest.mark.parametrize("robot", ["ur5", "irb120"])
def test_the_certified_hold_agrees_with_the_sampled_and_the_dense_check(robot):
    sc = matched(robot)
    hold = sc.grasp_hold
    rng = np.random.default_rng(3)
    spread = 0.3 if robot == "ur5" else 0.2
    counts = {"both": 0, "neither": 0, "sampled only": 0}
    for c in range(4):
        offset, yaw = float(rng.uniform(-spread / 2, spread / 2)), float(rng.uniform(-0.3, 0.3))
        m = _class_model(sc, offset, yaw)
        cls, hc = m.scenario, m.holds
        assert hc is not None
        conv = cls.conveyor
        for x in rng.uniform(conv.s_min, conv.s_max - conv.speed * hold, 60 if robot == "ur5" else 45):
            for qs, label in cls.ik.solve_list(float(x)):
                q = np.asarray(qs, dtype=float)
                # a representative other than the raw one where the limits allow (its position limits differ)
                shift = np.where(np.asarray(cls.robot.revolute) & (q + TWO_PI <= cls.robot.q_upper), TWO_PI, 0.0)
                for target in (q, q + shift * (rng.random(q.size) < 0.3)):
                    cert = hc.certified(float(x), target, label)
                    why, samples = hold_path(cls, target, label, float(x), hold)
                    if cert:
                        counts["both"] += 1
                        # certified: the sampled check passes, and the end state is its last sample
                        assert why == "", (x, label, why)
                        qh, qdh = hc.end_state(float(x), target, label)
                        assert np.max(np.abs(qh - samples[1][-1])) < 1e-9
                        assert np.max(np.abs(qdh - samples[2][-1])) < 1e-9
                        QH, QDH = hc.end_states(np.array([x]), target[None, :], np.array([label]), np.array([0]))
                        assert np.max(np.abs(QH[0] - qh)) < 1e-12 and np.max(np.abs(QDH[0] - qdh)) < 1e-12
                    elif why:
                        counts["neither"] += 1
                    else:
                        # refused by the located limits, passed at 4 ms samples: a violation
                        # between the samples the dense walk finds, or the catch within 1e-6 m of
                        # a limit's located end
                        counts["sampled only"] += 1
                        spans = hc.curve(label).allowed_for(float(x), target, hc.travel, conv.s_max)
                        near_edge = any(min(abs(x - u), abs(x - w)) < 1e-6 for u, w in spans)
                        assert near_edge or not _dense_hold_ok(cls, target, label, float(x), hold), (x, label)
    assert counts["both"] > 50 and counts["neither"] > 50, counts
    assert counts["sampled only"] <= 0.05 * counts["both"], counts


@pytest.mark.parametrize("robot", ["ur5", "irb120"])
def test_the_grid_holds_are_certified_and_their_carries_are_the_laws(robot):
    """Every candidate of a velocity-matched pick model: its hold passes the 4 ms check and ends
    where that check's last sample is, and its carry is the timing law's from that state."""
    sc = matched(robot)
    rng = np.random.default_rng(11)
    m = _class_model(sc, float(rng.uniform(-0.1, 0.1)), float(rng.uniform(-0.3, 0.3)))
    cls, law = m.scenario, m.law
    assert len(m) > 20
    for row in rng.choice(len(m), size=min(40, len(m)), replace=False).tolist():
        p = m.point(row)
        why, samples = hold_path(cls, p.q, p.key[0], p.s, m.hold)
        assert why == ""
        assert np.max(np.abs(p.q_hold - samples[1][-1])) < 1e-9
        assert np.max(np.abs(p.qd_hold - samples[2][-1])) < 1e-9
        ref = carry_duration(law, samples[1][-1], m.place, samples[2][-1], cls.robot)
        assert p.carry == pytest.approx(ref, abs=1e-9)


@pytest.mark.parametrize("robot", ["ur5", "irb120"])
def test_the_closed_form_carry_from_a_moving_state_is_the_laws(robot):
    sc = matched(robot)
    law, r = sc.arrival_model.timing, sc.robot
    rng = np.random.default_rng(5)
    n = 600
    Q = rng.uniform(r.q_lower, r.q_upper, (n, r.nq))
    V = rng.uniform(-1.0, 1.0, (n, r.nq)) * r.v_max
    ref = np.array([carry_duration(law, q, sc.place, v, r) for q, v in zip(Q, V)])
    vec = moving_carry_durations(law, Q, V, sc.place, r)
    one = np.array([moving_carry_duration(law, q, v, sc.place, r) for q, v in zip(Q, V)])
    fin = np.isfinite(ref)
    assert 0 < fin.sum() < n  # some motions leave the position limits on the way
    for got in (vec, one):
        assert np.array_equal(np.isfinite(got), fin)
        assert np.max(np.abs(got[fin] - ref[fin])) < 1e-9
    V[0, 0] = 1.5 * r.v_max[0]  # beyond the velocity limit: no carry
    assert moving_carry_durations(law, Q[:1], V[:1], sc.place, r)[0] == math.inf


def test_an_objects_grasp_line_is_the_validated_conveyors():
    base = Scenario.preset("front-center").conveyor
    rng = np.random.default_rng(2)
    for _ in range(300):
        a = rng.uniform(-math.pi, math.pi)
        conv = dataclasses.replace(base, direction=[math.cos(a), math.sin(a), 0.0], grasp_yaw=float(rng.uniform(-3, 3)))
        offset, yaw = float(rng.uniform(-0.5, 0.5)), float(rng.uniform(-3, 3))
        got = object_conveyor(conv, offset, yaw)
        ref = dataclasses.replace(conv, origin=conv.origin + offset * lateral_direction(conv),
                                  grasp_yaw=conv.grasp_yaw + yaw)
        if abs(conv.grasp_yaw + yaw) > 2 * math.pi:
            continue
        assert np.array_equal(got.direction, conv.direction)  # the belt's own direction
        assert np.array_equal(got.origin, ref.origin) and got.grasp_yaw == ref.grasp_yaw
        assert (got.speed, got.s_min, got.s_max, got.grasp_height) == (ref.speed, ref.s_min, ref.s_max, ref.grasp_height)
        assert np.max(np.abs(got._rotation - ref._rotation)) < 1e-15
        assert not got.origin.flags.writeable and not got._rotation.flags.writeable
    from intercept.exceptions import InvalidScenario

    with pytest.raises(InvalidScenario, match="grasp_yaw"):
        object_conveyor(base, 0.0, 7.0)


def test_the_executed_catches_approach_check_agrees_with_ruckig():
    """The closed-form check of the stretched approach (what a decision runs) against
    Ruckig's trajectory stretched to the same catch (what the whole-run trajectory executes)."""
    sc = matched("ur5")
    objs = poisson_arrivals(sc, rate=1.0, count=30, seed=4, offset_spread=0.3, yaw_spread=0.6)
    run = simulate(sc, objs, policy="cycle", cache=ModelCache(sc), progress=False)
    assert run.summary["picked"] > 10 and run.summary["rejected_by_check"] == 0
    for c in run.cycles:
        start = c["start_scenario"]
        traj, delay, why, qd = matched_approach(start, np.asarray(c["q"]), c["catch_time"] - c["t0"])
        assert why == "" and traj is not None
        assert c["delay"] == pytest.approx(delay, abs=1e-9)
        assert np.max(np.abs(np.asarray(c["qd_catch"]) - qd)) < 1e-9


def test_under_jerk_limits_the_holds_are_sampled_and_every_pick_passes_the_sampled_check():
    """Ruckig's jerk limits: no certification (the jerk between samples needs the walk); the
    models screen their holds, every executed one is sampled with the jerk, and it passes."""
    sc = Scenario.preset("front-center").replace(catch="velocity-matched", grasp_hold=0.2, timing="ruckig")
    objs = poisson_arrivals(sc, rate=0.7, count=6, seed=1, offset_spread=0.2, yaw_spread=0.4)
    cache = ModelCache(sc)
    run = simulate(sc, objs, policy="cycle", cache=cache, progress=False)
    assert run.summary["picked"] >= 2 and run.summary["rejected_by_check"] == 0
    assert cache.get("place", objs[0]).holds is None
    for c in run.cycles:
        start = c["start_scenario"]
        why, samples = hold_path(start, np.asarray(c["q"]), _label(start, c), c["s"], sc.grasp_hold, sc.robot.j_max)
        assert why == ""
        assert np.max(np.abs(samples[1][-1] - c["q_hold"])) < 1e-9


def _label(start: Scenario, cycle: dict) -> int:
    """The IK label of a cycle's catch configuration (its raw solution at the catch point)."""
    q = np.asarray(cycle["q"])
    for qs, lab in start.ik.solve_list(float(cycle["s"])):
        d = np.asarray(qs) - q
        d = np.where(np.asarray(start.robot.revolute), d - TWO_PI * np.round(d / TWO_PI), d)
        if np.max(np.abs(d)) < 1e-9:
            return lab
    raise AssertionError("no IK solution is the catch configuration")


@pytest.mark.parametrize("robot", ["ur5", "irb120"])
def test_a_hold_ending_at_the_windows_end_is_certified_as_sampled(robot):
    """The grid node whose hold ends at the window's end (to rounding: s + v hold may exceed
    s_max by 1e-16 m): certified exactly where the 4 ms check passes (its 1e-12 m tolerance)."""
    sc = matched(robot)
    m = _class_model(sc, 0.0, 0.0)
    cls, hc, conv = m.scenario, m.holds, m.scenario.conveyor
    k = int(np.argmin(np.abs(m.nodes + conv.speed * m.hold - conv.s_max)))
    x = float(m.nodes[k])
    assert abs(x + conv.speed * m.hold - conv.s_max) < 1e-12
    seen = 0
    for qs, label in cls.ik.solve_list(x):
        q = np.asarray(qs, dtype=float)
        why, _ = hold_path(cls, q, label, x, m.hold)
        assert hc.certified(x, q, label) == (why == ""), (label, why)
        assert bool(hc.certified_rows(np.array([x]), q[None, :], np.array([label]))[0]) == (why == "")
        seen += why == ""
    assert seen, "no hold at the window's end to test"
