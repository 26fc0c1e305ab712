"""Closed-form inverse kinematics of 6R arms (EAIK), built from the robot's own Pinocchio model.

EAIK (Ostermeier et al., BSD, PyPI ``EAIK``) solves the IK of a 6R arm by subproblem
decomposition when its geometry allows it (the UR family: three parallel inner axes; spherical
wrists such as the ABB IRB 120; and the other families EAIK decomposes). It returns every
solution of a pose at once, up to 8.

The solver is built from the robot's Pinocchio model at q = 0: joint axes and one point on each
(``H``, ``P`` in EAIK's product-of-exponentials convention), and the tool frame's placement. It is
checked against Pinocchio's forward kinematics of the tool frame on seeded random configurations
when it is built (:class:`~intercept.exceptions.IKModelMismatch` if the two disagree by more than
1e-9 m or 1e-9 rad), so a user's URDF works with no extra input or is refused loudly. A checked
solver is kept per geometry (joint axes, tool placement, limits), so loading the same robot again
does not repeat the check.

Every solution is labelled by the three configuration flags industrial controllers use (the
flags change only across the arm's shoulder, elbow and wrist singularities, so a label names one
continuous IK branch along the belt):

* shoulder "front" / "back": on which side of the plane of joint axes 1 and 2 the wrist point
  (the point of axis 6 nearest to axis 5) lies; "front" is the side of the robot's q = 0 pose;
* elbow "up" / "down": the sign of the elbow's bend (the turn from the upper arm, joint 2 to
  joint 3, to the forearm, joint 3 to the wrist axis 4/5), "up" as at the bend of q = 0 (or of
  q3 = +0.5 rad if q = 0 has the elbow stretched);
* wrist "noflip" / "flip": the sign of joint 5's angle from the straight (singular) wrist,
  "noflip" for a positive angle.

The label is an int: bit 2 shoulder back, bit 1 elbow down, bit 0 wrist flip (see
:func:`branch_name`).
"""

from __future__ import annotations

import math
import threading

import numpy as np
import pinocchio as pin

__all__ = ["AnalyticIK", "Solutions", "branch_name", "BRANCH_BITS", "analytic_ik_available"]

#: Bit of each configuration flag in a branch label.
BRANCH_BITS = {"shoulder": 4, "elbow": 2, "wrist": 1}

_CHECK_TOL = 1e-9
_BUILT: dict = {}  # geometry fingerprint -> checked solver (a robot loaded twice is built once)
_BUILT_LOCK = threading.Lock()
_FLAG_EPS = 1e-9  # a flag value this close to 0 (relative) is singular: either side


def branch_name(label: int | None) -> str:
    """``"front/up/noflip"`` etc. for a branch label (``"numeric"`` for None: a numeric-IK branch)."""
    if label is None or label < 0:
        return "numeric"
    return "/".join((
        "back" if label & 4 else "front",
        "down" if label & 2 else "up",
        "flip" if label & 1 else "noflip",
    ))


def analytic_ik_available() -> bool:
    """True if the EAIK bindings import."""
    try:
        import eaik.pybindings.EAIK  # noqa: F401
    except ImportError:
        return False
    return True


def _joint_axes(model: pin.Model) -> tuple[list[str], np.ndarray, np.ndarray]:
    """Kinds ("revolute"/"prismatic"), unit axes (n, 3) and one point on each axis (n, 3), world
    frame, at q = 0, from the joint Jacobians (any axis direction, aligned or not)."""
    data = model.createData()
    q = pin.neutral(model)
    pin.computeJointJacobians(model, data, q)
    pin.forwardKinematics(model, data, q)
    kinds, axes, points = [], [], []
    for j in range(1, model.njoints):
        J = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        col = J[:, model.joints[j].idx_v]
        w, v = col[3:], col[:3]
        if np.linalg.norm(w) > 0.5:
            kinds.append("revolute")
            axes.append(w / np.linalg.norm(w))
        else:
            kinds.append("prismatic")
            axes.append(v / np.linalg.norm(v))
        points.append(data.oMi[j].translation.copy())
    return kinds, np.array(axes), np.array(points)


