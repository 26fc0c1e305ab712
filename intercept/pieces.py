"""The arrival model's pieces inside the search window as plain search pieces: the curves'
callables, their tabulated values at the start time, exact-edge locators and, under a
``grasp_hold``, the parts where a catch leaves room for the hold."""

from __future__ import annotations

import bisect
import math
from collections import OrderedDict

from intercept.models.scenario import Scenario
from intercept.search.pieces import Piece as SearchPiece

__all__ = ["_search_pieces", "_hold_pieces", "HOLD_CACHE"]


#: Hold intervals kept per arrival table (pieces x hold values), least recently used dropped.
HOLD_CACHE = 512


def _tabulated(table, pc, a: int, b: int, t_now: float, kept: dict) -> tuple[list, list, dict]:
    """Nodes ``a:b`` of piece ``pc`` as search data: belt coordinates, t_r values at ``t_now``
    and the search's memo for the durations there (kept in the table, shared by every object
    and start time: one entry per piece and first node in the window, so bounded); the values
    at ``t_now`` kept in ``kept`` (this arrival model's and table's: see :func:`_kept`)."""
    ck = ("tabulated", pc.key, pc.first, pc.last, a, b)
    out = kept.get(ck)
    if out is not None:
        return out
    hit = table.located.get(ck)
    if hit is None:
        hit = table.located[ck] = (table.s_list[a:b], table.duration_lists[pc.key][a:b], {})
    xs, d, memo = hit
    out = (xs, [t_now + v for v in d], memo)
    if len(kept) < 4096:  # bounded like the table's entries (pieces x first nodes in the window)
        kept[ck] = out
    return out


def _kept(am, table) -> dict:
    """What the planner keeps per arrival model for its current table (one slot, replaced when
    the shared tables are rebuilt): the curves' search callables (``"functions"``, see
    :func:`_curve_functions`) and the tabulated values at the model's start time."""
    slot = am.memo.get("planner")
    if slot is None or slot[0] is not table:
        slot = am.memo["planner"] = (table, {"functions": _curve_functions(am, table)})
    return slot[1]


def _curve_functions(am, table) -> dict:
    """Per curve of ``table``: its ``t_r``, ``dt_r`` and dip-bound callables for the search."""
    fns = {}
    for key in {pc.key for pc in table.pieces}:
        def t_r(x, key=key):
            return am.arrival_on(x, key).time

        def dt_r(x, key=key):
            return am.slope_on(x, key)

        def dip_bound(pts, a, b, c1, c2, key=key):
            return am.dip_bound(table, key, pts, a, b, c1, c2)

        fns[key] = (t_r, dt_r, dip_bound)
    return fns


def _intersect(a: list, b: list) -> list:
    """The intersection of two sorted lists of closed intervals."""
    out, i, j = [], 0, 0
    while i < len(a) and j < len(b):
        u, w = max(a[i][0], b[j][0]), min(a[i][1], b[j][1])
        if w >= u:
            out.append((u, w))
        if a[i][1] < b[j][1]:
            i += 1
        else:
            j += 1
    return out


