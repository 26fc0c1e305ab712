"""Every IK solution of a tool pose, found by the tests' own means (no code of ``models/``).

Newton's method on the SE(3) error of Pinocchio's forward kinematics (the log of the pose error
in the tool frame, its Jacobian ``Jlog6 J``), from many seeds: random configurations, the
solutions of the previous belt point (continuation along a scan), and *branch flips* of every
solution found (the base turned to the other side of the wrist point, the elbow bent the other
way about its stretched angle, the wrist flipped about its straight angle). A solution counts
when its pose error is below 1e-12 (m and rad); solutions equal modulo 2*pi are one.

Branch flags (shoulder, elbow, wrist; for ``branch="start"``) are computed from Pinocchio's joint
placements at the configuration itself: the side of the wrist point from the plane of axes 1
and 2, the turn from the upper arm to the forearm about axis 2, the sign of
``(z4 x z6) . z5``; the signs at q = 0 (q3 = 0.5 where q = 0 has the elbow stretched) are
"front" and "up", a positive wrist value "noflip".
"""

from __future__ import annotations

import itertools
import math
import zlib

import numpy as np
import pinocchio as pin

TWO_PI = 2.0 * math.pi
POSE_TOL = 1e-12  # [m, rad]: a solution's pose error
SAME = 1e-7  # [rad]: solutions closer than this (modulo 2*pi) are one


def wrap(q):
    """Angles in [-pi, pi)."""
    return (np.asarray(q, dtype=float) + math.pi) % TWO_PI - math.pi


