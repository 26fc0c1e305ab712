"""The hold of a velocity-matched catch along an IK configuration, for a pick-and-place cell.

:mod:`.hold` walks the tracking path by a predictor-corrector from the catch; where the arm has
a closed-form IK the same path is the catch configuration's own IK solution at each belt point
(the tool on the moving grasp pose, the 2*pi representative continued from the catch), exact to
~1e-15, in one vectorised IK call: :func:`hold_path` samples and checks it that way (the walk of
:func:`~intercept.models.hold.follow_belt` where the IK is numeric), :func:`hold_end_states`
screens many catches of a pick model's grid at a coarser spacing (under jerk limits);
:class:`~intercept.models.hold_curves.HoldCurves` certifies them exactly with the located hold
limits of their IK curves (what ``plan()`` certifies its catches with) and gives their holds' end
states.
"""

from __future__ import annotations

import math

import numpy as np

from .arrival_table import TWO_PI
from .hold import belt_twist, hold_samples
from .kinematics import tool_accelerations, tool_jacobians

__all__ = ["tracking_state", "tracking_states", "hold_path", "hold_end_states", "HOLD_SCREEN_STEP"]

#: Belt travel [m] between the samples at which a hold is screened on a pick model's grid (jerk limits).
HOLD_SCREEN_STEP = 0.02


def tracking_states(robot, conveyor, Q, twist=None):
    """``(QD, QDD)`` [rad/s, rad/s^2] moving the tool with the belt at each row of ``Q``:
    ``qd = J^+ v``, ``qdd = -J^+ dJ/dt qd`` (as :func:`~intercept.models.hold.target_state`),
    NaN rows where ``J`` is singular. Batched linear solves, Jacobians and accelerations
    (:mod:`.kinematics`)."""
    Q = np.asarray(Q, dtype=float).reshape(-1, robot.nq)
    rhs = belt_twist(conveyor) if twist is None else twist
    J = tool_jacobians(robot, Q)
    QD = _solve_rows(J, np.broadcast_to(rhs, (len(Q), 6)))
    A = np.full((len(Q), 6), np.nan)
    fine = np.all(np.isfinite(QD), axis=1)
    if fine.any():
        A[fine] = tool_accelerations(robot, Q[fine], QD[fine])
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
