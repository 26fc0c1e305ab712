"""Closed-form time-optimal motion of a double integrator to a target *state*, vectorised.

Each joint moves from ``(0, v0)`` to ``(d, vf)`` (displacement [rad], velocities [rad/s]) under
``|v| <= V`` and ``|a| <= A`` (jerk unlimited: the trapezoid law's counterpart when the target
velocity is not zero, and Ruckig's second-order profiles). For a duration ``T`` the positions a
joint can reach with ``v(T) = vf`` form an interval ``[Pmin(T), Pmax(T)]`` (the dynamics are
linear and the limits convex). ``Pmax`` is the profile that accelerates at ``+A`` to a peak
``vp = min((A T + v0 + vf) / 2, V)``, cruises, and decelerates at ``-A`` to ``vf``:

    Pmax(T) = vp T - ((vp - v0)^2 + (vp - vf)^2) / (2 A),     T >= T0 = |vf - v0| / A,

convex and C1 in ``T`` (slope ``vp``); ``Pmin(T) = -Pmax(T)`` of the mirrored velocities is
concave. So the durations a joint can take are ``[t_min, inf)`` less at most one open interval
``(b1, b2)``: where the joint must reverse (both velocities pointing away from the target),
short durations reach the target on the way, longer ones overshoot it, and only from ``b2`` on
is there time to turn round and come back (Ruckig's *blocked interval*). The synchronised
duration is the smallest ``T >= max_j t_min_j`` in no joint's blocked interval.

For a given ``T`` each joint follows Ruckig's own choice of profile (its second-order step 2:
``+-A`` to a plateau ``vp``, cruise, ``+-A`` to ``vf``; or, tried first in one case, one
acceleration phase below the limit followed by a cruise at ``vf``), so the position range
(:func:`profile_range`: where a joint overshoots on the way) is the one of the trajectory Ruckig
executes. Everything here is NumPy on arrays of any shape (joints on the last axis where it
matters): one call for every candidate target of a table row or a search point.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["state_time_bounds", "synchronised_state_duration", "state_profiles", "profile_range",
           "state_durations", "state_duration_1",
           "state_margin_1", "range_slack_1", "state_duration_slope_1"]


def _pmax_root(L, u0, uf, V, A):
    """The root ``T`` of ``Pmax(T; u0, uf) = L`` on the rising side of the convex ``Pmax``
    (``L`` at least the minimum of ``Pmax``): the no-cruise root ``(2h - u0 - uf) / A``,
    ``h = sqrt((2 A L + u0^2 + uf^2) / 2)``, or, where ``h > V``, the cruise root."""
    h = np.sqrt(np.maximum(A * L + 0.5 * (u0 * u0 + uf * uf), 0.0))
    t_quad = (2.0 * h - u0 - uf) / A
    ts = (2.0 * V - u0 - uf) / A  # the peak reaches V
    p_s = (2.0 * V * V - u0 * u0 - uf * uf) / (2.0 * A)
    t_lin = ts + (L - p_s) / V
    return np.where(h <= V, t_quad, t_lin)


def state_time_bounds(d, v0, vf, V, A):
    """Each joint's own durations to the target state: ``(t_min, b1, b2)`` [s], the minimum
    time and the blocked interval ``(b1, b2)`` (NaN where there is none). Arguments broadcast:
    displacement ``d`` [rad], start and target velocities [rad/s] (``|v0|, |vf| <= V``),
    limits ``V`` [rad/s] and ``A`` [rad/s^2] > 0."""
    d, v0, vf = np.asarray(d, float), np.asarray(v0, float), np.asarray(vf, float)
    t0 = np.abs(vf - v0) / A
    p0 = 0.5 * (v0 + vf) * t0  # where the one-phase profile ends: Pmin(T0) = Pmax(T0)
    sgn = np.where(d >= p0, 1.0, -1.0)  # mirrored so that the target is on the Pmax side
    u0, uf, L = sgn * v0, sgn * vf, sgn * d
    t_min = np.maximum(_pmax_root(L, u0, uf, V, A), t0)
    # blocked: Pmin(T) > d for T in (b1, b2), i.e. Pmax(T; -u0, -uf) < -L: only where both
    # mirrored velocities point away (the dip of Pmax) and the target lies above the dip's floor
    w0, wf, L2 = -u0, -uf, -L
    floor = -(w0 * w0 + wf * wf) / (2.0 * A)
    blocked = (np.maximum(w0, wf) < 0.0) & (L2 > floor) & (d != p0)
    h = np.sqrt(np.maximum(A * L2 + 0.5 * (w0 * w0 + wf * wf), 0.0))
    b1 = np.where(blocked, (-2.0 * h - w0 - wf) / A, np.nan)
    b2 = np.where(blocked, _pmax_root(L2, w0, wf, V, A), np.nan)
    return t_min, b1, b2


def synchronised_state_duration(t_min, b1, b2):
    """The earliest duration [s] every joint can take (joints on the last axis): from the
    slowest joint's ``t_min``, moved past any joint's blocked interval ``(b1, b2)``."""
    T = np.max(t_min, axis=-1)
    with np.errstate(invalid="ignore"):
        for _ in range(t_min.shape[-1] + 1):
            inside = (b1 < T[..., None]) & (T[..., None] < b2)
            if not inside.any():
                break
            T = np.maximum(T, np.max(np.where(inside, b2, -np.inf), axis=-1))
    return T


def state_profiles(T, d, v0, vf, V, A):
    """Ruckig's second-order profile of duration ``T`` [s] per joint (a feasible duration):
    ``(a1, t1, t2, a3, t3)``: acceleration ``a1`` [rad/s^2] for ``t1`` [s], a cruise for ``t2``,
    acceleration ``a3`` for ``t3``. Ruckig (step 2) tries, for ``d > 0``, the plateau profiles
    whose first phase accelerates up, then one phase below the acceleration limit to ``vf``
    followed by a cruise at ``vf`` ("none"), then the plateau profiles whose first phase
    decelerates; for ``d <= 0`` the latter first (where "none" cannot match). The plateau ``vp``
    making the profile cover ``d`` is unique (``d`` grows with ``vp``)."""
    T, d = np.asarray(T, float), np.asarray(d, float)
    v0, vf = np.asarray(v0, float), np.asarray(vf, float)
    t0 = np.abs(vf - v0) / A
    lo_v, hi_v = np.minimum(v0, vf), np.maximum(v0, vf)
    p0 = 0.5 * (v0 + vf) * t0
    spare = np.maximum(T - t0, 0.0)
    d_hi, d_lo = hi_v * spare + p0, lo_v * spare + p0  # d at a plateau of max(v0, vf), min(v0, vf)
    with np.errstate(invalid="ignore", divide="ignore"):
        b = A * T + v0 + vf
        up = 0.5 * (b - np.sqrt(np.maximum(b * b - 4.0 * (A * d + 0.5 * (v0 * v0 + vf * vf)), 0.0)))
        c = A * T - v0 - vf
        down = -0.5 * (c - np.sqrt(np.maximum(c * c - 4.0 * (-A * d + 0.5 * (v0 * v0 + vf * vf)), 0.0)))
        mid = np.where(spare > 0.0, (d - p0) / spare, 0.5 * (v0 + vf))
    vp = np.where(d >= d_hi, up, np.where(d <= d_lo, down, np.clip(mid, lo_v, hi_v)))
    vp = np.clip(vp, -V, V)
    a1 = np.where(vp >= v0, A, -A)
    a3 = np.where(vf >= vp, A, -A)
    t1, t3 = np.abs(vp - v0) / A, np.abs(vf - vp) / A
    t2 = np.maximum(T - t1 - t3, 0.0)
    # Ruckig's "none" profile (one phase at |af| <= A, then a cruise at vf), tried before the
    # plateaus that start downwards when d > 0
    vd = vf - v0
    with np.errstate(invalid="ignore", divide="ignore"):
        h1 = 2.0 * (vf * T - d)
        n_t1 = h1 / vd
        af = vd * vd / h1
    none = (d > 0.0) & (vp < v0) & (vd != 0.0) & (n_t1 >= 0.0) & (T - n_t1 >= 0.0) \
        & (np.abs(af) < A + 1e-12)
    a1 = np.where(none, af, a1)
    t1 = np.where(none, n_t1, t1)
    t2 = np.where(none, T - n_t1, t2)
    t3 = np.where(none, 0.0, t3)
    return a1, t1, t2, a3, t3


def profile_range(v0, a1, t1, t2, a3, t3):
    """The lowest and highest displacement [rad] from the start along the profiles of
    :func:`state_profiles` (their ends, and where the velocity crosses zero inside an
    acceleration phase)."""
    v0 = np.asarray(v0, float)
    v1 = v0 + a1 * t1
    p1 = (v0 + 0.5 * a1 * t1) * t1
    p2 = p1 + v1 * t2
    p3 = p2 + (v1 + 0.5 * a3 * t3) * t3
    with np.errstate(invalid="ignore", divide="ignore"):
        s1 = -v0 / a1
        s3 = -v1 / a3
    e1 = np.where((s1 > 0.0) & (s1 < t1), -v0 * v0 / (2.0 * a1), 0.0)
    e3 = np.where((s3 > 0.0) & (s3 < t3), p2 - v1 * v1 / (2.0 * a3), p2)
    lo = np.minimum.reduce([np.zeros_like(p1), p1, p2, p3, e1, e3])
    hi = np.maximum.reduce([np.zeros_like(p1), p1, p2, p3, e1, e3])
    return lo, hi


def state_durations(q_from, Q_to, V_to, v_from, v_max, a_max, lower=None, upper=None, tol: float = 1e-9):
    """Synchronised minimum durations [s] from ``(q_from, v_from)`` to each target state
    ``(Q_to[i], V_to[i])`` (rows; joints on the last axis), and with ``lower``/``upper`` given,
    ``inf`` where that motion takes a joint outside ``[lower, upper]`` (beyond ``tol``) on the
    way. Unchecked: velocities within the limits, finite entries (the callers check)."""
    Q_to = np.asarray(Q_to, float)
    q_from = np.asarray(q_from, float)
    v0 = np.zeros_like(q_from) if v_from is None else np.asarray(v_from, float)
    d = Q_to - q_from
    t_min, b1, b2 = state_time_bounds(d, v0, V_to, v_max, a_max)
    T = synchronised_state_duration(t_min, b1, b2)
    if lower is None:
        return T
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    # p(t) <= v_max t and d - p(t) >= -v_max (T - t): every profile stays within (d -+ v_max T) / 2
    # of the start, so only targets with a joint that near its limits need the profiles
    half = 0.5 * np.asarray(v_max, float) * T[..., None]
    mid = q_from + 0.5 * d
    with np.errstate(invalid="ignore"):
        near = (mid - half < lower) | (mid + half > upper)  # per target and joint
    if not near.any():
        return T
    T = np.array(T, dtype=float, copy=True)

    def at(x):  # x broadcast to the targets' shape, at the (target, joint) pairs near a limit
        return np.broadcast_to(np.asarray(x, float), d.shape)[near]

    rows = np.nonzero(near.reshape(-1, d.shape[-1]))[0]
    qn, v0n = at(q_from), at(v0)
    prof = state_profiles(T.reshape(-1)[rows], d[near], v0n, at(V_to), at(v_max), at(a_max))
    lo, hi = profile_range(v0n, *prof)
    out = ((qn + lo) < at(lower) - tol) | ((qn + hi) > at(upper) + tol)
    if out.any():
        T.reshape(-1)[np.unique(rows[out])] = np.inf
    return T


# ---------------------------------------------------------------------------------------------
# The same in plain Python for one target (the scalar hot path: NumPy's per-call overhead on
# arrays of six entries costs more than the arithmetic). Tested equal to the arrays' version.
# ---------------------------------------------------------------------------------------------


def _pmax_root_1(L: float, u0: float, uf: float, V: float, A: float) -> float:
    h = math.sqrt(max(A * L + 0.5 * (u0 * u0 + uf * uf), 0.0))
    if h <= V:
        return (2.0 * h - u0 - uf) / A
    return (2.0 * V - u0 - uf) / A + (L - (2.0 * V * V - u0 * u0 - uf * uf) / (2.0 * A)) / V


def _bounds_1(d: float, v0: float, vf: float, V: float, A: float) -> tuple[float, float | None, float | None]:
    t0 = abs(vf - v0) / A
    p0 = 0.5 * (v0 + vf) * t0
    sgn = 1.0 if d >= p0 else -1.0
    u0, uf, L = sgn * v0, sgn * vf, sgn * d
    t_min = max(_pmax_root_1(L, u0, uf, V, A), t0)
    w0, wf, L2 = -u0, -uf, -L
    if max(w0, wf) < 0.0 and L2 > -(w0 * w0 + wf * wf) / (2.0 * A) and d != p0:
        h = math.sqrt(max(A * L2 + 0.5 * (w0 * w0 + wf * wf), 0.0))
        return t_min, (-2.0 * h - w0 - wf) / A, _pmax_root_1(L2, w0, wf, V, A)
    return t_min, None, None


def _range_1(T: float, d: float, v0: float, vf: float, V: float, A: float) -> tuple[float, float]:
    """:func:`state_profiles` and :func:`profile_range` of one joint."""
    t0 = abs(vf - v0) / A
    lo_v, hi_v = min(v0, vf), max(v0, vf)
    p0 = 0.5 * (v0 + vf) * t0
    spare = max(T - t0, 0.0)
    if d >= hi_v * spare + p0:
        b = A * T + v0 + vf
        vp = 0.5 * (b - math.sqrt(max(b * b - 4.0 * (A * d + 0.5 * (v0 * v0 + vf * vf)), 0.0)))
    elif d <= lo_v * spare + p0:
        c = A * T - v0 - vf
        vp = -0.5 * (c - math.sqrt(max(c * c - 4.0 * (-A * d + 0.5 * (v0 * v0 + vf * vf)), 0.0)))
    else:
        vp = min(max((d - p0) / spare if spare > 0.0 else 0.5 * (v0 + vf), lo_v), hi_v)
    vp = min(max(vp, -V), V)
    a1 = A if vp >= v0 else -A
    a3 = A if vf >= vp else -A
    t1, t3 = abs(vp - v0) / A, abs(vf - vp) / A
    t2 = max(T - t1 - t3, 0.0)
    vd = vf - v0
    if d > 0.0 and vp < v0 and vd != 0.0:
        h1 = 2.0 * (vf * T - d)
        if h1 != 0.0:
            n_t1 = h1 / vd
            af = vd * vd / h1
            if n_t1 >= 0.0 and T - n_t1 >= 0.0 and abs(af) < A + 1e-12:
                a1, t1, t2, t3 = af, n_t1, T - n_t1, 0.0
    v1 = v0 + a1 * t1
    p1 = (v0 + 0.5 * a1 * t1) * t1
    p2 = p1 + v1 * t2
    p3 = p2 + (v1 + 0.5 * a3 * t3) * t3
    lo, hi = min(0.0, p1, p2, p3), max(0.0, p1, p2, p3)
    if a1 != 0.0 and 0.0 < -v0 / a1 < t1:
        e = -v0 * v0 / (2.0 * a1)
        lo, hi = min(lo, e), max(hi, e)
    if a3 != 0.0 and 0.0 < -v1 / a3 < t3:
        e = p2 - v1 * v1 / (2.0 * a3)
        lo, hi = min(lo, e), max(hi, e)
    return lo, hi


def synchronised_1(bounds: list) -> float:
    """The synchronised duration from the joints' ``(t_min, blocked start, blocked end)``
    (:func:`_bounds_1`): the largest t_min, moved past every blocked interval it falls in."""
    T = max(b[0] for b in bounds)
    for _ in range(len(bounds) + 1):
        moved = T
        for _, b1, b2 in bounds:
            if b1 is not None and b1 < T < b2 and b2 > moved:
                moved = b2
        if moved == T:
            break
        T = moved
    return T


def state_duration_1(q_from: list, q_to: list, v_from: list, v_to: list, v_max: list, a_max: list,
                     lower: list | None = None, upper: list | None = None, tol: float = 1e-9) -> float:
    """:func:`state_durations` for one target, on plain lists (the same arithmetic)."""
    return state_duration_bounds_1(q_from, q_to, v_from, v_to, v_max, a_max, lower, upper, tol)[0]


def state_duration_bounds_1(q_from: list, q_to: list, v_from: list, v_to: list, v_max: list, a_max: list,
                            lower: list | None = None, upper: list | None = None,
                            tol: float = 1e-9, shared: list | None = None) -> tuple[float, float, list]:
    """``(T, fastest, bounds)``: :func:`state_duration_1` (inf where the range check fails), the
    synchronised duration without the range check, and the joints' :func:`_bounds_1` (what a
    later judge of a stretched motion to the same state reuses). ``shared``: the bounds of a
    target state equal to this one but for joint 0 (the other base direction of one IK
    solution): only joint 0's are computed."""
    n = len(q_from)
    ds = [q_to[j] - q_from[j] for j in range(n)]
    if shared is not None:
        bounds = [_bounds_1(ds[0], v_from[0], v_to[0], v_max[0], a_max[0])] + shared[1:]
    else:
        bounds = [_bounds_1(ds[j], v_from[j], v_to[j], v_max[j], a_max[j]) for j in range(n)]
    fastest = T = synchronised_1(bounds)
    if lower is not None:
        for j in range(n):
            # p(t) <= v_max t and d - p(t) >= -v_max (T - t): every profile stays within
            # (d -+ v_max T) / 2 of the start, so joints this far inside their limits are clear
            half = 0.5 * v_max[j] * T
            mid = q_from[j] + 0.5 * ds[j]
            if mid - half >= lower[j] and mid + half <= upper[j]:
                continue
            lo, hi = _range_1(T, ds[j], v_from[j], v_to[j], v_max[j], a_max[j])
            if q_from[j] + lo < lower[j] - tol or q_from[j] + hi > upper[j] + tol:
                return math.inf, fastest, bounds
    return T, fastest, bounds


