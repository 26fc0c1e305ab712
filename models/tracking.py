"""The hold of a velocity-matched catch along an IK configuration, for a pick-and-place cell.

:mod:`.hold` walks the tracking path by a predictor-corrector from the catch; where the arm has
a closed-form IK the same path is the catch configuration's own IK solution at each belt point
(the tool on the moving grasp pose, the 2*pi representative continued from the catch), exact to
~1e-15, in one vectorised IK call: :func:`hold_path` samples and checks it that way (the walk of
:func:`~intercept.models.hold.follow_belt` where the IK is numeric), :func:`hold_end_states`
screens many catches of a pick model's grid at a coarser spacing (under jerk limits);
:class:`HoldCurves` certifies them exactly with the located hold limits of their IK curves
(:class:`~intercept.models.hold_limits.CurveLimits`, what ``plan()`` certifies its catches with)
and gives their holds' end states.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .arrival_table import TWO_PI
from .hold import HOLD_STEP, belt_twist, hold_samples

__all__ = ["tracking_state", "tracking_states", "hold_path", "hold_end_states", "HOLD_SCREEN_STEP", "HoldCurves",
           "HOLD_GRID_STEP"]

#: Belt travel [m] between the samples at which a hold is screened on a pick model's grid (jerk limits).
HOLD_SCREEN_STEP = 0.02
#: Largest spacing [m] of the nodes on which :class:`HoldCurves` locates a class's hold limits
#: (the arrival table's at rest; the limits themselves are located to 1e-9 m between them).
HOLD_GRID_STEP = 0.03


def tracking_states(robot, conveyor, Q, twist=None):
    """``(QD, QDD)`` [rad/s, rad/s^2] moving the tool with the belt at each row of ``Q``:
    ``qd = J^+ v``, ``qdd = -J^+ dJ/dt qd`` (as :func:`~intercept.models.hold.target_state`),
    NaN rows where ``J`` is singular. Batched linear solves; one Jacobian and one FK with
    velocities per row."""
    model, data, fid = robot.model, robot.data, robot.tool_frame_id
    Q = np.asarray(Q, dtype=float).reshape(-1, robot.nq)
    rhs = belt_twist(conveyor) if twist is None else twist
    frame = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    J = np.array([pin.computeFrameJacobian(model, data, q, fid, frame) for q in Q]).reshape(len(Q), 6, robot.nq)
    QD = _solve_rows(J, np.broadcast_to(rhs, (len(Q), 6)))
    zero = np.zeros(robot.nq)
    A = np.empty((len(Q), 6))
    for k, (q, qd) in enumerate(zip(Q, QD)):
        if not np.all(np.isfinite(qd)):
            A[k] = np.nan
            continue
        pin.forwardKinematics(model, data, q, qd, zero)
        pin.updateFramePlacements(model, data)
        a = pin.getFrameClassicalAcceleration(model, data, fid, frame)
        A[k, :3], A[k, 3:] = a.linear, a.angular
    QDD = _solve_rows(J, -A)
    return QD, QDD


def _solve_rows(J: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``J[k]^+ b[k]`` per row (NaN where singular)."""
    n, m, nq = J.shape
    out = np.full((n, nq), np.nan)
    if m == nq:
        try:
            return np.linalg.solve(J, b[..., None])[..., 0]
        except np.linalg.LinAlgError:  # one singular matrix: row by row
            for k in range(n):
                try:
                    out[k] = np.linalg.solve(J[k], b[k])
                except np.linalg.LinAlgError:
                    pass
            return out
    for k in range(n):
        out[k] = np.linalg.lstsq(J[k], b[k], rcond=None)[0]
    return out


def tracking_state(robot, conveyor, q, twist=None):
    """:func:`tracking_states` of one configuration: ``(qd, qdd)``, or None where singular."""
    QD, QDD = tracking_states(robot, conveyor, np.asarray(q, dtype=float)[None, :], twist)
    if not (np.all(np.isfinite(QD)) and np.all(np.isfinite(QDD))):
        return None
    return QD[0], QDD[0]


