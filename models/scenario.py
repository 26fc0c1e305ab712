"""Scenario: robot + conveyor + object + start state, with t_r(s) and t_o(s).

Scenarios are described by JSON (schema in the README); the shipped presets are JSON files in
``models/scenarios/`` loaded with the same code as a user's file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from intercept.exceptions import InvalidInput, InvalidScenario, ScenarioFileError, UnknownName

from .arrival import SWIVEL_DIRECTIONS, ArrivalModel, RobotArrival
from .conveyor import ConveyedObject, Conveyor
from .ik import GraspIK
from .robot import Robot, shipped_robots
from .timing import TIMING_LAWS, make_timing

__all__ = ["Scenario", "SCENARIOS_DIR", "preset_names"]

SCENARIOS_DIR = Path(__file__).resolve().parent / "scenarios"


def preset_names() -> tuple[str, ...]:
    """Names of the shipped scenarios, in catalogue order."""
    return tuple(json.loads((SCENARIOS_DIR / "index.json").read_text())["presets"])


def _get(d: dict, key: str, where: str, types=None, default: Any = ...):
    if not isinstance(d, dict):
        raise ScenarioFileError(f"{where} must be a JSON object, got {type(d).__name__}")
    if key not in d:
        if default is ...:
            raise ScenarioFileError(f"missing key {where + '.' if where else ''}{key}")
        return default
    v = d[key]
    if types is not None and not isinstance(v, types) or isinstance(v, bool) and types in ((int, float), float):
        raise ScenarioFileError(f"key {where + '.' if where else ''}{key} has the wrong type ({type(v).__name__}): {v!r}")
    return v


class Scenario:
    """One interception problem.

    Attributes:
        name: scenario name.
        robot: the :class:`~intercept.models.robot.Robot` (``.model`` is a ``pinocchio.Model``,
            ``.tool_frame`` a frame name).
        conveyor: the :class:`~intercept.models.conveyor.Conveyor` (belt line, speed, window).
        obj: the :class:`~intercept.models.conveyor.ConveyedObject` (detection s and time).
        q0: start configuration [rad] (read-only array).
        t_now: time [s] at which the robot starts moving (same clock as the detection time).
        swivel: base turning rule, "any", "cw" or "ccw".
        timing: timing law name, "trapezoid" or "ruckig".
        v0: start joint velocity [rad/s] or None (at rest; non-zero needs ruckig).
    """

    def __init__(
        self,
        robot: Robot,
        conveyor: Conveyor,
        obj: ConveyedObject,
        q0,
        *,
        t_now: float = 0.0,
        swivel: str = "any",
        timing: str = "trapezoid",
        v0=None,
        name: str = "custom",
        description: str = "",
    ):
        if not isinstance(robot, Robot):
            raise InvalidScenario(f"robot must be a Robot, got {type(robot).__name__}")
        self.robot = robot
        self.conveyor = conveyor
        self.obj = obj
        q0 = robot.check_configuration(q0, what="q0")
        q0.setflags(write=False)
        self.q0 = q0
        try:
            self.t_now = float(t_now)
        except (TypeError, ValueError) as exc:
            raise InvalidScenario(f"t_now must be a number, got {t_now!r}") from exc
        if not math.isfinite(self.t_now):
            raise InvalidScenario(f"t_now = {t_now!r} must be finite")
        if swivel not in SWIVEL_DIRECTIONS:
            raise InvalidScenario(f"swivel = {swivel!r}; expected one of {', '.join(SWIVEL_DIRECTIONS)}")
        self.swivel = swivel
        if timing not in TIMING_LAWS:
            raise UnknownName("timing law", timing, TIMING_LAWS)
        self.timing = timing
        if v0 is not None:
            v0 = np.array(v0, dtype=float).reshape(-1)
            if v0.size != robot.nq or not np.all(np.isfinite(v0)):
                raise InvalidScenario(f"start_velocity must be {robot.nq} finite numbers, got {v0.tolist()}")
            if np.any(np.abs(v0) > robot.v_max):
                j = int(np.argmax(np.abs(v0) - robot.v_max))
                raise InvalidScenario(f"start_velocity[{j}] = {v0[j]} rad/s exceeds the velocity limit {robot.v_max[j]} rad/s")
            if np.any(v0 != 0) and timing != "ruckig":
                raise InvalidScenario("a non-zero start_velocity needs timing 'ruckig' (the trapezoid starts at rest)")
            v0.setflags(write=False)
        self.v0 = v0
        self.name = name
        self.description = description
        self._ik: GraspIK | None = None
        self._arrival: ArrivalModel | None = None

    # ------------------------------------------------------------------ variants
    def replace(self, **changes) -> "Scenario":
        """A copy with some constructor arguments changed (``timing="ruckig"``, ``swivel="cw"``, ...)."""
        args = dict(
            robot=self.robot, conveyor=self.conveyor, obj=self.obj, q0=self.q0, t_now=self.t_now,
            swivel=self.swivel, timing=self.timing, v0=self.v0, name=self.name, description=self.description,
        )
        unknown = set(changes) - set(args)
        if unknown:
            raise InvalidInput(f"Scenario.replace: unknown field(s) {sorted(unknown)}")
        args.update(changes)
        new = Scenario(**args)
        same_branch = new.robot is self.robot and new.conveyor is self.conveyor and np.array_equal(new.q0, self.q0)
        if same_branch:
            new._ik = self.ik  # the IK table depends only on robot, belt and q0: build once, share
        return new

    # ------------------------------------------------------------------ models
    @property
    def ik(self) -> GraspIK:
        """Branch-keeping IK along the belt (built on first use)."""
        if self._ik is None:
            self._ik = GraspIK(self.robot, self.conveyor, self.q0)
        return self._ik

    @property
    def arrival_model(self) -> ArrivalModel:
        if self._arrival is None:
            r = self.robot
            law = make_timing(self.timing, r.v_max, r.a_max, r.j_max if self.timing == "ruckig" else None)
            self._arrival = ArrivalModel(r, self.ik, self.q0, self.t_now, law, self.swivel, self.v0)
        return self._arrival

    def robot_arrival(self, s: float, swivel: str | None = None) -> RobotArrival:
        """Robot arrival at belt coordinate ``s`` [m]: time, joint target, swivel direction."""
        return self.arrival_model.arrival(s, swivel)

    def robot_arrival_time(self, s: float, swivel: str | None = None) -> float:
        """t_r(s): time [s] at which the robot can be at the grasp pose at ``s`` [m]; ``inf`` if unreachable.

        ``swivel`` overrides the scenario's rule ("cw", "ccw" or "any") for this evaluation.
        """
        return self.arrival_model.arrival(s, swivel).time

    def object_arrival_time(self, s: float) -> float:
        """t_o(s): time [s] at which the object reaches belt coordinate ``s`` [m]."""
        return self.obj.arrival_time(s, self.conveyor.speed)

    @property
    def object_line(self) -> tuple[float, float]:
        """(c1, c2) with t_o(s) = c1 * s + c2 (paper Eq. 1), in [s/m] and [s]."""
        return self.obj.line(self.conveyor.speed)

    def object_position(self, t: float) -> float:
        """Belt coordinate [m] of the object at time ``t`` [s]."""
        return self.obj.s_detect + self.conveyor.speed * (float(t) - self.obj.t_detect)

    # ------------------------------------------------------------------ I/O
    @classmethod
    def preset(cls, name: str) -> "Scenario":
        """A shipped scenario by name (see :func:`preset_names`)."""
        if not isinstance(name, str) or name not in preset_names():
            raise UnknownName("preset", str(name), preset_names())
        return cls.from_file(SCENARIOS_DIR / f"{name}.json")

    @classmethod
    def from_file(cls, path: str | Path) -> "Scenario":
        """Load a scenario from a JSON file (schema in the README). Relative URDF paths are
        resolved against the file's folder."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ScenarioFileError(f"cannot read scenario file {str(path)!r}: {exc.strerror}") from exc
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ScenarioFileError(f"scenario file {str(path)!r} is not valid JSON: {exc.msg} at line {exc.lineno}") from exc
        return cls.from_dict(data, base_dir=path.parent, default_name=path.stem)

    @classmethod
    def from_dict(cls, data: dict, *, base_dir: str | Path | None = None, default_name: str = "custom") -> "Scenario":
        """Build a scenario from a dict with the JSON file's schema."""
        if not isinstance(data, dict):
            raise ScenarioFileError(f"a scenario must be a JSON object, got {type(data).__name__}")
        num = (int, float)
        robot_spec = _get(data, "robot", "", (str, dict))
        if isinstance(robot_spec, str):
            if robot_spec not in shipped_robots():
                raise UnknownName("robot", robot_spec, shipped_robots())
            robot = Robot.preset(robot_spec)
        else:
            urdf = Path(_get(robot_spec, "urdf", "robot", str))
            if not urdf.is_absolute() and base_dir is not None:
                urdf = Path(base_dir) / urdf
            robot = Robot.from_urdf(
                urdf,
                _get(robot_spec, "tool_frame", "robot", str),
                a_max=_get(robot_spec, "acceleration_limits", "robot", (list, int, float)),
                v_max=_get(robot_spec, "velocity_limits", "robot", (list, int, float), None),
                j_max=_get(robot_spec, "jerk_limits", "robot", (list, int, float), None),
                name=_get(robot_spec, "name", "robot", str, None),
            )
        conv = _get(data, "conveyor", "", dict)
        window = _get(conv, "window", "conveyor", list)
        if len(window) != 2 or not all(isinstance(w, num) and not isinstance(w, bool) for w in window):
            raise ScenarioFileError(f"key conveyor.window must be [s_min, s_max] in m, got {window!r}")
        conveyor = Conveyor(
            origin=_get(conv, "origin", "conveyor", list),
            direction=_get(conv, "direction", "conveyor", list),
            speed=_get(conv, "speed", "conveyor", num),
            s_min=window[0],
            s_max=window[1],
            grasp_height=_get(conv, "grasp_height", "conveyor", num, 0.0),
            grasp_yaw=_get(conv, "grasp_yaw", "conveyor", num, 0.0),
        )
        ob = _get(data, "object", "", dict)
        obj = ConveyedObject(_get(ob, "s_detect", "object", num), _get(ob, "t_detect", "object", num, 0.0))
        q0 = _get(data, "q0", "", list)
        return cls(
            robot,
            conveyor,
            obj,
            q0,
            t_now=_get(data, "t_now", "", num, 0.0),
            swivel=_get(data, "swivel", "", str, "any"),
            timing=_get(data, "timing", "", str, "trapezoid"),
            v0=_get(data, "start_velocity", "", list, None),
            name=_get(data, "name", "", str, default_name),
            description=_get(data, "description", "", str, ""),
        )

    def to_dict(self) -> dict:
        """The scenario as a JSON-ready dict (robot by name)."""
        d = {
            "name": self.name,
            "description": self.description,
            "robot": self.robot.name,
            "q0": self.q0.tolist(),
            "t_now": self.t_now,
            "conveyor": self.conveyor.to_dict(),
            "object": self.obj.to_dict(),
            "swivel": self.swivel,
            "timing": self.timing,
        }
        if self.v0 is not None:
            d["start_velocity"] = self.v0.tolist()
        return d

    def __repr__(self) -> str:
        return f"Scenario({self.name!r}, robot={self.robot.name!r}, speed={self.conveyor.speed} m/s, swivel={self.swivel!r})"
