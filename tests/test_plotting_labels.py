"""intercept.plotting's labels: the catch's box and the probe numbers, placed by adjustText (kept
off the star, the markers and each other, with leader lines), or at a fixed offset without it."""

from __future__ import annotations

import itertools
import re
import subprocess
import sys

import numpy as np
import pytest

from intercept import plan

from conftest import preset

matplotlib = pytest.importorskip("matplotlib")

from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import FancyArrowPatch  # noqa: E402

from intercept.plotting import plot_arrival_curves, plot_scenario, save_scenario_plot  # noqa: E402
from intercept.plotting import _labels  # noqa: E402

NUMBERS = re.compile(r"[0-9,\u2013]+( \([0-9]+\))?")


def _draw(name: str, method: str, figsize=(9, 5.5), dpi=110):
    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    _, ax, sol = plot_scenario(preset(name), method, ax=fig.add_subplot())
    fig.canvas.draw()
    return fig, ax, sol


def _labels_of(ax):
    """``(text, visible box)`` of the catch's box and the probe numbers (not the no-solution box)."""
    r = ax.figure.canvas.get_renderer()
    out = []
    for t in ax.texts:
        if NUMBERS.fullmatch(t.get_text()) or t.get_text().startswith(("optimal", "waiting")):
            patch = t.get_bbox_patch()
            out.append((t, patch.get_window_extent(r) if patch is not None else t.get_window_extent(r)))
    return out


def _star(ax):
    """Display box of the catch's star marker."""
    line = next(line for line in ax.get_lines() if line.get_label().startswith("catch ("))
    c = ax.transData.transform(line.get_xydata()[0])
    r = 0.5 * line.get_markersize() * ax.figure.dpi / 72.0
    return matplotlib.transforms.Bbox([c - r, c + r])


def _overlap(a, b, tol: float = 1.0) -> bool:
    """The boxes share more than ``tol`` pixels both ways (touching edges are no overlap)."""
    return min(a.x1, b.x1) - max(a.x0, b.x0) > tol and min(a.y1, b.y1) - max(a.y0, b.y0) > tol


def _leaders(ax) -> dict[int, FancyArrowPatch]:
    return {id(p.patchA): p for p in ax.patches if isinstance(p, FancyArrowPatch) and p.patchA is not None}


CASES = [("front-center", "improved"), ("front-begin", "improved"), ("front-begin", "bisection"),
         ("rear-center", "improved"), ("rear-center-any-branch", "bisection"), ("front-end", "bisection")]


@pytest.mark.parametrize(("figsize", "dpi"), [((9, 5.5), 110), ((7, 4.5), 70)], ids=["cli", "small"])
@pytest.mark.parametrize(("name", "method"), CASES)
def test_labels_overlap_neither_each_other_nor_the_star(name, method, figsize, dpi):
    pytest.importorskip("adjustText")
    fig, ax, sol = _draw(name, method, figsize, dpi)
    labels = _labels_of(ax)
    assert len(labels) >= 2 and any(t.get_text().startswith("optimal") for t, _ in labels)
    for (ta, a), (tb, b) in itertools.combinations(labels, 2):
        assert not _overlap(a, b), (ta.get_text(), tb.get_text())
    star = _star(ax)
    for t, box in labels:
        assert not _overlap(box, star), f"{t.get_text()!r} covers the star"
        assert ax.bbox.x0 - 1 <= box.x0 and box.x1 <= ax.bbox.x1 + 1, "inside the axes"
        assert ax.bbox.y0 - 1 <= box.y0 and box.y1 <= ax.bbox.y1 + 1, "inside the axes"


@pytest.mark.parametrize(("name", "method"), CASES[:3])
def test_a_label_pushed_away_has_a_leader_line_in_its_colour(name, method):
    pytest.importorskip("adjustText")
    fig, ax, sol = _draw(name, method)
    leaders = _leaders(ax)
    labels = _labels_of(ax)
    assert set(leaders) <= {id(t) for t, _ in labels}, "leaders start at labels"
    catch, box = next((t, b) for t, b in labels if t.get_text().startswith("optimal"))
    star = ax.transData.transform((sol.s, sol.catch_time))
    gap = max(box.x0 - star[0], star[0] - box.x1, box.y0 - star[1], star[1] - box.y1)
    assert gap > 10 * fig.dpi / 72.0 and id(catch) in leaders, "the box sits away from the star, on a leader"
    for t, _ in labels:
        if id(t) in leaders and t is not catch:
            assert matplotlib.colors.same_color(leaders[id(t)].get_edgecolor(), t.get_color())


