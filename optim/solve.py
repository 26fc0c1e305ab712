"""``solve_rendezvous``: choose the problem, its transcription and its back end, and run them.

A solve is a handful of *starts*, each on one curve of t_r (an IK branch and a base turning
direction, the curves the search takes the minimum of): the NLP of that start is constrained to
the scenario's turning rule and solved from the curve's point; where its answer lies on a branch
the scenario's rule excludes, it is solved again with the shoulder/elbow/wrist flags constrained
to the start's branch. The earliest valid answer over the starts is the answer.

* ``warm_start="search"``: one start, at the search's catch on its curve (the earliest
  admissible point of t_r is the earliest admissible point of the curve it lies on, so no other
  curve can catch earlier);
* ``warm_start="cold"`` (and a search that found nothing): the curves are tabulated on a grid
  of :data:`COLD_GRID` points over the window (one vectorised IK call); each curve's first
  admissible grid point and the regula falsi point between it and its late neighbour are
  starts (or, where a curve is never admissible on the grid, its least late point), and the
  :data:`COLD_STARTS` starts that catch earliest on the grid are solved. An admissible stretch
  narrower than the grid spacing (~0.5 % of the window) can be missed by a cold start.

Every answer is judged by its own joint target ``q_f``, never by a second IK: the tool pose of
``q_f`` (Pinocchio FK) against the grasp pose at the catch point, the joint limits, and the robot's
arrival under the scenario's timing law from ``q0`` to ``q_f``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Literal

import numpy as np

from intercept.exceptions import InvalidInput, UnknownName

from .backends import get_backend
from .cache import built_nlp
from .problem import RendezvousProblem
from .result import NLPResult, NLPStatus

__all__ = ["solve_rendezvous", "FORMULATIONS", "WARM_STARTS", "VIOLATION_TOL", "MAX_N", "COLD_STARTS"]

Formulation = Literal["endpoint", "trajectory"]
SolverName = Literal["ipopt", "sqp-osqp", "fatrop"]
WarmStart = Literal["search", "cold"]
FORMULATIONS = ("endpoint", "trajectory")
WARM_STARTS = ("search", "cold")
VIOLATION_TOL = 1e-6  # largest constraint violation accepted at a "solved" answer
POSE_TOL = 1e-6  # [m] / [rad]: largest tool pose error of an accepted answer (judged by FK)
LIMIT_TOL = VIOLATION_TOL  # [rad]: a target this close outside a limit (interior-point bound relaxation) is put on it, then judged by FK
MAX_N = 400  # trajectory intervals (N = 400 solves in ~2-5 s; beyond, use a finer search instead)
COLD_GRID = 201  # window points of a cold start's table (one vectorised IK call, ~1 ms)
COLD_STARTS = 6  # curves solved from a cold start


def _direction_of(scenario: Any, q_f: np.ndarray) -> str:
    d = float(q_f[0] - scenario.q0[0])
    if abs(d) < 1e-9:
        return "none"
    return "ccw" if d * scenario.robot.base_axis_sign > 0 else "cw"


def _label_of(scenario: Any, s: float, q: np.ndarray) -> int | None:
    """Branch label of configuration ``q`` at the grasp pose of ``s`` (None: numeric IK)."""
    ik = scenario.robot.analytic_ik
    if ik is None:
        return None
    pose = scenario.conveyor.grasp_pose(float(s)).homogeneous
    return int(ik.labels(np.asarray(q, dtype=float).reshape(1, -1), pose)[0])


def _bounds_direction(scenario: Any, direction: str) -> str:
    """The turning rule a start on a curve of ``direction`` is solved under: the scenario's own
    rule (under "any" the NLP may end on either side, as the search's minimum over both
    directions may; the start point alone picks the basin)."""
    return scenario.swivel


def _search_start(scenario: Any) -> tuple[list[dict], int]:
    """The search's catch as a start (or none), and the t_r evaluations it cost."""
    from intercept.planner import plan

    sol = plan(scenario)  # the default search
    if not sol.found:
        return [], sol.evaluations
    q = np.array(sol.q, dtype=float)
    direction = _direction_of(scenario, q)
    key = sol.details.get("curve_key")  # (branch label, direction) of the curve it lies on: free
    label = (None if key[0] < 0 else int(key[0])) if key is not None else _label_of(scenario, sol.s, q)
    return [{"direction": _bounds_direction(scenario, direction), "label": label,
             "curve": None if key is None else (int(key[0]), key[1]), "s": float(sol.s),
             "guess": (float(sol.catch_time), q), "source": "search"}], sol.evaluations


