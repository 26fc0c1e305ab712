"""Seeded random scenarios for verification studies and benchmarks (not used by the planner).

:func:`random_scenario` draws one scenario in the JSON schema of :meth:`Scenario.from_dict`: a
shipped ur5 or irb120, a belt anywhere around the robot (in front, to the side, behind it; near
the base or at the edge of the reach), start poses at or near joint limits, every swivel and
branch rule, belt speeds 0.05-1.5 m/s. The same ``(seed, index)`` always gives the same
scenario, so a reported case is reproducible from its name.
"""

from __future__ import annotations

import math

import numpy as np

from .robot import Robot

__all__ = ["random_scenario", "random_scenarios"]

_REACH = {"ur5": 0.5, "irb120": 0.4}
_ROBOTS: dict = {}


def _robot(name: str) -> Robot:
    if name not in _ROBOTS:
        _ROBOTS[name] = Robot.preset(name)
    return _ROBOTS[name]


def random_scenario(rng: np.random.Generator, k: int, timing: str = "trapezoid") -> dict:
    """Scenario number ``k`` drawn from ``rng``, as a dict (ur5 for even ``k``, irb120 for odd)."""
    robot = ("ur5", "irb120")[k % 2]
    r = _robot(robot)
    reach = _REACH[robot]
    az = rng.uniform(-math.pi, math.pi)
    dist = reach * rng.uniform(0.2, 1.5)
    z = float(rng.uniform(-0.2, 0.4))
    origin = [dist * math.cos(az), dist * math.sin(az), z]
    th = az + math.pi / 2 + rng.choice([0, math.pi]) + rng.uniform(-0.8, 0.8)
    direction = [math.cos(th), math.sin(th), 0.0]
    lo = float(rng.uniform(-0.8, 0.2))
    window = [lo, lo + float(rng.uniform(0.05, 1.2))]
    lo_l = np.maximum(r.q_lower, -2 * math.pi)
    hi_l = np.minimum(r.q_upper, 2 * math.pi)
    q0 = rng.uniform(np.maximum(lo_l, -math.pi * 1.5), np.minimum(hi_l, math.pi * 1.5))
    m = rng.integers(0, 4)
    for j in rng.choice(6, size=m, replace=False):
        eps = float(rng.choice([0.0, 1e-6, 0.01, 0.1]))
        q0[j] = (hi_l[j] - eps) if rng.random() < 0.5 else (lo_l[j] + eps)
    speed = float(rng.uniform(0.05, 1.5))
    t_now = float(rng.uniform(0, 0.5))
    s_detect = float(window[0] - rng.uniform(-0.3, 1.5))
    return {
        "name": f"random-{k}", "robot": robot, "q0": q0.tolist(), "t_now": t_now,
        "conveyor": {"origin": origin, "direction": direction, "speed": speed, "window": window,
                     "grasp_height": float(rng.uniform(0.0, 0.2)), "grasp_yaw": float(rng.uniform(-3.1, 3.1))},
        "object": {"s_detect": s_detect, "t_detect": 0.0},
        "swivel": str(rng.choice(["any", "cw", "ccw"])), "branch": str(rng.choice(["any", "start"])),
        "timing": timing,
    }


def random_scenarios(seed: int, count: int, timing: str = "trapezoid") -> list[dict]:
    """``count`` scenarios of :func:`random_scenario` from ``numpy.random.default_rng(seed)``,
    named ``random-<seed>-<k>``."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        d = random_scenario(rng, k, timing)
        d["name"] = f"random-{seed}-{k}"
        out.append(d)
    return out
