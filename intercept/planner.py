"""``plan()``: the earliest catch of a scenario, and ``assess()``: the mode at a chosen point."""

from __future__ import annotations

import bisect
from collections import OrderedDict
import math
import time
from dataclasses import replace
from typing import Literal

import numpy as np

from intercept.exceptions import InvalidInput, UnknownName
from intercept.models.scenario import Scenario
from intercept.search import earliest_on_pieces
from intercept.search.pieces import Piece as SearchPiece
from intercept.search.roots import nonnegative_end

from .solution import Mode, PointAssessment, PointMode, Solution, Status

__all__ = ["plan", "assess", "search_window", "METHODS"]

from intercept.optim.solve import Formulation, SolverName, WarmStart  # types only (no casadi at import)

#: plan()'s methods as a type (editors and type checkers catch a typo).
Method = Literal["newton", "improved", "bisection", "casadi", "auto"]
SEARCH_METHODS = ("newton", "improved", "bisection")
#: The default search: fewest t_r evaluations on benchmarks/bench_search.py, the same answers
#: as Algorithms 4.1 / 4.2 on the dense-scan fuzz (tools/fuzz_dense.py).
DEFAULT_METHOD = "newton"
METHODS = SEARCH_METHODS + ("casadi", "auto")


MAX_TOL = 0.1  # [s]: beyond this "on time" would no longer mean arriving together


