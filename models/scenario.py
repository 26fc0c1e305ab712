"""Scenario: robot + conveyor + object + start state, with t_r(s) and t_o(s).

Scenarios are described by JSON (schema in the README); the shipped presets are JSON files in
``models/scenarios/`` loaded with the same code as a user's file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

import numpy as np

from intercept.exceptions import InvalidInput, InvalidScenario, ScenarioFileError, UnknownName

import math
import threading

from .arrival import BRANCH_RULES, SWIVEL_DIRECTIONS, ArrivalModel, RobotArrival
from .cell import Cell
from ._checks import float_vector, path_arg, regular_file, show_value
from .conveyor import T_LIMIT, ConveyedObject, Conveyor, bounded_real
from .hold import CATCH_RULES, MAX_HOLD
from .ik import AnalyticBranchIK, NumericBranchIK
from .robot import Robot
from .scenario_file import scenario_arguments
from .timing import TIMING_LAWS, make_timing

__all__ = ["Scenario", "SCENARIOS_DIR", "preset_names"]

SCENARIOS_DIR = Path(__file__).resolve().parent / "scenarios"

#: Largest scenario file read [bytes].
MAX_SCENARIO_BYTES = 1_000_000


#: The scenario's options as types (editors and type checkers catch a typo).
Swivel = Literal["any", "cw", "ccw"]
TimingName = Literal["trapezoid", "ruckig"]
BranchRule = Literal["any", "start"]
CatchRule = Literal["at-rest", "velocity-matched"]


def preset_names() -> tuple[str, ...]:
    """Names of the shipped scenarios, in catalogue order."""
    return tuple(json.loads((SCENARIOS_DIR / "index.json").read_text())["presets"])


def _time(value: Any, what: str) -> float:
    """A clock time [s]: a real number (not a boolean), finite, within +-T_LIMIT."""
    return bounded_real(value, what, T_LIMIT, "s", error=InvalidScenario)


def _no_duplicates(pairs: list) -> dict:
    """``object_pairs_hook`` refusing a key given twice in one object (JSON would keep the last)."""
    d: dict = {}
    for k, v in pairs:
        if k in d:
            raise ScenarioFileError(f"key {k!r} appears twice in one object of the scenario file")
        d[k] = v
    return d


def _belt_coordinate(s) -> float:
    """A belt coordinate [m] from the caller: a finite real number, else InvalidInput naming it."""
    if isinstance(s, (bool, str, bytes)) or s is None:
        raise InvalidInput(f"belt coordinate s must be a number in m, got {show_value(s)}")
    try:
        x = float(s)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidInput(f"belt coordinate s must be a number in m, got {show_value(s)}") from exc
    if not math.isfinite(x):
        raise InvalidInput(f"belt coordinate s = {show_value(s)} must be finite")
    return x


def _swivel_arg(swivel):
    if swivel is not None and (not isinstance(swivel, str) or swivel not in SWIVEL_DIRECTIONS):
        raise InvalidInput(f"swivel = {show_value(swivel)}; expected one of {', '.join(SWIVEL_DIRECTIONS)} (or None)")
    return swivel


def _stopping_distance(v: float, a: float, j: float | None) -> float:
    """Distance [rad or m] a joint moving at speed |v| needs to stop (zero start acceleration)
    under acceleration limit a and jerk limit j (None or inf: infinite jerk)."""
    v = abs(v)
    if j is None or not math.isfinite(j):
        return v * v / (2.0 * a)
    if v > a * a / j:
        return v * v / (2.0 * a) + v * a / (2.0 * j)
    return v ** 1.5 / math.sqrt(j)


def _check_stoppable(robot: Robot, q0, v0, timing: str) -> None:
    """Refuse a start state whose velocity cannot be brought to rest inside the joint limits."""
    jerk = robot.j_max if timing == "ruckig" else None
    for i, v in enumerate(v0):
        if v == 0:
            continue
        d = _stopping_distance(float(v), float(robot.a_max[i]), None if jerk is None else float(jerk[i]))
        stop = float(q0[i]) + math.copysign(d, float(v))
        lo, hi = float(robot.q_lower[i]), float(robot.q_upper[i])
        if stop > hi + 1e-12 or stop < lo - 1e-12:
            limit = hi if v > 0 else lo
            raise InvalidScenario(
                f"start state of joint {robot.joint_names[i]!r} cannot stop inside its limits: at q = {float(q0[i]):.6g} "
                f"moving {float(v):.6g}/s it needs {d:.4g} to stop (acceleration limit {float(robot.a_max[i]):.4g}), "
                f"past its limit {limit:.6g}"
            )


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
        branch: IK branch rule, "any" (every configuration: the minimum-time catch) or "start"
            (keep the start configuration's shoulder / elbow / wrist flags, the paper's setting).
        timing: timing law name, "trapezoid" or "ruckig".
        v0: start joint velocity [rad/s] or None (at rest; non-zero needs ruckig).
        catch: "at-rest" (the tool arrives at the grasp pose at rest, the paper's rule) or
            "velocity-matched" (it arrives moving with the belt: joint velocity
            ``J^+ [v_belt; 0]`` at the grasp, t_r the minimum time to that state).
        grasp_hold: seconds [s] the tool follows the belt after the catch (velocity-matched
            only; 0: none). A catch is admissible only if the whole hold stays within the joint
            position, velocity and acceleration limits and the tracking window.
        cell: the pick-and-place cell (:class:`~intercept.models.cell.Cell`: the place
            configuration and the release time) a stream of objects is carried to
            (:mod:`intercept.stream`), or None (the place is ``q0``, no release time);
            :attr:`place` is its place configuration.
    """

    def __init__(
        self,
        robot: Robot,
        conveyor: Conveyor,
        obj: ConveyedObject,
        q0,
        *,
        t_now: float = 0.0,
        swivel: "Swivel" = "any",
        timing: "TimingName" = "trapezoid",
        v0=None,
        branch: "BranchRule" = "any",
        name: str = "custom",
        description: str = "",
        catch: "CatchRule" = "at-rest",
        grasp_hold: float = 0.0,
        cell: "Cell | None" = None,
    ):
        if not isinstance(robot, Robot):
            raise InvalidScenario(f"robot must be a Robot, got {type(robot).__name__}")
        if not isinstance(conveyor, Conveyor):
            raise InvalidScenario(f"conveyor must be a Conveyor, got {type(conveyor).__name__}: {show_value(conveyor)}")
        if not isinstance(obj, ConveyedObject):
            raise InvalidScenario(f"obj must be a ConveyedObject, got {type(obj).__name__}: {show_value(obj)}")
        if not obj.on_line:
            raise InvalidScenario(f"the scenario's object has offset {obj.offset!r} m / yaw {obj.yaw!r} rad: a scenario plans "
                                  "an object on its conveyor's line; give it the object's grasp line as its conveyor "
                                  "(intercept.models.cell.object_conveyor) or use intercept.stream")
        for label, text in (("name", name), ("description", description)):
            if not isinstance(text, str):
                raise InvalidScenario(f"{label} must be a str, got {type(text).__name__}: {show_value(text)}")
        self.robot = robot
        self.conveyor = conveyor
        self.obj = obj
        q0 = robot.check_configuration(q0, what="q0")
        q0.setflags(write=False)
        self.q0 = q0
        self.t_now = _time(t_now, "t_now")
        if not isinstance(swivel, str) or swivel not in SWIVEL_DIRECTIONS:
            raise InvalidScenario(f"swivel = {show_value(swivel)}; expected one of {', '.join(SWIVEL_DIRECTIONS)}")
        self.swivel = swivel
        if not isinstance(branch, str) or branch not in BRANCH_RULES:
            raise InvalidScenario(f"branch = {show_value(branch)}; expected one of {', '.join(BRANCH_RULES)}")
        self.branch = branch
        if not isinstance(timing, str) or timing not in TIMING_LAWS:
            raise UnknownName("timing law", timing if isinstance(timing, str) else show_value(timing), TIMING_LAWS)
        self.timing = timing
        if v0 is not None:
            v0 = robot.arm_values(float_vector(v0, "start_velocity", f"{robot.nq} numbers in rad/s", error=InvalidScenario))
            if v0.size != robot.nq or not np.all(np.isfinite(v0)):
                raise InvalidScenario(f"start_velocity must be {robot.nq} finite numbers, got {v0.tolist()}")
            if np.any(np.abs(v0) > robot.v_max):
                j = int(np.argmax(np.abs(v0) - robot.v_max))
                raise InvalidScenario(f"start_velocity[{j}] = {v0[j]} rad/s exceeds the velocity limit {robot.v_max[j]} rad/s")
            if np.any(v0 != 0) and timing != "ruckig":
                raise InvalidScenario("a non-zero start_velocity needs timing 'ruckig' (the trapezoid starts at rest)")
            _check_stoppable(robot, q0, v0, timing)
            v0.setflags(write=False)
        self.v0 = v0
        if not isinstance(catch, str) or catch not in CATCH_RULES:
            raise InvalidScenario(f"catch = {show_value(catch)}; expected one of {', '.join(CATCH_RULES)}")
        self.catch = catch
        hold = bounded_real(grasp_hold, "grasp_hold", math.inf, "s")
        if not 0.0 <= hold <= MAX_HOLD:
            raise InvalidScenario(f"grasp_hold = {hold!r} s must be between 0 and {MAX_HOLD:g} s")
        if hold > 0.0 and catch != "velocity-matched":
            raise InvalidScenario(f"grasp_hold = {hold!r} s needs catch 'velocity-matched' (a tool at rest cannot "
                                  "follow the belt without a velocity jump)")
        self.grasp_hold = hold
        if cell is not None:
            if not isinstance(cell, Cell):
                raise InvalidScenario(f"cell must be a Cell, got {type(cell).__name__}: {show_value(cell)}")
            if cell.place is not None:
                robot.check_configuration(cell.place, what="cell.place")
        self.cell = cell
        self.name = name
        self.description = description
        # IK back end and tables, shared by replace() copies with the same robot, belt and q0.
        self._shared: dict = {"lock": threading.Lock()}
        self._arrival: ArrivalModel | None = None
        self._arrival_key: tuple | None = None  # what the model was built for (see _model_key)

    # ------------------------------------------------------------------ variants
    def replace(self, **changes) -> "Scenario":
        """A copy with some constructor arguments changed (``timing="ruckig"``, ``swivel="cw"``,
        ``obj=ConveyedObject(...)`` for the next object: the arrival table and exact edges are
        shared, so it plans in a fraction of the first plan's time, and where only the object
        changes the arrival model too, with the t_r values it has computed; ``object=`` is
        accepted too, as the JSON key is called)."""
        if "object" in changes:
            if "obj" in changes:
                raise InvalidInput("Scenario.replace: give obj= or object=, not both")
            changes["obj"] = changes.pop("object")
        args = dict(
            robot=self.robot, conveyor=self.conveyor, obj=self.obj, q0=self.q0, t_now=self.t_now,
            swivel=self.swivel, timing=self.timing, v0=self.v0, branch=self.branch, name=self.name,
            description=self.description, catch=self.catch, grasp_hold=self.grasp_hold, cell=self.cell,
        )
        unknown = set(changes) - set(args)
        if unknown:
            raise InvalidInput(f"Scenario.replace: unknown field(s) {sorted(unknown)}; fields: {', '.join(args)}")
        args.update(changes)
        new = Scenario(**args)
        # equal start values are the same arrays (the arrival model's key compares them by identity)
        if new.q0 is not self.q0 and np.array_equal(new.q0, self.q0):
            new.q0 = self.q0
        if new.v0 is not self.v0 and new.v0 is not None and self.v0 is not None and np.array_equal(new.v0, self.v0):
            new.v0 = self.v0
        if new.robot is self.robot and new.conveyor is self.conveyor and new.q0 is self.q0:
            new._shared = self._shared  # IK back end and tables: built once, shared
            k, now = self._arrival_key, new._model_key()
            if (changes and self._arrival is not None and self._model_is_current()
                    and all(a is b for a, b in zip(k[:4], now[:4])) and k[4:] == now[4:]):
                # the same start state, clock and rules (only the object, names, the hold or the
                # cell changed): t_r does not depend on them, so one arrival model and its cache
                # (replace() with no change: a fresh model on the shared tables, as a benchmark
                # or an evaluation count needs)
                # (taken when first used, if the copy's rules and clock are still the original's)
                new._arrival, new._arrival_key = self._arrival, new._model_key()
        return new

    @property
    def place(self) -> np.ndarray:
        """The cell's place configuration [rad] (read-only): ``cell.place``, else ``q0``."""
        cell = self.cell
        return self.q0 if cell is None or cell.place is None else cell.place

    # ------------------------------------------------------------------ models
    @property
    def ik(self):
        """IK back end of the grasp poses along the belt: closed form (every branch) where the
        arm allows it (:class:`~intercept.models.ik.AnalyticBranchIK`), else the numeric
        continuation on the start branch (:class:`~intercept.models.ik.NumericBranchIK`)."""
        shared = self._shared
        ik = shared.get("ik")
        if ik is None:
            with shared["lock"]:
                ik = shared.get("ik")
                if ik is None:
                    if self.robot.analytic_ik is not None:
                        ik = AnalyticBranchIK(self.robot, self.conveyor)
                    else:
                        ik = NumericBranchIK(self.robot, self.conveyor, self.q0)
                    shared["ik"] = ik
        return ik

    def _model_key(self) -> tuple:
        """What the arrival model depends on (objects by identity, the rest by value; read on
        every access of :attr:`arrival_model`, so no array work): a model built for another key
        (attributes set after it was built or handed over by :meth:`replace`) is not used."""
        return (self.robot, self.conveyor, self.q0, self.v0, self.t_now, self.timing, self.swivel, self.branch,
                self.catch)

    def _model_is_current(self) -> bool:
        k, now = self._arrival_key, self._model_key()
        return k is not None and all(a is b for a, b in zip(k[:4], now[:4])) and k[4:] == now[4:]

    @property
    def arrival_model(self) -> ArrivalModel:
        model = self._arrival
        if model is not None and not self._model_is_current():
            model = None
        if model is None:
            r = self.robot
            law = make_timing(self.timing, r.v_max, r.a_max, r.j_max if self.timing == "ruckig" else None)
            ik = self.ik
            labels = self._shared.get("start_labels")
            if labels is None:
                labels = self._shared["start_labels"] = ik.start_labels(self.q0)
            model = ArrivalModel(r, self.conveyor, ik, self.q0, self.t_now, law, self.swivel, self.branch,
                                 labels, self.v0, self._shared, self.catch)
            self._arrival, self._arrival_key = model, self._model_key()
        return model

    def robot_arrival(self, s: float, swivel: str | None = None) -> RobotArrival:
        """Robot arrival at belt coordinate ``s`` [m]: time, joint target, swivel direction, branch."""
        return self.arrival_model.arrival(_belt_coordinate(s), _swivel_arg(swivel))

    def robot_arrival_time(self, s: float, swivel: str | None = None) -> float:
        """t_r(s): time [s] at which the robot can be at the grasp pose at ``s`` [m]; ``inf`` if unreachable.

        ``swivel`` overrides the scenario's rule ("cw", "ccw" or "any") for this evaluation.
        """
        return self.arrival_model.arrival(_belt_coordinate(s), _swivel_arg(swivel)).time

    def robot_arrival_times(self, s, swivel: str | None = None) -> np.ndarray:
        """t_r at each belt coordinate of the array ``s`` [m], in [s] (``inf`` where unreachable):
        one vectorised call, the same values as :meth:`robot_arrival_time` point by point
        (``swivel`` overrides the scenario's rule as there)."""
        try:
            arr = np.asarray(s, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidInput(f"belt coordinates must be an array of numbers in m, got {show_value(s)}") from exc
        if not np.all(np.isfinite(arr)):
            raise InvalidInput("belt coordinates must be finite numbers in m")
        return self.arrival_model.times(arr.reshape(-1), _swivel_arg(swivel)).reshape(arr.shape)

    def object_arrival_time(self, s: float) -> float:
        """t_o(s): time [s] at which the object reaches belt coordinate ``s`` [m]."""
        return self.obj.arrival_time(_belt_coordinate(s), self.conveyor.speed)

    @property
    def object_line(self) -> tuple[float, float]:
        """(c1, c2) with t_o(s) = c1 * s + c2 (paper Eq. 1), in [s/m] and [s]."""
        return self.obj.line(self.conveyor.speed)

    def object_position(self, t: float) -> float:
        """Belt coordinate [m] of the object at time ``t`` [s].

        Raises:
            InvalidInput: ``t`` is not a real number (a string, a boolean, None) or not finite.
        """
        if isinstance(t, float) and math.isfinite(t):
            x = float(t)  # the planner's own calls: no further checks
        else:
            x = bounded_real(t, "time t", 1e3 * T_LIMIT, "s", error=InvalidInput)  # beyond any catch time
        return self.obj.s_detect + self.conveyor.speed * (x - self.obj.t_detect)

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
        resolved against the file's folder.

        Raises:
            InvalidInput: ``path`` is not a path (str or os.PathLike).
            ScenarioFileError: the file cannot be read, is not UTF-8 JSON, or breaks the schema
                (unknown, missing or mistyped key: the message names it).
        """
        path = path_arg(path, "scenario")
        where = str(path)
        regular_file(path, "scenario", MAX_SCENARIO_BYTES, ScenarioFileError)
        try:
            raw = path.read_bytes()
        except OSError as exc:
            raise ScenarioFileError(f"cannot read scenario file {where!r}: {exc.strerror or exc}") from exc
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise ScenarioFileError(
                f"scenario file {where!r} is not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); "
                "scenario files are UTF-8 JSON"
            ) from None
        try:
            data = json.loads(text, object_pairs_hook=_no_duplicates)
        except ScenarioFileError:
            raise
        except json.JSONDecodeError as exc:
            raise ScenarioFileError(f"scenario file {where!r} is not valid JSON: {exc.msg} at line {exc.lineno}") from None
        except RecursionError:
            raise ScenarioFileError(f"scenario file {where!r} is nested too deeply to be a scenario") from None
        except ValueError as exc:  # e.g. an integer with more digits than Python converts
            raise ScenarioFileError(f"scenario file {where!r} is not usable JSON: {str(exc).splitlines()[0]}") from None
        return cls.from_dict(data, base_dir=path.parent, default_name=path.stem)

    @staticmethod
    def json_schema() -> dict:
        """The JSON Schema (draft 2020-12) of scenario files, shipped as
        ``intercept/schema/scenario.schema.json``."""
        import json
        from importlib import resources

        return json.loads(resources.files("intercept").joinpath("schema/scenario.schema.json").read_text())

    @classmethod
    def from_dict(cls, data: dict, *, base_dir: str | Path | None = None, default_name: str = "custom") -> "Scenario":
        """Build a scenario from a dict with the JSON file's schema.

        The schema is applied strictly: unknown keys at any level are refused, numbers must be
        numbers (not booleans or strings) and vectors flat lists of numbers of the right length.

        Raises:
            ScenarioFileError: a key is unknown, missing or mistyped (the message names it).
            InvalidScenario, UnknownName: the values are inconsistent (named in the message).
        """
        return cls(**scenario_arguments(data, base_dir, default_name))

    def to_dict(self) -> dict:
        """The scenario as a JSON-ready dict: ``Scenario.from_dict(s.to_dict())`` is the same
        scenario (a shipped robot by name, any other by its URDF and limits).

        Raises:
            InvalidInput: the robot cannot be written (see :meth:`Robot.to_spec`).
        """
        d = {
            "name": self.name,
            "description": self.description,
            "robot": self.robot.to_spec(),
            "q0": self.q0.tolist(),
            "t_now": self.t_now,
            "conveyor": self.conveyor.to_dict(),
            "object": self.obj.to_dict(),
            "swivel": self.swivel,
            "branch": self.branch,
            "timing": self.timing,
        }
        if self.v0 is not None:
            d["start_velocity"] = self.v0.tolist()
        if self.catch != "at-rest" or self.grasp_hold:
            d["catch"] = self.catch
            d["grasp_hold"] = self.grasp_hold
        if self.cell is not None:
            d["cell"] = self.cell.to_dict()
        return d

    # ------------------------------------------------------------------ pickling
    def __getstate__(self) -> dict:
        """What defines the scenario (robot, belt, object, start state, rules): the IK back end,
        the arrival model and its tables are per process and rebuilt when first used."""
        state = dict(self.__dict__)
        for k in ("_shared", "_arrival", "_arrival_key"):
            state.pop(k, None)
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        for k in ("q0", "v0"):
            arr = state.get(k)
            if isinstance(arr, np.ndarray):
                arr.setflags(write=False)
        self._shared = {"lock": threading.Lock()}
        self._arrival, self._arrival_key = None, None

    def __repr__(self) -> str:
        return f"Scenario({self.name!r}, robot={self.robot.name!r}, speed={self.conveyor.speed} m/s, swivel={self.swivel!r})"
