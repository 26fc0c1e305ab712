"""The exact ends of the curves' pieces (the part of the arrival table that locates them).

A joint-limit or turning-direction edge is the zero of the continuous joint-limit slack with the
end node's 2*pi multiples held (regula falsi); a reach edge the zero of the squared distance to
the singularity where two configurations merge (secant); under the velocity-matched rule the zero
of a margin that adds the velocity and the approach's position-range slacks; anything else is
found by bisection on "reachable". :class:`EdgesMixin` is a part of
:class:`~intercept.models.arrival_table.TableMixin`.
"""

from __future__ import annotations

import math

from typing import TYPE_CHECKING

import numpy as np

from intercept.search.roots import sign_boundary

if TYPE_CHECKING:
    from .arrival_table import ArrivalTable, Piece

__all__ = ["EdgesMixin", "EDGE_XTOL", "JUMP"]

EDGE_XTOL = 1e-9  # [m]: exact piece edges are located to this
JUMP = 0.5 * math.pi  # [rad or m]: a target change this large between table nodes breaks a curve


class EdgesMixin:
    """Locating the pieces' exact ends (the arrival model's evaluations)."""

    def _limit_root(self, key: tuple, x_in: float, x_out: float, held, xtol: float, q_in=None, q_out=None,
                    sign: float = 1.0) -> tuple[float | None, int]:
        """Illinois (regula falsi) on the held-multiple slack between a point on the curve
        (slack >= 0) and one outside (slack < 0): the last point on the curve, within ``xtol``
        [m] of the first point off it. None if ``x_out`` has no IK solution or slack >= 0.
        ``q_in``, ``q_out``: the raw solutions at the two points if known (not re-evaluated).
        ``sign=-1``: the root of minus the slack (where the outside's multiples come in).
        Returns it with the point evaluations spent."""
        label, direction = key
        spent = 0
        if q_in is None:
            q_in, spent = self.raw_on(x_in, label), spent + 1
        if q_out is None:
            q_out, spent = self.raw_on(x_out, label), spent + 1
        if q_in is None or q_out is None:
            return None, spent
        a, fa = x_in, sign * self.slack(q_in, direction, held)
        b, fb = x_out, sign * self.slack(q_out, direction, held)
        if not (fa >= 0 > fb):
            return None, spent
        side = 0
        while abs(b - a) > xtol:
            x = b - fb * (b - a) / (fb - fa)
            step = 0.45 * xtol
            if not (min(a, b) < x < max(a, b)):
                x = 0.5 * (a + b)
            # Close the bracket from the converging side instead of creeping towards the root.
            if abs(x - a) < step:
                x = a + math.copysign(step, b - a)
            elif abs(x - b) < step:
                x = b - math.copysign(step, b - a)
            q = self.raw_on(x, label)
            spent += 1
            if q is None:  # the branch ends inside the cell (reach): plain bisection from here
                b = x
                while abs(b - a) > xtol:
                    m = 0.5 * (a + b)
                    qm = self.raw_on(m, label)
                    spent += 1
                    if qm is not None and sign * self.slack(qm, direction, held) >= 0:
                        a = m
                    else:
                        b = m
                return a, spent
            fx = sign * self.slack(q, direction, held)
            if fx >= 0:
                a, fa = x, fx
                if side == 1:
                    fb *= 0.5
                side = 1
            else:
                b, fb = x, fx
                if side == -1:
                    fa *= 0.5
                side = -1
        return a, spent

    def _matched_root(self, key: tuple, x_in: float, x_out: float, held, xtol: float, T_in, T_out
                      ) -> tuple[float | None, int]:
        """Illinois on :meth:`matched_margin` (the multiples ``held``) between ``x_in`` on the
        curve and ``x_out`` off it; the zero is kept where the arrival is on the curve there
        and off it ``xtol`` further (nearer ``T_in`` than ``T_out`` where both exist), else None.
        Returns it with the point evaluations spent."""
        first = 1 if self._swivel_joint else 0  # the base's representative follows the turning rule
        nearest = [j for j in range(first, len(held)) if self._rev_l[j] and abs(T_in[j] - self._q0_l[j]) <= math.pi]
        (fa, _), (fb, _) = self.matched_margin(x_in, key, held, nearest), self.matched_margin(x_out, key, held, nearest)
        spent = 2
        if not (fa >= 0.0 > fb):
            return None, spent
        a, b, n = sign_boundary(lambda x: self.matched_margin(x, key, held, nearest)[0], x_in, fa, x_out, fb, xtol)
        spent += n
        has_out = bool(np.all(np.isfinite(T_out)))

        def on(y):
            r = self.arrival_on(y, key)
            if not r.reachable:
                return False
            return not has_out or float(np.max(np.abs(r.q - T_in))) < float(np.max(np.abs(r.q - T_out)))

        spent += 2
        if on(a) and not on(b):
            return a, spent
        return None, spent

    def _reach_root(self, key: tuple, x_in: float, x_out: float, xtol: float, x_deep: float | None = None
                    ) -> tuple[float | None, int]:
        """The reach edge of curve ``key`` between ``x_in`` (its IK branch exists) and ``x_out``
        (it does not): where the branch merges with another, its squared distance to the
        singularity (:meth:`AnalyticBranchIK.singularity_distance`, ~linear in s there) falls to
        0. Each step extrapolates that distance linearly from the last two points on the branch
        and probes just short of the predicted edge (an overshoot makes the next probe more
        cautious), closing the bracket from the converging side. ``x_deep``: a second point on
        the branch, farther from the edge. None without a closed-form IK. Returns the last point
        on the branch and the evaluations spent."""
        dist = getattr(self.backend, "singularity_distance", None)
        if dist is None:
            return None, 0
        label = key[0]
        f_a = dist(x_in, label)
        spent = 1
        if f_a is None:
            return None, spent
        a, b = x_in, x_out
        prev = None
        if x_deep is not None:
            f_d = dist(x_deep, label)
            spent += 1
            if f_d is not None:
                prev = (x_deep, f_d)
        shrink = 1e-3
        while abs(b - a) > xtol:
            x = None
            if prev is not None and f_a != prev[1]:
                x_star = a - f_a * (a - prev[0]) / (f_a - prev[1])
                if min(a, b) < x_star < max(a, b) or x_star == b:
                    x = a + (x_star - a) * (1.0 - shrink)
                elif (x_star - a) * (b - a) > 0:  # beyond b: the edge is near b
                    x = a + (b - a) * (1.0 - shrink)
            if x is None:
                x = 0.5 * (a + b)
            step = 0.45 * xtol
            if abs(x - a) < step:
                x = a + math.copysign(step, b - a)
            elif abs(x - b) < step:
                x = b - math.copysign(step, b - a)
            f = dist(x, label)
            spent += 1
            if f is not None:
                prev, a, f_a = (a, f_a), x, f
                shrink = max(1e-3, shrink * 0.1)
            else:
                b = x
                shrink = min(0.5, shrink * 10.0)
        return a, spent

    def _island_edge(self, key: tuple, m: float, out: float, held) -> tuple[float, int]:
        """An end of the island around ``m`` towards ``out``: regula falsi on the held slack,
        or (the branch has no IK solution at ``out``, or the slack does not change sign there)
        bisection on "the curve exists". Returns the last point on the island and evaluations."""
        x, k = self._limit_root(key, m, out, held, EDGE_XTOL)
        if x is not None:
            return x, k
        a, b = m, out
        if self.arrival_on(b, key).reachable:  # the curve does not end towards out: the node bounds it
            return b, k + 1
        k += 1
        while abs(b - a) > EDGE_XTOL:
            mid = 0.5 * (a + b)
            k += 1
            if self.arrival_on(mid, key).reachable:
                a = mid
            else:
                b = mid
        return a, k

    def located_edge(self, piece: "Piece", side: str, table: "ArrivalTable") -> tuple[float, int, float | None]:
        """:meth:`locate_edge` kept in the table: ``(edge [m], evaluations spent by this call,
        the curve's duration [s] at the edge or None)``. An edge depends on the robot, belt and
        start state only, like the table, so it is located once and is free for every later
        object (0 evaluations)."""
        ck = (piece.key, piece.first, piece.last, side)
        hit = table.located.get(ck)
        if hit is not None:
            return hit[0], 0, hit[1]
        n0 = self.evaluations
        x, _ = self.locate_edge(piece, side, table)
        rec = self.arrival_on(x, piece.key)  # usually the search's last "on" point (cached)
        table.located[ck] = (x, rec.duration if rec.reachable else None)
        if rec.reachable:
            table.edge_targets[(piece.key, x)] = rec.q
        return x, self.evaluations - n0, table.located[ck][1]  # every point evaluated here

    def locate_edge(self, piece: "Piece", side: str, table: "ArrivalTable", xtol: float = EDGE_XTOL) -> tuple[float, int]:
        """The exact end of ``piece`` on ``side`` ("left"/"right") to ``xtol`` [m]: the last
        belt coordinate still on the piece, and the number of point evaluations spent.

        A joint-limit or turning-direction edge is the zero of the (continuous) slack with the
        end node's 2*pi multiples held, found by regula falsi; a reach edge or a break where
        the target jumps (a label swap at a singularity) by bisection on "reachable and nearer
        the end node's target than the outside node's"."""
        if side == "left":
            inside, outside, exact = piece.first, piece.left_out, piece.lo_exact
        else:
            inside, outside, exact = piece.last, piece.right_out, piece.hi_exact
        if exact is not None:
            return exact, 0
        a = float(table.s[inside])
        if outside is None:
            return a, 0
        b = float(table.s[outside])
        T_in = table.targets[piece.key][inside]
        T_out = table.targets[piece.key][outside]
        spent = 0
        raw = table.raws.get(piece.key)
        if getattr(self, "_matched", False):
            # velocity-matched: t_r also ends where the belt's velocity needs more than a joint's
            # limit or the fastest motion leaves the limits on the way: regula falsi on the margin
            # of all three (checked on both sides of its zero), else the generic bisection on
            # "reachable" below, which finds every kind of edge
            if raw is not None and np.all(np.isfinite(raw[inside])) and np.all(np.isfinite(T_in)):
                x, n = self._matched_root(piece.key, a, b, self._held(raw[inside].tolist(), T_in.tolist()), xtol, T_in, T_out)
                spent += n
                if x is not None:
                    return x, spent
            raw = None
        if raw is not None and np.all(np.isfinite(raw[outside])) and np.all(np.isfinite(raw[inside])):
            q_in, q_out = raw[inside].tolist(), raw[outside].tolist()
            x, n = self._limit_root(piece.key, a, b, self._held(q_in, T_in.tolist()), xtol, q_in, q_out)
            spent += n
            if x is not None:
                return x, spent
            if np.all(np.isfinite(T_out)):
                # The target switched to other multiples coming into the limits (a limit-forced
                # switch): where they come in, checked on both sides of it.
                x, n = self._limit_root(piece.key, a, b, self._held(q_out, T_out.tolist()), xtol, q_in, q_out, -1.0)
                spent += n
                if x is not None:
                    step = math.copysign(xtol, b - a)
                    sides = []
                    for y in (x - step, x, x + step):
                        r = self.arrival_on(y, piece.key)
                        if not r.reachable:
                            sides.append(None)
                            continue
                        d_in, d_out = float(np.max(np.abs(r.q - T_in))), float(np.max(np.abs(r.q - T_out)))
                        sides.append(d_in < d_out)
                    spent += 3
                    for y, s0, s1 in ((x - step, sides[0], sides[1]), (x, sides[1], sides[2])):
                        if s0 is True and s1 is False:
                            return y, spent
        elif raw is not None and not np.all(np.isfinite(raw[outside])):
            deep = inside + (1 if side == "left" else -1)
            x_deep = float(table.s[deep]) if piece.first <= deep <= piece.last else None
            x, n = self._reach_root(piece.key, a, b, xtol, x_deep)
            spent += n
            if x is not None and self.arrival_on(x, piece.key).reachable:
                return x, spent
        has_out = bool(np.all(np.isfinite(T_out)))
        if has_out and getattr(self, "_matched", False) and float(np.max(np.abs(T_out - T_in))) < JUMP:
            has_out = False  # the same configuration on both sides: only where t_r is finite counts
        while abs(b - a) > xtol:
            m = 0.5 * (a + b)
            if not (min(a, b) < m < max(a, b)):
                break
            rec = self.arrival_on(m, piece.key)
            spent += 1
            on = rec.reachable and (
                not has_out or float(np.max(np.abs(rec.q - T_in))) < float(np.max(np.abs(rec.q - T_out)))
            )
            if on:
                a, T_in = m, np.asarray(rec.q)
            else:
                b = m
        return a, spent