def _number(value, what: str) -> float:
    """``value`` as a float, or InvalidInput naming it (no bools, strings or overflowing ints)."""
    if isinstance(value, (bool, bytes, str)):
        raise InvalidInput(f"{what} must be a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InvalidInput(f"{what} must be a number, got {value!r}") from exc


def _check_tol(tol) -> float:
    t = _number(tol, "tol in s")
    if not (t > 0 and math.isfinite(t)):
        raise InvalidInput(f"tol = {tol!r} s must be a positive finite number")
    if t > MAX_TOL:
        raise InvalidInput(f"tol = {t!r} s is larger than {MAX_TOL} s: the robot could be that late at an 'optimal' catch")
    return t


def search_window(scenario: Scenario) -> tuple[tuple[float, float] | None, str]:
    """The belt interval [m] worth searching, and a reason if it is empty: the tracking window
    cut to where the object has not yet passed at ``t_now``. (Where the arm reaches inside it is
    the arrival model's pieces.)"""
    if not isinstance(scenario, Scenario):
        raise InvalidInput(f"search_window() needs a Scenario, got {type(scenario).__name__}")
    conv = scenario.conveyor
    lo, hi = conv.s_min, conv.s_max
    s_obj = scenario.object_position(scenario.t_now)
    if s_obj >= hi:
        return None, f"the object (at s = {s_obj:.4g} m at t_now) has already left the tracking window [{lo:.4g}, {hi:.4g}] m"
    return (max(lo, s_obj), hi), ""


def _solution_at(scenario: Scenario, s: float, mode: Mode, *, method, evaluations, iterations, t0, window, message, details,
                 q=None, catch_time=None, robot_arrival=None, swivel=None, arrival=None, branch=None) -> Solution:
    """An INTERCEPT solution at belt coordinate ``s``; the joint target, catch time, robot
    arrival and swivel default to ``arrival`` (the record of the curve searched) or the
    scenario's own t_r at ``s`` (an NLP passes its own)."""
    arr = arrival
    if arr is None and (q is None or robot_arrival is None):
        arr = scenario.robot_arrival(s)
    t_o = scenario.object_arrival_time(s)
    q = np.array(arr.q if q is None else q, dtype=float)
    q.setflags(write=False)
    pos = scenario.robot.tool_position(q)
    pos.setflags(write=False)
    t_r = arr.time if robot_arrival is None else robot_arrival
    return Solution(
        status=Status.INTERCEPT,
        mode=mode,
        s=float(s),
        catch_time=max(t_r, t_o) if catch_time is None else catch_time,
        position=pos,
        q=q,
        robot_arrival=t_r,
        object_arrival=t_o,
        swivel=arr.swivel if swivel is None else swivel,
        evaluations=evaluations,
        method=method,
        solve_time_s=time.perf_counter() - t0,
        window=window,
        iterations=iterations,
        message=message,
        details=details,
        branch=(arr.branch if arr is not None else None) if branch is None else branch,
        scenario=scenario,
    )


def _no_solution(method, t0, window, message, evaluations=0, iterations=0, details=None) -> Solution:
    return Solution(
        status=Status.NO_SOLUTION, mode=None, s=None, catch_time=None, position=None, q=None,
        robot_arrival=None, object_arrival=None, swivel=None, evaluations=evaluations, method=method,
        solve_time_s=time.perf_counter() - t0, window=window, iterations=iterations, message=message,
        details=details or {},
    )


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
    scenario's hold. The tracking path through the piece is walked once
    (:class:`~intercept.models.hold.BeltPath`, kept in the table: it depends on the robot, belt
    and start state only); a catch keeps the 2*pi representatives its target has (the table's,
    which may switch inside a piece), so the path's limit breaks are found per representative,
    and a catch is kept where its hold reaches neither a break nor the end of the path or of the
    tracking window (in a cell where the representative switches, under both). The piece's exact
    ends are located for it (evaluations, counted, once per table)."""
    from intercept.models.hold import BeltPath, hold_intervals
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


def hold_windows(scenario: Scenario) -> dict:
    """Under a ``grasp_hold``: per curve ``(branch label, direction)``, the belt intervals [m]
    of the search window where a catch leaves room for the hold (the search's own pieces, see
    :func:`_hold_pieces`); the NLP takes them as bounds on its catch point."""
    window, _ = search_window(scenario)
    out: dict = {}
    if window is None:
        return out
    pieces, _, _ = _search_pieces(scenario, window)
    for p in pieces:
        start = p.start if p.start is not None else p.locate_start()[0]
        end = p.end if p.end is not None else p.locate_end()[0]
        out.setdefault(tuple(p.tag.key), []).append((start, end))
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


def _plan_search(scenario: Scenario, method: str, tol: float, t0: float, hold: bool = True) -> Solution:
    window, why = search_window(scenario)
    if window is None:
        return _no_solution(method, t0, None, why)
    am = scenario.arrival_model
    n0, d0 = am.evaluations, am.derivatives
    pieces, table, built = _search_pieces(scenario, window, hold)
    n1 = am.evaluations
    table_evals = n1 - n0  # 0 when the table was already built
    if not table.pieces:
        return _no_solution(method, t0, window, "no IK solution of the grasp pose within the joint limits anywhere in the "
                            "window" + (" on the start configuration's branch" if scenario.branch == "start" else "")
                            + (" with a velocity-matched arrival (the belt's velocity within the joint velocity limits, the "
                               "fastest motion to it within the position limits) at a table node"
                               if scenario.catch == "velocity-matched" else ""),
                            table_evals, 0, {"table_evaluations": table_evals, "search_evaluations": 0, "tol": tol})
    c1, c2 = scenario.object_line
    found = earliest_on_pieces(pieces, c1, c2, tol=tol, method=method)
    arr = am.arrival_on(found.root, found.piece.tag.key) if found.root is not None else None
    search_evals = am.evaluations - n1  # every point computed after the table, the record's too
    evaluations = table_evals + search_evals
    base_details = {"iterates": [list(p) for p in found.iterates], "iterate_phases": list(found.phases),
                    "pieces": list(found.searched), "tol": tol,
                    "table_evaluations": table_evals, "search_evaluations": search_evals,
                    "edge_evaluations": found.edge_evaluations, "derivative_evaluations": am.derivatives - d0}
    if found.root is None:
        msg = ("t_r > t_o over the whole searched window: the robot cannot catch the object" if found.searched else
               "no IK branch reaches the part of the window the object has still to cross within the joint limits")
        if scenario.grasp_hold > 0.0:
            travel = scenario.conveyor.speed * scenario.grasp_hold
            if window[0] + travel > scenario.conveyor.s_max:
                msg = (f"no catch leaves room for the grasp_hold of {scenario.grasp_hold:g} s: its belt travel "
                       f"({travel:.4g} m) does not fit between the object (s = {window[0]:.4g} m at t_now or the "
                       f"window's start) and the window's end {scenario.conveyor.s_max:.4g} m")
            else:
                msg += (f" (with the grasp_hold of {scenario.grasp_hold:g} s: only catches whose hold stays within the "
                        "joint limits and the tracking window count)")
        details = {"kind": "none", "search_status": "no_sign_change", **base_details}
        return _no_solution(method, t0, window, msg, evaluations, 0, details)
    s_c, res = found.root, found.result
    key = found.piece.tag.key
    iterations = res.search.iterations if res.search is not None else 0
    details = {
        "kind": res.kind,
        "search_status": res.status.value,
        "split": res.split,
        "bracket": res.bracket,
        "bracket_evaluations": res.bracket_evaluations,
        "crossing_evaluations": res.search.evaluations if res.search is not None else 0,
        "curve": [arr.branch, key[1]],
        "curve_key": [int(key[0]), key[1]],
        **base_details,
    }
    if res.kind == "waiting":
        at = "start of the searched window" if s_c == window[0] else f"edge of the reachable piece starting at {s_c:.6g} m"
        return _solution_at(
            scenario, s_c, Mode.WAITING, method=method, evaluations=evaluations, iterations=0, t0=t0,
            window=window, details=details, arrival=arr,
            message=f"the robot reaches the {at} before the object and waits there",
        )
    if res.found:
        return _solution_at(
            scenario, s_c, Mode.OPTIMAL, method=method, evaluations=evaluations, iterations=iterations,
            t0=t0, window=window, details=details, arrival=arr,
            message="robot and object arrive together at the first intersection of t_r and t_o",
        )
    if arr.reachable and arr.time <= scenario.object_arrival_time(s_c):
        # No |t_o - t_r| < tol point: t_r jumps across t_o. The root is the admissible end of a
        # collapsed bracket: the earliest point where the robot can be, early, and wait.
        return _solution_at(
            scenario, s_c, Mode.WAITING, method=method, evaluations=evaluations, iterations=iterations,
            t0=t0, window=window, details=details, arrival=arr,
            message=f"t_r jumps across t_o at s = {s_c:.6g} m ({res.status.value}): the robot arrives early there and waits",
        )
    return _no_solution(method, t0, window, f"the search did not converge ({res.status.value}); no catch is claimed",
                        evaluations, iterations, details)


def _plan_nlp(scenario: Scenario, tol: float, t0: float, *, formulation, solver, warm_start, N, method="casadi", search=None) -> Solution:
    from intercept.optim import solve_rendezvous

    if scenario.timing != "trapezoid":
        raise InvalidInput(
            f"the NLP models the trapezoid timing law; scenario {scenario.name!r} uses {scenario.timing!r} "
            "(jerk limits): use timing='trapezoid' or a search method"
        )
    window, why = search_window(scenario)
    res = solve_rendezvous(scenario, formulation=formulation, solver=solver, warm_start=warm_start, N=N)
    details = {
        "formulation": res.formulation,
        "solver": res.solver,
        "warm_start": res.warm_start,
        "nlp_status": res.status.value,
        "return_status": res.return_status,
        "constraint_violation": res.constraint_violation,
        "nlp_solve_time_s": res.solve_time_s,
        "nlp_built": res.details.get("built"),
        "nlp_starts": len(res.details.get("starts", ())),
        "t_now": scenario.t_now,
        "tol": tol,
    }
    if res.trajectory is not None:
        details["trajectory"] = res.trajectory
    evaluations = (search.evaluations if search is not None else 0) + int(res.details.get("evaluations", 0))
    if not res.success:
        return _no_solution(method, t0, window, f"NLP ({res.formulation}, {res.solver}): {res.message}",
                            evaluations, res.iterations, details)
    # Judged by the NLP's own q_f (its timing-law arrival, FK, limits), never by a second IK.
    s_c, T = float(res.s), float(res.catch_time)
    t_r = float(res.robot_arrival)
    details["pose_error"] = res.pose_error
    return _solution_at(
        scenario, s_c, Mode.WAITING if t_r < T - tol else Mode.OPTIMAL, method=method, evaluations=evaluations,
        iterations=res.iterations, t0=t0, window=window, details=details,
        message=f"NLP ({res.formulation}, {res.solver}, {res.warm_start} start): {res.message}",
        q=res.q_f, catch_time=T, robot_arrival=t_r, swivel=res.swivel, branch=res.branch,
    )


def _distrust(scenario: Scenario, sol: Solution) -> str:
    """Why the search's answer cannot be stood behind ("" if it can)."""
    d = sol.details
    if sol.window is None:
        return ""  # nothing to search: the object has passed or the belt is out of reach
    if d.get("kind") == "crossing" and not sol.found:
        return f"the search did not converge ({d.get('search_status')})"
    pieces = d.get("pieces") or [sol.window]
    inside = [x for x, t in d.get("iterates", ()) if not math.isfinite(t) and any(a < x < b for a, b in pieces)]
    if inside:
        return f"IK failed (t_r = inf) at {len(inside)} probe(s) inside the searched window, e.g. s = {inside[0]:.4g} m: t_r is not one quasi-convex curve there"
    if d.get("kind") == "none":
        return "no sign change of t_o - t_r was found: the NLP checks that no admissible catch was missed"
    return ""


def plan(
    scenario: Scenario,
    method: "Method" = "newton",
    tol: float = 1e-4,
    *,
    formulation: "Formulation | None" = None,
    solver: "SolverName" = "ipopt",
    warm_start: "WarmStart" = "search",
    N: int = 40,
) -> Solution:
    """Earliest catch of the scenario's object.

    Args:
        scenario: the problem.
        method: "newton" (default: a safeguarded Newton search on the table's bracket, the
            fewest t_r evaluations), "improved" (paper Algorithm 4.2), "bisection" (Algorithm 4.1), "casadi" (the
            NLP of :func:`intercept.optim.solve_rendezvous`) or "auto" (the improved search, and
            the NLP as a fallback when the search cannot stand behind its answer: it did not
            converge, IK failed inside the searched window, or no sign change was found).
        tol: tolerance on |t_o - t_r| at the catch, in [s] (searches).
        formulation, solver, warm_start, N: passed to the NLP ("casadi", and "auto"'s fallback);
            ``formulation`` None: "endpoint" under the at-rest catch rule, "trajectory" (the
            only one with velocities) under "velocity-matched".

    Under the scenario's ``catch="velocity-matched"`` rule t_r is the minimum time to the
    moving grasp state, the approach is stretched to end exactly at the catch (the robot does
    not arrive early and wait: ``robot_arrival == catch_time``, the minimum time in
    ``details["earliest_arrival"]``), and with ``grasp_hold`` the catch must leave the hold
    inside the pieces' exact ends and the tracking window; the hold is then checked at
    :data:`~intercept.models.hold.HOLD_STEP` samples (limits, velocities, accelerations), and a
    catch failing that check is no solution (the message says why; a later catch is not sought).

    Returns:
        A :class:`Solution`; ``status`` is NO_SOLUTION when there is no admissible catch. For
        "auto", ``details["answered_by"]`` is "search" or "casadi" and
        ``details["fallback_reason"]`` says why the NLP was called ("" if it was not).

    Raises:
        UnknownName: unknown method, formulation or warm start.
        SolverNotFound: unknown or unavailable NLP solver.
        InvalidInput: bad tolerance or N.
    """
    t0 = time.perf_counter()
    if not isinstance(scenario, Scenario):
        raise InvalidInput(f"plan() needs a Scenario, got {type(scenario).__name__}")
    if method not in METHODS:
        raise UnknownName("method", str(method), METHODS)
    tol = _check_tol(tol)
    if formulation is None:
        formulation = "trajectory" if scenario.catch == "velocity-matched" else "endpoint"
    if (scenario.catch == "velocity-matched" and scenario.grasp_hold > 0.0 and scenario.timing != "ruckig"
            and method in SEARCH_METHODS):
        # The catches with a hold are a subset of those without: where the earliest catch without
        # the hold has its hold inside the located hold limits of its curve, it is the earliest
        # with the hold too, and the curves the search did not need are never walked.
        first = _plan_search(scenario, method, tol, t0, hold=False)
        if first.found:
            out = _catch_rule(scenario, first, t0, certified_only=True)
            if out is not None:
                return out
        elif first.window is None or first.details.get("kind") == "none" or "pieces" not in first.details:
            return first  # no catch without the hold (no window, no piece, no crossing): none with it
        sol = _plan_search(scenario, method, tol, t0)
        extra = first.evaluations
        sol = replace(sol, evaluations=sol.evaluations + extra,
                      details={**sol.details, "first_stage_evaluations": extra})
        return _catch_rule(scenario, sol, t0)
    sol = _plan(scenario, method, tol, t0, formulation, solver, warm_start, N)
    if scenario.catch == "velocity-matched":
        return _catch_rule(scenario, sol, t0)
    return _met(scenario, sol, t0)


def _met(scenario: Scenario, sol: Solution, t0: float) -> Solution:
    """An at-rest search answer where the robot is late by at most tol, moved on along its curve
    to where it is not (:func:`_meet_exactly`): ``robot_arrival <= object_arrival == catch_time``,
    so ``s``, ``q`` and ``catch_time`` describe one instant."""
    if not (sol.found and sol.robot_arrival > sol.object_arrival and sol.details.get("curve_key") is not None
            and "nlp_status" not in sol.details):
        return sol
    moved, extra = _meet_exactly(scenario, sol, ftol=float(sol.details.get("tol", 1e-12)))
    if moved is sol:
        return sol
    return replace(moved, evaluations=moved.evaluations + extra, solve_time_s=time.perf_counter() - t0,
                   details={**moved.details, "meeting_evaluations": extra})


def _catch_rule(scenario: Scenario, sol: Solution, t0: float, certified_only: bool = False) -> Solution | None:
    """A catch under the velocity-matched rule: the approach stretched to the catch time (checked
    with Ruckig's minimum duration), the hold checked at its samples."""
    from intercept.models.hold import hold_violation
    from intercept.models.trajectory import matched_approach

    if not sol.found:
        return sol
    extra = 0
    if sol.robot_arrival > sol.object_arrival and sol.details.get("curve_key") is not None:
        sol, extra = _meet_exactly(scenario, sol)
    q = np.asarray(sol.q, dtype=float)
    robot = scenario.robot
    quick = None if "nlp_status" in sol.details else scenario.arrival_model.approach_check(q, sol.catch_time - scenario.t_now)
    if quick is not None:  # the closed form judges the approach (a search answer, no jerk limits)
        traj, (delay, why, qd) = None, quick
    else:
        traj, delay, why, qd = matched_approach(scenario, q, sol.catch_time - scenario.t_now)
    if qd is not None:
        if traj is None and sol.details.get("formulation") == "trajectory" and sol.details.get("trajectory") is not None:
            # the NLP's own motion reaches the state within the limits at its nodes (it may where
            # the time-optimal Ruckig motion leaves them: the search's t_r is inf there)
            sol = replace(sol, message=sol.message + f"; its own motion (details['trajectory']) is the approach: {why}")
            delay, why = 0.0, ""
        if certified_only and (why or not _hold_certified(scenario, sol)):
            return None  # the caller searches with the hold limits
        if not why and "nlp_status" not in sol.details and not _hold_certified(scenario, sol):
            # (an NLP answer's hold was checked by its judge; a search answer inside the hold
            # intervals of its curve is certified by them)
            why = hold_violation(robot, scenario.conveyor, q, sol.s, scenario.grasp_hold,
                                 j_max=robot.j_max if scenario.timing == "ruckig" else None)
    if why and certified_only:
        return None
    if why:
        return _no_solution(sol.method, t0, sol.window, f"the {sol.mode.value} catch at s = {sol.s:.6g} m found by "
                            f"{sol.method} is not executable under the velocity-matched rule: {why}; no catch is claimed",
                            sol.evaluations, sol.iterations, {**sol.details, "rejected_catch": sol.to_dict()})
    details = {**sol.details, "catch_rule": "velocity-matched", "earliest_arrival": sol.robot_arrival,
               "start_delay": delay,
               "target_velocity": qd.tolist(), "grasp_hold": scenario.grasp_hold, "meeting_evaluations": extra}
    return replace(sol, robot_arrival=sol.catch_time, details=details, solve_time_s=time.perf_counter() - t0,
                   evaluations=sol.evaluations + extra,
                   message=sol.message + ("; the approach is stretched to meet the object (velocity-matched catch)"
                                          if sol.robot_arrival < sol.catch_time else "; velocity-matched catch"))


def _hold_certified(scenario: Scenario, sol: Solution) -> bool:
    """Is the catch's hold inside the located hold limits of its curve
    (:class:`~intercept.models.hold_limits.CurveLimits`; not under jerk limits, where the walked path
    and its sampled check decide)?"""
    if scenario.grasp_hold <= 0.0:
        return True
    key = sol.details.get("curve_key")
    if scenario.timing == "ruckig" or key is None:
        return False
    from intercept.models.hold_limits import curve_limits

    am = scenario.arrival_model
    table, _ = am.table()
    raw = table.raws.get(tuple(key))
    if raw is None:
        return False
    conv = scenario.conveyor
    cl = curve_limits(scenario.robot, conv, am.backend, int(key[0]), table.s, raw)
    spans = cl.allowed_for(sol.s, sol.q, conv.speed * scenario.grasp_hold, conv.s_max)
    return any(u <= sol.s <= w for u, w in spans)


def _meet_exactly(scenario: Scenario, sol: Solution, ftol: float = 1e-12) -> tuple[Solution, int]:
    """A search answer where the robot is late by at most tol moved on along its curve to where
    it is not late: ``0 <= t_o - t_r <= ftol`` [s] (Newton steps with dt_r/ds aimed just past the
    meeting, else regula falsi, Illinois). A velocity-matched tool must be at the grasp point when
    the object is, its approach stretched by what is left (``ftol`` 1e-12 s); an at-rest robot may
    be early by up to the plan's tol and wait. Returns the moved answer and the t_r evaluations it
    cost (the answer unchanged if no such point is found nearby)."""
    am = scenario.arrival_model
    key = tuple(sol.details["curve_key"])
    c1, c2 = scenario.object_line
    n0 = am.evaluations

    steps: list = []  # the points evaluated here (iterates of phase "meeting")

    def g(x):
        before = am.evaluations
        r = am.arrival_on(x, key)
        if am.evaluations > before:
            steps.append([float(x), r.time])
        return (c1 * x + c2 - r.time) if r.reachable else -math.inf, r

    def details():
        d = sol.details
        return {**d, "iterates": list(d.get("iterates", [])) + steps,
                "iterate_phases": list(d.get("iterate_phases", [])) + ["meeting"] * len(steps)}

    a, (ga, _) = sol.s, g(sol.s)
    # Newton steps with dt_r/ds (where the curve has it) aimed just past the meeting point
    x, gx, pos = a, ga, None  # pos: (x, g, record) of a point found not late
    for _ in range(3):
        slope = am.slope_on(x, key)
        if slope is None or not c1 - slope > 0.0 or not math.isfinite(gx):
            break
        aim = 1e-13 + min(0.5 * ftol, 1e-3 * abs(gx))  # just on the admissible side
        x = min(x + (aim - gx) / (c1 - slope), scenario.conveyor.s_max)
        gx, rx = g(x)
        if 0.0 <= gx <= ftol:
            pos = (x, gx, rx)
            break
        if gx > 0.0:
            pos = (x, gx, rx) if pos is None or x < pos[0] else pos
        elif math.isfinite(gx) and x > a:
            a, ga = x, gx
    if pos is not None and (pos[1] <= ftol or a < pos[0]):
        b, gb, rb = pos
        if gb > ftol:
            b, gb, rb = nonnegative_end(g, a, ga, b, gb, ftol=ftol, xtol=1e-15, payload=rb)
        moved = _solution_at(scenario, b, sol.mode, method=sol.method, evaluations=sol.evaluations, iterations=sol.iterations,
                             t0=time.perf_counter() - sol.solve_time_s, window=sol.window, details=details(), arrival=rb,
                             message=sol.message + f"; moved {b - sol.s:.3g} m on to where the robot is not late")
        return moved, am.evaluations - n0
    step = 2.0 * max(-ga, 1e-12) / c1
    b, gb, rb = a, ga, None
    for _ in range(30):
        b = min(a + step, scenario.conveyor.s_max)
        gb, rb = g(b)
        if gb >= 0.0 or b >= scenario.conveyor.s_max:
            break
        a, ga, step = b, gb, 2.0 * step
    if not (gb >= 0.0 and math.isfinite(ga)):
        return sol, am.evaluations - n0
    b, gb, rb = nonnegative_end(g, a, ga, b, gb, ftol=1e-12, xtol=1e-15, payload=rb)
    moved = _solution_at(scenario, b, sol.mode, method=sol.method, evaluations=sol.evaluations, iterations=sol.iterations,
                         t0=time.perf_counter() - sol.solve_time_s, window=sol.window, details=details(), arrival=rb,
                         message=sol.message + f"; moved {b - sol.s:.3g} m on to where the robot is not late")
    return moved, am.evaluations - n0


def _plan(scenario: Scenario, method: str, tol: float, t0: float, formulation, solver, warm_start, N) -> Solution:
    nlp = dict(formulation=formulation, solver=solver, warm_start=warm_start, N=N)
    if method in SEARCH_METHODS:
        return _plan_search(scenario, method, tol, t0)
    if method == "casadi":
        return _plan_nlp(scenario, tol, t0, **nlp)
    sol = _plan_search(scenario, DEFAULT_METHOD, tol, t0)
    reason = _distrust(scenario, sol)
    if reason and scenario.timing != "trapezoid":
        details = {**sol.details, "answered_by": "search", "fallback_reason": reason,
                   "fallback": f"not available: the NLP models the trapezoid law, the scenario uses {scenario.timing!r}"}
        return replace(sol, method="auto", details=details, solve_time_s=time.perf_counter() - t0)
    if not reason:
        return replace(sol, method="auto", details={**sol.details, "answered_by": "search", "fallback_reason": ""},
                       solve_time_s=time.perf_counter() - t0)
    # The search's answer is in doubt, so it is no warm start: the NLP starts cold.
    fb = _plan_nlp(scenario, tol, t0, method="auto", search=sol, **{**nlp, "warm_start": "cold"})
    if fb.found or not sol.found:
        fb_details = {**fb.details, "answered_by": "casadi", "fallback_reason": reason, "search": sol.to_dict()}
        return replace(fb, details=fb_details, solve_time_s=time.perf_counter() - t0)
    details = {**sol.details, "answered_by": "search", "fallback_reason": reason, "nlp": fb.to_dict()}
    return replace(sol, method="auto", details=details, solve_time_s=time.perf_counter() - t0,
                   message=sol.message + f"; the NLP fallback found nothing ({fb.message})")


def assess(scenario: Scenario, s: float, tol: float = 1e-4) -> PointAssessment:
    """Mode of a robot sent to belt coordinate ``s`` [m]: waiting (and how long), on time, or
    tracking (late, by how much and how far the object has moved on).

    Raises:
        InvalidInput: ``s`` not finite, or bad ``tol``.
    """
    if not isinstance(scenario, Scenario):
        raise InvalidInput(f"assess() needs a Scenario, got {type(scenario).__name__}")
    tol = _check_tol(tol)
    s = _number(s, "belt coordinate s in m")
    if not math.isfinite(s):
        raise InvalidInput(f"belt coordinate s = {s!r} must be finite")
    arr = scenario.robot_arrival(s)
    t_o = scenario.object_arrival_time(s)
    if not arr.reachable:
        return PointAssessment(s, PointMode.UNREACHABLE, math.inf, t_o, 0.0, math.inf, math.inf, None, "none")
    diff = t_o - arr.time
    if abs(diff) <= tol:
        mode, wait, late = PointMode.ON_TIME, 0.0, 0.0
    elif diff > 0:
        mode, wait, late = PointMode.WAITING, diff, 0.0
    else:
        mode, wait, late = PointMode.TRACKING, 0.0, -diff
    q = arr.q.copy()
    q.setflags(write=False)
    return PointAssessment(s, mode, arr.time, t_o, wait, late, late * scenario.conveyor.speed, q, arr.swivel)
