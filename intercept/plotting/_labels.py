"""Labels next to marked points (the catch, the numbered probes), kept off the curves, the
markers and each other by adjustText (``pip install adjustText``, in the ``plot`` extra).

Without adjustText every label stays at a fixed offset from its point.
"""

from __future__ import annotations

import importlib
import inspect
import math
import sys
import types
from typing import Any, NamedTuple

import numpy as np

from intercept.solution import Solution

from ._common import _C_CATCH, _C_PROBE, _C_SEARCH
from .curves import _number_ranges

# Where a label starts, in points from its point (and where it stays without adjustText).
_CATCH_OFFSET = (18, 18, "left", "bottom")
_NUMBER_OFFSET = (0, -8, "center", "top")


class _Label(NamedTuple):
    text: Any  # matplotlib Text
    xy: tuple[float, float]  # the point it labels, data coordinates
    color: str  # of its leader line
    shrink: float  # gap between the leader and the point [pt]


class _LazyPyplot(types.ModuleType):
    """Stands in for ``matplotlib.pyplot`` while adjustText is imported: adjustText imports pyplot
    at import time but uses it only when no ``ax`` is given (here one always is), and importing
    pyplot would meddle with the user's backend, which :func:`save_scenario_plot` promises not to
    do. The real pyplot is imported on the first attribute access."""

    def __getattr__(self, name):
        if sys.modules.get(self.__name__) is self:
            del sys.modules[self.__name__]
        return getattr(importlib.import_module(self.__name__), name)


def _adjust_text():
    """adjustText's ``adjust_text``, or None when adjustText is not installed."""
    stand_in = None
    if "adjustText" not in sys.modules and "matplotlib.pyplot" not in sys.modules:
        stand_in = sys.modules["matplotlib.pyplot"] = _LazyPyplot("matplotlib.pyplot")
    try:
        from adjustText import adjust_text
    except ImportError:
        return None
    finally:
        if stand_in is not None and sys.modules.get("matplotlib.pyplot") is stand_in:
            del sys.modules["matplotlib.pyplot"]
    return adjust_text


def _text_at(ax, xy, text: str, offset, **style):
    """``text`` at ``offset = (dx, dy, ha, va)`` [pt] from ``xy``, in data coordinates (what
    adjustText moves)."""
    dx, dy, ha, va = offset
    pt = ax.figure.dpi / 72.0
    pos = ax.transData.inverted().transform(ax.transData.transform(xy) + (dx * pt, dy * pt))
    return ax.text(*pos, text, ha=ha, va=va, **style)


def _label_catch(ax, solution: Solution) -> _Label:
    """Mode, swivel, branch, s and time of the catch in a box next to the star."""
    swivel = "" if solution.swivel in (None, "none") else f", {solution.swivel}"
    branch = "" if not getattr(solution, "branch", None) else f"\n{solution.branch}"
    text = f"{solution.mode.value}{swivel}{branch}\ns = {solution.s:.4f} m\nt = {solution.catch_time:.4f} s"
    xy = (solution.s, solution.catch_time)
    art = _text_at(ax, xy, text, _CATCH_OFFSET, fontsize=8.5, zorder=7,
                   bbox=dict(boxstyle="round,pad=0.3", fc="white", ec=_C_CATCH, alpha=0.92))
    return _Label(art, xy, "0.3", 7.0)