def hold_path(scenario, q, label: int, s: float, hold: float, j_max=None, tol: float = 1e-6):
    """The hold of ``hold`` seconds after a velocity-matched catch at ``s`` [m] with ``q``
    (configuration ``label``), sampled every :data:`~intercept.models.hold.HOLD_STEP` (ends
    included) and checked as :func:`~intercept.models.hold.hold_violation` does: inside the
    tracking window, each sample within the joint position limits, ``|qd| <= v_max``,
    ``|qdd| <= a_max`` (relative ``tol``) and, given ``j_max``, the jerk between samples.

    Returns:
        ``(why, (tau, Q, QD, QDD))``: ``why`` "" where the hold can be done (else the reason and
        None), the samples' times after the catch [s] and states.
    """
    from .hold import follow_belt, hold_violation

    robot, conv = scenario.robot, scenario.conveyor
    s_end = float(s) + conv.speed * hold
    if s_end > conv.s_max + 1e-12:
        return f"the hold ends at s = {s_end:.6g} m, past the tracking window's end {conv.s_max:.6g} m", None
    tau = hold_samples(hold) if hold > 0.0 else np.zeros(1)
    q = np.asarray(q, dtype=float)
    if scenario.ik.kind != "analytic":
        why = hold_violation(robot, conv, q, s, hold, tol, j_max)
        if why:
            return why, None
        Q, QD, QDD = follow_belt(robot, conv, q, s, tau)
        return "", (tau, Q, QD, QDD)
    Qs, L, own = scenario.ik.solve_flat(s + conv.speed * tau[1:])
    rev = np.asarray(robot.revolute, dtype=bool)
    sel = np.nonzero(L == label)[0]
    owners, first = np.unique(own[sel], return_index=True)  # per sample, the configuration's solution
    present = np.zeros(tau.size - 1, dtype=bool)
    present[owners] = True
    if not present.all():
        k = int(np.argmin(present))
        return f"the arm cannot follow the belt past s = {s + conv.speed * tau[k]:.6g} m (configuration lost)", None
    R = np.vstack([q, Qs[sel[first]]])
    steps = np.diff(R, axis=0)  # each step's 2*pi multiple taken off: the representative continued from q
    steps = np.where(rev, steps - TWO_PI * np.round(steps / TWO_PI), steps)
    Q = np.vstack([q, q + np.cumsum(steps, axis=0)])
    QD, QDD = tracking_states(robot, conv, Q)
    lo, hi, names = robot.q_lower, robot.q_upper, robot.joint_names
    finite = np.all(np.isfinite(QD), axis=1) & np.all(np.isfinite(QDD), axis=1)
    step = np.max(np.abs(np.diff(Q, axis=0)), axis=1) if tau.size > 1 else np.zeros(0)
    allowed = np.maximum(1e-3, 10.0 * np.diff(tau) * np.max(np.abs(QD[:-1]), axis=1)) + 1e-6
    jump = np.concatenate([[False], ~(step <= allowed)])
    pos = (Q < lo - tol) | (Q > hi + tol)
    vel = np.abs(QD) > robot.v_max * (1 + tol)
    acc = np.abs(QDD) > robot.a_max * (1 + tol)
    jerk = np.zeros_like(Q, dtype=bool)
    J3 = None
    if j_max is not None and tau.size > 1:
        J3 = np.abs(np.diff(QDD, axis=0)) / np.diff(tau)[:, None]
        jerk[1:] = J3 > np.asarray(j_max) * (1 + tol)
    bad = ~finite | jump | pos.any(axis=1) | vel.any(axis=1) | acc.any(axis=1) | jerk.any(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        x = s + conv.speed * tau[k]
        if not finite[k]:
            what = f"singular configuration at s = {x:.6g} m"
        elif jump[k]:
            what = f"the joint path jumps near s = {x:.6g} m (a singularity)"
        elif pos[k].any():
            j = int(np.argmax(pos[k]))
            what = f"joint {names[j]!r} leaves its limits [{lo[j]:.6g}, {hi[j]:.6g}] at {Q[k, j]:.6g}"
        elif vel[k].any():
            j = int(np.argmax(vel[k]))
            what = f"joint {names[j]!r} needs velocity {QD[k, j]:.6g} beyond its limit {robot.v_max[j]:.6g}"
        elif acc[k].any():
            j = int(np.argmax(acc[k]))
            what = f"joint {names[j]!r} needs acceleration {QDD[k, j]:.6g} beyond its limit {robot.a_max[j]:.6g}"
        else:
            j = int(np.argmax(jerk[k]))
            what = f"joint {names[j]!r} needs jerk {J3[k - 1, j]:.6g} beyond its limit {float(np.asarray(j_max)[j]):.6g}"
        return f"{what}, {tau[k]:.4g} s into the hold (s = {x:.6g} m)", None
    return "", (tau, Q, QD, QDD)


def hold_end_states(scenario, T: np.ndarray, labels: np.ndarray, xs: np.ndarray, xs_end: np.ndarray,
                    step: float = HOLD_SCREEN_STEP, check_start: bool = True):
    """Per catch (joint target ``T[i]`` of configuration ``labels[i]`` at belt point ``xs[i]``
    [m]): the state ``(q, qd)`` at the end of its hold, the tool on the grasp pose of
    ``xs_end[i]`` moving with the belt, or None where the hold cannot be done. The tracking
    path is the configuration's IK solution (its 2*pi representative continued from ``T[i]``)
    at belt samples at most ``step`` [m] apart, each within the joint position limits and
    needing ``|qd| <= v_max`` and ``|qdd| <= a_max``: a screen at those samples (the executed
    catch is checked at every :data:`~intercept.models.hold.HOLD_STEP` by :func:`hold_path`);
    ``step=inf``: the end only (and the start unless ``check_start`` is False). One vectorised
    IK call for all. Returns ``(states, IK point evaluations)``."""
    robot, conv = scenario.robot, scenario.conveyor
    n = len(T)
    out: list = [None] * n
    xs, xs_end = np.asarray(xs, dtype=float), np.asarray(xs_end, dtype=float)
    inside = np.nonzero(xs_end <= conv.s_max + 1e-12)[0]
    if not len(inside):
        return out, 0
    travel = float(np.max(xs_end[inside] - xs[inside]))
    m = max(1, int(math.ceil(travel / step - 1e-9))) if math.isfinite(step) else 1
    frac = np.arange(1, m + 1) / m
    pts = (xs[inside, None] + (xs_end - xs)[inside, None] * frac[None, :]).reshape(-1)
    Q, L, own = scenario.ik.solve_flat(pts)
    rev = np.asarray(robot.revolute, dtype=bool)
    lo, hi, vmax, amax = robot.q_lower, robot.q_upper, robot.v_max, robot.a_max
    # per (point, label) the first solution's row of Q; per catch and step the row its path takes
    first: dict = {}
    for r, key in enumerate(zip(own.tolist(), L.tolist())):
        first.setdefault(key, r)
    rows_in = inside.tolist()
    lab_in = [int(labels[i]) for i in rows_in]
    idx = np.array([[first.get((r * m + k, lab), -1) for k in range(m)] for r, lab in enumerate(lab_in)],
                   dtype=int).reshape(len(rows_in), m)
    alive = np.all(idx >= 0, axis=1)
    P = np.empty((len(rows_in), m + 1, robot.nq))
    P[:, 0] = np.asarray(T, dtype=float)[inside]
    for k in range(m):
        raw = Q[np.maximum(idx[:, k], 0)] if len(Q) else np.zeros((len(rows_in), robot.nq))
        P[:, k + 1] = np.where(rev, raw + TWO_PI * np.round((P[:, k] - raw) / TWO_PI), raw)
    with np.errstate(invalid="ignore"):
        steps = np.max(np.abs(np.diff(P, axis=1)), axis=2)  # (rows, m)
        alive &= np.all(steps <= 0.5 * math.pi, axis=1)
        alive &= np.all((P[:, 1:] >= lo - 1e-9) & (P[:, 1:] <= hi + 1e-9), axis=(1, 2))
    keep = np.nonzero(alive)[0]
    if not len(keep):
        return out, int(len(pts))
    first_k = 0 if check_start else 1
    paths = P[keep, first_k:]
    QD, QDD = tracking_states(robot, conv, paths.reshape(-1, robot.nq))
    with np.errstate(invalid="ignore"):
        ok = (np.all(np.abs(QD) <= vmax, axis=1) & np.all(np.abs(QDD) <= amax, axis=1)).reshape(len(keep), -1)
    QD = QD.reshape(len(keep), -1, robot.nq)
    for j, (r, good) in enumerate(zip(keep.tolist(), ok.all(axis=1).tolist())):
        if good:
            out[rows_in[r]] = (P[r, -1].copy(), QD[j, -1].copy())
    return out, int(len(pts))


class HoldCurves:
    """The located hold limits of one object class (a scenario's grasp line): per IK label a
    :class:`~intercept.models.hold_limits.CurveLimits` on nodes at most :data:`HOLD_GRID_STEP`
    apart (given a pick model's uniform ``grid`` ``(s, Q, L, own)``, every k-th of its nodes and
    their solutions; built when a catch on that curve is first asked about), which certify a velocity-matched
    catch's hold exactly as ``plan()`` does (every point of ``[s, s + v hold]`` within the joint
    position limits, ``|qd| <= v_max``, ``|qdd| <= a_max``, the branch followed, inside the
    tracking window; not under jerk limits: the jerk between samples needs the walk). The hold's
    end state of a certified catch is its curve's IK at ``s + v hold`` (the catch target's 2*pi
    representative continued) moving with the belt (``J^+ v``)."""

    def __init__(self, scenario, step: float = HOLD_GRID_STEP, grid=None):
        from .hold_limits import CurveLimits

        self._make = CurveLimits
        self.robot, self.conveyor = robot, conv = scenario.robot, scenario.conveyor
        self.ik = scenario.ik
        self.backend = scenario.arrival_model.backend
        self.travel = conv.speed * float(scenario.grasp_hold)
        self.evaluations = 0
        self._grid = None
        if grid is not None:  # a uniform grid's IK (s, Q, L, own): every k-th node, at most step apart
            gs, Q, L, own = grid
            n_g = len(gs)
            h_g = float(gs[1] - gs[0])
            k = max([d for d in range(1, n_g) if (n_g - 1) % d == 0 and d * h_g <= step + 1e-12] or [1])
            self._grid = (float(gs[0]), h_g, n_g, Q, L, own)
            self._grid_rows = None
            sel = own % k == 0
            Q, L, own = Q[sel], L[sel], own[sel] // k
            self.s = np.asarray(gs[::k], dtype=float)
        else:
            n = max(3, int(math.ceil((conv.s_max - conv.s_min) / step - 1e-9)) + 1)
            self.s = np.linspace(conv.s_min, conv.s_max, n)
            Q, L, own = self.ik.solve_flat(self.s)
            self.evaluations = n
        self._h = float(self.s[1] - self.s[0])
        self._nodes_ik = (Q, L, own)  # the curves' raw solutions, taken per label when first needed
        self._curves: dict = {}
        self._rev = np.asarray(robot.revolute, dtype=bool)

    def _sources(self, x_end: np.ndarray, labels: np.ndarray):
        """Per end point ``x_end[i]`` the IK solution of ``labels[i]`` there: ``(Q, src)``, ``src[i]``
        its row of ``Q`` (-1: none). From the pick model's grid where the points are its nodes
        (a table per node and label), else one vectorised IK call."""
        labels = np.asarray(labels, dtype=np.int64)
        if self._grid is not None:
            s0, h, n, Q, L, own = self._grid
            f = (x_end - s0) / h
            idx = np.rint(f)
            if (len(Q) and np.all(np.abs(f - idx) <= 1e-9 * max(1.0, n)) and idx.min() >= 0
                    and idx.max() <= n - 1):
                if self._grid_rows is None:  # (node, label) -> the first solution's row
                    lab0 = int(L.min())
                    table = np.full((n, int(L.max()) - lab0 + 1), -1, dtype=np.int64)
                    r = np.arange(len(L))[::-1]
                    table[own[r], L[r] - lab0] = r
                    self._grid_rows = (table, lab0)
                table, lab0 = self._grid_rows
                col = labels - lab0
                inside = (col >= 0) & (col < table.shape[1])
                src = np.full(len(labels), -1, dtype=np.int64)
                src[inside] = table[idx.astype(np.int64)[inside], col[inside]]
                return Q, src
        ends, at = np.unique(x_end, return_inverse=True)
        self.evaluations += len(ends)
        Q, L, own = self.ik.solve_flat(ends)
        src = np.full(len(labels), -1, dtype=np.int64)
        if not len(Q):
            return Q, src
        lab_min = int(min(L.min(), labels.min()))
        span = int(max(L.max(), labels.max())) - lab_min + 1
        keys = own.astype(np.int64) * span + (L - lab_min)
        order = np.argsort(keys, kind="stable")  # the first solution of each (point, label)
        sk = keys[order]
        want = np.asarray(at).reshape(-1).astype(np.int64) * span + (labels - lab_min)
        pos = np.minimum(np.searchsorted(sk, want), len(sk) - 1)
        hit = sk[pos] == want
        src[hit] = order[pos[hit]]
        return Q, src

    def curve(self, label: int):
        """The :class:`~intercept.models.hold_limits.CurveLimits` of ``label`` (None: no solution
        on any node)."""
        label = int(label)
        if label not in self._curves:
            Q, L, own = self._nodes_ik
            sel = np.nonzero(L == label)[0]
            cl = None
            if len(sel):
                nodes, first = np.unique(own[sel], return_index=True)
                raw = np.full((len(self.s), self.robot.nq), np.nan)
                raw[nodes] = Q[sel[first]]
                cl = self._make(self.robot, self.conveyor, self.backend, label, self.s, raw)
            self._curves[label] = cl
        return self._curves[label]

    def _near(self, xs) -> np.ndarray:
        return np.clip(np.rint((np.asarray(xs, dtype=float) - self.s[0]) / self._h), 0, len(self.s) - 1).astype(int)

    def certified_rows(self, xs, T, labels) -> np.ndarray:
        """Per catch (belt point ``xs[i]`` [m], joint target ``T[i]``, IK label ``labels[i]``):
        is its whole hold certified? (bool array)"""
        xs, T, labels = np.asarray(xs, dtype=float), np.asarray(T, dtype=float), np.asarray(labels)
        ok = np.zeros(len(xs), dtype=bool)
        s_max = self.conveyor.s_max
        inside = xs + self.travel <= s_max + 1e-12
        for lab in np.unique(labels[inside]).tolist():
            rows = np.nonzero(inside & (labels == lab))[0]
            cl = self.curve(lab)
            if cl is None:
                continue
            lists = cl.allowed_at_nodes(self._near(xs[rows]), T[rows], self.travel, s_max)
            groups: dict = {}
            for r, spans in zip(rows.tolist(), lists):
                if spans:
                    groups.setdefault(id(spans), (spans, []))[1].append(r)
            for spans, rs in groups.values():
                rs = np.asarray(rs)
                u, w = np.array([a for a, _ in spans]), np.array([b for _, b in spans])
                x = xs[rs, None]  # within 1e-12 m as hold_path (the spans keep 1e-9 m off a limit)
                ok[rs] = np.any((x >= u - 1e-12) & (x <= w + 1e-12), axis=1)
        return ok

    def certified(self, x: float, q, label: int) -> bool:
        """:meth:`certified_rows` of one catch."""
        x = float(x)
        if x + self.travel > self.conveyor.s_max + 1e-12:
            return False
        cl = self.curve(label)
        if cl is None:
            return False
        spans = cl.allowed_for(x, np.asarray(q, dtype=float), self.travel, self.conveyor.s_max)
        return any(u - 1e-12 <= x <= w + 1e-12 for u, w in spans)

    def _nodes(self, cl, x, x_end):
        """Unwrapped nodes of ``cl`` at the start and end of holds (on the holds' own stretch)."""
        ne, nx = self._near(x_end), self._near(x)
        ne = np.where(cl.ok[ne], ne, np.maximum(ne - 1, 0))
        nx = np.where(cl.ok[nx], nx, np.minimum(nx + 1, len(self.s) - 1))
        return nx, ne

    def _continued(self, raw, ref):
        """``raw`` as the 2*pi representatives nearest ``ref`` (revolute joints)."""
        return np.where(self._rev, raw + TWO_PI * np.round((ref - raw) / TWO_PI), raw)

    def end_states(self, xs, T, labels, rows) -> tuple[np.ndarray, np.ndarray]:
        """The holds' end states ``(QH, QDH)`` (len(xs), nq) of the catches ``rows`` (certified):
        one vectorised IK call at their end points (none where they are nodes of the pick
        model's grid), one batched Jacobian solve per distinct end point and label; NaN rows
        where not found (singular). The end configuration is the catch target continued along
        the unwrapped curve: ``T + q(x_end) - q(x)`` rounded to the IK solution's 2*pi
        representative (a certified hold has no jump)."""
        xs, T, labels = np.asarray(xs, dtype=float), np.asarray(T, dtype=float), np.asarray(labels)
        nq = self.robot.nq
        QH, QDH = np.full((len(xs), nq), np.nan), np.full((len(xs), nq), np.nan)
        rows = np.asarray(rows, dtype=int)
        if not len(rows):
            return QH, QDH
        Q, src = self._sources(xs[rows] + self.travel, labels[rows])
        found = src >= 0
        rows, src = rows[found], src[found]
        if not len(rows):
            return QH, QDH
        uniq, inv = np.unique(src, return_inverse=True)
        qd_u, ok_u = _velocities(self.robot, self.conveyor, Q[uniq])
        raw = Q[src]
        ref = np.empty_like(raw)
        lab_r = labels[rows]
        for lab in np.unique(lab_r).tolist():
            sel = lab_r == lab
            cl = self.curve(lab)
            r = rows[sel]
            nx, ne = self._nodes(cl, xs[r], xs[r] + self.travel)
            ref[sel] = T[r] + cl.q[ne] - cl.q[nx]
        q_end = self._continued(raw, ref)
        inv = np.asarray(inv).reshape(-1)
        good = ok_u[inv] & np.all(np.isfinite(q_end), axis=1)
        QH[rows[good]] = q_end[good]
        QDH[rows[good]] = qd_u[inv][good]
        return QH, QDH

    def end_state(self, x: float, q, label: int):
        """:meth:`end_states` of one certified catch: ``(q, qd)``, or None."""
        from .hold import target_velocity

        x = float(x)
        x_end = x + self.travel
        self.evaluations += 1
        raw = next((np.asarray(qs, dtype=float) for qs, lab in self.backend.solve_list(x_end) if lab == label), None)
        cl = self.curve(label)
        if raw is None or cl is None:
            return None
        nx, ne = self._nodes(cl, np.array([x]), np.array([x_end]))
        q_end = self._continued(raw, np.asarray(q, dtype=float) + cl.q[ne[0]] - cl.q[nx[0]])
        qd = target_velocity(self.robot, self.conveyor, raw)
        if qd is None or not np.all(np.isfinite(q_end)):
            return None
        return q_end, qd


def _velocities(robot, conveyor, Q):
    from .hold import target_velocities

    return target_velocities(robot, conveyor, Q)
