"""The conveyor belt, the object it carries, and the grasp pose at a belt coordinate."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from intercept.exceptions import InvalidScenario

from ._checks import float_vector, show_value

__all__ = ["Conveyor", "ConveyedObject", "X_LIMIT", "H_LIMIT", "SPEED_MIN", "SPEED_MAX", "T_LIMIT", "YAW_LIMIT",
           "BELT_SPEED_MAX", "CELL_LIMIT", "HEIGHT_LIMIT", "GRASP_YAW_LIMIT", "MIN_WINDOW"]


#: Bounds on the inputs, far beyond any real cell but small enough that no time or position
#: computed from them overflows: belt coordinates (the detection) in [m], the object's offset in
#: [m], the belt speed in [m/s], clock times in [s], the object's yaw in [rad].
X_LIMIT = 1e4
H_LIMIT = 1e2
SPEED_MIN = 1e-6
SPEED_MAX = 1e3
T_LIMIT = 1e9
YAW_LIMIT = 1e3

#: Physical ranges of a cell, beyond which a number was typed in another unit; the message says
#: which unit is meant. Belts run at up to ~10 m/s (parcel sorters, baggage handling): a belt
#: speed above 20 m/s is a speed in mm/s (800 for 0.8 m/s).
BELT_SPEED_MAX = 20.0
#: Industrial arms reach at most ~4 m: the belt's origin and window more than 100 m from the
#: robot base are lengths in mm (450 for 0.45 m).
CELL_LIMIT = 100.0
#: The tool above the belt at the catch: within 10 m (more than any arm's reach; 50 mm is 0.05).
HEIGHT_LIMIT = 10.0
#: The grasp yaw is an angle: more than a turn (2 pi rad) either way is an angle in degrees.
GRASP_YAW_LIMIT = 2.0 * math.pi
#: Narrowest tracking window [m]: below a micrometre there is no window to search (the search
#: locates edges to 1e-9 m, and a denormal width leaves no room between its grid points).
MIN_WINDOW = 1e-6

_LENGTH_HINT = "lengths are in m (450 mm is 0.45 m)"


def bounded_real(value, what: str, limit: float, unit: str, *, error=InvalidScenario, hint: str = "") -> float:
    """``float(value)`` if ``value`` is a real number (not a boolean or a string), finite and
    within ``+-limit``; else ``error`` naming ``what`` and the value (and ``hint``, e.g. the unit
    meant, when the value is out of bounds)."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise error(f"{what} must be a number, got {type(value).__name__}: {show_value(value)}")
    tail = f": {hint}" if hint else ""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise error(f"{what} must be a number, got {type(value).__name__}: {show_value(value)}") from None
    except OverflowError:
        raise error(f"{what} = {show_value(value)} is out of bounds (|{what}| <= {limit:g} {unit}){tail}") from None
    if not math.isfinite(v):
        raise error(f"{what} = {show_value(value)} must be finite")
    if abs(v) > limit:
        raise error(f"{what} = {v!r} {unit} is out of bounds (|{what}| <= {limit:g} {unit}){tail}")
    return v


def _vec3(value, what: str, limit: float, hint: str = "") -> np.ndarray:
    arr = float_vector(value, what, "3 numbers", error=InvalidScenario)
    if arr.size != 3:
        raise InvalidScenario(f"{what} must be 3 finite numbers, got {show_value(value)}")
    for i, v in enumerate(arr.tolist()):
        bounded_real(v, f"{what}[{i}]", limit, "m", hint=hint)
    return arr


