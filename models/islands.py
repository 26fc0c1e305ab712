"""Pieces of t_r's curves that the arrival table's nodes do not show (a part of
:class:`~intercept.models.arrival_table.TableMixin`): islands lying wholly between two nodes where
a joint grazes its band (golden-section search on the slack), slivers next to a reach edge or a
limit edge where the 2*pi multiples switch inside the cell, and under the velocity-matched rule
stretches between a velocity-matched edge and a limit edge inside one cell.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from intercept.search.tabulated import dip_cells, golden_until_nonnegative

from .edges import EDGE_XTOL, JUMP, EdgesMixin
from .piece import ArrivalTable, Piece

__all__ = ["IslandsMixin", "REACH_SLACK", "TWO_PI"]

TWO_PI = 2.0 * math.pi
REACH_SLACK = 0.5  # [rad or m]: slack deficits next to a reach edge that are checked for an island


class IslandsMixin(EdgesMixin):
    """Finding the pieces between nodes (the arrival model's evaluations, slack and edges)."""

    @staticmethod
    def _island_candidates(SL: np.ndarray, s: np.ndarray | None = None) -> list[tuple[int, int]]:
        """(curve, node) pairs where a slack row (one per curve) is negative at a local maximum
        close enough to 0 that it may peak above 0 between the node and a neighbour, or where
        the secants of the neighbouring cells meet above 0 (:func:`~intercept.search.tabulated.dip_cells`:
        the slack is piecewise smooth with kinks where its best 2*pi multiple or its worst joint
        changes)."""
        out = set(IslandsMixin._local_peaks(SL))
        if s is not None:
            xs = s.tolist()
            for k, row in enumerate(SL.tolist()):
                if not any(v < 0 for v in row if v == v):
                    continue
                for a, b in dip_cells(xs, [v if v == v else -math.inf for v in row]):
                    cell = [i for i in (a, b) if row[i] == row[i] and row[i] < 0]
                    if len(cell) == 2:
                        out.add((k, a if row[a] >= row[b] else b))
        return sorted(out)

    @staticmethod
    def _local_peaks(SL: np.ndarray) -> list[tuple[int, int]]:
        K, n = SL.shape
        with np.errstate(invalid="ignore"):
            neg = np.isfinite(SL) & (SL < 0)
            if not neg.any():
                return []
            left = np.full((K, n), np.nan)
            right = np.full((K, n), np.nan)
            left[:, 1:], right[:, :-1] = SL[:, :-1], SL[:, 1:]
            has = np.isfinite(left) | np.isfinite(right)
            peak = ~(left > SL) & ~(right > SL)
            change = np.fmax(np.abs(SL - left), np.abs(SL - right))
            near = SL + 1.5 * change >= 0
        ks, ii = np.nonzero(neg & has & peak & near)
        return list(zip(ks.tolist(), ii.tolist()))

    @staticmethod
    def _reach_island_candidates(SL: np.ndarray, depth: float = REACH_SLACK) -> list[tuple[int, int, int]]:
        """(curve, node i, node j) where the slack is negative at i but rises towards j, whose
        branch has no IK solution: near a reach edge the joints move like the square root of the
        distance to it, so the slack may cross 0 in the cell before the edge."""
        out = []
        K, n = SL.shape
        fin = np.isfinite(SL)
        for k in range(K):
            row, f = SL[k], fin[k]
            for i in np.nonzero(f & (SL[k] < 0) & (SL[k] >= -depth))[0].tolist():
                for j, o in ((i + 1, i - 1), (i - 1, i + 1)):
                    if 0 <= j < n and not f[j] and (not (0 <= o < n) or not f[o] or row[i] > row[o]):
                        out.append((k, i, j))
        return out

    def _reach_island(self, key: tuple, s: np.ndarray, sl: np.ndarray, i: int, j: int) -> tuple[list, int]:
        """The piece of curve ``key`` between node ``i`` (slack < 0) and its branch's reach edge
        towards node ``j``, if the slack is >= 0 at that edge: ``[limit edge, reach edge]``."""
        o = i - (j - i)
        deep = float(s[o]) if 0 <= o < s.size and np.isfinite(sl[o]) else None
        e, spent = self._reach_root(key, float(s[i]), float(s[j]), EDGE_XTOL, deep)
        if e is None:
            return [], spent
        rec = self.arrival_on(e, key)
        q_e = self.raw_on(e, key[0])
        spent += 2
        if not rec.reachable or q_e is None:
            return [], spent
        x, n = self._limit_root(key, e, float(s[i]), self._held(q_e, rec.q.tolist()), EDGE_XTOL, q_e)
        spent += n
        if x is None:
            return [], spent
        lo_x, hi_x = (x, e) if j > i else (e, x)
        a = min(i, j)
        return [Piece(key, a, a, a, a + 1, lo_x, hi_x, 0.5 * (lo_x + hi_x))], spent

    def _islands(self, key: tuple, s: np.ndarray, sl: np.ndarray, nodes=None) -> tuple[list, int]:
        """Pieces of curve ``key`` lying wholly between two nodes where a joint grazes its band
        (slack < 0 at every node, with a local maximum close enough to 0 that it may peak above
        0 in between): found by a golden-section search for the slack's maximum, their ends by
        :meth:`_limit_root`. Returns the pieces and the point evaluations spent."""
        label, direction = key
        out, spent = [], 0
        n = s.size
        neg = np.isfinite(sl) & (sl < 0)
        if not neg.any():
            return out, spent
        for i in (np.nonzero(neg)[0].tolist() if nodes is None else nodes):
            nb = [j for j in (i - 1, i + 1) if 0 <= j < n and np.isfinite(sl[j])]
            if nodes is None:
                if not nb or any(sl[j] > sl[i] for j in nb):
                    continue
                if sl[i] + 1.5 * max(abs(sl[i] - sl[j]) for j in nb) < 0:
                    continue
            a, b = float(s[max(i - 1, 0)]), float(s[min(i + 1, n - 1)])
            # Slope bound of the slack [1/m] (twice the steepest change between the nodes around):
            # stop once even that slope cannot lift the best value found above 0.
            h = float(s[1] - s[0]) if n > 1 else 1.0
            near = [sl[j] for j in range(max(i - 2, 0), min(i + 3, n)) if np.isfinite(sl[j])]
            slope = 2.0 * max((abs(x - y) for x, y in zip(near, near[1:])), default=0.0) / h

            raws: dict = {}

            def f(x):
                q = raws[x] = self.raw_on(x, label)
                return -math.inf if q is None else self.slack(q, direction)

            m, probes = golden_until_nonnegative(f, a, b, 1e-9, slope)
            spent += len(probes)
            if m is None:
                continue
            qm = raws[m]
            target = self.arrival_on(m, key)
            spent += 1
            if not target.reachable:
                continue
            held = self._held(qm, target.q)
            # The nearest node on each side of m bounds the island (the window's ends at the ends).
            left_node = float(s[i]) if m > s[i] else float(s[max(i - 1, 0)])
            right_node = float(s[i]) if m < s[i] else float(s[min(i + 1, n - 1)])
            lo_x, n1 = self._island_edge(key, m, left_node, held)
            hi_x, n2 = self._island_edge(key, m, right_node, held)
            spent += n1 + n2
            first = i - 1 if m < s[i] else i
            out.append(Piece(key, max(first, 0), max(first, 0), max(first, 0), min(first + 1, n - 1),
                             lo_x if lo_x is not None else m, hi_x if hi_x is not None else m, m))
        return out, spent

    def _matched_limit_islands(self, table: "ArrivalTable", pieces: list) -> tuple[list, int]:
        """Velocity-matched pieces lying between two nodes at a joint-limit edge: a cell where a
        curve's slack changes sign and its duration is inf at both nodes (at the node inside the
        limits the belt's velocity, or the fastest motion to it, breaks a limit). The curve may
        exist between that velocity-matched edge and the limit edge: located from the limit
        edge (regula falsi on the slack), checked there, and its other end by regula falsi on
        the velocity-matched margin (else bisection on "the curve exists"). Not sought where that
        margin (:meth:`_node_margins`) is negative at the node inside the limits and a linear trend
        between the nodes with half as much again keeps it so (the rule of the slack islands),
        nor a piece lying wholly between two velocity-matched edges in one cell with the slack
        >= 0 at both nodes. Returns the pieces and the evaluations spent."""
        out, spent = [], 0
        s = table.s
        have = {(p.key, p.first) for p in pieces if p.island}
        cells = []
        for key, sl in table.slack.items():
            dur = table.durations.get(key)
            raw = table.raws.get(key)
            if raw is None:
                continue
            fin = np.isfinite(sl)
            with np.errstate(invalid="ignore"):
                pos = sl >= 0.0
            for i in np.nonzero(fin[:-1] & fin[1:] & (pos[:-1] != pos[1:]))[0].tolist():
                if dur is not None and (np.isfinite(dur[i]) or np.isfinite(dur[i + 1])):
                    continue  # a piece ends in this cell: its edge is located as usual
                if (key, i) not in have:
                    cells.append((key, i, (i, i + 1) if pos[i] else (i + 1, i)))
        if not cells:
            return out, spent
        rows = np.array([table.raws[key][j] for key, _, ends in cells for j in ends])
        margins = self._node_margins(rows, [key[1] for key, _, _ in cells for _ in (0, 1)])
        for k, (key, i, (inside, outside)) in enumerate(cells):
            raw = table.raws[key]
            q_in, q_out = raw[inside].tolist(), raw[outside].tolist()
            m_in, m_out = margins[2 * k], margins[2 * k + 1]
            if m_in < 0.0 and m_in + 1.5 * abs(m_in - m_out) < 0.0:
                continue  # the belt's velocity or the fastest motion to it is out all across the cell
            held = self._best_held(q_in, key[1])
            x_e, n = self._limit_root(key, float(s[inside]), float(s[outside]), held, EDGE_XTOL, q_in, q_out)
            spent += n
            if x_e is None:
                continue
            rec, q_e = self.arrival_on(x_e, key), self.raw_on(x_e, key[0])
            spent += 2
            if not rec.reachable or q_e is None:
                continue  # the curve does not reach the limit edge (not sought further inside)
            T_e = np.asarray(rec.q, dtype=float)
            held = self._held(q_e, rec.q.tolist())  # the curve's own multiples there
            x_m, n = self._matched_root(key, x_e, float(s[inside]), held, EDGE_XTOL, T_e, np.full_like(T_e, np.nan))
            spent += n
            if x_m is None:
                x_m, n = self._island_edge(key, x_e, float(s[inside]), held)
                spent += n
            lo_x, hi_x = sorted((x_m, x_e))
            out.append(Piece(key, i, i, i, i + 1, lo_x, hi_x, 0.5 * (lo_x + hi_x)))
        return out, spent

    def _node_margins(self, rows: np.ndarray, directions: list) -> list:
        """The velocity-matched part of the margin at raw solutions ``rows`` (one per direction,
        on their default 2*pi multiples): ``1 - max |qd_j| / v_max_j`` of the joint velocity
        moving the tool with the belt, and the position-range slack of the fastest motion to
        that state (the Jacobians in one batch, no IK; -inf where singular)."""
        from .hold import target_velocities  # (hold.py imports the table's constants)
        from .timing.state import state_margin_1

        QD, ok = target_velocities(self.robot, self.conveyor, rows)
        out = []
        for q, qd, fine, direction in zip(rows.tolist(), QD.tolist(), ok.tolist(), directions):
            if not fine:
                out.append(-math.inf)
                continue
            vs = min(1.0 - abs(a) / v for a, v in zip(qd, self._v_l))
            target = [v + TWO_PI * k if r else v for v, k, r in zip(q, self._best_held(q, direction), self._rev_l)]
            vf = [min(max(a, -v), v) for a, v in zip(qd, self._v_l)]
            _, rs = state_margin_1(self._q0_l, target, self._v0_l, vf, self._v_l, self._a_l, self._lo_l, self._hi_l)
            out.append(min(vs, rs))
        return out

    def _best_held(self, q, direction: str) -> list:
        """The 2*pi multiples :meth:`slack` takes by default for a raw solution (each joint's
        nearest to the middle of its band)."""
        out = []
        for j, v in enumerate(q):
            if self._rev_l[j]:
                a, b = self._band(j, direction)
                out.append(round((0.5 * (a + b) - v) / TWO_PI))
            else:
                out.append(0)
        return out

    def _reach_cells(self, pieces: list, table: "ArrivalTable") -> tuple[list, int]:
        """Pieces ending next to a node where their branch has no IK solution (a reach edge in
        that cell), with a joint's target within REACH_SLACK of the end of its band there: near
        the reach edge the joints move like the square root of the distance to it, so the target
        may switch to other 2*pi multiples inside the cell (a limit-forced switch, or a forced
        base direction passing the start angle), and the curve then has a sliver of another
        piece before the edge. Such cells are resolved here: the piece's exact end, and the
        sliver as a piece of its own. Returns the pieces and the evaluations spent."""
        out, spent = [], 0
        s = table.s
        for pc in pieces:
            if pc.island:
                out.append(pc)
                continue
            raw = table.raws.get(pc.key)
            T = table.targets[pc.key]
            for side in ("left", "right"):
                inside, outside = (pc.first, pc.left_out) if side == "left" else (pc.last, pc.right_out)
                if outside is None or raw is None or not np.all(np.isfinite(raw[inside])):
                    continue
                if np.all(np.isfinite(raw[outside])):
                    if not np.all(np.isfinite(T[outside])):  # a limit edge: a sliver on other multiples?
                        pc, found, n = self._limit_cell(pc, side, inside, outside, table)
                        out.extend(found)
                        spent += n
                    continue
                q_in, T_in = raw[inside].tolist(), T[inside].tolist()
                held = self._held(q_in, T_in)
                deep = inside + (1 if side == "left" else -1)
                near = self.slack(q_in, pc.key[1], held) < REACH_SLACK
                if not near and self._swivel_joint and pc.key[1] in ("ccw", "cw"):
                    # The base's next representative towards the start angle may come into its
                    # band (the forced direction's long turn becoming a short one): how far it is,
                    # against twice the base's move over the neighbouring cell.
                    up = (pc.key[1] == "ccw") == (self._sign > 0)
                    gap = abs((T_in[0] - TWO_PI if up else T_in[0] + TWO_PI) - self._q0_l[0])
                    move = abs(T[deep][0] - T_in[0]) if pc.first <= deep <= pc.last else 0.0
                    near = gap < max(REACH_SLACK, 2.0 * move)
                if not near:
                    continue
                x_deep = float(s[deep]) if pc.first <= deep <= pc.last else None
                e, n = self._reach_root(pc.key, float(s[inside]), float(s[outside]), EDGE_XTOL, x_deep)
                spent += n
                if e is None:
                    continue
                q_e, rec_e = self.raw_on(e, pc.key[0]), self.arrival_on(e, pc.key)
                spent += 2
                if q_e is None:
                    continue
                if rec_e.reachable and float(np.max(np.abs(rec_e.q - np.array(T_in)))) < JUMP:
                    pc = replace(pc, **{("lo_exact" if side == "left" else "hi_exact"): e})  # no switch: the reach edge
                    continue
                # A switch inside the cell: where the end node's multiples leave their band, or
                # where the edge's multiples come into theirs.
                x, n = self._limit_root(pc.key, float(s[inside]), e, held, EDGE_XTOL, q_in, q_e)
                spent += n
                if x is None and rec_e.reachable:
                    x, n = self._limit_root(pc.key, float(s[inside]), e, self._held(q_e, rec_e.q.tolist()), EDGE_XTOL,
                                            q_in, q_e, -1.0)
                    spent += n
                if x is None:
                    continue
                pc = replace(pc, **{("lo_exact" if side == "left" else "hi_exact"): x})
                if rec_e.reachable:  # the sliver up to the reach edge, on the edge's multiples
                    step = math.copysign(EDGE_XTOL, e - x)
                    a, b = sorted((x + step, e))
                    if b > a:
                        node = min(inside, outside)
                        out.append(Piece(pc.key, node, node, node, node + 1, a, b, 0.5 * (a + b)))
            out.append(pc)
        return out, spent

    def _limit_cell(self, pc: Piece, side: str, inside: int, outside: int, table: "ArrivalTable"):
        """A piece ending at a joint-limit edge between nodes ``inside`` and ``outside``: if
        other 2*pi multiples than the end node's are the best at ``outside`` (the slack with the
        end node's multiples differs from the best slack there), the curve may switch to them
        before it ends, leaving a sliver on them. Returns the piece (its exact end set if a
        sliver was found), the sliver pieces and the evaluations spent."""
        key = pc.key
        raw, T, s = table.raws[key], table.targets[key], table.s
        q_in, q_out = raw[inside].tolist(), raw[outside].tolist()
        held = self._held(q_in, T[inside].tolist())
        if abs(self.slack(q_out, key[1], held) - float(table.slack[key][outside])) < 1e-9:
            return pc, [], 0  # the same multiples are the best outside: an ordinary limit edge
        x_in, x_out = float(s[inside]), float(s[outside])
        x, spent = self._limit_root(key, x_in, x_out, held, EDGE_XTOL, q_in, q_out)
        if x is None:
            return pc, [], spent
        step = math.copysign(EDGE_XTOL, x_out - x_in)
        beyond = x + step
        rec, q_b = self.arrival_on(beyond, key), self.raw_on(beyond, key[0])
        spent += 2
        pc = replace(pc, **{("lo_exact" if side == "left" else "hi_exact"): x})
        if not rec.reachable or q_b is None:
            return pc, [], spent
        e, n = self._limit_root(key, beyond, x_out, self._held(q_b, rec.q.tolist()), EDGE_XTOL, q_b, q_out)
        spent += n
        e = beyond if e is None else e
        a, b = sorted((beyond, e))
        node = min(inside, outside)
        return pc, [Piece(key, node, node, node, node + 1, a, b, 0.5 * (a + b))], spent
