"""A catch that moves with the belt: the joint velocity that matches the belt at the grasp, and
the tracking motion that follows the object for a hold.

Under the ``"velocity-matched"`` catch rule the tool reaches the grasp pose with the belt's
linear velocity and no rotation, so the joint target velocity is ``qd_f = J(q_f)^+ [v_belt; 0]``
(:func:`target_velocity`, ``J`` the tool Jacobian in the world frame at the tool origin). During
a hold of ``grasp_hold`` seconds the tool stays on the moving object: :func:`follow_belt` walks
the joint path along the belt (predictor ``q + h qd``, Gauss-Newton corrector on the exact grasp
pose, so the tool is on the object to ~1e-12 m), with ``qd = J^+ v`` and ``qdd = -J^+ (dJ/dt qd)``
(the tool does not accelerate) at every sample; :func:`hold_violation` checks it against the
joint limits, the velocity and acceleration limits and the tracking window.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pinocchio as pin

from .arrival_table import TWO_PI

__all__ = ["CATCH_RULES", "HOLD_STEP", "MAX_HOLD", "target_velocity", "target_velocities", "jacobian_inverse", "tool_acceleration", "target_state", "follow_belt", "hold_violation", "BeltPath", "hold_intervals", "PATH_STEP"]

#: The catch rules: arrive at rest (the paper's), or moving with the belt.
CATCH_RULES = ("at-rest", "velocity-matched")

#: Spacing [s] of the samples at which a hold is checked.
HOLD_STEP = 0.004

#: Longest hold [s] a scenario may ask for.
MAX_HOLD = 60.0

_CORRECT_TOL = 1e-12  # pose error [m, rad] of the corrector
_CORRECT_ITERS = 12


def _jacobian(robot: Any, q: np.ndarray) -> np.ndarray:
    return pin.computeFrameJacobian(robot.model, robot.data, q, robot.tool_frame_id,
                                    pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)


#: A square Jacobian counts as singular above this condition number (1-norm).
SINGULAR_COND = 1e10


def jacobian_inverse(J: np.ndarray) -> np.ndarray | None:
    """``J^-1`` of a square Jacobian, None where it is singular (1-norm condition number above
    :data:`SINGULAR_COND`, or exactly singular)."""
    try:
        inv = np.linalg.inv(J)
    except np.linalg.LinAlgError:
        return None
    # the 1-norm condition number (max column sums; lists: NumPy's reductions cost more on 6 x 6)
    if max(np.abs(J).sum(axis=0).tolist()) * max(np.abs(inv).sum(axis=0).tolist()) > SINGULAR_COND:
        return None
    return inv


def _solve(J: np.ndarray, rhs: np.ndarray) -> np.ndarray | None:
    """``J^+ rhs`` (the inverse for a square J), None if J is singular."""
    try:
        if J.shape[0] == J.shape[1]:
            inv = jacobian_inverse(J)
            return None if inv is None else inv @ rhs
        out, _, rank, _ = np.linalg.lstsq(J, rhs, rcond=None)
        return out if rank == J.shape[0] else None
    except np.linalg.LinAlgError:
        return None


def belt_twist(conveyor: Any) -> np.ndarray:
    """The grasp pose's velocity ``[v_belt; 0]`` (world frame, [m/s] and [rad/s])."""
    return np.concatenate([conveyor.direction * conveyor.speed, np.zeros(3)])


