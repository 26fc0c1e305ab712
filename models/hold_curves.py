"""The located hold limits of a pick-and-place cell's object class: :class:`HoldCurves` certifies a
velocity-matched catch's hold exactly as ``plan()`` does (with
:class:`~intercept.models.hold_limits.CurveLimits` along each IK curve of the class's grasp line)
and gives the hold's end state."""

from __future__ import annotations

import math

import numpy as np

from .arrival_table import TWO_PI

__all__ = ["HoldCurves", "HOLD_GRID_STEP", "prepare_curves"]

#: Largest spacing [m] of the nodes on which :class:`HoldCurves` locates a class's hold limits
#: (the arrival table's at rest; the limits themselves are located to 1e-9 m between them).
HOLD_GRID_STEP = 0.03


class HoldCurves:
    """The located hold limits of one object class (a scenario's grasp line): per IK label a
    :class:`~intercept.models.hold_limits.CurveLimits` on nodes at most :data:`HOLD_GRID_STEP`
    apart (given a pick model's uniform ``grid`` ``(s, Q, L, own)``, every k-th of its nodes and
    their solutions; built when a catch on that curve is first asked about), which certify a velocity-matched
    catch's hold exactly as ``plan()`` does (every point of ``[s, s + v hold]`` within the joint
    position limits, ``|qd| <= v_max``, ``|qdd| <= a_max``, the branch followed, inside the
    tracking window; not under jerk limits: the jerk between samples needs the walk). The hold's
    end state of a certified catch is its curve's IK at ``s + v hold`` (the catch target's 2*pi
    representative continued) moving with the belt (``J^+ v``)."""

    def __init__(self, scenario, step: float = HOLD_GRID_STEP, grid=None):
        from .hold_limits import CurveLimits

        self._make = CurveLimits
        self.robot, self.conveyor = robot, conv = scenario.robot, scenario.conveyor
        self.ik = scenario.ik
        self.backend = scenario.arrival_model.backend
        self.travel = conv.speed * float(scenario.grasp_hold)
        self.evaluations = 0
        self._grid = None
        if grid is not None:  # a uniform grid's IK (s, Q, L, own): every k-th node, at most step apart
            gs, Q, L, own = grid
            n_g = len(gs)
            h_g = float(gs[1] - gs[0])
            k = max([d for d in range(1, n_g) if (n_g - 1) % d == 0 and d * h_g <= step + 1e-12] or [1])
            self._grid = (float(gs[0]), h_g, n_g, Q, L, own)
            self._grid_rows = None
            sel = own % k == 0
            Q, L, own = Q[sel], L[sel], own[sel] // k
            self.s = np.asarray(gs[::k], dtype=float)
        else:
            n = max(3, int(math.ceil((conv.s_max - conv.s_min) / step - 1e-9)) + 1)
            self.s = np.linspace(conv.s_min, conv.s_max, n)
            Q, L, own = self.ik.solve_flat(self.s)
            self.evaluations = n
        self._h = float(self.s[1] - self.s[0])
        self._nodes_ik = (Q, L, own)  # the curves' raw solutions, taken per label when first needed
        self._curves: dict = {}
        self._rev = np.asarray(robot.revolute, dtype=bool)

    def _sources(self, x_end: np.ndarray, labels: np.ndarray):
        """Per end point ``x_end[i]`` the IK solution of ``labels[i]`` there: ``(Q, src)``, ``src[i]``
        its row of ``Q`` (-1: none). From the pick model's grid where the points are its nodes
        (a table per node and label), else one vectorised IK call."""
        labels = np.asarray(labels, dtype=np.int64)
        if self._grid is not None:
            s0, h, n, Q, L, own = self._grid
            f = (x_end - s0) / h
            idx = np.rint(f)
            if (len(Q) and np.all(np.abs(f - idx) <= 1e-9 * max(1.0, n)) and idx.min() >= 0
                    and idx.max() <= n - 1):
                if self._grid_rows is None:  # (node, label) -> the first solution's row
                    lab0 = int(L.min())
                    table = np.full((n, int(L.max()) - lab0 + 1), -1, dtype=np.int64)
                    r = np.arange(len(L))[::-1]
                    table[own[r], L[r] - lab0] = r
                    self._grid_rows = (table, lab0)
                table, lab0 = self._grid_rows
                col = labels - lab0
                inside = (col >= 0) & (col < table.shape[1])
                src = np.full(len(labels), -1, dtype=np.int64)
                src[inside] = table[idx.astype(np.int64)[inside], col[inside]]
                return Q, src
        ends, at = np.unique(x_end, return_inverse=True)
        self.evaluations += len(ends)
        Q, L, own = self.ik.solve_flat(ends)
        src = np.full(len(labels), -1, dtype=np.int64)
        if not len(Q):
            return Q, src
        lab_min = int(min(L.min(), labels.min()))
        span = int(max(L.max(), labels.max())) - lab_min + 1
        keys = own.astype(np.int64) * span + (L - lab_min)
        order = np.argsort(keys, kind="stable")  # the first solution of each (point, label)
        sk = keys[order]
        want = np.asarray(at).reshape(-1).astype(np.int64) * span + (labels - lab_min)
        pos = np.minimum(np.searchsorted(sk, want), len(sk) - 1)
        hit = sk[pos] == want
        src[hit] = order[pos[hit]]
        return Q, src

    def curve(self, label: int):
        """The :class:`~intercept.models.hold_limits.CurveLimits` of ``label`` (None: no solution
        on any node)."""
        label = int(label)
        if label not in self._curves:
            self._curves[label] = self._new_curve(label, False)
        return self._curves[label]

    def _new_curve(self, label: int, defer_slacks: bool):
        Q, L, own = self._nodes_ik
        sel = np.nonzero(L == label)[0]
        if not len(sel):
            return None
        nodes, first = np.unique(own[sel], return_index=True)
        raw = np.full((len(self.s), self.robot.nq), np.nan)
        raw[nodes] = Q[sel[first]]
        return self._make(self.robot, self.conveyor, self.backend, label, self.s, raw, defer_slacks=defer_slacks)

    def _near(self, xs) -> np.ndarray:
        return np.clip(np.rint((np.asarray(xs, dtype=float) - self.s[0]) / self._h), 0, len(self.s) - 1).astype(int)

    def certified_rows(self, xs, T, labels) -> np.ndarray:
        """Per catch (belt point ``xs[i]`` [m], joint target ``T[i]``, IK label ``labels[i]``):
        is its whole hold certified? (bool array)"""
        xs, T, labels = np.asarray(xs, dtype=float), np.asarray(T, dtype=float), np.asarray(labels)
        ok = np.zeros(len(xs), dtype=bool)
        s_max = self.conveyor.s_max
        inside = xs + self.travel <= s_max + 1e-12
        for lab in np.unique(labels[inside]).tolist():
            rows = np.nonzero(inside & (labels == lab))[0]
            cl = self.curve(lab)
            if cl is None:
                continue
            lists = cl.allowed_at_nodes(self._near(xs[rows]), T[rows], self.travel, s_max)
            groups: dict = {}
            for r, spans in zip(rows.tolist(), lists):
                if spans:
                    groups.setdefault(id(spans), (spans, []))[1].append(r)
            for spans, rs in groups.values():
                rs = np.asarray(rs)
                u, w = np.array([a for a, _ in spans]), np.array([b for _, b in spans])
                x = xs[rs, None]  # within 1e-12 m as hold_path (the spans keep 1e-9 m off a limit)
                ok[rs] = np.any((x >= u - 1e-12) & (x <= w + 1e-12), axis=1)
        return ok

    def certified(self, x: float, q, label: int) -> bool:
        """:meth:`certified_rows` of one catch."""
        x = float(x)
        if x + self.travel > self.conveyor.s_max + 1e-12:
            return False
        cl = self.curve(label)
        if cl is None:
            return False
        spans = cl.allowed_for(x, np.asarray(q, dtype=float), self.travel, self.conveyor.s_max)
        return any(u - 1e-12 <= x <= w + 1e-12 for u, w in spans)

    def _nodes(self, cl, x, x_end):
        """Unwrapped nodes of ``cl`` at the start and end of holds (on the holds' own stretch)."""
        ne, nx = self._near(x_end), self._near(x)
        ne = np.where(cl.ok[ne], ne, np.maximum(ne - 1, 0))
        nx = np.where(cl.ok[nx], nx, np.minimum(nx + 1, len(self.s) - 1))
        return nx, ne

    def _continued(self, raw, ref):
        """``raw`` as the 2*pi representatives nearest ``ref`` (revolute joints)."""
        return np.where(self._rev, raw + TWO_PI * np.round((ref - raw) / TWO_PI), raw)

    def end_states(self, xs, T, labels, rows) -> tuple[np.ndarray, np.ndarray]:
        """The holds' end states ``(QH, QDH)`` (len(xs), nq) of the catches ``rows`` (certified):
        one vectorised IK call at their end points (none where they are nodes of the pick
        model's grid), one batched Jacobian solve per distinct end point and label; NaN rows
        where not found (singular). The end configuration is the catch target continued along
        the unwrapped curve: ``T + q(x_end) - q(x)`` rounded to the IK solution's 2*pi
        representative (a certified hold has no jump)."""
        xs, T, labels = np.asarray(xs, dtype=float), np.asarray(T, dtype=float), np.asarray(labels)
        nq = self.robot.nq
        QH, QDH = np.full((len(xs), nq), np.nan), np.full((len(xs), nq), np.nan)
        rows = np.asarray(rows, dtype=int)
        if not len(rows):
            return QH, QDH
        Q, src = self._sources(xs[rows] + self.travel, labels[rows])
        found = src >= 0
        rows, src = rows[found], src[found]
        if not len(rows):
            return QH, QDH
        uniq, inv = np.unique(src, return_inverse=True)
        qd_u, ok_u = _velocities(self.robot, self.conveyor, Q[uniq])
        raw = Q[src]
        ref = np.empty_like(raw)
        lab_r = labels[rows]
        for lab in np.unique(lab_r).tolist():
            sel = lab_r == lab
            cl = self.curve(lab)
            r = rows[sel]
            nx, ne = self._nodes(cl, xs[r], xs[r] + self.travel)
            ref[sel] = T[r] + cl.q[ne] - cl.q[nx]
        q_end = self._continued(raw, ref)
        inv = np.asarray(inv).reshape(-1)
        good = ok_u[inv] & np.all(np.isfinite(q_end), axis=1)
        QH[rows[good]] = q_end[good]
        QDH[rows[good]] = qd_u[inv][good]
        return QH, QDH

    def end_state(self, x: float, q, label: int):
        """:meth:`end_states` of one certified catch: ``(q, qd)``, or None."""
        from .hold import target_velocity

        x = float(x)
        x_end = x + self.travel
        self.evaluations += 1
        raw = next((np.asarray(qs, dtype=float) for qs, lab in self.backend.solve_list(x_end) if lab == label), None)
        cl = self.curve(label)
        if raw is None or cl is None:
            return None
        nx, ne = self._nodes(cl, np.array([x]), np.array([x_end]))
        q_end = self._continued(raw, np.asarray(q, dtype=float) + cl.q[ne[0]] - cl.q[nx[0]])
        qd = target_velocity(self.robot, self.conveyor, raw)
        if qd is None or not np.all(np.isfinite(q_end)):
            return None
        return q_end, qd


def prepare_curves(pairs) -> None:
    """Build the curves ``(hold_curves, label)`` of several classes not built yet, their node
    slacks in one batch (:func:`~intercept.models.hold_limits.fill_slacks`): the curves each
    class's :meth:`HoldCurves.certified_rows` will ask for, as it would build them."""
    from .hold_limits import fill_slacks

    made = []
    for hc, label in pairs:
        label = int(label)
        if label not in hc._curves:
            cl = hc._curves[label] = hc._new_curve(label, True)
            if cl is not None:
                made.append(cl)
    fill_slacks(made)


def _velocities(robot, conveyor, Q):
    from .hold import target_velocities

    return target_velocities(robot, conveyor, Q)