def _point_of(t, ax, sol):
    """The point a label labels: the catch for the box, else the probe of its first number."""
    if not NUMBERS.fullmatch(t.get_text()):
        return (sol.s, sol.catch_time)
    first = int(re.match(r"[0-9]+", t.get_text()).group())
    x, y = sol.details["iterates"][first - 1]
    return (x, y if y is not None and np.isfinite(y) else ax.get_ylim()[1])


def test_without_adjusttext_labels_sit_at_the_fixed_offset(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "adjustText", None)  # as if not installed
    assert _labels._adjust_text() is None
    fig, ax, sol = _draw("front-begin", "bisection")
    labels = _labels_of(ax)
    assert not _leaders(ax), "no leader lines without adjustText"
    pt = fig.dpi / 72.0
    numbered: set[int] = set()
    for t, _ in labels:
        dx, dy, ha, va = _labels._NUMBER_OFFSET if NUMBERS.fullmatch(t.get_text()) else _labels._CATCH_OFFSET
        assert (t.get_horizontalalignment(), t.get_verticalalignment()) == (ha, va)
        got = ax.transData.transform(t.get_position()) - ax.transData.transform(_point_of(t, ax, sol))
        np.testing.assert_allclose(got, (dx * pt, dy * pt), atol=1e-6)
        if NUMBERS.fullmatch(t.get_text()):
            for part in t.get_text().split(","):
                a, _, b = part.partition("\u2013")
                numbered.update(range(int(a), int(b or a) + 1))
    assert numbered == set(range(1, len(sol.details["iterates"]) + 1)), "every evaluation still numbered"
    fig = Figure(figsize=(5, 4), dpi=100)
    FigureCanvasAgg(fig)
    ax, _ = plot_arrival_curves(preset("rear-center"), plan(preset("rear-center")), ax=fig.add_subplot())
    (box,) = ax.texts
    assert box.get_text().startswith("optimal") and (box.get_horizontalalignment(), box.get_verticalalignment()) == _labels._CATCH_OFFSET[2:]
    fig.savefig(tmp_path / "small.png")
    path = tmp_path / "p.png"
    assert save_scenario_plot(preset("front-center"), path).found
    assert path.read_bytes().startswith(b"\x89PNG")


def test_adjusttext_is_imported_without_pyplot(tmp_path):
    """adjustText imports pyplot at import time; the plot must not (the backend is left alone),
    and pyplot imported later is the one adjustText uses."""
    pytest.importorskip("adjustText")
    code = (
        "import sys\n"
        "from intercept import Scenario\n"
        "from intercept.plotting import save_scenario_plot\n"
        f"save_scenario_plot(Scenario.preset('front-begin'), {str(tmp_path / 'p.png')!r})\n"
        "print('adjustText' in sys.modules, 'matplotlib.pyplot' in sys.modules)\n"
        "import matplotlib.pyplot as plt, adjustText\n"
        "print(adjustText.plt.figure is plt.figure)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "False", "True"]


def test_labels_of_different_sizes_are_not_swapped(monkeypatch):
    """adjustText >= 1.3 swaps two labels whose leaders cross after its last overlap check; from
    these starts the catch's box would land on the star, where the small "1,2" was."""
    pytest.importorskip("adjustText")
    monkeypatch.setattr(_labels, "_CATCH_OFFSET", (18, -18, "left", "top"))
    monkeypatch.setattr(_labels, "_NUMBER_OFFSET", (4, 4, "left", "bottom"))
    fig, ax, _ = _draw("front-center", "improved", (7, 4.5), 70)
    star = _star(ax)
    for t, box in _labels_of(ax):
        assert not _overlap(box, star), f"{t.get_text()!r} covers the star"
