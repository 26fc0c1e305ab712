"""The executable motion of a planned catch: joint positions, velocities and accelerations
sampled at a controller's cycle.

:func:`catch_trajectory` samples the approach from the start state at ``t_now`` to the joint target
(the synchronised trapezoid of :func:`~intercept.models.timing.synchronised_trapezoid` for the
trapezoid law, Ruckig's own trajectory for the Ruckig law), then, when the robot is early, the wait
at the target until the catch time. The tool position of every sample is Pinocchio's FK.

The samples lie exactly on the controller's grid ``t_now + k * dt`` (the last one at the end of
the motion, after a possibly shorter step); the instants where the motion changes (arrival,
catch, end of the hold, end of a start wait) are in :attr:`JointTrajectory.events`, and
``events=True`` adds them as extra samples.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from intercept.exceptions import InvalidInput

from .timing import synchronised_trapezoid

__all__ = ["JointTrajectory", "catch_trajectory", "matched_approach", "MAX_SAMPLES", "MAX_DT", "EVENTS"]

MAX_SAMPLES = 1_000_000  # samples of one trajectory (dt = 1e-5 s over 10 s)
#: Longest sampling period [s]: robot controllers run at 1-20 ms cycles (a few at 0.1 s); a dt
#: of seconds is a period in ms typed as s (--dt 4 for 4 ms).
MAX_DT = 1.0
#: The events of a trajectory, in the order they happen: the end of a start wait (the approach
#: begins; velocity-matched catches that start later), the robot at the target, the catch, the
#: end of the hold after a velocity-matched catch.
EVENTS = ("approach_start", "arrival", "catch", "hold_end")


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """A sampled joint trajectory (arrays frozen).

    Attributes:
        t: sample times [s] on the scenario's clock: exactly ``t_now + k * dt`` for
            ``k = 0, 1, ...`` up to the end of the motion, and the end itself as the last sample
            (the step to it possibly shorter than ``dt``). With ``events=True`` the instants of
            :attr:`events` are extra samples between them.
        q, qd, qdd: joint positions [rad] (m for prismatic joints), velocities, accelerations,
            shape ``(len(t), nq)``.
        tool: tool position [m] of each sample, ``(len(t), 3)``.
        phase: per sample, ``"approach"`` (moving to the target, the catch instant included
            under the velocity-matched rule), ``"wait"`` (at rest at the target until the object
            arrives; at-rest rule), ``"start-wait"`` (at rest at the start pose before a
            velocity-matched approach that starts later) or ``"hold"`` (following the object on
            the belt after a velocity-matched catch).
        dt: the sampling period [s].
        joint_names: the robot's joint names.
        arrival, catch: when the robot reaches the target and when the catch happens [s].
        timing: the timing law ("trapezoid" or "ruckig").
        events: the exact instants [s] where the motion changes, by name (:data:`EVENTS`, those
            that happen: ``arrival`` and ``catch`` always, ``approach_start`` after a start wait,
            ``hold_end`` after a hold), whether or not they are samples.
        t_now: the start of the motion [s] (the first sample).
        with_events: True if the event instants were added as samples (``events=True``).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tool: np.ndarray
    phase: tuple
    dt: float
    joint_names: tuple
    arrival: float
    catch: float
    timing: str
    events: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    t_now: float = 0.0
    with_events: bool = False

    def __len__(self) -> int:
        return int(self.t.size)

    def metadata(self) -> dict:
        """What is not a sample: ``units``, ``joint_names``, ``t_now``, ``dt``, ``grid`` (how the
        samples were placed), ``arrival``, ``catch``, ``events``, ``timing``."""
        grid = "t_now + k*dt, the last sample at the end" + (", event instants added" if self.with_events else "")
        return {
            "units": {"t": "s", "q": "rad", "qd": "rad/s", "qdd": "rad/s^2", "tool": "m", "dt": "s", "events": "s"},
            "joint_names": list(self.joint_names), "t_now": self.t_now, "dt": self.dt, "grid": grid,
            "arrival": self.arrival, "catch": self.catch, "events": dict(self.events), "timing": self.timing,
        }

    def to_dict(self) -> dict:
        """JSON-ready: :meth:`metadata` and the sample arrays as lists (``t``, ``q``, ``qd``,
        ``qdd``, ``tool``, ``phase``)."""
        return {
            **self.metadata(), "t": self.t.tolist(), "q": self.q.tolist(), "qd": self.qd.tolist(),
            "qdd": self.qdd.tolist(), "tool": self.tool.tolist(), "phase": list(self.phase),
        }

    def write(self, path: str | Path) -> Path:
        """Write the samples to ``path``: ``.csv`` (``#`` comment lines with the metadata, the
        events among them, one per line as ``# event <name> [s]: <time>``; then a header naming
        every column with its unit and one row per sample; ``numpy.loadtxt`` and
        ``pandas.read_csv(comment="#")`` skip the comments) or ``.json`` (:meth:`to_dict`).

        Raises:
            InvalidInput: another extension.
        """
        path = Path(path)
        ext = path.suffix.lower()
        if ext == ".json":
            path.write_text(json.dumps(self.to_dict()))
            return path
        if ext != ".csv":
            raise InvalidInput(f"trajectory file {str(path)!r}: give a .csv or .json file name")
        meta = self.metadata()
        names = list(self.joint_names)
        header = (["t [s]"] + [f"q_{n} [rad]" for n in names] + [f"qd_{n} [rad/s]" for n in names]
                  + [f"qdd_{n} [rad/s^2]" for n in names] + ["tool_x [m]", "tool_y [m]", "tool_z [m]", "phase"])
        with path.open("w", newline="") as f:
            f.write(f"# intercept joint trajectory, timing {self.timing}; samples at {meta['grid']}\n")
            f.write(f"# t_now [s]: {self.t_now!r}\n# dt [s]: {self.dt!r}\n")
            for name, when in self.events.items():
                f.write(f"# event {name} [s]: {when!r}\n")
            w = csv.writer(f)
            w.writerow(header)
            for k in range(len(self)):
                w.writerow([repr(float(self.t[k]))] + [repr(float(x)) for x in self.q[k]] + [repr(float(x)) for x in self.qd[k]]
                           + [repr(float(x)) for x in self.qdd[k]] + [repr(float(x)) for x in self.tool[k]] + [self.phase[k]])
        return path


