"""The library's one exception hierarchy.

Every error raised on purpose by conveyor-intercept derives from :class:`InterceptError`.
Errors about bad input also derive from :class:`ValueError`, so ``except ValueError`` keeps
working for callers that do not know this library.
"""

from __future__ import annotations

__all__ = [
    "InterceptError",
    "InvalidInput",
    "InvalidScenario",
    "UnknownName",
    "ScenarioFileError",
    "ConfigurationOutOfLimits",
    "SolverNotFound",
    "MissingDependency",
    "IKModelMismatch",
]


class InterceptError(Exception):
    """Base class of every exception raised by conveyor-intercept."""


class InvalidInput(InterceptError, ValueError):
    """An argument has a value the library cannot work with (the message names it)."""


class InvalidScenario(InvalidInput):
    """A scenario, robot, conveyor or object description is inconsistent."""


class UnknownName(InvalidInput, KeyError):
    """A name (robot, preset, frame, method, solver, timing law) is not known.

    Attributes:
        kind: what was looked up ("robot", "preset", "frame", ...).
        name: the unknown name.
        known: the names that would have been accepted.
    """

    def __init__(self, kind: str, name: str, known: "list[str] | tuple[str, ...]"):
        self.kind = kind
        self.name = name
        self.known = tuple(known)
        super().__init__(f"unknown {kind} {name!r}; known: {', '.join(self.known) or '(none)'}")

    def __str__(self) -> str:  # KeyError would repr() the message otherwise
        return self.args[0]

    def __reduce__(self):  # picklable (multiprocessing): rebuilt from its fields
        return (type(self), (self.kind, self.name, self.known))


class ScenarioFileError(InvalidScenario):
    """A scenario file cannot be read, is not JSON, or misses or mistypes a key (named)."""


class ConfigurationOutOfLimits(InvalidScenario):
    """A joint configuration lies outside the joint position limits.

    Attributes:
        joint: joint name.
        value: the offending value in [rad].
        lower, upper: the limits in [rad].
    """

    def __init__(self, joint: str, value: float, lower: float, upper: float):
        self.joint, self.value, self.lower, self.upper = joint, value, lower, upper
        super().__init__(
            f"joint {joint!r} = {value:.6g} rad is outside its limits [{lower:.6g}, {upper:.6g}] rad"
        )

    def __reduce__(self):  # picklable (multiprocessing): rebuilt from its fields
        return (type(self), (self.joint, self.value, self.lower, self.upper))


class SolverNotFound(InterceptError):
    """A solver back end was asked for that is not available here."""


class MissingDependency(InterceptError, ImportError):
    """An optional dependency (e.g. matplotlib for plotting) is not installed; the message says
    which extra to install."""


class IKModelMismatch(InvalidScenario):
    """The closed-form IK built from a robot model disagrees with Pinocchio's forward kinematics.

    Attributes:
        robot: robot name.
        family: the IK library's kinematic family.
        error: largest pose error found [m or rad].
        tolerance: the accepted error [m or rad].
    """

    def __init__(self, robot: str, family: str, error: float, tolerance: float):
        self.robot, self.family, self.error, self.tolerance = robot, family, error, tolerance
        super().__init__(
            f"the analytic IK of robot {robot!r} ({family}) disagrees with Pinocchio's forward kinematics "
            f"by {error:.3g} (> {tolerance:.0e} m/rad): the URDF's joints are not modelled correctly"
        )

    def __reduce__(self):
        return (type(self), (self.robot, self.family, self.error, self.tolerance))
