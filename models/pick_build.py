"""How the pick models of :mod:`.pick` are built, for one object class or several at once.

Per class: the belt grid's IK (every solution at each node), the candidates' approach times from
the start state, the catches no object can make in time left out (:func:`reachable_or_before`),
the holds certified (velocity-matched) and the carries to the place. The classes of one cell
differ only in their grasp line (the object's lateral offset and yaw), so the work that does not
depend on it (the approach times of joint targets from the common start, the carries of catch or
hold-end states to the common place, the IK of many poses) is one call for the rows of every class
whose start state, rules and belt velocity are the same: NumPy's cost here follows the number of
calls, not the rows (stacking eight classes costs about half their calls one by one). Each
class's rows, in their order, are those it would get alone (bitwise: every step works row by row).
"""

from __future__ import annotations

import math

import numpy as np

from .cell import carry_duration, carry_durations, moving_carry_durations
from .hold_curves import HoldCurves, prepare_curves
from .tracking import hold_end_states

__all__ = ["build", "reachable_or_before", "DETECT_TOL"]

#: [s] how far before the detection a pick model's queries may start (rounding: ``c2 = t_d -
#: c1 s_d`` and ``t - c2`` lose a few ulps of times up to 1e9 s)
DETECT_TOL = 1e-6


def reachable_or_before(g: np.ndarray, g_min: float, node: np.ndarray, labels: np.ndarray,
                        dcode: np.ndarray) -> np.ndarray:
    """The rows (bool) that can be admissible (``g >= g_min``, less :data:`DETECT_TOL` for the
    rounding of the objects' line offsets and start times) and those one node upstream of such a
    row on the same label and direction (the bracket
    :meth:`~intercept.models.pick.PickModel.refine` starts from)."""
    can = g >= g_min - DETECT_TOL
    if can.all() or not len(g):
        return can
    lab = labels.astype(np.int64) - int(labels.min())
    per_node = 3 * (int(lab.max()) + 1)  # (label, direction code 0..2) per node
    key = node.astype(np.int64) * per_node + 3 * lab + dcode
    hit = np.zeros(int(key.max()) + per_node + 1, dtype=bool)  # (a table: np.isin costs ~3x)
    hit[key[can]] = True
    return can | hit[key + per_node]  # its curve's row one node downstream can be


def build(models: list) -> None:
    """Fill the rows of ``models`` (:class:`~intercept.models.pick.PickModel` set up, not built):
    the grid's IK stacked where the classes share a closed form, the approach times and carries
    stacked per group of classes that share the start state, rules and belt velocity."""
    grids = _grid_ik(models)
    for m, grid in zip(models, grids):
        m.evaluations += len(m.nodes)
        if m.matched and not m.law.jerk_limited:
            m.holds = HoldCurves(m.scenario, grid=grid)
    groups: dict = {}
    for i, m in enumerate(models):
        groups.setdefault(_stack_key(m), []).append(i)
    for idx in groups.values():
        _rows([models[i] for i in idx], [grids[i] for i in idx])


def _stack_key(m) -> tuple:
    """What a class's approach times and carries depend on besides its joint targets: classes
    with equal keys are computed in one call."""
    sc, am = m.scenario, m.am
    conv = sc.conveyor
    arr = (sc.q0, sc.v0, m.place, conv.direction)
    return (id(sc.robot), id(type(am)), tuple(None if a is None else np.asarray(a, float).tobytes() for a in arr),
            float(conv.speed), sc.timing, sc.swivel, sc.branch, sc.catch, float(sc.grasp_hold), m.release,
            am.start_labels)


def _grid_ik(models: list) -> list:
    """Per model its grid's IK ``(s, Q, L, own)``: one call for the poses of every model on the
    same closed form (the solutions of each pose do not depend on the others), else its own."""
    out: list = [None] * len(models)
    shared: dict = {}
    for i, m in enumerate(models):
        ik = m.scenario.ik
        poses = getattr(ik, "poses", None)
        if poses is None or len(models) == 1:
            out[i] = (m.nodes, *ik.solve_flat(m.nodes))
        else:
            shared.setdefault(id(ik.ik), (ik.ik, []))[1].append((i, poses(m.nodes)))
    for solver, items in shared.values():
        Q, L, own = solver.solve_flat(np.concatenate([P for _, P in items]))
        start = 0
        for i, P in items:
            lo, hi = np.searchsorted(own, [start, start + len(P)])
            out[i] = (models[i].nodes, Q[lo:hi], L[lo:hi], own[lo:hi] - start)
            start += len(P)
    return out