def _check_dt(dt: Any) -> float:
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.floating, np.integer)):
        raise InvalidInput(f"dt = {dt!r} must be a sampling period in s (a number)")
    dt = float(dt)
    if not (dt > 0.0 and math.isfinite(dt)):
        raise InvalidInput(f"dt = {dt!r} s must be a positive finite sampling period")
    if dt > MAX_DT:
        raise InvalidInput(f"dt = {dt!r} s is longer than any controller cycle (at most {MAX_DT:g} s): "
                           f"dt is in s (4 ms is 0.004)")
    return dt


def _same_instant(t_end: float, dt: float) -> float:
    """Two instants closer than this [s] are one sample: far below any cycle, above rounding."""
    return max(1e-12, 1e-9 * dt, 8.0 * math.ulp(t_end))


def _grid(t0: float, t_end: float, dt: float, instants=()) -> np.ndarray:
    """``t0 + k * dt`` for every k with a time before ``t_end``, then ``t_end`` (a grid point
    within :func:`_same_instant` of it is that end), plus ``instants`` inside ``[t0, t_end]``
    that are not already samples (``events=True``)."""
    tol = _same_instant(t_end, dt)
    n = int(math.floor((t_end - t0) / dt + 1e-9)) + 1
    if n + 2 + len(instants) > MAX_SAMPLES:
        raise InvalidInput(f"dt = {dt!r} s gives {n} samples over {t_end - t0:.6g} s (at most {MAX_SAMPLES}): use a larger dt")
    grid = t0 + dt * np.arange(n)
    t = np.concatenate([grid[grid < t_end - tol], [t_end]])
    for x in sorted(instants):
        if t0 - tol <= x <= t_end + tol and np.min(np.abs(t - x)) > tol:
            t = np.insert(t, int(np.searchsorted(t, x)), x)
    return t


