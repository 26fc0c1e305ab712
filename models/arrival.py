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

__all__ = ["SWIVEL_DIRECTIONS", "RobotArrival", "ArrivalModel"]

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
        self.evaluations = 0
        self._cache: dict[float, RobotArrival] = {}

    def joint_target(self, q_branch: np.ndarray, swivel: str | None = None) -> list[tuple[str, np.ndarray]]:
        """Admissible joint targets for a branch IK solution, one per allowed swivel direction.

        Returns a list of ``(direction, q_target)``, empty if some joint has no representative
        within its limits (or none in the allowed direction for the base).
        """
        swivel = self.swivel if swivel is None else swivel
        robot, q0 = self.robot, self.q0
        target = np.empty_like(q_branch)
        for j in range(1, robot.nq):
            reps = _representatives(q_branch[j], robot.q_lower[j], robot.q_upper[j])
            if reps.size == 0:
                return []
            target[j] = reps[np.argmin(np.abs(reps - q0[j]))]
        reps = _representatives(q_branch[0], robot.q_lower[0], robot.q_upper[0])
        if reps.size == 0:
            return []
        sign = robot.base_axis_sign  # +1: angle grows ccw seen from above
        delta = (reps - q0[0]) * sign  # > 0: ccw
        out = []
        ccw = reps[delta >= -1e-12]
        cw = reps[delta <= 1e-12]
        if swivel in ("any", "ccw") and ccw.size:
            t = target.copy()
            t[0] = ccw[np.argmin(np.abs(ccw - q0[0]))]
            out.append(("ccw", t))
        if swivel in ("any", "cw") and cw.size:
            t = target.copy()
            t[0] = cw[np.argmin(np.abs(cw - q0[0]))]
            out.append(("cw", t))
        return out

    def feasible_runs(self, lo: float, hi: float) -> list[tuple[float, float, float | None, float | None]]:
        """Runs of IK table nodes in [lo, hi] [m] whose joint target lies within the limits.

        Joint limits can make the middle of the belt unreachable on the start branch (t_r = inf
        there), which splits the window into pieces that must be searched one after the other.
        Each run is ``(first, last, before, after)``: its first and last feasible node [m] and the
        infeasible nodes just outside it (None at the ends of [lo, hi]). Uses the table only (no
        IK solve); cached per (lo, hi).
        """
        key = ("runs", self.swivel, lo, hi)
        cache = self.ik.annotations
        if key in cache:
            return cache[key]
        nodes = self.ik.nodes_between(lo, hi)
        runs: list[list] = []
        prev_s, prev_ok = None, None
        for s, q in nodes:
            ok = bool(self.joint_target(q))
            if ok and not prev_ok:
                runs.append([s, s, prev_s, None])
            elif ok:
                runs[-1][1] = s
            elif prev_ok:
                runs[-1][3] = s
            prev_s, prev_ok = s, ok
        out = [tuple(r) for r in runs]
        cache[key] = out
        return out

    def arrival(self, s: float, swivel: str | None = None) -> RobotArrival:
        """Full arrival record at ``s`` [m] (cached per (s, swivel))."""
        s = float(s)
        if math.isnan(s):
            raise InvalidInput("belt coordinate s is NaN")
        key = (s, swivel)
        hit = self._cache.get(key)
        if hit is not None:
            return hit
        self.evaluations += 1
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