def _cross(a, b) -> np.ndarray:
    """``a x b`` of two 3-vectors (numpy's cross costs ~20x more on one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _nearest_on_line(pa, ua, pb, ub):
    """The point of line (pa, ua) nearest to line (pb, ub)."""
    w = pa - pb
    b = float(ua @ ub)
    den = 1.0 - b * b
    if den < 1e-12:
        return pa.copy()
    d, e = float(ua @ w), float(ub @ w)
    return pa + (b * e - d) / den * ua


class PoseIK:
    """All IK solutions of a 6R arm's tool poses.

    Args:
        model: the ``pinocchio.Model`` (6 revolute joints).
        fid: the tool frame's id.
        max_solutions: how many solutions a pose has at most (8 for the shipped arms): a search
            stops early once it has found that many.
    """

    def __init__(self, model, fid: int, max_solutions: int = 8):
        self.model, self.data, self.fid = model, model.createData(), fid
        self.nq = model.nq
        self.max_solutions = max_solutions
        self.eye = np.eye(self.nq)
        self._setup_geometry()

    # ------------------------------------------------------------------ geometry
    def axes(self, q):
        """World axes (n, 3) and one point on each axis (n, 3) at configuration ``q``."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, np.asarray(q, dtype=float))
        J = pin.getJointJacobian(model, data, model.njoints - 1, pin.ReferenceFrame.WORLD)
        w = J[3:, :].T.copy()
        v = J[:3, :].T
        pts = np.array([_cross(a, b) for a, b in zip(w, v)]) / np.sum(w * w, axis=1)[:, None]  # v = -w x p for a point p on the axis
        return w, pts

    def _setup_geometry(self):
        model, data, fid = self.model, self.data, self.fid
        q0 = np.zeros(self.nq)
        w, p = self.axes(q0)
        pin.framesForwardKinematics(model, data, q0)
        tool = pin.SE3(data.oMf[fid])
        self.base_axis, self.base_point = w[0], p[0]
        # an upper bound of the tool's distance from the first joint's origin: the chain's links
        # (joint origin to joint origin, then to the tool) laid end to end
        pin.forwardKinematics(model, data, q0)
        origins = [data.oMi[j].translation.copy() for j in range(1, model.njoints)] + [tool.translation]
        self.origin1 = origins[0]
        self.max_reach = float(sum(np.linalg.norm(b - a) for a, b in zip(origins, origins[1:])))
        pw = _nearest_on_line(p[5], w[5], p[4], w[4])  # the wrist point: on axis 6, nearest axis 5
        self.pw_tool = tool.rotation.T @ (pw - tool.translation)
        grid = np.linspace(-math.pi, math.pi, 721)

        def refine(f, x):  # golden-section maximum of f around x
            a, b = x - 0.01, x + 0.01
            g = (math.sqrt(5) - 1) / 2
            for _ in range(60):
                c, d = b - g * (b - a), a + g * (b - a)
                if f(c) > f(d):
                    b = d
                else:
                    a = c
            return 0.5 * (a + b)

        def reach(x):  # shoulder to wrist distance as the elbow turns
            q = q0.copy()
            q[2] = x
            w, p = self.axes(q)
            return float(np.linalg.norm(_nearest_on_line(p[3], w[3], p[4], w[4]) - p[1]))

        def straight(x):  # axes 4 and 6 aligned: the straight wrist
            q = q0.copy()
            q[4] = x
            w, _ = self.axes(q)
            return abs(float(w[3] @ w[5]))

        self.q3_stretched = refine(reach, float(grid[int(np.argmax([reach(x) for x in grid]))]))
        self.q5_straight = refine(straight, float(grid[int(np.argmax([straight(x) for x in grid]))]))
        # flag orientations: "front" and "up" as at q = 0 (q3 = 0.5 if the elbow is stretched there)
        self._shoulder_sign = 1.0
        self._elbow_sign = 1.0
        f = self.raw_flags(q0)
        self._shoulder_sign = 1.0 if f[0] >= 0 else -1.0
        e = f[1]
        if abs(e) < 1e-6 * self._elbow_scale(q0):
            q = q0.copy()
            q[2] = 0.5
            e = self.raw_flags(q)[1]
        self._elbow_sign = 1.0 if e >= 0 else -1.0

    def _elbow_scale(self, q) -> float:
        w, p = self.axes(q)
        p45 = _nearest_on_line(p[3], w[3], p[4], w[4])
        return float(np.linalg.norm(p[2] - p[1]) * np.linalg.norm(p45 - p[2])) + 1e-300

    def raw_flags(self, q):
        """(shoulder, elbow, wrist) values at ``q``: positive front / up / noflip."""
        q = np.asarray(q, dtype=float)
        w, p = self.axes(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        M = self.data.oMf[self.fid]
        pw = M.rotation @ self.pw_tool + M.translation
        n = _cross(w[0], w[1])
        shoulder = self._shoulder_sign * float(n @ (pw - p[0]))
        p45 = _nearest_on_line(p[3], w[3], p[4], w[4])
        elbow = self._elbow_sign * float(_cross(p[2] - p[1], p45 - p[2]) @ w[1])
        wrist = float(_cross(w[3], w[5]) @ w[4])
        return shoulder, elbow, wrist

    def label(self, q) -> int:
        """Branch label: 4 shoulder back + 2 elbow down + 1 wrist flip."""
        s, e, w = self.raw_flags(q)
        return 4 * (s < 0) + 2 * (e < 0) + (w < 0)

    def labels_near(self, q, rel: float = 1e-6) -> frozenset:
        """The labels ``q`` has, every side of a flag within ``rel`` of its scale counting (a
        configuration on a singularity belongs to both branches)."""
        s, e, w = self.raw_flags(q)
        ax, p = self.axes(q)
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        M = self.data.oMf[self.fid]
        pw = M.rotation @ self.pw_tool + M.translation
        scales = (float(np.linalg.norm(pw - p[0])) + 1.0, self._elbow_scale(q), 1.0)
        opts = [(0, 1) if abs(v) <= rel * sc else (int(v < 0),) for v, sc in zip((s, e, w), scales)]  # noqa: E501
        return frozenset(4 * a + 2 * b + c for a in opts[0] for b in opts[1] for c in opts[2])

    # ------------------------------------------------------------------ Newton
    def pose_error(self, q, target: pin.SE3) -> float:
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return max(map(abs, pin.log6(self.data.oMf[self.fid].actInv(target)).vector.tolist()))

    def newton(self, q, target: pin.SE3, iters: int = 30, give_up: float | None = None, check: int = 15):
        """Damped Newton on ``log6(FK(q)^-1 target)`` from ``q``: the solution (pose error below
        POSE_TOL, each component) or None. ``give_up``: abandon when the error norm is still
        above it after ``check`` steps."""
        model, data, fid = self.model, self.data, self.fid
        q = np.array(q, dtype=float)
        pin.framesForwardKinematics(model, data, q)
        dM = data.oMf[fid].actInv(target)
        e = pin.log6(dM).vector
        n = float(e @ e)
        lam = 1e-10
        local = pin.ReferenceFrame.LOCAL
        for it in range(iters + 1):
            if max(map(abs, e.tolist())) < POSE_TOL:
                return q
            if it == iters or (give_up is not None and it == check and n > give_up * give_up):
                return None
            J = pin.computeFrameJacobian(model, data, q, fid, local)
            Jc = pin.Jlog6(dM.inverse()) @ J
            A = g = None
            for attempt in range(8):
                if attempt == 0:  # plain Newton first (a good seed converges in 2 or 3 steps)
                    try:
                        dq = np.linalg.solve(Jc, e)
                    except np.linalg.LinAlgError:
                        continue
                else:
                    if A is None:
                        A, g = Jc.T @ Jc, Jc.T @ e
                    dq = np.linalg.solve(A + lam * self.eye, g)
                size = max(map(abs, dq.tolist()))
                if size > 0.7:
                    dq *= 0.7 / size
                qn = q + dq
                pin.framesForwardKinematics(model, data, qn)
                dMn = data.oMf[fid].actInv(target)
                en = pin.log6(dMn).vector
                nn = float(en @ en)
                if nn < n:
                    q, dM, e, n = qn, dMn, en, nn
                    lam = max(lam * 0.1, 1e-14)
                    break
                if attempt:
                    lam = max(lam * 30.0, 1e-8)
            else:
                return None
        return None

    # ------------------------------------------------------------------ seeds
    def flips(self, q) -> list:
        """Seeds on the other branches of solution ``q`` of the pose being solved: the base
        mirrored about the wrist point's azimuth, the elbow bent the other way about its
        stretched angle, the wrist flipped about its straight angle (and their combinations), and
        seeds at the folds where two branches merge (elbow stretched, wrist straight, the base
        between its two solutions): near a reach edge the branches there have small basins."""
        out = []
        for shoulder, elbow, wrist in itertools.product((0, 1), repeat=3):
            if not (shoulder or elbow or wrist):
                continue
            x = np.array(q, dtype=float)
            if wrist:
                x[3] += math.pi
                x[4] = 2.0 * self.q5_straight - x[4]
                x[5] += math.pi
            if elbow:
                d = x[2] - self.q3_stretched
                x[2] -= 2.0 * d
                x[1] += d
            if shoulder:
                x[0] = 2.0 * self._wrist_azimuth - x[0] + math.pi
                for q2 in (-x[1], -math.pi - x[1], math.pi - x[1]):
                    y = x.copy()
                    y[1] = q2
                    out.append(y)
            else:
                out.append(x)
        for j, value in ((2, self.q3_stretched), (4, self.q5_straight), (0, self._wrist_azimuth + 0.5 * math.pi),
                         (0, self._wrist_azimuth - 0.5 * math.pi)):
            x = np.array(q, dtype=float)
            x[j] = value
            out.append(x)
        return out

    def solve(self, target: pin.SE3, seeds=(), n_random: int = 16, flip: bool = True) -> list:
        """Distinct solutions (wrapped to [-pi, pi)) of ``target``: Newton from ``seeds`` (few
        iterations: neighbours' solutions), then, while fewer than ``max_solutions`` are known
        and ``flip`` is set, from the branch flips of every solution found and from ``n_random``
        random configurations."""
        if float(np.linalg.norm(target.translation - self.origin1)) > self.max_reach + 1e-9:
            return []  # beyond the chain's length: no solution
        pw = target.rotation @ self.pw_tool + target.translation - self.base_point
        self._wrist_azimuth = math.atan2(pw[1], pw[0])  # the shoulder flip's mirror (vertical base axis)
        found: list = []

        def add(q) -> bool:
            w = wrap(q)
            if found and float(np.min(np.max(np.abs(wrap(np.array(found) - w)), axis=1))) < SAME:
                return False
            found.append(w)
            return True

        for seed in seeds:
            q = self.newton(np.asarray(seed, dtype=float), target, 20, 1e-2, 6)
            if q is not None:
                add(q)
        if not flip:
            return found
        queue = [x for q in found for x in self.flips(q)]
        # random seeds drawn from the pose itself: the same answer whatever was solved before
        rng = np.random.default_rng(zlib.crc32(target.homogeneous.tobytes()))
        randoms = list(rng.uniform(-math.pi, math.pi, (n_random, self.nq)))
        while (queue or randoms) and len(found) < self.max_solutions:
            seed = queue.pop(0) if queue else randoms.pop(0)
            q = self.newton(seed, target, 60, 0.05, 10)
            if q is not None and add(q):
                queue = self.flips(found[-1]) + queue
        return found
