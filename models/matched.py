"""The velocity-matched catch's arrival: the time to the target *state* ``(q_f, J^+ [v; 0])``.

Under the ``"velocity-matched"`` rule the tool reaches the grasp pose moving with the belt, so the
arrival at a joint target is the minimum time to that state (:class:`MatchedMixin`, a part of
:class:`~intercept.models.arrival.ArrivalModel`): under an acceleration-limited law in closed form
(:mod:`~intercept.models.timing.state`, Ruckig's second-order profiles, blocked intervals and
position ranges), batched over the candidates of a table row; under jerk limits Ruckig per
target. Also the continuous margin whose zero is an edge of such a curve.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from intercept.exceptions import InterceptError

from .candidates import TWO_PI
from .hold import belt_twist, jacobian_inverse, target_state, target_velocities, target_velocity, tool_acceleration
from .timing.state import (
    _bounds_1,
    range_slack_1,
    state_duration_slope_1,
    state_durations,
    state_margin_1,
    synchronised_1,
)

__all__ = ["MatchedMixin", "LONG_STRETCH"]

#: An approach stretched by more than this [s] is judged by Ruckig's trajectory, not the closed form.
LONG_STRETCH = 60.0


class MatchedMixin:
    """Arrival times to moving target states (the arrival model's attributes)."""

    def matched_margin(self, x: float, key: tuple, held, nearest=()) -> tuple[float, list | None]:
        """How far [mixed units] the velocity-matched arrival on curve ``key`` at ``x`` [m] is
        from an edge, with the 2*pi multiples ``held``: the smallest of the joint-limit slack
        [rad] (turning direction included), the relative velocity slack ``1 - |qd| / v_max`` and
        the position-range slack [rad] of the motion to that state; >= 0 where the curve exists
        (continuous along it where the slowest joint and Ruckig's profile choice do not switch).
        ``nearest``: joints whose held representative is the nearest to the start angle, which
        stays the one chosen while within pi of it (``pi - |target - q0|``, a switch point).
        Returns it with the raw IK solution (None where the branch has none: margin -1)."""
        label, direction = key
        q = self.raw_on(x, label)
        if q is None:
            return -1.0, None
        margin = self.slack(q, direction, held)
        target = [v + TWO_PI * k if r else v for v, k, r in zip(q, held, self._rev_l)]
        for j in nearest:
            margin = min(margin, math.pi - abs(target[j] - self._q0_l[j]))
        qd = target_velocity(self.robot, self.conveyor, q)
        if qd is None:
            return min(margin, -1.0), q
        qd = qd.tolist()
        margin = min(margin, min(1.0 - abs(a) / v for a, v in zip(qd, self._v_l)))
        if margin < 0.0:
            return margin, q
        _, rs = state_margin_1(self._q0_l, target, self._v0_l, qd, self._v_l, self._a_l, self._lo_l, self._hi_l)
        return min(margin, rs), q

    def _jacobian_state(self, q):
        """``(qd, J^-1)`` at ``q`` (a square, non-singular ``J``; ``J^-1`` None for a redundant
        arm), None where singular."""
        twist = self._twist
        if twist is None:
            twist = self._twist = belt_twist(self.conveyor)
        robot = self.robot
        J = pin.computeFrameJacobian(robot.model, robot.data, np.asarray(q, dtype=float), robot.tool_frame_id,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        if J.shape[0] != J.shape[1]:
            qd = target_velocity(robot, self.conveyor, q, twist)
            return None if qd is None else (qd, None)
        inv = jacobian_inverse(J)
        return None if inv is None else (inv @ twist, inv)

    def _remember_state(self, target: list, state) -> None:
        """Keep ``(qd, J^-1)`` of a candidate target (a slope or the approach check there next)."""
        memo = self._state_memo
        memo[tuple(target)] = state
        if len(memo) > 16:
            memo.popitem(last=False)

    def _state_of(self, target):
        """``(qd, J^-1)`` of a target (with ``(fastest, bounds)`` of the time to its state where
        an evaluation kept them): kept by :meth:`_remember_state`, else computed."""
        hit = self._state_memo.get(tuple(float(x) for x in target))
        return hit if hit is not None else self._jacobian_state(target)

    def matched_duration(self, target) -> float:
        """Minimum time [s] to the target *state* of the velocity-matched rule at joint target
        ``target``: ``q_f = target``, ``qd_f = J(q_f)^+ [v_belt; 0]``
        (:func:`~intercept.models.hold.target_velocity`; under a jerk-limited law also the
        tracking acceleration, so the acceleration does not jump at the catch); ``inf`` where that velocity exceeds a
        joint's limit, the configuration is singular, or the time-optimal motion to that state
        takes a joint outside its position limits on the way."""
        q = np.asarray(target, dtype=float)
        if self.timing.jerk_limited:  # arriving with the hold's acceleration too: no jump at the catch
            st = target_state(self.robot, self.conveyor, q)
            qd, qdd = (None, None) if st is None else st
            if qd is None or np.any(np.abs(qdd) > self._a):
                return math.inf
        else:
            qd, qdd = target_velocity(self.robot, self.conveyor, q), None
        if qd is None or np.any(np.abs(qd) > self._v):
            return math.inf
        try:
            return self.timing.duration_to_state_within(self.q0, q, qd, self.v0, self._lo, self._hi, a_to=qdd)
        except InterceptError:
            # a target state Ruckig refuses: e.g. at |qd| near v_max with a tracking
            # acceleration pushing on past it, under jerk limits no motion arrives there
            return math.inf

    def matched_durations(self, T, raw=None, rows=None) -> np.ndarray:
        """:meth:`matched_duration` of every row of ``T`` (m, nq) [s]: under an acceleration-
        limited law (no jerk limit, a start within the velocity limits) in one batch, the target
        velocities from one Jacobian per IK solution ``raw[rows]`` (default: the rows of ``T``)
        and the times to the target states in closed form
        (:func:`~intercept.models.timing.state.state_durations`, Ruckig's second-order profiles);
        else one Ruckig call per row."""
        T = np.asarray(T, dtype=float).reshape(-1, self.q0.size)
        if self._state_closed_form is False:
            return np.array([self.matched_duration(row) for row in T], dtype=float).reshape(-1)
        if raw is None:
            raw, rows = T, np.arange(len(T))
        uniq, inverse = np.unique(rows, return_inverse=True)
        qd_u, ok_u = target_velocities(self.robot, self.conveyor, raw[uniq])
        qd, ok = qd_u[inverse], ok_u[inverse]
        with np.errstate(invalid="ignore"):
            ok &= np.all(np.abs(qd) <= self._v, axis=1)
        out = np.full(len(T), math.inf)
        if ok.any():
            out[ok] = state_durations(self.q0, T[ok], qd[ok], self.v0, self._v, self._a, self._lo, self._hi)
        return out

    def approach_check(self, q_f, T: float):
        """The velocity-matched approach to the target ``q_f`` in exactly ``T`` [s] from the start
        state, judged in closed form as :func:`~intercept.models.trajectory.matched_approach`
        judges Ruckig's trajectory (stretched to ``T`` within the limits; else, from rest, the
        fastest one started later): ``(delay [s], why, qd_f)``; None where the closed form does
        not apply (jerk limits, a start beyond the velocity limits: Ruckig's trajectory decides).
        ``Solution.trajectory()`` still builds the motion with Ruckig."""
        if not self._state_closed_form:
            return None
        st = self._state_of(q_f)
        if st is None:
            return 0.0, "the joint target is singular: no joint velocity moves the tool with the belt", None
        qd = st[0]
        vf = qd.tolist()
        for j, (x, V) in enumerate(zip(vf, self._v_l)):
            if abs(x) > V * (1 + 1e-7):
                return 0.0, (f"moving with the belt needs joint {self.robot.joint_names[j]!r} at {x:.6g} rad/s, "
                             f"beyond its limit {V:.6g} rad/s"), None
        qd_raw = vf
        vf = [min(max(x, -V), V) for x, V in zip(vf, self._v_l)]
        qd = np.array(vf)
        q0, qf, v0 = self._q0_l, [float(x) for x in q_f], self._v0_l
        ds = [b - a for a, b in zip(q0, qf)]
        if len(st) > 2 and vf == qd_raw:  # the evaluation's own bounds (of the same target state)
            fastest, bounds = st[2]
        else:
            bounds = [_bounds_1(d, a, b, V, A) for d, a, b, V, A in zip(ds, v0, vf, self._v_l, self._a_l)]
            fastest = synchronised_1(bounds)  # state_duration_1 without the range check
        if T > fastest + LONG_STRETCH:
            return None  # a stretch of minutes: Ruckig's own verdict (it may give up on it)
        blocked = any(b1 is not None and b1 < T < b2 for _, b1, b2 in bounds)
        if T < fastest - 1e-9 or blocked:
            out = "it cannot be stretched to end exactly then"
        else:
            slack = range_slack_1(max(T, fastest), q0, ds, v0, vf, self._v_l, self._a_l, self._lo_l, self._hi_l)
            out = "" if slack >= -1e-9 else "stretched to the catch time it leaves a joint's position limits"
        if not out:
            return 0.0, "", qd
        if any(x != 0.0 for x in v0):
            return 0.0, f"the approach to the catch {T:.9g} s after t_now: {out}, and the robot starts moving", qd
        slack = range_slack_1(fastest, q0, ds, v0, vf, self._v_l, self._a_l, self._lo_l, self._hi_l)
        if slack < -1e-9 or fastest > T + 1e-9:
            return 0.0, (f"the approach to the catch {T:.9g} s after t_now: {out}, and the fastest one "
                         + ("leaves a joint's position limits" if slack < -1e-9 else f"needs {fastest:.9g} s")), qd
        return max(0.0, T - fastest), "", qd

    def matched_slope_on(self, s: float, key: tuple) -> float | None:
        """dt_r/ds [s/m] at ``s`` on curve ``key`` under the velocity-matched rule (closed form):
        the target state moves along the belt as ``dq_f/ds = qd_f / v`` and ``dqd_f/ds = qdd_f / v``
        (``qd_f = J^+ [v_belt; 0]``, ``qdd_f`` the tracking acceleration, ``v`` the belt speed),
        and the duration that decides changes with them
        (:func:`~intercept.models.timing.state.state_duration_slope_1`). One Jacobian and one
        acceleration (counted in :attr:`derivatives`); None where the curve does not reach ``s``."""
        rec = self.arrival_on(s, key)
        if not rec.reachable:
            return None
        self._evals.d = getattr(self._evals, "d", 0) + 1
        q = np.asarray(rec.q, dtype=float)
        kept = self._state_of(q)
        if kept is None or kept[1] is None:  # singular, or a redundant arm: the general routine
            st = target_state(self.robot, self.conveyor, q)
            if st is None:
                return None
            qd, qdd = st
        else:  # the kept inverse: the acceleration alone
            qd, inv = kept[0], kept[1]
            qdd = inv @ -tool_acceleration(self.robot, q, qd)
        speed = float(self.conveyor.speed)
        vf = np.clip(qd, -self._v, self._v).tolist()
        _, slope = state_duration_slope_1(self._q0_l, rec.q.tolist(), self._v0_l, vf, self._v_l, self._a_l,
                                          (qd / speed).tolist(), (qdd / speed).tolist(), rec.duration)
        return slope if math.isfinite(slope) else None