def _nearest_point_on_line(p_a, u_a, p_b, u_b) -> np.ndarray:
    """The point of line (p_a, u_a) nearest to line (p_b, u_b) (p_a if they are parallel)."""
    w = p_a - p_b
    b = float(u_a @ u_b)
    den = 1.0 - b * b
    if den < 1e-12:
        return p_a.copy()
    d, e = float(u_a @ w), float(u_b @ w)
    t = (b * e - d) / den
    return p_a + t * u_a


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    return pin.exp3(axis * angle)


def _harmonic(fun) -> tuple[float, float, float]:
    """(A, B, C) with fun(x) = A cos x + B sin x + C, from three samples."""
    f0, f1, f2 = fun(0.0), fun(0.5 * math.pi), fun(math.pi)
    c = 0.5 * (f0 + f2)
    return f0 - c, f1 - c, c


class Solutions:
    """IK solutions of one pose as Python lists, with branch labels computed on demand.

    Iterating gives ``(q, label)`` pairs; :meth:`label` gives one label (cached).
    """

    __slots__ = ("qs", "_ik", "_pose", "_consts", "_labels")

    def __init__(self, qs: list, ik: "AnalyticIK | None" = None, pose=None, labels: list | None = None):
        self.qs = qs
        self._ik, self._pose, self._consts = ik, pose, None
        self._labels = labels if labels is not None else [None] * len(qs)

    def label(self, i: int) -> int:
        lab = self._labels[i]
        if lab is None:
            if self._consts is None:
                self._consts = self._ik._label_constants(self._pose)
            lab = self._labels[i] = self._ik.label_of(self.qs[i], self._consts)
        return lab

    def __len__(self) -> int:
        return len(self.qs)

    def __iter__(self):
        return ((q, self.label(i)) for i, q in enumerate(self.qs))


