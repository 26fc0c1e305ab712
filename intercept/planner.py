"""``plan()``: the earliest catch of a scenario, and ``assess()``: the mode at a chosen point."""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from intercept.exceptions import InvalidInput, UnknownName
from intercept.models.scenario import Scenario
from intercept.search import first_crossing

from .solution import Mode, PointAssessment, PointMode, Solution, Status

__all__ = ["plan", "assess", "search_window", "METHODS"]

SEARCH_METHODS = ("improved", "bisection")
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
    """The belt interval [m] worth searching, and a reason if it is empty.

    The tracking window cut to where the object has not yet passed at ``t_now`` and to the part
    of the belt the IK continuation reached from the start configuration.
    """
    conv = scenario.conveyor
    lo, hi = conv.s_min, conv.s_max
    s_obj = scenario.object_position(scenario.t_now)
    if s_obj >= hi:
        return None, f"the object (at s = {s_obj:.4g} m at t_now) has already left the tracking window [{lo:.4g}, {hi:.4g}] m"
    lo = max(lo, s_obj)
    table = scenario.ik.table_interval
    if table is None:
        return None, "the belt is unreachable from the start configuration's IK branch"
    t_lo, t_hi = table
    lo, hi = max(lo, t_lo), min(hi, t_hi)
    if not lo < hi:
        return None, f"the arm cannot reach the part of the window the object has still to cross (reachable: [{t_lo:.4g}, {t_hi:.4g}] m)"
    return (lo, hi), ""


def _solution_at(scenario: Scenario, s: float, mode: Mode, *, method, evaluations, iterations, t0, window, message, details,
                 q=None, catch_time=None, robot_arrival=None, swivel=None) -> Solution:
    """An INTERCEPT solution at belt coordinate ``s``; the joint target, catch time, robot
    arrival and swivel default to the scenario's own t_r at ``s`` (an NLP passes its own)."""
    arr = scenario.robot_arrival(s) if q is None or robot_arrival is None else None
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
    )


def _no_solution(method, t0, window, message, evaluations=0, iterations=0, details=None) -> Solution:
    return Solution(
        status=Status.NO_SOLUTION, mode=None, s=None, catch_time=None, position=None, q=None,
        robot_arrival=None, object_arrival=None, swivel=None, evaluations=evaluations, method=method,
        solve_time_s=time.perf_counter() - t0, window=window, iterations=iterations, message=message,
        details=details or {},
    )


def _edge(inside_ok, inside: float, outside: float, log: list, xtol: float = 1e-7) -> tuple[float, float]:
    """Bisection between a point inside a piece and one outside it [m], down to ``xtol``.

    ``inside_ok(s)`` returns (still in the piece?, t_r(s)); each call is one t_r evaluation,
    appended to ``log`` as ``(s, t_r(s))``. Returns the final ``(inside, outside)`` pair.
    """
    while abs(outside - inside) > xtol:
        mid = 0.5 * (inside + outside)
        ok, t = inside_ok(mid)
        log.append((mid, t))
        if ok:
            inside = mid
        else:
            outside = mid
    return inside, outside


def reachable_pieces(scenario: Scenario, window: tuple[float, float]):
    """The searched window split where t_r is infinite (joint limits cut the reach on the start
    branch) or jumps (a joint target switches to another 2*pi representative, e.g. a forced
    swivel turning the long way): :class:`intercept.models.arrival.Piece` objects in belt
    order, from the IK table (no t_r evaluation). The usual window is one piece."""
    return scenario.arrival_model.pieces(*window)


