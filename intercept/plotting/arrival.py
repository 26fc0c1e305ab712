"""The arrival time picture: ``t_r`` and ``t_o`` over the tracking window, the admissible region,
the search on them (the paper's Figs. 3, 5 and 6), and the catch."""

from __future__ import annotations

import math
import textwrap

import numpy as np

from intercept.models.scenario import Scenario
from intercept.planner import plan
from intercept.solution import Mode, Solution

from ._common import _C_ADMISSIBLE, _C_CATCH, _C_OBJECT, _C_PROBE, _C_SEARCH, _C_SWIVEL, _C_USED
from ._common import _agg_figure, _output_path, _pyplot, _save
from ._labels import _arrange, _label_catch, _number_points
from .curves import ArrivalCurves, _broken, _check_samples, _finite_or_nan, _fmt_m, _runs, _y_limits, arrival_curves

__all__ = ["plot_arrival_curves", "plot_scenario", "save_scenario_plot"]

_METHOD_LABELS = {
    "newton": "safeguarded Newton search",
    "improved": "improved binary search (Alg. 4.2)",
    "bisection": "binary search (Alg. 4.1)",
}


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
        label_catch: write the catch's mode, s and time next to it (kept off the curves by
            adjustText when it is installed).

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
    ax.set_xlabel("belt coordinate s [m]")
    ax.set_ylabel("time [s]")
    ax.grid(True, lw=0.4, alpha=0.5)
    if label_catch and solution is not None and solution.found:
        _arrange(ax, [_label_catch(ax, solution)])
    return ax, curves


_PROBE_STYLES = {  # (phase, reachable): marker style and legend label
    ("bracket", True): dict(marker="s", ms=6.5, mfc="white", mec=_C_PROBE, mew=1.4,
                            label="bracket-phase probes, numbered"),
    ("search", True): dict(marker="o", ms=5.5, mfc=_C_SEARCH, mec="white", mew=0.7,
                           label="search-phase iterates ({method}), numbered"),
    ("bracket", False): dict(marker="^", ms=7, mfc="white", mec=_C_PROBE, mew=1.4,
                             label="probes with t_r = \u221e, on the top edge"),
    ("search", False): dict(marker="^", ms=7, mfc=_C_SEARCH, mec=_C_SEARCH, mew=1.0,
                            label="iterates with t_r = \u221e, on the top edge"),
    ("meeting", True): dict(marker="D", ms=4.5, mfc=_C_SEARCH, mec="black", mew=0.7,
                            label="meeting steps (to where the robot is not late), numbered"),
    ("meeting", False): dict(marker="^", ms=7, mfc=_C_SEARCH, mec="black", mew=1.0,
                             label="meeting steps with t_r = \u221e, on the top edge"),
}


def plot_scenario(scenario: Scenario, method: str = "newton", *, ax=None, tol: float = 1e-4,
                  samples: int = 400, legend: bool = True):
    """Plan the catch and draw it on the arrival time curves (the paper's Figs. 3, 5 and 6).

    On top of :func:`plot_arrival_curves`: the searched window (``solution.window``, dotted
    verticals; the part of the tracking window outside it greyed), the bracket handed to the
    search (the paper's initial candidate region ``[x_i1, x_f1]``, shaded), and every
    evaluation of ``t_r`` made by :func:`intercept.plan`, numbered in evaluation order: grey
    squares for the bracket phase, red dots for the search phase (Newton, Alg. 4.1 or 4.2); grey ticks
    for the arrival table's nodes that bracket the search. Numbers of
    points too close to tell apart are merged (``"9-12"``). Unreachable probes (``t_r = inf``)
    sit on the top edge as triangles. Without a solution the title says so and a text box
    gives the reason. The numbers and the catch's box are kept off the curves, the markers and
    each other by adjustText when it is installed (else they sit at a fixed offset).

    Args:
        scenario: the scenario.
        method: "newton" (the planner's default, as :func:`intercept.plan`), "improved"
            (Algorithm 4.2, the paper's picture) or "bisection" (Algorithm 4.1).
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
    for key, style in _PROBE_STYLES.items():
        sel = [p for p in points if (p[3], p[4]) == key]
        if sel:
            style = dict(style, label=style["label"].format(method=solution.method))
            ax.plot([p[1] for p in sel], [p[2] for p in sel], ls="none", zorder=5, clip_on=False, **style)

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
        ax.text(0.5, 0.5, "no solution\n" + "\n".join(textwrap.wrap(solution.message, 48)),
                transform=ax.transAxes, ha="center", va="center", fontsize=10, zorder=8,
                bbox=dict(boxstyle="round,pad=0.5", fc="white", ec="tab:red", alpha=0.92))
    ax.set_title(f"{head}\n{tail}", fontsize=10.5)
    if legend:
        _legend(ax)
    labels = [_label_catch(ax, solution)] if solution.found else []
    _arrange(ax, labels + _number_points(ax, points))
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
                 "table", "bracket-phase", "probes", "search-phase", "iterates", "meeting steps")


def _legend(ax) -> None:
    """Legend outside the axes on the right (it never hides a curve), in reading order."""
    handles, labels = ax.get_legend_handles_labels()

    def rank(label: str) -> int:
        return next((i for i, p in enumerate(_LEGEND_ORDER) if label.startswith(p)), len(_LEGEND_ORDER))

    order = sorted(range(len(labels)), key=lambda i: (rank(labels[i]), i))
    ax.legend([handles[i] for i in order], [labels[i] for i in order], loc="upper left",
              bbox_to_anchor=(1.01, 1.0), fontsize=8.5, framealpha=0.95, borderaxespad=0.0)


def save_scenario_plot(scenario: Scenario, path, method: str = "newton", tol: float = 1e-4, *,
                       metadata: dict | None = None) -> Solution:
    """Plan the catch and write :func:`plot_scenario`'s picture to ``path``.

    Uses a stand-alone Agg figure (no pyplot, the user's matplotlib backend is left alone); the
    format follows the file extension (``.png``, ``.svg``, ``.pdf``, ...). A path without an
    extension gets ``.png`` appended (``"fig"`` writes ``fig.png``).

    Args:
        scenario: the scenario.
        path: output file; its folder must exist, its extension must be a format matplotlib
            writes.
        method: "newton" (default), "improved" (Algorithm 4.2) or "bisection" (Algorithm 4.1).
        tol: tolerance on |t_o - t_r| at the catch in [s].
        metadata: text written into the file (matplotlib's ``savefig(metadata=...)``, e.g.
            ``{"Description": ...}`` in a PNG); ``tools/make_figures.py`` stores a figure's
            facts there.

    Returns:
        The :class:`Solution` drawn (``plan(scenario, method, tol)``).

    Raises:
        UnknownName, InvalidInput: as :func:`intercept.plan`; or ``path`` is a directory, its
            folder does not exist, its extension is not a supported format (the message lists
            them), or the file cannot be written.
    """
    path = _output_path(path)
    fig = _agg_figure(figsize=(9, 5.5), dpi=110)
    _, _, solution = plot_scenario(scenario, method, ax=fig.add_subplot(), tol=tol)
    _save(fig, path, metadata)
    return solution
