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

from intercept.exceptions import InvalidInput

from .analytic_ik import branch_name
from .dip import AS_IS, DOWN, NEAREST, UP, dip_upper_bound
from .arrival_table import ArrivalTable, Piece, TableMixin
from .candidates import CandidatesMixin
from .hold import CATCH_RULES
from .matched import MatchedMixin
from .robot import Robot

__all__ = ["SWIVEL_DIRECTIONS", "BRANCH_RULES", "RobotArrival", "ArrivalModel", "ArrivalTable", "Piece", "CurveKey"]

SWIVEL_DIRECTIONS = ("any", "cw", "ccw")
BRANCH_RULES = ("any", "start")
CACHE_SIZE = 4096  # arrival records kept per model (least recently used dropped)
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


class ArrivalModel(CandidatesMixin, MatchedMixin, TableMixin):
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
        self._state_memo: OrderedDict = OrderedDict()  # target -> (qd, J^-1) of the last few (matched.py)
        self._v0_l = [0.0] * self.q0.size if v0 is None else np.asarray(v0, dtype=float).tolist()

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
        if self._matched and self._state_closed_form:
            ck = (float(s), "slope", key)
            with self._lock:
                hit = self._cache.get(ck)
            if hit is not None:
                return hit[0]
            out = self.matched_slope_on(s, key)
            self._remember(ck, (out,))
            return out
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

