"""The catch is one instant: the robot is not late at the answer (issue 21, item 8).

A search stops within ``tol`` of ``t_o = t_r``, on either side. An answer where the robot would
arrive after the object has passed ``s`` is moved on along its curve to where it is not late, so
``robot_arrival <= object_arrival == catch_time`` to 1e-12 s and ``s`` is the object's position at
``catch_time``; on seeded detections and start times of every preset, every method.
"""

from __future__ import annotations

import numpy as np
import pytest

from intercept import ConveyedObject, Scenario, plan

PRESETS = ["front-begin", "front-center", "front-end", "rear-center", "rear-center-cw", "rear-center-ccw",
           "rear-center-any-branch"]


@pytest.mark.parametrize("catch", ["at-rest", "velocity-matched"])
def test_the_robot_is_never_late_at_the_answer(catch):
    rng = np.random.default_rng(11)
    moved = found = 0
    for name in PRESETS:
        base = Scenario.preset(name).replace(catch=catch)
        for _ in range(6):
            sc = base.replace(obj=ConveyedObject(base.obj.s_detect + float(rng.uniform(-0.2, 0.2)),
                                                 base.obj.t_detect + float(rng.uniform(0.0, 0.3))),
                              t_now=float(rng.uniform(0.0, 0.1)))
            for method in ("newton", "improved", "bisection"):
                sol = plan(sc, method=method)
                if not sol.found:
                    continue
                found += 1
                t_o = sc.object_arrival_time(sol.s)  # the object's own clock at the answer
                assert sol.object_arrival == t_o == sol.catch_time, (name, method)
                assert sol.robot_arrival <= sol.catch_time, (name, method, sol.robot_arrival - sol.catch_time)
                early = sol.details.get("earliest_arrival", sol.robot_arrival)
                assert early <= sol.catch_time
                assert sol.catch_time - early <= 1e-4 + 1e-12 or sol.mode.value == "waiting"
                moved += bool(sol.details.get("meeting_evaluations"))
                # the robot's own time at the target, from the model
                assert sc.robot_arrival_time(sol.s) <= sol.catch_time + 1e-12
    assert found >= 60 and moved >= 5  # answers were late before the move, and were moved