def _events(**when) -> Mapping[str, float]:
    """The events that happen (``None``: not), in :data:`EVENTS` order, read-only."""
    return MappingProxyType({k: float(when[k]) for k in EVENTS if when.get(k) is not None})


def _leaves_limits(robot: Any, traj: Any) -> str:
    from .timing import outside_range

    out = outside_range(traj, robot.q_lower, robot.q_upper)
    if out is None:
        return ""
    j, lo, hi = out
    return (f"joint {robot.joint_names[j]!r} to [{lo:.6g}, {hi:.6g}], outside its limits "
            f"[{robot.q_lower[j]:.6g}, {robot.q_upper[j]:.6g}]")


def matched_approach(scenario: Any, q_f: Any, T: float):
    """The approach of a velocity-matched catch: from the start state to ``(q_f, qd_f)``,
    ``qd_f = J^+ [v_belt; 0]`` (:func:`~intercept.models.hold.target_state`; an answer within a
    relative 1e-7 of a velocity limit is put on it), in exactly ``T`` [s]. Ruckig's trajectory
    stretched to ``T`` (``minimum_duration``) if it stays within the joint limits; else, from a
    start at rest, the time-optimal trajectory started ``T - T_min`` later (the robot waits at its
    start pose; that trajectory is within the limits wherever t_r is finite). Ruckig's
    open-source version takes no position limits, hence the check.

    Returns:
        ``(trajectory, delay [s], why, qd_f)``: a ``ruckig.Trajectory`` and the wait before it, or
        ``(None, 0, reason, qd_f)`` when neither fits; ``qd_f`` is None where no joint velocity
        within the limits moves the tool with the belt (singular, or beyond a limit).
    """
    from intercept.exceptions import InterceptError

    from .hold import target_state

    robot = scenario.robot
    law = scenario.arrival_model.timing
    st = target_state(robot, scenario.conveyor, q_f)
    if st is None:
        return None, 0.0, "the joint target is singular: no joint velocity moves the tool with the belt", None
    qd_f, qdd_f = st
    over = np.abs(qd_f) > robot.v_max * (1 + 1e-7)
    if over.any():
        j = int(np.argmax(over))
        return None, 0.0, (f"moving with the belt needs joint {robot.joint_names[j]!r} at {qd_f[j]:.6g} rad/s, "
                           f"beyond its limit {robot.v_max[j]:.6g} rad/s"), None
    qd_f = np.clip(qd_f, -robot.v_max, robot.v_max)
    # under jerk limits, end with the hold's tracking acceleration (no jump in acceleration)
    a_to = np.clip(qdd_f, -robot.a_max, robot.a_max) if law.jerk_limited else None
    try:
        traj = law.trajectory_to_state(scenario.q0, q_f, qd_f, scenario.v0, duration=T, a_to=a_to)
    except InterceptError as exc:  # e.g. a stretch of hours: Ruckig gives up
        traj, out = None, f"Ruckig cannot stretch it ({exc})"
    else:
        if abs(traj.duration - T) > 1e-9:
            out = f"it cannot be stretched to end exactly then (Ruckig's nearest: {traj.duration:.9g} s)"
        else:
            out = _leaves_limits(robot, traj)
            out = f"stretched to the catch time it takes {out}" if out else ""
    if not out:
        return traj, 0.0, "", qd_f
    if scenario.v0 is not None and np.any(scenario.v0 != 0):
        return None, 0.0, f"the approach to the catch {T:.9g} s after t_now: {out}, and the robot starts moving", qd_f
    try:
        fastest = law.trajectory_to_state(scenario.q0, q_f, qd_f, None, a_to=a_to)
    except InterceptError as exc:
        return None, 0.0, (f"the approach to the catch {T:.9g} s after t_now: {out}, and Ruckig refuses the fastest "
                           f"one ({exc})"), qd_f
    late = _leaves_limits(robot, fastest)
    if late or fastest.duration > T + 1e-9:
        return None, 0.0, (f"the approach to the catch {T:.9g} s after t_now: {out}, and the fastest one "
                           + (f"takes {late}" if late else f"needs {fastest.duration:.9g} s")), qd_f
    return fastest, max(0.0, T - fastest.duration), "", qd_f


