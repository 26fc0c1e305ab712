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
tracking window (:class:`~intercept.models.arrival_table.ArrivalTable`, in
:mod:`.arrival_table` with the pieces, their exact edges and the islands).
"""

from __future__ import annotations

import math
import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from intercept.exceptions import InterceptError, InvalidInput

from .analytic_ik import branch_name
from .dip import AS_IS, DOWN, NEAREST, UP, dip_upper_bound
from .hold import CATCH_RULES, belt_twist, target_state, target_velocities, target_velocity
from .timing.state import state_duration_1, state_durations, state_margin_1
from .arrival_table import DIRECTIONS, ArrivalTable, Piece, TableMixin
from .robot import Robot

__all__ = ["SWIVEL_DIRECTIONS", "BRANCH_RULES", "RobotArrival", "ArrivalModel", "ArrivalTable", "Piece", "CurveKey"]

SWIVEL_DIRECTIONS = ("any", "cw", "ccw")
BRANCH_RULES = ("any", "start")
TWO_PI = 2.0 * math.pi
CACHE_SIZE = 4096  # arrival records kept per model (least recently used dropped)
SCALAR_BATCH = 6  # velocity-matched candidates of one point computed in plain Python up to this many
IK_CACHE_SIZE = 32  # points whose IK solutions are kept (curves evaluated at the same point share them)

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


class ArrivalModel(TableMixin):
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
                 branch: str = "any", start_labels=None, v0=None, shared: dict | None = None,
                 catch: str = "at-rest"):
        if swivel not in SWIVEL_DIRECTIONS:
            raise InvalidInput(f"swivel = {swivel!r}; expected one of {', '.join(SWIVEL_DIRECTIONS)}")
        if swivel != "any" and not robot.base_is_vertical:
            raise InvalidInput(f"swivel = {swivel!r} needs a base joint about the vertical axis; robot {robot.name!r} has none")
        if branch not in BRANCH_RULES:
            raise InvalidInput(f"branch = {branch!r}; expected one of {', '.join(BRANCH_RULES)}")
        self.robot, self.conveyor, self.backend = robot, conveyor, backend
        self.q0 = np.asarray(q0, dtype=float)
        self.t_now = float(t_now)
        if catch not in CATCH_RULES:
            raise InvalidInput(f"catch = {catch!r}; expected one of {', '.join(CATCH_RULES)}")
        self.timing, self.swivel, self.branch, self.v0 = timing, swivel, branch, v0
        self.catch = catch
        self._matched = catch == "velocity-matched"
        self.start_labels = frozenset(start_labels) if start_labels is not None else None
        self._cache: OrderedDict = OrderedDict()
        self._ik_cache: OrderedDict = OrderedDict()  # s -> IK solutions of the last points (see _solve)
        #: for callers: data derived from this model (its start time, rules), kept as long as it
        self.memo: dict = {}
        self._lock = threading.Lock()
        self._label_hint: dict = {}  # label -> index of its solution in the IK's last answer (a guess)
        self._evals = threading.local()  # point evaluations per thread (see evaluations)
        self._shared = shared if shared is not None else {}
        self._lo = robot.q_lower
        self._hi = robot.q_upper
        self._rev = robot.revolute
        self._swivel_joint = bool(robot.revolute[0] and robot.base_is_vertical)
        self._sign = robot.base_axis_sign
        # the closed-form fast paths: the trapezoid law to a target at rest
        self._trapezoid = getattr(timing, "name", "") == "trapezoid" and not self._matched
        self._v = np.asarray(robot.v_max, dtype=float)
        self._a = np.asarray(robot.a_max, dtype=float)
        self._v2a = self._v ** 2 / self._a
        self._v_over_a = self._v / self._a
        self._lo_l, self._hi_l, self._q0_l = self._lo.tolist(), self._hi.tolist(), self.q0.tolist()
        self._rev_l = [bool(x) for x in self._rev]
        self._v_l, self._a_l, self._v2a_l = self._v.tolist(), self._a.tolist(), self._v2a.tolist()
        self._v_over_a_l = self._v_over_a.tolist()
        # the velocity-matched rule's closed form: an acceleration-limited law from a start
        # within the velocity limits (else Ruckig, one call per target)
        v0_ok = v0 is None or bool(np.all(np.abs(np.asarray(v0, dtype=float)) <= self._v))
        self._state_closed_form = not getattr(timing, "jerk_limited", True) and v0_ok
        self._twist = None  # the belt's twist [v; 0], made when first needed
        self._v0_l = [0.0] * self.q0.size if v0 is None else np.asarray(v0, dtype=float).tolist()

    # ------------------------------------------------------------------ candidates
    def _allowed_labels(self, labels: np.ndarray) -> np.ndarray:
        if self.branch == "any" or self.start_labels is None:
            return np.ones(labels.shape, dtype=bool)
        return np.isin(labels, list(self.start_labels))

    def candidates(self, Q: np.ndarray, labels: np.ndarray, swivel: str | None = None):
        """Joint targets of IK solutions ``Q`` (k, nq): ``(targets (m, nq), labels (m,),
        direction codes (m,) (:data:`DIRECTIONS` index: 0 ccw, 1 cw, 2 none), durations (m,)
        [s], rows (m,))``, one row per admissible (solution, base direction) with every joint
        within its limits; ``rows`` indexes ``Q``."""
        swivel = self.swivel if swivel is None else swivel
        keep = np.nonzero(self._allowed_labels(labels))[0]
        n = self.q0.size
        empty = (np.zeros((0, n)), np.zeros(0, dtype=int), np.zeros(0, dtype=int), np.zeros(0), np.zeros(0, dtype=int))
        if len(keep) == 0:
            return empty
        Qk, Lk = Q[keep], labels[keep]
        lo, hi, q0, rev = self._lo, self._hi, self.q0, self._rev
        k_lo = np.ceil((lo - Qk) / TWO_PI - 1e-12)
        k_hi = np.floor((hi - Qk) / TWO_PI + 1e-12)
        k_near = np.clip(np.round((q0 - Qk) / TWO_PI), k_lo, k_hi)
        T = np.where(rev, Qk + TWO_PI * k_near, Qk)
        ok = np.where(rev, k_lo <= k_hi, (Qk >= lo - 1e-12) & (Qk <= hi + 1e-12)).all(axis=1)
        if self._swivel_joint:
            v = Qk[:, 0]
            up = np.maximum(np.ceil((q0[0] - 1e-12 - v) / TWO_PI), k_lo[:, 0])
            down = np.minimum(np.floor((q0[0] + 1e-12 - v) / TWO_PI), k_hi[:, 0])
            ok_up, ok_down = ok & (up <= k_hi[:, 0]), ok & (down >= k_lo[:, 0])
            # +1: the base angle grows counter-clockwise seen from above.
            (b_ccw, ok_ccw), (b_cw, ok_cw) = ((up, ok_up), (down, ok_down)) if self._sign > 0 else ((down, ok_down), (up, ok_up))
            parts = []
            for code, base, okd in ((0, b_ccw, ok_ccw), (1, b_cw, ok_cw)):
                name = DIRECTIONS[code]
                if swivel in ("any", name):
                    sel = np.nonzero(okd)[0]
                    Td = T[sel]
                    Td[:, 0] = v[sel] + TWO_PI * base[sel]
                    parts.append((Td, sel, code))
            if not parts:
                return empty
            T = np.vstack([p[0] for p in parts])
            sel = np.concatenate([p[1] for p in parts])
            D = np.concatenate([np.full(len(p[1]), p[2]) for p in parts])
        else:
            sel = np.nonzero(ok)[0]
            T = T[sel]
            D = np.full(len(sel), 2)
        if len(T) == 0:
            return empty
        return T, Lk[sel], D, self._durations(T, Qk, sel), keep[sel]

    def candidates_list(self, sols, swivel: str | None = None, label: int | None = None) -> list:
        """:meth:`candidates` in plain Python for the scalar hot path: ``[(target, label,
        direction, duration [s]), ...]`` from ``[(q, label), ...]`` (only ``label``'s if given)."""
        swivel = self.swivel if swivel is None else swivel
        allowed = None if (self.branch == "any" or self.start_labels is None) else self.start_labels
        lo, hi, q0, rev = self._lo_l, self._hi_l, self._q0_l, self._rev_l
        n = len(q0)
        out: list = []
        raws: list = []  # each candidate's IK solution (the velocity-matched batch)
        batch = self._matched and self._state_closed_form
        ceil, floor = math.ceil, math.floor
        for q, lab in self._labelled(sols, label):
            if (label is not None and lab != label) or (allowed is not None and lab not in allowed):
                continue
            target = [0.0] * n
            ok = True
            for j in range(n):
                v = q[j]
                if rev[j]:
                    k_lo = ceil((lo[j] - v) / TWO_PI - 1e-12)
                    k_hi = floor((hi[j] - v) / TWO_PI + 1e-12)
                    if k_lo > k_hi:
                        ok = False
                        break
                    k = min(max(round((q0[j] - v) / TWO_PI), k_lo), k_hi)
                    target[j] = v + TWO_PI * k
                else:
                    if v < lo[j] - 1e-12 or v > hi[j] + 1e-12:
                        ok = False
                        break
                    target[j] = v
            if not ok:
                continue
            if self._swivel_joint:
                v = q[0]
                k_lo = ceil((lo[0] - v) / TWO_PI - 1e-12)
                k_hi = floor((hi[0] - v) / TWO_PI + 1e-12)
                up = max(ceil((q0[0] - 1e-12 - v) / TWO_PI), k_lo)
                down = min(floor((q0[0] + 1e-12 - v) / TWO_PI), k_hi)
                options = []
                ups = (up <= k_hi, v + TWO_PI * up)
                downs = (down >= k_lo, v + TWO_PI * down)
                ccw, cw = (ups, downs) if self._sign > 0 else (downs, ups)
                if swivel in ("any", "ccw") and ccw[0]:
                    options.append(("ccw", ccw[1]))
                if swivel in ("any", "cw") and cw[0]:
                    options.append(("cw", cw[1]))
                for direction, base in options:
                    t = list(target)
                    t[0] = base
                    out.append((t, lab, direction, None if batch else self._duration_list(t)))
                    raws.append(q)
            else:
                out.append((target, lab, "none", None if batch else self._duration_list(target)))
                raws.append(q)
        if batch and len(out) > SCALAR_BATCH:  # the velocity-matched rule: every candidate in one call
            raw = np.array(raws, dtype=float)
            durations = self.matched_durations(np.array([c[0] for c in out]), raw, np.arange(len(out))).tolist()
            out = [(t, lab, direction, dur) for (t, lab, direction, _), dur in zip(out, durations)]
        elif batch:  # a few: in plain Python, one Jacobian per IK solution
            qds: dict = {}
            for i, (t, lab, direction, _) in enumerate(out):
                key = id(raws[i])
                if key not in qds:
                    qds[key] = self._matched_velocity(raws[i])
                qd = qds[key]
                dur = math.inf if qd is None else state_duration_1(
                    self._q0_l, t, self._v0_l, qd, self._v_l, self._a_l, self._lo_l, self._hi_l)
                out[i] = (t, lab, direction, dur)
        return out

    def _labelled(self, sols, label: int | None):
        """``(q, label)`` of the solutions, or with ``label`` given only its solution's, found
        where it was last time first (labels are computed on demand)."""
        qs = getattr(sols, "qs", None)
        if label is None or qs is None:
            return sols
        hint = self._label_hint.get(label)
        if hint is not None and hint < len(qs) and sols.label(hint) == label:
            return ((qs[hint], label),)
        for i in range(len(qs)):
            if sols.label(i) == label:
                self._label_hint[label] = i
                return ((qs[i], label),)
        return ()

    def matched_margin(self, x: float, key: tuple, held, nearest=()) -> tuple[float, list | None]:
        """How far [mixed units] the velocity-matched arrival on curve ``key`` at ``x`` [m] is
        from an edge, with the 2*pi multiples ``held``: the smallest of the joint-limit slack
        [rad] (turning direction included), the relative velocity slack ``1 - |qd| / v_max`` and
        the position-range slack [rad] of the motion to that state; >= 0 where the curve exists
        (continuous along it where the slowest joint and Ruckig's profile choice do not switch).
        ``nearest``: joints whose held representative is the nearest to the start angle, which
        stays the one chosen while within pi of it (``pi - |target - q0|``, a switch point).
        Returns it with the raw IK solution (None where the branch has none: margin -1)."""
        label, direction = key
        q = self.raw_on(x, label)
        if q is None:
            return -1.0, None
        margin = self.slack(q, direction, held)
        target = [v + TWO_PI * k if r else v for v, k, r in zip(q, held, self._rev_l)]
        for j in nearest:
            margin = min(margin, math.pi - abs(target[j] - self._q0_l[j]))
        qd = target_velocity(self.robot, self.conveyor, q)
        if qd is None:
            return min(margin, -1.0), q
        qd = qd.tolist()
        margin = min(margin, min(1.0 - abs(a) / v for a, v in zip(qd, self._v_l)))
        if margin < 0.0:
            return margin, q
        _, rs = state_margin_1(self._q0_l, target, self._v0_l, qd, self._v_l, self._a_l, self._lo_l, self._hi_l)
        return min(margin, rs), q

    def _matched_velocity(self, q) -> list | None:
        """``J(q)^+ [v; 0]`` as a list, None where singular or beyond a velocity limit."""
        twist = self._twist
        if twist is None:
            twist = self._twist = belt_twist(self.conveyor)
        qd = target_velocity(self.robot, self.conveyor, q, twist)
        if qd is None:
            return None
        qd = qd.tolist()
        return None if any(abs(x) > v for x, v in zip(qd, self._v_l)) else qd

    def best_trapezoid(self, sols, swivel: str | None = None, label: int | None = None):
        """The fastest candidate ``(target, label, direction, duration [s])`` of
        :meth:`candidates_list` under the trapezoid law, or None: the same rule, computed with
        the non-base joints' times shared by both base directions and a candidate abandoned as
        soon as one joint alone is slower than the best so far."""
        swivel = self.swivel if swivel is None else swivel
        allowed = None if (self.branch == "any" or self.start_labels is None) else self.start_labels
        lo, hi, q0, rev = self._lo_l, self._hi_l, self._q0_l, self._rev_l
        a_l, v_l, v_a, lim = self._a_l, self._v_l, self._v_over_a_l, self._v2a_l
        n = len(q0)
        sqrt, ceil, floor = math.sqrt, math.ceil, math.floor
        swivel_joint = self._swivel_joint
        first = 1 if swivel_joint else 0
        best_t, best = math.inf, None
        filtered = label is not None or allowed is not None
        indices = range(len(sols.qs))
        if label is not None:  # one curve: find its solution, trying where it was last time first
            hint = self._label_hint.get(label)
            if hint is not None and hint < len(sols.qs) and sols.label(hint) == label:
                indices = (hint,)
            else:
                indices = [i for i in indices if sols.label(i) == label][:1]
                if indices:
                    self._label_hint[label] = indices[0]
        for i in indices:
            q = sols.qs[i]
            lab = sols.label(i) if filtered else i  # unfiltered: the label of the winner only
            if filtered and ((label is not None and lab != label) or (allowed is not None and lab not in allowed)):
                continue
            target = list(q)
            worst = 0.0
            ok = True
            for j in range(first, n):
                v = q[j]
                if rev[j]:
                    x = v + TWO_PI * round((q0[j] - v) / TWO_PI)
                    if x < lo[j] - 1e-12 or x > hi[j] + 1e-12:
                        k_lo = ceil((lo[j] - v) / TWO_PI - 1e-12)
                        k_hi = floor((hi[j] - v) / TWO_PI + 1e-12)
                        if k_lo > k_hi:
                            ok = False
                            break
                        x = v + TWO_PI * min(max(round((q0[j] - v) / TWO_PI), k_lo), k_hi)
                    target[j] = x
                elif v < lo[j] - 1e-12 or v > hi[j] + 1e-12:
                    ok = False
                    break
                else:
                    x = v
                d = abs(x - q0[j])
                t = 2.0 * sqrt(d / a_l[j]) if d < lim[j] else d / v_l[j] + v_a[j]  # as _durations, bit for bit
                if t > worst:
                    worst = t
                    if worst >= best_t:
                        ok = False
                        break
            if not ok:
                continue
            if not swivel_joint:
                best_t, best = worst, (target, lab, "none", worst)
                continue
            v = q[0]
            k_lo = ceil((lo[0] - v) / TWO_PI - 1e-12)
            k_hi = floor((hi[0] - v) / TWO_PI + 1e-12)
            up = max(ceil((q0[0] - 1e-12 - v) / TWO_PI), k_lo)
            down = min(floor((q0[0] + 1e-12 - v) / TWO_PI), k_hi)
            ups = (up <= k_hi, v + TWO_PI * up)
            downs = (down >= k_lo, v + TWO_PI * down)
            ccw, cw = (ups, downs) if self._sign > 0 else (downs, ups)
            for direction, (exists, base) in (("ccw", ccw), ("cw", cw)):
                if not exists or swivel not in ("any", direction):
                    continue
                d = abs(base - q0[0])
                t = 2.0 * sqrt(d / a_l[0]) if d < lim[0] else d / v_l[0] + v_a[0]
                total = t if t > worst else worst
                if total < best_t:
                    tgt = list(target)
                    tgt[0] = base
                    best_t, best = total, (tgt, lab, direction, total)
        if best is not None and not filtered:
            best = (best[0], sols.label(best[1]), best[2], best[3])
        return best

    def matched_duration(self, target) -> float:
        """Minimum time [s] to the target *state* of the velocity-matched rule at joint target
        ``target``: ``q_f = target``, ``qd_f = J(q_f)^+ [v_belt; 0]``
        (:func:`~intercept.models.hold.target_velocity`; under a jerk-limited law also the
        tracking acceleration, so the acceleration does not jump at the catch); ``inf`` where that velocity exceeds a
        joint's limit, the configuration is singular, or the time-optimal motion to that state
        takes a joint outside its position limits on the way."""
        q = np.asarray(target, dtype=float)
        if self.timing.jerk_limited:  # arriving with the hold's acceleration too: no jump at the catch
            st = target_state(self.robot, self.conveyor, q)
            qd, qdd = (None, None) if st is None else st
            if qd is None or np.any(np.abs(qdd) > self._a):
                return math.inf
        else:
            qd, qdd = target_velocity(self.robot, self.conveyor, q), None
        if qd is None or np.any(np.abs(qd) > self._v):
            return math.inf
        try:
            return self.timing.duration_to_state_within(self.q0, q, qd, self.v0, self._lo, self._hi, a_to=qdd)
        except InterceptError:
            # a target state Ruckig refuses: e.g. at |qd| near v_max with a tracking
            # acceleration pushing on past it, under jerk limits no motion arrives there
            return math.inf

    def matched_durations(self, T, raw=None, rows=None) -> np.ndarray:
        """:meth:`matched_duration` of every row of ``T`` (m, nq) [s]: under an acceleration-
        limited law (no jerk limit, a start within the velocity limits) in one batch, the target
        velocities from one Jacobian per IK solution ``raw[rows]`` (default: the rows of ``T``)
        and the times to the target states in closed form
        (:func:`~intercept.models.timing.state.state_durations`, Ruckig's second-order profiles);
        else one Ruckig call per row."""
        T = np.asarray(T, dtype=float).reshape(-1, self.q0.size)
        if self._state_closed_form is False:
            return np.array([self.matched_duration(row) for row in T], dtype=float).reshape(-1)
        if raw is None:
            raw, rows = T, np.arange(len(T))
        uniq, inverse = np.unique(rows, return_inverse=True)
        qd_u, ok_u = target_velocities(self.robot, self.conveyor, raw[uniq])
        qd, ok = qd_u[inverse], ok_u[inverse]
        with np.errstate(invalid="ignore"):
            ok &= np.all(np.abs(qd) <= self._v, axis=1)
        out = np.full(len(T), math.inf)
        if ok.any():
            out[ok] = state_durations(self.q0, T[ok], qd[ok], self.v0, self._v, self._a, self._lo, self._hi)
        return out

    def _duration_list(self, target: list) -> float:
        if self._matched:
            return self.matched_duration(target)
        if not self._trapezoid:
            return float(self.timing.duration(self.q0, np.array(target), self.v0))
        worst = 0.0
        sqrt = math.sqrt
        for tj, qj, vj, aj, lim in zip(target, self._q0_l, self._v_l, self._a_l, self._v2a_l):
            d = abs(tj - qj)
            t = 2.0 * sqrt(d / aj) if d < lim else d / vj + vj / aj
            if t > worst:
                worst = t
        return worst

    def _durations(self, T: np.ndarray, raw: np.ndarray | None = None, rows: np.ndarray | None = None) -> np.ndarray:
        """Durations [s] to the targets ``T`` (m, nq); under the velocity-matched rule ``raw[rows]``
        are their IK solutions before the 2*pi shifts (one Jacobian each, shared by their
        representatives and directions)."""
        if self._matched:
            return self.matched_durations(T, raw, rows)
        if self._trapezoid:
            d = np.abs(T - self.q0)
            t = np.where(d < self._v2a, 2.0 * np.sqrt(d / self._a), d / self._v + self._v_over_a)
            return t.max(axis=1)
        return np.array([float(self.timing.duration(self.q0, row, self.v0)) for row in T])

    # ------------------------------------------------------------------ records
    def _record(self, s: float, cand) -> RobotArrival:
        target, label, direction, d = cand
        if not math.isfinite(d):  # velocity-matched: the belt's velocity is beyond the joints' limits there
            return RobotArrival(s, math.inf, math.inf, None, "none",
                                "no velocity-matched arrival there: moving with the belt needs a joint velocity above its "
                                "limit, or the fastest motion to that state leaves a joint's limits")
        q = np.array(target, dtype=float)
        q.setflags(write=False)
        swivel = direction if abs(target[0] - self._q0_l[0]) >= 1e-12 else "none"
        return RobotArrival(s, self.t_now + d, d, q, swivel, "", branch_name(label), (label, direction))

    def _solve(self, s: float) -> list:
        """Every IK solution at ``s``: one evaluation, counted on every call (a t_r value of one
        curve each). The last few points' solutions are kept, so another curve at the same point
        costs no second IK (time), though it is counted again."""
        if math.isnan(s):
            raise InvalidInput("belt coordinate s is NaN")
        self._count(1)
        with self._lock:
            hit = self._ik_cache.get(s)
            if hit is not None:
                return hit
        sols = self.backend.solve_list(s)
        with self._lock:
            self._ik_cache[s] = sols
            if len(self._ik_cache) > IK_CACHE_SIZE:
                self._ik_cache.popitem(last=False)
        return sols

    def _count(self, n: int) -> None:
        self._evals.n = getattr(self._evals, "n", 0) + n

    @property
    def evaluations(self) -> int:
        """Point evaluations of t_r (one IK of every branch each) made by this thread so far:
        the difference over a call is what that call cost (cache hits are free)."""
        return getattr(self._evals, "n", 0)

    def arrival(self, s: float, swivel: str | None = None) -> RobotArrival:
        """The fastest admissible arrival at ``s`` [m] (cached per (s, swivel))."""
        s = float(s)
        key = (s, swivel)
        with self._lock:
            hit = self._cache.get(key)
            if hit is not None:
                self._cache.move_to_end(key)
                return hit
        sols = self._solve(s)
        if not sols:
            rec = RobotArrival(s, math.inf, math.inf, None, "none", "grasp pose out of the arm's reach")
        else:
            if self._trapezoid:
                pick = self.best_trapezoid(sols, swivel)
                cands = [] if pick is None else [pick]
            else:
                cands = self.candidates_list(sols, swivel)
            if not cands:
                rule = swivel or self.swivel
                why = "every IK solution violates a joint limit" if self.branch == "any" else \
                    "the start configuration's IK branch is out of reach or violates a joint limit"
                rec = RobotArrival(s, math.inf, math.inf, None, "none", why + ("" if rule == "any" else f" for swivel {rule}"))
            else:
                rec = self._record(s, min(cands, key=lambda c: c[3]))
        self._remember(key, rec)
        return rec

    def _remember(self, key, rec) -> None:
        with self._lock:
            self._cache[key] = rec
            if len(self._cache) > CACHE_SIZE:
                self._cache.popitem(last=False)

    def arrival_on(self, s: float, key: tuple) -> RobotArrival:
        """The arrival at ``s`` [m] on one curve ``key = (branch label, direction)``."""
        s = float(s)
        ck = (s, "curve", key)
        with self._lock:
            hit = self._cache.get(ck)
            if hit is not None:
                return hit
        label, direction = key
        sols = self._solve(s)
        if self._trapezoid:
            best = self.best_trapezoid(sols, None if direction == "none" else direction, label)
        else:
            cands = self.candidates_list(sols, None if direction == "none" else direction, label)
            best = min((c for c in cands if c[2] == direction), key=lambda c: c[3], default=None)
        if best is None:
            rec = RobotArrival(s, math.inf, math.inf, None, "none", f"curve {branch_name(label)}/{direction} does not reach s")
        else:
            rec = self._record(s, best)
        self._remember(ck, rec)
        return rec

    @property
    def derivatives(self) -> int:
        """Jacobians computed by this thread so far for derivatives along the belt: dt_r/ds
        (:meth:`slope_on`) and the belt rates of the curve model (:meth:`target_rate`); each
        uses a known target (one Jacobian, no IK), counted apart from :attr:`evaluations`."""
        return getattr(self._evals, "d", 0)

    def slope_on(self, s: float, key: tuple) -> float | None:
        """dt_r/ds [s/m] at ``s`` [m] on the curve ``key``, or None where it has none (the curve
        does not reach ``s``, a timing law without a closed form (Ruckig), a joint at rest).

        The grasp pose moves along the belt direction ``d`` at constant rotation, so the joint
        target moves as ``dq/ds = J(q)^+ [d; 0]`` (the tool Jacobian in the world frame; the
        pseudo-inverse where the arm is redundant). Under the synchronised trapezoid law
        ``t_r = t_now + max_j T_j(|q_j - q0_j|)``, so ``dt_r/ds = T_j'(|dq_j|) sign(q_j - q0_j)
        dq_j/ds`` for the slowest joint j (``T' = 1 / sqrt(a d)`` in the triangle regime,
        ``1 / v`` when it cruises). The IK record of ``s`` is reused (:meth:`arrival_on` caches
        it), so the derivative costs one Jacobian.
        """
        if not self._trapezoid:
            return None
        rec = self.arrival_on(s, key)
        if not rec.reachable:
            return None
        q = np.asarray(rec.q, dtype=float)
        dq = self.target_rate(q)
        if dq is None:
            return None
        d = np.abs(q - self.q0)
        t = np.where(d < self._v2a, 2.0 * np.sqrt(d / self._a), d / self._v + self._v_over_a)
        j = int(np.argmax(t))
        if d[j] == 0.0:
            return None
        dT = 1.0 / math.sqrt(self._a[j] * d[j]) if d[j] < self._v2a[j] else 1.0 / self._v[j]
        out = float(dT * math.copysign(1.0, q[j] - self.q0[j]) * dq[j])
        return out if math.isfinite(out) else None

    def target_rate(self, q) -> np.ndarray | None:
        """``dq/ds`` of the joint target along the belt at target ``q``: ``J(q)^+ [d; 0]`` (the
        grasp pose moves along the belt direction ``d`` at constant rotation; the
        pseudo-inverse where the arm is redundant), or None where ``J`` is exactly singular.
        Counted in :attr:`derivatives` (one Jacobian, no IK)."""
        import pinocchio as pin

        self._evals.d = getattr(self._evals, "d", 0) + 1
        robot = self.robot
        q = np.asarray(q, dtype=float)
        J = pin.computeFrameJacobian(robot.model, robot.data, q, robot.tool_frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        rhs = np.concatenate([self.conveyor.direction, np.zeros(3)])
        try:
            dq = np.linalg.solve(J, rhs) if J.shape[0] == J.shape[1] else np.linalg.lstsq(J, rhs, rcond=None)[0]
        except np.linalg.LinAlgError:  # exactly singular: no derivative
            return None
        return dq if np.all(np.isfinite(dq)) else None

    def _curve_target(self, table: ArrivalTable, key: tuple, x: float) -> np.ndarray | None:
        """The joint target of curve ``key`` at ``x`` [m]: the table's where ``x`` is a node or a
        located edge (free), else :meth:`arrival_on`'s (cached; an IK where ``x`` is new)."""
        i = table.node_index.get(x)
        if i is not None:
            row = table.targets.get(key)
            if row is not None and np.all(np.isfinite(row[i])):
                return row[i]
        q = table.edge_targets.get((key, x))  # a located edge (kept in the table with it)
        if q is not None:
            return np.asarray(q, dtype=float)
        rec = self.arrival_on(x, key)
        return None if rec.q is None else np.asarray(rec.q, dtype=float)

    def dip_bound(self, table: ArrivalTable, key: tuple, pts, a: float, b: float, c1: float,
                  c2: float) -> tuple[float, float, float | None] | None:
        """``(x, U, x0)``: an upper bound ``U`` [s] of ``t_o - t_r`` on ``[a, b]`` along curve
        ``key``, where it peaks and where the model crosses 0 before that, from the targets and belt rates at the three points ``pts``
        around it (:func:`~intercept.models.dip.dip_upper_bound`; ``t_o(x) = c1 x + c2``), or
        None where there is no such model (the velocity-matched rule, other timing laws, a
        point off the curve, a singular Jacobian)."""
        if self._matched or getattr(self.timing, "name", "") not in ("trapezoid", "ruckig"):
            return None
        qs, rates = [], []
        for x in pts:
            q = self._curve_target(table, key, float(x))
            if q is None:
                return None
            r = self.target_rate(q)
            if r is None:
                return None
            qs.append(q - self.q0)
            rates.append(r)
        jerk = self.timing.j_max if self.timing.jerk_limited else None
        modes = np.where(self._rev, NEAREST, AS_IS)
        if self._swivel_joint and key[1] != "none":  # the base turns one way: its travel's sign is fixed
            modes[0] = UP if (key[1] == "ccw") == (self._sign > 0) else DOWN
        return dip_upper_bound(pts, qs, rates, a, b, c1, c2, self.t_now, self.v0, self._v, self._a, jerk, modes)

    def time(self, s: float, swivel: str | None = None) -> float:
        """t_r(s) in [s] on the scenario's clock (``inf`` where unreachable)."""
        return self.arrival(s, swivel).time

    def times(self, s, swivel: str | None = None) -> np.ndarray:
        """t_r at every belt coordinate of ``s`` (array-like) in [s]; one batched IK call.
        ``swivel`` overrides the turning rule as in :meth:`arrival`."""
        s = np.asarray(s, dtype=float).reshape(-1)
        if np.isnan(s).any():
            raise InvalidInput("belt coordinates contain NaN")
        out = np.full(s.size, math.inf)
        Q, L, own = self.backend.solve_flat(s)
        self._count(int(s.size))
        if len(Q):
            _, _, _, dur, rows = self.candidates(Q, L, swivel)
            np.minimum.at(out, own[rows], dur)
        return self.t_now + out

