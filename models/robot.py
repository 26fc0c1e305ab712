"""Robot arms: a Pinocchio model from a URDF, a tool frame and joint limits.

A :class:`Robot` owns its own ``pinocchio.Data``. It knows nothing about conveyors; grasp poses and
inverse kinematics live in :mod:`intercept.models.ik`.
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import threading
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Sequence

import numpy as np
import pinocchio as pin

from intercept.exceptions import (
    ConfigurationOutOfLimits,
    InvalidInput,
    InvalidScenario,
    UnknownName,
)

from ._checks import float_vector, path_arg, regular_file, show_value

#: Largest URDF file read [bytes] (a robot description is a few hundred kB at most).
MAX_URDF_BYTES = 50_000_000

__all__ = ["Robot", "ROBOTS_DIR", "shipped_robots"]

ROBOTS_DIR = Path(__file__).resolve().parent / "robots"
#: A URDF path starting with this names a URDF shipped with the package (ROS style).
SHIPPED_PREFIX = "package://intercept/robots/"


def shipped_urdf(text: str, error=InvalidInput) -> Path:
    """The file of ``package://intercept/robots/NAME.urdf``, else ``error`` listing the shipped ones."""
    rel = text[len(SHIPPED_PREFIX):]
    urdf = ROBOTS_DIR / rel
    if not rel or "/" in rel or "\\" in rel or not urdf.is_file():
        shipped = ", ".join(f"{SHIPPED_PREFIX}{p.name}" for p in sorted(ROBOTS_DIR.glob("*.urdf")))
        raise error(f"no shipped URDF {text!r}; shipped: {shipped}")
    return urdf


def shipped_robots() -> tuple[str, ...]:
    """Names of the robots shipped with the library (``Robot.preset(name)``)."""
    return tuple(sorted(p.stem for p in ROBOTS_DIR.glob("*.json")))


#: Physically meaningful ranges of the joint limits (rad or m per s, s^2, s^3): outside them a
#: timing law has no usable answer (Ruckig fails on 1e-6 rad/s, overflows on 1e308 rad/s^3).
LIMIT_RANGES = {
    "velocity limits": (1e-3, 1e3),
    "acceleration limits": (1e-3, 1e6),
    "jerk limits": (1e-1, 1e9),
}


def _limit_vector(values, n: int, what: str, *, allow_inf: bool = False, arm=None) -> np.ndarray:
    if isinstance(values, (bool, np.bool_)):
        raise InvalidInput(f"{what} must be a number or a list of {n} numbers, got {values!r}")
    arr = float_vector(values, what, f"a number or a list of {n} numbers")
    if arr.size == 1:
        arr = np.full(n, float(arr[0]))
    elif arm is not None:
        arr = arm(arr)
    if arr.size != n:
        raise InvalidInput(f"{what} must have {n} entries (one per joint), got {arr.size}")
    lo, hi = LIMIT_RANGES.get(what, (0.0, math.inf))
    for i, v in enumerate(arr):
        if np.isnan(v) or v <= 0 or (np.isinf(v) and not allow_inf):
            raise InvalidInput(f"{what}[{i}] = {float(v)!r} must be a positive finite number")
        if np.isfinite(v) and not lo <= v <= hi:
            raise InvalidInput(f"{what}[{i}] = {float(v)!r} is outside the accepted range [{lo:g}, {hi:g}] (per s^k, k = 1, 2, 3)")
    arr.setflags(write=False)
    return arr


#: Position range [rad] given to a URDF "continuous" joint (read as a revolute joint without limits).
CONTINUOUS_RANGE = 1.0e4