@dataclass(frozen=True)
class Conveyor:
    """A straight belt in the robot base frame (z up).

    Belt point at coordinate ``s`` [m]: ``origin + s * direction``. The object moves in +direction.

    Attributes:
        origin: a point of the belt line (on the belt surface) in [m], base frame.
        direction: unit vector of the belt motion, horizontal (normalised on construction).
        speed: belt speed in [m/s], in [SPEED_MIN, BELT_SPEED_MAX] = [1e-6, 20].
        s_min, s_max: the tracking window in belt coordinates [m] where the robot may catch,
            each within +-CELL_LIMIT = 100 m (so are the origin's coordinates), at least
            MIN_WINDOW = 1e-6 m wide.
        grasp_height: tool height above the belt surface at the catch in [m] (approach height),
            within +-HEIGHT_LIMIT = 10 m.
        grasp_yaw: angle in [rad] of the tool x axis from the belt direction, about the vertical,
            within +-GRASP_YAW_LIMIT = 2 pi rad.

    The ranges are physical: a value far outside one was typed in another unit (a speed in
    mm/s, a length in mm, an angle in degrees), and the message names the unit meant.

    Raises:
        InvalidScenario: a value is not a number (booleans and strings are refused), not finite,
            out of the ranges above, or the direction is zero or not horizontal.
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
        origin = _vec3(self.origin, "conveyor origin", CELL_LIMIT, f"a belt that far from the robot base is out of reach: {_LENGTH_HINT}")
        # Direction: only its orientation matters. Scale by the largest component before
        # normalising, so that neither huge nor tiny components overflow or underflow the norm.
        direction = _vec3(self.direction, "conveyor direction", math.inf)
        scale = float(np.max(np.abs(direction)))
        if scale == 0.0:
            raise InvalidScenario(f"conveyor direction {direction.tolist()} has zero length")
        direction = direction / scale
        direction = direction / float(np.linalg.norm(direction))
        if abs(direction[2]) > 1e-6:
            raise InvalidScenario(
                f"conveyor direction {direction.tolist()} is not horizontal (z component "
                f"{direction[2]:.3g}); the grasp pose assumes a level belt"
            )
        speed = bounded_real(self.speed, "conveyor speed", math.inf, "m/s")
        if speed <= 0:
            raise InvalidScenario(f"conveyor speed = {speed!r} m/s must be > 0")
        if not SPEED_MIN <= speed <= BELT_SPEED_MAX:
            hint = "" if speed < SPEED_MIN else ": belt speeds are in m/s" + (
                f" ({speed:g} mm/s is {speed / 1000:g} m/s)" if speed <= 1000 * BELT_SPEED_MAX else "")
            raise InvalidScenario(
                f"conveyor speed = {speed!r} m/s is out of bounds ({SPEED_MIN:g} to {BELT_SPEED_MAX:g} m/s){hint}"
            )
        s_min = bounded_real(self.s_min, "window s_min", CELL_LIMIT, "m", hint=_LENGTH_HINT)
        s_max = bounded_real(self.s_max, "window s_max", CELL_LIMIT, "m", hint=_LENGTH_HINT)
        if not s_min < s_max:
            raise InvalidScenario(f"tracking window [{s_min}, {s_max}] m is empty or inverted (need s_min < s_max)")
        if s_max - s_min < MIN_WINDOW:
            raise InvalidScenario(f"tracking window [{s_min!r}, {s_max!r}] m is {s_max - s_min:.3g} m wide: "
                                  f"give at least {MIN_WINDOW:g} m (lengths are in m)")
        height = bounded_real(self.grasp_height, "grasp_height", HEIGHT_LIMIT, "m", hint=_LENGTH_HINT)
        yaw = bounded_real(self.grasp_yaw, "grasp_yaw", GRASP_YAW_LIMIT, "rad",
                           hint=f"angles are in rad (90 degrees is {math.pi / 2:.6g})")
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
        rotation = np.column_stack([x_axis, y_axis, down])
        for arr in (origin, direction, rotation):
            arr.setflags(write=False)  # frozen: a cached answer can never go stale
        object.__setattr__(self, "_rotation", rotation)

    def __setstate__(self, state: dict) -> None:  # unpickled: its arrays read-only again
        for v in state.values():
            if isinstance(v, np.ndarray):
                v.setflags(write=False)
        self.__dict__.update(state)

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
    """An object detected at belt coordinate ``s_detect`` [m] at time ``t_detect`` [s].

    ``|s_detect| <= X_LIMIT`` (1e4 m) and ``|t_detect| <= T_LIMIT`` (1e9 s), else InvalidScenario.

    Attributes:
        s_detect, t_detect: where and when it was detected [m], [s].
        offset: lateral position [m] across the belt, to the left of the belt line seen from
            above facing the belt direction (default 0: on the line), ``|offset| <= H_LIMIT``.
        yaw: its grasp's turn [rad] about the vertical, added to the belt's ``grasp_yaw``
            (default 0), ``|yaw| <= YAW_LIMIT``.
        id: a name for it in a stream of objects (a str or an int; None: unnamed).

    The grasp point and orientation follow ``offset`` and ``yaw``
    (:func:`intercept.models.cell.object_conveyor`); a :class:`Scenario` plans an object on the
    belt line only (give it the object's grasp line as its conveyor).
    """

    s_detect: float
    t_detect: float = 0.0
    offset: float = 0.0
    yaw: float = 0.0
    id: "str | int | None" = None

    def __post_init__(self):
        object.__setattr__(self, "s_detect", bounded_real(self.s_detect, "object s_detect", X_LIMIT, "m"))
        object.__setattr__(self, "t_detect", bounded_real(self.t_detect, "object t_detect", T_LIMIT, "s"))
        object.__setattr__(self, "offset", bounded_real(self.offset, "object offset", H_LIMIT, "m"))
        object.__setattr__(self, "yaw", bounded_real(self.yaw, "object yaw", YAW_LIMIT, "rad"))
        oid = self.id
        if oid is not None:
            if isinstance(oid, (bool, np.bool_)) or not isinstance(oid, (str, int, np.integer)):
                raise InvalidScenario(f"object id must be a str or an int, got {type(oid).__name__}: {show_value(oid)}")
            object.__setattr__(self, "id", int(oid) if isinstance(oid, np.integer) else oid)

    @property
    def on_line(self) -> bool:
        """True if the object lies on the belt line with the belt's grasp yaw (offset and yaw 0)."""
        return self.offset == 0.0 and self.yaw == 0.0

    def arrival_time(self, s: float, speed: float) -> float:
        """Time [s] at which the object reaches belt coordinate ``s`` [m] on a belt at ``speed`` [m/s]."""
        return self.t_detect + (float(s) - self.s_detect) / speed

    def line(self, speed: float) -> tuple[float, float]:
        """``(c1, c2)`` of the paper's Eq. (1): t_o(s) = c1 * s + c2, in [s/m] and [s]."""
        return 1.0 / speed, self.t_detect - self.s_detect / speed

    def to_dict(self) -> dict:
        """``s_detect`` and ``t_detect`` (a scenario's ``object``), and ``offset``, ``yaw``,
        ``id`` where they are set."""
        d: dict = {"s_detect": self.s_detect, "t_detect": self.t_detect}
        if self.offset != 0.0:
            d["offset"] = self.offset
        if self.yaw != 0.0:
            d["yaw"] = self.yaw
        if self.id is not None:
            d["id"] = self.id
        return d
