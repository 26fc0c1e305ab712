"""intercept.plotting: the arrival time picture of a scenario, its PNG, and lazy matplotlib."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest

from intercept import InvalidInput, UnknownName, plan

from conftest import fresh, preset

matplotlib = pytest.importorskip("matplotlib")

from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from intercept.plotting import (  # noqa: E402
    arrival_curves,
    plot_scenario,
    plot_top_view,
    save_scenario_plot,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _axes():
    fig = Figure(figsize=(9, 5.5), dpi=100)
    FigureCanvasAgg(fig)
    return fig.add_subplot()


def _comparable(sol) -> dict:
    d = sol.to_dict()
    d.pop("solve_time_s")
    return d


def _numbers(label: str) -> set[int]:
    """``"1,11-13"`` -> {1, 11, 12, 13} (en dash ranges, as the plot writes them)."""
    out: set[int] = set()
    for part in label.split(","):
        if "\u2013" in part:
            a, b = part.split("\u2013")
            out.update(range(int(a), int(b) + 1))
        else:
            out.add(int(part))
    return out


@pytest.mark.parametrize("name", ["front-center", "rear-center", "too-fast"])
def test_save_scenario_plot_writes_a_png(tmp_path, name):
    path = tmp_path / f"{name}.png"
    sol = save_scenario_plot(fresh(name), path)
    data = path.read_bytes()
    assert data.startswith(PNG_SIGNATURE)
    assert len(data) > 20_000, "a picture with curves, labels and legend is not a few bytes"
    img = matplotlib.image.imread(path)
    assert img.shape[0] > 400 and img.shape[1] > 700
    assert float(np.std(img[..., :3])) > 0.05, "the image is not blank"
    assert sol.found == (name != "too-fast")


@pytest.mark.parametrize("method", ["improved", "bisection"])
@pytest.mark.parametrize("name", ["front-center", "rear-center", "too-fast"])
def test_returned_solution_is_plans(tmp_path, name, method):
    expected = _comparable(plan(fresh(name), method=method, tol=1e-5))
    saved = save_scenario_plot(fresh(name), tmp_path / "p.png", method=method, tol=1e-5)
    assert _comparable(saved) == expected
    _, _, drawn = plot_scenario(fresh(name), method, ax=_axes(), tol=1e-5)
    assert _comparable(drawn) == expected


def test_other_formats_follow_the_extension(tmp_path):
    save_scenario_plot(preset("front-end"), tmp_path / "p.svg")
    assert (tmp_path / "p.svg").read_text().lstrip().startswith("<?xml")


def test_two_swivel_curves_and_the_envelope_when_both_directions_reach():
    _, ax, sol = plot_scenario(preset("rear-center"), "improved", ax=_axes())  # the default is newton, as plan()'s
    labels = ax.get_legend_handles_labels()[1]
    assert any(lab.startswith("t_r (cw)") for lab in labels)
    assert any(lab.startswith("t_r (ccw)") for lab in labels)
    assert "t_r used (faster swivel)" in labels
    assert ax.get_legend() is not None
    assert ax.get_xlabel() == "belt coordinate s [m]" and ax.get_ylabel() == "time [s]"
    title = ax.get_title()
    assert "rear-center" in title and "improved" in title and f"{sol.evaluations} evaluations" in title
    assert "optimal" in title


def test_one_curve_when_the_swivel_is_forced():
    _, ax, _ = plot_scenario(preset("rear-center-cw"), ax=_axes(), legend=False)
    labels = ax.get_legend_handles_labels()[1]
    assert "t_r" in labels and not any(lab.startswith("t_r (") for lab in labels)
    assert ax.get_legend() is None
    assert "swivel cw only" in ax.get_title()


def test_no_solution_is_said_in_title_and_box():
    _, ax, sol = plot_scenario(preset("too-fast"), ax=_axes())
    assert not sol.found
    assert "no solution" in ax.get_title()
    assert any(t.get_text().startswith("no solution") for t in ax.texts)


@pytest.mark.parametrize("name", ["front-begin", "front-center", "rear-center", "too-fast"])
def test_every_evaluation_is_marked_and_numbered(name):
    _, ax, sol = plot_scenario(fresh(name), "improved", ax=_axes())  # the default is newton, as plan()'s
    iterates = sol.details["iterates"]
    d = sol.details
    n_bracket = d["iterate_phases"].count("bracket")
    assert len(iterates) + d["table_evaluations"] + d["edge_evaluations"] == sol.evaluations
    table, _ = fresh(name).arrival_model.table()
    ticks = [line for line in ax.get_lines() if line.get_label().startswith("table nodes")]
    assert len(ticks) == 1 and len(ticks[0].get_xdata()) == int(np.sum(np.isfinite(
        np.min(np.vstack(list(table.durations.values())), axis=0))))
    by_label = {line.get_label(): line for line in ax.get_lines()}
    probes = [line for lab, line in by_label.items() if lab.startswith("bracket-phase")]
    search = [line for lab, line in by_label.items() if lab.startswith("search-phase")]
    meeting = [line for lab, line in by_label.items() if lab.startswith("meeting steps")]
    n_meeting = d["iterate_phases"].count("meeting")
    assert n_meeting == d.get("meeting_evaluations", 0)
    assert sum(len(line.get_xdata()) for line in probes) == n_bracket
    assert sum(len(line.get_xdata()) for line in search) == len(iterates) - n_bracket - n_meeting
    assert sum(len(line.get_xdata()) for line in meeting) == n_meeting
    numbers: set[int] = set()
    for text in ax.texts:
        if re.fullmatch(r"[0-9,\u2013]+", text.get_text()):
            got = _numbers(text.get_text())
            assert not numbers & got, "each evaluation is numbered once"
            numbers |= got
    assert numbers == set(range(1, len(iterates) + 1))


def test_no_infinite_values_reach_the_axes():
    """rear-center-ccw is unreachable on part of the window: gaps, not infinite lines."""
    _, ax, _ = plot_scenario(preset("rear-center-ccw"), ax=_axes())
    lo, hi = ax.get_ylim()
    assert np.isfinite(lo) and np.isfinite(hi) and hi - lo < 5.0
    assert "t_r = \u221e (unreachable)" in ax.get_legend_handles_labels()[1]


def test_arrival_curves_sample_the_planners_functions():
    sc = preset("rear-center")
    c = arrival_curves(sc, samples=21)
    assert c.s[0] == sc.conveyor.s_min and c.s[-1] == sc.conveyor.s_max and len(c.s) == 21
    assert c.t_r[5] == sc.robot_arrival_time(c.s[5])
    assert c.t_o[5] == sc.object_arrival_time(c.s[5])
    assert set(c.per_swivel) == {"cw", "ccw"}
    np.testing.assert_array_equal(c.t_r, np.minimum(c.per_swivel["cw"], c.per_swivel["ccw"]))
    assert not arrival_curves(preset("rear-center-cw"), samples=5).per_swivel
    with pytest.raises(InvalidInput, match="samples"):
        arrival_curves(sc, samples=1)


def test_top_view_draws_the_chain_to_the_tool():
    sc = preset("front-center")
    ax = plot_top_view(sc, ax=_axes(), solution=plan(sc))
    arm = next(line for line in ax.get_lines() if line.get_label() == "arm at q0")
    tool = sc.robot.tool_position(sc.q0)
    np.testing.assert_allclose(arm.get_xydata()[-1], tool[:2])
    np.testing.assert_allclose(arm.get_xydata()[0], [0.0, 0.0])
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"


def test_bad_arguments(tmp_path):
    with pytest.raises(UnknownName):
        save_scenario_plot(preset("front-center"), tmp_path / "p.png", method="golden")
    with pytest.raises(InvalidInput, match="tol"):
        plot_scenario(preset("front-center"), ax=_axes(), tol=0)
    with pytest.raises(InvalidInput, match="does not exist"):
        save_scenario_plot(preset("front-center"), tmp_path / "missing" / "p.png")


def _run(code: str, cwd) -> str:
    r = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_import_intercept_does_not_import_matplotlib(tmp_path):
    out = _run("import sys, intercept, intercept.plotting; print('matplotlib' in sys.modules)", tmp_path)
    assert out == "False"


def test_saving_uses_no_pyplot_and_leaves_the_backend_alone(tmp_path):
    code = (
        "import sys\n"
        "from intercept import Scenario\n"
        "from intercept.plotting import save_scenario_plot\n"
        f"save_scenario_plot(Scenario.preset('front-center'), {str(tmp_path / 'p.png')!r})\n"
        "print('matplotlib' in sys.modules, 'matplotlib.pyplot' in sys.modules)\n"
    )
    assert _run(code, tmp_path) == "True False"
    assert (tmp_path / "p.png").read_bytes().startswith(PNG_SIGNATURE)


def test_the_title_names_robot_belt_speed_timing_law_and_branch_rule():
    sc = preset("front-begin").replace(timing="ruckig")
    fig = Figure()
    ax = fig.add_subplot()
    plot_scenario(sc, "improved", ax=ax)
    title = ax.get_title()
    assert "ur5" in title and "0.5 m/s" in title and "ruckig timing" in title and "start branch" in title
    labels = [h.get_label() for h in ax.get_children() if hasattr(h, "get_label")]
    assert any(lab.startswith("not searched: the object has passed it by t_now") for lab in labels)


def test_labels_stay_readable():
    from intercept.plotting import _fmt_m, _number_ranges

    assert _number_ranges([1, 2, 3, 5]) == "1\u20133,5"
    assert _number_ranges([2, 17, 19, 21, 22, 23, 25, 30]) == "2\u201330 (8)"  # a heap, summarised
    assert _fmt_m(-0.001) == "0.00" and _fmt_m(-0.1234) == "-0.12"
    sc = preset("front-begin")
    fig = Figure()
    ax = fig.add_subplot()
    _, _, sol = plot_scenario(sc, "improved", ax=ax)
    labels = [h.get_label() for h in ax.get_lines()]
    want = f"searched window [{sol.window[0]:.4f}, {sol.window[1]:.4f}] m"  # as the CLI prints it
    assert want in labels