def _plan_search(scenario: Scenario, method: str, tol: float, t0: float) -> Solution:
    window, why = search_window(scenario)
    if window is None:
        return _no_solution(method, t0, None, why)
    pieces = reachable_pieces(scenario, window)
    if not pieces:
        return _no_solution(method, t0, window, "the joint limits exclude the whole window on the start configuration's IK branch")
    c1, c2 = scenario.object_line
    t_r = scenario.robot_arrival_time
    am = scenario.arrival_model
    iterates: list = []
    spent = 0  # t_r evaluations so far
    before_last = 0  # evaluations before the last first_crossing call
    last: tuple[float, float] | None = None  # interval of the last first_crossing call
    searched: list[tuple[float, float]] = []  # intervals handed to first_crossing, in order

    def run(a: float, b: float):
        nonlocal spent, before_last, last
        before_last = spent
        r = first_crossing(t_r, c1, c2, a, b, tol=tol, method=method)
        spent += r.evaluations
        iterates.extend(list(p) for p in r.iterates)
        last = (a, b)
        searched.append(last)
        return r

    def edge(q_ref, inside: float, outside: float, xtol: float) -> tuple[float, float]:
        nonlocal spent
        log: list = []
        e = _edge(lambda x: (am.continues(x, q_ref), t_r(x)), inside, outside, log, xtol)
        spent += len(log)
        iterates.extend(list(p) for p in log)
        return e

    lo, hi = window
    res = None
    for pc in pieces:  # in belt order: the first piece with an admissible point has the earliest catch
        # Where the piece begins: the window's start, or between its first table node and the
        # node before, located to 0.1 mm (t_r is often at its lowest there, e.g. next to a forced
        # swivel's jump, so the earliest catch can lie before the first node).
        out = None
        if pc.left_out is None or pc.first <= lo:
            a = lo
        else:
            a, out = edge(pc.q_first, pc.first, pc.left_out, 1e-4)
            a = max(a, lo)
        if pc.right_out is None or pc.last >= hi:
            b = hi
        elif pc.last < lo:  # the piece's nodes end before the window: does its edge reach into it?
            b, _ = edge(pc.q_last, pc.last, pc.right_out, 1e-7)
        else:
            b = pc.last
        if b <= lo or a >= hi:
            continue
        res = run(a, b) if a < b else None
        if out is not None and res is not None and res.kind == "waiting":
            # Early already at that edge: the earliest catch is at the exact edge.
            e, _ = edge(pc.q_first, a, out, 1e-7)
            if e < a:
                res = run(e, a)
                a = e
        if pc.right_out is not None and lo <= pc.last < hi and (res is None or res.kind == "none"):
            # Late up to the piece's last node: the sliver up to the piece's true edge remains.
            e, _ = edge(pc.q_last, pc.last, pc.right_out, 1e-7)
            e = min(e, hi)
            start = a if res is None else b
            if e > start:
                res = run(start, e)
            b = e
        if res is not None and res.kind != "none":
            break
    if last is None:
        return _no_solution(method, t0, window, "no reachable piece of the window is wider than 0.1 um on the start configuration's IK branch",
                            spent, 0, {"iterates": iterates, "tol": tol})
    window = (min(searched[0][0], last[0]), max(searched[-1][1], last[1]))
    base_details = {"iterates": iterates, "pieces": searched, "tol": tol}
    a, b = last
    iterations = res.search.iterations if res.search is not None else 0
    evaluations = spent
    details = {
        "kind": res.kind,
        "search_status": res.status.value,
        "split": res.split,
        "bracket": res.bracket,
        "bracket_evaluations": before_last + res.bracket_evaluations,
        "search_evaluations": res.evaluations - res.bracket_evaluations,
        **base_details,
    }
    if res.kind == "waiting":
        at = "start of the searched window" if a == window[0] else f"start of the reachable piece [{a:.4g}, {b:.4g}] m"
        return _solution_at(
            scenario, a, Mode.WAITING, method=method, evaluations=evaluations, iterations=0, t0=t0,
            window=window, details=details,
            message=f"the robot reaches the {at} before the object and waits there",
        )
    if res.kind == "crossing" and res.found:
        return _solution_at(
            scenario, res.root, Mode.OPTIMAL, method=method, evaluations=evaluations, iterations=iterations,
            t0=t0, window=window, details=details,
            message="robot and object arrive together at the first intersection of t_r and t_o",
        )
    if res.kind == "crossing" and res.root is not None:
        # No |t_o - t_r| < tol point: t_r jumps across t_o inside the piece. The root is the
        # admissible end of a collapsed bracket: the earliest point where the robot can be,
        # early, and wait.
        s_w = res.root
        if scenario.robot_arrival_time(s_w) <= scenario.object_arrival_time(s_w):
            return _solution_at(
                scenario, s_w, Mode.WAITING, method=method, evaluations=evaluations, iterations=iterations,
                t0=t0, window=window, details=details,
                message=f"t_r jumps across t_o at s = {s_w:.6g} m ({res.status.value}): the robot arrives early there and waits",
            )
    if res.kind == "none":
        msg = "t_r > t_o over the whole searched window: the robot cannot catch the object"
    else:
        msg = f"the search did not converge ({res.status.value}); no catch is claimed"
    return _no_solution(method, t0, window, msg, evaluations, iterations, details)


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
        "tol": tol,
    }
    if res.trajectory is not None:
        details["trajectory"] = res.trajectory
    evaluations = search.evaluations if search is not None else 0
    if not res.success:
        return _no_solution(method, t0, window, f"NLP ({res.formulation}, {res.solver}): {res.message}",
                            evaluations, res.iterations, details)
    s_c = float(res.s)
    t_o = scenario.object_arrival_time(s_c)
    arr = scenario.robot_arrival(s_c)
    t_r = arr.time if arr.reachable else float(res.catch_time)
    if t_r > float(res.catch_time) + max(tol, 1e-6):
        # The NLP's motion is not the planner's t_r (e.g. another joint representative): never
        # report a catch the scenario's own timing says the robot is late for.
        return _no_solution(method, t0, window, f"the NLP's catch at s = {s_c:.6g} m is not admissible under the scenario's "
                            f"t_r ({t_r:.6g} s > catch time {float(res.catch_time):.6g} s)", evaluations, res.iterations, details)
    waiting = window is not None and abs(s_c - window[0]) < 1e-6 and t_r < t_o - tol
    return _solution_at(
        scenario, s_c, Mode.WAITING if waiting else Mode.OPTIMAL, method=method, evaluations=evaluations,
        iterations=res.iterations, t0=t0, window=window, details=details,
        message=f"NLP ({res.formulation}, {res.solver}, {res.warm_start} start): {res.message}",
        q=res.q_f, catch_time=float(res.catch_time), robot_arrival=t_r, swivel=res.swivel,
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
    method: str = "improved",
    tol: float = 1e-4,
    *,
    formulation: str = "endpoint",
    solver: str = "ipopt",
    warm_start: str = "search",
    N: int = 40,
) -> Solution:
    """Earliest catch of the scenario's object.

    Args:
        scenario: the problem.
        method: "improved" (paper Algorithm 4.2), "bisection" (Algorithm 4.1), "casadi" (the
            NLP of :func:`intercept.optim.solve_rendezvous`) or "auto" (the improved search, and
            the NLP as a fallback when the search cannot stand behind its answer: it did not
            converge, IK failed inside the searched window, or no sign change was found).
        tol: tolerance on |t_o - t_r| at the catch, in [s] (searches).
        formulation, solver, warm_start, N: passed to the NLP ("casadi", and "auto"'s fallback).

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
    nlp = dict(formulation=formulation, solver=solver, warm_start=warm_start, N=N)
    if method in SEARCH_METHODS:
        return _plan_search(scenario, method, tol, t0)
    if method == "casadi":
        return _plan_nlp(scenario, tol, t0, **nlp)
    sol = _plan_search(scenario, "improved", tol, t0)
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
