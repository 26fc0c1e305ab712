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

__all__ = ["RendezvousProblem", "TranscribedNLP", "NLPInstance", "Parameters", "parameter_symbols", "swivel_sign"]


@dataclass(frozen=True)
class Parameters:
    """The symbolic parameters of a built NLP (see :meth:`RendezvousProblem.parameters`)."""

    p: Any
    q0: Any
    t_now: Any
    c: Any
    d: Any
    speed: Any
    s_detect: Any
    t_detect: Any
    R_grasp: Any
    v_max: Any
    a_max: Any

    def s_of_time(self, T: Any) -> Any:
        """Object coordinate [m] at time ``T`` [s]."""
        return self.s_detect + self.speed * (T - self.t_detect)

    def grasp_position(self, s: Any) -> Any:
        """Tool position [m] of a catch at ``s`` [m], ``(3, 1)``."""
        return self.c + s * self.d


def parameter_symbols(ca: Any, n: int) -> Parameters:
    """A CasADi ``SX`` parameter vector for an ``n``-joint problem, and its named slices."""
    p = ca.SX.sym("p", 3 * n + 19)
    i = 0

    def take(k: int) -> Any:
        nonlocal i
        out = p[i : i + k]
        i += k
        return out

    q0, t_now, c, d = take(n), take(1), take(3), take(3)
    speed, s_detect, t_detect = take(1), take(1), take(1)
    R = ca.reshape(take(9), 3, 3)
    v_max, a_max = take(n), take(n)
    return Parameters(p, q0, t_now, c, d, speed, s_detect, t_detect, R, v_max, a_max)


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
            s_hi=float(conv.s_max) - float(conv.speed) * float(getattr(scenario, "grasp_hold", 0.0)),  # room for the hold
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

    def target_bounds(self, direction: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Bounds [rad] on the joint target: the joint limits, and for a base turning rule
        ("cw"/"ccw", default: this problem's) the base target on the allowed side of ``q0``.

        The search's candidates are, per IK solution, the representative (modulo 2*pi) of each
        revolute joint within the limits nearest to the start angle, and for the base the
        nearest one in each allowed direction. Under the trapezoid law a joint's time grows
        with its distance, so within these bounds the NLP's optimum takes the same
        representatives: the two have the same admissible catches, also where the only target
        within the limits is more than pi away (a joint started near a limit).
        """
        sign = self.swivel_sign if direction is None else swivel_sign(self.scenario.robot, direction)
        lo, hi = self.q_lower.copy(), self.q_upper.copy()
        if sign > 0:
            lo[0] = max(lo[0], self.q0[0])
        elif sign < 0:
            hi[0] = min(hi[0], self.q0[0])
        return lo, hi

    def parameters(self) -> np.ndarray:
        """The numbers of this problem that the built NLPs take as parameters, in the order of
        :func:`parameter_symbols`: ``q0`` (n), ``t_now``, the belt line at grasp height
        ``c`` (3), its direction ``d`` (3), ``speed``, ``s_detect``, ``t_detect``, ``R_grasp``
        (9, column-major), ``v_max`` (n), ``a_max`` (n)."""
        c = self.belt_origin + np.array([0.0, 0.0, self.grasp_height])
        return np.concatenate([
            self.q0, [self.t_now], c, self.belt_direction, [self.speed, self.s_detect, self.t_detect],
            self.R_grasp.reshape(-1, order="F"), self.v_max, self.a_max,
        ])

    @property
    def T_bounds(self) -> tuple[float, float]:
        """Catch-time bounds [s] from the window (and ``T >= t_now``)."""
        return max(self.time_of_s(self.s_lo), self.t_now), self.time_of_s(self.s_hi)


@dataclass
class TranscribedNLP:
    """A transcription built once per robot: ``min f(x, p) s.t. lbg <= g(x, p) <= ubg, lbx <= x <= ubx``.

    The problem's numbers enter as the parameter ``p`` (:meth:`RendezvousProblem.parameters`)
    and as the bounds, so one build serves every scenario of the same robot.

    Attributes:
        formulation: "endpoint" or "trajectory".
        x, p, f, g: CasADi symbols/expressions (``SX``).
        equality: mask of the rows of ``g`` that are equalities.
        flag_rows: index of the first of the three branch-flag rows of ``g`` (None: the robot
            has no analytic IK, so no branch constraint).
        instance: ``instance(problem, direction, label, guess) -> NLPInstance``: the bounds,
            parameters and initial guess of one solve.
        decode: maps a numeric ``x`` to a dict with ``T``, ``q_f`` and the trajectory (or None).
        stage_structure: for staged problems, what the fatrop back end needs (else None).
    """

    formulation: str
    x: Any
    p: Any
    f: Any
    g: Any
    equality: np.ndarray
    flag_rows: int | None
    instance: Callable[..., "NLPInstance"]
    decode: Callable[..., dict]
    stage_structure: dict | None = None
    _g_fun: Any = field(default=None, repr=False)
    _n_g: int | None = field(default=None, repr=False)

    @property
    def n_g(self) -> int:
        """Number of rows of ``g``."""
        if self._n_g is None:
            self._n_g = int(self.g.shape[0])
        return self._n_g

    def g_value(self, x: np.ndarray, p: np.ndarray) -> np.ndarray:
        """``g(x, p)`` as numbers."""
        if self._g_fun is None:
            import casadi as ca

            self._g_fun = ca.Function("g", [self.x, self.p], [self.g])
        return np.array(self._g_fun(x, p), dtype=float).ravel()

    def flag_bounds(self, lbg: np.ndarray, ubg: np.ndarray, label: int | None) -> None:
        """Set the branch-flag rows' bounds to branch ``label``'s signs (free for None or -1)."""
        if self.flag_rows is None:
            return
        for k, bit in enumerate((4, 2, 1)):
            r = self.flag_rows + k
            if label is None or label < 0:
                lbg[r], ubg[r] = -np.inf, np.inf
            elif label & bit:
                lbg[r], ubg[r] = -np.inf, 0.0
            else:
                lbg[r], ubg[r] = 0.0, np.inf

    def violation(self, inst: "NLPInstance", x: np.ndarray, g: np.ndarray | None = None) -> float:
        """Largest bound or constraint violation of ``inst`` at ``x`` (max norm, in the
        constraints' units); ``g``: the constraint values at ``x`` if known (else evaluated)."""
        g = self.g_value(x, inst.p) if g is None or np.size(g) != self.n_g else np.asarray(g, dtype=float)
        x = np.asarray(x, dtype=float).ravel()
        viol = [
            np.max(np.maximum(inst.lbx - x, 0.0), initial=0.0),
            np.max(np.maximum(x - inst.ubx, 0.0), initial=0.0),
            np.max(np.maximum(inst.lbg - g, 0.0), initial=0.0),
            np.max(np.maximum(g - inst.ubg, 0.0), initial=0.0),
        ]
        return float(max(viol))


@dataclass
class NLPInstance:
    """The numbers of one solve of a :class:`TranscribedNLP`: bounds, parameters, initial guess."""

    x0: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    p: np.ndarray
