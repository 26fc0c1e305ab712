"""Result types: one frozen answer per question, always returned."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

__all__ = ["Status", "Mode", "PointMode", "Solution", "PointAssessment"]


class Status(str, Enum):
    """Outcome of :func:`intercept.plan`."""

    INTERCEPT = "intercept"
    NO_SOLUTION = "no_solution"


class Mode(str, Enum):
    """Interception mode of the planned catch (paper Fig. 2)."""

    OPTIMAL = "optimal"  # robot and object arrive together
    WAITING = "waiting"  # robot early at the window's start, waits for the object


class PointMode(str, Enum):
    """What happens if the robot is sent to a chosen belt point."""

    WAITING = "waiting"
    ON_TIME = "on_time"
    TRACKING = "tracking"
    UNREACHABLE = "unreachable"


def _jsonable(v: Any) -> Any:
    if isinstance(v, Enum):
        return v.value
    if isinstance(v, np.ndarray):
        return [_jsonable(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


@dataclass(frozen=True, eq=False)
class Solution:
    """The planned catch.

    Attributes:
        status: INTERCEPT or NO_SOLUTION.
        mode: OPTIMAL or WAITING (None without a solution).
        s: catch belt coordinate [m].
        catch_time: time of the catch [s] (the later of robot and object arrival).
        position: tool position at the catch [m] (base frame).
        q: joint target [rad].
        robot_arrival: t_r(s) [s].
        object_arrival: t_o(s) [s].
        swivel: base turning direction of the move ("cw", "ccw" or "none").
        branch: configuration of the joint target by its shoulder / elbow / wrist flags
            ("front/up/noflip", ...; "numeric" for a robot on the numeric IK), None without a
            solution.
        evaluations: evaluations of t_r (each one an IK solve and a timing law call).
        method: the method that answered.
        solve_time_s: wall-clock time of the planning call [s].
        window: belt interval [m] actually searched, after cutting the tracking window to where
            the object has not yet passed and the arm can reach; None if nothing was left.
        iterations: iterations of the search (or of the NLP solver).
        message: a sentence on how the answer was reached, or why there is none.
        details: method-specific extras (bracket, split point, iterates, solver status, ...).
    """

    status: Status
    mode: Mode | None
    s: float | None
    catch_time: float | None
    position: np.ndarray | None
    q: np.ndarray | None
    robot_arrival: float | None
    object_arrival: float | None
    swivel: str | None
    evaluations: int
    method: str
    solve_time_s: float
    window: tuple[float, float] | None
    iterations: int = 0
    message: str = ""
    details: dict = field(default_factory=dict, compare=False)
    branch: str | None = None
    scenario: Any = field(default=None, compare=False, repr=False)  # the planned scenario (for trajectory())

    @property
    def found(self) -> bool:
        return self.status is Status.INTERCEPT

    def __getstate__(self) -> dict:  # pickled without the scenario (robot models, locks, caches)
        state = dict(self.__dict__)
        state["scenario"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        for k, v in state.items():
            object.__setattr__(self, k, v)

    def trajectory(self, dt: float = 0.004, events: bool = False):
        """The executable motion of this catch, sampled every ``dt`` [s] (default 4 ms, a 250 Hz
        controller cycle): the approach from the start state to ``q`` under the scenario's
        timing law (the synchronised trapezoid, or Ruckig's own trajectory), then the wait at
        ``q`` until ``catch_time`` (or, velocity-matched, the hold on the belt). A
        :class:`~intercept.models.trajectory.JointTrajectory` (``t``, ``q``, ``qd``, ``qdd``,
        ``tool``, ``phase``, ``events``; ``write("file.csv" | "file.json")``).

        The samples are exactly ``t_now + k * dt`` and the end of the motion (one setpoint per
        controller cycle); the instants where the motion changes (``arrival``, ``catch``,
        ``hold_end``, ``approach_start`` after a start wait) are in ``events`` [s], and
        ``events=True`` adds them as extra samples (e.g. for a ROS ``JointTrajectory``, whose
        points need not be evenly spaced).

        Raises:
            InvalidInput: no catch, no scenario attached (a Solution built by hand), or a bad ``dt``.
        """
        from intercept.exceptions import InvalidInput
        from intercept.models.trajectory import catch_trajectory

        if not self.found:
            raise InvalidInput(f"no catch to move to ({self.message})")
        if self.scenario is None:
            raise InvalidInput("this Solution carries no scenario (plan() attaches the one it planned; a pickled "
                               "copy drops it): use intercept.models.trajectory.catch_trajectory(scenario, ...)")
        if not isinstance(events, (bool, np.bool_)):
            raise InvalidInput(f"events = {events!r} must be True or False")
        own = self.details.get("trajectory") if self.details.get("formulation") == "trajectory" else None
        return catch_trajectory(self.scenario, self.q, min(self.robot_arrival, self.catch_time), self.catch_time, dt,
                                s=self.s, own=own, events=bool(events))

    def to_dict(self) -> dict:
        """JSON-ready dict (numpy arrays become lists, non-finite floats become null)."""
        return {
            "status": self.status.value,
            "mode": None if self.mode is None else self.mode.value,
            "s": _jsonable(self.s),
            "catch_time": _jsonable(self.catch_time),
            "position": _jsonable(self.position),
            "q": _jsonable(self.q),
            "robot_arrival": _jsonable(self.robot_arrival),
            "object_arrival": _jsonable(self.object_arrival),
            "swivel": self.swivel,
            "branch": self.branch,
            "evaluations": self.evaluations,
            "iterations": self.iterations,
            "method": self.method,
            "solve_time_s": self.solve_time_s,
            "window": _jsonable(self.window),
            "message": self.message,
            "details": _jsonable(self.details),
        }


@dataclass(frozen=True, eq=False)
class PointAssessment:
    """What happens if the robot is sent to belt coordinate ``s``.

    Attributes:
        s: belt coordinate [m].
        mode: WAITING (robot early), ON_TIME (within tol), TRACKING (robot late), UNREACHABLE.
        robot_arrival: t_r(s) [s] (inf if unreachable).
        object_arrival: t_o(s) [s].
        wait: how long the robot waits for the object [s] (0 unless WAITING).
        lateness: how late the robot is [s] (0 unless TRACKING).
        tracking_distance: how far past ``s`` the object is when the robot arrives [m].
        q: joint target [rad] or None.
        swivel: base turning direction.
        branch: configuration of the joint target (see :attr:`Solution.branch`), or None.
    """

    s: float
    mode: PointMode
    robot_arrival: float
    object_arrival: float
    wait: float
    lateness: float
    tracking_distance: float
    q: np.ndarray | None
    swivel: str
    branch: str | None = None

    def to_dict(self) -> dict:
        return {k: _jsonable(getattr(self, k)) for k in self.__dataclass_fields__}