def target_velocity(robot: Any, conveyor: Any, q: Any, twist: np.ndarray | None = None) -> np.ndarray | None:
    """The joint velocity [rad/s] at ``q`` that moves the tool with the belt: ``J(q)^+ [v; 0]``;
    None at a singular configuration. ``twist``: :func:`belt_twist` if the caller has it."""
    J = pin.computeFrameJacobian(robot.model, robot.data, np.asarray(q, dtype=float), robot.tool_frame_id,
                                 pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    return _solve(J, belt_twist(conveyor) if twist is None else twist)


def target_velocities(robot: Any, conveyor: Any, Q: Any) -> tuple[np.ndarray, np.ndarray]:
    """:func:`target_velocity` for every row of ``Q`` (m, nq) in one batch: ``(qd (m, nq),
    ok (m,))``, ``ok`` False (and ``qd`` NaN) where the configuration is singular (the same
    test as :func:`target_velocity`)."""
    Q = np.asarray(Q, dtype=float)
    m, nq = Q.shape
    rhs = belt_twist(conveyor)
    qd = np.full((m, nq), np.nan)
    if m == 0:
        return qd, np.zeros(0, dtype=bool)
    J = np.empty((m, 6, nq))
    model, data, fid, frame = robot.model, robot.data, robot.tool_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for i in range(m):
        J[i] = pin.computeFrameJacobian(model, data, Q[i], fid, frame)
    if nq == 6:
        try:
            inv = np.linalg.inv(J)
        except np.linalg.LinAlgError:  # one exactly singular: row by row
            inv = None
        if inv is not None:
            cond = np.abs(J).sum(axis=1).max(axis=1) * np.abs(inv).sum(axis=1).max(axis=1)
            ok = (cond <= SINGULAR_COND) & np.isfinite(cond)
            qd[ok] = inv[ok] @ rhs
            return qd, ok
    ok = np.zeros(m, dtype=bool)
    for i in range(m):
        x = _solve(J[i], rhs)
        if x is not None:
            qd[i], ok[i] = x, True
    return qd, ok


def target_state(robot: Any, conveyor: Any, q: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """``(qd, qdd)`` at ``q`` that move the tool with the belt: ``qd = J^+ [v; 0]`` and the
    tracking acceleration ``qdd = -J^+ (dJ/dt qd)`` (the tool does not accelerate); None at a
    singular configuration."""
    q = np.asarray(q, dtype=float)
    J = _jacobian(robot, q)
    if J.shape[0] == J.shape[1]:  # one inverse for both
        inv = jacobian_inverse(J)
        if inv is None:
            return None
        qd = inv @ belt_twist(conveyor)
        return qd, inv @ -tool_acceleration(robot, q, qd)
    qd = _solve(J, belt_twist(conveyor))
    qdd = None if qd is None else _solve(J, -tool_acceleration(robot, q, qd))
    return None if qdd is None else (qd, qdd)


def tool_acceleration(robot: Any, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """``dJ/dt qd``: the tool's classical acceleration [m/s^2, rad/s^2] (world frame) at ``q``
    moving at ``qd`` with no joint acceleration; the tracking acceleration cancels it."""
    model, data = robot.model, robot.data
    pin.forwardKinematics(model, data, q, qd, np.zeros_like(qd))
    pin.updateFramePlacements(model, data)
    a = pin.getFrameClassicalAcceleration(model, data, robot.tool_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    return np.concatenate([a.linear, a.angular])


def _correct(robot: Any, target: pin.SE3, q: np.ndarray) -> np.ndarray | None:
    """Gauss-Newton from ``q`` onto the pose ``target`` (None if it does not converge)."""
    model, data, fid = robot.model, robot.data, robot.tool_frame_id
    for _ in range(_CORRECT_ITERS):
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[fid]
        e = np.concatenate([target.translation - M.translation, pin.log3(target.rotation @ M.rotation.T)])
        if float(np.max(np.abs(e))) < _CORRECT_TOL:
            return q
        dq = _solve(_jacobian(robot, q), e)
        if dq is None:
            return None
        q = q + dq
    pin.framesForwardKinematics(model, data, q)
    M = data.oMf[fid]
    err = max(float(np.max(np.abs(target.translation - M.translation))),
              float(np.max(np.abs(pin.log3(target.rotation @ M.rotation.T)))))
    return q if err < 1e-9 else None


class _PathEnds(Exception):
    """The belt path cannot be followed further (the message says why)."""


def _walk(robot: Any, conveyor: Any, q_f: Any, s: float, tau):
    """Yield ``(q, qd, qdd)`` at each ``tau`` [s] after the catch (increasing, from 0) along
    the belt from ``(s, q_f)``; raises :class:`_PathEnds` where the path cannot be followed."""
    q = np.array(q_f, dtype=float)
    prev_t, qd, qdd = 0.0, None, None
    for k, t in enumerate(tau):
        x = float(s) + conveyor.speed * t
        if k > 0:
            h = t - prev_t
            q_pred = q + h * qd + 0.5 * h * h * qdd
            q_new = _correct(robot, conveyor.grasp_pose(x), q_pred)
            if q_new is None:
                raise _PathEnds(f"the arm cannot follow the belt past s = {float(s) + conveyor.speed * prev_t:.6g} m "
                                "(singular or out of reach)")
            if float(np.max(np.abs(q_new - q_pred))) > max(1e-3, 10.0 * h * float(np.max(np.abs(qd))) + 1e-6):
                raise _PathEnds(f"the joint path jumps near s = {x:.6g} m (a singularity)")
            q = q_new
        st = target_state(robot, conveyor, q)
        if st is None:
            raise _PathEnds(f"singular configuration at s = {x:.6g} m")
        qd, qdd = st
        yield q, qd, qdd
        prev_t = t


def follow_belt(robot: Any, conveyor: Any, q_f: Any, s: float, tau: Any):
    """The tracking motion from the catch: the tool on the grasp pose of ``s + v tau`` at each
    ``tau`` [s] after the catch (increasing, starting at 0), continuing from ``q_f`` (the grasp
    configuration at ``s``).

    Returns:
        ``(q, qd, qdd)`` arrays of shape ``(len(tau), nq)``, or ``(None, why)`` where the path
        cannot be followed (a singular configuration, the corrector losing the pose, a jump).
    """
    tau = np.asarray(tau, dtype=float).reshape(-1).tolist()
    try:
        rows = list(_walk(robot, conveyor, q_f, s, tau))
    except _PathEnds as exc:
        return None, str(exc)
    Q, QD, QDD = (np.array([r[i] for r in rows]).reshape(len(tau), -1) for i in range(3))
    return Q, QD, QDD


def _sample_violation(robot: Any, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, tol: float) -> str:
    """Which limit a tracking sample breaks ("" if none)."""
    lo, hi, names = robot.q_lower, robot.q_upper, robot.joint_names
    bad = np.nonzero((q < lo - tol) | (q > hi + tol))[0]
    if bad.size:
        j = int(bad[0])
        return f"joint {names[j]!r} leaves its limits [{lo[j]:.6g}, {hi[j]:.6g}] at {q[j]:.6g}"
    for what, value, limit in (("velocity", qd, robot.v_max), ("acceleration", qdd, robot.a_max)):
        bad = np.nonzero(np.abs(value) > limit * (1 + tol))[0]
        if bad.size:
            j = int(bad[0])
            return f"joint {names[j]!r} needs {what} {value[j]:.6g} beyond its limit {limit[j]:.6g}"
    return ""


#: Spacing [m] of the belt samples of :class:`BeltPath`.
PATH_STEP = 1e-3


def _bad_at(robot: Any, conveyor: Any, q_good: np.ndarray, x_good: float, x: float, shift: np.ndarray) -> bool:
    """Is the path sample at ``x`` [m] (walked in one step from the good sample ``x_good``,
    positions taken ``+ shift``) outside a limit?"""
    try:
        *_, (q, qd, qdd) = _walk(robot, conveyor, q_good, x_good, [0.0, (x - x_good) / conveyor.speed])
    except _PathEnds:
        return True
    return bool(_sample_violation(robot, q + shift, qd, qdd, 1e-9))


def _refine(robot: Any, conveyor: Any, q_good: np.ndarray, x_good: float, x_bad: float, shift: np.ndarray,
            xtol: float = 1e-9) -> float:
    """Bisection between a good and a bad sample of the path: a point within ``xtol`` [m] of the
    boundary on the bad side (the first point known to break a limit)."""
    g, b = x_good, x_bad
    while abs(b - g) > xtol:
        m = 0.5 * (g + b)
        if _bad_at(robot, conveyor, q_good, x_good, m, shift):
            b = m
        else:
            g = m
    return b


#: [m]: a jerk over the limit between two path samples is narrowed down to stretches this short.
JERK_XTOL = 1e-6


def _jerk_stretch(robot: Any, conveyor: Any, j_max: np.ndarray, a: tuple, b: tuple, xtol: float = JERK_XTOL
                  ) -> tuple[float, float]:
    """Two path samples ``(x, q, qdd)`` between which the finite-difference jerk is over
    ``j_max``: the first and last of the halves (down to ``xtol`` [m]) whose jerk is over it. A
    point of each such half has that jerk (mean value theorem), and of two halves at least one
    is over where their whole is (the whole's jerk is their mean), so each end is found by one
    descent; midpoints are walked in one step from the half's left sample."""
    v = conveyor.speed
    limit = j_max * (1 + 1e-9)

    def over(p, r) -> bool:
        return bool(np.any(np.abs(r[2] - p[2]) / ((r[0] - p[0]) / v) > limit))

    def mid(p, r):
        x = 0.5 * (p[0] + r[0])
        try:
            *_, (q, _, qdd) = _walk(robot, conveyor, p[1], p[0], [0.0, (x - p[0]) / v])
        except _PathEnds:
            return None
        return (x, q, qdd)

    ends = []
    for leftmost in (True, False):
        p, r = a, b
        while r[0] - p[0] > xtol:
            m = mid(p, r)
            if m is None:
                break
            first, second = ((p, m), (m, r)) if leftmost else ((m, r), (p, m))
            p, r = first if over(*first) else second
        ends.append(p[0] if leftmost else r[0])
    return ends[0], ends[1]


class BeltPath:
    """The tracking path through ``(s_a, q_a)`` (the tool on the grasp pose, moving with the
    belt), walked back to ``s_from`` and on to ``s_to`` [m] at belt samples at most ``ds``
    apart: ``xs`` (sorted), the joint positions ``q`` of the continuous path from ``q_a``, the
    velocities ``qd`` and accelerations ``qdd`` that move the tool with the belt there, and
    ``lo``, ``hi``: the stretch it can be followed on (its last samples before a singularity or
    the edge of the reach)."""

    def __init__(self, robot: Any, conveyor: Any, q_a: Any, s_a: float, s_from: float, s_to: float,
                 ds: float = PATH_STEP, j_max: Any = None):
        self.robot, self.conveyor = robot, conveyor
        self.j_max = None if j_max is None else np.asarray(j_max, dtype=float)
        s_a = float(s_a)
        ends = [s_a, s_a]
        rows: list = []
        for side, target in ((0, float(s_from)), (1, float(s_to))):
            span = (target - s_a) / conveyor.speed  # seconds of belt travel (negative: back in time)
            if (side == 0 and span >= 0) or (side == 1 and span <= 0):
                continue
            k = max(1, int(math.ceil(abs(target - s_a) / ds - 1e-9)))
            tau = np.linspace(0.0, span, k + 1).tolist()
            try:
                for t, (q, qd, qdd) in zip(tau, _walk(robot, conveyor, q_a, s_a, tau)):
                    x = s_a + conveyor.speed * t
                    if side == 1 and t == 0.0 and rows:
                        continue  # s_a itself, walked on both sides
                    rows.append((x, q.copy(), qd, qdd))
                    ends[side] = x
            except _PathEnds:
                pass
        rows.sort(key=lambda r: r[0])
        self.xs = np.array([r[0] for r in rows])
        self.q = np.array([r[1] for r in rows]).reshape(len(rows), -1)
        self.qd = np.array([r[2] for r in rows]).reshape(len(rows), -1)
        self.qdd = np.array([r[3] for r in rows]).reshape(len(rows), -1)
        self.lo, self.hi = ends
        self._bad: dict = {}
        self._jerky: list | None = None

    def shift_of(self, x: float, q: Any) -> np.ndarray:
        """The 2*pi multiples (per revolute joint; 0 for prismatic ones) between the path and
        the configuration ``q`` at ``x`` [m] (the representative a catch there uses)."""
        i = int(np.clip(np.searchsorted(self.xs, x), 0, len(self.xs) - 1))
        d = np.asarray(q, dtype=float) - self.q[i]
        rev = np.asarray(self.robot.revolute, dtype=bool)
        return np.where(rev, TWO_PI * np.round(d / TWO_PI), 0.0)

    def bad(self, shift: Any) -> list:
        """The stretches ``(x0, x1)`` [m] where the path, its positions ``+ shift``, breaks a
        joint's position, velocity or acceleration limit (ends next to good samples located by
        bisection to 1e-9 m; a violation narrower than the sample spacing between two good
        samples is not seen), or with ``j_max`` the jerk between two samples (narrowed down to
        :data:`JERK_XTOL` by :func:`_jerk_stretch`)."""
        shift = np.asarray(shift, dtype=float)
        key = tuple(np.round(shift / TWO_PI).astype(int).tolist())
        hit = self._bad.get(key)
        if hit is not None:
            return hit
        robot, conv = self.robot, self.conveyor
        flags = [bool(_sample_violation(robot, q + shift, qd, qdd, 1e-9)) for q, qd, qdd in zip(self.q, self.qd, self.qdd)]
        jerky: list = []
        if self.j_max is not None and len(flags) > 1:
            # the jerk between neighbouring samples, narrowed down by halving (the jerk of the
            # path does not depend on the 2*pi multiples: kept per path, not per shift)
            if self._jerky is None:
                dt = np.diff(self.xs) / conv.speed
                jerk = np.abs(np.diff(self.qdd, axis=0)) / np.maximum(dt, 1e-12)[:, None]
                over = np.any(jerk > self.j_max * (1 + 1e-9), axis=1)
                self._jerky = [_jerk_stretch(robot, conv, self.j_max, (float(self.xs[i]), self.q[i], self.qdd[i]),
                                             (float(self.xs[i + 1]), self.q[i + 1], self.qdd[i + 1]))
                               for i in np.nonzero(over)[0].tolist()]
            jerky = self._jerky
        out: list = []
        n = len(flags)
        for i, is_bad in enumerate(flags):
            if not is_bad:
                continue
            x = float(self.xs[i])
            prev_bad = i > 0 and flags[i - 1]
            x0 = x if i == 0 or prev_bad else _refine(robot, conv, self.q[i - 1], float(self.xs[i - 1]), x, shift)
            x1 = x if i == n - 1 or flags[i + 1] else _refine(robot, conv, self.q[i + 1], float(self.xs[i + 1]), x, shift)
            if out and prev_bad:
                out[-1] = (out[-1][0], x1)  # the same bad stretch goes on
            else:
                out.append((x0, x1))
        if jerky:
            merged: list = []
            for a, b in sorted(out + jerky):
                if merged and a <= merged[-1][1]:
                    merged[-1] = (merged[-1][0], max(merged[-1][1], b))
                else:
                    merged.append((a, b))
            out = merged
        self._bad[key] = out
        return out


def hold_intervals(lo: float, hi: float, bad: list, travel: float) -> list[tuple[float, float]]:
    """Catch points ``s`` [m] whose hold ``[s, s + travel]`` stays on the followable stretch
    ``[lo, hi]`` of a path and clear of its ``bad`` stretches (:meth:`BeltPath.bad`): the list
    of intervals, in order (open at a bad stretch's end, to its 1e-9 m)."""
    cuts = [(lo, lo)] + sorted(bad) + [(hi, hi)]
    out = []
    for (_, a), (b, _) in zip(cuts[:-1], cuts[1:]):
        u, w = a, b - travel
        if (a, b) != (lo, hi) and a != lo:
            u = a + 1e-9
        if b != hi:
            w = b - 1e-9 - travel
        if w >= u:
            out.append((u, w))
    return out


def hold_samples(hold: float, step: float = HOLD_STEP) -> np.ndarray:
    """Sample instants [s] of a hold of ``hold`` seconds, at most ``step`` apart, ends included."""
    k = max(1, int(math.ceil(hold / step - 1e-9)))
    return np.linspace(0.0, hold, k + 1)


def hold_violation(robot: Any, conveyor: Any, q_f: Any, s: float, hold: float, tol: float = 1e-6,
                   j_max: Any = None) -> str:
    """Why the tool cannot follow the belt from the catch at ``s`` [m] with ``q_f`` for ``hold``
    seconds ("" if it can): the tracking window's end, the path (:func:`follow_belt`), then at
    every sample (:data:`HOLD_STEP` apart) the joint limits, ``|qd| <= v_max``,
    ``|qdd| <= a_max`` and, given ``j_max`` (a jerk-limited law), the jerk between samples (to a relative ``tol``, looser than the 1e-9 of :class:`BeltPath`,
    so a catch at the end of a stretch it found is not refused for rounding)."""
    if hold <= 0.0:
        return ""
    s_end = float(s) + conveyor.speed * hold
    if s_end > conveyor.s_max + 1e-12:
        return (f"the hold of {hold:g} s ends at s = {s_end:.6g} m, past the tracking window's end "
                f"{conveyor.s_max:.6g} m")
    tau = hold_samples(hold).tolist()
    prev = None
    try:
        for t, (q, qd, qdd) in zip(tau, _walk(robot, conveyor, q_f, s, tau)):
            why = _sample_violation(robot, q, qd, qdd, tol)
            if not why and j_max is not None and prev is not None:
                jerk = np.abs(qdd - prev[1]) / (t - prev[0])
                bad = np.nonzero(jerk > np.asarray(j_max) * (1 + tol))[0]
                if bad.size:
                    j = int(bad[0])
                    why = f"joint {robot.joint_names[j]!r} needs jerk {jerk[j]:.6g} beyond its limit {float(np.asarray(j_max)[j]):.6g}"
            if why:
                return f"{why}, {t:.4g} s into the hold (s = {float(s) + conveyor.speed * t:.6g} m)"
            prev = (t, qdd.copy())
    except _PathEnds as exc:
        return str(exc)
    return ""
