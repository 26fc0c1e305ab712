"""conveyor-intercept: minimum-time interception of an object on a conveyor belt by a robot arm.

Public face::

    from intercept import Scenario, plan
    sol = plan(Scenario.preset("front-center"))
    print(sol.mode, sol.s, sol.catch_time)

Sub-packages: ``intercept.models`` (robots, belt, IK, timing, scenarios), ``intercept.search``
(the paper's 1-D searches), ``intercept.optim`` (CasADi formulations).
"""

from .exceptions import (
    ConfigurationOutOfLimits,
    InterceptError,
    InvalidInput,
    InvalidScenario,
    ScenarioFileError,
    SolverNotFound,
    UnknownName,
)
from .models.scenario import Scenario, preset_names
from .planner import METHODS, assess, plan, search_window
from .solution import Mode, PointAssessment, PointMode, Solution, Status

__version__ = "0.1.0"

__all__ = [
    "ConfigurationOutOfLimits",
    "InterceptError",
    "InvalidInput",
    "InvalidScenario",
    "METHODS",
    "Mode",
    "PointAssessment",
    "PointMode",
    "Scenario",
    "ScenarioFileError",
    "Solution",
    "SolverNotFound",
    "Status",
    "UnknownName",
    "__version__",
    "assess",
    "plan",
    "preset_names",
    "search_window",
]
