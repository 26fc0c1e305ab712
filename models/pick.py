"""The timing of one pick-and-place cycle of a cell, per start state and object class.

A :class:`PickModel` answers, for one start state (the place at rest, or the scenario's first
``(q0, v0)``) and one object class (its grasp line: lateral offset and yaw), every question the
policies of :mod:`intercept.stream` ask about an object of that class detected with the line
``t_o(s) = c1 s + c2`` and a cycle starting at ``t`` [s]:

* which catches are admissible: at a belt point ``s`` on a curve (IK configuration and base
  direction) the approach takes ``D(s)`` (the arrival model's minimum time from the start), so
  the catch is admissible iff ``t + D(s) <= t_o(s)``, i.e. ``t - c2 <= g(s) = c1 s - D(s)``;
* when the cycle ends: ``t_o(s) + hold + C(s) + release = c2 + f(s)``, ``C(s)`` the carry from the
  state at the end of the hold to the place at rest (:mod:`.cell`).

``g`` and ``f`` do not depend on the object's timing or the start time, so they are computed once
per class on a belt grid (every IK configuration and base direction at each node: one vectorised
IK call), and the answers are thresholds on them: the cycle end :meth:`PickModel.finish` is
``c2 + min{f_k : g_k >= t - c2}``, the earliest catch :meth:`PickModel.earliest` is at
``min{s_k : g_k >= t - c2}``; both are a bisection in prefix minima (~1 us). The grid's answers
are catches the model computed exactly (the nodes); :meth:`PickModel.refine` then moves the
chosen one between nodes on its curve with exact evaluations (the admissible boundary by regula
falsi, the cycle end's minimum by Brent's method), never to a worse one.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from intercept.exceptions import InvalidInput
from intercept.search.minimize import brent_minimum
from intercept.search.roots import nonnegative_end

from .analytic_ik import branch_name
from .arrival_table import DIRECTIONS
from .cell import carry_duration, moving_carry_duration
from .pick_build import DETECT_TOL, build
from .tracking import hold_end_states

__all__ = ["PickModel", "PickPoint", "GRID_STEP"]

#: Spacing [m] of the belt grid of a pick model.
GRID_STEP = 0.01
_JUMP = 0.5 * math.pi  # [rad]: a target change this large between nodes breaks a curve


@dataclass(frozen=True)
class PickPoint:
    """A catch of a pick model: belt point ``s`` [m] on curve ``key`` with joint target ``q``
    [rad], approach ``approach`` [s] (the minimum time from the start), carry ``carry`` [s]
    (from the state at the end of the hold to the place at rest), the hold's end state
    ``(q_hold, qd_hold)`` (velocity-matched; None at rest)."""

    s: float
    q: np.ndarray
    key: tuple
    approach: float
    carry: float
    q_hold: np.ndarray | None = None
    qd_hold: np.ndarray | None = None

    @property
    def branch(self) -> str:
        return branch_name(self.key[0])

    @property
    def direction(self) -> str:
        return self.key[1]


class PickModel:
    """The catch candidates of one start state and object class, and their cycle times.

    Args:
        scenario: the class's scenario: its conveyor is the object's grasp line, ``q0``/``v0``
            the start state, its rules (swivel, branch, timing, catch, grasp_hold) the cell's;
            its clock is irrelevant (times here are relative to the start).
        place: the place configuration [rad].
        release: release time [s].
        step: grid spacing [m] (at most; the window's ends are nodes).
        s_from: the belt point [m] where the class's objects are detected (the most upstream
            one if they differ; None: anywhere). A cycle for an object starts at or after its
            detection, so ``t - c2 >= c1 s_from`` and the catches with ``g < c1 s_from`` are
            never admissible: they are left out before their holds and carries are computed,
            except those just upstream of a kept one on its curve (:meth:`refine` brackets the
            admissible boundary with them). The answers are those of the whole grid for
            queries from starts ``t >= c2 + c1 s_from`` (at or after the detection); earlier
            starts need a model without ``s_from``.
    """

    def __init__(self, scenario, place, release: float = 0.0, step: float = GRID_STEP,
                 s_from: float | None = None):
        self._setup(scenario, place, release, step, s_from)
        build([self])

    @classmethod
    def many(cls, scenarios: list, place, release: float = 0.0, step: float = GRID_STEP,
             s_from: list | None = None) -> list:
        """The models of several object classes of one cell (``scenarios``: one per class,
        ``s_from`` one per class or None), equal to building each alone, their common work in
        one call per step (:mod:`.pick_build`)."""
        scenarios = list(scenarios)
        s_from = [None] * len(scenarios) if s_from is None else list(s_from)
        if len(s_from) != len(scenarios):
            raise InvalidInput(f"s_from has {len(s_from)} entries for {len(scenarios)} scenarios; give one per class")
        models = []
        for sc, sf in zip(scenarios, s_from):
            m = cls.__new__(cls)
            m._setup(sc, place, release, step, sf)
            models.append(m)
        if models:
            build(models)
        return models

    def _setup(self, scenario, place, release: float, step: float, s_from: float | None) -> None:
        self.scenario = scenario
        am = scenario.arrival_model
        self.am = am
        self.law = am.timing
        self.robot = scenario.robot
        self.conveyor = conv = scenario.conveyor
        self.place = np.asarray(place, dtype=float)
        self.hold = float(scenario.grasp_hold)
        self.release = float(release)
        self.matched = scenario.catch == "velocity-matched"
        #: the class's located hold limits (velocity-matched, no jerk limits): they certify a
        #: catch's hold exactly (as plan() does); under jerk limits the hold is screened at
        #: HOLD_SCREEN_STEP samples and the executed one checked at every 4 ms sample
        self.holds = None
        self.c1 = 1.0 / conv.speed
        self.evaluations = 0  # t_r point evaluations (IK of every branch each), grid included
        self.s_from = None if s_from is None else float(s_from)
        self.dropped: set = set()  # (node, label, direction) of the candidates drop() removed
        # the largest c2 - t a query may have: a start at or after the detection at s_from (the
        # rows kept to DETECT_TOL below it)
        self._late = math.inf if s_from is None else -self.c1 * self.s_from + DETECT_TOL
        n = max(3, int(math.ceil((conv.s_max - conv.s_min) / step - 1e-9)) + 1)
        self.nodes = np.linspace(conv.s_min, conv.s_max, n)

    # ------------------------------------------------------------------ building
    def _empty(self):
        nq = self.robot.nq
        z, zq, zi = np.zeros(0), np.zeros((0, nq)), np.zeros(0, dtype=int)
        return z, zq, zi, zi, z, z, zi, zq, zq

    def _set_rows(self, xs, T, Lc, dcode, D, C, node, QH, QDH) -> None:
        self.s, self.targets, self.labels, self.dcodes = xs, T, Lc, dcode
        self.D, self.C, self.node = D, C, node
        self.q_hold, self.qd_hold = QH, QDH
        self.g = self.c1 * xs - D
        self.f = self.c1 * xs + self.hold + C + self.release
        order = np.argsort(-self.g, kind="stable")
        self._neg_g = (-self.g[order]).tolist()
        fo, so = self.f[order], xs[order]
        self._f_min = np.minimum.accumulate(fo).tolist() if len(fo) else []
        self._s_min = np.minimum.accumulate(so).tolist() if len(so) else []
        self._f_arg = _running_argmin(fo, order)
        self._s_arg = _running_argmin(so, order)
        self.g_max = float(self.g.max()) if len(self.g) else -math.inf
        self._index = None  # (node, label, direction) -> row, built when a refinement first needs it

    def drop(self, row: int) -> None:
        """Remove candidate ``row`` (a catch the execution check refused); its (node, label,
        direction) is kept in :attr:`dropped`."""
        self.dropped.add((int(self.node[row]), int(self.labels[row]), int(self.dcodes[row])))
        keep = np.ones(len(self.s), dtype=bool)
        keep[row] = False
        self._keep_rows(keep)

    def drop_keys(self, keys) -> None:
        """:meth:`drop` the candidates of ``keys`` ((node, label, direction) triples, e.g. another
        model's :attr:`dropped` for the same class and grid) that this model has."""
        keys = set(keys) - self.dropped
        if not keys:
            return
        self.dropped |= keys
        keep = np.array([k not in keys for k in zip(self.node.tolist(), self.labels.tolist(), self.dcodes.tolist())],
                        dtype=bool).reshape(-1)
        if not keep.all():
            self._keep_rows(keep)

    def _keep_rows(self, keep: np.ndarray) -> None:
        self._set_rows(self.s[keep], self.targets[keep], self.labels[keep], self.dcodes[keep], self.D[keep],
                       self.C[keep], self.node[keep], self.q_hold[keep], self.qd_hold[keep])

    # ------------------------------------------------------------------ queries
    def __len__(self) -> int:
        return len(self.s)

    def latest_start(self, c2: float) -> float:
        """The latest start time [s] from which an object with line offset ``c2`` [s] can still
        be caught (``-inf``: never)."""
        return c2 + self.g_max

    def _before_detection(self, c2: float, t: float):
        return InvalidInput(f"a start at t = {t!r} s comes before the detection this pick model was built for "
                            f"(at s = {self.s_from!r} m, t = {c2 + self.c1 * self.s_from!r} s): build it without "
                            "s_from for earlier starts")

    def finish(self, c2: float, t: float) -> float:
        """The earliest cycle end [s] (release done) of an object with ``t_o(s) = c1 s + c2``
        for a cycle starting at ``t`` [s]; ``inf`` if no admissible catch remains.

        Raises:
            InvalidInput: ``t`` before the detection at ``s_from`` (this query and the next two)."""
        if c2 - t > self._late:
            raise self._before_detection(c2, t)
        k = bisect.bisect_right(self._neg_g, c2 - t)
        return c2 + self._f_min[k - 1] if k else math.inf

    def earliest(self, c2: float, t: float) -> float:
        """The earliest catch time [s] of such an object from a start at ``t`` [s] (``inf``)."""
        if c2 - t > self._late:
            raise self._before_detection(c2, t)
        k = bisect.bisect_right(self._neg_g, c2 - t)
        return c2 + self.c1 * self._s_min[k - 1] if k else math.inf

    def best_row(self, c2: float, t: float, rule: str) -> int | None:
        """The candidate the rule picks: ``"cycle"`` (earliest cycle end) or ``"earliest"``
        (earliest catch); None if none is admissible."""
        if c2 - t > self._late:
            raise self._before_detection(c2, t)
        k = bisect.bisect_right(self._neg_g, c2 - t)
        if not k:
            return None
        return self._f_arg[k - 1] if rule == "cycle" else self._s_arg[k - 1]

    def point(self, row: int) -> PickPoint:
        """The grid's catch ``row`` as a :class:`PickPoint`."""
        key = (int(self.labels[row]), DIRECTIONS[int(self.dcodes[row])])
        q = self.targets[row].copy()
        q.setflags(write=False)
        qh = qdh = None
        if self.matched:
            qh, qdh = self.q_hold[row].copy(), self.qd_hold[row].copy()
        return PickPoint(float(self.s[row]), q, key, float(self.D[row]), float(self.C[row]), qh, qdh)

    # ------------------------------------------------------------------ exact evaluations
    def _hold_end(self, x: float, q, key):
        """The hold's end state from the catch ``q`` at ``x``: certified by the hold limits
        (:attr:`holds`), or under jerk limits its end only (the executed catch's hold is checked
        at every sample by the caller)."""
        if self.holds is not None:
            hc = self.holds
            n0 = hc.evaluations
            st = hc.end_state(x, q, key[0]) if hc.certified(x, q, key[0]) else None
            self.evaluations += hc.evaluations - n0
            return (None, None) if st is None else st
        st, spent = hold_end_states(self.scenario, np.asarray(q, dtype=float)[None, :], np.array([key[0]]),
                                    np.array([x]), np.array([x + self.conveyor.speed * self.hold]),
                                    step=math.inf, check_start=True)
        self.evaluations += spent
        return (None, None) if st[0] is None else st[0]

    def evaluate(self, x: float, key: tuple) -> PickPoint | None:
        """The exact catch at ``x`` [m] on curve ``key``: approach, hold end and carry (None
        where the curve does not reach ``x`` or the carry is impossible)."""
        self.evaluations += 1
        rec = self.am.arrival_on(x, key)
        if not rec.reachable or not math.isfinite(rec.duration):
            return None
        q = rec.q
        qh = qdh = None
        if self.matched:
            qh, qdh = self._hold_end(x, q, key)
            if qh is None:
                return None
            c = moving_carry_duration(self.law, qh, qdh, self.place, self.robot)
        else:
            c = carry_duration(self.law, q, self.place, None, self.robot)
        if not math.isfinite(c):
            return None
        return PickPoint(float(x), q, key, float(rec.duration), float(c), qh, qdh)

    def _same_curve(self, row: int, step: int) -> int | None:
        if self._index is None:
            self._index = {k: i for i, k in enumerate(zip(self.node.tolist(), self.labels.tolist(), self.dcodes.tolist()))}
        j = self._index.get((int(self.node[row]) + step, int(self.labels[row]), int(self.dcodes[row])))
        if j is None or float(np.max(np.abs(self.targets[j] - self.targets[row]))) >= _JUMP:
            return None
        return j

    def refine(self, row: int, c2: float, t: float, rule: str) -> PickPoint:
        """The chosen candidate moved between its neighbouring nodes on its curve to where the
        rule does better with exact evaluations: ``"earliest"``, the admissible boundary
        before the node (regula falsi on ``t_o - t - D``, to 1e-12 s); ``"cycle"``, that
        boundary where the cycle ends there sooner, or the cycle end's minimum where the node
        values bracket one (Brent's method, to 1e-5 m). Never worse than the node."""
        best = self.point(row)
        key = best.key
        c1 = self.c1
        tau = t - c2

        def phi(x):
            self.evaluations += 1
            r = self.am.arrival_on(x, key)
            return (c1 * x - tau - r.duration if r.reachable else -math.inf), r

        def e(p):
            return c1 * p.s + p.carry

        lo = best.s
        e_lo = None
        prev = self._same_curve(row, -1)
        if prev is not None:
            xa = float(self.s[prev])
            fa = float(self.g[prev]) - tau
            if fa < 0.0:  # the admissible boundary lies between the nodes
                x, fx, r = nonnegative_end(phi, xa, fa, best.s, float(self.g[row]) - tau, ftol=1e-12, xtol=1e-12)
                p = self.evaluate(x, key) if r is not None and fx >= 0.0 else None
                if p is not None and cost_ok(p, c1, c2, t) and (rule != "cycle" or e(p) <= e(best)):
                    if rule != "cycle":
                        return p
                    lo, e_lo, best = x, e(p), p
                elif p is not None and cost_ok(p, c1, c2, t):
                    lo, e_lo = x, e(p)
            else:
                lo, e_lo = xa, float(self.f[prev] - self.hold - self.release)
        if rule != "cycle":
            return best
        e_node = float(self.f[row] - self.hold - self.release)
        nxt = self._same_curve(row, +1)
        hi, e_hi = float(self.s[row]), None
        if nxt is not None and float(self.g[nxt]) >= tau:
            hi, e_hi = float(self.s[nxt]), float(self.f[nxt] - self.hold - self.release)
        # a minimum between the nodes only where the node is below both ends of its stretch
        if e_lo is None or not (e_node < e_lo and (e_hi is None or e_node <= e_hi)):
            return best
        if hi - lo <= 1e-6:
            return best

        def cost(x):
            p = self.evaluate(x, key)
            if p is None or not cost_ok(p, c1, c2, t):
                return math.inf, p
            return e(p), p

        _, _, p_best, _ = brent_minimum(cost, lo, hi, 1e-5, best.s, e_node)
        if p_best is not None and cost_ok(p_best, c1, c2, t) and e(p_best) < e(best):
            best = p_best
        return best


def cost_ok(p: PickPoint, c1: float, c2: float, t: float) -> bool:
    """Is the catch ``p`` admissible for a start at ``t`` (``t + D <= t_o``)?"""
    return c1 * p.s + c2 - t - p.approach >= 0.0


def _running_argmin(values: np.ndarray, order: np.ndarray) -> list:
    """Per prefix of ``values`` (in ``order``), the original index of its minimum (the first)."""
    if not len(values):
        return []
    run = np.minimum.accumulate(values)
    new = np.concatenate([[True], run[1:] < run[:-1]])  # where a prefix's minimum changes
    at = np.maximum.accumulate(np.where(new, np.arange(len(values)), 0))
    return order[at].tolist()
