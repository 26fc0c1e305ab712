"""Forward kinematics of a robot's tool frame as CasADi expressions, built from its pinocchio Model.

The kinematic tree is read from the model itself (``jointPlacements``, each joint's type and axis,
the tool frame's placement and parent joint), so any URDF that :class:`~intercept.models.robot.Robot`
accepts works, not only the shipped arms. Supported joints: revolute about x, y, z or an unaligned
axis, and prismatic along x, y, z or an unaligned axis (all with one configuration variable).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from intercept.exceptions import InvalidScenario

__all__ = ["tool_fk", "rotation_error", "robot_key", "branch_flags"]

_REVOLUTE = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}
_PRISMATIC = {"JointModelPX": (1.0, 0.0, 0.0), "JointModelPY": (0.0, 1.0, 0.0), "JointModelPZ": (0.0, 0.0, 1.0)}


def _axis_rotation(ca: Any, axis: np.ndarray, angle: Any) -> Any:
    """Rotation matrix of ``angle`` [rad] about the unit ``axis`` (Rodrigues), as a CasADi SX."""
    c, s = ca.cos(angle), ca.sin(angle)
    x, y, z = (float(v) for v in axis)
    if (x, y, z) == (1.0, 0.0, 0.0):
        return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))
    if (x, y, z) == (0.0, 1.0, 0.0):
        return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))
    if (x, y, z) == (0.0, 0.0, 1.0):
        return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return ca.DM.eye(3) + s * ca.DM(K) + (1 - c) * ca.DM(K @ K)


def _axis_of(joint: Any) -> np.ndarray:
    """Axis of an unaligned revolute/prismatic joint (the generic ``JointModel`` wrapper of a
    model's ``joints`` list has no ``axis``; the concrete model from ``extract()`` has)."""
    concrete = joint.extract() if hasattr(joint, "extract") else joint
    return np.asarray(concrete.axis, dtype=float).reshape(3)


def _joint_motion(ca: Any, joint: Any, qi: Any) -> tuple[Any, Any]:
    """(R, p) of a joint's motion at its coordinate ``qi`` (a CasADi scalar)."""
    kind = joint.shortname()
    if kind in _REVOLUTE:
        return _axis_rotation(ca, np.array(_REVOLUTE[kind]), qi), ca.DM.zeros(3, 1)
    if kind == "JointModelRevoluteUnaligned":
        axis = _axis_of(joint)
        return _axis_rotation(ca, axis / np.linalg.norm(axis), qi), ca.DM.zeros(3, 1)
    if kind in _PRISMATIC:
        return ca.DM.eye(3), ca.DM(np.array(_PRISMATIC[kind])) * qi
    if kind == "JointModelPrismaticUnaligned":
        axis = _axis_of(joint)
        return ca.DM.eye(3), ca.DM(axis / np.linalg.norm(axis)) * qi
    raise InvalidScenario(
        f"joint type {kind} is not supported by the CasADi kinematics (revolute or prismatic with "
        "one coordinate only)"
    )


def tool_fk(robot: Any) -> Any:
    """The tool frame's forward kinematics as a ``casadi.Function``.

    Args:
        robot: a :class:`~intercept.models.robot.Robot` (its ``model`` and ``tool_frame_id``).

    Returns:
        ``casadi.Function("tool_fk", [q], [p, R])``: joint configuration ``q`` [rad] (or [m] for
        prismatic joints), shape ``(nq, 1)``, to the tool position ``p`` [m] ``(3, 1)`` and its
        rotation ``R`` ``(3, 3)`` (columns: the tool axes), both in the base (world) frame,
        the same as ``robot.fk(q)``.

    Raises:
        InvalidScenario: the model has a joint type the builder does not know.
    """
    import casadi as ca

    model = robot.model
    q = ca.SX.sym("q", model.nq)
    rot: list[Any] = [ca.DM.eye(3)]
    pos: list[Any] = [ca.DM.zeros(3, 1)]
    for i in range(1, model.njoints):
        joint = model.joints[i]
        if joint.nq != 1:
            raise InvalidScenario(f"joint {model.names[i]!r} has {joint.nq} coordinates; only 1 is supported")
        parent = model.parents[i]
        place = model.jointPlacements[i]
        R_pl, p_pl = ca.DM(place.rotation), ca.DM(place.translation.reshape(3, 1))
        R_j, p_j = _joint_motion(ca, joint, q[joint.idx_q])
        R_par, p_par = rot[parent], pos[parent]
        R_i = ca.mtimes([R_par, R_pl, R_j])
        p_i = p_par + ca.mtimes(R_par, p_pl + ca.mtimes(R_pl, p_j))
        rot.append(R_i)
        pos.append(p_i)
    frame = model.frames[robot.tool_frame_id]
    R_par, p_par = rot[frame.parentJoint], pos[frame.parentJoint]
    R_f = ca.mtimes(R_par, ca.DM(frame.placement.rotation))
    p_f = p_par + ca.mtimes(R_par, ca.DM(frame.placement.translation.reshape(3, 1)))
    return ca.Function("tool_fk", [q], [p_f, R_f], ["q"], ["p", "R"])


def rotation_error(R: Any, R_target: Any) -> Any:
    """Three-component orientation error of ``R`` against ``R_target`` (CasADi expressions).

    ``vee(M - M^T) / 2`` with ``M = R_target^T R``: ``sin(angle) * axis`` of the relative rotation,
    zero at ``R = R_target`` with a full-rank (identity) Jacobian there. It also vanishes at half
    turns, which the NLPs exclude with the inequality ``trace(M) >= 1`` (relative angle <= 90 deg).

    Returns:
        ``(e, trace_M)``: the error ``(3, 1)`` and ``trace(M)``.
    """
    import casadi as ca

    M = ca.mtimes(R_target.T, R)
    e = 0.5 * ca.vertcat(M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1])
    return e, ca.trace(M)


