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
  ``h^4`` (1/16 of it); and the quintic through all six values and slopes departs from the two
  cubics by about their error. The margin ``e`` per joint is 8x the first estimate or 2x the
  second, the larger.
* each joint's time is bounded from below over ``[q_j(s) - e_j, q_j(s) + e_j]`` by its own
  minimum time: from rest, the closed-form rest-to-rest time (velocity and acceleration limits:
  the trapezoid law exactly; with jerk limits, Ruckig's time-optimal profile, equal to Ruckig's
  own to 1e-15); from a start velocity, the second-order time (a lower bound: jerk limits only
  slow a motion down). The synchronised time is at least the slowest joint's.

So ``g <= c1 s + c2 - t_now - max_j T_j`` between the points, up to the Hermite error estimate,
on every interval between samples (each joint's travel range there bounded from the cubic's
curvature; see :func:`dip_upper_bound`); the bound's maximum tells the search whether a dip can
exist, and splitting the intervals where it reaches 0 finds where to look. Used by the search (``dip_bound`` of
:func:`~intercept.search.tabulated.first_crossing_tabulated`) through the planner; not for the
velocity-matched rule (t_r there is a motion to a moving state) or other timing laws (None).
"""

from __future__ import annotations

import numpy as np

from .arrival_table import TWO_PI

__all__ = ["range_time_lower_bound", "second_order_time", "third_order_rest_time", "dip_upper_bound"]

_COARSE = 129  # model samples over the cell
_FINE = 33  # an interval whose bound reaches 0 is split into _FINE - 1
_REFINE = 8  # the highest this many such intervals are split, per level
_LEVELS = 5  # levels of splitting (3 cm / 128 / 32^5: ~7 pm)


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


#: How a joint's travel is read from the model's continuous target (see :func:`range_time_lower_bound`).
AS_IS, NEAREST, UP, DOWN = 0, 1, 2, 3


def _wrapped(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``[lo, hi]`` shifted by a multiple of 2*pi so that it starts in ``[0, 2*pi)``."""
    r_lo = np.mod(lo, TWO_PI)
    return r_lo, r_lo + (hi - lo)


def _rest_distance(lo: np.ndarray, hi: np.ndarray, modes: np.ndarray) -> np.ndarray:
    """The shortest travel the target can take for any continuous model travel in ``[lo, hi]``:
    as is (prismatic joints); to the nearest 2*pi representative (revolute joints: 0 if the
    range holds a multiple of 2*pi); the base in its turning direction (UP: travels ``>= 0``,
    DOWN: ``<= 0``; 0 if the range passes a turn)."""
    as_is = np.where((lo <= 0.0) & (hi >= 0.0), 0.0, np.minimum(np.abs(lo), np.abs(hi)))
    r_lo, r_hi = _wrapped(lo, hi)
    near = np.where(r_hi >= TWO_PI, 0.0, np.minimum(r_lo, TWO_PI - r_hi))
    up = np.where(r_hi >= TWO_PI, 0.0, r_lo)
    u_lo, u_hi = _wrapped(-hi, -lo)
    down = np.where(u_hi >= TWO_PI, 0.0, u_lo)
    return np.where(modes == NEAREST, near, np.where(modes == UP, up, np.where(modes == DOWN, down, as_is)))


def _signed_ranges(lo: np.ndarray, hi: np.ndarray, modes: np.ndarray) -> list:
    """Signed travel ranges ``(low, high)`` covering every travel the target can take for a
    continuous model travel in ``[lo, hi]`` (an empty range has ``low > high``): the range
    itself (prismatic), its 2*pi shifts around the nearest one (revolute), the base's
    representatives in its turning direction, the part wrapped past a turn and one turn more
    (UP/DOWN)."""
    k0 = np.round(0.5 * (lo + hi) / TWO_PI)
    out = []
    r_lo, r_hi = _wrapped(lo, hi)
    u_lo, u_hi = _wrapped(-hi, -lo)
    for shift in (-1.0, 0.0, 1.0):
        n_lo, n_hi = lo - TWO_PI * (k0 + shift), hi - TWO_PI * (k0 + shift)
        if shift < 0:  # the part of the range past a turn, wrapped to just above 0 (empty if none)
            up_lo, up_hi = np.maximum(r_lo - TWO_PI, 0.0), r_hi - TWO_PI
            dn_lo, dn_hi = -(u_hi - TWO_PI), -np.maximum(u_lo - TWO_PI, 0.0)
        else:
            up_lo, up_hi = r_lo + TWO_PI * shift, r_hi + TWO_PI * shift
            dn_lo, dn_hi = -(u_hi + TWO_PI * shift), -(u_lo + TWO_PI * shift)
        low = np.where(modes == NEAREST, n_lo, np.where(modes == UP, up_lo, np.where(modes == DOWN, dn_lo, lo)))
        high = np.where(modes == NEAREST, n_hi, np.where(modes == UP, up_hi, np.where(modes == DOWN, dn_hi, hi)))
        out.append((low, high))
    return out


