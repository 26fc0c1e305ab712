"""The catch's joint trajectory: q, qd and qdd of every joint against their limits."""

from __future__ import annotations

import numpy as np

from intercept.exceptions import InvalidInput
from intercept.models.scenario import Scenario
from intercept.planner import plan
from intercept.solution import Solution

from ._common import _agg_figure, _output_path, _save

__all__ = ["plot_joint_trajectory", "save_joint_plot"]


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
        events = getattr(trajectory, "events", {})
        for start, end, colour in ((t[0], events.get("approach_start"), "0.5"),  # the exact instants
                                   (trajectory.catch, events.get("hold_end"), "tab:green")):
            if end is not None and end > start:
                ax.axvspan(float(start), float(end), color=colour, alpha=0.15, lw=0)
        ax.set_ylabel(f"{label} [{unit}]")
        ax.grid(True, lw=0.3, alpha=0.5)
    axes[0].legend(fontsize=8, ncol=min(len(names), 6), loc="upper center", bbox_to_anchor=(0.5, 1.25), frameon=False)
    axes[-1].set_xlabel("t [s]  (grey: waiting at the target or the start; green: following the belt; dashed: joint limits)")
    rule = ""
    if "hold_end" in getattr(trajectory, "events", {}):
        rule = f", moving with the belt, hold {trajectory.events['hold_end'] - trajectory.catch:.3g} s"
    axes[0].set_title(f"{robot.name}: {trajectory.timing} approach{rule}, arrival {trajectory.arrival:.4f} s, "
                      f"catch {trajectory.catch:.4f} s, dt {1e3 * trajectory.dt:g} ms", fontsize=10, pad=28)
    return axes


def save_joint_plot(scenario: Scenario, path, dt: float = 0.004, *, metadata: dict | None = None) -> Solution:
    """Plan the catch and write the joint trajectory's picture (:func:`plot_joint_trajectory`).
    ``metadata``: text written into the file (matplotlib's ``savefig(metadata=...)``, e.g.
    ``{"Description": ...}`` in a PNG)."""
    path = _output_path(path)
    solution = plan(scenario)
    if not solution.found:
        raise InvalidInput(f"no catch, so no joint trajectory to draw: {solution.message}")
    fig = _agg_figure(figsize=(10, 8), dpi=110)
    plot_joint_trajectory(solution.trajectory(dt), scenario.robot, axes=fig.subplots(3, 1, sharex=True))
    _save(fig, path, metadata)
    return solution
