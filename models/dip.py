"""An upper bound of ``t_o - t_r`` between known points of one curve: can a sub-grid dip exist?

Between two table nodes where the robot is late (``g = t_o - t_r < 0``) the curve may still dip
below ``t_o`` (an admissible stretch narrower than the node spacing, at t_r's valley or where
the slowest joint changes). Without a model of t_r, only a search down to a small width can rule
that out (a golden-section search: ~25 evaluations per cell). But t_r has structure: on one
curve it is the timing law applied joint by joint to a joint target ``q(s)`` that is smooth
along the belt (the closed-form IK of a smoothly moving pose), so:

* ``q(s)`` between the points is modelled by cubic Hermite interpolation of the known targets
  and their belt rates ``dq/ds = J(q)^+ [d; 0]`` (one Jacobian per point, no IK). Its error is
  estimated from the points themselves: the Hermite cubic over the outer two points, evaluated
  at the middle one, misses the known target by ``E``; the two half spans' error scales as
  ``h^4`` (1/16 of it), and the bound takes 1/4 of ``E`` per joint (4x that estimate) as its
  margin ``e``.
* each joint's time is bounded from below over ``[q_j(s) - e_j, q_j(s) + e_j]`` by its own
  minimum time: from rest, the closed-form rest-to-rest time (velocity and acceleration limits:
  the trapezoid law exactly; with jerk limits, Ruckig's time-optimal profile, equal to Ruckig's
  own to 1e-15); from a start velocity, the second-order time (a lower bound: jerk limits only
  slow a motion down). The synchronised time is at least the slowest joint's.

So ``g <= c1 s + c2 - t_now - max_j T_j`` between the points, up to the Hermite error estimate;
its maximum (sampled, plus the local variation between samples; intervals that could reach 0
sampled again finely) tells the
search whether a dip can exist and where to look. Used by the search (``dip_bound`` of
:func:`~intercept.search.tabulated.first_crossing_tabulated`) through the planner; not for the
velocity-matched rule (t_r there is a motion to a moving state) or other timing laws (None).
"""

from __future__ import annotations

import math

import numpy as np

from .arrival_table import TWO_PI

__all__ = ["joint_time_lower_bound", "second_order_time", "third_order_rest_time", "dip_upper_bound"]

_COARSE = 129  # model samples over the cell
_FINE = 33  # samples of a coarse interval whose bound reaches 0
_REFINE = 8  # at most this many such intervals are refined (else the coarse bound stands)


