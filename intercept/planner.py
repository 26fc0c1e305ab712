"""``plan()``: the earliest catch of a scenario, and ``assess()``: the mode at a chosen point."""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Literal

from intercept.exceptions import InvalidInput, UnknownName
from intercept.models.scenario import Scenario
from intercept.search import earliest_on_pieces

from .answers import _no_solution, _solution_at
from .meeting import MATCHED_AIM, MATCHED_EARLY, _catch_rule, _met
from .pieces import _search_pieces
from .solution import Mode, PointAssessment, PointMode, Solution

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
    # Newton's steps aim a little early: an early answer needs no meeting step (_met, _catch_rule);
    # a velocity-matched catch early by more than MATCHED_EARLY takes one more step
    if scenario.catch == "velocity-matched":
        aim, early = min(MATCHED_AIM, 0.01 * tol), min(MATCHED_EARLY, tol)
    else:
        aim, early = 0.01 * tol, None
    found = earliest_on_pieces(pieces, c1, c2, tol=tol, method=method, aim=aim, early=early)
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