def range_slack_1(T: float, q_from: list, ds: list, v_from: list, v_to: list, v_max: list, a_max: list,
                  lower: list, upper: list) -> float:
    """How far [rad] the profiles of duration ``T`` to the displacements ``ds`` stay inside
    ``[lower, upper]`` (negative: how far the worst joint goes outside), continuous in the
    target where Ruckig's profile choice does not switch."""
    worst = math.inf
    for j in range(len(q_from)):
        half = 0.5 * v_max[j] * T  # no profile goes further from the middle (see state_duration_1)
        mid = q_from[j] + 0.5 * ds[j]
        if mid - half - lower[j] >= worst and upper[j] - mid - half >= worst:
            continue  # cannot be the worst joint
        lo, hi = _range_1(T, ds[j], v_from[j], v_to[j], v_max[j], a_max[j])
        worst = min(worst, q_from[j] + lo - lower[j], upper[j] - q_from[j] - hi)
    return worst


def state_margin_1(q_from: list, q_to: list, v_from: list, v_to: list, v_max: list, a_max: list,
                   lower: list, upper: list) -> tuple[float, float]:
    """``(T, slack)``: :func:`state_duration_1` without the range check, and
    :func:`range_slack_1` at that duration (the margin a located edge is the zero of)."""
    T = state_duration_1(q_from, q_to, v_from, v_to, v_max, a_max)
    ds = [q_to[j] - q_from[j] for j in range(len(q_from))]
    return T, range_slack_1(T, q_from, ds, v_from, v_to, v_max, a_max, lower, upper)


