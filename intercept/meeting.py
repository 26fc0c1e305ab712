"""After the search: the exact meeting (an answer up to tol late moved on along its curve to where
the robot is not late) and the velocity-matched catch rule (the approach stretched to the catch
time, the hold certified by the hold limits of its curve or checked at its samples)."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from intercept.models.scenario import Scenario
from intercept.search.roots import nonnegative_end

from .answers import _no_solution, _solution_at
from .solution import Solution

__all__ = ["_met", "_catch_rule", "_meet_exactly", "MATCHED_FTOL", "MATCHED_AIM", "MATCHED_EARLY"]

#: [s]: how early a velocity-matched robot may reach the grasp state at a late search answer moved
#: on (its approach is stretched by it, so it meets the object exactly either way; the catch is then
#: within about this much of the exact first meeting). 1e-9 s takes one Newton step with dt_r/ds
#: where 1e-12 s took two (benchmarks/bench_plan.py: 0.87 against 1.52 evaluations per further
#: object on front-center).
MATCHED_FTOL = 1e-9

#: [s]: the g = t_o - t_r the search's Newton steps aim at under the velocity-matched rule (a
#: little early rather than a little late: an early answer needs no meeting step; the catch then
#: lies at most 2 * MATCHED_AIM after the step aimed at 0).
MATCHED_AIM = 2e-7

#: [s]: how early a velocity-matched search answer may be (the robot reaches the grasp state before
#: the object by at most this, its approach stretched): an earlier one takes one more Newton step
#: (as the paper's tol would not), so the catch stays within about this of the first meeting.
MATCHED_EARLY = 1e-6


def _met(scenario: Scenario, sol: Solution, t0: float) -> Solution:
    """An at-rest search answer where the robot is late by at most tol, moved on along its curve
    to where it is not (:func:`_meet_exactly`): ``robot_arrival <= object_arrival == catch_time``,
    so ``s``, ``q`` and ``catch_time`` describe one instant."""
    if not (sol.found and sol.robot_arrival > sol.object_arrival and sol.details.get("curve_key") is not None
            and "nlp_status" not in sol.details):
        return sol
    moved, extra = _meet_exactly(scenario, sol, ftol=float(sol.details.get("tol", 1e-12)))
    if moved is sol:
        return sol
    return replace(moved, evaluations=moved.evaluations + extra, solve_time_s=time.perf_counter() - t0,
                   details={**moved.details, "meeting_evaluations": extra})


def _catch_rule(scenario: Scenario, sol: Solution, t0: float, certified_only: bool = False) -> Solution | None:
    """A catch under the velocity-matched rule: moved on to the exact meeting, the approach
    stretched to the catch time (judged in closed form, else by Ruckig's trajectory with its
    minimum duration), the hold certified by its curve's hold limits, else checked at its samples.
    ``certified_only``: None instead of a refusal or a sampled check (the caller searches on)."""
    from intercept.models.hold import hold_violation
    from intercept.models.trajectory import matched_approach

    if not sol.found:
        return sol
    extra = 0
    if sol.robot_arrival > sol.object_arrival and sol.details.get("curve_key") is not None:
        sol, extra = _meet_exactly(scenario, sol, ftol=MATCHED_FTOL)
    q = np.asarray(sol.q, dtype=float)
    robot = scenario.robot
    quick = None if "nlp_status" in sol.details else scenario.arrival_model.approach_check(q, sol.catch_time - scenario.t_now)
    if quick is not None:  # the closed form judges the approach (a search answer, no jerk limits)
        traj, (delay, why, qd) = None, quick
    else:
        traj, delay, why, qd = matched_approach(scenario, q, sol.catch_time - scenario.t_now)
    if qd is not None:
        if traj is None and sol.details.get("formulation") == "trajectory" and sol.details.get("trajectory") is not None:
            # the NLP's own motion reaches the state within the limits at its nodes (it may where
            # the time-optimal Ruckig motion leaves them: the search's t_r is inf there)
            sol = replace(sol, message=sol.message + f"; its own motion (details['trajectory']) is the approach: {why}")
            delay, why = 0.0, ""
        search = "nlp_status" not in sol.details  # an NLP answer's hold was checked by its judge
        certified = not why and search and _hold_certified(scenario, sol)
        if certified_only and not certified:
            return None  # the caller searches with the hold limits
        if not why and search and not certified:
            # (a search answer inside the hold limits of its curve is certified by them)
            why = hold_violation(robot, scenario.conveyor, q, sol.s, scenario.grasp_hold,
                                 j_max=robot.j_max if scenario.timing == "ruckig" else None)
    if why and certified_only:
        return None
    if why:
        return _no_solution(sol.method, t0, sol.window, f"the {sol.mode.value} catch at s = {sol.s:.6g} m found by "
                            f"{sol.method} is not executable under the velocity-matched rule: {why}; no catch is claimed",
                            sol.evaluations, sol.iterations, {**sol.details, "rejected_catch": sol.to_dict()})
    details = {**sol.details, "catch_rule": "velocity-matched", "earliest_arrival": sol.robot_arrival,
               "start_delay": delay,
               "target_velocity": qd.tolist(), "grasp_hold": scenario.grasp_hold, "meeting_evaluations": extra}
    return replace(sol, robot_arrival=sol.catch_time, details=details, solve_time_s=time.perf_counter() - t0,
                   evaluations=sol.evaluations + extra,
                   message=sol.message + ("; the approach is stretched to meet the object (velocity-matched catch)"
                                          if sol.robot_arrival < sol.catch_time else "; velocity-matched catch"))


def _hold_certified(scenario: Scenario, sol: Solution) -> bool:
    """Is the catch's hold inside the located hold limits of its curve
    (:class:`~intercept.models.hold_limits.CurveLimits`; not under jerk limits, where the walked path
    and its sampled check decide)?"""
    if scenario.grasp_hold <= 0.0:
        return True
    key = sol.details.get("curve_key")
    if scenario.timing == "ruckig" or key is None:
        return False
    from intercept.models.hold_limits import curve_limits

    am = scenario.arrival_model
    table, _ = am.table()
    raw = table.raws.get(tuple(key))
    if raw is None:
        return False
    conv = scenario.conveyor
    cl = curve_limits(scenario.robot, conv, am.backend, int(key[0]), table.s, raw)
    spans = cl.allowed_for(sol.s, sol.q, conv.speed * scenario.grasp_hold, conv.s_max)
    return any(u <= sol.s <= w for u, w in spans)


def _meet_exactly(scenario: Scenario, sol: Solution, ftol: float = 1e-12) -> tuple[Solution, int]:
    """A search answer where the robot is late by at most tol moved on along its curve to where
    it is not late: ``0 <= t_o - t_r <= ftol`` [s] (Newton steps with dt_r/ds aimed just past the
    meeting, else regula falsi, Illinois). A velocity-matched tool must be at the grasp point when
    the object is, its approach stretched by what is left (``ftol`` :data:`MATCHED_FTOL`); an
    at-rest robot may be early by up to the plan's tol and wait. Returns the moved answer and the t_r evaluations it
    cost (the answer unchanged if no such point is found nearby)."""
    am = scenario.arrival_model
    key = tuple(sol.details["curve_key"])
    c1, c2 = scenario.object_line
    n0 = am.evaluations

    steps: list = []  # the points evaluated here (iterates of phase "meeting")

    def g(x):
        before = am.evaluations
        r = am.arrival_on(x, key)
        if am.evaluations > before:
            steps.append([float(x), r.time])
        return (c1 * x + c2 - r.time) if r.reachable else -math.inf, r

    def details():
        d = sol.details
        return {**d, "iterates": list(d.get("iterates", [])) + steps,
                "iterate_phases": list(d.get("iterate_phases", [])) + ["meeting"] * len(steps)}

    a, (ga, _) = sol.s, g(sol.s)
    # Newton steps with dt_r/ds (where the curve has it) aimed just past the meeting point
    x, gx, pos = a, ga, None  # pos: (x, g, record) of a point found not late
    for _ in range(3):
        slope = am.slope_on(x, key)
        if slope is None or not c1 - slope > 0.0 or not math.isfinite(gx):
            break
        aim = 1e-13 + min(0.5 * ftol, 1e-3 * abs(gx))  # just on the admissible side
        x = min(x + (aim - gx) / (c1 - slope), scenario.conveyor.s_max)
        gx, rx = g(x)
        if 0.0 <= gx <= ftol:
            pos = (x, gx, rx)
            break
        if gx > 0.0:
            pos = (x, gx, rx) if pos is None or x < pos[0] else pos
        elif math.isfinite(gx) and x > a:
            a, ga = x, gx
    if pos is not None and (pos[1] <= ftol or a < pos[0]):
        b, gb, rb = pos
        if gb > ftol:
            b, gb, rb = nonnegative_end(g, a, ga, b, gb, ftol=ftol, xtol=1e-15, payload=rb)
        moved = _solution_at(scenario, b, sol.mode, method=sol.method, evaluations=sol.evaluations, iterations=sol.iterations,
                             t0=time.perf_counter() - sol.solve_time_s, window=sol.window, details=details(), arrival=rb,
                             message=sol.message + f"; moved {b - sol.s:.3g} m on to where the robot is not late")
        return moved, am.evaluations - n0
    step = 2.0 * max(-ga, 1e-12) / c1
    b, gb, rb = a, ga, None
    for _ in range(30):
        b = min(a + step, scenario.conveyor.s_max)
        gb, rb = g(b)
        if gb >= 0.0 or b >= scenario.conveyor.s_max:
            break
        a, ga, step = b, gb, 2.0 * step
    if not (gb >= 0.0 and math.isfinite(ga)):
        return sol, am.evaluations - n0
    b, gb, rb = nonnegative_end(g, a, ga, b, gb, ftol=1e-12, xtol=1e-15, payload=rb)
    moved = _solution_at(scenario, b, sol.mode, method=sol.method, evaluations=sol.evaluations, iterations=sol.iterations,
                         t0=time.perf_counter() - sol.solve_time_s, window=sol.window, details=details(), arrival=rb,
                         message=sol.message + f"; moved {b - sol.s:.3g} m on to where the robot is not late")
    return moved, am.evaluations - n0