class _OwnMotion:
    """The trajectory NLP's motion (piecewise-constant accelerations) with Ruckig's ``at_time``."""

    def __init__(self, own: dict, t0: float):
        self.t = np.asarray(own["t"], dtype=float) - t0
        self.q, self.qd, self.a = (np.asarray(own[k], dtype=float) for k in ("q", "qdot", "qddot"))
        self.duration = float(self.t[-1])

    def at_time(self, tau: float):
        k = int(np.clip(np.searchsorted(self.t, tau, side="right") - 1, 0, len(self.a) - 1))
        h = tau - self.t[k]
        a = self.a[k]
        return self.q[k] + self.qd[k] * h + 0.5 * a * h * h, self.qd[k] + a * h, a


def _matched_trajectory(scenario: Any, q_target: Any, arrival: float, catch: float, dt: float, s: float | None,
                        own: dict | None = None, events: bool = False) -> JointTrajectory:
    from .hold import follow_belt

    robot, conv = scenario.robot, scenario.conveyor
    t0 = float(scenario.t_now)
    if abs(arrival - catch) > 1e-12:
        raise InvalidInput(f"a velocity-matched catch arrives at the catch time: arrival {arrival!r} s != catch {catch!r} s")
    if not catch > t0:
        raise InvalidInput(f"the catch {catch!r} s must be after t_now {t0!r} s")
    qf = np.asarray(q_target, dtype=float)
    if s is None:
        s = conv.coordinate_of(robot.tool_position(qf))
    traj, delay, why, qd_f = matched_approach(scenario, qf, catch - t0)
    if qd_f is None:
        raise InvalidInput(why)
    if traj is None and own is not None and abs(float(np.asarray(own["t"])[-1]) - catch) < 1e-9:
        traj, delay = _OwnMotion(own, t0), 0.0  # checked between its samples by the NLP's judge
    if traj is None:
        raise InvalidInput(why)
    hold = float(scenario.grasp_hold)
    t_end = catch + hold
    when = _events(approach_start=t0 + delay if delay > 0 else None, arrival=catch, catch=catch,
                   hold_end=t_end if hold > 0.0 else None)
    t = _grid(t0, t_end, dt, list(when.values()) if events else ())
    tol = _same_instant(t_end, dt)
    tau = t - t0
    at_catch = np.abs(t - catch) <= tol  # the catch instant, where sampled: the target state exactly
    approach = (t < catch) | at_catch
    nq = robot.nq
    q, qd, qdd = np.zeros((t.size, nq)), np.zeros((t.size, nq)), np.zeros((t.size, nq))
    for k in np.nonzero(approach)[0]:
        if tau[k] < delay:  # waiting at the start pose, at rest, until the approach has to begin
            q[k] = scenario.q0
            continue
        p, v, a = traj.at_time(min(float(tau[k]) - delay, traj.duration))
        q[k], qd[k], qdd[k] = p, v, a
    q[at_catch], qd[at_catch] = qf, qd_f  # its acceleration: the approach's end
    if hold > 0.0:
        after = ~approach
        if after.any():
            # the walk along the belt starts at the catch (tau 0) whether or not it is a sample
            out = follow_belt(robot, conv, qf, s, np.concatenate([[0.0], t[after] - catch]))
            if out[0] is None:
                raise InvalidInput(f"the hold cannot be followed: {out[1]}")
            Qh, Vh, Ah = out
            q[after], qd[after], qdd[after] = Qh[1:], Vh[1:], Ah[1:]
    tool = np.array([robot.tool_position(row) for row in q])
    phase = tuple("hold" if not a else "start-wait" if tk < t0 + delay - tol else "approach" for tk, a in zip(t, approach))
    return JointTrajectory(_freeze(t), _freeze(q), _freeze(qd), _freeze(qdd), _freeze(tool), phase, dt,
                           tuple(robot.joint_names), catch, catch, scenario.timing, when, t0, bool(events))


