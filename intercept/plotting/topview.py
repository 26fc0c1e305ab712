"""The cell seen from above: belt, tracking window, robot base, the arm's joint chain, the tool."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from intercept.models.scenario import Scenario
from intercept.solution import Solution

from ._common import _C_CATCH, _pyplot

__all__ = ["plot_top_view"]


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
