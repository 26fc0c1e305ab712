"""Checking one planner answer against another (the search against the NLP, and back).

:func:`disagreement` says whether two answers to the same scenario agree and, if not, why: the
cause a reviewer needs to decide which one to believe. ``intercept compare`` prints it beside
every NLP row.
"""

from __future__ import annotations

from .solution import Solution

__all__ = ["disagreement", "AGREE_TOL"]

AGREE_TOL = 1e-3  # [s]: catch times closer than this agree


def disagreement(reference: Solution, other: Solution, tol: float = AGREE_TOL, name: str | None = None) -> str:
    """Why ``other`` disagrees with ``reference`` (usually the search), or ``""`` if they agree.

    Two answers agree when neither finds a catch, or both do with catch times within ``tol``
    [s]; an answer of the trajectory NLP also agrees when it is later than the reference by less
    than 1 % of the motion (its piecewise-constant accelerations cannot reproduce the trapezoid).
    ``name`` labels ``other`` in the sentence (default: its method).
    """
    who = other.method if name is None else name
    if not reference.found and not other.found:
        return ""
    if reference.found and not other.found:
        return f"{who} found no catch ({other.message}); the reference catches at T = {reference.catch_time:.6g} s"
    if not reference.found:
        return (f"{who} catches at T = {other.catch_time:.6g} s, s = {other.s:.6g} m, where the reference found "
                f"none ({reference.message})")
    d = other.catch_time - reference.catch_time
    if abs(d) <= tol:
        return ""
    if d > 0 and other.details.get("formulation") == "trajectory":
        span = other.catch_time - float(other.details.get("t_now", 0.0))
        if d <= 0.01 * span:
            return ""
    if d < 0:
        return (f"{who} catches {-d:.3g} s earlier (T = {other.catch_time:.6g} s at s = {other.s:.6g} m, branch "
                f"{other.branch}): the reference missed it, or the two model different motions (a 7-joint arm's "
                "redundancy, a timing law the NLP does not model)")
    return (f"{who} catches {d:.3g} s later (T = {other.catch_time:.6g} s at s = {other.s:.6g} m, branch "
            f"{other.branch}): a later local optimum of the NLP, or a catch the reference has and the NLP's starts missed")
