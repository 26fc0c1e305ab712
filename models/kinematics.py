"""The tool frame's Jacobian, and its classical acceleration ``dJ/dt qd``, for many
configurations in one NumPy batch (a serial chain of axis-aligned revolute joints, as the
shipped arms and most industrial ones).

Pinocchio computes one configuration per call, from Python a loop of ~1.5 us calls; the
velocity-matched tables ask for the target velocity ``J(q)^-1 [v; 0]`` of every IK solution at
every node (hundreds to a thousand at once). :class:`BatchKinematics` composes the joint frames
of all configurations at once from the model's own joint placements and axes (a joint turning
about its x, y or z axis mixes two columns of its frame) and forms the Jacobian in Pinocchio's
``LOCAL_WORLD_ALIGNED`` frame (world axes at the tool origin): ``J = [z_i x (p_f - p_i); z_i]``
per joint ``i`` (world axis ``z_i``, origin ``p_i``, tool origin ``p_f``). Tested equal to
``pinocchio.computeFrameJacobian`` to 1e-12 on random configurations of both shipped robots
(``tests/test_kinematics.py``). A model with another joint type, a branching chain or
``nq != nv`` has no batch (:func:`batch_kinematics` returns None: the callers loop over
Pinocchio), and below :data:`MIN_BATCH` configurations the loop is faster. The acceleration
(:meth:`BatchKinematics.accelerations`, the hold limits' tracking accelerations at their nodes)
follows from the same axes and origins, equal to ``pinocchio.getFrameClassicalAcceleration`` to
1e-11; one Pinocchio call costs ~15 us from Python, so it is batched from
:data:`MIN_ACCELERATION_BATCH` configurations on.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

__all__ = ["BatchKinematics", "batch_kinematics", "tool_jacobians", "tool_acceleration", "tool_accelerations", "MIN_BATCH",
           "MIN_ACCELERATION_BATCH"]

#: Fewer configurations than this: Pinocchio's loop is as fast (the batch's fixed cost ~0.1 ms).
MIN_BATCH = 96

#: Fewer than this: Pinocchio's loop of accelerations is as fast (one costs ~15 us from Python).
MIN_ACCELERATION_BATCH = 8

_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
# per axis k, the columns (u, w) of a frame turned by q about its k-th axis: u' = c u + s w, w' = c w - s u
_TURN = {0: (1, 2), 1: (2, 0), 2: (0, 1)}


class BatchKinematics:
    """Batched tool-frame Jacobians of a serial chain of axis-aligned revolute joints (see the
    module docstring)."""

    def __init__(self, rotations: list, translations: list, axes: list, tool_translation: np.ndarray):
        eye = np.eye(3)
        self._R = [None if np.array_equal(r, eye) else np.asarray(r, dtype=float) for r in rotations]
        self._p = [np.asarray(p, dtype=float) for p in translations]  # joint origins in their parent
        self._k = list(axes)  # each joint's axis: 0, 1, 2 (x, y, z of its own frame)
        self._pf = np.asarray(tool_translation, dtype=float)
        self.nq = len(axes)

    @classmethod
    def of(cls, model, frame_id: int) -> "BatchKinematics | None":
        """The batch of ``model``'s frame ``frame_id``, or None where it does not apply (a joint
        that is not an axis-aligned revolute one, a branching chain up to the frame, ``nq != nv``,
        the frame not on the last joint)."""
        if model.nq != model.nv:
            return None
        frame = model.frames[frame_id]
        parent = int(frame.parentJoint)
        if parent != model.njoints - 1 or parent != model.nq:
            return None
        rotations, translations, axes = [], [], []
        for i in range(1, model.njoints):
            k = _AXES.get(model.joints[i].shortname())
            if int(model.parents[i]) != i - 1 or k is None:
                return None
            M = model.jointPlacements[i]
            rotations.append(M.rotation.copy())
            translations.append(M.translation.copy())
            axes.append(k)
        return cls(rotations, translations, axes, frame.placement.translation.copy())

    def jacobians(self, Q: np.ndarray) -> np.ndarray:
        """``(m, 6, nq)``: the tool frame's Jacobians (``LOCAL_WORLD_ALIGNED``, rows linear then
        angular) at the rows of ``Q`` (m, nq)."""
        return self.chain(Q)[0].transpose(2, 0, 1)

    def accelerations(self, Q: np.ndarray, QD: np.ndarray, chain=None) -> np.ndarray:
        """``(m, 6)``: ``dJ/dt qd``, the tool origin's classical acceleration (world axes, linear
        then angular) at the rows of ``Q`` moving at the rows of ``QD`` with no joint
        acceleration (Pinocchio's ``getFrameClassicalAcceleration`` in ``LOCAL_WORLD_ALIGNED``).
        Per joint ``i`` with world axis ``z_i`` at ``p_i``: the axis turns with the links before it,
        ``dz_i = w_i x z_i`` (``w_i = sum_{k<i} z_k qd_k``), its origin moves at ``v_i``, so
        ``a = sum_i qd_i [dz_i x (p_f - p_i) + z_i x (v_f - v_i); dz_i]``. ``chain``: what
        :meth:`chain` gave for ``Q``, if the caller has it."""
        _, Z, P, pf = self.chain(Q) if chain is None else chain
        qd = np.asarray(QD, dtype=float).T[None]  # (1, n, m)
        W = Z * qd  # (3, n, m): z_k qd_k
        n = self.nq
        w_prev = np.zeros_like(W)  # the angular velocity of the link carrying joint i's axis
        w_prev[:, 1:] = np.cumsum(W[:, :-1], axis=1)
        Pt = P.transpose(1, 0, 2)  # (3, n, m)
        X = _cross(W, Pt)  # z_k qd_k x p_k
        x_prev = np.zeros_like(X)
        x_prev[:, 1:] = np.cumsum(X[:, :-1], axis=1)
        v = _cross(w_prev, Pt) - x_prev  # each joint origin's velocity
        w_all = w_prev[:, n - 1] + W[:, n - 1]
        v_f = _cross(w_all, pf) - (x_prev[:, n - 1] + X[:, n - 1])  # the tool origin's
        dZ = _cross(w_prev, Z)
        lin = _cross(dZ, pf[:, None] - Pt) + _cross(Z, v_f[:, None] - v)
        return np.concatenate([(lin * qd).sum(axis=1), (dZ * qd).sum(axis=1)]).T

    def chain(self, Q: np.ndarray):
        """``(J, Z, P, p_f)``: the Jacobians (6, n, m; configurations last), the joints' world
        axes Z (3, n, m) and origins P (n, 3, m) and the tool origin (3, m) of the rows of
        ``Q``."""
        Q = np.asarray(Q, dtype=float)
        m, n = len(Q), self.nq
        # the frame's axes as columns, configurations last (contiguous): R[:, k] is axis k (3, m)
        R = np.zeros((3, 3, m))
        R[0, 0] = R[1, 1] = R[2, 2] = 1.0
        p = np.zeros((3, m))
        J = np.empty((6, n, m))
        P = np.empty((n, 3, m))
        C, S = np.cos(Q.T), np.sin(Q.T)
        for i, (Ri, pi, k) in enumerate(zip(self._R, self._p, self._k)):
            for j in range(3):  # the joint's origin in the parent's frame
                if pi[j] != 0.0:
                    p = p + R[:, j] * pi[j]
            if Ri is not None:  # R <- R Ri: axis k' = sum_j axis j * Ri[j, k']
                R = np.einsum("ijm,jk->ikm", R, Ri, optimize=False)
            J[3:, i] = R[:, k]
            P[i] = p
            u, w = _TURN[k]
            c, s = C[i], S[i]
            cu, cw = R[:, u].copy(), R[:, w].copy()
            R[:, u] = c * cu + s * cw
            R[:, w] = c * cw - s * cu
        pf = p + R[:, 0] * self._pf[0] + R[:, 1] * self._pf[1] + R[:, 2] * self._pf[2]
        d = pf[None] - P  # (n, 3, m)
        Z = J[3:]  # (3, n, m)
        J[0] = Z[1] * d[:, 2] - Z[2] * d[:, 1]
        J[1] = Z[2] * d[:, 0] - Z[0] * d[:, 2]
        J[2] = Z[0] * d[:, 1] - Z[1] * d[:, 0]
        return J, Z, P, pf


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products along the first axis (broadcast; ``np.cross`` costs ~10x on small arrays)."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def batch_kinematics(robot) -> BatchKinematics | None:
    """``robot``'s :class:`BatchKinematics` of its tool frame (built once, kept on the robot),
    None where the batch does not apply."""
    hit = getattr(robot, "_batch_kinematics", False)
    if hit is False:
        hit = BatchKinematics.of(robot.model, robot.tool_frame_id)
        try:
            robot._batch_kinematics = hit
        except AttributeError:  # a robot-like object without a place for it: built each time
            pass
    return hit


def tool_jacobians(robot, Q: np.ndarray) -> np.ndarray:
    """The tool Jacobians (m, 6, nq) (``LOCAL_WORLD_ALIGNED``) at the rows of ``Q``: one batch
    from :data:`MIN_BATCH` rows on where the arm allows, else Pinocchio row by row."""
    Q = np.asarray(Q, dtype=float)
    m = len(Q)
    if m >= MIN_BATCH:
        bk = batch_kinematics(robot)
        if bk is not None:
            return bk.jacobians(Q)
    J = np.empty((m, 6, robot.nq))
    model, data, fid, frame = robot.model, robot.data, robot.tool_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for i in range(m):
        J[i] = pin.computeFrameJacobian(model, data, Q[i], fid, frame)
    return J


def tool_accelerations(robot, Q: np.ndarray, QD: np.ndarray) -> np.ndarray:
    """``dJ/dt qd`` (m, 6) at the rows of ``Q`` moving at the rows of ``QD`` (the tool's classical
    acceleration, world axes, no joint acceleration): one batch from
    :data:`MIN_ACCELERATION_BATCH` rows on where the arm allows, else Pinocchio row by row."""
    Q, QD = np.asarray(Q, dtype=float), np.asarray(QD, dtype=float)
    m = len(Q)
    if m >= MIN_ACCELERATION_BATCH:
        bk = batch_kinematics(robot)
        if bk is not None:
            return bk.accelerations(Q, QD)
    out = np.empty((m, 6))
    for i in range(m):
        out[i] = tool_acceleration(robot, Q[i], QD[i])
    return out


def tool_acceleration(robot, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """``dJ/dt qd``: the tool's classical acceleration [m/s^2, rad/s^2] (world frame) at ``q``
    moving at ``qd`` with no joint acceleration (Pinocchio; the tracking acceleration of a hold
    cancels it)."""
    model, data = robot.model, robot.data
    pin.forwardKinematics(model, data, q, qd, np.zeros_like(qd))
    pin.updateFramePlacements(model, data)
    a = pin.getFrameClassicalAcceleration(model, data, robot.tool_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    return np.concatenate([a.linear, a.angular])
