"""The model of t_r between known points (``models/dip.py``) that rules out or locates a dip of
t_o - t_r narrower than the table, against independent references: Ruckig's own durations,
dense sampling of t_r along each curve, and the evaluation counts of the search benchmark.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import ruckig

from intercept import Scenario, plan
from intercept.models.dip import second_order_time, third_order_rest_time

from reference import reference
from reference_checks import assert_plan

ROOT = Path(__file__).resolve().parent.parent


def _ruckig_1dof(p, v0, v, a, j):
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity = [0.0], [v0]
    inp.target_position = [p]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [v], [a], [j]
    traj = ruckig.Trajectory(1)
    assert ruckig.Ruckig(1).calculate(inp, traj) in (ruckig.Result.Working, ruckig.Result.Finished)
    return traj.duration


def test_rest_to_rest_time_with_jerk_equals_ruckigs():
    rng = np.random.default_rng(3)
    for _ in range(400):
        d = rng.uniform(0, 5) * rng.choice([1.0, 1e-2, 1e-4])
        v, a, j = rng.uniform(0.2, 4), rng.uniform(0.5, 20), rng.uniform(2, 500)
        t = third_order_rest_time(np.array([d]), np.array([v]), np.array([a]), np.array([j]))[0]
        assert t == pytest.approx(_ruckig_1dof(d, 0.0, v, a, j), rel=1e-12, abs=1e-12)
    # unlimited jerk: the trapezoid (2 sqrt(d/a) below v^2/a, d/v + v/a above)
    t = third_order_rest_time(np.array([0.0, 0.1, 3.0]), np.ones(3), np.full(3, 2.0), np.full(3, np.inf))
    assert t == pytest.approx([0.0, 2 * np.sqrt(0.05), 3.0 + 0.5], rel=1e-15)


def test_second_order_time_from_a_moving_start_equals_ruckig_without_jerk_limit():
    rng = np.random.default_rng(4)
    for _ in range(400):
        p, v, a = rng.uniform(-3, 3), rng.uniform(0.2, 4), rng.uniform(0.5, 20)
        v0 = rng.uniform(-v, v)
        sign = -1.0 if v0 < 0 else 1.0
        t = second_order_time(np.array([p * sign]), np.array([abs(v0)]), np.array([v]), np.array([a]))[0]
        assert t == pytest.approx(_ruckig_1dof(p, v0, v, a, 1e9), abs=1e-6)


def _scenarios():
    out = [Scenario.preset(n) for n in ("front-center", "rear-center-any-branch", "front-begin", "rear-center")]
    out += [s.replace(timing="ruckig") for s in out[:2]]
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_search

    out += bench_search.variants(12, 8)[-12:]
    return out


@pytest.mark.parametrize("sc", _scenarios(), ids=lambda s: f"{s.name}-{s.to_dict()['timing']}")
def test_the_bound_is_above_t_o_minus_t_r_on_every_cell_and_finds_the_dip_start(sc):
    """For each table cell of each piece (every third), t_o placed so that the dense maximum of
    t_o - t_r over the cell is -1 ms: the bound is above it; placed at +1 ms: the bound's point is
    admissible or the bound still above, and its dip start lies within 20 um of the dense one."""
    am = sc.arrival_model
    table, _ = am.table()
    s = table.s_list
    c1, _ = sc.object_line
    checked = 0
    for pc in table.pieces:
        if pc.island or pc.last - pc.first < 2:
            continue
        for i in range(pc.first, pc.last, 3):
            trio = (s[i - 1], s[i], s[i + 1]) if i > pc.first else (s[i], s[i + 1], s[i + 2])
            a, b = s[i], s[i + 1]
            xs = np.linspace(a, b, 401)
            tr = np.array([am.arrival_on(float(x), pc.key).time for x in xs])
            if not np.all(np.isfinite(tr)):
                continue
            h = c1 * xs - tr
            for top in (-1e-3, 1e-3):
                c2 = top - float(np.max(h))
                est = am.dip_bound(table, pc.key, trio, a, b, c1, c2)
                assert est is not None
                x, bound, start = est
                assert bound >= top - 1e-12, (pc.key, a, b, bound, top)
                if top > 0:
                    first = xs[np.argmax(h + c2 >= 0)]
                    if start is not None and first > a:
                        assert abs(start - first) <= 2e-5 + (b - a) / 400, (pc.key, a, start, first)
            checked += 1
    assert checked >= 3


def test_the_search_benchmark_figures_of_the_default_method():
    """bench_search's set (presets, presets under Ruckig, 100 seeded variants): a new object on a
    built table costs at most 8 evaluations of t_r and 3 on average (issue 8's figures), the
    golden-section dip searches (~28 evaluations each) no longer run on these cases."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import bench_search

    totals = []
    for sc in bench_search.variants(100, 8):
        plan(sc)
        sol = plan(sc.replace())
        totals.append(sol.evaluations - sol.details.get("table_evaluations", 0))
    assert max(totals) <= 8 and np.mean(totals) <= 3.0, (max(totals), np.mean(totals))


CUSP = {"name": "cusp", "robot": "ur5",
        "q0": [-0.2449982073143534, -0.8653193145659985, 1.4931769972881597, -2.1986540095170577,
               -1.5707963267948968, -1.5707963264024096],
        "t_now": 0.0,
        "conveyor": {"origin": [-0.45, 0.0, 0.0], "direction": [-0.9701375171480479, 0.2425555561553293, 0.0],
                     "speed": 0.8, "window": [-0.4, 0.4], "grasp_height": 0.1, "grasp_yaw": 0.0},
        "object": {"s_detect": -0.7, "t_detect": -1.1871678932188132},
        "swivel": "any", "branch": "start", "timing": "trapezoid"}


def _dense_first(sc, n=200001):
    lo = max(sc.object_position(sc.t_now), sc.conveyor.s_min)
    xs = np.linspace(lo, sc.conveyor.s_max, n)
    c1, c2 = sc.object_line
    ok = np.nonzero(sc.robot_arrival_times(xs) <= c1 * xs + c2)[0]
    return (float(xs[ok[0]]), float(c1 * xs[ok[0]] + c2)) if ok.size else None


@pytest.mark.parametrize("timing", ["trapezoid", "ruckig"])
def test_a_dip_at_the_start_pose_cusp_is_found(timing):
    """A review's case: the start pose is the grasp pose at s* = 0.2511 (base 1e-6 rad off), so
    every joint's time is 2 sqrt(d / a) near s* and t_o - t_r has a cusp-shaped peak ~1 um wide
    between samples of the model; a bound from the samples' values and their differences missed
    it (no solution). The bound over each interval's travel range keeps it."""
    sc = Scenario.from_dict({**CUSP, "timing": timing})
    dense = _dense_first(sc)
    sol = plan(sc)
    assert_plan(sc, sol, n=201)  # the answer under the reference's t_r (its own IK and timing)
    if dense is None:
        assert not sol.found or sol.catch_time <= sc.object_arrival_time(sol.s) + 1e-12
        return
    # the dense scan's point (on a peak ~1 um wide) is admissible under the reference too
    ref = reference(sc)
    assert ref.time(dense[0]) <= ref.object_time(dense[0]) + 1e-9
    assert sol.found, sol.message
    assert sol.catch_time <= dense[1] + 1e-4


def test_an_uneven_trio_is_not_trusted():
    """A review's case: three points spaced 0.3 mm and 30 mm apart; the Hermite miss at the
    middle point understates the error of the halves there (t^2 (1 - t)^2 near an end), and the
    bound came out below a +1e-7 s peak of t_o - t_r. Such trios give no model (the golden
    search decides); an evenly spaced trio over the same cell bounds the peak."""
    D = {"name": "uneven-trio", "robot": "ur5",
         "q0": [1.8016773712644205, -0.4345113969246425, 2.5000917191617082, -3.6363766490319613,
                -1.5707963267948968, -0.34285741345433823], "t_now": 0.0,
         "conveyor": {"origin": [0.15300981345036752, -0.0912338945763178, -0.25943788483556357],
                      "direction": [0.11978953951692208, -0.9927993081294546, 0.0], "speed": 0.9544192659404614,
                      "window": [-0.3893610351028661, 0.3893610351028661], "grasp_height": 0.1,
                      "grasp_yaw": -1.1171357616173823},
         "object": {"s_detect": -0.7, "t_detect": 0.783935063955128}, "swivel": "ccw", "branch": "any",
         "timing": "trapezoid"}
    sc = Scenario.from_dict(D)
    am = sc.arrival_model
    table, _ = am.table()
    key = (3, "ccw")
    trio = (-0.35970969473734016, -0.3594101862487995, -0.3294593373947329)
    a, b = trio[1], trio[2]
    c1, c2 = sc.object_line
    xs = np.linspace(a, b, 20001)
    peak = float(np.max(c1 * xs + c2 - np.array([am.arrival_on(float(x), key).time for x in xs])))
    assert peak > 0.0
    assert am.dip_bound(table, key, trio, a, b, c1, c2) is None
    est = am.dip_bound(table, key, (2 * a - b, a, b), a, b, c1, c2)
    assert est is not None and est[1] >= peak
