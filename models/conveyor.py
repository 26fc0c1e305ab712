"""The conveyor belt, the object it carries, and the grasp pose at a belt coordinate."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from intercept.exceptions import InvalidScenario

__all__ = ["Conveyor", "ConveyedObject"]


def _finite(value, what: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidScenario(f"{what} must be a number, got {value!r}") from exc
    if not math.isfinite(v):
        raise InvalidScenario(f"{what} = {value!r} must be finite")
    return v


def _vec3(value, what: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InvalidScenario(f"{what} must be 3 numbers, got {value!r}") from exc
    if arr.size != 3 or not np.all(np.isfinite(arr)):
        raise InvalidScenario(f"{what} must be 3 finite numbers, got {value!r}")
    return arr


@dataclass(frozen=True)
class Conveyor:
    """A straight belt in the robot base frame (z up).

    Belt point at coordinate ``s`` [m]: ``origin + s * direction``. The object moves in +direction.

    Attributes:
        origin: a point of the belt line (on the belt surface) in [m], base frame.
        direction: unit vector of the belt motion, horizontal (normalised on construction).
        speed: belt speed in [m/s], > 0.
        s_min, s_max: the tracking window in belt coordinates [m] where the robot may catch.
        grasp_height: tool height above the belt surface at the catch in [m] (approach height).
        grasp_yaw: angle in [rad] of the tool x axis from the belt direction, about the vertical.
    """

    origin: np.ndarray
    direction: np.ndarray
    speed: float
    s_min: float
    s_max: float
    grasp_height: float = 0.0
    grasp_yaw: float = 0.0
    _rotation: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        origin = _vec3(self.origin, "conveyor origin")
        direction = _vec3(self.direction, "conveyor direction")
        norm = float(np.linalg.norm(direction))
        if norm < 1e-9:
            raise InvalidScenario(f"conveyor direction {direction.tolist()} has zero length")
        direction = direction / norm
        if abs(direction[2]) > 1e-6:
            raise InvalidScenario(
                f"conveyor direction {direction.tolist()} is not horizontal (z component "
                f"{direction[2]:.3g}); the grasp pose assumes a level belt"
            )
        speed = _finite(self.speed, "conveyor speed")
        if speed <= 0:
            raise InvalidScenario(f"conveyor speed = {speed!r} m/s must be > 0")
        s_min = _finite(self.s_min, "window s_min")
        s_max = _finite(self.s_max, "window s_max")
        if not s_min < s_max:
            raise InvalidScenario(f"tracking window [{s_min}, {s_max}] m is empty or inverted (need s_min < s_max)")
        height = _finite(self.grasp_height, "grasp_height")
        yaw = _finite(self.grasp_yaw, "grasp_yaw")
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "direction", direction)
        object.__setattr__(self, "speed", speed)
        object.__setattr__(self, "s_min", s_min)
        object.__setattr__(self, "s_max", s_max)
        object.__setattr__(self, "grasp_height", height)
        object.__setattr__(self, "grasp_yaw", yaw)
        # Tool frame at the catch: z axis pointing down onto the belt, x axis along the belt
        # direction turned by grasp_yaw about the vertical, y = z x x.
        down = np.array([0.0, 0.0, -1.0])
        c, s = math.cos(yaw), math.sin(yaw)
        x_axis = c * direction + s * np.cross(np.array([0.0, 0.0, 1.0]), direction)
        y_axis = np.cross(down, x_axis)
        object.__setattr__(self, "_rotation", np.column_stack([x_axis, y_axis, down]))

    def point(self, s: float) -> np.ndarray:
        """Belt point at coordinate ``s`` [m], in [m] in the base frame."""
        return self.origin + float(s) * self.direction

    def grasp_position(self, s: float) -> np.ndarray:
        """Tool position [m] for a catch at belt coordinate ``s``: the belt point plus the approach height."""
        p = self.point(s)
        p[2] += self.grasp_height
        return p

    def grasp_pose(self, s: float) -> pin.SE3:
        """Tool frame placement for a catch at belt coordinate ``s`` [m]."""
        return pin.SE3(self._rotation.copy(), self.grasp_position(s))

    def coordinate_of(self, p) -> float:
        """Belt coordinate [m] of the orthogonal projection of point ``p`` [m] on the belt line."""
        return float(np.dot(np.asarray(p, dtype=float) - self.origin, self.direction))

    def to_dict(self) -> dict:
        return {
            "origin": self.origin.tolist(),
            "direction": self.direction.tolist(),
            "speed": self.speed,
            "window": [self.s_min, self.s_max],
            "grasp_height": self.grasp_height,
            "grasp_yaw": self.grasp_yaw,
        }


@dataclass(frozen=True)
class ConveyedObject:
    """An object detected at belt coordinate ``s_detect`` [m] at time ``t_detect`` [s]."""

    s_detect: float
    t_detect: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "s_detect", _finite(self.s_detect, "object s_detect"))
        object.__setattr__(self, "t_detect", _finite(self.t_detect, "object t_detect"))

    def arrival_time(self, s: float, speed: float) -> float:
        """Time [s] at which the object reaches belt coordinate ``s`` [m] on a belt at ``speed`` [m/s]."""
        return self.t_detect + (float(s) - self.s_detect) / speed

    def line(self, speed: float) -> tuple[float, float]:
        """``(c1, c2)`` of the paper's Eq. (1): t_o(s) = c1 * s + c2, in [s/m] and [s]."""
        return 1.0 / speed, self.t_detect - self.s_detect / speed

    def to_dict(self) -> dict:
        return {"s_detect": self.s_detect, "t_detect": self.t_detect}
