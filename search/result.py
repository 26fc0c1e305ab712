"""Result types of the intersection searches: one frozen dataclass per question, always returned.

Expected outcomes (converged, no sign change, waiting, no admissible point) are values of
:class:`SearchStatus` / ``CrossingResult.kind``; misuse raises
:class:`intercept.exceptions.InvalidInput` instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum
from typing import Literal, Optional, Tuple

__all__ = ["SearchStatus", "SearchResult", "CrossingResult", "CrossingKind", "Iterates"]

#: ``(x, t_r(x))`` pairs in evaluation order, x in [m], t_r in [s].
Iterates = Tuple[Tuple[float, float], ...]

#: What :func:`first_crossing` found.
CrossingKind = Literal["waiting", "crossing", "none"]


class SearchStatus(str, Enum):
    """How a bracket search ended."""

    #: ``|g(root)| < tol``: the root is within the time tolerance of the intersection.
    CONVERGED = "converged"
    #: No half of the bracket shows a sign change of g, so there is no unique intersection
    #: in it (Algorithm 4.1 step 6, Algorithm 4.2 step 8).
    NO_SIGN_CHANGE = "no_sign_change"
    #: ``max_iter`` iterations were made without reaching ``|g| < tol``.
    MAX_ITERATIONS = "max_iterations"
    #: The bracket became narrower than ``xtol`` (or than floating-point resolution) without
    #: ``|g| < tol``: g jumps across zero there, e.g. at the edge of the reachable region.
    BRACKET_COLLAPSED = "bracket_collapsed"


@dataclass(frozen=True)
class SearchResult:
    """Outcome of :func:`bisection` or :func:`improved_bisection` on one bracket.

    Attributes:
        root: the intersection estimate x* in [m]. For ``CONVERGED`` it satisfies
            ``|g(root)| < tol`` (so the robot may be late by less than ``tol``). For
            ``MAX_ITERATIONS`` and ``BRACKET_COLLAPSED`` it is the admissible end of the final
            bracket (``g >= 0``: the robot arrives first and waits), a safe but not
            tolerance-accurate catch point. ``None`` for ``NO_SIGN_CHANGE``.
        residual: ``g(root) = t_o(root) - t_r(root)`` in [s], or ``None`` with ``root``.
        evaluations: calls of ``t_r`` made by this call (values passed in as ``t_r_lo`` /
            ``t_r_hi`` or already cached are not counted).
        iterations: iterations of the main loop (one midpoint each); 0 when an end of the
            initial bracket already satisfied the tolerance.
        status: how the search ended.
        iterates: the ``(x, t_r(x))`` pairs evaluated by this call, in evaluation order;
            ``len(iterates) == evaluations``.
        bracket: the final bracket ``(x_i, x_f)`` in [m].
        method: ``"bisection"``, ``"improved"`` or ``"newton"``.
        derivatives: calls of the derivative dt_r/dx (``"newton"`` only), apart from
            ``evaluations``.
    """

    root: Optional[float]
    residual: Optional[float]
    evaluations: int
    iterations: int
    status: SearchStatus
    iterates: Iterates
    bracket: Tuple[float, float]
    method: str
    derivatives: int = 0

    @property
    def converged(self) -> bool:
        """True when ``|g(root)| < tol`` was reached."""
        return self.status is SearchStatus.CONVERGED


@dataclass(frozen=True)
class CrossingResult:
    """Outcome of :func:`first_crossing`: the earliest admissible catch point in ``[lo, hi]``.

    Attributes:
        kind: ``"waiting"`` when ``g(lo) >= 0`` (the robot is already early at the window's
            start, root = lo); ``"crossing"`` when a bracket with a sign change was found and
            searched; ``"none"`` when no probe was admissible (``t_r > t_o`` everywhere under
            the model).
        root: the catch position in [m], or ``None`` for ``"none"``. For a crossing whose
            search did not converge, the admissible end of the final bracket (see ``found``).
        t_r_root: robot arrival time ``t_r(root)`` in [s], or ``None``.
        residual: ``g(root) = t_o(root) - t_r(root)`` in [s] (>= 0 means the robot waits),
            or ``None``.
        status: status of the search phase; ``CONVERGED`` for ``"waiting"``,
            ``NO_SIGN_CHANGE`` for ``"none"``.
        split: the estimated minimiser m of ``t_r`` in [m] (the best golden-section probe; a
            coarse estimate when the golden search stopped early), ``None`` for ``"waiting"``.
        bracket: the bracket ``(q, p)`` in [m] handed to the search, or ``None``.
        bracket_evaluations: calls of ``t_r`` made before the search phase (``g(lo)``
            included).
        search: the :class:`SearchResult` of the search phase, or ``None``.
        evaluations: all calls of ``t_r``; ``len(iterates) == evaluations``.
        iterates: all ``(x, t_r(x))`` pairs in evaluation order, bracket phase first.
        method: ``"improved"`` or ``"bisection"``.
    """

    kind: CrossingKind
    root: Optional[float]
    t_r_root: Optional[float]
    residual: Optional[float]
    status: SearchStatus
    split: Optional[float]
    bracket: Optional[Tuple[float, float]]
    bracket_evaluations: int
    search: Optional[SearchResult]
    evaluations: int
    iterates: Iterates
    method: str

    @property
    def found(self) -> bool:
        """True for ``"waiting"`` and for a ``"crossing"`` whose search converged.

        A crossing search that stopped on ``MAX_ITERATIONS`` or ``BRACKET_COLLAPSED`` still
        reports the admissible end of its bracket as ``root`` (a safe, waiting catch point),
        but ``found`` is False because ``|g| < tol`` was not reached.
        """
        return self.kind == "waiting" or (
            self.kind == "crossing" and self.status is SearchStatus.CONVERGED)
