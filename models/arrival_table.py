"""The arrival table of t_r's curves: pieces, exact edges, islands (the part of
:class:`~intercept.models.arrival.ArrivalModel` that knows where each curve exists).

Every (IK branch, base direction) curve of t_r is tabulated once on a grid over the tracking
window (:class:`ArrivalTable`, shared by every object on the same belt). Where a curve is finite
and continuous is read off the table (:class:`Piece`); its ends are made exact (to 1e-9 m) where
they matter: joint-limit and turning-direction edges as zeros of a continuous joint-limit slack
(regula falsi), reach edges as zeros of the squared distance to the singularity where two
configurations merge (secant). Pieces lying between two nodes (a joint grazing its limit, next
to a reach edge, a switch of 2*pi multiples just before an edge) are found when the table is built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from intercept.search.tabulated import dip_cells, golden_until_nonnegative

from .edges import EDGE_XTOL, JUMP, EdgesMixin

__all__ = ["ArrivalTable", "Piece", "TableMixin", "DIRECTIONS", "EDGE_XTOL", "JUMP", "GRID_STEP", "GRID_MAX", "REACH_SLACK"]

TWO_PI = 2.0 * math.pi
DIRECTIONS = ("ccw", "cw", "none")  # curve direction codes 0, 1, 2 (curve code: label * 3 + direction)
GRID_STEP = 0.03  # [m]: table node spacing along the window
GRID_MAX = 400  # nodes at most (a wider window gets a coarser grid)
REACH_SLACK = 0.5  # [rad or m]: slack deficits next to a reach edge that are checked for an island


@dataclass(frozen=True)
class Piece:
    """A stretch of one curve of t_r on which it is finite and continuous.

    Attributes:
        key: the curve ``(branch label, direction)``.
        first, last: indices of its first and last table node (for an *island*, a piece lying
            between two nodes, both are the index of the node before it).
        left_out, right_out: indices of the table nodes just outside it (None where the piece
            runs to the end of the table, i.e. of the tracking window).
        lo_exact, hi_exact: its exact ends [m] where already located (islands, and ends next to a
            reach edge resolved when the table was built), else None.
        probe: a belt coordinate [m] inside an island (None for other pieces).
    """

    key: tuple
    first: int
    last: int
    left_out: int | None
    right_out: int | None
    lo_exact: float | None = None
    hi_exact: float | None = None
    probe: float | None = None

    @property
    def island(self) -> bool:
        return self.probe is not None


@dataclass
class ArrivalTable:
    """t_r's curves on a grid of belt coordinates (durations from the start, no clock offset).

    Attributes:
        s: node coordinates [m], increasing, from the window's start to its end (``s_list``:
            the same as a list; ``duration_lists``: ``durations`` as lists).
        durations: curve key -> durations [s] at the nodes (inf where the curve does not exist).
        targets: curve key -> joint targets at the nodes (n, nq) (NaN rows where absent).
        slack: curve key -> joint-limit slack at the nodes (see :meth:`ArrivalModel.slack`;
            NaN where the branch has no IK solution).
        raws: curve key -> the raw IK solutions at the nodes (n, nq) (NaN rows where absent).
        pieces: the curves' pieces, in order of their first node.
    """

    s: np.ndarray
    durations: dict
    targets: dict
    slack: dict = field(default_factory=dict)
    raws: dict = field(default_factory=dict)
    pieces: list = field(default_factory=list)
    extra_evaluations: int = 0
    #: located exact edges: (curve key, first, last, side) -> (edge [m], duration there [s] or None)
    located: dict = field(default_factory=dict)
    #: the curve's joint target at each located edge: (curve key, edge [m]) -> target
    edge_targets: dict = field(default_factory=dict)

    def __post_init__(self):
        self.s_list = self.s.tolist()
        self.node_index = {x: i for i, x in enumerate(self.s_list)}
        self.duration_lists = {k: v.tolist() for k, v in self.durations.items()}

    @property
    def evaluations(self) -> int:
        """Belt points evaluated to build the table (one IK of all branches each), with the
        point evaluations spent looking for islands between nodes."""
        return int(self.s.size) + self.extra_evaluations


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



class TableMixin(EdgesMixin):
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

    @staticmethod
    def _island_candidates(SL: np.ndarray, s: np.ndarray | None = None) -> list[tuple[int, int]]:
        """(curve, node) pairs where a slack row (one per curve) is negative at a local maximum
        close enough to 0 that it may peak above 0 between the node and a neighbour, or where
        the secants of the neighbouring cells meet above 0 (:func:`~intercept.search.tabulated.dip_cells`:
        the slack is piecewise smooth with kinks where its best 2*pi multiple or its worst joint
        changes)."""
        out = set(TableMixin._local_peaks(SL))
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