class AnalyticIK:
    """All closed-form IK solutions of a tool pose, with branch labels.

    Use :meth:`build`, which returns None where the closed form does not apply (not 6 revolute
    joints, EAIK not installed, no known decomposition).

    Attributes:
        family: EAIK's name of the kinematic family (e.g. "6R-THREE_INNER_PARALLEL").
        check_error: largest tool pose error [m or rad] of the load-time check.
    """

    def __init__(self, model: pin.Model, tool_frame_id: int):
        import eaik.pybindings.EAIK as eaik_bindings

        kinds, H, P = _joint_axes(model)
        data = model.createData()
        pin.framesForwardKinematics(model, data, pin.neutral(model))
        tool0 = pin.SE3(data.oMf[tool_frame_id])
        offsets = np.vstack([P[0], np.diff(P, axis=0), tool0.translation - P[-1]])
        self._solver = eaik_bindings.Robot(H.T.copy(), offsets.T.copy(), tool0.rotation.copy(), [], True)
        self.family = str(self._solver.get_kinematic_family())
        #: start configurations' branch labels, kept by AnalyticBranchIK (bounded)
        self.start_label_memo: dict = {}
        self.decomposable = bool(self._solver.has_known_decomposition())
        self._lock = threading.Lock()
        self._setup_flags(H, P, tool0)

    # ------------------------------------------------------------------ construction
    @classmethod
    def build(cls, robot) -> "AnalyticIK | None":
        """The analytic IK of ``robot`` (a :class:`~intercept.models.robot.Robot`), checked
        against Pinocchio's FK; None where the closed form does not apply.

        Raises:
            IKModelMismatch: the closed form was built but disagrees with Pinocchio's FK.
        """
        from intercept.exceptions import IKModelMismatch

        model = robot.model
        if model.nq != 6 or model.nv != 6 or not analytic_ik_available():
            return None
        kinds, H, P = _joint_axes(model)
        if any(k != "revolute" for k in kinds):
            return None
        data = model.createData()
        pin.framesForwardKinematics(model, data, pin.neutral(model))
        tool = data.oMf[robot.tool_frame_id].homogeneous
        lo, hi = np.maximum(robot.q_lower, -math.pi), np.minimum(robot.q_upper, math.pi)
        key = (H.tobytes(), P.tobytes(), tool.tobytes(), lo.tobytes(), hi.tobytes())
        with _BUILT_LOCK:
            hit = _BUILT.get(key)
        if hit is not None:
            return hit
        ik = cls(model, robot.tool_frame_id)
        if not ik.decomposable:
            return None
        err = ik._self_check(robot)
        ik.check_error = err
        if not err <= _CHECK_TOL:
            raise IKModelMismatch(robot.name, ik.family, err, _CHECK_TOL)
        with _BUILT_LOCK:
            if len(_BUILT) > 64:
                _BUILT.clear()
            _BUILT[key] = ik
        return ik

    def _self_check(self, robot, n: int = 16) -> float:
        """Largest pose error [m or rad] over seeded random configurations: every exact solution
        of FK(q) must reproduce FK(q), and q itself must be among them."""
        rng = np.random.default_rng(20070101)
        lo = np.maximum(robot.q_lower, -math.pi)
        hi = np.minimum(robot.q_upper, math.pi)
        worst = 0.0
        model, data, fid = robot.model, robot.model.createData(), robot.tool_frame_id
        for _ in range(n):
            q = rng.uniform(lo, hi)
            pin.framesForwardKinematics(model, data, q)
            M = pin.SE3(data.oMf[fid])
            Q, _ = self.solve(M.homogeneous)
            if len(Q) == 0:
                return math.inf
            found = math.inf
            for qs in Q:
                pin.framesForwardKinematics(model, data, qs)
                e = pin.log6(M.actInv(data.oMf[fid])).vector
                worst = max(worst, float(np.max(np.abs(e))))
                dq = np.abs((qs - q + math.pi) % (2 * math.pi) - math.pi)
                found = min(found, float(np.max(dq)))
            if found > 1e-6:
                return max(worst, found)
        return worst

    def _setup_flags(self, H: np.ndarray, P: np.ndarray, tool0: pin.SE3) -> None:
        """Constants of the three flag functions (see the module docstring)."""
        z1, z2, z3, z4, z5, z6 = H
        p1, p2, p3, p4, p5, p6 = P
        # Wrist point: on axis 6, nearest to axis 5; fixed in the tool frame.
        pw = _nearest_point_on_line(p6, z6, p5, z5)
        self._pw_tool = tool0.rotation.T @ (pw - tool0.translation)
        self._p1, self._z1 = p1, z1
        n0 = np.cross(z1, z2)
        if np.linalg.norm(n0) < 1e-9:
            n0 = np.zeros(3)
        else:
            n0 /= np.linalg.norm(n0)
            if float(n0 @ (pw - p1)) < 0:
                n0 = -n0  # "front" is the side of the q = 0 pose
        self._n0, self._m0 = n0.tolist(), np.cross(z1, n0).tolist()
        # Elbow: E(q3) = ((p3 - p2) x R3(q3) (p45 - p3)) . z2 (joints 1, 2 at 0 frame it).
        p45 = _nearest_point_on_line(p4, z4, p5, z5)
        upper, fore = p3 - p2, p45 - p3
        A, B, C = _harmonic(lambda x: float(np.cross(upper, _rot(z3, x) @ fore) @ z2))
        sign = 1.0
        ref = A + C if abs(A + C) > 1e-6 * (abs(A) + abs(B) + abs(C) + 1e-300) else A * math.cos(0.5) + B * math.sin(0.5) + C
        if ref < 0:
            sign = -1.0
        self._elbow = (sign * A, sign * B, sign * C)
        # Wrist: W(q5) = (z4 x R5(q5) z6) . z5, oriented so W > 0 just after the straight wrist.
        A, B, C = _harmonic(lambda x: float(np.cross(z4, _rot(z5, x) @ z6) @ z5))
        # W = R sin(q5 - q5s) (+C = 0): the straight wrist q5s has W = 0 and W' = R > 0 there.
        self._wrist = (A, B, C)

    def flag_terms(self) -> dict:
        """Constants of the three flag functions, for builders of other expressions of them
        (the NLP's branch constraints): with ``pw = R @ pw_tool + p - p1`` for a tool pose
        ``(R, p)``, the flags of a solution ``q`` are ``shoulder = (n0 . pw) cos q1 + (m0 . pw)
        sin q1``, ``elbow = A cos q3 + B sin q3 + C`` with ``(A, B, C) = elbow`` and ``wrist``
        likewise in ``q5``; positive for front / up / noflip."""
        return {"pw_tool": np.array(self._pw_tool), "p1": np.array(self._p1), "n0": np.array(self._n0),
                "m0": np.array(self._m0), "elbow": tuple(self._elbow), "wrist": tuple(self._wrist)}

    # ------------------------------------------------------------------ queries
    def solve(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Exact IK solutions of the 4x4 tool pose (base frame).

        Returns:
            ``(Q, labels)``: joint solutions (k, 6) in [rad] in (-pi, pi], and their branch
            labels (k,) (ints, see :func:`branch_name`). EAIK's least-squares approximations of
            unreachable poses are left out, so k = 0 beyond reach.
        """
        sol = self._solver.calculate_IK(pose)
        Q = np.asarray(sol.Q, dtype=float).reshape(-1, 6)
        ls = np.asarray(sol.is_LS, dtype=bool).reshape(-1)
        if ls.any():
            Q = Q[~ls]
        if len(Q) == 0:
            return Q, np.zeros(0, dtype=int)
        return Q, self.labels(Q, pose)

    def solve_list(self, pose: np.ndarray) -> "Solutions":
        """:meth:`solve` as plain Python lists, labels computed on demand (the scalar hot path)."""
        sol = self._solver.calculate_IK(pose)
        Q = sol.Q.tolist()
        ls = sol.is_LS
        if any(ls):
            Q = [q for q, bad in zip(Q, ls) if not bad]
        return Solutions(Q, self, pose)

    def _label_constants(self, pose: np.ndarray) -> tuple[float, float]:
        pw = (pose[:3, :3] @ self._pw_tool + pose[:3, 3] - self._p1).tolist()
        n0, m0 = self._n0, self._m0
        return (n0[0] * pw[0] + n0[1] * pw[1] + n0[2] * pw[2], m0[0] * pw[0] + m0[1] * pw[1] + m0[2] * pw[2])

    def label_of(self, q, constants: tuple[float, float]) -> int:
        """Branch label of one solution ``q`` (list) of the pose whose :meth:`_label_constants` are given."""
        a, b = constants
        cos, sin = math.cos, math.sin
        label = 4 if a * cos(q[0]) + b * sin(q[0]) < 0 else 0
        Ae, Be, Ce = self._elbow
        if Ae * cos(q[2]) + Be * sin(q[2]) + Ce < 0:
            label += 2
        Aw, Bw, Cw = self._wrist
        if Aw * cos(q[4]) + Bw * sin(q[4]) + Cw < 0:
            label += 1
        return label

    def solve_flat(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Exact solutions of many 4x4 poses ``P`` (n, 4, 4): ``(Q (m, 6), labels (m,),
        owner (m,))``, ``owner`` the index of each solution's pose (the vectorised path)."""
        n = len(P)
        if n == 0:
            return np.zeros((0, 6)), np.zeros(0, dtype=int), np.zeros(0, dtype=int)
        calc = self._solver.calculate_IK  # a loop beats calculate_IK_batched's thread start-up here
        sols = [calc(P[i]) for i in range(n)]
        Q = ls = None
        try:  # as many solutions for every pose (EAIK's 8): one array, no copies per pose
            Q = np.array([sol.Q for sol in sols], dtype=float)
            ls = np.array([sol.is_LS for sol in sols], dtype=bool)
        except ValueError:  # ragged
            pass
        if Q is not None and Q.ndim == 3 and Q.shape[2] == 6 and ls.shape == Q.shape[:2]:
            owner = np.repeat(np.arange(n), Q.shape[1])
            Q, ls = Q.reshape(-1, 6), ls.reshape(-1)
        else:
            Q = np.concatenate([np.asarray(sol.Q, dtype=float).reshape(-1, 6) for sol in sols])
            ls = np.concatenate([np.asarray(sol.is_LS, dtype=bool).reshape(-1) for sol in sols])
            owner = np.repeat(np.arange(n), [len(sol.is_LS) for sol in sols])
        keep = ~ls
        Q, owner = Q[keep], owner[keep]
        pw = np.einsum("nij,j->ni", P[:, :3, :3], self._pw_tool) + P[:, :3, 3] - self._p1
        a, b = pw @ np.asarray(self._n0), pw @ np.asarray(self._m0)
        return Q, self._labels_of(self._flag_values(Q, a[owner], b[owner])), owner

    def flags(self, Q: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """The three flag values (k, 3) (shoulder, elbow, wrist) of solutions ``Q`` of ``pose``:
        positive for front / up / noflip, negative for back / down / flip, ~0 at a singularity."""
        pw = pose[:3, :3] @ self._pw_tool + pose[:3, 3] - self._p1
        return self._flag_values(Q, float(np.dot(self._n0, pw)), float(np.dot(self._m0, pw)))

    def _flag_values(self, Q: np.ndarray, a, b) -> np.ndarray:
        """:meth:`flags` given the shoulder constants ``a``, ``b`` (per pose, or per row of Q)."""
        q1, q3, q5 = Q[:, 0], Q[:, 2], Q[:, 4]
        shoulder = a * np.cos(q1) + b * np.sin(q1)
        A, B, C = self._elbow
        elbow = A * np.cos(q3) + B * np.sin(q3) + C
        A, B, C = self._wrist
        wrist = A * np.cos(q5) + B * np.sin(q5) + C
        return np.stack([shoulder, elbow, wrist], axis=1)

    def flag_scales(self, pose: np.ndarray) -> np.ndarray:
        """Magnitudes (3,) that normalise the three flag values of solutions of ``pose``."""
        pw = pose[:3, :3] @ self._pw_tool + pose[:3, 3] - self._p1
        a, b = float(np.dot(self._n0, pw)), float(np.dot(self._m0, pw))
        return np.array([math.hypot(a, b) + 1e-300, sum(map(abs, self._elbow)) + 1e-300, sum(map(abs, self._wrist)) + 1e-300])

    def labels(self, Q: np.ndarray, pose: np.ndarray) -> np.ndarray:
        return self._labels_of(self.flags(Q, pose))

    @staticmethod
    def _labels_of(f: np.ndarray) -> np.ndarray:
        return (4 * (f[:, 0] < 0) + 2 * (f[:, 1] < 0) + (f[:, 2] < 0)).astype(int)

    def labels_within(self, q: np.ndarray, pose: np.ndarray, rel_tol: float = 1e-6) -> frozenset:
        """Branch labels configuration ``q`` of ``pose`` has within ``rel_tol`` of each flag's
        scale (:meth:`flag_scales`): one label, or several where ``q`` lies on a singularity
        within that tolerance (a catch on the edge of a branch, e.g. at a straight wrist)."""
        f = self.flags(np.asarray(q, dtype=float).reshape(1, 6), pose)[0]
        scales = self.flag_scales(pose)
        options = [(0, 1) if abs(v) <= rel_tol * sc else (int(v < 0),) for v, sc in zip(f, scales)]
        return frozenset(4 * a + 2 * b + c for a in options[0] for b in options[1] for c in options[2])

    def start_labels(self, q: np.ndarray, pose: np.ndarray) -> frozenset:
        """Branch labels compatible with configuration ``q`` (of tool pose ``pose``): one label,
        or several where ``q`` sits on a singularity (a flag ~0 allows both sides)."""
        f = self.flags(np.asarray(q, dtype=float).reshape(1, 6), pose)[0]
        scale = (abs(float(np.dot(self._n0, pose[:3, 3] - self._p1))) + 1.0, sum(map(abs, self._elbow)) + 1e-300,
                 sum(map(abs, self._wrist)) + 1e-300)
        options = []
        for value, sc in zip(f, scale):
            if abs(value) <= 1e-6 * sc:
                options.append((0, 1))
            else:
                options.append((int(value < 0),))
        return frozenset(4 * a + 2 * b + c for a in options[0] for b in options[1] for c in options[2])
