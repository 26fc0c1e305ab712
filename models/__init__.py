"""Robotics of conveyor-intercept: robots, conveyor and object, IK, timing laws, scenarios.

Installed as ``intercept.models``.
"""

from .arrival import SWIVEL_DIRECTIONS, ArrivalModel, RobotArrival
from .conveyor import ConveyedObject, Conveyor
from .ik import GraspIK, IKSolution, solve_pose
from .robot import Robot, shipped_robots
from .scenario import Scenario, preset_names
from .timing import TIMING_LAWS, make_timing

__all__ = [
    "ArrivalModel",
    "ConveyedObject",
    "Conveyor",
    "GraspIK",
    "IKSolution",
    "Robot",
    "RobotArrival",
    "Scenario",
    "SWIVEL_DIRECTIONS",
    "TIMING_LAWS",
    "make_timing",
    "preset_names",
    "shipped_robots",
    "solve_pose",
]