def second_order_time(p: np.ndarray, v0: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Minimum time [s] from ``(0, v0)`` to rest at ``p`` with ``|v| <= v``, ``|a| <= a``
    (elementwise; ``v0 >= 0``, ``|v0| <= v``): accelerate, cruise, brake; past the stopping
    point ``v0^2 / 2a``, stop and come back rest to rest."""
    stop = v0 * v0 / (2.0 * a)
    fwd = p >= stop
    with np.errstate(invalid="ignore", divide="ignore"):
        vp = np.sqrt(np.maximum(a * p + 0.5 * v0 * v0, 0.0))
        t_tri = (2.0 * vp - v0) / a
        t_cruise = (v - v0) / a + v / a + (p - (2.0 * v * v - v0 * v0) / (2.0 * a)) / v
        t_fwd = np.where(vp <= v, t_tri, t_cruise)
        back = np.maximum(stop - p, 0.0)
        t_back = v0 / a + np.where(back < v * v / a, 2.0 * np.sqrt(back / a), back / v + v / a)
    return np.where(fwd, t_fwd, t_back)


def third_order_rest_time(d: np.ndarray, v: np.ndarray, a: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Minimum time [s] of a rest-to-rest move over distance ``d >= 0`` with velocity,
    acceleration and jerk limits ``v``, ``a``, ``j`` (elementwise; ``j`` may be inf: the
    second-order time): the symmetric profile rest -> peak velocity ``vp`` -> rest, where the
    acceleration phase takes ``vp / a + a / j`` if ``a`` is reached (``vp >= a^2 / j``), else
    ``2 sqrt(vp / j)``, and covers ``vp`` times that over the acceleration and deceleration
    phases together; cruising at ``v`` covers the rest."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        knee = a * a / j  # velocity gained by one jerk ramp up and down to a
        w = a / j
        vp_a = 0.5 * (-a * w + np.sqrt(a * a * w * w + 4.0 * a * d))  # d = vp (vp / a + a / j)
        vp_j = np.cbrt(0.25 * d * d * j)  # d = 2 vp sqrt(vp / j)
        vp = np.minimum(np.where(vp_a >= knee, vp_a, vp_j), v)
        t_acc = np.where(vp >= knee, vp / a + w, 2.0 * np.sqrt(vp / j))
        t = 2.0 * t_acc + np.maximum(d - vp * t_acc, 0.0) / vp
    return np.where(d > 0.0, t, 0.0)


#: How a joint's travel is read from the model's continuous target (see :func:`joint_time_lower_bound`).
AS_IS, NEAREST, UP, DOWN = 0, 1, 2, 3


def _candidates(d: np.ndarray, modes: np.ndarray) -> list[np.ndarray]:
    """Signed travels the curve's target may take for continuous model travels ``d``: as is
    (prismatic joints), the 2*pi representatives around the nearest one (revolute joints), or
    the base joint's representatives in its turning direction (UP: >= 0, DOWN: <= 0)."""
    near = d - TWO_PI * np.round(d / TWO_PI)
    up = np.mod(d, TWO_PI)
    down = -np.mod(-d, TWO_PI)
    base = np.where(modes == NEAREST, near, np.where(modes == UP, up, np.where(modes == DOWN, down, d)))
    other = np.where(modes == NEAREST, near + TWO_PI, np.where(modes == UP, up + TWO_PI, np.where(modes == DOWN, down - TWO_PI, d)))
    third = np.where(modes == NEAREST, near - TWO_PI, other)
    return [base, other, third]


def joint_time_lower_bound(travel: np.ndarray, margin: np.ndarray, v0, v: np.ndarray, a: np.ndarray,
                           j=None, modes=None) -> np.ndarray:
    """Lower bound [s] of each joint's minimum time to rest at any signed travel in
    ``[travel - margin, travel + margin]`` (``modes``: how the target's 2*pi representative is
    chosen, see :func:`_candidates`; None: as is): from rest, the rest-to-rest time under jerk
    limit ``j`` (None: unlimited, the trapezoid) of the shortest travel; from a start velocity
    ``v0`` the second-order time (jerk only slows a motion down), minimised over the interval
    (it falls towards the stopping point and rises past it) and the representatives."""
    modes = np.zeros(np.shape(travel)[-1], dtype=int) if modes is None else np.asarray(modes)
    if v0 is None or not np.any(v0):
        near = np.abs(travel - TWO_PI * np.round(travel / TWO_PI))
        lo_up = np.mod(travel - margin, TWO_PI)
        up = np.where(lo_up + 2.0 * margin >= TWO_PI, 0.0, lo_up)  # the interval holds a turn: 0
        lo_down = np.mod(-travel - margin, TWO_PI)
        down = np.where(lo_down + 2.0 * margin >= TWO_PI, 0.0, lo_down)
        dist = np.where(modes == NEAREST, np.maximum(near - margin, 0.0),
                        np.where(modes == UP, up, np.where(modes == DOWN, down, np.maximum(np.abs(travel) - margin, 0.0))))
        if j is None:
            return second_order_time(dist, np.zeros_like(dist), v, a)
        return third_order_rest_time(dist, v, a, j)
    v0 = np.asarray(v0, dtype=float)
    sign = np.where(v0 < 0.0, -1.0, 1.0)
    w = np.abs(v0)
    stop = w * w / (2.0 * a)
    best = None
    for p in _candidates(travel, modes):
        p = p * sign
        t = second_order_time(np.clip(stop, p - margin, p + margin), w * np.ones_like(p), v, a)
        best = t if best is None else np.minimum(best, t)
    return best


def _hermite(x: np.ndarray, xa: float, xb: float, qa, qb, da, db) -> np.ndarray:
    """Cubic Hermite interpolation (rows: points ``x``; columns: joints)."""
    h = xb - xa
    t = ((x - xa) / h)[:, None]
    t2, t3 = t * t, t * t * t
    return (2 * t3 - 3 * t2 + 1) * qa + (t3 - 2 * t2 + t) * h * da + (-2 * t3 + 3 * t2) * qb + (t3 - t2) * h * db


def dip_upper_bound(pts, qs, rates, a: float, b: float, c1: float, c2: float, t_now: float, v0, v_max,
                    a_max, j_max=None, modes=None) -> tuple[float, float, float | None] | None:
    """``(x, U, x0)``: an upper bound ``U`` [s] of ``g = c1 x + c2 - t_r(x)`` on ``[a, b]``,
    where the model puts its maximum (``x``), and the model's first crossing of 0 before it
    (``x0``, without the error margin: an estimate of where the dip starts, or None), from three points ``pts`` (increasing, ``[a, b]`` inside
    ``[pts[0], pts[2]]``) of one curve with joint targets ``qs`` (3, n) and belt rates ``rates``
    (3, n) (see the module's docstring; the start configuration is folded into ``qs`` as
    travels: ``qs`` are travels ``q - q0``; ``modes``: per joint how the target's 2*pi
    representative is chosen, see :func:`joint_time_lower_bound`). None where the points do not
    allow a model."""
    p0, p1, p2 = (float(x) for x in pts)
    if not (p0 < p1 < p2) or not (p0 <= a < b <= p2):
        return None
    Q = np.array(qs, dtype=float)
    R = np.asarray(rates, dtype=float)
    if not (np.all(np.isfinite(Q)) and np.all(np.isfinite(R))):
        return None
    if modes is not None:  # one continuous target: the outer points' 2*pi shifts undone
        turn = np.asarray(modes) != AS_IS
        for k in (0, 2):
            Q[k] = np.where(turn, Q[k] - TWO_PI * np.round((Q[k] - Q[1]) / TWO_PI), Q[k])
    whole = _hermite(np.array([p1]), p0, p2, Q[0], Q[2], R[0], R[2])[0]
    h1, h2 = p1 - p0, p2 - p1
    shrink = (2.0 * max(h1, h2) / (h1 + h2)) ** 4 / 16.0  # h^4: the halves' error vs the whole's
    margin = 4.0 * shrink * np.abs(whole - Q[1]) + 1e-12 * (1.0 + np.abs(Q[1]))
    v, acc = np.asarray(v_max, dtype=float), np.asarray(a_max, dtype=float)
    jerk = None if j_max is None or not np.isfinite(j_max).any() else np.asarray(j_max, dtype=float)

    def model(x: np.ndarray, e=margin) -> np.ndarray:
        left = x <= p1
        out = np.empty((x.size, Q.shape[1]))
        if left.any():
            out[left] = _hermite(x[left], p0, p1, Q[0], Q[1], R[0], R[1])
        if (~left).any():
            out[~left] = _hermite(x[~left], p1, p2, Q[1], Q[2], R[1], R[2])
        t = joint_time_lower_bound(out, e, v0, v, acc, jerk, modes).max(axis=1)
        return c1 * x + c2 - t_now - t

    best = _maximise(model, a, b)
    if best is None:
        return None
    x, top = best
    return x, top, _first_zero(lambda z: model(z, 0.0), a, x)


def _first_zero(fun, a: float, b: float) -> float | None:
    """The model's first crossing of 0 on ``[a, b]`` (``fun(b) >= 0`` expected), by two passes
    of sampling and a linear interpolation, or None if it has none there."""
    for _ in range(2):
        xs = np.linspace(a, b, _FINE)
        g = fun(xs)
        up = np.nonzero(g >= 0.0)[0]
        if up.size == 0:
            return None
        k = int(up[0])
        if k == 0:
            return float(xs[0])
        a, b = float(xs[k - 1]), float(xs[k])
    ga, gb = float(fun(np.array([a]))[0]), float(fun(np.array([b]))[0])
    return a + (b - a) * (-ga / (gb - ga)) if gb > ga else b


def _local_bounds(g: np.ndarray) -> np.ndarray:
    """Per interval between samples, a bound of the sampled function on it: the larger end value
    plus the largest change between neighbours around it (a local Lipschitz estimate)."""
    d = np.abs(np.diff(g))
    pad = np.concatenate(([d[0]], d, [d[-1]]))
    var = np.maximum(np.maximum(pad[:-2], pad[1:-1]), pad[2:])
    return np.maximum(g[:-1], g[1:]) + var


def _maximise(model, a: float, b: float) -> tuple[float, float] | None:
    """``(argmax, upper bound)`` of the model on ``[a, b]``: sampled, and the intervals whose
    bound reaches 0 sampled again finely (the best few), so that a bound below 0 rules a dip out
    and one above 0 comes with the point to try."""
    xs = np.linspace(a, b, _COARSE)
    g = model(xs)
    if not np.all(np.isfinite(g)):
        return None
    ub = _local_bounds(g)
    best_x, best_g = float(xs[int(np.argmax(g))]), float(np.max(g))
    hot = np.nonzero(ub >= 0.0)[0]
    if hot.size == 0:
        return best_x, float(np.max(ub))
    if hot.size > _REFINE:
        return best_x, float(np.max(ub))
    top = float(np.max(np.delete(ub, hot))) if hot.size < ub.size else -math.inf
    for i in hot.tolist():
        fine = np.linspace(xs[i], xs[i + 1], _FINE)
        gf = model(fine)
        j = int(np.argmax(gf))
        if gf[j] > best_g:
            best_x, best_g = float(fine[j]), float(gf[j])
        top = max(top, float(np.max(_local_bounds(gf))))
    return best_x, top