def _read_urdf_joints(path: Path) -> tuple[str | None, tuple[str, ...]]:
    """One XML pass over the URDF: its text with every "continuous" joint turned into a revolute
    joint of range +-CONTINUOUS_RANGE rad (Pinocchio models continuous joints by (cos, sin),
    nq = 2), or None if there is none, and the names of the joints carrying a <mimic> tag.
    ``(None, ())`` if the file is not XML (Pinocchio's parser then says why)."""
    try:
        tree = ET.parse(path)
    except (ET.ParseError, OSError, ValueError):
        return None, ()
    mimic = tuple(j.get("name", "") for j in tree.getroot().iter("joint") if j.find("mimic") is not None)
    changed = False
    for joint in tree.getroot().iter("joint"):
        if joint.get("type") == "continuous":
            joint.set("type", "revolute")
            limit = joint.find("limit")
            if limit is None:
                limit = ET.SubElement(joint, "limit", {"effort": "0", "velocity": "0"})
            limit.set("lower", repr(-CONTINUOUS_RANGE))
            limit.set("upper", repr(CONTINUOUS_RANGE))
            changed = True
    return (ET.tostring(tree.getroot(), encoding="unicode") if changed else None), mimic


def _build_model_quietly(path: Path, text: str | None = None) -> pin.Model:
    """``pinocchio.buildModelFromUrdf`` with the C-level stderr captured.

    urdfdom prints its parse errors straight to file descriptor 2; they are caught here and put
    into the exception's message (one line), or passed on to ``sys.stderr`` after a success.
    """
    sys.stderr.flush()
    with tempfile.TemporaryFile(mode="w+b") as capture:
        saved = os.dup(2)
        try:
            os.dup2(capture.fileno(), 2)
            try:
                # ``text``: the URDF with continuous joints made revolute (None: read the file).
                # Mimic joints are built as free joints; the Robot refuses those that move the tool.
                model = pin.buildModelFromUrdf(str(path)) if text is None else pin.buildModelFromXML(text)
                error = None
            except Exception as exc:  # pinocchio raises plain RuntimeError/ValueError
                model, error = None, exc
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        capture.seek(0)
        noise = capture.read().decode("utf-8", "replace")
    if error is not None:
        said = " ".join(" ".join(part.split()) for part in (str(error), noise) if part.strip())
        if len(said) > 300:
            said = said[:297] + "..."
        raise InvalidScenario(f"cannot parse URDF {str(path)!r}: {said or type(error).__name__}") from error
    if noise.strip():
        sys.stderr.write(noise)
    return model


