"""Where a hold can follow the belt, once per robot, belt and IK curve (not per start state).

After a velocity-matched catch at ``s`` the tool follows the object for ``grasp_hold`` seconds,
so its configuration runs along the IK curve of the grasp pose from ``s`` to ``s + v * hold``:
the branch's solution ``q(x)`` (unwrapped: continuous in ``x``), with ``qd = J^+ [v_belt; 0]``
and the tracking acceleration ``qdd = -J^+ (dJ/dt qd)`` (the tool does not accelerate). None of
this depends on the start state, the object or the hold's length; only the 2*pi multiples the
catch's target adds to ``q`` (its representative) do, and they enter the position limits alone.

:class:`CurveLimits` tabulates one curve on the arrival table's nodes and locates, exactly
(Illinois regula falsi to 1e-9 m on the continuous slack, evaluated by IK at the point), the
stretches where ``|qd| > v_max`` or ``|qdd| > a_max`` (or the branch cannot be followed: no
solution, or its solution switches configuration inside a cell, the wrist passing close to a
singularity: each side is followed up to the switch, less the micrometres where the tracking
acceleration peaks, found by samples at doubling distances; no hold crosses a switch), and per
set of multiples where a joint leaves its position limits. Cells whose
nodes are clear but whose slack comes close to 0 for its curvature are sampled inside first (a
violation narrower than that screening misses is the method's limit). The catch points whose
whole hold stays clear follow by eroding the clear set by the hold's travel
(:func:`~intercept.models.belt_path.hold_intervals`). Assumed: a constant belt velocity and the grasp
orientation fixed relative to the belt (what makes the path a curve in ``x`` alone).
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from typing import Any

import numpy as np

from intercept.search.roots import sign_boundary

from .hold import SINGULAR_COND, belt_twist, target_state
from .kinematics import MIN_ACCELERATION_BATCH, batch_kinematics, tool_accelerations, tool_jacobians

__all__ = ["CurveLimits", "curve_limits", "fill_slacks", "merge"]

TWO_PI = 2.0 * math.pi
XTOL = 1e-9  # [m]: stretch ends are located to this
JUMP = 0.5 * math.pi  # a change this large between nodes: the branch is not followed across
SUBSAMPLES = 8  # points inside a screened cell
MARGIN = 1e-3  # relative slack a clear cell must keep besides its curvature allowance
NEAR_SWITCH = 4.0  # the violating stretch at a switch: this many times the first clear sample's distance

#: Curves whose hold limits are kept (robots x belts x IK branches).
CACHE_SIZE = 256
_CACHE: OrderedDict = OrderedDict()
_LOCK = threading.Lock()


def merge(intervals: list) -> list:
    """Sorted, overlapping or touching intervals merged."""
    out: list = []
    for a, b in sorted(intervals):
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


class CurveLimits:
    """The hold limits along the IK curve of one branch ``label`` on the nodes ``s`` [m] with the
    raw solutions ``raw`` (n, nq) (NaN rows where the branch has none), for ``robot`` and
    ``conveyor``."""

    def __init__(self, robot: Any, conveyor: Any, backend: Any, label: int, s: np.ndarray, raw: np.ndarray,
                 defer_slacks: bool = False):
        self.robot, self.conveyor, self.backend, self.label = robot, conveyor, backend, label
        self.s = np.asarray(s, dtype=float)
        self._rev = np.asarray(robot.revolute, dtype=bool)
        self._v, self._a = np.asarray(robot.v_max, float), np.asarray(robot.a_max, float)
        self._lo, self._hi = np.asarray(robot.q_lower, float), np.asarray(robot.q_upper, float)
        raw = np.asarray(raw, dtype=float)
        n = len(self.s)
        ok = np.all(np.isfinite(raw), axis=1)
        # unwrap the revolute joints along each run of nodes with a solution: the multiples
        # added at a node are the sum of the steps' roundings since the run began
        pair = np.zeros(n, dtype=bool)
        pair[1:] = ok[1:] & ok[:-1]
        with np.errstate(invalid="ignore"):
            step = np.zeros_like(raw)
            step[1:] = np.where(pair[1:, None] & self._rev, np.round((raw[:-1] - raw[1:]) / TWO_PI), 0.0)
        total = np.cumsum(step, axis=0)
        last_reset = np.maximum.accumulate(np.where(pair, 0, np.arange(n)))
        q = raw + TWO_PI * (total - total[last_reset])
        with np.errstate(invalid="ignore"):
            jump = np.zeros(n, dtype=bool)
            jump[1:] = pair[1:] & (np.max(np.abs(q[1:] - q[:-1]), axis=1) > JUMP)
        if jump.any():
            # the branch's solution switches configuration inside a cell (the wrist passing close
            # to a singularity, its label going over to the other representation): not followed
            # across; the node after it starts a new run, unwrapped afresh
            pair &= ~jump
            step[jump] = 0.0
            total = np.cumsum(step, axis=0)
            last_reset = np.maximum.accumulate(np.where(pair, 0, np.arange(n)))
            q = raw + TWO_PI * (total - total[last_reset])
        self.q = q
        self._q_rows = [row if all(math.isfinite(v) for v in row) else None for row in q.tolist()]
        self._rev_l = self._rev.tolist()
        self._hint = 0  # the index among the IK solutions where the label was found last
        self.ok = ok.copy()
        self._jumps = np.nonzero(jump)[0].tolist()  # node i: a switch in the cell (i - 1, i)
        self._switches: dict = {}
        self.slack = np.full(n, -np.inf)
        idx = np.nonzero(self.ok)[0]
        self._slack_rows = idx
        if not defer_slacks:  # deferred: fill_slacks() of many curves at once
            self._fill_slacks()
        self._va_bad: list | None = None
        self._pos_bad: dict = {}
        self._allowed: dict = {}

    def _fill_slacks(self, values: np.ndarray | None = None) -> None:
        """The node slacks (``values``: computed for :attr:`_slack_rows` elsewhere)."""
        if len(self._slack_rows):
            self.slack[self._slack_rows] = self._va_slacks(self.q[self._slack_rows]) if values is None else values

    # ------------------------------------------------------------------ point evaluations
    def _va_slacks(self, Q: np.ndarray, exact_only: bool = False) -> np.ndarray | None:
        """:meth:`_va_slack` of every row of ``Q`` (the inverses and products in one batch;
        ``exact_only``: None instead of the row-by-row fallback where one is exactly singular)."""
        robot = self.robot
        m, nq = Q.shape
        if nq != 6:
            return np.array([self._va_slack(q) for q in Q])
        bk = batch_kinematics(robot) if m >= MIN_ACCELERATION_BATCH else None
        chain = bk.chain(Q) if bk is not None else None  # the Jacobians and accelerations of one pass
        J = chain[0].transpose(2, 0, 1) if chain is not None else tool_jacobians(robot, Q)
        try:
            inv = np.linalg.inv(J)
        except np.linalg.LinAlgError:  # one exactly singular: row by row
            return None if exact_only else np.array([self._va_slack(q) for q in Q])
        cond = np.abs(J).sum(axis=1).max(axis=1) * np.abs(inv).sum(axis=1).max(axis=1)
        qd = inv @ belt_twist(self.conveyor)
        acc = bk.accelerations(Q, qd, chain) if chain is not None else tool_accelerations(robot, Q, qd)
        qdd = -np.einsum("mij,mj->mi", inv, acc)
        out = np.minimum(np.min(1.0 - np.abs(qd) / self._v, axis=1), np.min(1.0 - np.abs(qdd) / self._a, axis=1))
        return np.where((cond <= SINGULAR_COND) & np.isfinite(cond), out, -1.0)

    def _va_slack(self, q: np.ndarray) -> float:
        st = target_state(self.robot, self.conveyor, q)
        if st is None:
            return -1.0
        qd, qdd = st
        return float(min(np.min(1.0 - np.abs(qd) / self._v), np.min(1.0 - np.abs(qdd) / self._a)))

    def point(self, x: float, near: int) -> np.ndarray | None:
        """The curve's configuration at ``x`` [m] unwrapped like node ``near``, None if the branch
        has no solution there or it is far from that node's (plain Python: the scalar hot path of
        the located limits)."""
        ref = self._q_rows[near]
        if ref is None:
            return None
        sols = self.backend.solve_list(float(x))
        qs = getattr(sols, "qs", None)
        if qs is not None:  # labels on demand, the one found last time first
            order = [self._hint] + [i for i in range(len(qs)) if i != self._hint] if self._hint < len(qs) else range(len(qs))
            raw = next((qs[i] for i in order if sols.label(i) == self.label), None)
            if raw is not None:
                self._hint = qs.index(raw)
        else:
            raw = next((q for q, lab in sols if lab == self.label), None)
        if raw is None:
            return None
        out = []
        for v, r, rev in zip(raw, ref, self._rev_l):
            if rev:
                v = v + TWO_PI * round((r - v) / TWO_PI)
            if not abs(v - r) <= JUMP:
                return None
            out.append(v)
        return np.array(out)

    def _va_at(self, x: float, near: int) -> float:
        q = self.point(x, near)
        return -1.0 if q is None else self._va_slack(q)

    # ------------------------------------------------------------------ bad stretches
    def _bad_from(self, f_nodes: np.ndarray, f_at) -> list:
        """Stretches where ``f < 0`` (``f_nodes`` at the nodes, ``f_at(x, near)`` at a point),
        ends located to :data:`XTOL`; clear cells that come close to 0 sampled inside first."""
        s, n = self.s, len(self.s)
        f = np.asarray(f_nodes, dtype=float)
        xs: list = [float(x) for x in s]
        fs: list = f.tolist()
        near: list = list(range(n))
        with np.errstate(invalid="ignore"):
            d2 = np.zeros(n)
            if n >= 3:
                d2[1:-1] = np.abs(f[:-2] - 2.0 * f[1:-1] + f[2:])
                d2[0], d2[-1] = d2[1], d2[-2]
        extra = []
        jumps = set(self._jumps)
        for i in range(n - 1):
            a, b = f[i], f[i + 1]
            if not (a >= 0.0 and b >= 0.0) or (i + 1) in jumps:
                continue
            allowance = max(d2[i], d2[i + 1]) + MARGIN
            if min(a, b) < allowance:
                for k in range(1, SUBSAMPLES):
                    x = s[i] + (s[i + 1] - s[i]) * k / SUBSAMPLES
                    extra.append((float(x), f_at(float(x), i if k <= SUBSAMPLES // 2 else i + 1), i if k <= SUBSAMPLES // 2 else i + 1))
        if extra:
            pts = sorted([(x, v, j) for x, v, j in zip(xs, fs, near)] + extra)
            xs, fs, near = [p[0] for p in pts], [p[1] for p in pts], [p[2] for p in pts]
        bad: list = []
        m = len(xs)
        i = 0
        while i < m:
            if fs[i] >= 0.0:
                i += 1
                continue
            j = i
            while j + 1 < m and fs[j + 1] < 0.0:
                j += 1
            x0 = xs[i] if i == 0 else self._root(xs[i - 1], fs[i - 1], xs[i], fs[i], near[i - 1], f_at)
            x1 = xs[j] if j == m - 1 else self._root(xs[j + 1], fs[j + 1], xs[j], fs[j], near[j + 1], f_at)
            bad.append((min(x0, xs[i]), max(x1, xs[j])))
            i = j + 1
        for i in self._jumps:  # each run followed up to its switch: the cell's rest is off the curve
            x0, x1 = self.switch(i)
            u = self._near_switch(f_at, i - 1, x0, float(s[i - 1])) if f[i - 1] >= 0.0 else x0
            w = self._near_switch(f_at, i, x1, float(s[i])) if f[i] >= 0.0 else x1
            bad.append((min(u, x0), max(w, x1)))
        return merge(bad)

    @staticmethod
    def _near_switch(f_at, near: int, x_edge: float, x_node: float) -> float:
        """How far from a switch at ``x_edge`` towards its run's node ``x_node`` the run breaks
        a limit (``f < 0``): the path passes close to a singularity there, where the velocities
        and accelerations peak within micrometres and their values are noisy, so ``f`` is
        sampled at distances doubling from :data:`XTOL`; ``NEAR_SWITCH`` times the distance of the
        sample after the last violating one (``x_node`` if none after it is clear; ``x_edge`` if
        none violates)."""
        sign = 1.0 if x_node > x_edge else -1.0
        span = abs(x_node - x_edge)
        last_bad, nxt = None, None
        d = XTOL
        while d < span:
            if f_at(x_edge + sign * d, near) < 0.0:
                last_bad, nxt = d, None
            elif last_bad is not None and nxt is None:
                nxt = d
            d *= 2.0
        if last_bad is None:
            return x_edge
        if nxt is None:
            return x_node
        # not a root next to the peak: the values there vary within nanometres (seen: violating
        # samples up to 1.6 um from a switch whose doubling samples were clear from 1 um on), so
        # the stretch is taken out to NEAR_SWITCH times the first clear sample's distance
        return x_edge + sign * min(NEAR_SWITCH * nxt, span)

    def switch(self, i: int) -> tuple[float, float]:
        """``(x0, x1)`` [m] of the switch in the cell before node ``i`` (one of the jumps): the
        last point the run of node ``i - 1`` reaches and the first the run of node ``i`` does (to
        :data:`XTOL`, by bisection on :meth:`point`)."""
        hit = self._switches.get(i)
        if hit is None:
            a, b = float(self.s[i - 1]), float(self.s[i])
            g, h = a, b  # the left run: on at g, off at h
            while h - g > XTOL:
                m = 0.5 * (g + h)
                if self.point(m, i - 1) is not None:
                    g = m
                else:
                    h = m
            x0 = g
            g, h = b, a  # the right run: on at g, off at h
            while g - h > XTOL:
                m = 0.5 * (g + h)
                if self.point(m, i) is not None:
                    g = m
                else:
                    h = m
            hit = self._switches[i] = (x0, g)
        return hit

    @staticmethod
    def _root(x_good: float, f_good: float, x_bad: float, f_bad: float, near: int, f_at) -> float:
        """A point within :data:`XTOL` of the boundary between a clear and a violating point, on
        the violating side (:func:`~intercept.search.roots.sign_boundary`)."""
        fb = f_bad if math.isfinite(f_bad) else -1.0
        _, b, _ = sign_boundary(lambda x: f_at(x, near), x_good, f_good, x_bad, fb, XTOL)
        return b

    def va_bad(self) -> list:
        """Stretches [m] where the tracking velocity or acceleration breaks a limit, or the
        branch cannot be followed (no solution, a singular or jumping configuration)."""
        if self._va_bad is None:
            self._va_bad = self._bad_from(self.slack, self._va_at)
        return self._va_bad

    def pos_bad(self, shift: np.ndarray) -> list:
        """Stretches [m] where the curve, its positions ``+ shift`` (2*pi multiples per
        revolute joint), leaves a joint's position limits."""
        k = tuple(np.round(np.asarray(shift, dtype=float) / TWO_PI).astype(int).tolist())
        hit = self._pos_bad.get(k)
        if hit is not None:
            return hit
        shift = np.asarray(k, dtype=float) * TWO_PI * self._rev

        def slack(q):
            return float(np.min(np.minimum(q + shift - self._lo, self._hi - q - shift)))

        with np.errstate(invalid="ignore"):
            f = np.min(np.minimum(self.q + shift - self._lo, self._hi - self.q - shift), axis=1)
        f = np.where(self.ok, f, -np.inf)

        def f_at(x, near):
            q = self.point(x, near)
            return -1.0 if q is None else slack(q)

        hit = self._pos_bad[k] = self._bad_from(f, f_at)
        return hit

    def allowed(self, shift: np.ndarray, travel: float, s_max: float) -> list:
        """Catch points ``s`` [m] whose hold ``[s, s + travel]`` stays clear with ``shift`` (a
        hold does not cross a switch of :attr:`_jumps`)."""
        from .belt_path import hold_intervals

        bad = merge(self.va_bad() + self.pos_bad(shift))
        return hold_intervals(float(self.s[0]), float(s_max), bad, travel)

    def allowed_at_nodes(self, nodes: list, targets: np.ndarray, travel: float, s_max: float) -> list:
        """:meth:`allowed_for` at the nodes ``nodes`` with the joint targets ``targets`` (one row
        each), the 2*pi multiples of all in one step (nodes with the same share one list)."""
        idx = np.asarray(nodes, dtype=int)
        d = np.asarray(targets, dtype=float) - self.q[idx]
        with np.errstate(invalid="ignore"):
            k = np.where(self._rev, np.round(d / TWO_PI), 0.0)
        fine = self.ok[idx] & np.all(np.isfinite(k), axis=1)
        out: list = [[] for _ in range(len(idx))]
        if not fine.any():
            return out
        travel, s_max = float(travel), float(s_max)
        for i, row in zip(np.nonzero(fine)[0].tolist(), k[fine].astype(int).tolist()):
            key = (tuple(row), travel, s_max)  # (a dict, not np.unique(axis=0): ~5x cheaper here)
            hit = self._allowed.get(key)
            if hit is None:
                hit = self._allowed[key] = self.allowed(np.asarray(row, dtype=float) * TWO_PI, travel, s_max)
            out[i] = hit
        return out

    def allowed_for(self, x: float, target: Any, travel: float, s_max: float) -> list:
        """:meth:`allowed` for a catch at ``x`` [m] with the joint target ``target`` (its 2*pi
        multiples relative to the curve there); [] where the curve has no solution at ``x``."""
        i = int(np.clip(np.searchsorted(self.s, x), 0, len(self.s) - 1))
        if i in self._jumps and self.s[i - 1] < x < self.s[i]:
            i = i - 1 if x <= self.switch(i)[0] else i  # the run on x's side of the switch
        elif i > 0 and abs(self.s[i - 1] - x) < abs(self.s[i] - x):
            i -= 1
        if not self.ok[i]:
            return []
        # the multiples from the nearest node's configuration (within JUMP of the curve at x)
        d = np.asarray(target, dtype=float) - self.q[i]
        shift = np.where(self._rev, TWO_PI * np.round(d / TWO_PI), 0.0)
        key = (tuple(np.round(shift / TWO_PI).astype(int).tolist()), float(travel), float(s_max))
        hit = self._allowed.get(key)
        if hit is None:
            hit = self._allowed[key] = self.allowed(shift, travel, s_max)
            if len(self._allowed) > 256:  # bounded: a study may sweep the hold
                self._allowed.pop(next(iter(self._allowed)))
        return hit