def _hold_pieces(scenario: Scenario, am, table, pc, lo: float, hi: float, t_r, dt_r) -> list:
    """The parts of table piece ``pc`` (within ``[lo, hi]``) where a catch leaves room for the
    scenario's hold. The hold limits of the piece's IK curve
    (:class:`~intercept.models.hold_limits.CurveLimits`, kept per robot and belt) give, per 2*pi
    representative of the catch's target (the table's, which may switch inside a piece), the
    catch points whose hold reaches no limit break nor the end of the tracking window (in a cell
    where the representative switches, under both); the piece's exact ends are located when the
    search needs them. Under jerk limits the tracking path is walked instead
    (:class:`~intercept.models.belt_path.BeltPath`, with the jerk between samples) and the piece's exact
    ends are located for it. Kept in the table per piece and hold."""
    from intercept.models.belt_path import BeltPath, hold_intervals
    from intercept.models.hold_limits import curve_limits

    conv = scenario.conveyor
    travel = conv.speed * scenario.grasp_hold
    sn = table.s_list
    if pc.island:
        if pc.probe is None:
            return []
        e_l, e_r = pc.lo_exact, pc.hi_exact
        rec = am.arrival_on(pc.probe, pc.key)
        if not rec.reachable:
            return []
        s_a, q_a = pc.probe, rec.q
        nodes: list = []
    elif scenario.timing != "ruckig":
        # the hold limits do not need the piece's exact ends: the cells next to them reach the
        # nodes outside, and the ends are located when the search needs them (as without a hold)
        e_l = sn[pc.first] if pc.left_out is None else sn[pc.left_out]
        e_r = sn[pc.last] if pc.right_out is None else sn[pc.right_out]
        s_a, q_a = sn[pc.first], table.targets[pc.key][pc.first]
        nodes = list(range(pc.first, pc.last + 1))
    else:
        e_l = sn[pc.first] if pc.left_out is None else am.located_edge(pc, "left", table)[0]
        e_r = sn[pc.last] if pc.right_out is None else am.located_edge(pc, "right", table)[0]
        s_a, q_a = sn[pc.first], table.targets[pc.key][pc.first]
        nodes = list(range(pc.first, pc.last + 1))
    ck = (pc.key, pc.first, pc.last, pc.island, pc.probe, scenario.grasp_hold)
    kept = table.located.setdefault("hold-intervals", OrderedDict())  # bounded: a study may sweep the hold
    hit = kept.get(ck)
    if hit is not None:
        kept.move_to_end(ck)
    else:
        spans: dict = {}
        cl = None
        if scenario.timing != "ruckig":
            # the limits along the IK curve itself, once per robot, belt and curve (models/hold_limits.py)
            cl = curve_limits(scenario.robot, conv, am.backend, pc.key[0], table.s, table.raws[pc.key])

            def allowed(q, x):
                return cl.allowed_for(x, q, travel, conv.s_max)
        else:  # jerk limits: the walked path, its jerk between samples (models/hold.py)
            path = BeltPath(scenario.robot, conv, q_a, s_a, e_l, min(e_r + travel, conv.s_max), j_max=scenario.robot.j_max)

            def allowed(q, x):
                shift = path.shift_of(x, q)
                key = tuple(shift.tolist())
                if key not in spans:
                    spans[key] = hold_intervals(path.lo, min(path.hi, conv.s_max), path.bad(shift), travel)
                return spans[key]

        if pc.island:
            hit = _intersect(allowed(q_a, s_a), [(e_l, e_r)])
        else:
            T = table.targets[pc.key]
            per_node = ([allowed(T[i], sn[i]) for i in nodes] if cl is None
                        else cl.allowed_at_nodes(nodes, T[nodes], travel, conv.s_max))
            cells = [((e_l, sn[nodes[0]]), per_node[0])]
            for k in range(len(nodes) - 1):
                both = per_node[k] if per_node[k] is per_node[k + 1] else _intersect(per_node[k], per_node[k + 1])
                cells.append(((sn[nodes[k]], sn[nodes[k + 1]]), both))
            cells.append(((sn[nodes[-1]], e_r), per_node[-1]))
            hit = []
            for cell, ok in cells:
                for u, w in _intersect(ok, [cell]):
                    if hit and u <= hit[-1][1]:
                        hit[-1] = (hit[-1][0], max(hit[-1][1], w))  # touching at a node: one stretch
                    else:
                        hit.append((u, w))
        kept[ck] = hit
        while len(kept) > HOLD_CACHE:
            kept.popitem(last=False)
    out = []
    t_now = scenario.t_now
    rough = scenario.timing != "ruckig" and not pc.island
    for u, w in hit:
        u, w = max(u, e_l, lo), min(w, e_r, hi)
        if not w > u:
            continue
        if pc.island:
            probe = pc.probe if u < pc.probe < w else None
            out.append(SearchPiece(t_r, [], [], u, u, None, w, w, None, probe=probe, tag=pc, dt_r=dt_r))
            continue
        # rough ends (the nodes outside, see above): where a stretch reaches into the cell next
        # to a piece end, its start (end) is that end, located when the search needs it; a
        # stretch lying inside such a cell is cut by the located end now
        lazy_l = lazy_r = False
        if rough and pc.left_out is not None and u < sn[pc.first]:
            if w >= sn[pc.first]:
                lazy_l = True
            else:
                u = max(u, am.located_edge(pc, "left", table)[0])
        if rough and pc.right_out is not None and w > sn[pc.last]:
            if u <= sn[pc.last]:
                lazy_r = True
            else:
                w = min(w, am.located_edge(pc, "right", table)[0])
        if not w > u:
            continue
        i, j = bisect.bisect_right(sn, u, pc.first, pc.last + 1), bisect.bisect_left(sn, w, pc.first, pc.last + 1)
        xs, values, memo = _tabulated(table, pc, i, j, t_now, _kept(am, table))

        def edge(side, pc=pc, u=u, w=w):
            e, n, dur = am.located_edge(pc, side, table)
            x = max(e, u) if side == "left" else min(e, w)
            return x, n, (t_now + dur if dur is not None and x == e else None)

        out.append(SearchPiece(t_r, xs, values,
                               None if lazy_l else u, u, (lambda edge=edge: edge("left")) if lazy_l else None,
                               None if lazy_r else w, w, (lambda edge=edge: edge("right")) if lazy_r else None,
                               tag=pc, dt_r=dt_r, memo=memo, memo_shift=t_now))
    return out


