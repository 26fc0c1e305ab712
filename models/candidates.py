"""The joint targets of every IK solution at a belt point, and their arrival times.

Per IK solution: per revolute joint the 2*pi representative within the joint limits nearest to
the start angle, prismatic joints unshifted, and for a vertical base joint the nearest
representative in each allowed turning direction; each (solution, direction) is a candidate with
the timing law's duration from the start state (:class:`CandidatesMixin`, a part of
:class:`~intercept.models.arrival.ArrivalModel`): vectorised over many points for the table,
in plain Python for one point (the scalar hot path), and under the trapezoid law the fastest
candidate found without computing the others in full (:meth:`CandidatesMixin.best_trapezoid`).
"""

from __future__ import annotations

import math

import numpy as np

from .arrival_table import DIRECTIONS
from .timing.state import state_duration_bounds_1

__all__ = ["CandidatesMixin", "SCALAR_BATCH", "TWO_PI"]

TWO_PI = 2.0 * math.pi
SCALAR_BATCH = 6  # velocity-matched candidates of one point computed in plain Python up to this many


class CandidatesMixin:
    """Joint targets and their durations (the arrival model's attributes: limits, start state,
    rules, timing law)."""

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
            states: dict = {}  # id of the IK solution -> (its state, its qd list, the last bounds)
            for i, (t, lab, direction, _) in enumerate(out):
                key = id(raws[i])
                hit = states.get(key)
                if hit is None:
                    st = self._jacobian_state(raws[i])
                    qd = None if st is None else st[0].tolist()
                    if qd is not None:
                        for x, v in zip(qd, self._v_l):
                            if x > v or -x > v:
                                qd = None
                                break
                    hit = states[key] = [st, qd, None]
                st, qd, shared = hit
                if qd is None:
                    dur = math.inf
                else:  # the other base direction of the same solution: only joint 0's bounds differ
                    dur, fastest, bounds = state_duration_bounds_1(
                        self._q0_l, t, self._v0_l, qd, self._v_l, self._a_l, self._lo_l, self._hi_l,
                        shared=shared)
                    hit[2] = bounds
                    st = (st[0], st[1], (fastest, bounds))  # the approach check reuses the bounds
                if st is not None:
                    self._remember_state(t, st)
                out[i] = (t, lab, direction, dur)
        return out

    def _labelled(self, sols, label: int | None):
        """``(q, label)`` of the solutions, or with ``label`` given only its solution's, found
        where it was last time first (labels are computed on demand)."""
        qs = getattr(sols, "qs", None)
        if label is None or qs is None:
            return sols
        i = self._label_index(sols, label)
        return () if i is None else ((qs[i], label),)

    def _label_index(self, sols, label: int) -> int | None:
        """The index of ``label``'s solution in ``sols`` (None if it has none), tried first
        where it was last time (labels are computed on demand)."""
        hint = self._label_hint.get(label)
        if hint is not None and hint < len(sols.qs) and sols.label(hint) == label:
            return hint
        for i in range(len(sols.qs)):
            if sols.label(i) == label:
                self._label_hint[label] = i
                return i
        return None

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
        if label is not None:  # one curve: its solution only
            i = self._label_index(sols, label)
            indices = () if i is None else (i,)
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
