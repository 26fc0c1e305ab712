"""The hold limits along the IK curves (models/hold_limits.py) against an independent hold walk.

:class:`~intercept.models.hold_limits.CurveLimits` says, per curve and 2*pi representative, at
which catch points a hold of ``grasp_hold`` seconds stays within every limit. The reference
(tests/reference.py: its own IK by Newton steps on the moving grasp pose, ``qd = J^+ v`` from
Pinocchio's Jacobian, ``qdd`` by differences, limits checked every 4 ms) must find each allowed
catch's hold clear, and each catch well inside a refused stretch violating something.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from intercept import Scenario, plan
from intercept.models.hold_limits import CurveLimits, merge
from intercept.models.random_scenarios import random_scenarios
from reference import reference

HOLD = 0.2


def _scenarios(seed: int, count: int) -> list:
    out = []
    rng = np.random.default_rng(seed)
    for d in random_scenarios(seed, count):
        c = d["conveyor"]
        d = dict(d, catch="velocity-matched", grasp_hold=HOLD)
        d["object"] = {"s_detect": c["window"][0] - c["speed"] * float(rng.uniform(0.8, 3.0)), "t_detect": 0.0}
        out.append(Scenario.from_dict(d))
    return [Scenario.preset("front-center").replace(catch="velocity-matched", grasp_hold=HOLD),
            Scenario.preset("rear-center-any-branch").replace(catch="velocity-matched", grasp_hold=HOLD)] + out


def _inside(x: float, spans: list, margin: float) -> bool:
    return any(u + margin <= x <= w - margin for u, w in spans)


def test_merge():
    assert merge([(3, 4), (0, 2), (1, 1.5), (2, 2.5)]) == [(0, 2.5), (3, 4)]
    assert merge([]) == []


@pytest.mark.parametrize("seed", [31, 32])
def test_allowed_catches_have_a_clear_hold_and_refused_ones_do_not(seed):
    checked_ok = checked_bad = 0
    for sc in _scenarios(seed, 6):
        ref = reference(sc)
        am = sc.arrival_model
        table, _ = am.table()
        conv = sc.conveyor
        travel = conv.speed * HOLD
        for key in sorted({pc.key for pc in table.pieces})[:4]:
            cl = CurveLimits(sc.robot, conv, am.backend, key[0], table.s, table.raws[key])
            T = table.targets[key]
            for i in range(0, len(table.s), 7):
                if not np.all(np.isfinite(T[i])):
                    continue
                x = float(table.s[i])
                spans = cl.allowed_for(x, T[i], travel, conv.s_max)
                if _inside(x, spans, 1e-6):
                    why = ref.hold_violation(T[i], x, HOLD)
                    assert why == "", (sc.name, key, x, why, spans)
                    checked_ok += 1
                elif not _inside(x, [(u - 2e-3, w + 2e-3) for u, w in spans], 0.0):
                    why = ref.hold_violation(T[i], x, HOLD)
                    assert why != "", (sc.name, key, x, spans)
                    checked_bad += 1
    assert checked_ok >= 20 and checked_bad >= 5


def test_hold_limits_are_kept_per_robot_and_belt():
    """A new start state, object or hold reuses the curve's limits (no second walk)."""
    from intercept.models.hold_limits import curve_limits

    sc = Scenario.preset("front-center").replace(catch="velocity-matched", grasp_hold=HOLD)
    sol = plan(sc)
    assert sol.found
    am = sc.arrival_model
    table, _ = am.table()
    key = tuple(sol.details["curve_key"])
    cl = curve_limits(sc.robot, sc.conveyor, am.backend, key[0], table.s, table.raws[key])
    q0 = np.array(sc.q0) + 0.05
    other = sc.replace(q0=q0, grasp_hold=0.1)
    assert plan(other).found
    t2, _ = other.arrival_model.table()
    assert curve_limits(sc.robot, sc.conveyor, am.backend, key[0], t2.s, t2.raws[key]) is cl
    assert math.isclose(cl.s[-1], sc.conveyor.s_max)
