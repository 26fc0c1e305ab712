"""Robot arrival time t_r(s): IK of the grasp pose, joint target choice, synchronised timing.

The joint target at belt coordinate ``s`` is the branch IK solution with, per joint, the
representative angle (shifted by multiples of 2*pi) that lies within the joint limits:

* non-base joints: the representative nearest to the start angle;
* base ("swivel") joint: the nearest representative in the allowed turning direction(s):
  ``ccw`` turns the base counter-clockwise seen from above (its angle grows about +z),
  ``cw`` clockwise, ``any`` the faster of the two (paper Fig. 4(d)).

Then t_r(s) is the synchronised duration of the timing law from the start state to that target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from intercept.exceptions import InvalidInput

from .ik import GraspIK
from .robot import Robot

__all__ = ["SWIVEL_DIRECTIONS", "RobotArrival", "ArrivalModel", "Piece"]

SWIVEL_DIRECTIONS = ("any", "cw", "ccw")
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class RobotArrival:
    """The robot's arrival at belt coordinate ``s``.

    Attributes:
        s: belt coordinate [m].
        time: arrival time t_r(s) in [s] (absolute, on the scenario's clock); ``inf`` if unreachable.
        duration: motion duration [s] from the start; ``inf`` if unreachable.
        q: joint target [rad], or None if unreachable.
        swivel: base joint turning direction used ("cw", "ccw", or "none" if it does not move).
        reason: why it is unreachable ("" when reachable).
    """

    s: float
    time: float
    duration: float
    q: np.ndarray | None
    swivel: str
    reason: str = ""

    @property
    def reachable(self) -> bool:
        return self.q is not None


def _representatives(value: float, lower: float, upper: float) -> np.ndarray:
    """All angles value + 2*pi*k within [lower, upper]."""
    k_lo = math.ceil((lower - value) / TWO_PI - 1e-12)
    k_hi = math.floor((upper - value) / TWO_PI + 1e-12)
    return value + TWO_PI * np.arange(k_lo, k_hi + 1)


@dataclass
class Piece:
    """A stretch of belt on which t_r is finite and continuous (see :meth:`ArrivalModel.pieces`).

    Attributes:
        first, last: its first and last IK table node [m].
        left_out, right_out: the table nodes just outside it [m] (None where the piece runs to
            the end of the interval asked for, or of the table).
        q_first, q_last: the joint targets [rad] at ``first`` and ``last``.
    """

    first: float
    last: float
    left_out: float | None
    right_out: float | None
    q_first: np.ndarray
    q_last: np.ndarray


class ArrivalModel:
    """Evaluates t_r(s) for one robot, belt, start state, swivel rule and timing law.

    Args:
        robot: the robot.
        ik: branch-keeping IK along the belt (built for the same start configuration).
        q0: start configuration [rad].
        t_now: start time [s].
        timing: a timing law with ``duration(q_from, q_to, v_from)``.
        swivel: "any", "cw" or "ccw".
        v0: start joint velocity [rad/s] (None: at rest).
    """

    def __init__(self, robot: Robot, ik: GraspIK, q0: np.ndarray, t_now: float, timing, swivel: str = "any", v0=None):
        if swivel not in SWIVEL_DIRECTIONS:
            raise InvalidInput(f"swivel = {swivel!r}; expected one of {', '.join(SWIVEL_DIRECTIONS)}")
        if swivel != "any" and not robot.base_is_vertical:
            raise InvalidInput(f"swivel = {swivel!r} needs a base joint about the vertical axis; robot {robot.name!r} has none")
        self.robot, self.ik, self.q0, self.t_now = robot, ik, np.asarray(q0, dtype=float), float(t_now)
        self.timing, self.swivel, self.v0 = timing, swivel, v0
        self._cache: dict[float, RobotArrival] = {}
        self._lo = [float(x) for x in robot.q_lower]
        self._hi = [float(x) for x in robot.q_upper]
        self._q0 = [float(x) for x in self.q0]

    def joint_target(self, q_branch: np.ndarray, swivel: str | None = None) -> list[tuple[str, np.ndarray]]:
        """Admissible joint targets for a branch IK solution, one per allowed swivel direction.

        Returns a list of ``(direction, q_target)``, empty if some joint has no representative
        within its limits (or none in the allowed direction for the base). Scalar arithmetic:
        this runs once per t_r evaluation.
        """
        swivel = self.swivel if swivel is None else swivel
        lo, hi, q0 = self._lo, self._hi, self._q0
        target = [0.0] * len(q0)
        for j in range(1, len(q0)):
            v = float(q_branch[j])
            k_lo = math.ceil((lo[j] - v) / TWO_PI - 1e-12)
            k_hi = math.floor((hi[j] - v) / TWO_PI + 1e-12)
            if k_lo > k_hi:
                return []
            k = min(max(round((q0[j] - v) / TWO_PI), k_lo), k_hi)  # nearest to the start angle
            target[j] = v + TWO_PI * k
        v = float(q_branch[0])
        k_lo = math.ceil((lo[0] - v) / TWO_PI - 1e-12)
        k_hi = math.floor((hi[0] - v) / TWO_PI + 1e-12)
        if k_lo > k_hi:
            return []
        # Nearest representative at or above / at or below the start angle.
        k_up = max(math.ceil((q0[0] - 1e-12 - v) / TWO_PI), k_lo)
        k_down = min(math.floor((q0[0] + 1e-12 - v) / TWO_PI), k_hi)
        up = v + TWO_PI * k_up if k_up <= k_hi else None
        down = v + TWO_PI * k_down if k_down >= k_lo else None
        # +1: the base angle grows counter-clockwise seen from above.
        ccw, cw = (up, down) if self.robot.base_axis_sign > 0 else (down, up)
        out = []
        if swivel in ("any", "ccw") and ccw is not None:
            target[0] = ccw
            out.append(("ccw", np.array(target)))
        if swivel in ("any", "cw") and cw is not None:
            target[0] = cw
            out.append(("cw", np.array(target)))
        return out

    def _target_and_time(self, q_branch: np.ndarray) -> tuple[np.ndarray | None, float]:
        """Chosen joint target [rad] and arrival time [s] for a branch IK solution (None, inf if none)."""
        best = None
        for _, q_t in self.joint_target(q_branch):
            d = float(self.timing.duration(self.q0, q_t, self.v0))
            if best is None or d < best[1]:
                best = (q_t, d)
        return (None, math.inf) if best is None else (best[0], self.t_now + best[1])

    def pieces(self, lo: float, hi: float, jump: float = 0.05) -> list["Piece"]:
        """Split [lo, hi] [m] into the pieces on which t_r is finite and continuous.

        t_r stops being one quasi-convex curve where joint limits make the grasp unreachable on
        the start branch (t_r = inf), and where the chosen target of a joint switches to another
        2*pi representative with a jump in time (e.g. a forced swivel direction whose target
        crosses the start angle: the short turn becomes a near-full turn). Both are found on the
        IK table's nodes (no IK solve) over [lo, hi] and a node beyond each end: a break lies
        between two adjacent nodes, whose belt coordinates the pieces keep so that the exact
        edge can be located when needed. The pieces are not clipped to [lo, hi].
        Cached per (lo, hi) with the timing law, start state and swivel rule.

        Args:
            lo, hi: the interval [m] (inside the IK table's span).
            jump: a change of t_r [s] between adjacent nodes (1 cm apart) that counts as a break
                when it comes with a representative switch.
        """
        v0 = None if self.v0 is None else tuple(np.asarray(self.v0).tolist())
        key = ("pieces", self.swivel, self.timing.name, v0, self.t_now, lo, hi, jump)
        cache = self.ik.annotations
        if key in cache:
            return cache[key]
        step = self.ik.step
        nodes = self.ik.nodes_between(lo - 1.5 * step, hi + 1.5 * step)
        out: list[Piece] = []
        cur: Piece | None = None
        prev: tuple[float, np.ndarray | None, float] | None = None
        for s_k, q in nodes:
            q_t, t = self._target_and_time(q)
            broken = cur is not None and (
                q_t is None
                or (np.max(np.abs(q_t - prev[1])) > math.pi and abs(t - prev[2]) > jump)
            )
            if broken:
                cur.right_out = s_k
                out.append(cur)
                cur = None
            if q_t is not None:
                if cur is None:
                    cur = Piece(s_k, s_k, None if prev is None else prev[0], None, q_t, q_t)
                else:
                    cur.last, cur.q_last = s_k, q_t
            prev = (s_k, q_t, t)
        if cur is not None:
            out.append(cur)
        pieces = [pc for pc in out if pc.last >= lo - step or pc.right_out is None or pc.right_out > lo]
        cache[key] = pieces
        return pieces

    def continues(self, s: float, q_ref: np.ndarray) -> bool:
        """True if t_r at ``s`` [m] is finite and its target stays within pi of ``q_ref`` on every
        joint (the same piece of t_r as the table node whose target is ``q_ref``)."""
        arr = self.arrival(s)
        return arr.reachable and bool(np.max(np.abs(arr.q - q_ref)) < math.pi)

    def arrival(self, s: float, swivel: str | None = None) -> RobotArrival:
        """Full arrival record at ``s`` [m] (cached per (s, swivel))."""
        s = float(s)
        if math.isnan(s):
            raise InvalidInput("belt coordinate s is NaN")
        key = (s, swivel)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        sol = self.ik.solve(s)
        if not sol.success:
            rec = RobotArrival(s, math.inf, math.inf, None, "none", "grasp pose unreachable on the start branch")
        else:
            candidates = self.joint_target(sol.q, swivel)
            if not candidates:
                rec = RobotArrival(s, math.inf, math.inf, None, "none", "IK solution outside the joint limits" + (
                    "" if (swivel or self.swivel) == "any" else f" for swivel {swivel or self.swivel}"))
            else:
                best = None
                for direction, q_t in candidates:
                    d = float(self.timing.duration(self.q0, q_t, self.v0))
                    if best is None or d < best[0]:
                        best = (d, direction, q_t)
                d, direction, q_t = best
                if abs(q_t[0] - self.q0[0]) < 1e-12:
                    direction = "none"
                rec = RobotArrival(s, self.t_now + d, d, q_t, direction)
        if len(self._cache) < 100_000:
            self._cache[key] = rec
        return rec

    def time(self, s: float, swivel: str | None = None) -> float:
        """t_r(s) in [s] on the scenario's clock (``inf`` where unreachable)."""
        return self.arrival(s, swivel).time