def _root_slope_1(L: float, u0: float, uf: float, V: float, A: float, dL: float, duf: float) -> float:
    """d/ds of :func:`_pmax_root_1` for ``L`` and ``uf`` changing at ``dL``, ``duf`` per unit."""
    h = math.sqrt(max(A * L + 0.5 * (u0 * u0 + uf * uf), 0.0))
    if h <= V:
        if h == 0.0:
            return math.inf
        return (2.0 * (A * dL + uf * duf) / (2.0 * h) - duf) / A
    return -duf / A + (dL + uf * duf / A) / V


def state_duration_slope_1(q_from: list, q_to: list, v_from: list, v_to: list, v_max: list, a_max: list,
                           dq_to: list, dv_to: list, T: float | None = None) -> tuple[float, float]:
    """``(T, dT)``: :func:`state_duration_1` (no range check) and its derivative when the target
    moves along a path, ``q_to`` at rate ``dq_to`` and ``v_to`` at rate ``dv_to`` (per unit of
    the path's parameter, e.g. [rad/m] and [rad/s/m] along the belt): the derivative of the
    duration that decides (the slowest joint's minimum time, or the end of a blocked interval
    the synchronisation moved to). ``dT`` is a one-sided value where two joints tie. ``T``: the
    duration if the caller has it."""
    n = len(q_from)
    if T is None:
        T = state_duration_1(q_from, q_to, v_from, v_to, v_max, a_max)
    best, slope = math.inf, 0.0
    for j in range(n):
        d, v0, vf, V, A = q_to[j] - q_from[j], v_from[j], v_to[j], v_max[j], a_max[j]
        t0 = abs(vf - v0) / A
        p0 = 0.5 * (v0 + vf) * t0
        sgn = 1.0 if d >= p0 else -1.0
        u0, uf, L, dL, duf = sgn * v0, sgn * vf, sgn * d, sgn * dq_to[j], sgn * dv_to[j]
        root = _pmax_root_1(L, u0, uf, V, A)
        options = [(root, lambda: _root_slope_1(L, u0, uf, V, A, dL, duf))] if root >= t0 else \
            [(t0, lambda: math.copysign(1.0, vf - v0) * dv_to[j] / A if vf != v0 else 0.0)]
        w0, wf, L2 = -u0, -uf, -L
        if max(w0, wf) < 0.0 and L2 > -(w0 * w0 + wf * wf) / (2.0 * A) and d != p0:
            options.append((_pmax_root_1(L2, w0, wf, V, A), lambda: _root_slope_1(L2, w0, wf, V, A, -dL, -duf)))
        for t, slope_of in options:
            if abs(t - T) < best:
                best, slope = abs(t - T), slope_of()
    return T, slope