def range_time_lower_bound(lo: np.ndarray, hi: np.ndarray, modes: np.ndarray, v0, v: np.ndarray,
                           a: np.ndarray, j=None) -> np.ndarray:
    """Lower bound [s] of each joint's minimum time to rest at any target whose continuous
    model travel lies in ``[lo, hi]`` (arrays ``(m, n)``; ``modes`` per joint, see
    :func:`_rest_distance`): from rest, the rest-to-rest time under jerk limit ``j`` (None:
    unlimited, the trapezoid) of the shortest such travel; from a start velocity ``v0`` the
    second-order time (jerk only slows a motion down), minimised over the ranges (it falls
    towards the stopping point and rises past it)."""
    if v0 is None or not np.any(v0):
        d = _rest_distance(lo, hi, modes)
        return second_order_time(d, np.zeros_like(d), v, a) if j is None else third_order_rest_time(d, v, a, j)
    v0 = np.asarray(v0, dtype=float)
    neg = v0 < 0.0
    w = np.abs(v0)
    stop = w * w / (2.0 * a)
    best = np.full(np.shape(lo), np.inf)
    for low, high in _signed_ranges(lo, hi, modes):
        p_lo, p_hi = np.where(neg, -high, low), np.where(neg, -low, high)  # mirrored: v0 >= 0
        t = second_order_time(np.clip(stop, p_lo, p_hi), w * np.ones_like(p_lo), v, a)
        best = np.minimum(best, np.where(p_lo <= p_hi, t, np.inf))
    return best


def _quintic(pts, Q: np.ndarray, R: np.ndarray, x: np.ndarray) -> np.ndarray | None:
    """The quintic through values ``Q`` and slopes ``R`` at three points, at ``x`` (rows), or
    None if the system is singular."""
    p1 = pts[1]
    rows = []
    for p in pts:
        t = p - p1
        rows.append([t ** k for k in range(6)])
        rows.append([0.0] + [k * t ** (k - 1) for k in range(1, 6)])
    try:
        C = np.linalg.solve(np.array(rows), np.array([Q[0], R[0], Q[1], R[1], Q[2], R[2]]))
    except np.linalg.LinAlgError:
        return None
    T = (x - p1)[:, None]
    return sum(C[k] * T ** k for k in range(6))


class _Hermite:
    """Two cubic Hermite pieces through three points (values ``Q`` and slopes ``R``, rows per
    point, columns per joint): values and second derivatives at points, each on a given piece."""

    def __init__(self, pts, Q: np.ndarray, R: np.ndarray):
        self.pieces = [(pts[0], pts[1], Q[0], Q[1], R[0], R[1]), (pts[1], pts[2], Q[1], Q[2], R[1], R[2])]

    @staticmethod
    def eval(x: np.ndarray, piece, second: bool = False) -> np.ndarray:
        xa, xb, qa, qb, da, db = piece
        h = xb - xa
        t = ((x - xa) / h)[:, None]
        if second:
            return ((12 * t - 6) * (qa - qb) + (6 * t - 4) * h * da + (6 * t - 2) * h * db) / (h * h)
        t2, t3 = t * t, t * t * t
        return (2 * t3 - 3 * t2 + 1) * qa + (t3 - 2 * t2 + t) * h * da + (-2 * t3 + 3 * t2) * qb + (t3 - t2) * h * db

    def at(self, x: np.ndarray, right: np.ndarray, second: bool = False) -> np.ndarray:
        """Values (or second derivatives) at ``x``: on the right piece where ``right``, else the left."""
        out = np.empty((x.size, self.pieces[0][2].size))
        for side, mask in ((0, ~right), (1, right)):
            if mask.any():
                out[mask] = self.eval(x[mask], self.pieces[side], second)
        return out


