"""Pictures of a scenario: the arrival time curves with the search on them, and a top view.

* :func:`plot_scenario` - the paper's Fig. 3/5 picture for one scenario: ``t_r`` (one curve per
  swivel direction where there are two) and ``t_o`` over the tracking window, the admissible
  region ``t_r <= t_o`` shaded, the searched window and the bracket of the search marked, every
  evaluation of ``t_r`` made by :func:`intercept.plan` numbered in order, and the catch;
* :func:`save_scenario_plot` - the same, written to a PNG (or any format matplotlib knows)
  without pyplot and without touching the user's matplotlib backend;
* :func:`plot_arrival_curves` - the curves, the admissible region and the catch only (no search
  details), for small multiples such as the paper's Fig. 5(a)-(e);
* :func:`plot_top_view` - the cell seen from above: belt line and tracking window, robot base,
  the arm's joint chain projected on the xy plane, the tool;
* :func:`arrival_curves` - the sampled curves themselves (numpy only, no matplotlib).

matplotlib is an optional dependency (``pip install conveyor-intercept[plot]``); it is imported
inside the plotting functions, never when :mod:`intercept` is imported.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from intercept.exceptions import InvalidInput, MissingDependency
from intercept.models._checks import path_arg
from intercept.models.scenario import Scenario
from intercept.planner import plan
from intercept.solution import Mode, Solution

__all__ = [
    "ArrivalCurves",
    "arrival_curves",
    "plot_arrival_curves",
    "plot_scenario",
    "plot_top_view",
    "save_scenario_plot",
    "plot_joint_trajectory",
    "save_joint_plot",
]

_METHOD_LABELS = {
    "newton": "safeguarded Newton search",
    "improved": "improved binary search (Alg. 4.2)",
    "bisection": "binary search (Alg. 4.1)",
}

# Colours (colour-blind safe "tableau" picks) and styles, one place.
_C_OBJECT = "black"
_C_USED = "tab:blue"
_C_SWIVEL = {"cw": "tab:orange", "ccw": "tab:purple"}
_C_ADMISSIBLE = "tab:green"
_C_PROBE = "0.35"
_C_SEARCH = "tab:red"
_C_CATCH = "gold"


def _pyplot():
    try:
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingDependency(
            "plotting needs matplotlib: pip install 'conveyor-intercept[plot]'") from exc
    return plt


def _check_samples(samples) -> int:
    try:
        n = operator.index(samples)
    except TypeError:
        raise InvalidInput(f"samples must be an integer >= 2, got {samples!r}") from None
    if n < 2:
        raise InvalidInput(f"samples must be an integer >= 2, got {samples!r}")
    return n


# ----------------------------------------------------------------------------- data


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


# ----------------------------------------------------------------------------- helpers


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


# ----------------------------------------------------------------------------- plots


def plot_arrival_curves(scenario: Scenario, solution: Solution | None = None, *, ax=None,
                        samples: int = 400, curves: ArrivalCurves | None = None,
                        label_catch: bool = True):
    """Draw ``t_r``, ``t_o``, the admissible region and (if given) the catch on ``ax``.

    ``t_r`` is one curve labelled ``"t_r"``, or, when the swivel rule is ``"any"`` and both
    base directions reach the belt, the two curves ``"t_r (cw)"`` and ``"t_r (ccw)"`` over a
    wide pale band, the faster of the two, which is what :func:`intercept.plan` searches.
    Unreachable stretches (``t_r = inf``) are gaps. With ``branch="any"`` the start
    configuration's branch is drawn dotted where another branch is faster somewhere. Axes: belt
    coordinate s [m], time [s].

    Args:
        scenario: the scenario.
        solution: a :class:`Solution` of this scenario; its catch point is marked and labelled
            with the mode (optimal or waiting). None: no catch marked.
        ax: matplotlib axes; None creates a figure with pyplot.
        samples: number of belt points sampled over the tracking window.
        curves: already sampled curves (from :func:`arrival_curves`), to skip the sampling.
        label_catch: write the catch's mode, s and time next to it.

    Returns:
        ``(ax, curves)``.
    """
    if ax is None:
        _, ax = _pyplot().subplots(figsize=(7, 4.5))
    if curves is None:
        curves = arrival_curves(scenario, samples)
    s = curves.s
    t_r = _finite_or_nan(curves.t_r)

    ax.plot(s, curves.t_o, color=_C_OBJECT, lw=1.8, label="t_o (object)", zorder=3)
    if curves.per_swivel:
        ax.plot(*_broken(s, t_r), color=_C_USED, lw=7, alpha=0.22, solid_capstyle="butt",
                label="t_r used (faster swivel)", zorder=2)
    else:
        ax.plot(*_broken(s, t_r), color=_C_USED, lw=1.8, ls="--", label="t_r", zorder=3)

    ok = curves.admissible
    if ok.any():
        ax.fill_between(s, np.where(ok, t_r, np.nan), np.where(ok, curves.t_o, np.nan),
                        color=_C_ADMISSIBLE, alpha=0.25, lw=0, label="admissible (t_r \u2264 t_o)", zorder=1)
    unreachable = _runs(~np.isfinite(curves.t_r))
    for k, (i, j) in enumerate(unreachable):
        ax.axvspan(s[max(i - 1, 0)], s[min(j + 1, len(s) - 1)], facecolor="none", edgecolor="0.6",
                   hatch="//", lw=0, label="t_r = \u221e (unreachable)" if k == 0 else None, zorder=0)

    if solution is not None and solution.found:
        ax.plot([solution.s], [solution.catch_time], marker="*", ms=16, color=_C_CATCH, mec="black",
                mew=1.0, ls="none", zorder=4, label=f"catch ({solution.mode.value})")
        if solution.mode is Mode.WAITING and solution.robot_arrival < solution.object_arrival:
            ax.vlines(solution.s, solution.robot_arrival, solution.object_arrival, color=_C_CATCH,
                      lw=2.5, zorder=5)

    ax.set_xlim(s[0] - 0.02 * (s[-1] - s[0]), s[-1] + 0.02 * (s[-1] - s[0]))
    extra = [] if solution is None or not solution.found else [solution.catch_time]
    y_lo, y_hi = _y_limits(curves, extra)
    ax.set_ylim(y_lo, y_hi)
    for d, v in curves.per_swivel.items():
        label = f"t_r ({d})"
        finite = np.isfinite(v)
        if not finite.all():
            runs = _runs(finite)
            label += (f", reachable for s in [{_fmt_m(s[runs[0][0]])}, {_fmt_m(s[runs[0][1]])}] m" if len(runs) == 1
                      else ", with unreachable gaps")
        bottom, top = np.nanmin(_finite_or_nan(v)), np.nanmax(_finite_or_nan(v))
        if bottom > y_hi:
            label += f", off scale ({bottom:.2f} to {top:.2f} s)"
        elif top > y_hi:
            label += f", off scale up to {top:.2f} s"
        ax.plot(*_broken(s, v), color=_C_SWIVEL[d], lw=1.6, ls="--", label=label, zorder=3)
    if curves.start_branch is not None:
        ax.plot(*_broken(s, curves.start_branch), color="0.35", lw=1.2, ls=":", zorder=3,
                label=f"t_r on the start branch only ({curves.start_branch_name}, the paper's curve)")
    if label_catch and solution is not None and solution.found:
        _label_catch(ax, solution)
    ax.set_xlabel("belt coordinate s [m]")
    ax.set_ylabel("time [s]")
    ax.grid(True, lw=0.4, alpha=0.5)
    return ax, curves


def plot_scenario(scenario: Scenario, method: str = "improved", *, ax=None, tol: float = 1e-4,
                  samples: int = 400, legend: bool = True):
    """Plan the catch and draw it on the arrival time curves (the paper's Figs. 3, 5 and 6).

    On top of :func:`plot_arrival_curves`: the searched window (``solution.window``, dotted
    verticals; the part of the tracking window outside it greyed), the bracket handed to the
    search (the paper's initial candidate region ``[x_i1, x_f1]``, shaded), and every
    evaluation of ``t_r`` made by :func:`intercept.plan`, numbered in evaluation order: grey
    squares for the bracket phase, red dots for the search phase (Alg. 4.1 or 4.2); grey ticks
    for the arrival table's nodes that bracket the search. Numbers of
    points too close to tell apart are merged (``"9-12"``). Unreachable probes (``t_r = inf``)
    sit on the top edge as triangles. Without a solution the title says so and a text box
    gives the reason.

    Args:
        scenario: the scenario.
        method: "improved" (Algorithm 4.2) or "bisection" (Algorithm 4.1).
        ax: matplotlib axes to draw on; None creates a figure with pyplot.
        tol: tolerance on |t_o - t_r| at the catch in [s], passed to :func:`intercept.plan`.
        samples: number of belt points at which the curves are sampled (these evaluations are
            not part of the solution's count).
        legend: draw the legend (outside the axes, on the right).

    Returns:
        ``(fig, ax, solution)``, ``solution`` being ``plan(scenario, method, tol)``.

    Raises:
        UnknownName, InvalidInput: as :func:`intercept.plan`; bad ``samples``.
    """
    solution = plan(scenario, method=method, tol=tol)
    _check_samples(samples)
    if ax is None:
        _, ax = _pyplot().subplots(figsize=(9, 5.5))
    fig = ax.figure
    ax, curves = plot_arrival_curves(scenario, solution, ax=ax, samples=samples, label_catch=False)
    details = solution.details or {}
    conv = scenario.conveyor

    window = solution.window
    if window is not None:
        for k, x in enumerate(window):
            ax.axvline(x, color="0.25", ls=":", lw=1.3, zorder=2,
                       label=f"searched window [{window[0]:.4f}, {window[1]:.4f}] m" if k == 0 else None)
        outside = [(conv.s_min, window[0]), (window[1], conv.s_max)]
    else:
        outside = [(conv.s_min, conv.s_max)]
    why = ("not searched: the object has passed it by t_now" if window is not None and window[0] > conv.s_min
           else "not searched")
    for k, (a, b) in enumerate(o for o in outside if o[1] - o[0] > 1e-12):
        ax.axvspan(a, b, color="0.5", alpha=0.18, lw=0, zorder=0, label=why if k == 0 else None)

    bracket = details.get("bracket")
    if bracket is not None:
        ax.axvspan(bracket[0], bracket[1], color="tab:olive", alpha=0.13, lw=0, zorder=0,
                   label="search bracket [x_i1, x_f1]")

    ymin, ymax = ax.get_ylim()
    iterates = details.get("iterates") or []
    phases = details.get("iterate_phases")
    if phases is None:
        n_bracket = int(details.get("bracket_evaluations", len(iterates)))
        phases = ["bracket" if k < n_bracket else "search" for k in range(len(iterates))]
    points = []  # (number, x, y drawn, phase, reachable)
    for k, ((x, t), phase) in enumerate(zip(iterates, phases)):
        reachable = t is not None and math.isfinite(t)
        points.append((k + 1, float(x), float(t) if reachable else ymax, phase, reachable))
    _draw_table(ax, scenario, solution)
    styles = {
        ("bracket", True): dict(marker="s", ms=6.5, mfc="white", mec=_C_PROBE, mew=1.4,
                                label="bracket-phase probes, numbered"),
        ("search", True): dict(marker="o", ms=5.5, mfc=_C_SEARCH, mec="white", mew=0.7,
                               label=f"search-phase iterates ({solution.method}), numbered"),
        ("bracket", False): dict(marker="^", ms=7, mfc="white", mec=_C_PROBE, mew=1.4,
                                 label="probes with t_r = \u221e, on the top edge"),
        ("search", False): dict(marker="^", ms=7, mfc=_C_SEARCH, mec=_C_SEARCH, mew=1.0,
                                label="iterates with t_r = \u221e, on the top edge"),
    }
    for key, style in styles.items():
        sel = [p for p in points if (p[3], p[4]) == key]
        if sel:
            ax.plot([p[1] for p in sel], [p[2] for p in sel], ls="none", zorder=5, clip_on=False, **style)
    placer = _Placer(ax)
    if solution.found:
        _label_catch(ax, solution, placer)
    _number_points(ax, points, placer)

    name = scenario.name if scenario.swivel == "any" else f"{scenario.name} (swivel {scenario.swivel} only)"
    setting = (f"{scenario.robot.name}, belt {scenario.conveyor.speed:g} m/s, {scenario.timing} timing"
               + (", every branch" if scenario.branch == "any" else ", start branch"))
    head = (f"{name} ({setting}): {_METHOD_LABELS.get(solution.method, solution.method)}, "
            f"{solution.evaluations} evaluation{'' if solution.evaluations == 1 else 's'} of t_r")
    if solution.found:
        tail = (f"catch {solution.mode.value} at s = {solution.s:.4f} m, t = {solution.catch_time:.4f} s"
                f" (tol {tol:g} s)")
    else:
        tail = "no solution"
        ax.text(0.5, 0.5, "no solution\n" + _wrap(solution.message, 48), transform=ax.transAxes,
                ha="center", va="center", fontsize=10, zorder=8,
                bbox=dict(boxstyle="round,pad=0.5", fc="white", ec="tab:red", alpha=0.92))
    ax.set_title(f"{head}\n{tail}", fontsize=10.5)
    if legend:
        _legend(ax)
    return fig, ax, solution


def _draw_table(ax, scenario: Scenario, solution) -> None:
    """The arrival table's nodes (t_r over every allowed branch, tabulated once per robot, belt
    and start state) as small grey ticks: the search is bracketed by them."""
    if solution.window is None or solution.method not in ("newton", "improved", "bisection", "auto"):
        return
    table, _ = scenario.arrival_model.table()
    if not table.durations:
        return
    d = np.min(np.vstack(list(table.durations.values())), axis=0) + scenario.t_now
    ok = np.isfinite(d)
    if ok.any():
        n = int(table.evaluations)
        ax.plot(table.s[ok], d[ok], ls="none", marker="|", ms=9, mew=1.2, color="0.45", zorder=4,
                label=f"table nodes (min over branches; {n} evaluations, shared by every object)")


_LEGEND_ORDER = ("t_o", "t_r", "admissible", "catch", "searched", "not searched", "search bracket",
                 "table", "bracket-phase", "probes", "search-phase", "iterates")


def _legend(ax) -> None:
    """Legend outside the axes on the right (it never hides a curve), in reading order."""
    handles, labels = ax.get_legend_handles_labels()

    def rank(label: str) -> int:
        return next((i for i, p in enumerate(_LEGEND_ORDER) if label.startswith(p)), len(_LEGEND_ORDER))

    order = sorted(range(len(labels)), key=lambda i: (rank(labels[i]), i))
    ax.legend([handles[i] for i in order], [labels[i] for i in order], loc="upper left",
              bbox_to_anchor=(1.01, 1.0), fontsize=8.5, framealpha=0.95, borderaxespad=0.0)


def _wrap(text: str, width: int) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width))


class _Placer:
    """Puts text labels where they cover the fewest curve points, markers and earlier labels.

    Works in display coordinates at the current axes size (placement is decided once; offsets
    are in points, so labels stay attached to their anchors if the figure is resized later).
    Without a renderer (an unusual canvas) the first candidate position is taken.
    """

    def __init__(self, ax):
        self.ax = ax
        fig = ax.figure
        while getattr(fig, "figure", fig) is not fig:  # a SubFigure's root figure
            fig = fig.figure
        get = getattr(fig.canvas, "get_renderer", None)
        try:
            self.renderer = get() if get is not None else fig._get_renderer()
        except Exception:  # pragma: no cover - exotic canvases
            self.renderer = None
        curve, marker = [], []
        for line in ax.get_lines():
            xy = line.get_xydata()
            if len(xy) == 0:
                continue
            pts = line.get_transform().transform(xy)
            pts = pts[np.all(np.isfinite(pts), axis=1)]
            if line.get_linestyle() in ("None", "none", "", " "):
                marker.append(pts)
            elif len(pts) > 2:  # not the axvlines
                curve.append(pts)
        self.curve = np.concatenate(curve) if curve else np.empty((0, 2))
        self.marker = np.concatenate(marker) if marker else np.empty((0, 2))
        self.boxes: list = []
        self.pt = fig.dpi / 72.0  # display pixels per point

    def _score(self, bb, curve_weight: float) -> float:
        def inside(pts, pad):
            if len(pts) == 0:
                return 0
            return int(np.sum((pts[:, 0] > bb.x0 - pad) & (pts[:, 0] < bb.x1 + pad)
                              & (pts[:, 1] > bb.y0 - pad) & (pts[:, 1] < bb.y1 + pad)))
        score = curve_weight * inside(self.curve, 0.0) + 25.0 * inside(self.marker, 4.0 * self.pt)
        for other in self.boxes:
            w = min(bb.x1, other.x1) - max(bb.x0, other.x0)
            h = min(bb.y1, other.y1) - max(bb.y0, other.y0)
            if w > 0 and h > 0:
                score += 200.0 + w * h
        frame = self.ax.bbox
        w = min(bb.x1, frame.x1) - max(bb.x0, frame.x0)
        h = min(bb.y1, frame.y1) - max(bb.y0, frame.y0)
        outside = bb.width * bb.height - max(w, 0.0) * max(h, 0.0)
        return score + 5.0 * outside

    def place(self, make, candidates, exclude_marker_at=None, *, curve_weight=1.0, distance_weight=0.1):
        """``make(candidate)`` draws one label at ``candidate = (dx, dy, ha, va)`` (offset in
        points); keeps the best candidate and removes the others. The score counts covered curve
        points (times ``curve_weight``), covered markers, overlaps with earlier labels and with
        the axes frame, plus ``distance_weight`` per point of offset."""
        if self.renderer is None:
            return make(candidates[0])
        saved = self.marker
        if exclude_marker_at is not None and len(self.marker):
            d = self.ax.transData.transform(exclude_marker_at)
            far = np.hypot(self.marker[:, 0] - d[0], self.marker[:, 1] - d[1]) > 2.0 * self.pt
            self.marker = self.marker[far]
        best = None
        for cand in candidates:
            art = make(cand)
            art.update_positions(self.renderer)  # an annotation's text is placed at draw time
            patch = art.get_bbox_patch()
            if patch is not None:
                art.update_bbox_position_size(self.renderer)
                bb = patch.get_window_extent(self.renderer)
            else:
                bb = _text_extent(art, self.renderer)
            score = self._score(bb, curve_weight) + distance_weight * math.hypot(cand[0], cand[1])
            if best is None or score < best[0]:
                if best is not None:
                    best[1].remove()
                best = (score, art, bb)
            else:
                art.remove()
        self.marker = saved
        self.boxes.append(best[2])
        return best[1]


def _text_extent(art, renderer):
    from matplotlib.text import Text

    return Text.get_window_extent(art, renderer)


_CATCH_OFFSETS = [(18, -18, "left", "top"), (-18, 18, "right", "bottom"), (18, 18, "left", "bottom"),
                  (-18, -18, "right", "top"), (40, -40, "left", "top"), (-40, 40, "right", "bottom"),
                  (40, 40, "left", "bottom"), (-40, -40, "right", "top"), (60, -5, "left", "center"),
                  (-60, 5, "right", "center")]
_NUMBER_OFFSETS = [(4, 4, "left", "bottom"), (4, -4, "left", "top"), (-4, 4, "right", "bottom"),
                   (-4, -4, "right", "top"), (0, 8, "center", "bottom"), (0, -8, "center", "top"),
                   (8, 0, "left", "center"), (-8, 0, "right", "center"), (4, 14, "left", "bottom"),
                   (4, -14, "left", "top"), (-4, 14, "right", "bottom"), (-4, -14, "right", "top"),
                   (0, 22, "center", "bottom"), (0, -22, "center", "top")]


def _label_catch(ax, solution: Solution, placer: _Placer | None = None) -> None:
    """Mode, swivel, s and time of the catch in a box next to the star, where it hides least."""
    placer = placer or _Placer(ax)
    swivel = "" if solution.swivel in (None, "none") else f", {solution.swivel}"
    branch = "" if not getattr(solution, "branch", None) else f"\n{solution.branch}"
    text = f"{solution.mode.value}{swivel}{branch}\ns = {solution.s:.4f} m\nt = {solution.catch_time:.4f} s"
    xy = (solution.s, solution.catch_time)

    def make(c):
        dx, dy, ha, va = c
        return ax.annotate(text, xy, xytext=(dx, dy), textcoords="offset points", ha=ha, va=va,
                           fontsize=8.5, zorder=7, annotation_clip=False,
                           bbox=dict(boxstyle="round,pad=0.3", fc="white", ec=_C_CATCH, alpha=0.92),
                           arrowprops=dict(arrowstyle="-", color="0.3", lw=0.8, shrinkB=7))

    placer.place(make, _CATCH_OFFSETS, exclude_marker_at=xy, curve_weight=1.0, distance_weight=0.1)


def _number_points(ax, points, placer: _Placer) -> None:
    """Write each point's evaluation number next to it, where it hides least (with a leader
    line when pushed away). Points of one phase closer than about 9 pt on screen get one label
    (``"9-12"``), placed at the first of them."""
    trans = ax.transData
    radius = 9.0 * placer.pt
    groups: list[list[Any]] = []  # [display xy, x, y, numbers, phase of the first]
    for number, x, y, phase, _ in points:
        d = trans.transform((x, y))
        for g in groups:
            if g[4] == phase and math.hypot(d[0] - g[0][0], d[1] - g[0][1]) < radius:
                g[3].append(number)
                break
        else:
            groups.append([d, x, y, [number], phase])
    for _, x, y, numbers, phase in groups:
        color = _C_PROBE if phase == "bracket" else _C_SEARCH
        text = _number_ranges(numbers)

        def make(c, text=text, x=x, y=y, color=color):
            dx, dy, ha, va = c
            leader = (dict(arrowstyle="-", color=color, lw=0.6, shrinkA=0, shrinkB=3)
                      if math.hypot(dx, dy) > 10 else None)
            return ax.annotate(text, (x, y), xytext=(dx, dy), textcoords="offset points", ha=ha,
                               va=va, fontsize=7.5, color=color, fontweight="bold", zorder=7,
                               annotation_clip=False, arrowprops=leader,
                               bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.8))

        placer.place(make, _NUMBER_OFFSETS, exclude_marker_at=(x, y), curve_weight=0.3, distance_weight=0.4)


def save_scenario_plot(scenario: Scenario, path, method: str = "improved", tol: float = 1e-4) -> Solution:
    """Plan the catch and write :func:`plot_scenario`'s picture to ``path``.

    Uses a stand-alone Agg figure (no pyplot, the user's matplotlib backend is left alone); the
    format follows the file extension (``.png``, ``.svg``, ``.pdf``, ...). A path without an
    extension gets ``.png`` appended (``"fig"`` writes ``fig.png``).

    Args:
        scenario: the scenario.
        path: output file; its folder must exist, its extension must be a format matplotlib
            writes.
        method: "improved" (Algorithm 4.2) or "bisection" (Algorithm 4.1).
        tol: tolerance on |t_o - t_r| at the catch in [s].

    Returns:
        The :class:`Solution` drawn (``plan(scenario, method, tol)``).

    Raises:
        UnknownName, InvalidInput: as :func:`intercept.plan`; or ``path`` is a directory, its
            folder does not exist, its extension is not a supported format (the message lists
            them), or the file cannot be written.
    """
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingDependency(
            "plotting needs matplotlib: pip install 'conveyor-intercept[plot]'") from exc
    path = _output_path(path)
    fig = Figure(figsize=(9, 5.5), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    _, _, solution = plot_scenario(scenario, method, ax=ax, tol=tol)
    try:
        fig.savefig(path, bbox_inches="tight", format=path.suffix[1:].lower())
    except OSError as exc:
        raise InvalidInput(f"cannot write the plot to {str(path)!r}: {exc.strerror or exc}") from None
    return solution


def plot_joint_trajectory(trajectory, robot, *, axes=None):
    """q, qd and qdd of every joint against time, with each joint's limits dashed in its colour
    (three stacked axes; ``axes``: three matplotlib Axes to draw on, else a new Figure)."""
    if axes is None:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(10, 8), dpi=110)
        axes = fig.subplots(3, 1, sharex=True)
    t = trajectory.t
    names = trajectory.joint_names
    rows = (("q", trajectory.q, (robot.q_lower, robot.q_upper), "rad"),
            ("qd", trajectory.qd, (-robot.v_max, robot.v_max), "rad/s"),
            ("qdd", trajectory.qdd, (-robot.a_max, robot.a_max), "rad/s^2"))
    for ax, (label, data, (lo, hi), unit) in zip(axes, rows):
        for j in range(data.shape[1]):
            line, = ax.plot(t, data[:, j], lw=1.4, label=names[j] if label == "q" else None)
            span = float(np.ptp(data[:, j])) + 1e-9
            for lim in (lo[j], hi[j]):  # a limit far off the motion would squash the axis: drawn if near
                if np.isfinite(lim) and abs(lim - data[:, j]).min() <= 2.0 * max(span, float(np.max(np.abs(data[:, j]))) + 1e-9):
                    ax.axhline(lim, color=line.get_color(), ls="--", lw=0.8, alpha=0.6)
        if trajectory.arrival < trajectory.catch:
            ax.axvspan(trajectory.arrival, trajectory.catch, color="0.5", alpha=0.15, lw=0)
        ax.set_ylabel(f"{label} [{unit}]")
        ax.grid(True, lw=0.3, alpha=0.5)
    axes[0].legend(fontsize=8, ncol=min(len(names), 6), loc="upper center", bbox_to_anchor=(0.5, 1.25), frameon=False)
    axes[-1].set_xlabel("t [s]  (grey: waiting at the target; dashed: joint limits)")
    axes[0].set_title(f"{robot.name}: {trajectory.timing} approach, arrival {trajectory.arrival:.4f} s, "
                      f"catch {trajectory.catch:.4f} s, dt {1e3 * trajectory.dt:g} ms", fontsize=10, pad=28)
    return axes


def save_joint_plot(scenario: Scenario, path, dt: float = 0.004) -> Solution:
    """Plan the catch and write the joint trajectory's picture (:func:`plot_joint_trajectory`)."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingDependency("plotting needs matplotlib: pip install 'conveyor-intercept[plot]'") from exc
    path = _output_path(path)
    solution = plan(scenario)
    if not solution.found:
        raise InvalidInput(f"no catch, so no joint trajectory to draw: {solution.message}")
    fig = Figure(figsize=(10, 8), dpi=110)
    FigureCanvasAgg(fig)
    plot_joint_trajectory(solution.trajectory(dt), scenario.robot, axes=fig.subplots(3, 1, sharex=True))
    try:
        fig.savefig(path, bbox_inches="tight", format=path.suffix[1:].lower())
    except OSError as exc:
        raise InvalidInput(f"cannot write the plot to {str(path)!r}: {exc.strerror or exc}") from None
    return solution


def _output_path(path) -> Path:
    """The file :func:`save_scenario_plot` writes for ``path``: ``path`` itself, with ``.png``
    appended if it has no extension.

    Raises:
        InvalidInput: ``path`` is not a path, is empty or a directory, its folder does not exist,
            or its extension is not an image format matplotlib writes (the supported ones are
            listed).
        MissingDependency: matplotlib is not installed.
    """
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise MissingDependency(
            "plotting needs matplotlib: pip install 'conveyor-intercept[plot]'") from exc
    path = path_arg(path, "plot")
    text = str(path)
    if path.is_dir():
        raise InvalidInput(f"cannot write the plot to {text!r}: it is a directory")
    if not path.parent.is_dir():
        raise InvalidInput(f"cannot write the plot to {text!r}: folder {str(path.parent)!r} does not exist")
    if not path.suffix:
        path = path.with_name(path.name + ".png")
    supported = sorted(FigureCanvasAgg(Figure()).get_supported_filetypes())
    ext = path.suffix[1:].lower()
    if ext not in supported:
        raise InvalidInput(
            f"cannot write the plot to {text!r}: unsupported format {path.suffix!r}; "
            f"supported: {', '.join('.' + e for e in supported)}"
        )
    return path


def _joint_chain_xy(scenario: Scenario, q) -> np.ndarray:
    """xy [m] of the base, of every joint origin and of the tool at ``q`` [rad], base frame."""
    robot = scenario.robot
    pin.forwardKinematics(robot.model, robot.data, np.asarray(q, dtype=float))
    pts = [np.zeros(3)] + [robot.data.oMi[j].translation.copy() for j in range(1, robot.model.njoints)]
    pts.append(robot.tool_position(q))
    return np.array(pts)[:, :2]


def plot_top_view(scenario: Scenario, q=None, *, ax=None, solution: Solution | None = None,
                  t: float | None = None, legend: bool = True):
    """The cell seen from above (base frame, x and y in [m]).

    Draws the belt line with its motion direction, the tracking window ``[s_min, s_max]`` as a
    thick segment, the robot base, the arm's joint chain at ``q`` [rad] (default: the start
    configuration ``scenario.q0``) projected on the xy plane, and the tool position. With a
    ``solution``, the catch configuration is drawn too (pale) and the catch point marked. The
    object is marked at time ``t`` [s] (default ``scenario.t_now``).

    Returns:
        The axes.
    """
    if ax is None:
        _, ax = _pyplot().subplots(figsize=(5, 5))
    conv = scenario.conveyor
    q = scenario.q0 if q is None else scenario.robot.check_configuration(q)
    object_label = "object when the robot starts" if t is None else f"object at t = {float(t):g} s"
    t = scenario.t_now if t is None else float(t)
    span = conv.s_max - conv.s_min
    s_obj = scenario.object_position(t)
    a = conv.point(min(conv.s_min - 0.35 * span, s_obj - 0.05 * span))
    b = conv.point(max(conv.s_max + 0.35 * span, s_obj + 0.05 * span))
    ax.plot([a[0], b[0]], [a[1], b[1]], color="0.55", lw=9, alpha=0.35, solid_capstyle="butt",
            label="belt", zorder=1)
    w0, w1 = conv.point(conv.s_min), conv.point(conv.s_max)
    ax.plot([w0[0], w1[0]], [w0[1], w1[1]], color="tab:green", lw=3.5, solid_capstyle="butt",
            label="tracking window", zorder=2)
    tip, tail = conv.point(conv.s_max + 0.3 * span), conv.point(conv.s_max + 0.1 * span)
    ax.annotate("", tip[:2], tail[:2], arrowprops=dict(arrowstyle="-|>", color="0.3", lw=1.5), zorder=2)
    p_obj = conv.point(s_obj)
    ax.plot([p_obj[0]], [p_obj[1]], marker="D", ms=7, color="tab:brown", ls="none", zorder=4,
            label=object_label)

    if solution is not None and solution.found:
        chain = _joint_chain_xy(scenario, solution.q)
        ax.plot(chain[:, 0], chain[:, 1], "-o", color="tab:blue", alpha=0.35, lw=2.5, ms=4,
                label="catch pose", zorder=3)
        ax.plot([solution.position[0]], [solution.position[1]], marker="*", ms=14, color=_C_CATCH,
                mec="black", ls="none", zorder=5, label="catch point")
    chain = _joint_chain_xy(scenario, q)
    ax.plot(chain[:, 0], chain[:, 1], "-o", color="tab:blue", lw=2.5, ms=4.5, label="arm at q0" if q is scenario.q0 else "arm", zorder=4)
    ax.plot([chain[-1, 0]], [chain[-1, 1]], marker="X", ms=9, color="tab:red", ls="none", zorder=5, label="tool")
    ax.plot([0], [0], marker="o", ms=13, mfc="0.2", mec="black", ls="none", zorder=5, label="base")

    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, lw=0.4, alpha=0.5)
    if legend:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0.0)
    return ax
