"""The whole run of a cell as one sampled joint trajectory: every cycle's approach (and wait),
hold, carry and release, the idle time at the place between them.

The motions are the ones the exact check of each pick validated: the synchronised trapezoids of
the trapezoid law (:func:`~intercept.models.timing.synchronised_trapezoid`) or Ruckig's
trajectories, the velocity-matched approach of
:func:`~intercept.models.trajectory.matched_approach`, the hold of
:func:`~intercept.models.hold.follow_belt`, the carry from a moving state by Ruckig's
``trajectory_to_state``.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from intercept.exceptions import InvalidInput
from intercept.models.trajectory import MAX_SAMPLES

__all__ = ["RunTrajectory", "run_trajectory", "PHASES"]

#: Phases of a run's samples.
PHASES = ("idle", "home", "start-wait", "approach", "wait", "hold", "carry", "release")


@dataclass(frozen=True, eq=False)
class RunTrajectory:
    """A whole run sampled (arrays read-only).

    Attributes:
        t: sample times [s] (multiples of ``dt`` from ``t_now`` plus every phase's ends).
        q, qd, qdd: joint positions [rad], velocities [rad/s], accelerations [rad/s^2],
            ``(len(t), nq)``.
        tool: tool position [m] per sample (Pinocchio FK), ``(len(t), 3)``.
        phase: per sample, one of :data:`PHASES`.
        object_id: per sample, the id of the object the cycle handles (None when idle or going home).
        dt: sampling period [s]; joint_names; timing: the timing law.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tool: np.ndarray
    phase: tuple
    object_id: tuple
    dt: float
    joint_names: tuple
    timing: str

    def __len__(self) -> int:
        return int(self.t.size)

    def write(self, path) -> Path:
        """Write a CSV file: one row per sample, a header naming every column with its unit
        (``t [s], q_<joint> [rad]..., qd_<joint> [rad/s]..., qdd_<joint> [rad/s^2]...,
        tool_x [m], tool_y [m], tool_z [m], phase, object_id``).

        Raises:
            InvalidInput: a file name not ending in .csv.
        """
        path = Path(path)
        if path.suffix.lower() != ".csv":
            raise InvalidInput(f"run trajectory file {str(path)!r}: give a .csv file name")
        names = list(self.joint_names)
        header = (["t [s]"] + [f"q_{n} [rad]" for n in names] + [f"qd_{n} [rad/s]" for n in names]
                  + [f"qdd_{n} [rad/s^2]" for n in names] + ["tool_x [m]", "tool_y [m]", "tool_z [m]", "phase", "object_id"])
        with path.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            for k in range(len(self)):
                w.writerow([repr(float(self.t[k]))] + [repr(float(x)) for x in self.q[k]] + [repr(float(x)) for x in self.qd[k]]
                           + [repr(float(x)) for x in self.qdd[k]] + [repr(float(x)) for x in self.tool[k]]
                           + [self.phase[k], "" if self.object_id[k] is None else self.object_id[k]])
        return path


def _still(q):
    q = np.asarray(q, dtype=float)

    def ev(tau):
        n = len(tau)
        return np.tile(q, (n, 1)), np.zeros((n, q.size)), np.zeros((n, q.size))

    return ev


def _trapezoid(q_from, q_to, duration, v_max, a_max):
    from intercept.models.timing import synchronised_trapezoid

    def ev(tau):
        return synchronised_trapezoid(q_from, q_to, duration, v_max, a_max, np.asarray(tau, dtype=float))

    return ev


def _ruckig(traj, delay: float = 0.0, q_wait=None):
    def ev(tau):
        out = [], [], []
        for x in np.asarray(tau, dtype=float).tolist():
            if x < delay:
                p, v, a = q_wait, np.zeros(len(q_wait)), np.zeros(len(q_wait))
            else:
                p, v, a = traj.at_time(min(x - delay, traj.duration))
            for lst, val in zip(out, (p, v, a)):
                lst.append(np.asarray(val, dtype=float))
        return tuple(np.array(lst).reshape(len(tau), -1) for lst in out)

    return ev


def _hold(robot, conveyor, q, s):
    from intercept.models.hold import follow_belt

    def ev(tau):
        tau = np.asarray(tau, dtype=float)
        Q, QD, QDD = follow_belt(robot, conveyor, q, s, np.concatenate([[0.0], tau]))
        if Q is None:
            raise InvalidInput(f"the hold from s = {s:.6g} m cannot be followed: {QD}")
        return Q[1:], QD[1:], QDD[1:]

    return ev


def _motion(law, q_from, v_from, q_to, duration: float, robot):
    """The law's motion from ``(q_from, v_from)`` to ``q_to`` at rest lasting ``duration``."""
    if law.name == "trapezoid" and v_from is None:
        return _trapezoid(q_from, q_to, duration, robot.v_max, robot.a_max)
    if v_from is None:
        return _ruckig(law.trajectory(q_from, q_to))
    return _ruckig(law.trajectory_to_state(q_from, q_to, np.zeros(len(q_to)), v_from))


def _segments(result) -> list:
    """``(start, end, phase, object id, evaluator(tau since start))`` in time order."""
    sc = result.scenario
    robot = sc.robot
    law = sc.arrival_model.timing
    place = np.asarray(sc.place, dtype=float)
    segs = []
    if result.home is not None:
        h0, h1 = result.home
        v0 = None if sc.v0 is None or not np.any(sc.v0) else sc.v0
        segs.append((h0, h1, "home", None, _motion(law, sc.q0, v0, place, h1 - h0, robot)))
    for c in result.cycles:
        start = c["start_scenario"]
        q = np.asarray(c["q"], dtype=float)
        t0, catch, oid = c["t0"], c["catch_time"], c["id"]
        v_start = None if start.v0 is None or not np.any(start.v0) else start.v0
        if c["q_hold"] is None:  # at rest: approach, wait, carry
            a = c["arrival"]
            segs.append((t0, a, "approach", oid, _motion(law, start.q0, v_start, q, a - t0, robot)))
            if catch > a:
                segs.append((a, catch, "wait", oid, _still(q)))
            segs.append((catch, c["carry_end"], "carry", oid, _motion(law, q, None, place, c["carry_end"] - catch, robot)))
        else:
            from intercept.models.trajectory import matched_approach

            traj, delay, why, _ = matched_approach(start, q, catch - t0)
            if traj is None:
                raise InvalidInput(f"the approach to object {oid!r} cannot be rebuilt: {why}")
            if delay > 0.0:
                segs.append((t0, t0 + delay, "start-wait", oid, _still(start.q0)))
            segs.append((t0 + delay, catch, "approach", oid, _ruckig(traj)))
            g = c["grasp_end"]
            if g > catch:
                segs.append((catch, g, "hold", oid, _hold(robot, start.conveyor, q, c["s"])))
            carry = law.trajectory_to_state(c["q_hold"], place, np.zeros(len(place)), c["qd_hold"])
            segs.append((g, c["carry_end"], "carry", oid, _ruckig(carry)))
        if c["release_end"] > c["carry_end"]:
            segs.append((c["carry_end"], c["release_end"], "release", oid, _still(place)))
    return segs


def run_trajectory(result, dt: float = 0.004) -> RunTrajectory:
    """Sample the run of ``result`` (a :class:`~intercept.stream.result.StreamResult`) every
    ``dt`` [s] (see :meth:`StreamResult.trajectory`).

    Raises:
        InvalidInput: ``dt`` not positive and finite, or more than 1e6 samples.
    """
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating)) or not (dt > 0 and math.isfinite(dt)):
        raise InvalidInput(f"dt = {dt!r} s must be a positive finite sampling period")
    dt = float(dt)
    sc = result.scenario
    robot = sc.robot
    segs = _segments(result)
    t0 = float(sc.t_now)
    t_end = max([t0] + [s[1] for s in segs])
    n = int(math.floor((t_end - t0) / dt + 1e-9)) + 1
    if n + 2 * len(segs) + 2 > MAX_SAMPLES:
        raise InvalidInput(f"dt = {dt!r} s gives {n} samples over {t_end - t0:.6g} s (at most {MAX_SAMPLES}): use a larger dt")
    instants = [x for s in segs for x in (s[0], s[1])]
    t = np.unique(np.concatenate([t0 + dt * np.arange(n), instants, [t_end]]))
    t = t[(t >= t0) & (t <= t_end)]
    nq = robot.nq
    place = np.asarray(sc.place, dtype=float)
    q = np.tile(place, (t.size, 1))
    # idle: at the first state before the first segment, at the place after one
    q[t < (segs[0][0] if segs else math.inf)] = np.asarray(sc.q0, dtype=float)
    qd, qdd = np.zeros((t.size, nq)), np.zeros((t.size, nq))
    phase = ["idle"] * t.size
    oids: list = [None] * t.size
    for start, end, ph, oid, ev in reversed(segs):  # an instant two segments share: the earlier's
        sel = np.nonzero((t >= start) & (t <= end))[0]
        if not len(sel):
            continue
        Q, QD, QDD = ev(t[sel] - start)
        q[sel], qd[sel], qdd[sel] = Q, QD, QDD
        for i in sel.tolist():
            phase[i], oids[i] = ph, oid
    tool = np.array([robot.tool_position(row) for row in q]).reshape(-1, 3)
    arrays = [np.ascontiguousarray(a, dtype=float) for a in (t, q, qd, qdd, tool)]
    for a in arrays:
        a.setflags(write=False)
    return RunTrajectory(*arrays, tuple(phase), tuple(oids), dt, tuple(robot.joint_names), sc.timing)