class Robot:
    """A serial arm with revolute joints, its tool frame and its joint limits.

    Attributes:
        name: robot name.
        model: the ``pinocchio.Model``.
        tool_frame: name of the tool frame in the model (its z axis is the approach axis).
        q_lower, q_upper: joint position limits in [rad].
        v_max: joint velocity limits in [rad/s].
        a_max: joint acceleration limits in [rad/s^2].
        j_max: joint jerk limits in [rad/s^3], or None (infinite jerk).
    """

    def __init__(
        self,
        model: pin.Model,
        tool_frame: str,
        *,
        a_max: Sequence[float] | float,
        v_max: Sequence[float] | float | None = None,
        j_max: Sequence[float] | float | None = None,
        q_lower: Sequence[float] | None = None,
        q_upper: Sequence[float] | None = None,
        name: str | None = None,
        home: Sequence[float] | None = None,
        mimic: Sequence[str] = (),
    ):
        if not isinstance(model, pin.Model):
            raise InvalidInput(f"model must be a pinocchio.Model, got {type(model).__name__}: {show_value(model)}")
        if not isinstance(tool_frame, str):
            raise InvalidInput(f"tool_frame must be a frame name (str), got {type(tool_frame).__name__}: {show_value(tool_frame)}")
        if name is not None and not isinstance(name, str):
            raise InvalidInput(f"name must be a str or None, got {type(name).__name__}: {show_value(name)}")
        built_mimic = [model.names[j] for j in range(1, model.njoints) if model.joints[j].shortname() == "JointModelMimic"]
        if built_mimic:
            raise InvalidScenario(
                f"robot model {model.name!r}: joint {built_mimic[0]!r} is a pinocchio mimic joint; build the model "
                "without mimic joints (Robot.from_urdf does), mimic joints that move the tool are not supported"
            )
        if not model.existFrame(tool_frame):
            known = [f.name for f in model.frames]
            raise UnknownName("frame", tool_frame, known)
        chain = set(model.supports[model.frames[model.getFrameId(tool_frame)].parentJoint])
        moving = [n for n in mimic if model.existJointName(n) and model.getJointId(n) in chain]
        if moving:
            raise InvalidScenario(
                f"robot model {model.name!r}: joint {moving[0]!r} is a mimic joint (URDF <mimic>) that moves the tool "
                f"frame {tool_frame!r}; mimic joints on the tool's chain are not supported (the coupling would make "
                "the IK and the timing wrong): remove the <mimic> tag to treat it as a free joint"
            )
        self.source_model = model  # as given (pickled: the robot is rebuilt from it)
        self._mimic = tuple(mimic)
        #: Joints that do not move the tool frame (a gripper's fingers): held at their neutral
        #: value (Pinocchio's reduced model) and given no values.
        self.held_joints = tuple(model.names[j] for j in range(1, model.njoints) if j not in chain)
        full_nq = model.nq if model.nq == model.nv else None  # a value per URDF joint is read too
        if self.held_joints:
            held = [model.getJointId(n) for n in self.held_joints]
            reduced = pin.buildReducedModel(model, held, pin.neutral(model))
            kept = [model.joints[model.getJointId(n)].idx_q for n in reduced.names[1:]]
            model = reduced
        else:
            kept = list(range(model.nq))
        self._full_nq, self._kept = full_nq, np.array(kept, dtype=int)
        if model.nq != model.nv:
            raise InvalidScenario(
                f"robot model {model.name!r} has nq={model.nq} != nv={model.nv}: only revolute and "
                "prismatic joints with limits are supported (no continuous or floating joints)"
            )
        if model.nq < 2:
            raise InvalidScenario(
                f"robot model {model.name!r} has {model.nq} joint(s) moving the tool frame {tool_frame!r}: a robot arm "
                "for a 6-D grasp pose needs at least 2 (6 for an arbitrary pose)"
            )
        self.model = model
        self._local = threading.local()  # one pinocchio.Data per thread (plans may run in threads)
        self.urdf_path: Path | None = None  # set by from_urdf (to_spec writes it)
        self.preset_name: str | None = None  # set by preset
        self.name = name or model.name
        self.tool_frame = tool_frame
        self.tool_frame_id = model.getFrameId(tool_frame)
        n = model.nq
        self.joint_names = tuple(model.names[1:])
        lo = model.lowerPositionLimit if q_lower is None else q_lower
        hi = model.upperPositionLimit if q_upper is None else q_upper
        self.q_lower = self.arm_values(float_vector(lo, "q_lower", f"a list of {n} joint positions"))
        self.q_upper = self.arm_values(float_vector(hi, "q_upper", f"a list of {n} joint positions"))
        if self.q_lower.size != n or self.q_upper.size != n:
            raise InvalidInput(
                f"joint position limits must have {n} entries, got q_lower {self.q_lower.size}, q_upper {self.q_upper.size}"
            )
        for i in range(n):
            if not (np.isfinite(self.q_lower[i]) and np.isfinite(self.q_upper[i]) and self.q_lower[i] < self.q_upper[i]):
                raise InvalidInput(
                    f"joint {self.joint_names[i]!r} has position limits [{self.q_lower[i]}, {self.q_upper[i]}]: "
                    "need finite lower < upper (set them in the URDF <limit> tag)"
                )
        self.q_lower.setflags(write=False)
        self.q_upper.setflags(write=False)
        self.v_max = _limit_vector(model.velocityLimit if v_max is None else v_max, n, "velocity limits", arm=self.arm_values)
        self.a_max = _limit_vector(a_max, n, "acceleration limits", arm=self.arm_values)
        self.j_max = None if j_max is None else _limit_vector(j_max, n, "jerk limits", allow_inf=True, arm=self.arm_values)
        self.home = None if home is None else self.check_configuration(home, what="home")
        from .analytic_ik import AnalyticIK, _joint_axes

        kinds, _, _ = _joint_axes(model)
        self.joint_kinds = tuple(kinds)
        #: True for revolute joints: their targets may be shifted by 2*pi, prismatic ones never.
        self.revolute = np.array([k == "revolute" for k in kinds])
        self.revolute.setflags(write=False)
        self._base_axis_z = self._base_axis_vertical_component()
        #: Closed-form IK (every branch) where the arm allows it, else None (numeric IK).
        self.analytic_ik = AnalyticIK.build(self)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(cls, path: str | Path, tool_frame: str, *, a_max, v_max=None, j_max=None, name=None, home=None,
                  q_lower=None, q_upper=None) -> "Robot":
        """Load a robot from a URDF file (only its kinematic tree and limits are used).

        ``path``: a file, or ``"package://intercept/robots/NAME.urdf"`` for a URDF shipped with
        the package (``ur5.urdf``, ``irb120.urdf``). Joints that do not move ``tool_frame`` (a
        gripper's fingers) are held at their neutral value and take no values: limits and
        configurations have one entry per joint moving the tool (:attr:`joint_names`; one per
        URDF joint is read too, the held joints' entries ignored).

        Raises:
            InvalidInput: ``path`` is not a path (str or os.PathLike), is empty, is a directory or
                does not exist; bad limits.
            InvalidScenario: the URDF cannot be parsed (urdfdom's own messages are in the
                exception's message, not on stderr), or its joints are not supported.
            UnknownName: ``tool_frame`` is not a frame of the model.
        """
        if isinstance(path, str) and path.startswith(SHIPPED_PREFIX):
            path = shipped_urdf(path)
        path = path_arg(path, "URDF")
        regular_file(path, "URDF", MAX_URDF_BYTES, InvalidInput)
        text, mimic = _read_urdf_joints(path)
        model = _build_model_quietly(path, text)
        robot = cls(model, tool_frame, a_max=a_max, v_max=v_max, j_max=j_max, name=name or path.stem, home=home,
                    mimic=mimic, q_lower=q_lower, q_upper=q_upper)
        robot.urdf_path = path.resolve()
        return robot

    @classmethod
    def preset(cls, name: str) -> "Robot":
        """A shipped robot by name (see :func:`shipped_robots`)."""
        if not isinstance(name, str) or name not in shipped_robots():
            raise UnknownName("robot", name if isinstance(name, str) else show_value(name), shipped_robots())
        desc_path = ROBOTS_DIR / f"{name}.json"
        desc = json.loads(desc_path.read_text())
        robot = cls.from_urdf(
            ROBOTS_DIR / desc["urdf"],
            desc["tool_frame"],
            a_max=desc["acceleration_limits"],
            j_max=desc.get("jerk_limits"),
            name=desc["name"],
            home=desc.get("home"),
        )
        robot.preset_name = name
        return robot

    def to_spec(self):
        """The robot as a scenario file's ``"robot"`` value: the shipped robot's name, or the URDF
        (absolute path), tool frame and every limit, so that loading it gives this robot again.

        Raises:
            InvalidInput: the robot was built from a ``pinocchio.Model`` rather than a URDF file,
                or has an infinite jerk limit on some joints only (JSON has no infinity).
        """
        if self.preset_name is not None:
            return self.preset_name
        if self.urdf_path is None:
            raise InvalidInput(
                f"robot {self.name!r} was built from a pinocchio.Model, not from a URDF file: it cannot be "
                "written to a scenario file (load it with Robot.from_urdf)"
            )
        spec = {
            "name": self.name,
            "urdf": str(self.urdf_path),
            "tool_frame": self.tool_frame,
            "acceleration_limits": self.a_max.tolist(),
            "velocity_limits": self.v_max.tolist(),
        }
        if self.j_max is not None:
            if not np.all(np.isfinite(self.j_max)):
                if np.any(np.isfinite(self.j_max)):
                    raise InvalidInput(f"robot {self.name!r} has infinite jerk limits on some joints only: not writable as JSON")
            else:
                spec["jerk_limits"] = self.j_max.tolist()
        urdf_lo, urdf_hi = self.model.lowerPositionLimit, self.model.upperPositionLimit
        if not (np.array_equal(self.q_lower, urdf_lo) and np.array_equal(self.q_upper, urdf_hi)):
            spec["position_limits"] = [self.q_lower.tolist(), self.q_upper.tolist()]
        return spec

    def arm_values(self, values: np.ndarray) -> np.ndarray:
        """``values`` given per URDF joint (one entry for every joint of the model the robot was
        built from) cut to the joints that move the tool; any other length is returned as is
        (the caller's size check names it)."""
        if self.held_joints and self._full_nq is not None and values.size == self._full_nq:
            return values[self._kept]
        return values

    # ------------------------------------------------------------------ pickling
    def __reduce__(self):
        """Pickled as what defines it (the model as given, the tool frame, the limits): the
        per-thread ``pinocchio.Data`` and the closed-form IK are rebuilt when unpickled."""
        kwargs = dict(a_max=self.a_max, v_max=self.v_max, j_max=self.j_max, q_lower=self.q_lower, q_upper=self.q_upper,
                      name=self.name, home=self.home, mimic=self._mimic)
        return (_rebuild_robot, (type(self), self.source_model, self.tool_frame, kwargs, self.urdf_path, self.preset_name))

    # ------------------------------------------------------------------ properties
    @property
    def data(self) -> pin.Data:
        """This thread's ``pinocchio.Data`` of the model."""
        d = getattr(self._local, "data", None)
        if d is None:
            d = self._local.data = self.model.createData()
        return d

    @property
    def nq(self) -> int:
        """Number of joints."""
        return self.model.nq

    @property
    def base_axis_sign(self) -> float:
        """+1 if the base joint turns about the world +z axis, -1 about -z (for cw/ccw)."""
        return 1.0 if self._base_axis_z > 0 else -1.0

    def _base_axis_vertical_component(self) -> float:
        if self.joint_kinds[0] != "revolute":
            return 0.0
        q = pin.neutral(self.model)
        pin.computeJointJacobians(self.model, self.data, q)
        J = pin.getJointJacobian(self.model, self.data, 1, pin.ReferenceFrame.WORLD)
        return float(J[5, 0])

    @property
    def base_is_vertical(self) -> bool:
        """True if the base (first) joint turns about a vertical axis, so cw/ccw are defined."""
        return abs(self._base_axis_z) > 0.99

    # ------------------------------------------------------------------ kinematics
    def check_configuration(self, q, *, what: str = "q") -> np.ndarray:
        """Return ``q`` as a float array after checking its length, finiteness and limits.

        Raises:
            InvalidInput: wrong length or non-finite entry.
            ConfigurationOutOfLimits: an entry outside the joint limits (names the joint).
        """
        arr = self.arm_values(float_vector(q, what, f"a list of {self.nq} joint angles"))
        if arr.size != self.nq:
            raise InvalidInput(f"{what} has {arr.size} entries, robot {self.name!r} has {self.nq} joints")
        for i, v in enumerate(arr):
            if not np.isfinite(v):
                raise InvalidInput(f"{what}[{i}] ({self.joint_names[i]}) = {v!r} is not finite")
            if v < self.q_lower[i] - 1e-12 or v > self.q_upper[i] + 1e-12:
                raise ConfigurationOutOfLimits(self.joint_names[i], float(v), float(self.q_lower[i]), float(self.q_upper[i]))
        return arr

    def within_limits(self, q: np.ndarray, margin: float = 0.0) -> bool:
        """True if every joint of ``q`` [rad] lies within its limits (shrunk by ``margin``)."""
        return bool(np.all(q >= self.q_lower + margin) and np.all(q <= self.q_upper - margin))

    def fk(self, q) -> pin.SE3:
        """Tool frame placement in the base frame at configuration ``q`` [rad] (a copy)."""
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return pin.SE3(self.data.oMf[self.tool_frame_id])

    def tool_position(self, q) -> np.ndarray:
        """Tool frame origin in [m] in the base frame."""
        return self.fk(q).translation.copy()

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, {self.nq} joints, tool_frame={self.tool_frame!r})"


def _rebuild_robot(cls, model, tool_frame, kwargs, urdf_path, preset_name):
    """Unpickling a :class:`Robot` (see ``Robot.__reduce__``)."""
    robot = cls(model, tool_frame, **kwargs)
    robot.urdf_path, robot.preset_name = urdf_path, preset_name
    return robot