def _cold_starts(scenario: Any, problem: RendezvousProblem) -> tuple[list[dict], int]:
    """Starts from a coarse table of every curve over the window, without the search, and the
    t_r evaluations they cost (grid points + regula falsi points)."""
    from intercept.models.arrival_table import DIRECTIONS

    am = scenario.arrival_model
    grid = np.linspace(problem.s_lo, problem.s_hi, COLD_GRID)
    Q, L, own = am.backend.solve_flat(grid)
    evaluations = COLD_GRID
    per_curve: dict = {}
    if len(Q):
        targets, labels, codes, durations, rows = am.candidates(Q, L)
        for tgt, lab, code, dur, row in zip(targets, labels.tolist(), codes.tolist(), durations.tolist(), rows.tolist()):
            if not math.isfinite(dur):  # velocity-matched: the belt's velocity is beyond the joints' limits there
                continue
            i = int(own[row])
            key = (int(lab), DIRECTIONS[int(code)])
            best = per_curve.setdefault(key, {})
            if i not in best or dur < best[i][0]:
                best[i] = (dur, tgt)
    ranked = []
    for key, points in per_curve.items():
        label = None if key[0] < 0 else key[0]
        picks, prev, least = [], None, None
        for i in sorted(points):
            s = float(grid[i])
            late = problem.t_now + points[i][0] - problem.time_of_s(s)
            if least is None or late < least[0]:
                least = (late, i)
            if late <= 0.0:
                # the first admissible grid point (a feasible start, from which the NLP slides
                # back to the curve's earliest catch) ...
                picks.append((0, s, problem.time_of_s(s), np.array(points[i][1], dtype=float)))
                if prev is not None and prev[0] == i - 1:
                    # ... and the regula falsi point between it and the late neighbour before it
                    s_prev, late_prev = float(grid[prev[0]]), prev[1]
                    s_mid = s_prev + (s - s_prev) * late_prev / (late_prev - late)
                    evaluations += 1
                    arr = am.arrival_on(s_mid, key)
                    if arr.reachable:
                        picks.append((0, s_mid, problem.time_of_s(s_mid), np.array(arr.q, dtype=float)))
                break
            prev = (i, late)
        if not picks:
            late, i = least
            picks.append((1, late, problem.time_of_s(float(grid[i])), np.array(points[i][1], dtype=float)))
        for rank, where, T, q in picks:
            ranked.append((rank, where, {"direction": _bounds_direction(scenario, key[1]), "label": label,
                                         "curve": key, "s": problem.s_of_time(T), "guess": (T, q), "source": "cold"}))
    ranked.sort(key=lambda r: (r[0], r[1]))
    starts = [r[2] for r in ranked[:COLD_STARTS]]
    if not starts:  # the belt is unreachable on every allowed curve: start from q0 itself
        starts = [{"direction": scenario.swivel, "label": None, "guess": (problem.T_bounds[0], problem.q0.copy()),
                   "source": "cold"}]
    return starts, evaluations


