"""The minimum-time rendezvous as plain numbers, shared by every transcription.

:class:`RendezvousProblem` holds what the NLPs need from a scenario (start state, limits, belt
line, object motion, catch window, swivel rule) and nothing CasADi-specific; the transcriptions in
:mod:`.endpoint` and :mod:`.trajectory` turn it into a :class:`TranscribedNLP`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from intercept.exceptions import InvalidInput

__all__ = ["RendezvousProblem", "TranscribedNLP", "swivel_sign"]


def swivel_sign(robot: Any, direction: str) -> float:
    """+1 if ``direction`` means the base joint angle increases, -1 if it decreases, 0 for "any".

    "ccw" is counter-clockwise seen from above (about world +z); the robot's
    ``base_axis_sign`` maps that to the sign of the base joint's motion.
    """
    if direction == "ccw":
        return float(robot.base_axis_sign)
    if direction == "cw":
        return -float(robot.base_axis_sign)
    if direction == "any":
        return 0.0
    raise InvalidInput(f"swivel direction {direction!r}; expected 'any', 'cw' or 'ccw'")


@dataclass(frozen=True)
class RendezvousProblem:
    """Earliest admissible catch of the scenario's object, for one swivel direction.

    Minimise the catch time ``T`` [s] such that the tool is at the grasp pose of belt coordinate
    ``s(T) = s_detect + speed (T - t_detect)`` [m] at rest, ``s_lo <= s(T) <= s_hi``, the joints
    stay within their limits and the base joint turns in the allowed direction.

    Attributes:
        scenario: the source :class:`~intercept.models.scenario.Scenario`.
        swivel: "cw", "ccw" or "any" (no constraint on the base joint's direction).
        swivel_sign: +1/-1: sign that ``q_f[0] - q0[0]`` (and the base velocity) must have; 0: free.
        q0: start configuration [rad].
        v0: start joint velocity [rad/s] (zeros when at rest).
        t_now: start time of the motion [s].
        q_lower, q_upper: joint limits [rad].
        v_max: joint velocity limits [rad/s].
        a_max: joint acceleration limits [rad/s^2].
        belt_origin, belt_direction: the belt line [m] and its unit direction.
        grasp_height: tool height above the belt point at the catch [m].
        R_grasp: tool rotation at the catch (3x3, the same for every s).
        speed: belt speed [m/s].
        s_detect, t_detect: object detection [m], [s].
        s_lo, s_hi: catch window [m]: the tracking window cut to where the object is at ``t_now``.
    """

    scenario: Any
    swivel: str
    swivel_sign: float
    q0: np.ndarray
    v0: np.ndarray
    t_now: float
    q_lower: np.ndarray
    q_upper: np.ndarray
    v_max: np.ndarray
    a_max: np.ndarray
    belt_origin: np.ndarray
    belt_direction: np.ndarray
    grasp_height: float
    R_grasp: np.ndarray
    speed: float
    s_detect: float
    t_detect: float
    s_lo: float
    s_hi: float

    @classmethod
    def from_scenario(cls, scenario: Any, swivel: str) -> "RendezvousProblem":
        """The problem of ``scenario`` with the base turning rule ``swivel`` ("cw", "ccw", "any")."""
        robot, conv = scenario.robot, scenario.conveyor
        sign = swivel_sign(robot, swivel)
        if sign != 0.0 and not robot.base_is_vertical:
            raise InvalidInput(f"swivel = {swivel!r} needs a base joint about the vertical axis; robot {robot.name!r} has none")
        v0 = np.zeros(robot.nq) if scenario.v0 is None else np.array(scenario.v0, dtype=float)
        s_obj = scenario.object_position(scenario.t_now)
        return cls(
            scenario=scenario,
            swivel=swivel,
            swivel_sign=sign,
            q0=np.array(scenario.q0, dtype=float),
            v0=v0,
            t_now=float(scenario.t_now),
            q_lower=np.array(robot.q_lower, dtype=float),
            q_upper=np.array(robot.q_upper, dtype=float),
            v_max=np.array(robot.v_max, dtype=float),
            a_max=np.array(robot.a_max, dtype=float),
            belt_origin=np.array(conv.origin, dtype=float),
            belt_direction=np.array(conv.direction, dtype=float),
            grasp_height=float(conv.grasp_height),
            R_grasp=np.array(conv.grasp_pose(0.0).rotation, dtype=float),
            speed=float(conv.speed),
            s_detect=float(scenario.obj.s_detect),
            t_detect=float(scenario.obj.t_detect),
            s_lo=max(float(conv.s_min), s_obj),
            s_hi=float(conv.s_max),
        )

    @property
    def nq(self) -> int:
        return int(self.q0.size)

    @property
    def window_empty(self) -> bool:
        """True if the object has left the window before the robot starts."""
        return not self.s_lo < self.s_hi

    def s_of_time(self, T: Any) -> Any:
        """Object coordinate [m] at time ``T`` [s] (numbers or CasADi expressions)."""
        return self.s_detect + self.speed * (T - self.t_detect)

    def time_of_s(self, s: float) -> float:
        """Time [s] at which the object is at belt coordinate ``s`` [m]."""
        return self.t_detect + (float(s) - self.s_detect) / self.speed

    def grasp_position(self, s: float) -> np.ndarray:
        """Tool position [m] of a catch at ``s`` [m]."""
        return self.belt_origin + np.array([0.0, 0.0, self.grasp_height]) + float(s) * self.belt_direction

    def grasp_position_expr(self, s: Any) -> Any:
        """:meth:`grasp_position` for a CasADi scalar ``s``: a ``(3, 1)`` expression [m]."""
        import casadi as ca

        return ca.DM(self.belt_origin + np.array([0.0, 0.0, self.grasp_height])) + s * ca.DM(self.belt_direction)

    def target_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds [rad] on the joint target: the limits, cut to the search's target rule.

        :class:`~intercept.models.arrival.ArrivalModel` sends every non-base joint to the
        representative (modulo 2*pi) of its IK angle nearest to the start angle, and the base to
        the nearest one in the allowed direction. As bounds: ``|q_f,j - q0_j| <= pi`` for the
        non-base joints, and ``0 <= sign (q_f,0 - q0_0) <= 2 pi`` for the base (``|.| <= pi``
        when the direction is free), so the NLP and the search have the same admissible targets.
        """
        q0 = self.q0
        lo = np.maximum(self.q_lower, q0 - np.pi)
        hi = np.minimum(self.q_upper, q0 + np.pi)
        if self.swivel_sign > 0:
            lo[0], hi[0] = max(self.q_lower[0], q0[0]), min(self.q_upper[0], q0[0] + 2 * np.pi)
        elif self.swivel_sign < 0:
            lo[0], hi[0] = max(self.q_lower[0], q0[0] - 2 * np.pi), min(self.q_upper[0], q0[0])
        return lo, hi

    @property
    def T_bounds(self) -> tuple[float, float]:
        """Catch-time bounds [s] from the window (and ``T >= t_now``)."""
        return max(self.time_of_s(self.s_lo), self.t_now), self.time_of_s(self.s_hi)


@dataclass
class TranscribedNLP:
    """A transcription ready for a back end: ``min f(x) s.t. lbg <= g(x) <= ubg, lbx <= x <= ubx``.

    Attributes:
        formulation: "endpoint" or "trajectory".
        x, f, g: CasADi symbols/expressions (``SX`` or ``MX``).
        lbx, ubx, lbg, ubg: bounds (numpy arrays).
        x0: initial guess (numpy array).
        decode: maps a numeric ``x`` to a dict with at least ``T``, ``q_f`` (and the trajectory).
        equality: mask of the rows of ``g`` that are equalities.
        stage_structure: for staged problems, what the fatrop back end needs (else None).
    """

    formulation: str
    x: Any
    f: Any
    g: Any
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    x0: np.ndarray
    decode: Callable[[np.ndarray], dict]
    equality: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    stage_structure: dict | None = None

    def violation(self, x: np.ndarray) -> float:
        """Largest bound or constraint violation at ``x`` (max norm, in the constraints' units)."""
        import casadi as ca

        g = np.array(ca.Function("g", [self.x], [self.g])(x), dtype=float).ravel()
        x = np.asarray(x, dtype=float).ravel()
        viol = [
            np.max(np.maximum(self.lbx - x, 0.0), initial=0.0),
            np.max(np.maximum(x - self.ubx, 0.0), initial=0.0),
            np.max(np.maximum(self.lbg - g, 0.0), initial=0.0),
            np.max(np.maximum(g - self.ubg, 0.0), initial=0.0),
        ]
        return float(max(viol))