def robot_key(robot: Any) -> bytes:
    """A key of everything the NLPs' kinematics read from ``robot`` (joint types, axes,
    placements, tool frame): robots loaded twice from the same URDF share built NLPs."""
    key = getattr(robot, "_nlp_key", None)
    if key is not None:
        return key
    model = robot.model
    parts = [model.nq.to_bytes(4, "little")]
    for i in range(1, model.njoints):
        joint = model.joints[i]
        kind = joint.shortname()
        parts.append(kind.encode())
        parts.append(int(model.parents[i]).to_bytes(4, "little"))
        parts.append(model.jointPlacements[i].homogeneous.tobytes())
        if "Unaligned" in kind:
            parts.append(_axis_of(joint).tobytes())
    frame = model.frames[robot.tool_frame_id]
    parts.append(int(frame.parentJoint).to_bytes(4, "little"))
    parts.append(frame.placement.homogeneous.tobytes())
    key = b"|".join(parts)
    try:
        robot._nlp_key = key
    except AttributeError:  # a robot type without instance attributes: recompute next time
        pass
    return key


def branch_flags(ca: Any, terms: dict, q: Any, R_grasp: Any, p_grasp: Any) -> Any:
    """The three branch flags (shoulder, elbow, wrist) of ``q`` at the tool pose ``(R_grasp,
    p_grasp)`` as a ``(3, 1)`` CasADi expression, from
    :meth:`~intercept.models.analytic_ik.AnalyticIK.flag_terms` (positive: front / up / noflip,
    the signs that make the IK branch labels)."""
    pw = ca.mtimes(R_grasp, ca.DM(terms["pw_tool"].reshape(3, 1))) + p_grasp - ca.DM(terms["p1"].reshape(3, 1))
    a = ca.dot(ca.DM(terms["n0"].reshape(3, 1)), pw)
    b = ca.dot(ca.DM(terms["m0"].reshape(3, 1)), pw)
    Ae, Be, Ce = terms["elbow"]
    Aw, Bw, Cw = terms["wrist"]
    return ca.vertcat(
        a * ca.cos(q[0]) + b * ca.sin(q[0]),
        Ae * ca.cos(q[2]) + Be * ca.sin(q[2]) + Ce,
        Aw * ca.cos(q[4]) + Bw * ca.sin(q[4]) + Cw,
    )
