"""conveyor-intercept: minimum-time interception of an object on a conveyor belt by a robot arm.

Public face::

    from intercept import Scenario, plan
    sol = plan(Scenario.preset("front-center"))
    print(sol.mode, sol.s, sol.catch_time)

The building blocks of a scenario of one's own (``Robot``, ``Conveyor``, ``ConveyedObject``) are
importable from here too (they live in ``intercept.models``).

Sub-packages: ``intercept.models`` (robots, belt, IK, timing, scenarios), ``intercept.search``
(the paper's 1-D searches), ``intercept.optim`` (CasADi formulations).
"""

from pathlib import Path as _Path

# In a source checkout the sub-packages live beside this folder (models/, search/, optim/);
# pyproject.toml maps them into this namespace on install. When Python picks up this folder
# directly (interpreter started in the repository root), map them the same way.
_src = _Path(__file__).resolve().parent.parent
if (_src / "pyproject.toml").is_file() and (_src / "models" / "scenario.py").is_file() and str(_src) not in __path__:
    __path__.append(str(_src))
del _Path, _src

from .exceptions import (  # noqa: E402
    ConfigurationOutOfLimits,
    InterceptError,
    InvalidInput,
    InvalidScenario,
    ScenarioFileError,
    SolverNotFound,
    UnknownName,
)
from .models.conveyor import ConveyedObject, Conveyor  # noqa: E402
from .models.robot import Robot  # noqa: E402
from .models.scenario import Scenario, preset_names  # noqa: E402
from .planner import METHODS, assess, plan, search_window  # noqa: E402
from .solution import Mode, PointAssessment, PointMode, Solution, Status  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "ConfigurationOutOfLimits",
    "ConveyedObject",
    "Conveyor",
    "InterceptError",
    "InvalidInput",
    "InvalidScenario",
    "METHODS",
    "Mode",
    "PointAssessment",
    "PointMode",
    "Robot",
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