def _rows(models: list, grids: list) -> None:
    """The rows of models that share a stack key: candidates, pruning, holds, carries."""
    first = models[0]
    sols = []
    for m, (s, Q, L, own) in zip(models, grids):
        sol = np.arange(len(Q))
        if m.matched:  # catches whose hold ends inside the window (the nodes past it serve the holds)
            conv = m.conveyor
            sol = sol[s[own] + conv.speed * m.hold <= conv.s_max + 1e-12]
        sols.append(sol)
    sizes = [len(x) for x in sols]
    if not sum(sizes):
        for m in models:
            m._set_rows(*m._empty())
        return
    Qs = np.concatenate([g[1][x] for g, x in zip(grids, sols)])
    Ls = np.concatenate([g[2][x] for g, x in zip(grids, sols)])
    T, Lc, dcode, dur, r = first.am.candidates(Qs, Ls)
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    which = np.searchsorted(offsets, r, side="right") - 1  # the class of each candidate row
    parts = []
    for k, (m, (s, Q, L, own), sol) in enumerate(zip(models, grids, sols)):
        sel = np.nonzero(which == k)[0]
        node = own[sol[r[sel] - offsets[k]]]
        Tk, Lk, dk, Dk = T[sel], Lc[sel], dcode[sel], dur[sel]
        keep = np.isfinite(Dk)
        if m.s_from is not None:
            keep &= reachable_or_before(m.c1 * s[node] - Dk, m.c1 * m.s_from, node, Lk, dk)
        parts.append((s[node[keep]], Tk[keep], Lk[keep], dk[keep], Dk[keep], node[keep]))
    carries = _carries(models, parts)
    for m, (xs, Tk, Lk, dk, Dk, node), (C, QH, QDH) in zip(models, parts, carries):
        ok = np.isfinite(C)
        m._set_rows(xs[ok], Tk[ok], Lk[ok], dk[ok], Dk[ok], C[ok], node[ok], QH[ok], QDH[ok])


def _carries(models: list, parts: list) -> list:
    """Per model ``(C, QH, QDH)`` of its candidate rows: the carry [s] (inf: none) and the hold's
    end state (NaN at rest); the carries of all in one call where the law allows."""
    first = models[0]
    law, place, robot = first.law, first.place, first.robot
    nq = robot.nq
    if not first.matched:
        C = carry_durations(law, np.concatenate([p[1] for p in parts]), place)
        out, start = [], 0
        for p in parts:
            n = len(p[1])
            out.append((C[start:start + n], np.full((n, nq), np.nan), np.full((n, nq), np.nan)))
            start += n
        return out
    if first.holds is not None:  # certified by each class's located hold limits
        pairs = []  # the curves the certification will ask for: their node slacks in one batch
        for m, (xs, Tk, Lk, _, _, _) in zip(models, parts):
            inside = xs + m.holds.travel <= m.conveyor.s_max + 1e-12
            pairs += [(m.holds, lab) for lab in np.unique(Lk[inside]).tolist()]
        if len(models) > 1:
            prepare_curves(pairs)
        ends = []
        for m, (xs, Tk, Lk, _, _, _) in zip(models, parts):
            hc = m.holds
            n0 = hc.evaluations
            rows = np.nonzero(hc.certified_rows(xs, Tk, Lk))[0]
            ends.append(hc.end_states(xs, Tk, Lk, rows))
            m.evaluations += hc.evaluations - n0
        C = moving_carry_durations(law, np.concatenate([e[0] for e in ends]), np.concatenate([e[1] for e in ends]),
                                   place, robot)
        out, start = [], 0
        for QH, QDH in ends:
            out.append((C[start:start + len(QH)], QH, QDH))
            start += len(QH)
        return out
    out = []
    for m, (xs, Tk, Lk, _, _, _) in zip(models, parts):  # under jerk limits: the screened hold, Ruckig's carry
        n = len(Tk)
        QH, QDH, C = np.full((n, nq), np.nan), np.full((n, nq), np.nan), np.full(n, math.inf)
        ends, spent = hold_end_states(m.scenario, Tk, Lk, xs, xs + m.conveyor.speed * m.hold)
        m.evaluations += spent
        for i, st in enumerate(ends):
            if st is not None:
                QH[i], QDH[i] = st
                C[i] = carry_duration(law, st[0], place, st[1], robot)
        out.append((C, QH, QDH))
    return out
