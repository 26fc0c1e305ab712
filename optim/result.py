"""The one answer type of :func:`intercept.optim.solve_rendezvous`."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

__all__ = ["NLPStatus", "NLPResult", "BackendOutput"]


class NLPStatus(str, Enum):
    """Outcome of an NLP solve."""

    SOLVED = "solved"  # converged and the constraints hold at the answer
    INFEASIBLE = "infeasible"  # the solver reports (local) infeasibility: no admissible catch
    MAX_ITERATIONS = "max_iterations"  # iteration limit reached before convergence
    FAILED = "failed"  # anything else (line search, QP failure, constraints violated at exit)


@dataclass(frozen=True)
class BackendOutput:
    """What a back end hands back for one NLP (internal; see :class:`NLPResult`).

    Attributes:
        x: last iterate (numpy array), whether converged or not.
        objective: objective at ``x``.
        status: the classified outcome.
        return_status: the solver's own status string.
        iterations: solver iterations.
        solve_time_s: wall-clock time of the solver call [s] (building excluded).
        g: the constraint values at ``x`` (None when the solver did not return them).
    """

    x: np.ndarray
    objective: float
    status: NLPStatus
    return_status: str
    iterations: int
    solve_time_s: float
    g: np.ndarray | None = None  # constraint values at x, as the solver returned them (None: not known)


def _jsonable(v: Any) -> Any:
    if isinstance(v, Enum):
        return v.value
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) else None
    return v


@dataclass(frozen=True)
class NLPResult:
    """Earliest catch found by an NLP, or why none was found.

    A failed or infeasible solve is never dressed up as a catch: ``catch_time``, ``s`` and ``q_f``
    are None unless ``success``; the solver's last iterate stays inspectable in ``last_iterate``.

    Attributes:
        success: True if the solver converged and the constraints hold at the answer.
        status: :class:`NLPStatus`.
        return_status: the solver's own status string (e.g. ``"Solve_Succeeded"``).
        iterations: solver iterations (summed over both directions for swivel "any").
        catch_time: catch time T [s] on the scenario's clock, or None.
        s: catch belt coordinate [m], or None.
        q_f: joint configuration at the catch [rad], or None.
        swivel: base turning direction of the answer: "cw", "ccw" or "none" (base does not move);
            the direction the failed solve was constrained to otherwise ("any" if unconstrained).
        objective: objective value at the answer (= catch time T [s]), or None.
        solve_time_s: wall-clock time [s] of building and solving the NLP(s), warm start excluded.
        formulation: "endpoint" or "trajectory".
        solver: back-end name ("ipopt", "sqp-osqp", "fatrop").
        warm_start: "search" (initialised from the 1-D search's answer) or "cold" (from the branch IK
            on a coarse grid of window points, no search); "cold" also when a search warm start was asked for
            but the search found no catch to start from.
        constraint_violation: largest bound/constraint violation at the last iterate (inf norm,
            in the constraints' own units: [m], [rad], [rad/s], [s]).
        trajectory: for the trajectory formulation, ``{"t": (N+1,) [s], "q": (N+1, n) [rad],
            "qdot": (N+1, n) [rad/s], "qddot": (N, n) [rad/s^2]}`` (``qddot[k]`` is constant on
            ``[t[k], t[k+1]]``); None otherwise or without success.
        message: a sentence on the outcome.
        robot_arrival: when the robot reaches ``q_f`` [s]: the scenario's timing law from the start
            state (judged by the answer's own ``q_f``, never a second IK), or None.
        branch: IK branch of ``q_f`` ("front/up/noflip", ..., "numeric"), or None.
        pose_error: tool pose error of ``q_f`` against the grasp pose [m or rad, the larger], or None.
        last_iterate: the solver's last iterate ``{"T", "s", "q_f"}`` (also on failure).
        details: extras: per-direction outcomes for swivel "any", the N, warm-start source, ...
    """

    success: bool
    status: NLPStatus
    return_status: str
    iterations: int
    catch_time: float | None
    s: float | None
    q_f: np.ndarray | None
    swivel: str
    objective: float | None
    solve_time_s: float
    formulation: str
    solver: str
    warm_start: str
    constraint_violation: float
    trajectory: dict | None = None
    message: str = ""
    robot_arrival: float | None = None
    branch: str | None = None
    pose_error: float | None = None
    last_iterate: dict | None = field(default=None, compare=False)
    details: dict = field(default_factory=dict, compare=False)

    @property
    def found(self) -> bool:
        """Alias of ``success`` (the name :class:`intercept.Solution` uses)."""
        return self.success

    def to_dict(self) -> dict:
        """JSON-ready dict (arrays become lists, non-finite floats null)."""
        return {k: _jsonable(getattr(self, k)) for k in self.__dataclass_fields__}
