"""A pick-and-place cell on the belt: where the robot puts what it catches, and the grasp line of
an object lying off the belt's centre line.

One *cycle* of the cell (see :mod:`intercept.models.pick` for its timing):

1. **approach**: from the place at rest (the first one: from the scenario's ``(q0, v0)`` at
   ``t_now``) to the grasp of an object, planned like the paper's catch;
2. **catch** and **hold**: at rest (instantaneous, the paper's rule) or velocity-matched, the tool
   following the object for ``grasp_hold`` seconds;
3. **carry**: minimum time under the scenario's timing law from the state at the end of the hold
   (moving, or at rest) to the place at rest;
4. **release**: ``release_time`` seconds at rest at the place (the gripper opens).

An object lying ``offset`` [m] to the left of the belt line (seen from above, facing the belt
direction) and turned by ``yaw`` [rad] is grasped on a parallel line: the same belt coordinates,
the line moved sideways and the tool's yaw turned with it (:func:`object_conveyor`).
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from intercept.exceptions import InvalidScenario

from ._checks import float_vector, show_value
from .conveyor import CELL_LIMIT, GRASP_YAW_LIMIT, H_LIMIT, YAW_LIMIT, Conveyor, bounded_real

__all__ = ["Cell", "MAX_RELEASE", "CELL_KEYS", "object_conveyor", "lateral_direction", "carry_duration",
           "carry_durations", "moving_carry_durations",
           "moving_carry_duration"]

#: Longest release time [s] a cell may ask for.
MAX_RELEASE = 60.0

#: Keys of a scenario file's ``cell`` object.
CELL_KEYS = ("place", "release_time")


@dataclass(frozen=True, eq=False)
class Cell:
    """The place a caught object is carried to, and how long releasing it takes.

    Attributes:
        place: joint configuration [rad] (m for prismatic joints) of the place pose, read-only;
            None: the scenario's ``q0`` (checked against the robot's limits by the scenario).
        release_time: seconds [s] at rest at the place while the gripper opens (0 to
            :data:`MAX_RELEASE`).

    Raises:
        InvalidScenario: ``place`` is not a list of finite numbers, or ``release_time`` is not a
            number in [0, 60] s.
    """

    place: np.ndarray | None = None
    release_time: float = 0.0

    def __post_init__(self):
        if self.place is not None:
            q = float_vector(self.place, "cell.place", "a list of joint angles in rad", error=InvalidScenario)
            if q.size == 0 or not np.all(np.isfinite(q)):
                raise InvalidScenario(f"cell.place must be a non-empty list of finite joint angles, got {show_value(self.place)}")
            q.setflags(write=False)
            object.__setattr__(self, "place", q)
        r = bounded_real(self.release_time, "cell.release_time", math.inf, "s")
        if not 0.0 <= r <= MAX_RELEASE:
            raise InvalidScenario(f"cell.release_time = {r!r} s must be between 0 and {MAX_RELEASE:g} s")
        object.__setattr__(self, "release_time", r)

    def __eq__(self, other) -> bool:
        if not isinstance(other, Cell):
            return NotImplemented
        same_place = (self.place is None and other.place is None) or (
            self.place is not None and other.place is not None and np.array_equal(self.place, other.place))
        return same_place and self.release_time == other.release_time

    __hash__ = None  # type: ignore[assignment]  # holds an array

    def to_dict(self) -> dict:
        d: dict = {}
        if self.place is not None:
            d["place"] = self.place.tolist()
        d["release_time"] = self.release_time
        return d


def lateral_direction(conveyor: Conveyor) -> np.ndarray:
    """Unit vector across the belt, to the left of its direction seen from above: ``z x d``."""
    d = conveyor.direction
    return np.array([-d[1], d[0], 0.0])


def object_conveyor(conveyor: Conveyor, offset: float = 0.0, yaw: float = 0.0) -> Conveyor:
    """The grasp line of an object ``offset`` [m] to the left of the belt line (seen from above,
    facing the belt direction) whose grasp is turned by ``yaw`` [rad] about the vertical: the
    same belt (speed, window, coordinates) with its origin moved sideways and its grasp yaw
    turned. ``conveyor`` itself when both are 0 (so what is built for it is shared).

    Raises:
        InvalidScenario: an offset beyond +-100 m or a yaw beyond +-1000 rad, or not a number.
    """
    offset = bounded_real(offset, "object offset", H_LIMIT, "m")
    yaw = bounded_real(yaw, "object yaw", YAW_LIMIT, "rad")
    if offset == 0.0 and yaw == 0.0:
        return conveyor
    origin = conveyor.origin + offset * lateral_direction(conveyor)
    new_yaw = conveyor.grasp_yaw + yaw
    if (type(conveyor) is not Conveyor or not np.all(np.abs(origin) <= CELL_LIMIT)
            or not abs(new_yaw) <= GRASP_YAW_LIMIT):
        return dataclasses.replace(conveyor, origin=origin, grasp_yaw=new_yaw)  # validated: the error names it
    # the other fields are the validated belt's: only the origin, the yaw and the grasp frame change
    # (the frame as Conveyor.__post_init__ makes it; tests/test_stream_io.py checks the two agree)
    out = copy.copy(conveyor)
    d = conveyor.direction
    c, s = math.cos(new_yaw), math.sin(new_yaw)
    x_axis = c * d + s * np.array([-d[1], d[0], 0.0])  # z x d
    rotation = np.array([[x_axis[0], x_axis[1], 0.0], [x_axis[1], -x_axis[0], 0.0], [x_axis[2], 0.0, -1.0]])
    for arr in (origin, rotation):
        arr.setflags(write=False)
    object.__setattr__(out, "origin", origin)
    object.__setattr__(out, "grasp_yaw", float(new_yaw))
    object.__setattr__(out, "_rotation", rotation)
    return out


# ---------------------------------------------------------------------------------- carry
def carry_duration(law, q_from, place, v_from=None, robot=None) -> float:
    """Minimum time [s] of the carry from ``q_from`` [rad] (moving at ``v_from`` [rad/s], or at
    rest if None) to the place ``place`` at rest under the timing law ``law``; from a moving
    state the fastest motion must stay within the robot's position limits (else ``inf``; a
    joint may overshoot while braking), and ``inf`` where the law refuses the state."""
    from intercept.exceptions import InterceptError

    if v_from is None:
        return float(law.duration(q_from, place))
    zero = np.zeros(len(place))
    try:
        if robot is None:
            return float(law.duration_to_state(q_from, place, zero, v_from))
        return float(law.duration_to_state_within(q_from, place, zero, v_from, robot.q_lower, robot.q_upper))
    except InterceptError:
        return math.inf


def carry_durations(law, T: np.ndarray, place) -> np.ndarray:
    """:func:`carry_duration` from each row of ``T`` (m, nq) at rest to the place at rest [s]:
    the trapezoid law in closed form, vectorised, any other law row by row."""
    T = np.asarray(T, dtype=float)
    if not len(T):
        return np.zeros(0)
    if getattr(law, "name", "") == "trapezoid":
        from .timing import trapezoid_time

        return np.asarray(trapezoid_time(np.asarray(place, dtype=float) - T, law.v_max, law.a_max)).max(axis=1)
    return np.array([float(law.duration(row, place)) for row in T])


def moving_carry_durations(law, QH: np.ndarray, QDH: np.ndarray, place, robot) -> np.ndarray:
    """:func:`carry_duration` from each moving state ``(QH[i], QDH[i])`` (rows; NaN rows: inf) to
    the place at rest within the robot's position limits [s]: an acceleration-limited law in
    closed form, vectorised (:func:`~intercept.models.timing.state.state_durations`, Ruckig's
    second-order profiles and their position ranges); under jerk limits one Ruckig call per row.
    Velocities beyond the limits: inf."""
    QH, QDH = np.asarray(QH, dtype=float), np.asarray(QDH, dtype=float)
    out = np.full(len(QH), math.inf)
    with np.errstate(invalid="ignore"):
        fine = np.all(np.isfinite(QH), axis=1) & np.all(np.isfinite(QDH), axis=1)
        fine &= np.all(np.abs(QDH) <= np.asarray(law.v_max), axis=1)
    if not fine.any():
        return out
    if getattr(law, "jerk_limited", True):
        out[fine] = [carry_duration(law, q, place, v, robot) for q, v in zip(QH[fine], QDH[fine])]
        return out
    from .timing.state import state_durations

    place = np.asarray(place, dtype=float)
    out[fine] = state_durations(QH[fine], place[None, :], np.zeros((1, place.size)), QDH[fine], law.v_max,
                                law.a_max, robot.q_lower, robot.q_upper)
    return out


def moving_carry_duration(law, q, v, place, robot) -> float:
    """:func:`moving_carry_durations` of one state (the scalar closed form; Ruckig under jerk
    limits)."""
    q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v)) and np.all(np.abs(v) <= np.asarray(law.v_max))):
        return math.inf
    if getattr(law, "jerk_limited", True):
        return carry_duration(law, q, place, v, robot)
    from .timing.state import state_duration_1

    n = len(q)
    return state_duration_1(q.tolist(), [float(x) for x in place], v.tolist(), [0.0] * n, np.asarray(law.v_max).tolist(),
                            np.asarray(law.a_max).tolist(), robot.q_lower.tolist(), robot.q_upper.tolist())
