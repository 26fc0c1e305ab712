"""Robot arrival time t_r(s): every IK branch, joint target choice, synchronised timing.

At belt coordinate ``s`` the grasp pose has a finite set of IK solutions (up to 8 for a 6R arm,
from the closed form of :mod:`.analytic_ik`; one, on the start configuration's branch, from the
numeric fallback of :mod:`.ik`). Each solution gives joint targets: per revolute joint the
representative angle (shifted by multiples of 2*pi) within the joint limits nearest to the start
angle, prismatic joints unshifted, and for a vertical base ("swivel") joint the nearest
representative in each allowed turning direction (``ccw``: the base angle grows about +z seen
from above, ``cw``: it shrinks; ``any``: both). Every (branch, direction) pair is a *curve*
t_r(s; branch, direction), the synchronised duration of the timing law from the start state to
its target; t_r(s) is the minimum over the curves the scenario's rules allow (``branch="any"``:
every branch; ``"start"``: the start configuration's branch only).

Where each curve is finite and continuous is tabulated once per arrival model on a grid over the
tracking window (:class:`ArrivalTable`); its pieces' ends are located exactly (to 1e-9 m) by
bisection on demand (:meth:`ArrivalModel.locate_edge`).
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from intercept.exceptions import InvalidInput

from .analytic_ik import branch_name
from .robot import Robot

__all__ = ["SWIVEL_DIRECTIONS", "BRANCH_RULES", "RobotArrival", "ArrivalModel", "ArrivalTable", "Piece", "CurveKey"]

SWIVEL_DIRECTIONS = ("any", "cw", "ccw")
BRANCH_RULES = ("any", "start")
TWO_PI = 2.0 * math.pi
EDGE_XTOL = 1e-9  # [m]: exact piece edges are located to this
JUMP = 0.5 * math.pi  # [rad or m]: a target change this large between table nodes breaks a curve
GRID_STEP = 0.02  # [m]: table node spacing along the window
GRID_MAX = 400  # nodes at most (a wider window gets a coarser grid)
CACHE_SIZE = 4096  # arrival records kept per model (least recently used dropped)

#: A curve of t_r: (branch label, base direction). Label -1: the numeric IK's one branch.
CurveKey = tuple


@dataclass(frozen=True)
class RobotArrival:
    """The robot's arrival at belt coordinate ``s``.

    Attributes:
        s: belt coordinate [m].
        time: arrival time t_r(s) in [s] (absolute, on the scenario's clock); ``inf`` if unreachable.
        duration: motion duration [s] from the start; ``inf`` if unreachable.
        q: joint target [rad] (prismatic joints in [m]), or None if unreachable.
        swivel: base joint turning direction used ("cw", "ccw", or "none" if it does not move).
        reason: why it is unreachable ("" when reachable).
        branch: configuration of the target, "front/up/noflip" etc. (see
            :func:`~intercept.models.analytic_ik.branch_name`), "numeric" for the numeric IK's
            branch, None when unreachable.
        key: the curve ``(branch label, base direction)`` the target lies on (None if unreachable).
    """

    s: float
    time: float
    duration: float
    q: np.ndarray | None
    swivel: str
    reason: str = ""
    branch: str | None = None
    key: tuple | None = None

    @property
    def reachable(self) -> bool:
        return self.q is not None


@dataclass(frozen=True)
class Piece:
    """A stretch of one curve of t_r on which it is finite and continuous.

    Attributes:
        key: the curve ``(branch label, direction)``.
        first, last: indices of its first and last table node.
        left_out, right_out: indices of the table nodes just outside it (None where the piece
            runs to the end of the table, i.e. of the tracking window).
    """

    key: tuple
    first: int
    last: int
    left_out: int | None
    right_out: int | None


@dataclass
class ArrivalTable:
    """t_r's curves on a grid of belt coordinates (durations from the start, no clock offset).

    Attributes:
        s: node coordinates [m], increasing, from the window's start to its end.
        durations: curve key -> durations [s] at the nodes (inf where the curve does not exist).
        targets: curve key -> joint targets at the nodes (n, nq) (NaN rows where absent).
        pieces: the curves' pieces, in order of their first node.
    """

    s: np.ndarray
    durations: dict
    targets: dict
    pieces: list = field(default_factory=list)

    @property
    def evaluations(self) -> int:
        """Belt points evaluated to build the table (one IK of all branches each)."""
        return int(self.s.size)


def _split_pieces(key: tuple, d: np.ndarray, T: np.ndarray) -> list[Piece]:
    out: list[Piece] = []
    n = d.size
    i = 0
    while i < n:
        if not math.isfinite(d[i]):
            i += 1
            continue
        j = i
        while j + 1 < n and math.isfinite(d[j + 1]) and float(np.max(np.abs(T[j + 1] - T[j]))) < JUMP:
            j += 1
        out.append(Piece(key, i, j, i - 1 if i > 0 else None, j + 1 if j + 1 < n else None))
        i = j + 1
    return out


class ArrivalModel:
    """Evaluates t_r(s) for one robot, belt, start state, swivel and branch rule and timing law.

    Thread-safe: the record cache is guarded by a lock and bounded (least recently used
    records dropped), the IK back ends keep no state between calls.

    Args:
        robot: the robot.
        conveyor: the belt.
        backend: IK of the grasp pose at ``s``: ``solve(s) -> (Q (k, nq), labels (k,))``.
        q0: start configuration.
        t_now: start time [s].
        timing: a timing law with ``duration(q_from, q_to, v_from)``.
        swivel: "any", "cw" or "ccw".
        branch: "any" (every IK branch) or "start" (the start configuration's).
        start_labels: branch labels of the start configuration (for ``branch="start"``).
        v0: start joint velocity (None: at rest).
        shared: a dict shared by models of the same robot, belt and start configuration, where
            the tables are kept (they do not depend on t_now or the object).
    """

    def __init__(self, robot: Robot, conveyor, backend, q0, t_now: float, timing, swivel: str = "any",
                 branch: str = "any", start_labels=None, v0=None, shared: dict | None = None):
        if swivel not in SWIVEL_DIRECTIONS:
            raise InvalidInput(f"swivel = {swivel!r}; expected one of {', '.join(SWIVEL_DIRECTIONS)}")
        if swivel != "any" and not robot.base_is_vertical:
            raise InvalidInput(f"swivel = {swivel!r} needs a base joint about the vertical axis; robot {robot.name!r} has none")
        if branch not in BRANCH_RULES:
            raise InvalidInput(f"branch = {branch!r}; expected one of {', '.join(BRANCH_RULES)}")
        self.robot, self.conveyor, self.backend = robot, conveyor, backend
        self.q0 = np.asarray(q0, dtype=float)
        self.t_now = float(t_now)
        self.timing, self.swivel, self.branch, self.v0 = timing, swivel, branch, v0
        self.start_labels = frozenset(start_labels) if start_labels is not None else None
        self._cache: OrderedDict = OrderedDict()
        self._lock = threading.Lock()
        self._shared = shared if shared is not None else {}
        self._lo = robot.q_lower
        self._hi = robot.q_upper
        self._rev = robot.revolute
        self._swivel_joint = bool(robot.revolute[0] and robot.base_is_vertical)
        self._sign = robot.base_axis_sign
        self._trapezoid = getattr(timing, "name", "") == "trapezoid"
        self._v = np.asarray(robot.v_max, dtype=float)
        self._a = np.asarray(robot.a_max, dtype=float)
        self._v2a = self._v ** 2 / self._a

    # ------------------------------------------------------------------ candidates
    def _allowed_labels(self, labels: np.ndarray) -> np.ndarray:
        if self.branch == "any" or self.start_labels is None:
            return np.ones(labels.shape, dtype=bool)
        return np.isin(labels, list(self.start_labels))

    def candidates(self, Q: np.ndarray, labels: np.ndarray, swivel: str | None = None):
        """Joint targets of IK solutions ``Q`` (k, nq): ``(targets (m, nq), labels (m,),
        directions (m,) of "ccw"/"cw"/"none", durations (m,) [s])``, one row per admissible
        (solution, base direction) with every joint within its limits."""
        swivel = self.swivel if swivel is None else swivel
        keep = self._allowed_labels(labels)
        Q, labels = Q[keep], labels[keep]
        n = self.q0.size
        empty = (np.zeros((0, n)), np.zeros(0, dtype=int), np.zeros(0, dtype="<U4"), np.zeros(0))
        if len(Q) == 0:
            return empty
        lo, hi, q0, rev = self._lo, self._hi, self.q0, self._rev
        k_lo = np.ceil((lo - Q) / TWO_PI - 1e-12)
        k_hi = np.floor((hi - Q) / TWO_PI + 1e-12)
        k_near = np.clip(np.round((q0 - Q) / TWO_PI), k_lo, k_hi)
        T = np.where(rev, Q + TWO_PI * k_near, Q)
        ok = np.where(rev, k_lo <= k_hi, (Q >= lo - 1e-12) & (Q <= hi + 1e-12)).all(axis=1)
        if self._swivel_joint:
            v = Q[:, 0]
            up = np.maximum(np.ceil((q0[0] - 1e-12 - v) / TWO_PI), k_lo[:, 0])
            down = np.minimum(np.floor((q0[0] + 1e-12 - v) / TWO_PI), k_hi[:, 0])
            ok_up, ok_down = ok & (up <= k_hi[:, 0]), ok & (down >= k_lo[:, 0])
            T_up, T_down = T.copy(), T.copy()
            T_up[:, 0] = v + TWO_PI * up
            T_down[:, 0] = v + TWO_PI * down
            # +1: the base angle grows counter-clockwise seen from above.
            (T_ccw, ok_ccw), (T_cw, ok_cw) = ((T_up, ok_up), (T_down, ok_down)) if self._sign > 0 else ((T_down, ok_down), (T_up, ok_up))
            parts = []
            if swivel in ("any", "ccw"):
                parts.append((T_ccw[ok_ccw], labels[ok_ccw], "ccw"))
            if swivel in ("any", "cw"):
                parts.append((T_cw[ok_cw], labels[ok_cw], "cw"))
            T = np.vstack([p[0] for p in parts])
            L = np.concatenate([p[1] for p in parts])
            D = np.concatenate([np.full(len(p[1]), p[2], dtype="<U4") for p in parts])
        else:
            T, L = T[ok], labels[ok]
            D = np.full(len(L), "none", dtype="<U4")
        if len(T) == 0:
            return empty
        return T, L, D, self._durations(T)

    def _durations(self, T: np.ndarray) -> np.ndarray:
        if self._trapezoid:
            d = np.abs(T - self.q0)
            t = np.where(d < self._v2a, 2.0 * np.sqrt(d / self._a), d / self._v + self._v / self._a)
            return t.max(axis=1)
        return np.array([float(self.timing.duration(self.q0, row, self.v0)) for row in T])

    # ------------------------------------------------------------------ records
    def _record(self, s: float, T, L, D, dur, i: int | None, reason: str) -> RobotArrival:
        if i is None:
            return RobotArrival(s, math.inf, math.inf, None, "none", reason)
        q = np.array(T[i], dtype=float)
        q.setflags(write=False)
        label, direction = int(L[i]), str(D[i])
        swivel = direction if abs(q[0] - self.q0[0]) >= 1e-12 else "none"
        d = float(dur[i])
        return RobotArrival(s, self.t_now + d, d, q, swivel, "", branch_name(label), (label, direction))

    def _solve(self, s: float):
        s = float(s)
        if math.isnan(s):
            raise InvalidInput("belt coordinate s is NaN")
        return self.backend.solve(s)

    def arrival(self, s: float, swivel: str | None = None) -> RobotArrival:
        """The fastest admissible arrival at ``s`` [m] (cached per (s, swivel))."""
        key = (float(s), swivel)
        with self._lock:
            hit = self._cache.get(key)
            if hit is not None:
                self._cache.move_to_end(key)
                return hit
        Q, labels = self._solve(s)
        if len(Q) == 0:
            rec = RobotArrival(float(s), math.inf, math.inf, None, "none", "grasp pose out of the arm's reach")
        else:
            T, L, D, dur = self.candidates(Q, labels, swivel)
            if len(T) == 0:
                rule = swivel or self.swivel
                why = "every IK solution violates a joint limit" if self.branch == "any" else \
                    "the start configuration's IK branch is out of reach or violates a joint limit"
                rec = RobotArrival(float(s), math.inf, math.inf, None, "none", why + ("" if rule == "any" else f" for swivel {rule}"))
            else:
                rec = self._record(float(s), T, L, D, dur, int(np.argmin(dur)), "")
        self._remember(key, rec)
        return rec

    def _remember(self, key, rec) -> None:
        with self._lock:
            self._cache[key] = rec
            if len(self._cache) > CACHE_SIZE:
                self._cache.popitem(last=False)

    def arrival_on(self, s: float, key: tuple) -> RobotArrival:
        """The arrival at ``s`` [m] on one curve ``key = (branch label, direction)``."""
        ck = (float(s), "curve", key)
        with self._lock:
            hit = self._cache.get(ck)
            if hit is not None:
                return hit
        Q, labels = self._solve(s)
        rec = None
        if len(Q):
            sel = labels == key[0]
            if sel.any():
                T, L, D, dur = self.candidates(Q[sel], labels[sel], key[1] if key[1] != "none" else None)
                for i in range(len(T)):
                    if D[i] == key[1]:
                        rec = self._record(float(s), T, L, D, dur, i, "")
                        break
        if rec is None:
            rec = RobotArrival(float(s), math.inf, math.inf, None, "none", f"curve {branch_name(key[0])}/{key[1]} does not reach s")
        self._remember(ck, rec)
        return rec

    def time(self, s: float, swivel: str | None = None) -> float:
        """t_r(s) in [s] on the scenario's clock (``inf`` where unreachable)."""
        return self.arrival(s, swivel).time

    def times(self, s) -> np.ndarray:
        """t_r at every belt coordinate of ``s`` (array-like) in [s]; one batched IK call."""
        s = np.asarray(s, dtype=float).reshape(-1)
        if np.isnan(s).any():
            raise InvalidInput("belt coordinates contain NaN")
        out = np.full(s.size, math.inf)
        Qs, Ls = self.backend.solve_many(s)
        rows, owners, labels = [], [], []
        for i, (Q, L) in enumerate(zip(Qs, Ls)):
            if len(Q):
                rows.append(Q)
                labels.append(L)
                owners.append(np.full(len(Q), i))
        if rows:
            Q, L, own = np.vstack(rows), np.concatenate(labels), np.concatenate(owners)
            _, _, _, dur = self.candidates(Q, L)
            np.minimum.at(out, own[self.candidates_index(Q, L)], dur)
        return self.t_now + out

    def candidates_index(self, Q, L) -> np.ndarray:
        """Row index into ``Q`` of each row of ``candidates(Q, L)``."""
        keep = np.nonzero(self._allowed_labels(L))[0]
        Qk = Q[keep]
        lo, hi, q0, rev = self._lo, self._hi, self.q0, self._rev
        k_lo = np.ceil((lo - Qk) / TWO_PI - 1e-12)
        k_hi = np.floor((hi - Qk) / TWO_PI + 1e-12)
        ok = np.where(rev, k_lo <= k_hi, (Qk >= lo - 1e-12) & (Qk <= hi + 1e-12)).all(axis=1)
        if not self._swivel_joint:
            return keep[ok]
        v = Qk[:, 0]
        up = np.maximum(np.ceil((q0[0] - 1e-12 - v) / TWO_PI), k_lo[:, 0])
        down = np.minimum(np.floor((q0[0] + 1e-12 - v) / TWO_PI), k_hi[:, 0])
        ok_up, ok_down = ok & (up <= k_hi[:, 0]), ok & (down >= k_lo[:, 0])
        ok_ccw, ok_cw = (ok_up, ok_down) if self._sign > 0 else (ok_down, ok_up)
        parts = []
        if self.swivel in ("any", "ccw"):
            parts.append(keep[ok_ccw])
        if self.swivel in ("any", "cw"):
            parts.append(keep[ok_cw])
        return np.concatenate(parts)

    # ------------------------------------------------------------------ table and pieces
    def _table_key(self) -> tuple:
        v0 = None if self.v0 is None else tuple(np.asarray(self.v0).tolist())
        return ("table", self.timing.name, self.swivel, self.branch, v0)

    def table(self) -> tuple[ArrivalTable, bool]:
        """The curves tabulated over the tracking window, and whether this call built it.

        Shared by every model of the same robot, belt and start configuration with the same
        rules (it does not depend on t_now or the object)."""
        key = self._table_key()
        hit = self._shared.get(key)
        if hit is not None:
            return hit, False
        conv = self.conveyor
        width = conv.s_max - conv.s_min
        n = min(GRID_MAX, max(3, int(math.ceil(width / GRID_STEP)) + 1))
        s = np.linspace(conv.s_min, conv.s_max, n)
        Qs, Ls = self.backend.solve_many(s)
        durations: dict = {}
        targets: dict = {}
        nq = self.q0.size
        for i, (Q, L) in enumerate(zip(Qs, Ls)):
            if not len(Q):
                continue
            T, Lc, D, dur = self.candidates(Q, L)
            for j in range(len(T)):
                k = (int(Lc[j]), str(D[j]))
                if k not in durations:
                    durations[k] = np.full(n, math.inf)
                    targets[k] = np.full((n, nq), np.nan)
                if dur[j] < durations[k][i]:  # two solutions with one label (a singular pose): the faster
                    durations[k][i] = dur[j]
                    targets[k][i] = T[j]
        table = ArrivalTable(s, durations, targets)
        pieces = []
        for k in sorted(durations):
            pieces.extend(_split_pieces(k, durations[k], targets[k]))
        pieces.sort(key=lambda p: (p.first, p.key))
        table.pieces = pieces
        if len(self._shared) > 64:
            self._shared.clear()
        self._shared[key] = table
        return table, True

    def locate_edge(self, piece: Piece, side: str, table: ArrivalTable, xtol: float = EDGE_XTOL) -> tuple[float, int]:
        """The exact end of ``piece`` on ``side`` ("left"/"right"), located by bisection
        between its end node and the node outside, to ``xtol`` [m]: the last belt coordinate
        still on the piece, and the number of t_r evaluations spent."""
        if side == "left":
            inside, outside = piece.first, piece.left_out
        else:
            inside, outside = piece.last, piece.right_out
        a = float(table.s[inside])
        if outside is None:
            return a, 0
        b = float(table.s[outside])
        T_in = table.targets[piece.key][inside]
        T_out = table.targets[piece.key][outside]
        has_out = bool(np.all(np.isfinite(T_out)))
        spent = 0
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
