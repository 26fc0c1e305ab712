"""The arrival table of t_r's curves: pieces, exact edges, islands (the part of
:class:`~intercept.models.arrival.ArrivalModel` that knows where each curve exists).

Every (IK branch, base direction) curve of t_r is tabulated once on a grid over the tracking
window (:class:`ArrivalTable`, shared by every object on the same belt). Where a curve is finite
and continuous is read off the table (:class:`Piece`); its ends are made exact (to 1e-9 m) where
they matter: joint-limit and turning-direction edges as zeros of a continuous joint-limit slack
(regula falsi), reach edges as zeros of the squared distance to the singularity where two
configurations merge (secant). Pieces lying between two nodes (a joint grazing its limit, next
to a reach edge, a switch of 2*pi multiples just before an edge, a velocity-matched stretch next
to a limit edge) are found when the table is built (:mod:`.islands`); the data types are in
:mod:`.piece`.
"""

from __future__ import annotations

import math

import numpy as np

from .edges import EDGE_XTOL, JUMP
from .islands import REACH_SLACK, IslandsMixin
from .piece import ArrivalTable, Piece

__all__ = ["ArrivalTable", "Piece", "TableMixin", "DIRECTIONS", "EDGE_XTOL", "JUMP", "GRID_STEP", "GRID_MAX", "REACH_SLACK"]

TWO_PI = 2.0 * math.pi
DIRECTIONS = ("ccw", "cw", "none")  # curve direction codes 0, 1, 2 (curve code: label * 3 + direction)
GRID_STEP = 0.03  # [m]: table node spacing along the window
GRID_MAX = 400  # nodes at most (a wider window gets a coarser grid)


def _continuous(T_a: np.ndarray, T_b: np.ndarray, lo: np.ndarray, hi: np.ndarray, rev: np.ndarray,
                swivel_joint: bool) -> bool:
    """Is a curve continuous between two adjacent nodes with targets ``T_a``, ``T_b``?

    A target change larger than JUMP breaks it, except where a non-base revolute joint's nearest
    representative switches from one side of the start angle to the other with both
    representatives within the limits at both nodes: the joint's travel is the same either way there, so t_r
    (the minimum over representatives) is continuous. A base joint under a turning direction
    rule, a limit-forced switch or a label swap at a singularity are real breaks."""
    dq = T_b - T_a
    big = np.abs(dq) >= JUMP
    if not big.any():
        return True
    for j in np.nonzero(big)[0]:
        if not rev[j] or (j == 0 and swivel_joint):
            return False
        k = round(dq[j] / TWO_PI)
        held = T_b[j] - TWO_PI * k  # node b's angle on node a's representative
        ahead = T_a[j] + TWO_PI * k  # node a's angle on node b's representative
        if k == 0 or abs(held - T_a[j]) >= JUMP or not (lo[j] <= held <= hi[j] and lo[j] <= ahead <= hi[j]):
            return False
    return True


