"""The exact check of a chosen catch before it is executed, and its cycle's instants.

The pick models choose from their grid and refine with the arrival model's evaluations; what is
executed is checked again here, with the timing law and the motions the controller would run:

* at rest: the approach's minimum time from the start state (the law's own ``duration``) ends
  no later than the object's arrival at the catch point;
* velocity-matched: the approach to the grasp *state* stretched to end exactly at the catch
  (within the joint limits, or started later), judged in closed form by the arrival model's
  ``approach_check`` (an acceleration-limited law), else by Ruckig's trajectory
  (:func:`~intercept.models.trajectory.matched_approach`); the hold inside the tracking window
  and every limit: certified by the located hold limits of its IK curve
  (:class:`~intercept.models.hold_curves.HoldCurves`, as ``plan()`` certifies its catches), else
  (under jerk limits, or outside them) followed on the belt at 4 ms samples
  (:func:`~intercept.models.tracking.hold_path`: the catch configuration's IK along the belt, or
  the walk of :func:`~intercept.models.hold.follow_belt` for a numeric IK, the jerk between
  samples included);
* the carry from the end of the hold to the place at rest has a finite minimum time (from a
  moving state: its fastest motion within the position limits; in closed form for an
  acceleration-limited law).
"""

from __future__ import annotations

import math

import numpy as np

from intercept.models.cell import carry_duration, moving_carry_duration

__all__ = ["check_pick", "EARLY_TOL"]

#: [s] a catch may be late by rounding (the approach ends this much after the object is there).
EARLY_TOL = 1e-9


def check_pick(model, point, c2: float, t: float, scenario, law) -> dict | None:
    """The instants of the cycle of catch ``point`` (a :class:`~intercept.models.pick.PickPoint`
    of ``model``) for an object with line offset ``c2`` [s] starting at ``t`` [s], or None
    where the exact check refuses it (see the module)."""
    start = model.scenario
    robot, conv = start.robot, start.conveyor
    s = point.s
    if not conv.s_min - 1e-12 <= s <= conv.s_max + 1e-12:
        return None
    q = np.asarray(point.q, dtype=float)
    catch = s / conv.speed + c2
    hold = model.hold
    out = {"catch_time": catch, "swivel": _swivel(point, start), "delay": 0.0, "q_hold": None, "qd_hold": None}
    if not model.matched:
        d = float(law.duration(start.q0, q, start.v0))
        if not t + d <= catch + EARLY_TOL:
            return None
        c = carry_duration(law, q, model.place, None, robot)
        out.update(arrival=t + d, approach_time=d)
    else:
        from intercept.models.tracking import hold_path
        from intercept.models.trajectory import matched_approach

        if not catch - t >= point.approach - EARLY_TOL:
            return None
        T = max(catch - t, point.approach)
        quick = model.am.approach_check(q, T)  # closed form (no jerk limits), else Ruckig's trajectory
        if quick is not None:
            delay, why, qd_f = quick
        else:
            traj, delay, why, qd_f = matched_approach(start, q, T)
            why = why or ("" if traj is not None else "no trajectory")
        if why or qd_f is None:
            return None
        holds = model.holds
        if holds is not None and holds.certified(s, q, point.key[0]):
            # certified by the located hold limits of its curve, as plan() certifies: its end state
            st = holds.end_state(s, q, point.key[0])
            if st is None:
                return None
            q_h, qd_h = st
            c = moving_carry_duration(law, q_h, qd_h, model.place, robot)
        else:
            j_max = robot.j_max if start.timing == "ruckig" else None
            why, samples = hold_path(start, q, point.key[0], s, hold, j_max)
            if why:
                return None
            q_h, qd_h = samples[1][-1], samples[2][-1]
            c = carry_duration(law, q_h, model.place, qd_h, robot)
        out.update(arrival=catch, approach_time=point.approach, delay=float(delay), q_hold=q_h, qd_hold=qd_h,
                   qd_catch=qd_f)
    if not math.isfinite(c):
        return None
    grasp_end = catch + hold
    carry_end = grasp_end + c
    out.update(grasp_end=grasp_end, carry_end=carry_end, release_end=carry_end + model.release, carry_time=c)
    return out


def _swivel(point, start) -> str:
    q0 = start.q0
    return point.direction if abs(float(point.q[0]) - float(q0[0])) >= 1e-12 and point.direction != "none" else "none"