def _search_pieces(scenario: Scenario, window: tuple[float, float], hold: bool = True):
    """The arrival model's pieces inside ``window`` as plain search pieces (curve callables,
    tabulated values, exact-edge locators), and whether the table was built by this call."""
    am = scenario.arrival_model
    table, built = am.table()
    lo, hi = window
    sn = table.s_list
    t_now = scenario.t_now
    out = []
    i_lo, i_hi = bisect.bisect_left(sn, lo), bisect.bisect_right(sn, hi)  # nodes within the window
    # A hold of grasp_hold seconds follows the belt from the catch (see _hold_pieces).
    travel = scenario.conveyor.speed * scenario.grasp_hold if hold else 0.0
    kept = _kept(am, table)
    fns = kept["functions"]
    for pc in table.pieces:
        t_r, dt_r, dip_bound = fns[pc.key]

        def edge(side, pc=pc):
            e, n, dur = am.located_edge(pc, side, table)
            x = max(e, lo) if side == "left" else min(e, hi)
            return x, n, (t_now + dur if dur is not None and x == e else None)

        if pc.island:
            if pc.hi_exact <= lo or pc.lo_exact >= hi:
                continue
            if travel > 0.0:
                out.extend(_hold_pieces(scenario, am, table, pc, lo, hi, t_r, dt_r))
                continue
            out.append(SearchPiece(t_r, [], [], max(lo, pc.lo_exact), max(lo, pc.lo_exact), None,
                                   min(hi, pc.hi_exact), min(hi, pc.hi_exact), None, probe=pc.probe, tag=pc, dt_r=dt_r))
            continue
        left_out = sn[pc.left_out] if pc.left_out is not None else -math.inf
        right_out = sn[pc.right_out] if pc.right_out is not None else math.inf
        if right_out <= lo or left_out >= hi:
            continue
        a, b = max(pc.first, i_lo), min(pc.last + 1, i_hi)
        start_known = pc.left_out is None or lo >= sn[pc.first]
        end_known = pc.right_out is None or hi <= sn[pc.last]
        if travel > 0.0:
            out.extend(_hold_pieces(scenario, am, table, pc, lo, hi, t_r, dt_r))
            continue
        xs, values, memo = _tabulated(table, pc, a, b, t_now, kept)
        out.append(SearchPiece(
            t_r, xs, values,
            lo if start_known else None, max(lo, left_out), None if start_known else (lambda pc=pc: edge("left", pc)),
            hi if end_known else None, min(hi, right_out), None if end_known else (lambda pc=pc: edge("right", pc)),
            tag=pc, dt_r=dt_r, memo=memo, memo_shift=t_now, dip_bound=dip_bound,
        ))
    return out, table, built