def _freeze(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


def catch_trajectory(scenario: Any, q_target: Any, arrival: float, catch: float, dt: float = 0.004,
                     s: float | None = None, own: dict | None = None, *, events: bool = False) -> JointTrajectory:
    """The sampled motion of a catch: from the scenario's start state at ``t_now`` to
    ``q_target`` by ``arrival`` [s] under its timing law, then at rest until ``catch`` [s].

    Samples at exactly ``t_now + k * dt`` [s] and at the end of the motion (the catch, or the
    end of the hold); ``events=True`` adds the instants of :attr:`JointTrajectory.events`
    (arrival, catch, ...) as samples too.

    Under the scenario's ``catch="velocity-matched"`` rule the approach ends exactly at
    ``catch`` (``arrival`` must equal it) in the target state ``(q_target, J^+ [v_belt; 0])``:
    Ruckig's trajectory with ``minimum_duration`` (unlimited jerk for the trapezoid law), or
    where that one leaves the joint limits the fastest one started later (phase
    ``"start-wait"`` before it; :func:`matched_approach`); then,
    for ``grasp_hold`` seconds, the tool follows the object on the belt (phase ``"hold"``,
    :func:`~intercept.models.hold.follow_belt`). ``s`` [m] is the catch point (default: the belt
    coordinate of the tool at ``q_target``). ``own``: the trajectory NLP's own motion (``t``,
    ``q``, ``qdot``, ``qddot`` at its nodes, piecewise-constant accelerations), used as the
    velocity-matched approach where Ruckig's does not fit.

    Raises:
        InvalidInput: ``dt`` not a positive finite number of at most :data:`MAX_DT` s, more than
            :data:`MAX_SAMPLES` samples, ``arrival`` not between ``t_now`` and ``catch``
            (velocity-matched: not equal to it), or a velocity-matched approach or hold that
            cannot be executed (the message says why).
    """
    if getattr(scenario, "catch", "at-rest") == "velocity-matched":
        return _matched_trajectory(scenario, q_target, float(arrival), float(catch), _check_dt(dt), s, own, bool(events))
    dt = _check_dt(dt)
    t0 = float(scenario.t_now)
    arrival, catch = float(arrival), float(catch)
    if not (t0 - 1e-12 <= arrival <= catch + 1e-12):
        raise InvalidInput(f"arrival {arrival!r} s must lie between t_now {t0!r} s and the catch {catch!r} s")
    arrival = min(max(arrival, t0), catch)
    when = _events(arrival=arrival, catch=catch)
    t = _grid(t0, catch, dt, list(when.values()) if events else ())
    robot = scenario.robot
    nq = robot.nq
    qf = np.asarray(q_target, dtype=float)
    tau = t - t0
    duration = arrival - t0
    moving = tau <= duration + 1e-12
    q = np.tile(qf, (t.size, 1))
    qd = np.zeros((t.size, nq))
    qdd = np.zeros((t.size, nq))
    if scenario.timing == "ruckig":
        from .timing import make_timing

        law = make_timing("ruckig", robot.v_max, robot.a_max, robot.j_max)
        traj = law.trajectory(scenario.q0, qf, scenario.v0)
        scale = 1.0
        if traj.duration > 0 and abs(traj.duration - duration) > 1e-9:
            scale = traj.duration / duration if duration > 0 else 1.0  # a longer approach: stretched in time
        for k in np.nonzero(moving)[0]:
            p, v, a = traj.at_time(min(tau[k] * scale, traj.duration))
            q[k], qd[k], qdd[k] = p, np.asarray(v) * scale, np.asarray(a) * scale**2
        q[moving & (tau >= duration - 1e-12)] = qf
    else:
        qm, vm, am = synchronised_trapezoid(scenario.q0, qf, duration, robot.v_max, robot.a_max, tau[moving])
        q[moving], qd[moving], qdd[moving] = qm, vm, am
    tool = np.array([robot.tool_position(row) for row in q])
    phase = tuple("approach" if tk < duration - 1e-12 else "wait" for tk in tau)
    return JointTrajectory(_freeze(t), _freeze(q), _freeze(qd), _freeze(qdd), _freeze(tool), phase, dt,
                           tuple(robot.joint_names), arrival, catch, scenario.timing, when, t0, bool(events))
