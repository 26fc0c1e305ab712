"""The Solution a plan returns: at a belt point (the record of the curve searched, or an NLP's
own numbers), or none (the reason said)."""

from __future__ import annotations

import time

import numpy as np

from intercept.models.scenario import Scenario

from .solution import Mode, Solution, Status

__all__ = ["_solution_at", "_no_solution"]


def _solution_at(scenario: Scenario, s: float, mode: Mode, *, method, evaluations, iterations, t0, window, message, details,
                 q=None, catch_time=None, robot_arrival=None, swivel=None, arrival=None, branch=None) -> Solution:
    """An INTERCEPT solution at belt coordinate ``s``; the joint target, catch time, robot
    arrival and swivel default to ``arrival`` (the record of the curve searched) or the
    scenario's own t_r at ``s`` (an NLP passes its own)."""
    arr = arrival
    if arr is None and (q is None or robot_arrival is None):
        arr = scenario.robot_arrival(s)
    t_o = scenario.object_arrival_time(s)
    q = np.array(arr.q if q is None else q, dtype=float)
    q.setflags(write=False)
    pos = scenario.robot.tool_position(q)
    pos.setflags(write=False)
    t_r = arr.time if robot_arrival is None else robot_arrival
    return Solution(
        status=Status.INTERCEPT,
        mode=mode,
        s=float(s),
        catch_time=max(t_r, t_o) if catch_time is None else catch_time,
        position=pos,
        q=q,
        robot_arrival=t_r,
        object_arrival=t_o,
        swivel=arr.swivel if swivel is None else swivel,
        evaluations=evaluations,
        method=method,
        solve_time_s=time.perf_counter() - t0,
        window=window,
        iterations=iterations,
        message=message,
        details=details,
        branch=(arr.branch if arr is not None else None) if branch is None else branch,
        scenario=scenario,
    )


def _no_solution(method, t0, window, message, evaluations=0, iterations=0, details=None) -> Solution:
    return Solution(
        status=Status.NO_SOLUTION, mode=None, s=None, catch_time=None, position=None, q=None,
        robot_arrival=None, object_arrival=None, swivel=None, evaluations=evaluations, method=method,
        solve_time_s=time.perf_counter() - t0, window=window, iterations=iterations, message=message,
        details=details or {},
    )
