"""Reading a scenario file's dict (the README's schema, applied strictly): every key checked,
numbers as numbers, vectors as flat lists of the right length; the arguments of ``Scenario``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from intercept.exceptions import InvalidInput, ScenarioFileError, UnknownName

from ._checks import path_arg, show_value
from .cell import CELL_KEYS, Cell
from .conveyor import ConveyedObject, Conveyor
from .robot import SHIPPED_PREFIX, Robot, shipped_robots, shipped_urdf

__all__ = ["scenario_arguments", "TOP_KEYS", "CONVEYOR_KEYS", "OBJECT_KEYS", "ROBOT_KEYS"]

#: Keys a scenario file may hold, per level (the README's schema); anything else is refused.
TOP_KEYS = ("name", "description", "robot", "q0", "t_now", "conveyor", "object", "swivel", "branch", "timing", "start_velocity", "catch", "grasp_hold", "cell")
CONVEYOR_KEYS = ("origin", "direction", "speed", "window", "grasp_height", "grasp_yaw")
OBJECT_KEYS = ("s_detect", "t_detect")
ROBOT_KEYS = ("urdf", "tool_frame", "acceleration_limits", "velocity_limits", "jerk_limits", "position_limits", "name")


def _key(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def _check_keys(d: dict, allowed: tuple, where: str) -> None:
    """Refuse keys outside ``allowed`` (typos would otherwise be ignored silently)."""
    for k in d:
        if k not in allowed:
            place = f"in {where}" if where else "at the top level"
            raise ScenarioFileError(f"unknown key {show_value(k)} {place} of the scenario; allowed: {', '.join(allowed)}")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _number(v: Any, name: str) -> float:
    """A JSON number as a float (not a boolean, not a string), else :class:`ScenarioFileError`."""
    if not _is_number(v):
        raise ScenarioFileError(f"key {name} has the wrong type ({type(v).__name__}): {show_value(v)}; expected a number")
    try:
        return float(v)
    except OverflowError:
        raise ScenarioFileError(f"key {name} = {show_value(v)} is too large to be a number of this scenario") from None


def _get(d: dict, key: str, where: str, types=None, default: Any = ...):
    if not isinstance(d, dict):
        raise ScenarioFileError(f"{where or 'the scenario'} must be a JSON object, got {type(d).__name__}")
    if key not in d:
        if default is ...:
            raise ScenarioFileError(f"missing key {_key(where, key)}")
        return default
    v = d[key]
    if types is not None and not isinstance(v, types) or isinstance(v, bool) and types in ((int, float), float):
        raise ScenarioFileError(f"key {_key(where, key)} has the wrong type ({type(v).__name__}): {show_value(v)}")
    return v


def _get_number(d: dict, key: str, where: str, default: Any = ...) -> Any:
    v = _get(d, key, where, None, default)
    return v if key not in d else _number(v, _key(where, key))


def _get_vector(d: dict, key: str, where: str, n: int | None = None, default: Any = ...) -> Any:
    """A flat JSON list of numbers (of length ``n`` if given) as a list of floats."""
    v = _get(d, key, where, None, default)
    if key not in d:
        return v
    name = _key(where, key)
    if not isinstance(v, (list, tuple)):
        raise ScenarioFileError(f"key {name} has the wrong type ({type(v).__name__}): {show_value(v)}; expected a list of numbers")
    if n is not None and len(v) != n:
        raise ScenarioFileError(f"key {name} must be a list of {n} numbers, got {len(v)}: {show_value(v)}")
    return [_number(x, f"{name}[{i}]") for i, x in enumerate(v)]


def _get_limits(d: dict, key: str, where: str, default: Any = ...) -> Any:
    """Joint limits: one number for every joint, or a flat list of numbers."""
    v = _get(d, key, where, None, default)
    if key not in d:
        return v
    if isinstance(v, (list, tuple)):
        return _get_vector(d, key, where)
    return _number(v, _key(where, key))



def scenario_arguments(data: dict, base_dir: str | Path | None = None, default_name: str = "custom") -> dict:
    """The keyword arguments of ``Scenario`` from a dict in the scenario file's schema.

    Raises:
        ScenarioFileError: a key is unknown, missing or mistyped (the message names it).
        InvalidScenario, UnknownName: the values are inconsistent (named in the message).
    """
    if not isinstance(data, dict):
        raise ScenarioFileError(f"a scenario must be a JSON object, got {type(data).__name__}")
    if base_dir is not None:
        base_dir = path_arg(base_dir, "base_dir")
    if not isinstance(default_name, str):
        raise InvalidInput(f"default_name must be a str, got {type(default_name).__name__}: {show_value(default_name)}")
    _check_keys(data, TOP_KEYS, "")
    robot_spec = _get(data, "robot", "", (str, dict))
    if isinstance(robot_spec, str):
        if robot_spec not in shipped_robots():
            raise UnknownName("robot", robot_spec, shipped_robots())
        robot = Robot.preset(robot_spec)
    else:
        _check_keys(robot_spec, ROBOT_KEYS, "robot")
        urdf_text = _get(robot_spec, "urdf", "robot", str)
        if urdf_text == "":
            raise ScenarioFileError("key robot.urdf is an empty URDF path")
        if urdf_text.startswith(SHIPPED_PREFIX):  # package://intercept/robots/irb120.urdf, ROS-style
            try:
                urdf = shipped_urdf(urdf_text, error=ScenarioFileError)
            except ScenarioFileError as exc:
                raise ScenarioFileError(f"key robot.urdf: {exc}") from None
        else:
            urdf = Path(urdf_text)
            if not urdf.is_absolute() and base_dir is not None:
                urdf = Path(base_dir) / urdf
        q_lo = q_hi = None
        if "position_limits" in robot_spec:
            pl = robot_spec["position_limits"]
            if not (isinstance(pl, list) and len(pl) == 2):
                raise ScenarioFileError(f"key robot.position_limits must be [[lower per joint], [upper per joint]] in rad, got {show_value(pl)}")
            q_lo = _get_vector({"lower": pl[0]}, "lower", "robot.position_limits")
            q_hi = _get_vector({"upper": pl[1]}, "upper", "robot.position_limits")
        robot = Robot.from_urdf(
            urdf,
            _get(robot_spec, "tool_frame", "robot", str),
            a_max=_get_limits(robot_spec, "acceleration_limits", "robot"),
            v_max=_get_limits(robot_spec, "velocity_limits", "robot", None),
            j_max=_get_limits(robot_spec, "jerk_limits", "robot", None),
            name=_get(robot_spec, "name", "robot", str, None),
            q_lower=q_lo,
            q_upper=q_hi,
        )
    conv = _get(data, "conveyor", "", dict)
    _check_keys(conv, CONVEYOR_KEYS, "conveyor")
    window = _get(conv, "window", "conveyor", list)
    if len(window) != 2:
        raise ScenarioFileError(f"key conveyor.window must be [s_min, s_max] in m, got {show_value(window)}")
    window = _get_vector(conv, "window", "conveyor", 2)
    conveyor = Conveyor(
        origin=_get_vector(conv, "origin", "conveyor", 3),
        direction=_get_vector(conv, "direction", "conveyor", 3),
        speed=_get_number(conv, "speed", "conveyor"),
        s_min=window[0],
        s_max=window[1],
        grasp_height=_get_number(conv, "grasp_height", "conveyor", 0.0),
        grasp_yaw=_get_number(conv, "grasp_yaw", "conveyor", 0.0),
    )
    ob = _get(data, "object", "", dict)
    _check_keys(ob, OBJECT_KEYS, "object")
    obj = ConveyedObject(_get_number(ob, "s_detect", "object"), _get_number(ob, "t_detect", "object", 0.0))
    q0 = _get_vector(data, "q0", "")
    cell = None
    if "cell" in data:
        cd = _get(data, "cell", "", dict)
        _check_keys(cd, CELL_KEYS, "cell")
        cell = Cell(place=_get_vector(cd, "place", "cell", None, None),
                    release_time=_get_number(cd, "release_time", "cell", 0.0))
    return dict(
        robot=robot,
        conveyor=conveyor,
        obj=obj,
        q0=q0,
        t_now=_get_number(data, "t_now", "", 0.0),
        swivel=_get(data, "swivel", "", str, "any"),
        timing=_get(data, "timing", "", str, "trapezoid"),
        v0=_get_vector(data, "start_velocity", "", None, None),
        branch=_get(data, "branch", "", str, "any"),
        name=_get(data, "name", "", str, default_name),
        description=_get(data, "description", "", str, ""),
        catch=_get(data, "catch", "", str, "at-rest"),
        grasp_hold=_get_number(data, "grasp_hold", "", 0.0),
        cell=cell,
    )