def dip_upper_bound(pts, qs, rates, a: float, b: float, c1: float, c2: float, t_now: float, v0, v_max,
                    a_max, j_max=None, modes=None) -> tuple[float, float, float | None] | None:
    """``(x, U, x0)``: an upper bound ``U`` [s] of ``g = c1 x + c2 - t_r(x)`` on ``[a, b]``,
    where the model puts its maximum (``x``), and the model's first crossing of 0 before it
    (``x0``, an estimate of where the dip starts, or None), from three points ``pts``
    (increasing, ``[a, b]`` inside ``[pts[0], pts[2]]``, spaced within a factor 4) of one curve
    with joint travels ``qs = q - q0`` (3, n) and belt rates ``rates`` (3, n) (see the module's
    docstring; ``modes``: per joint how the target's 2*pi representative is chosen, see
    :func:`range_time_lower_bound`). None where the points do not allow a model.

    The bound holds on every interval between samples, not only at them: there the cubic lies
    within ``w^2/8 max|q''|`` of its chord (``q''`` is linear on a cubic: its largest value is
    at an end), so each joint's travel range is known and its time bounded from below over it,
    and ``c1 x`` is largest at the interval's right end. Intervals whose bound reaches 0 are
    split (the highest few, a few levels), which also finds the model's peak."""
    p0, p1, p2 = (float(x) for x in pts)
    if not (p0 < p1 < p2) or not (p0 <= a < b <= p2):
        return None
    h1, h2 = p1 - p0, p2 - p1
    if min(h1, h2) < 0.25 * max(h1, h2):  # the error estimate below needs the middle point near mid-span
        return None
    Q = np.array(qs, dtype=float)
    R = np.asarray(rates, dtype=float)
    if not (np.all(np.isfinite(Q)) and np.all(np.isfinite(R))):
        return None
    modes = np.zeros(Q.shape[1], dtype=int) if modes is None else np.asarray(modes)
    turn = modes != AS_IS
    for k in (0, 2):  # one continuous target: the outer points' 2*pi shifts undone
        Q[k] = np.where(turn, Q[k] - TWO_PI * np.round((Q[k] - Q[1]) / TWO_PI), Q[k])
    whole = _Hermite.eval(np.array([p1]), (p0, p2, Q[0], Q[2], R[0], R[2]))[0]
    # The cubic over the whole span misses the middle target by E ~ q4 / 24 h^4 t^2 (1 - t)^2
    # (q4 the fourth derivative, t = h1 / h); each half's largest error is ~ q4 / 24 max(h1, h2)^4
    # / 16 ...
    scale = max(h1, h2) ** 4 / (16.0 * h1 * h1 * h2 * h2)
    # ... and the quintic through all six values and slopes departs from the two cubics by about
    # their error where the targets bend fast (near a singularity the h^4 estimate alone fell 2x
    # short of the cubics' true error, 2 mrad): the margin is 8x the one and 2x the other.
    model = _Hermite((p0, p1, p2), Q, R)
    xs_chk = np.linspace(p0, p2, 33)
    model_chk = model.at(xs_chk, xs_chk > p1)
    quintic = _quintic((p0, p1, p2), Q, R, xs_chk)
    if quintic is None:
        return None
    margin = (np.maximum(8.0 * scale * np.abs(whole - Q[1]), 2.0 * np.max(np.abs(quintic - model_chk), axis=0))
              + 1e-12 * (1.0 + np.abs(Q[1])))
    v, acc = np.asarray(v_max, dtype=float), np.asarray(a_max, dtype=float)
    jerk = None if j_max is None or not np.isfinite(j_max).any() else np.asarray(j_max, dtype=float)

    def bounds(xl: np.ndarray, xr: np.ndarray):
        """Per interval ``[xl, xr]``: an upper bound of g on it, and the model's g (no margin)
        at ``xl``."""
        right = 0.5 * (xl + xr) > p1
        ql, qr = model.at(xl, right), model.at(xr, right)
        curv = np.maximum(np.abs(model.at(xl, right, True)), np.abs(model.at(xr, right, True)))
        dev = ((xr - xl) ** 2 / 8.0)[:, None] * curv + margin
        t_lb = range_time_lower_bound(np.minimum(ql, qr) - dev, np.maximum(ql, qr) + dev, modes, v0, v, acc, jerk)
        t_c = range_time_lower_bound(ql, ql, modes, v0, v, acc, jerk)
        return c1 * xr + c2 - t_now - t_lb.max(axis=1), c1 * xl + c2 - t_now - t_c.max(axis=1)

    xs = np.linspace(a, b, _COARSE)
    if a < p1 < b:
        xs = np.union1d(xs, [p1])
    xl, xr = xs[:-1], xs[1:]
    ub, gc = bounds(xl, xr)
    if np.isnan(ub).any():
        return None
    best_i = int(np.argmax(gc))
    best_x, best_g = float(xl[best_i]), float(gc[best_i])
    sub = np.linspace(0.0, 1.0, _FINE)
    for _ in range(_LEVELS):
        if float(np.max(ub)) < 0.0 or best_g >= 0.0:
            break
        hot = np.argsort(ub)[::-1][:_REFINE]
        hot = hot[ub[hot] >= 0.0]
        keep = np.ones(ub.size, dtype=bool)
        keep[hot] = False
        w = (xr - xl)[hot, None]
        nl = (xl[hot, None] + w * sub[None, :-1]).ravel()
        nr = (xl[hot, None] + w * sub[None, 1:]).ravel()
        nub, ngc = bounds(nl, nr)
        xl, xr = np.concatenate([xl[keep], nl]), np.concatenate([xr[keep], nr])
        ub = np.concatenate([ub[keep], nub])
        k = int(np.argmax(ngc))
        if ngc[k] > best_g:
            best_x, best_g = float(nl[k]), float(ngc[k])
    top = float(np.max(ub))
    start = _first_zero(lambda z: bounds(z, z)[1], a, best_x) if best_g >= 0.0 else None
    return best_x, top, start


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
