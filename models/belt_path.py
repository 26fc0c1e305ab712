"""The tracking path of a hold walked along the belt (:class:`BeltPath`), where it breaks a limit,
and the catch points whose hold avoids those stretches (:func:`hold_intervals`): the hold under
jerk limits (the Ruckig law), where the jerk between samples counts too; without them the hold
limits of :mod:`.hold_limits` locate the stretches along the IK curves instead."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .hold import _PathEnds, _sample_violation, _walk

TWO_PI = 2.0 * math.pi

__all__ = ["BeltPath", "hold_intervals", "PATH_STEP", "JERK_XTOL"]


#: Spacing [m] of the belt samples of :class:`BeltPath`.
PATH_STEP = 1e-3


def _bad_at(robot: Any, conveyor: Any, q_good: np.ndarray, x_good: float, x: float, shift: np.ndarray) -> bool:
    """Is the path sample at ``x`` [m] (walked in one step from the good sample ``x_good``,
    positions taken ``+ shift``) outside a limit?"""
    try:
        *_, (q, qd, qdd) = _walk(robot, conveyor, q_good, x_good, [0.0, (x - x_good) / conveyor.speed])
    except _PathEnds:
        return True
    return bool(_sample_violation(robot, q + shift, qd, qdd, 1e-9))


def _refine(robot: Any, conveyor: Any, q_good: np.ndarray, x_good: float, x_bad: float, shift: np.ndarray,
            xtol: float = 1e-9) -> float:
    """Bisection between a good and a bad sample of the path: a point within ``xtol`` [m] of the
    boundary on the bad side (the first point known to break a limit)."""
    g, b = x_good, x_bad
    while abs(b - g) > xtol:
        m = 0.5 * (g + b)
        if _bad_at(robot, conveyor, q_good, x_good, m, shift):
            b = m
        else:
            g = m
    return b


#: [m]: a jerk over the limit between two path samples is narrowed down to stretches this short.
JERK_XTOL = 1e-6


def _jerk_stretch(robot: Any, conveyor: Any, j_max: np.ndarray, a: tuple, b: tuple, xtol: float = JERK_XTOL
                  ) -> tuple[float, float]:
    """Two path samples ``(x, q, qdd)`` between which the finite-difference jerk is over
    ``j_max``: the first and last of the halves (down to ``xtol`` [m]) whose jerk is over it. A
    point of each such half has that jerk (mean value theorem), and of two halves at least one
    is over where their whole is (the whole's jerk is their mean), so each end is found by one
    descent; midpoints are walked in one step from the half's left sample."""
    v = conveyor.speed
    limit = j_max * (1 + 1e-9)

    def over(p, r) -> bool:
        return bool(np.any(np.abs(r[2] - p[2]) / ((r[0] - p[0]) / v) > limit))

    def mid(p, r):
        x = 0.5 * (p[0] + r[0])
        try:
            *_, (q, _, qdd) = _walk(robot, conveyor, p[1], p[0], [0.0, (x - p[0]) / v])
        except _PathEnds:
            return None
        return (x, q, qdd)

    ends = []
    for leftmost in (True, False):
        p, r = a, b
        while r[0] - p[0] > xtol:
            m = mid(p, r)
            if m is None:
                break
            first, second = ((p, m), (m, r)) if leftmost else ((m, r), (p, m))
            p, r = first if over(*first) else second
        ends.append(p[0] if leftmost else r[0])
    return ends[0], ends[1]


class BeltPath:
    """The tracking path through ``(s_a, q_a)`` (the tool on the grasp pose, moving with the
    belt), walked back to ``s_from`` and on to ``s_to`` [m] at belt samples at most ``ds``
    apart: ``xs`` (sorted), the joint positions ``q`` of the continuous path from ``q_a``, the
    velocities ``qd`` and accelerations ``qdd`` that move the tool with the belt there, and
    ``lo``, ``hi``: the stretch it can be followed on (its last samples before a singularity or
    the edge of the reach)."""

    def __init__(self, robot: Any, conveyor: Any, q_a: Any, s_a: float, s_from: float, s_to: float,
                 ds: float = PATH_STEP, j_max: Any = None):
        self.robot, self.conveyor = robot, conveyor
        self.j_max = None if j_max is None else np.asarray(j_max, dtype=float)
        s_a = float(s_a)
        ends = [s_a, s_a]
        rows: list = []
        for side, target in ((0, float(s_from)), (1, float(s_to))):
            span = (target - s_a) / conveyor.speed  # seconds of belt travel (negative: back in time)
            if (side == 0 and span >= 0) or (side == 1 and span <= 0):
                continue
            k = max(1, int(math.ceil(abs(target - s_a) / ds - 1e-9)))
            tau = np.linspace(0.0, span, k + 1).tolist()
            try:
                for t, (q, qd, qdd) in zip(tau, _walk(robot, conveyor, q_a, s_a, tau)):
                    x = s_a + conveyor.speed * t
                    if side == 1 and t == 0.0 and rows:
                        continue  # s_a itself, walked on both sides
                    rows.append((x, q.copy(), qd, qdd))
                    ends[side] = x
            except _PathEnds:
                pass
        rows.sort(key=lambda r: r[0])
        self.xs = np.array([r[0] for r in rows])
        self.q = np.array([r[1] for r in rows]).reshape(len(rows), -1)
        self.qd = np.array([r[2] for r in rows]).reshape(len(rows), -1)
        self.qdd = np.array([r[3] for r in rows]).reshape(len(rows), -1)
        self.lo, self.hi = ends
        self._bad: dict = {}
        self._jerky: list | None = None

    def shift_of(self, x: float, q: Any) -> np.ndarray:
        """The 2*pi multiples (per revolute joint; 0 for prismatic ones) between the path and
        the configuration ``q`` at ``x`` [m] (the representative a catch there uses)."""
        i = int(np.clip(np.searchsorted(self.xs, x), 0, len(self.xs) - 1))
        d = np.asarray(q, dtype=float) - self.q[i]
        rev = np.asarray(self.robot.revolute, dtype=bool)
        return np.where(rev, TWO_PI * np.round(d / TWO_PI), 0.0)

    def bad(self, shift: Any) -> list:
        """The stretches ``(x0, x1)`` [m] where the path, its positions ``+ shift``, breaks a
        joint's position, velocity or acceleration limit (ends next to good samples located by
        bisection to 1e-9 m; a violation narrower than the sample spacing between two good
        samples is not seen), or with ``j_max`` the jerk between two samples (narrowed down to
        :data:`JERK_XTOL` by :func:`_jerk_stretch`)."""
        shift = np.asarray(shift, dtype=float)
        key = tuple(np.round(shift / TWO_PI).astype(int).tolist())
        hit = self._bad.get(key)
        if hit is not None:
            return hit
        robot, conv = self.robot, self.conveyor
        flags = [bool(_sample_violation(robot, q + shift, qd, qdd, 1e-9)) for q, qd, qdd in zip(self.q, self.qd, self.qdd)]
        jerky: list = []
        if self.j_max is not None and len(flags) > 1:
            # the jerk between neighbouring samples, narrowed down by halving (the jerk of the
            # path does not depend on the 2*pi multiples: kept per path, not per shift)
            if self._jerky is None:
                dt = np.diff(self.xs) / conv.speed
                jerk = np.abs(np.diff(self.qdd, axis=0)) / np.maximum(dt, 1e-12)[:, None]
                over = np.any(jerk > self.j_max * (1 + 1e-9), axis=1)
                self._jerky = [_jerk_stretch(robot, conv, self.j_max, (float(self.xs[i]), self.q[i], self.qdd[i]),
                                             (float(self.xs[i + 1]), self.q[i + 1], self.qdd[i + 1]))
                               for i in np.nonzero(over)[0].tolist()]
            jerky = self._jerky
        out: list = []
        n = len(flags)
        for i, is_bad in enumerate(flags):
            if not is_bad:
                continue
            x = float(self.xs[i])
            prev_bad = i > 0 and flags[i - 1]
            x0 = x if i == 0 or prev_bad else _refine(robot, conv, self.q[i - 1], float(self.xs[i - 1]), x, shift)
            x1 = x if i == n - 1 or flags[i + 1] else _refine(robot, conv, self.q[i + 1], float(self.xs[i + 1]), x, shift)
            if out and prev_bad:
                out[-1] = (out[-1][0], x1)  # the same bad stretch goes on
            else:
                out.append((x0, x1))
        if jerky:
            merged: list = []
            for a, b in sorted(out + jerky):
                if merged and a <= merged[-1][1]:
                    merged[-1] = (merged[-1][0], max(merged[-1][1], b))
                else:
                    merged.append((a, b))
            out = merged
        self._bad[key] = out
        return out


def hold_intervals(lo: float, hi: float, bad: list, travel: float) -> list[tuple[float, float]]:
    """Catch points ``s`` [m] whose hold ``[s, s + travel]`` stays on the followable stretch
    ``[lo, hi]`` of a path and clear of its ``bad`` stretches (:meth:`BeltPath.bad`): the list
    of intervals, in order (open at a bad stretch's end, to its 1e-9 m)."""
    cuts = [(lo, lo)] + sorted(bad) + [(hi, hi)]
    out = []
    for (_, a), (b, _) in zip(cuts[:-1], cuts[1:]):
        u, w = a, b - travel
        if (a, b) != (lo, hi) and a != lo:
            u = a + 1e-9
        if b != hi:
            w = b - 1e-9 - travel
        if w >= u:
            out.append((u, w))
    return out