def _split_pieces(key: tuple, fin: list, smooth: list, T: np.ndarray, lo, hi, rev, swivel_joint: bool) -> list[Piece]:
    """Runs of nodes where curve ``key`` is finite (``fin``) and continuous between neighbours
    (``smooth``: no target change of JUMP or more; otherwise :func:`_continuous` decides)."""
    out: list[Piece] = []
    n = len(fin)
    i = 0
    while i < n:
        if not fin[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and fin[j + 1] and (smooth[j] or _continuous(T[j], T[j + 1], lo, hi, rev, swivel_joint)):
            j += 1
        out.append(Piece(key, i, j, i - 1 if i > 0 else None, j + 1 if j + 1 < n else None))
        i = j + 1
    return out



class TableMixin(IslandsMixin):
    """The table, slack, edge and island methods of :class:`~intercept.models.arrival.ArrivalModel`
    (they use its candidates, records and cached evaluations)."""

    # ------------------------------------------------------------------ joint-limit slack
    def _band(self, j: int, direction: str) -> tuple[float, float]:
        """The interval a joint's target must lie in: its limits, cut at the start angle for a
        base joint under a turning direction (ccw: at or beyond it in the ccw sense)."""
        lo, hi = self._lo_l[j], self._hi_l[j]
        if j == 0 and self._swivel_joint and direction in ("ccw", "cw"):
            up = (direction == "ccw") == (self._sign > 0)
            return (self._q0_l[0], hi) if up else (lo, self._q0_l[0])
        return lo, hi

    def slack(self, q, direction: str, held=None) -> float:
        """Joint-limit slack of a raw IK solution ``q`` for a curve direction: the largest
        distance [rad or m] by which every joint's target stays inside its band, negative by how
        far the worst joint is outside. Continuous along the belt, so its zeros are the curve's
        limit edges. ``held``: per-joint 2*pi multiples to use (default: each joint's best)."""
        worst = math.inf
        for j in range(len(q)):
            a, b = self._band(j, direction)
            v = q[j]
            if self._rev_l[j]:
                k = held[j] if held is not None else round((0.5 * (a + b) - v) / TWO_PI)
                v = v + TWO_PI * k
            m = min(v - a, b - v)
            if m < worst:
                worst = m
        return worst

    def _slack_rows(self, Q: np.ndarray, direction: str) -> np.ndarray:
        """:meth:`slack` of every row of ``Q`` (best multiples), vectorised."""
        n = Q.shape[1]
        bands = np.array([self._band(j, direction) for j in range(n)])
        a, b = bands[:, 0], bands[:, 1]
        k = np.round((0.5 * (a + b) - Q) / TWO_PI)
        V = np.where(self._rev, Q + TWO_PI * k, Q)
        return np.minimum(V - a, b - V).min(axis=1)

    def raw_on(self, s: float, label: int):
        """The raw IK solution (list) with branch ``label`` at ``s`` [m], or None."""
        for q, lab in self._solve(float(s)):
            if lab == label:
                return q
        return None

    def _directions(self) -> tuple:
        if not self._swivel_joint:
            return ("none",)
        return {"any": ("ccw", "cw"), "ccw": ("ccw",), "cw": ("cw",)}[self.swivel]

    def _held(self, q_raw, target) -> list:
        return [round((t - v) / TWO_PI) if r else 0 for t, v, r in zip(target, q_raw, self._rev_l)]

    def _table_key(self) -> tuple:
        v0 = None if self.v0 is None else tuple(np.asarray(self.v0).tolist())
        return ("table", self.timing.name, self.swivel, self.branch, v0, getattr(self, "catch", "at-rest"))

    def table(self) -> tuple[ArrivalTable, bool]:
        """The curves tabulated over the tracking window, and whether this call built it.

        Shared by every model of the same robot, belt and start configuration with the same
        rules (it does not depend on t_now or the object)."""
        key = self._table_key()
        hit = self._shared.get("tables", {}).get(key)
        if hit is not None:
            return hit, False
        conv = self.conveyor
        width = conv.s_max - conv.s_min
        # velocity-matched: t_r also ends where the belt's velocity or the fastest motion
        # breaks a joint limit, and no slack finds such a stretch between two nodes: a finer grid
        step = GRID_STEP / 3.0 if getattr(self, "_matched", False) else GRID_STEP
        n = min(GRID_MAX, max(3, int(math.ceil(width / step)) + 1))
        s = np.linspace(conv.s_min, conv.s_max, n)
        Q, L, own = self.backend.solve_flat(s)
        self._count(int(s.size))
        durations: dict = {}
        targets: dict = {}
        slack: dict = {}
        raws: dict = {}
        if len(Q):
            T, Lc, dcode, dur, rows = self.candidates(Q, L)
            self._scatter(Lc * 3 + dcode, own[rows], dur, T, n, durations, targets, np.inf, fastest=True)
            allowed = np.nonzero(self._allowed_labels(L))[0]
            for didx, direction in enumerate(DIRECTIONS):
                if direction not in self._directions():
                    continue
                sl = self._slack_rows(Q[allowed], direction)
                self._scatter(L[allowed] * 3 + didx, own[allowed], sl, Q[allowed], n, slack, raws, np.nan, fastest=False)
        table = ArrivalTable(s, durations, targets, slack, raws)
        pieces = []
        if durations:
            keys = sorted(durations)
            fin = np.isfinite(np.array([durations[k] for k in keys]))
            TT = np.array([targets[k] for k in keys])
            with np.errstate(invalid="ignore"):
                smooth = (np.abs(np.diff(TT, axis=1)) < JUMP).all(axis=2)
            for k, f, sm, T in zip(keys, fin.tolist(), smooth.tolist(), TT):
                pieces.extend(_split_pieces(k, f, sm, T, self._lo, self._hi, self._rev, self._swivel_joint))
        extra = 0
        if slack:
            keys = sorted(slack)
            SL = np.array([slack[k] for k in keys])
            for k, i in self._island_candidates(SL, s):
                found, spent = self._islands(keys[k], s, SL[k], [i])
                pieces.extend(found)
                extra += spent
            for k, i, j in self._reach_island_candidates(SL):
                found, spent = self._reach_island(keys[k], s, SL[k], i, j)
                pieces.extend(found)
                extra += spent
        pieces, spent = self._reach_cells(pieces, table)
        extra += spent
        if getattr(self, "_matched", False) and slack:
            found, spent = self._matched_limit_islands(table, pieces)
            pieces.extend(found)
            extra += spent
        pieces.sort(key=lambda p: (p.first, p.key))
        table.pieces = pieces
        table.extra_evaluations = extra
        tables = self._shared.setdefault("tables", {})
        if len(tables) >= 32:  # bounded: rules x timing laws x start velocities seen
            tables.clear()
        tables[key] = table
        return table, True

    @staticmethod
    def _scatter(code, owner, value, rows, n, values: dict, vectors: dict, fill, fastest: bool) -> None:
        """Per curve code (label * 3 + direction index) and node, the row with the smallest
        (``fastest``) or largest value: ``values[key]`` (n,) and ``vectors[key]`` (n, nq) arrays."""
        if not len(code):
            return
        order = np.lexsort((value if fastest else -value, code * n + owner))
        cell = (code * n + owner)[order]
        keep = order[np.concatenate(([True], cell[1:] != cell[:-1]))]
        codes, idx = np.unique(code[keep], return_inverse=True)
        V = np.full((len(codes), n), fill, dtype=float)
        R = np.full((len(codes), n, rows.shape[1]), np.nan)
        V[idx, owner[keep]] = value[keep]
        R[idx, owner[keep]] = rows[keep]
        for i, c in enumerate(codes.tolist()):
            key = (c // 3, DIRECTIONS[c % 3])
            values[key] = V[i]
            vectors[key] = R[i]