def _number_points(ax, points) -> list[_Label]:
    """Each point's evaluation number next to it. ``points``: ``(number, x, y, phase, _)``.
    Points of one phase closer than about 9 pt on screen get one label (``"9-12"``), at the
    first of them."""
    radius = 9.0 * ax.figure.dpi / 72.0
    groups: list[list[Any]] = []  # [display xy, x, y, numbers, phase of the first]
    for number, x, y, phase, _ in points:
        d = ax.transData.transform((x, y))
        for g in groups:
            if g[4] == phase and math.hypot(d[0] - g[0][0], d[1] - g[0][1]) < radius:
                g[3].append(number)
                break
        else:
            groups.append([d, x, y, [number], phase])
    labels = []
    for _, x, y, numbers, phase in groups:
        color = _C_PROBE if phase == "bracket" else _C_SEARCH
        art = _text_at(ax, (x, y), _number_ranges(numbers), _NUMBER_OFFSET, fontsize=7.5,
                       color=color, fontweight="bold", zorder=7,
                       bbox=dict(boxstyle="round,pad=0.1", fc="white", ec="none", alpha=0.8))
        labels.append(_Label(art, (x, y), color, 3.0))
    return labels


def _obstacles(ax, anchors, reach: float = 150.0, step: float = 3.0) -> np.ndarray:
    """What labels must not cover, as points in data coordinates ``step`` pt apart: along the axes
    frame and the curves drawn in data coordinates, and filling each marker; only those within
    ``reach`` pt of a label's point (adjustText's cost grows with their number)."""
    pt, frame = ax.figure.dpi / 72.0, ax.bbox
    points, polylines = [np.empty((0, 2))], [np.array(
        [[frame.x0, frame.y0], [frame.x1, frame.y0], [frame.x1, frame.y1], [frame.x0, frame.y1], [frame.x0, frame.y0]])]
    for line in ax.get_lines():
        if line.get_transform() is not ax.transData:  # axvline & co.
            continue
        d = line.get_transform().transform(line.get_xydata())
        if line.get_linestyle() in ("None", "none", "", " "):  # markers: a grid over each
            r = 0.5 * line.get_markersize() * pt
            g = np.linspace(-r, r, max(int(2 * r / (step * pt)) + 1, 2))
            grid = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
            points += [c + grid for c in d[np.all(np.isfinite(d), axis=1)]]
        else:
            polylines.append(d)
    for d in polylines:
        for a, b in zip(d[:-1], d[1:]):
            if np.isfinite(a).all() and np.isfinite(b).all():
                n = max(int(math.hypot(*(b - a)) / (step * pt)), 1)
                points.append(a + np.outer(np.arange(n + 1) / n, b - a))
    pts = np.unique(np.round(np.concatenate(points) / (step * pt)), axis=0) * (step * pt)  # overlaid curves: once
    anchors = ax.transData.transform(anchors)
    near = np.min(np.hypot(pts[:, None, 0] - anchors[:, 0], pts[:, None, 1] - anchors[:, 1]), axis=1) < reach * pt
    return ax.transData.inverted().transform(pts[near])


def _arrange(ax, labels: list[_Label]) -> None:
    """Move the labels off the curves, the markers, the frame and each other (adjustText), with a
    leader line to their point when pushed away. Call it last: it works at the current limits."""
    adjust = _adjust_text()
    if adjust is None or not labels:
        return
    pts = _obstacles(ax, [lab.xy for lab in labels])
    # adjustText >= 1.3 swaps two labels whose leaders cross, after its last check: wrong for
    # labels of different sizes (the catch's box would land on the star)
    extra = {"prevent_crossings": False} if "prevent_crossings" in inspect.signature(adjust).parameters else {}
    adjust([lab.text for lab in labels], x=pts[:, 0], y=pts[:, 1], avoid_self=False, ax=ax,
           target_x=[lab.xy[0] for lab in labels], target_y=[lab.xy[1] for lab in labels],
           expand=(1.2, 1.4), min_arrow_len=10 * ax.figure.dpi / 72.0, iter_lim=200,
           arrowprops=dict(arrowstyle="-", lw=0.7, shrinkA=1, zorder=6), **extra)
    by_text = {id(lab.text): lab for lab in labels}
    for patch in ax.patches:  # the leaders adjustText drew (from its patchA, on any version)
        lab = by_text.get(id(getattr(patch, "patchA", None)))
        if lab is not None:
            patch.set_color(lab.color)
            patch.shrinkB = lab.shrink
