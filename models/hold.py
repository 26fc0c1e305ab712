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

from .kinematics import tool_acceleration, tool_jacobians

__all__ = ["CATCH_RULES", "HOLD_STEP", "MAX_HOLD", "target_velocity", "target_velocities", "jacobian_inverse", "tool_acceleration", "target_state", "follow_belt", "hold_violation"]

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
    J = tool_jacobians(robot, Q)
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


def hold_samples(hold: float, step: float = HOLD_STEP) -> np.ndarray:
    """Sample instants [s] of a hold of ``hold`` seconds, at most ``step`` apart, ends included."""
    k = max(1, int(math.ceil(hold / step - 1e-9)))
    return np.linspace(0.0, hold, k + 1)


def hold_violation(robot: Any, conveyor: Any, q_f: Any, s: float, hold: float, tol: float = 1e-6,
                   j_max: Any = None) -> str:
    """Why the tool cannot follow the belt from the catch at ``s`` [m] with ``q_f`` for ``hold``
    seconds ("" if it can): the tracking window's end, the path (:func:`follow_belt`), then at
    every sample (:data:`HOLD_STEP` apart) the joint limits, ``|qd| <= v_max``,
    ``|qdd| <= a_max`` and, given ``j_max`` (a jerk-limited law), the jerk between samples (to a relative ``tol``, looser than the 1e-9 of :class:`~intercept.models.belt_path.BeltPath`,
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
