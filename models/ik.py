"""Inverse kinematics of the grasp pose along the belt, on the start configuration's branch.

The arm's 6-D grasp pose at belt coordinate ``s`` has isolated IK solutions (one per shoulder /
elbow / wrist branch). We want the one on the branch of the start configuration ``q0``, and the
same answer for the same ``s`` whatever order the queries come in. :class:`GraspIK` does this by
*continuation*, once per (robot, conveyor, q0):

1. the tool is carried from its pose at ``q0`` to the grasp pose at the belt point nearest to it
   by a chain of small damped-least-squares (DLS) solves along the SE(3) geodesic, so the joints
   move continuously and the branch is kept;
2. from there, grasp poses are followed along the belt on a fixed grid of nodes (spacing ``step``)
   in both directions, each solve seeded by its neighbour, until the window (plus a margin) is
   covered or the pose becomes unreachable.

A query ``solve(s)`` then runs DLS from the node nearest to ``s``: a deterministic function of
``s``. Joint limits are checked on the answer (the joint angle may be shifted by 2*pi on joints
whose range allows it); for a non-redundant arm the branch solution is isolated, so a limit
violation means the point is not reachable on this branch (there is no other solution to move to).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .analytic_ik import Solutions
from .conveyor import Conveyor
from .robot import Robot

__all__ = ["GraspIK", "IKSolution", "solve_pose"]

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class IKSolution:
    """An IK answer at belt coordinate ``s`` [m].

    Attributes:
        s: belt coordinate [m].
        q: joint configuration [rad] on the start branch (before any 2*pi choice), or None.
        success: the pose was reached within tolerance.
        error: final pose error (norm of the SE(3) log, [m] and [rad] mixed).
        iterations: DLS iterations of this query.
    """

    s: float
    q: np.ndarray | None
    success: bool
    error: float
    iterations: int


def solve_pose(
    robot: Robot,
    target: pin.SE3,
    seed: np.ndarray,
    *,
    tol: float = 1e-11,
    max_iter: int = 50,
    damping: float = 1e-10,
    max_step: float = 0.3,
) -> tuple[np.ndarray, bool, float, int]:
    """Damped least squares (Levenberg-Marquardt) on the tool frame pose.

    Args:
        robot: the robot.
        target: desired tool placement in the base frame.
        seed: start configuration [rad].
        tol: stop when the SE(3) log error norm is below this.
        max_iter: iteration cap.
        damping: Tikhonov damping of the normal equations.
        max_step: cap on the joint step norm per iteration [rad] (keeps the branch).

    Returns:
        ``(q, success, error, iterations)``.
    """
    model, data, fid = robot.model, robot.data, robot.tool_frame_id
    q = np.array(seed, dtype=float)
    err_norm = math.inf
    eye = np.eye(6)
    for it in range(max_iter + 1):
        pin.framesForwardKinematics(model, data, q)
        dM = data.oMf[fid].actInv(target)
        err = pin.log6(dM).vector
        err_norm = float(np.linalg.norm(err))
        if err_norm < tol:
            return q, True, err_norm, it
        if it == max_iter:
            break
        J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL)
        Jc = pin.Jlog6(dM.inverse()) @ J
        # Jc dq = err  (Newton on the log error), damped.
        dq = Jc.T @ np.linalg.solve(Jc @ Jc.T + damping * eye, err)
        n = float(np.linalg.norm(dq))
        if n > max_step:
            dq *= max_step / n
        q = q + dq
    return q, False, err_norm, max_iter


class GraspIK:
    """Branch-keeping, order-independent IK of the grasp poses along a belt.

    Args:
        robot: the robot.
        conveyor: the belt (gives the grasp pose at each ``s``).
        q0: start configuration [rad]; its branch is kept.
        step: node spacing of the continuation grid along the belt [m].
        margin: the grid covers [s_min - margin, s_max + margin] [m].
        tol: pose tolerance of a query.
    """

    def __init__(
        self,
        robot: Robot,
        conveyor: Conveyor,
        q0: np.ndarray,
        *,
        step: float = 0.01,
        margin: float = 0.05,
        tol: float = 1e-11,
        max_branch_jump: float = 0.5,
    ):
        self.robot = robot
        self.conveyor = conveyor
        self.q0 = np.array(q0, dtype=float)
        self.step = float(step)
        self.tol = float(tol)
        self.max_branch_jump = float(max_branch_jump)
        self.annotations: dict = {}  # per-table caches of derived data (see ArrivalModel.pieces)
        lo, hi = conveyor.s_min - margin, conveyor.s_max + margin
        s_start = min(max(conveyor.coordinate_of(robot.tool_position(self.q0)), lo), hi)
        self._s_anchor = s_start
        self._nodes: dict[int, np.ndarray] = {}
        q_anchor = self._carry_to_belt(s_start)
        if q_anchor is not None:
            self._nodes[0] = q_anchor
            k_lo = int(math.floor((lo - s_start) / self.step)) - 1
            k_hi = int(math.ceil((hi - s_start) / self.step)) + 1
            self._march(q_anchor, range(1, k_hi + 1))
            self._march(q_anchor, range(-1, k_lo - 1, -1))
        keys = sorted(self._nodes)
        self._k_min = keys[0] if keys else 0
        self._k_max = keys[-1] if keys else -1

    # ------------------------------------------------------------------ table
    def _carry_to_belt(self, s: float) -> np.ndarray | None:
        """Carry the tool from its pose at q0 to the grasp pose at ``s`` along the SE(3) geodesic."""
        Mg = self.conveyor.grasp_pose(s)
        q = self._face_target(self.q0, Mg.translation)
        M0 = self.robot.fk(q)
        xi = pin.log6(M0.actInv(Mg)).vector
        n = max(10, int(math.ceil(max(np.linalg.norm(xi[:3]) / 0.01, np.linalg.norm(xi[3:]) / 0.05))))
        tau, dtau = 0.0, 1.0 / n
        while tau < 1.0 - 1e-12:
            t_next = min(1.0, tau + dtau)
            target = M0 * pin.exp6(pin.Motion(t_next * xi))
            q_new, ok, _, _ = solve_pose(self.robot, target, q, tol=1e-9 if t_next < 1 else self.tol, max_iter=30)
            # A start at a singularity (e.g. a stretched wrist, q5 = 0) has no defined wrist
            # branch: the first small pose steps may swing the coupled joints by up to pi.
            if ok and np.max(np.abs(q_new - q)) < math.pi:
                q, tau = q_new, t_next
                dtau = min(dtau * 1.5, 1.0 / n)
            else:
                dtau /= 2.0
                if dtau < 1e-4:
                    return None
        return q

    def _face_target(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """Turn the base joint (if vertical) so the tool's azimuth about it is the target's.

        A pure base rotation keeps the shoulder/elbow/wrist branch, and the remaining straight
        SE(3) path then stays on the robot's side instead of cutting through the base column.
        """
        robot = self.robot
        q = q.copy()
        if not robot.base_is_vertical:
            return q
        robot.fk(q)  # updates data.oMi
        centre = robot.data.oMi[1].translation
        p = robot.data.oMf[robot.tool_frame_id].translation - centre
        t = np.asarray(target) - centre
        if math.hypot(p[0], p[1]) < 1e-6 or math.hypot(t[0], t[1]) < 1e-6:
            return q
        d = math.atan2(t[1], t[0]) - math.atan2(p[1], p[0])
        d = (d + math.pi) % (2.0 * math.pi) - math.pi
        q[0] += robot.base_axis_sign * d
        return q

    def _march(self, q_start: np.ndarray, ks) -> None:
        q = q_start
        for k in ks:
            s = self._s_anchor + k * self.step
            q_new, ok, _, _ = solve_pose(self.robot, self.conveyor.grasp_pose(s), q, tol=self.tol, max_iter=30)
            if not ok or np.max(np.abs(q_new - q)) > self.max_branch_jump:
                return
            self._nodes[k] = q_new
            q = q_new

    @property
    def table_interval(self) -> tuple[float, float] | None:
        """Belt interval [m] covered by the continuation table (None if the belt is unreachable)."""
        if not self._nodes:
            return None
        return (self._s_anchor + self._k_min * self.step, self._s_anchor + self._k_max * self.step)

    def node(self, s: float) -> np.ndarray | None:
        """Table configuration nearest to ``s`` (None if ``s`` is beyond the table)."""
        if not self._nodes:
            return None
        x = (float(s) - self._s_anchor) / self.step
        if not math.isfinite(x) or abs(x) > 1e9:
            return None
        k = int(round(x))
        if k < self._k_min - 1 or k > self._k_max + 1:
            return None
        k = min(max(k, self._k_min), self._k_max)
        return self._nodes[k]

    def nodes_between(self, lo: float, hi: float) -> list[tuple[float, np.ndarray]]:
        """Table nodes ``(s, q)`` with lo <= s <= hi [m], in increasing s."""
        out = []
        for k in range(self._k_min, self._k_max + 1):
            s = self._s_anchor + k * self.step
            if lo <= s <= hi:
                out.append((s, self._nodes[k]))
        return out

    # ------------------------------------------------------------------ queries
    def solve(self, s: float) -> IKSolution:
        """IK of the grasp pose at ``s`` [m] on the start branch (joint limits not applied here)."""
        s = float(s)
        seed = self.node(s)
        if seed is None:
            return IKSolution(s, None, False, math.inf, 0)
        q, ok, err, it = solve_pose(self.robot, self.conveyor.grasp_pose(s), seed, tol=self.tol)
        if not ok or np.max(np.abs(q - seed)) > self.max_branch_jump:
            return IKSolution(s, None, False, err, it)
        return IKSolution(s, q, True, err, it)


class NumericBranchIK:
    """IK back end of the arrival model on the numeric (DLS) continuation: one solution per
    belt point, on the start configuration's branch, labelled -1 ("numeric")."""

    kind = "numeric"

    def __init__(self, robot: Robot, conveyor: Conveyor, q0: np.ndarray):
        self.grasp = GraspIK(robot, conveyor, q0)
        self._none = (np.zeros((0, robot.nq)), np.zeros(0, dtype=int))

    def solve(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        sol = self.grasp.solve(s)
        if not sol.success:
            return self._none
        return sol.q.reshape(1, -1), np.array([-1])

    def solve_list(self, s: float) -> Solutions:
        sol = self.grasp.solve(s)
        return Solutions([sol.q.tolist()], labels=[-1]) if sol.success else Solutions([], labels=[])

    def solve_flat(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Solutions at every belt coordinate of ``s``: ``(Q (m, nq), labels (m,), owner (m,))``."""
        rows, owner = [], []
        for i, x in enumerate(np.asarray(s, dtype=float).reshape(-1)):
            sol = self.grasp.solve(x)
            if sol.success:
                rows.append(sol.q)
                owner.append(i)
        nq = self._none[0].shape[1]
        Q = np.array(rows, dtype=float).reshape(-1, nq)
        return Q, np.full(len(rows), -1), np.array(owner, dtype=int)

    def start_labels(self, q0) -> frozenset:
        return frozenset({-1})


class AnalyticBranchIK:
    """IK back end of the arrival model on the closed form: every solution of the grasp pose at
    ``s``, labelled by configuration (see :mod:`intercept.models.analytic_ik`)."""

    kind = "analytic"

    def __init__(self, robot: Robot, conveyor: Conveyor):
        self.ik = robot.analytic_ik
        self.robot = robot
        self.conveyor = conveyor
        M = np.eye(4)
        M[:3, :3] = conveyor.grasp_pose(0.0).rotation
        self._M = M
        self._p0 = conveyor.grasp_position(0.0)
        self._d = conveyor.direction.copy()

    def pose(self, s: float) -> np.ndarray:
        M = self._M.copy()
        M[:3, 3] = self._p0 + float(s) * self._d
        return M

    def solve(self, s: float) -> tuple[np.ndarray, np.ndarray]:
        return self.ik.solve(self.pose(s))

    def solve_list(self, s: float) -> Solutions:
        return self.ik.solve_list(self.pose(s))

    def poses(self, s) -> np.ndarray:
        """The grasp poses (n, 4, 4) at the belt coordinates ``s`` (what :meth:`solve_flat`
        solves; poses of several grasp lines go to :attr:`ik` in one call)."""
        s = np.asarray(s, dtype=float).reshape(-1)
        P = np.broadcast_to(self._M, (s.size, 4, 4)).copy()
        P[:, :3, 3] = self._p0 + s[:, None] * self._d
        return P

    def solve_flat(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Solutions at every belt coordinate of ``s``: ``(Q (m, 6), labels (m,), owner (m,))``."""
        return self.ik.solve_flat(self.poses(s))

    def start_labels(self, q0) -> frozenset:
        """The branch labels of the start configuration ``q0`` (a function of the robot alone:
        kept per configuration on the robot's closed form, so the many grasp lines of a cell's
        object classes label their common start once)."""
        key = tuple(np.asarray(q0, dtype=float).tolist())
        memo = self.ik.start_label_memo
        hit = memo.get(key)
        if hit is None:
            hit = self.ik.start_labels(q0, self.robot.fk(q0).homogeneous)
            if len(memo) >= 64:
                memo.clear()
            memo[key] = hit
        return hit

    def singularity_distance(self, s: float, label: int) -> float | None:
        """How far the solution with ``label`` at ``s`` is from merging with another one: the
        smallest of its three normalised flag values (see :meth:`AnalyticIK.flags`), squared,
        which falls linearly to 0 at a reach edge; None if there is no such solution."""
        pose = self.pose(s)
        Q, L = self.ik.solve(pose)
        sel = L == label
        if not sel.any():
            return None
        f = self.ik.flags(Q[sel][:1], pose)[0]
        return float(np.min(np.abs(f) / self.ik.flag_scales(pose))) ** 2