def fill_slacks(curves: list) -> None:
    """The node slacks of curves built with ``defer_slacks``: in one batch for the curves of a
    robot with batched kinematics and at least :data:`MIN_ACCELERATION_BATCH` nodes each on the
    same belt velocity (the Jacobians, inverses and accelerations work row by row, so each
    curve's values are those it gets alone), else curve by curve."""
    groups: dict = {}
    for c in curves:
        m = len(c._slack_rows)
        if not m:
            continue
        if m >= MIN_ACCELERATION_BATCH and c.robot.nq == 6 and batch_kinematics(c.robot) is not None:
            key = (id(c.robot), belt_twist(c.conveyor).tobytes())
            groups.setdefault(key, []).append(c)
        else:
            c._fill_slacks()
    for group in groups.values():
        out = None
        if len(group) > 1:
            out = group[0]._va_slacks(np.concatenate([c.q[c._slack_rows] for c in group]), exact_only=True)
        start = 0
        for c in group:
            m = len(c._slack_rows)
            c._fill_slacks(None if out is None else out[start:start + m])
            start += m


def curve_limits(robot: Any, conveyor: Any, backend: Any, label: int, s: np.ndarray, raw: np.ndarray) -> CurveLimits:
    """The :class:`CurveLimits` of branch ``label`` on nodes ``s``, kept per robot and belt (by
    identity; the least recently used of :data:`CACHE_SIZE` dropped): a new start state, object or
    hold reuses it. A kept entry holds its robot and belt, so their ids are not reused meanwhile."""
    key = (id(robot), id(conveyor), label, len(s), float(s[0]), float(s[-1]))
    with _LOCK:
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
            return hit
    hit = CurveLimits(robot, conveyor, backend, label, s, raw)
    with _LOCK:
        _CACHE[key] = hit
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
    return hit