def _motion_range(traj: dict) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's lowest and highest position along the trajectory NLP's own motion
    (piecewise-constant accelerations: per interval a parabola, its ends and its vertex)."""
    t, q, qd, a = (np.asarray(traj[k], dtype=float) for k in ("t", "q", "qdot", "qddot"))
    lo, hi = q.min(axis=0), q.max(axis=0)
    h = np.diff(t)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(a != 0.0, -qd[:-1] / a, -1.0)
    inside = (tau > 0.0) & (tau < h)
    vertex = q[:-1] + qd[:-1] * tau + 0.5 * a * tau * tau
    lo = np.minimum(lo, np.where(inside, vertex, np.inf).min(axis=0))
    hi = np.maximum(hi, np.where(inside, vertex, -np.inf).max(axis=0))
    return lo, hi


def _ruckig_fits(scenario: Any, problem: RendezvousProblem, T: float, q: np.ndarray) -> bool:
    """Does the executed approach of a velocity-matched catch (Ruckig's, stretched or started
    late: :func:`~intercept.models.trajectory.matched_approach`) reach ``(q, J^+ v)`` at ``T``?"""
    from intercept.models.trajectory import matched_approach

    return matched_approach(scenario, q, T - problem.t_now)[0] is not None


def judge(scenario: Any, problem: RendezvousProblem, T: float, q_f: np.ndarray, *, moving_end: bool = False,
          own_motion: bool = False, trajectory: dict | None = None) -> dict:
    """An NLP answer ``(T, q_f)`` judged by its own joint target.

    Returns:
        ``{"ok", "why", "q_f" (put on a limit it is within LIMIT_TOL of), "pose_error",
        "robot_arrival", "branch", "swivel"}``: ``robot_arrival`` [s] is the scenario's timing
        law from ``(q0, v0)`` at ``t_now`` to ``q_f`` (for ``moving_end``, a target with a
        velocity, the NLP's own catch time ``T``). With ``own_motion`` (the trajectory
        formulation, whose answer is a motion reaching ``q_f`` at ``T``) the arrival is ``T``
        (the timing law's time in ``timing_law_arrival``); otherwise an arrival after ``T``
        rejects the answer.
    """
    from intercept.models.analytic_ik import branch_name

    robot = scenario.robot
    q = np.array(q_f, dtype=float)
    out = {"ok": False, "why": "", "q_f": q, "pose_error": math.inf, "robot_arrival": None, "branch": None,
           "swivel": _direction_of(scenario, q)}
    if not (np.all(np.isfinite(q)) and math.isfinite(T)):
        out["why"] = "the answer is not finite"
        return out
    lo, hi = robot.q_lower, robot.q_upper
    bad = np.nonzero((q < lo - LIMIT_TOL) | (q > hi + LIMIT_TOL))[0]
    if bad.size:
        j = int(bad[0])
        out["why"] = f"joint {robot.joint_names[j]!r} at {q[j]:.9g} is outside its limits [{lo[j]:.6g}, {hi[j]:.6g}]"
        return out
    q = np.clip(q, lo, hi)
    out["q_f"] = q
    s = problem.s_of_time(T)
    M = robot.fk(q)
    target = scenario.conveyor.grasp_pose(float(s))
    d = M.translation - target.translation
    dp = math.sqrt(float(d.dot(d)))  # np.linalg.norm's own formula for a vector, without its dispatch
    c = (np.trace(target.rotation.T @ M.rotation) - 1.0) / 2.0
    dr = float(math.acos(min(1.0, max(-1.0, c))))
    out["pose_error"] = max(dp, dr)
    if out["pose_error"] > POSE_TOL:
        out["why"] = f"the tool pose of q_f is {dp:.3g} m / {dr:.3g} rad off the grasp pose at s = {s:.6g} m"
        return out
    ik = robot.analytic_ik
    label = None if ik is None else int(ik.labels(q.reshape(1, -1), target.homogeneous)[0])
    out["branch"] = branch_name(label)
    if scenario.branch == "start" and label is not None:
        allowed = scenario.arrival_model.start_labels
        # on the edge of a branch (a flag within 1e-6 of its scale of 0) both sides count, as
        # for the start configuration itself: the search's pieces end exactly there
        if allowed is not None and label not in allowed and not (ik.labels_within(q, target.homogeneous) & allowed):
            out["why"] = f"q_f is on branch {branch_name(label)}, not the start configuration's (branch rule 'start')"
            out["branch_excluded"] = True
            return out
    if moving_end and trajectory is not None and not _ruckig_fits(scenario, problem, T, q):
        # arriving moving, this motion is the approach itself where Ruckig's does not fit (its
        # fastest one leaves the limits): it must keep them between its samples too, and end
        # with the joint velocity the hold starts with (J^+ v: on a redundant arm the NLP may
        # end on another one with the same tool velocity)
        m_lo, m_hi = _motion_range(trajectory)
        bad = np.nonzero((m_lo < lo - LIMIT_TOL) | (m_hi > hi + LIMIT_TOL))[0]
        from intercept.models.hold import target_velocity

        qd_hold = target_velocity(robot, scenario.conveyor, q)
        qd_end = np.asarray(trajectory["qdot"], dtype=float)[-1]
        if not bad.size and (qd_hold is None or np.max(np.abs(qd_end - qd_hold)) > 1e-6 * max(1.0, float(np.max(robot.v_max)))):
            out["why"] = ("its own motion ends with another joint velocity than J^+ v_belt, the one the hold and the "
                          "executed trajectory start with (a redundant arm), and Ruckig's approach to its target does not fit")
            return out
        if bad.size:
            j = int(bad[0])
            out["why"] = (f"its own motion takes joint {robot.joint_names[j]!r} to [{m_lo[j]:.9g}, {m_hi[j]:.9g}] between "
                          f"its samples, outside the limits [{lo[j]:.6g}, {hi[j]:.6g}]")
            out["motion_excess"] = (np.maximum(lo - m_lo, 0.0), np.maximum(m_hi - hi, 0.0))
            return out
    hold = float(getattr(scenario, "grasp_hold", 0.0))
    if hold > 0.0:
        from intercept.models.hold import hold_violation

        why = hold_violation(robot, scenario.conveyor, q, s, hold, j_max=robot.j_max if scenario.timing == "ruckig" else None)
        if why:
            out["why"] = f"the tool cannot follow the belt for the grasp_hold of {hold:g} s: {why}"
            return out
    if moving_end or own_motion:
        # the NLP's own motion reaches q_f exactly at T: that is when the robot arrives (the
        # timing law's own time is reported beside it; with a target velocity it has none)
        out["robot_arrival"] = float(T)
        if not moving_end:
            law = scenario.arrival_model.timing
            out["timing_law_arrival"] = problem.t_now + float(law.duration(problem.q0, q, scenario.v0))
    else:
        law = scenario.arrival_model.timing
        out["robot_arrival"] = problem.t_now + float(law.duration(problem.q0, q, scenario.v0))
        if out["robot_arrival"] > T + VIOLATION_TOL:
            out["why"] = (f"the timing law needs until {out['robot_arrival']:.9g} s to reach q_f, after the NLP's "
                          f"catch time {T:.9g} s")
            return out
    out["ok"] = True
    return out


def _solve_start(scenario, problem, built, backend, start, moving_end) -> dict:
    """One start: first with the branch flags free (the smaller problem, which the solvers
    handle best); only if that answer lies on a branch the scenario's rule excludes, again with
    the flags constrained to the start's branch."""
    run = _solve_once(scenario, problem, built, backend, start, moving_end, None)
    verdict = run["verdict"]
    tightened = problem
    for _ in range(8):  # a motion over a limit between its samples: the node bounds pulled in by a little more
        excess = None if verdict is None else verdict.get("motion_excess")
        if excess is None:
            break
        tightened = dataclasses.replace(tightened, q_lower=tightened.q_lower + 1.5 * excess[0] + 1e-7 * (excess[0] > 0),
                                        q_upper=tightened.q_upper - 1.5 * excess[1] - 1e-7 * (excess[1] > 0))
        again = _solve_once(scenario, tightened, built, backend, start, moving_end, None, judge_problem=problem)
        again["iterations"] += run["iterations"]
        again["solve_time_s"] += run["solve_time_s"]
        again["note"] = (again["note"] + "; " if again["note"] else "") + "re-solved with the joint bounds pulled in off a limit its motion crossed between samples"
        run, verdict = again, again["verdict"]
    if verdict is not None and verdict.get("branch_excluded") and start["label"] is not None and built.nlp.flag_rows is not None:
        again = _solve_once(scenario, problem, built, backend, start, moving_end, start["label"])
        again["iterations"] += run["iterations"]
        again["solve_time_s"] += run["solve_time_s"]
        again["note"] = (again["note"] + "; " if again["note"] else "") + "re-solved with the branch flags constrained"
        return again
    return run


def _hold_problem(scenario, problem: RendezvousProblem, start: dict) -> RendezvousProblem | None:
    """Under a grasp_hold, the problem with the catch point bounded to the interval of the
    start's curve where a catch leaves room for the hold (the one holding the start's point, or
    the nearest); None if that curve has none. Without a hold, ``problem`` itself."""
    if not getattr(scenario, "grasp_hold", 0.0) > 0.0 or start.get("curve") is None:
        return problem
    from intercept.planner import hold_windows

    spans = hold_windows(scenario).get(tuple(start["curve"]))  # cheap: the paths are kept in the table
    if not spans:
        return None
    s0 = start.get("s", spans[0][0])
    u, w = min(spans, key=lambda iv: 0.0 if iv[0] <= s0 <= iv[1] else min(abs(s0 - iv[0]), abs(s0 - iv[1])))
    # 1e-7 m inside: a solver may take its bounds up to its own tolerance, and next to a
    # singularity the hold's accelerations change fast along the belt
    margin = min(1e-7, 0.25 * (w - u))
    return dataclasses.replace(problem, s_lo=max(problem.s_lo, u + margin), s_hi=min(problem.s_hi, w - margin))


def _solve_once(scenario, problem, built, backend, start, moving_end, label, judge_problem=None) -> dict:
    judge_problem = problem if judge_problem is None else judge_problem
    held = _hold_problem(scenario, problem, start)
    if held is None:
        return {
            "direction": start["direction"], "label": start["label"], "warm_start": start["source"],
            "status": NLPStatus.INFEASIBLE, "return_status": "no_hold_window", "iterations": 0, "violation": math.inf,
            "T": math.nan, "s": math.nan, "q_f": np.array(start["guess"][1], dtype=float), "trajectory": None,
            "objective": None, "solve_time_s": 0.0, "verdict": None,
            "note": "no catch on this start's curve leaves room for the grasp_hold",
        }
    problem = held
    nlp = built.nlp
    inst = nlp.instance(problem, start["direction"], label, start["guess"])
    out = backend.solve(built, inst)
    violation = nlp.violation(inst, out.x, out.g) if np.all(np.isfinite(out.x)) else math.inf
    decoded = nlp.decode(out.x, problem.t_now)
    status, note, verdict = out.status, "", None
    if status is NLPStatus.SOLVED:
        if not violation <= VIOLATION_TOL:
            status = NLPStatus.FAILED
            note = f"the solver reported {out.return_status} but constraints are violated by {violation:.3g} at its answer"
        else:
            verdict = judge(scenario, judge_problem, decoded["T"], decoded["q_f"], moving_end=moving_end,
                            own_motion=nlp.formulation == "trajectory", trajectory=decoded["trajectory"])
            if not verdict["ok"]:
                status = NLPStatus.FAILED
                note = f"the solver reported {out.return_status} but its answer is not a catch: {verdict['why']}"
    return {
        "direction": start["direction"], "label": start["label"], "warm_start": start["source"],
        "status": status, "return_status": out.return_status, "iterations": out.iterations, "violation": violation,
        "T": decoded["T"], "s": problem.s_of_time(decoded["T"]),
        "q_f": verdict["q_f"] if verdict is not None and verdict["ok"] else decoded["q_f"],
        "trajectory": decoded["trajectory"], "objective": out.objective, "solve_time_s": out.solve_time_s,
        "note": note, "verdict": verdict,
    }


def _freeze(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def solve_rendezvous(
    scenario: Any,
    formulation: "Formulation" = "endpoint",
    solver: "SolverName" = "ipopt",
    warm_start: "WarmStart" = "search",
    N: int = 40,
    match_belt_velocity: bool = False,
) -> NLPResult:
    """Earliest admissible catch of the scenario's object, by a CasADi NLP.

    Args:
        scenario: an :class:`intercept.Scenario`. Its swivel rule "cw"/"ccw" constrains the base
            joint's direction, its branch rule the IK branches ("start": the start
            configuration's flags; analytic-IK arms only).
        formulation: "endpoint" (catch time and joint target, trapezoid reach bounds; exact for
            the trapezoid law, rest start only) or "trajectory" (multiple shooting, ``N``
            intervals, piecewise-constant accelerations; accepts a start velocity).
        solver: back-end name, see :func:`intercept.optim.available_solvers`.
        warm_start: "search" (start from ``plan(scenario)``'s catch (the default search), on its
            curve) or "cold" (starts on the :data:`COLD_STARTS` best curves of a coarse table of
            the window; no search). A search that finds nothing falls back to the cold starts.
        N: number of intervals of the trajectory formulation (2..:data:`MAX_N`; ignored by "endpoint").
        match_belt_velocity: trajectory only: the tool ends moving with the belt instead of at rest
            (always so under the scenario's catch="velocity-matched" rule, whose grasp_hold also
            shortens the window and is checked on the answer).

    Returns:
        An :class:`NLPResult`, also when there is no catch (``success=False``, status INFEASIBLE)
        or the solver fails (status FAILED / MAX_ITERATIONS, last iterate in ``last_iterate``).
        The NLP is built once per robot geometry, formulation, back end and ``N`` and reused
        (``details["built"]`` says whether this call built it, ``details["build_time_s"]``).

    Raises:
        InvalidInput: not a Scenario, bad ``N``, ``match_belt_velocity`` with "endpoint", or a
            start velocity with "endpoint".
        UnknownName: unknown formulation or warm start.
        SolverNotFound: unknown or unavailable solver.
        KeyboardInterrupt: Ctrl-C during a solve (never an answer from an interrupted solver).
    """
    from intercept.models.scenario import Scenario

    if not isinstance(scenario, Scenario):
        raise InvalidInput(f"solve_rendezvous() needs a Scenario, got {type(scenario).__name__}")
    if formulation not in FORMULATIONS:
        raise UnknownName("formulation", str(formulation), FORMULATIONS)
    if warm_start not in WARM_STARTS:
        raise UnknownName("warm start", str(warm_start), WARM_STARTS)
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or not 2 <= N <= MAX_N:
        raise InvalidInput(f"N = {N!r} must be an integer from 2 to {MAX_N} (number of trajectory intervals)")
    if not isinstance(match_belt_velocity, (bool, np.bool_)):
        raise InvalidInput(f"match_belt_velocity must be True or False, got {match_belt_velocity!r}")
    if getattr(scenario, "catch", "at-rest") == "velocity-matched":
        if formulation != "trajectory":
            raise InvalidInput("the scenario's catch rule is 'velocity-matched': only formulation='trajectory' has the "
                               "joint velocities it needs (the endpoint NLP arrives at rest)")
        match_belt_velocity = True
    if match_belt_velocity and formulation != "trajectory":
        raise InvalidInput("match_belt_velocity=True needs formulation='trajectory' (the endpoint NLP has no velocities)")
    if formulation == "endpoint" and scenario.v0 is not None and np.any(scenario.v0 != 0):
        raise InvalidInput("the endpoint formulation starts at rest; the scenario has a start_velocity: use formulation='trajectory'")
    backend = get_backend(solver)
    N = int(N)

    problem = RendezvousProblem.from_scenario(scenario, scenario.swivel)
    common = dict(formulation=formulation, solver=backend.name)
    if problem.window_empty:
        return NLPResult(
            success=False, status=NLPStatus.INFEASIBLE, return_status="window_empty", iterations=0,
            catch_time=None, s=None, q_f=None, swivel=scenario.swivel, objective=None, solve_time_s=0.0,
            warm_start="cold", constraint_violation=math.inf, trajectory=None,
            message=((f"the object (at s = {scenario.object_position(scenario.t_now):.4g} m at t_now) has already "
                      f"left the tracking window [{scenario.conveyor.s_min:.4g}, {scenario.conveyor.s_max:.4g}] m")
                     if scenario.object_position(scenario.t_now) >= scenario.conveyor.s_max
                     or not getattr(scenario, "grasp_hold", 0.0) else
                     (f"no catch leaves room for the grasp_hold of {scenario.grasp_hold:g} s: the hold's belt travel "
                      f"({scenario.conveyor.speed * scenario.grasp_hold:.4g} m) does not fit between the object "
                      f"(s = {scenario.object_position(scenario.t_now):.4g} m at t_now) and the window's end "
                      f"{scenario.conveyor.s_max:.4g} m")),
            **common,
        )

    t_ws = time.perf_counter()
    starts, evaluations = _search_start(scenario) if warm_start == "search" else ([], 0)
    if not starts:
        cold, ev = _cold_starts(scenario, problem)
        starts, evaluations = cold, evaluations + ev
    warm_time = time.perf_counter() - t_ws

    t0 = time.perf_counter()
    built, fresh = built_nlp(scenario.robot, formulation, backend, N, match_belt_velocity)
    runs = [_solve_start(scenario, problem, built, backend, st, match_belt_velocity) for st in starts]
    solve_time = time.perf_counter() - t0
    solved = [r for r in runs if r["status"] is NLPStatus.SOLVED]
    from intercept.models.analytic_ik import branch_name

    details = {
        "N": N if formulation == "trajectory" else None,
        "starts": [
            {"direction": r["direction"], "branch": None if r["label"] is None else branch_name(r["label"]),
             "warm_start": r["warm_start"], **{k: r[k] for k in ("status", "return_status", "iterations", "T", "s", "violation", "solve_time_s", "note")}}
            for r in runs
        ],
        "evaluations": evaluations,
        "warm_start_time_s": warm_time,
        "built": fresh,
        "build_time_s": built.build_time_s if fresh else 0.0,
        "timing_model": "trapezoid (acceleration-limited)" if formulation == "endpoint" else "piecewise-constant acceleration",
        "match_belt_velocity": bool(match_belt_velocity),
    }
    iterations = sum(r["iterations"] for r in runs)
    jerk_note = ""
    if scenario.timing == "ruckig" and scenario.robot.j_max is not None:
        jerk_note = " (jerk limits are not modelled by the NLP)"

    if solved:
        best = min(solved, key=lambda r: r["T"])
        others = [r for r in runs if r is not best and r["status"] is not NLPStatus.SOLVED and r["status"] is not NLPStatus.INFEASIBLE]
        msg = f"{backend.name} solved the {formulation} NLP: catch at s = {best['s']:.4f} m, T = {best['T']:.4f} s"
        if len(runs) > 1:
            msg += f" (best of {len(runs)} starts)"
        if others:
            msg += f"; {len(others)} other start(s) did not converge ({others[0]['return_status']}), so the answer may not be the earliest"
        traj = best["trajectory"]
        if traj is not None:
            traj = {k: _freeze(v) for k, v in traj.items()}
        verdict = best["verdict"]
        return NLPResult(
            success=True, status=NLPStatus.SOLVED, return_status=best["return_status"], iterations=iterations,
            catch_time=best["T"], s=best["s"], q_f=_freeze(best["q_f"]),
            swivel=verdict["swivel"], objective=best["objective"], solve_time_s=solve_time,
            warm_start=best["warm_start"], constraint_violation=best["violation"], trajectory=traj,
            message=msg + jerk_note, last_iterate={"T": best["T"], "s": best["s"], "q_f": _freeze(best["q_f"])},
            details={**details, "timing_law_arrival": verdict.get("timing_law_arrival", verdict["robot_arrival"])},
            robot_arrival=verdict["robot_arrival"], branch=verdict["branch"],
            pose_error=verdict["pose_error"], **common,
        )

    if all(r["status"] is NLPStatus.INFEASIBLE for r in runs):
        status = NLPStatus.INFEASIBLE
        msg = f"{backend.name} reports the {formulation} NLP infeasible: no admissible catch in the window"
    else:
        bad = next(r for r in runs if r["status"] is not NLPStatus.INFEASIBLE)
        status = bad["status"]
        msg = (f"{backend.name} did not solve the {formulation} NLP ({bad['return_status']}"
               f"{'; ' + bad['note'] if bad['note'] else ''}); no catch is claimed")
    last = runs[0]
    return NLPResult(
        success=False, status=status, return_status=";".join(r["return_status"] for r in runs), iterations=iterations,
        catch_time=None, s=None, q_f=None, swivel=scenario.swivel, objective=None, solve_time_s=solve_time,
        warm_start=last["warm_start"], constraint_violation=min(r["violation"] for r in runs), trajectory=None,
        message=msg + jerk_note,
        last_iterate={"T": last["T"], "s": last["s"], "q_f": _freeze(last["q_f"]), "trajectory": last["trajectory"]},
        details=details, **common,
    )
