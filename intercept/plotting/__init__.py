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
* :func:`plot_joint_trajectory`, :func:`save_joint_plot` - the catch's joint trajectory against
  the joint limits;
* :func:`arrival_curves` - the sampled curves themselves (numpy only, no matplotlib).

matplotlib is an optional dependency (``pip install conveyor-intercept[plot]``); it is imported
inside the plotting functions, never when :mod:`intercept` is imported. The labels of the points
are kept off the curves and each other by adjustText (in the same extra); without it they sit
at a fixed offset from their points.

Modules: :mod:`~intercept.plotting.curves` (the sampled curves), :mod:`~intercept.plotting.arrival`
(the arrival time pictures), :mod:`~intercept.plotting.joints`, :mod:`~intercept.plotting.topview`.
"""

# private names that intercept.cli, intercept.verify and the tests import from here: `as` re-exports
from ._common import _output_path as _output_path
from ._common import _pyplot as _pyplot
from .arrival import plot_arrival_curves, plot_scenario, save_scenario_plot
from .curves import ArrivalCurves, arrival_curves
from .curves import _fmt_m as _fmt_m
from .curves import _number_ranges as _number_ranges
from .joints import plot_joint_trajectory, save_joint_plot
from .topview import plot_top_view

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
