"""``solve_rendezvous``: choose the problem, its transcription and its back end, and run them."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from intercept.exceptions import InvalidInput, UnknownName

from .backends import get_backend
from .problem import RendezvousProblem
from .result import NLPResult, NLPStatus

__all__ = ["solve_rendezvous", "FORMULATIONS", "WARM_STARTS", "VIOLATION_TOL"]

FORMULATIONS = ("endpoint", "trajectory")
WARM_STARTS = ("search", "cold")
VIOLATION_TOL = 1e-6  # largest constraint violation accepted at a "solved" answer
COLD_GRID = 9  # IK points along the window for a cold start


def _directions(scenario: Any) -> list[str]:
    if scenario.swivel in ("cw", "ccw"):
        return [scenario.swivel]
    return ["cw", "ccw"] if scenario.robot.base_is_vertical else ["any"]


def _cold_guess(scenario: Any, problem: RendezvousProblem, direction: str) -> tuple[float, np.ndarray] | None:
    """(T, q_f) guess from the branch IK on a coarse grid of the window, without the search.

    Nine points across the window; where the robot goes from late to not late (t_r <= t_o)
    between two neighbours, the guess is the IK at the linear interpolation of the lateness
    between them (one regula falsi step); if the first point is already admissible, that point;
    if none is, the least late one. T is the object's arrival at the guess. None if no point is
    reachable on q0's branch.
    """
    swivel = None if direction == "any" else direction
    grid = np.linspace(problem.s_lo, problem.s_hi, COLD_GRID)
    times = scenario.robot_arrival_times(grid, swivel)  # one vectorised call over the grid
    best, prev = None, None
    for s, t_r in zip(grid.tolist(), times.tolist()):
        if not math.isfinite(t_r):
            prev = None
            continue
        late = t_r - problem.time_of_s(s)
        if late <= 0.0:
            if prev is not None:
                s_prev, late_prev = prev
                s_mid = s_prev + (s - s_prev) * late_prev / (late_prev - late)
                mid = scenario.robot_arrival(s_mid, swivel)
                if mid.reachable:
                    return problem.time_of_s(s_mid), np.array(mid.q, dtype=float)
            return problem.time_of_s(s), np.array(scenario.robot_arrival(s, swivel).q, dtype=float)
        prev = (s, late)
        if best is None or late < best[0]:
            best = (late, s)
    if best is None:
        return None
    return problem.time_of_s(best[1]), np.array(scenario.robot_arrival(best[1], swivel).q, dtype=float)


def _search_guess(scenario: Any, direction: str) -> tuple[float, np.ndarray] | None:
    from intercept.planner import plan

    variant = scenario if direction == "any" or direction == scenario.swivel else scenario.replace(swivel=direction)
    sol = plan(variant, method="improved")
    if not sol.found:
        return None
    return float(sol.catch_time), np.array(sol.q, dtype=float)


def _swivel_used(scenario: Any, q_f: np.ndarray) -> str:
    d = float(q_f[0] - scenario.q0[0])
    if abs(d) < 1e-9:
        return "none"
    return "ccw" if d * scenario.robot.base_axis_sign > 0 else "cw"


def _one_direction(scenario, direction, formulation, backend, warm_start, N, match_belt_velocity) -> dict:
    from .endpoint import build_endpoint
    from .trajectory import build_trajectory

    problem = RendezvousProblem.from_scenario(scenario, direction)
    t_ws = time.perf_counter()
    guess, used = None, "cold"
    if warm_start == "search":
        guess = _search_guess(scenario, direction)
        used = "search" if guess is not None else "cold"
    if guess is None:
        guess = _cold_guess(scenario, problem, direction)
    if guess is None:  # the belt is unreachable on q0's branch: start from q0 itself
        guess = (problem.T_bounds[0], problem.q0.copy())
    warm_time = time.perf_counter() - t_ws

    t0 = time.perf_counter()
    if formulation == "endpoint":
        nlp = build_endpoint(problem, guess[0], guess[1])
    else:
        nlp = build_trajectory(problem, guess[0], guess[1], N=N, match_belt_velocity=match_belt_velocity)
    out = backend.solve(nlp)
    violation = nlp.violation(out.x) if np.all(np.isfinite(out.x)) else math.inf
    decoded = nlp.decode(out.x)
    status = out.status
    note = ""
    if status is NLPStatus.SOLVED and not violation <= VIOLATION_TOL:
        status = NLPStatus.FAILED
        note = f"the solver reported {out.return_status} but constraints are violated by {violation:.3g} at its answer"
    return {
        "direction": direction,
        "status": status,
        "return_status": out.return_status,
        "iterations": out.iterations,
        "violation": violation,
        "T": decoded["T"],
        "s": problem.s_of_time(decoded["T"]),
        "q_f": decoded["q_f"],
        "trajectory": decoded["trajectory"],
        "objective": out.objective,
        "warm_start": used,
        "warm_start_time_s": warm_time,
        "solve_time_s": time.perf_counter() - t0,
        "note": note,
    }


def _freeze(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


def solve_rendezvous(
    scenario: Any,
    formulation: str = "endpoint",
    solver: str = "ipopt",
    warm_start: str = "search",
    N: int = 40,
    match_belt_velocity: bool = False,
) -> NLPResult:
    """Earliest admissible catch of the scenario's object, by a CasADi NLP.

    Args:
        scenario: an :class:`intercept.Scenario`. Its swivel rule "cw"/"ccw" constrains the base
            joint's direction; "any" solves both directions (for a vertical base) and keeps the
            earlier catch.
        formulation: "endpoint" (catch time and joint target, trapezoid reach bounds; exact for
            the trapezoid law, rest start only) or "trajectory" (multiple shooting, ``N``
            intervals, piecewise-constant accelerations; accepts a start velocity).
        solver: back-end name, see :func:`intercept.optim.available_solvers`.
        warm_start: "search" (start from ``plan(scenario, method="improved")``'s catch) or
            "cold" (start from the branch IK on a coarse grid of 9 window points, at the
            interpolated first late-to-admissible change; no search).
        N: number of intervals of the trajectory formulation (>= 2; ignored by "endpoint").
        match_belt_velocity: trajectory only: the tool ends moving with the belt instead of at rest.

    Returns:
        An :class:`NLPResult`, also when there is no catch (``success=False``, status INFEASIBLE)
        or the solver fails (status FAILED / MAX_ITERATIONS, last iterate in ``last_iterate``).

    Raises:
        InvalidInput: not a Scenario, bad ``N``, ``match_belt_velocity`` with "endpoint", or a
            start velocity with "endpoint".
        UnknownName: unknown formulation or warm start.
        SolverNotFound: unknown or unavailable solver.
    """
    from intercept.models.scenario import Scenario

    if not isinstance(scenario, Scenario):
        raise InvalidInput(f"solve_rendezvous() needs a Scenario, got {type(scenario).__name__}")
    if formulation not in FORMULATIONS:
        raise UnknownName("formulation", str(formulation), FORMULATIONS)
    if warm_start not in WARM_STARTS:
        raise UnknownName("warm start", str(warm_start), WARM_STARTS)
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 2:
        raise InvalidInput(f"N = {N!r} must be an integer >= 2 (number of trajectory intervals)")
    if not isinstance(match_belt_velocity, (bool, np.bool_)):
        raise InvalidInput(f"match_belt_velocity must be True or False, got {match_belt_velocity!r}")
    if match_belt_velocity and formulation != "trajectory":
        raise InvalidInput("match_belt_velocity=True needs formulation='trajectory' (the endpoint NLP has no velocities)")
    if formulation == "endpoint" and scenario.v0 is not None and np.any(scenario.v0 != 0):
        raise InvalidInput("the endpoint formulation starts at rest; the scenario has a start_velocity: use formulation='trajectory'")
    backend = get_backend(solver)
    N = int(N)

    problem = RendezvousProblem.from_scenario(scenario, "any")
    common = dict(formulation=formulation, solver=backend.name)
    if problem.window_empty:
        return NLPResult(
            success=False, status=NLPStatus.INFEASIBLE, return_status="window_empty", iterations=0,
            catch_time=None, s=None, q_f=None, swivel=scenario.swivel, objective=None, solve_time_s=0.0,
            warm_start="cold", constraint_violation=math.inf, trajectory=None,
            message=(f"the object (at s = {scenario.object_position(scenario.t_now):.4g} m at t_now) has already "
                     f"left the tracking window [{scenario.conveyor.s_min:.4g}, {scenario.conveyor.s_max:.4g}] m"),
            **common,
        )

    runs = [_one_direction(scenario, d, formulation, backend, warm_start, N, match_belt_velocity) for d in _directions(scenario)]
    solved = [r for r in runs if r["status"] is NLPStatus.SOLVED]
    per_direction = {
        r["direction"]: {k: r[k] for k in ("status", "return_status", "iterations", "T", "s", "violation", "warm_start", "solve_time_s")}
        for r in runs
    }
    details = {
        "N": N if formulation == "trajectory" else None,
        "directions": per_direction,
        "warm_start_time_s": sum(r["warm_start_time_s"] for r in runs),
        "timing_model": "trapezoid (acceleration-limited)" if formulation == "endpoint" else "piecewise-constant acceleration",
        "match_belt_velocity": bool(match_belt_velocity),
    }
    iterations = sum(r["iterations"] for r in runs)
    solve_time = sum(r["solve_time_s"] for r in runs)
    jerk_note = ""
    if scenario.timing == "ruckig" and scenario.robot.j_max is not None:
        jerk_note = " (jerk limits are not modelled by the NLP)"

    if solved:
        best = min(solved, key=lambda r: r["T"])
        others = [r for r in runs if r is not best and r["status"] is not NLPStatus.SOLVED and r["status"] is not NLPStatus.INFEASIBLE]
        msg = f"{backend.name} solved the {formulation} NLP: catch at s = {best['s']:.4f} m, T = {best['T']:.4f} s"
        if len(runs) > 1:
            msg += f" (best of swivel {', '.join(r['direction'] for r in runs)})"
        if others:
            msg += f"; swivel {others[0]['direction']} did not converge ({others[0]['return_status']}), so the answer may not be the earliest"
        traj = best["trajectory"]
        if traj is not None:
            traj = {k: _freeze(v) for k, v in traj.items()}
        return NLPResult(
            success=True, status=NLPStatus.SOLVED, return_status=best["return_status"], iterations=iterations,
            catch_time=best["T"], s=best["s"], q_f=_freeze(best["q_f"]),
            swivel=_swivel_used(scenario, best["q_f"]), objective=best["objective"], solve_time_s=solve_time,
            warm_start=best["warm_start"], constraint_violation=best["violation"], trajectory=traj,
            message=msg + jerk_note, last_iterate={"T": best["T"], "s": best["s"], "q_f": _freeze(best["q_f"])},
            details=details, **common,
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
        catch_time=None, s=None, q_f=None, swivel=last["direction"], objective=None, solve_time_s=solve_time,
        warm_start=last["warm_start"], constraint_violation=min(r["violation"] for r in runs), trajectory=None,
        message=msg + jerk_note,
        last_iterate={"T": last["T"], "s": last["s"], "q_f": _freeze(last["q_f"]), "trajectory": last["trajectory"]},
        details=details, **common,
    )
