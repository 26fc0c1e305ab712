"""The arrival time curves sampled over the belt (numpy only), and the helpers that draw them."""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, field

import numpy as np

from intercept.exceptions import InvalidInput
from intercept.models.scenario import Scenario

__all__ = ["ArrivalCurves", "arrival_curves"]


def _check_samples(samples) -> int:
    try:
        n = operator.index(samples)
    except TypeError:
        raise InvalidInput(f"samples must be an integer >= 2, got {samples!r}") from None
    if n < 2:
        raise InvalidInput(f"samples must be an integer >= 2, got {samples!r}")
    return n


@dataclass(frozen=True, eq=False)  # numpy fields: compare the arrays yourself
class ArrivalCurves:
    """``t_r`` and ``t_o`` sampled over a belt interval.

    Attributes:
        s: belt coordinates [m], increasing.
        t_o: object arrival time t_o(s) [s].
        t_r: robot arrival time t_r(s) [s] under the scenario's swivel rule (for ``"any"`` the
            faster of the two directions, the curve :func:`intercept.plan` searches); ``inf``
            where unreachable.
        per_swivel: ``{"cw": t_r, "ccw": t_r}`` [s] with the base forced to turn that way, when
            the rule is ``"any"``, the base is vertical and both directions reach some ``s``;
            empty otherwise.
        start_branch: for ``branch="any"``, t_r [s] kept on the start configuration's IK branch
            (the paper's curve), where it differs from ``t_r`` somewhere; else None.
        start_branch_name: that branch's configuration flags ("front/up/flip", ...).
    """

    s: np.ndarray
    t_o: np.ndarray
    t_r: np.ndarray
    per_swivel: dict = field(default_factory=dict)
    start_branch: np.ndarray | None = None
    start_branch_name: str = ""

    @property
    def admissible(self) -> np.ndarray:
        """Boolean mask of the samples where ``t_r <= t_o`` (the robot is there in time)."""
        return np.isfinite(self.t_r) & (self.t_r <= self.t_o)


def arrival_curves(scenario: Scenario, samples: int = 400, lo: float | None = None,
                   hi: float | None = None) -> ArrivalCurves:
    """Sample ``t_r`` and ``t_o`` at ``samples`` points of ``[lo, hi]`` [m].

    ``lo``, ``hi`` default to the tracking window ``[s_min, s_max]``. Each sample costs one
    evaluation of ``t_r`` per curve (an IK solve and a timing law call; cached per scenario).
    """
    n = _check_samples(samples)
    conv = scenario.conveyor
    lo = conv.s_min if lo is None else float(lo)
    hi = conv.s_max if hi is None else float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise InvalidInput(f"need finite lo < hi in m, got lo={lo!r}, hi={hi!r}")
    s = np.linspace(lo, hi, n)
    t_o = np.array([scenario.object_arrival_time(x) for x in s])
    t_r = scenario.robot_arrival_times(s)
    start, start_name = None, ""
    if scenario.branch == "any":
        own = scenario.replace(branch="start")
        v = own.robot_arrival_times(s)
        if not np.array_equal(v, t_r):
            start = v
            first = next((own.robot_arrival(x) for x in s if np.isfinite(own.robot_arrival_time(x))), None)
            start_name = first.branch if first is not None else ""
    per: dict[str, np.ndarray] = {}
    if scenario.swivel == "any" and scenario.robot.base_is_vertical:
        cand = {d: scenario.robot_arrival_times(s, swivel=d) for d in ("cw", "ccw")}
        if all(np.isfinite(v).any() for v in cand.values()):
            per = cand
    for v in (s, t_o, t_r, *per.values(), *([] if start is None else [start])):
        v.setflags(write=False)
    return ArrivalCurves(s, t_o, t_r, per, start, start_name)


def _finite_or_nan(v: np.ndarray) -> np.ndarray:
    """Non-finite values as NaN, so matplotlib leaves a gap instead of drawing to infinity."""
    return np.where(np.isfinite(v), v, np.nan)


def _broken(s: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The curve with a NaN inserted at each jump, so a discontinuity of ``t_r`` (e.g. where
    the base's target angle passes the start angle and the forced direction becomes a full turn)
    is not drawn as a vertical line. A jump: a step larger than 15 % of the curve's range."""
    v = _finite_or_nan(np.asarray(v, dtype=float))
    finite = v[np.isfinite(v)]
    if finite.size < 2:
        return s, v
    step = np.abs(np.diff(v))
    jumps = np.flatnonzero(step > 0.15 * (finite.max() - finite.min()))
    if jumps.size == 0:
        return s, v
    return np.insert(s, jumps + 1, np.nan), np.insert(v, jumps + 1, np.nan)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` index pairs (stop inclusive) of the True runs of a boolean mask."""
    out, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        elif not m and start is not None:
            out.append((start, i - 1))
            start = None
    if start is not None:
        out.append((start, len(mask) - 1))
    return out


def _fmt_m(x: float) -> str:
    """A belt coordinate for a label, without a ``-0.00``."""
    v = round(float(x), 2)
    return f"{0.0 if v == 0 else v:.2f}"


def _number_ranges(numbers: list[int], most: int = 3) -> str:
    """``[1, 2, 3, 5]`` -> ``"1-3,5"`` (en dash); more than ``most`` runs become
    ``"2-25 (9)"``: the first and last of the heap and how many there are."""
    numbers = sorted(numbers)
    runs = 1 + sum(1 for a, b in zip(numbers, numbers[1:]) if b != a + 1)
    if runs > most:
        return f"{numbers[0]}\u2013{numbers[-1]} ({len(numbers)})"
    parts, i = [], 0
    while i < len(numbers):
        j = i
        while j + 1 < len(numbers) and numbers[j + 1] == numbers[j] + 1:
            j += 1
        parts.append(str(numbers[i]) if j == i else
                     f"{numbers[i]},{numbers[j]}" if j == i + 1 else f"{numbers[i]}\u2013{numbers[j]}")
        i = j + 1
    return ",".join(parts)


def _y_limits(curves: ArrivalCurves, extra: list[float]) -> tuple[float, float]:
    """Time axis range [s]: everything of t_o and of the t_r searched; a swivel curve only as far
    as it stays within 25 % of that range above it (a forced full turn of the base would
    otherwise squash the part of the picture where the catch is)."""
    core = [curves.t_o, curves.t_r, np.asarray(extra, dtype=float)]
    finite = np.concatenate([v[np.isfinite(v)] for v in core])
    lo, hi = float(finite.min()), float(finite.max())
    for v in curves.per_swivel.values():
        fv = v[np.isfinite(v)]
        if fv.size:
            lo = min(lo, float(fv.min()))
    span = hi - lo if hi > lo else 1.0
    for v in curves.per_swivel.values():
        fv = v[np.isfinite(v)]
        if fv.size and fv.max() <= hi + 0.25 * span:
            hi = max(hi, float(fv.max()))
    pad = 0.06 * (hi - lo) if hi > lo else 0.5
    return lo - pad, hi + pad
