"""Regenerate the shipped scenario presets in models/scenarios/ (run from the repository root).

Every preset uses the shipped UR5 and the same belt: a line 0.45 m in front of the base (the arm
faces -x at joint zero), running in +y, tracking window s in [-0.4, 0.4] m, grasp 0.1 m above the
belt. The paper's cases (Fig. 5) keep the start configuration's IK branch (``"branch": "start"``);
``rear-center-any-branch`` lets the planner pick any branch. Start poses are computed here by IK (tool pointing down, 0.15 m above the belt), rounded,
and written into the files, so loading a preset does no set-up IK beyond the planner's own.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from intercept.models.ik import solve_pose
from intercept.models.robot import Robot

OUT = Path(__file__).resolve().parent.parent / "models" / "scenarios"
ROBOT = Robot.preset("ur5")
X_BELT = -0.45
CONVEYOR = {"origin": [X_BELT, 0.0, 0.0], "direction": [0.0, 1.0, 0.0], "window": [-0.4, 0.4], "grasp_height": 0.1}
START_HEIGHT = 0.15
SEED = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])


def start_pose(x: float, y: float, base_turn: float = 0.0) -> list[float]:
    R = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    seed = SEED + np.array([base_turn, 0, 0, 0, 0, base_turn])
    q, ok, err, _ = solve_pose(ROBOT, pin.SE3(R, np.array([x, y, START_HEIGHT])), seed, max_iter=300)
    if not ok:
        raise RuntimeError(f"no start pose at {(x, y)}: error {err}")
    return [round(float(v), 4) for v in q]


def preset(name, description, q0, speed, s_detect, t_detect=0.0, t_now=0.0, swivel="any", branch="start"):
    return {
        "name": name,
        "description": description,
        "robot": "ur5",
        "q0": q0,
        "t_now": t_now,
        "conveyor": dict(CONVEYOR, speed=speed),
        "object": {"s_detect": s_detect, "t_detect": t_detect},
        "swivel": swivel,
        "branch": branch,
        "timing": "trapezoid",
    }


def main() -> None:
    begin = start_pose(X_BELT, -0.42)
    center = start_pose(X_BELT, 0.0)
    end = start_pose(X_BELT, 0.42)
    rear = start_pose(-X_BELT, 0.0, math.pi)
    presets = [
        preset("front-begin", "tool above the window's start: t_r increasing (paper Fig. 4a/5a)", begin, 0.5, -0.8, 0.0, 1.0),
        preset("front-center", "tool above the window's centre: t_r parabolic, left branch (Fig. 4b/5b)", center, 0.8, -0.6),
        preset("front-end", "tool above the window's end: t_r decreasing (Fig. 4c/5c)", end, 0.5, -0.6),
        preset("rear-center", "tool behind the robot: two swivel curves, the earlier catch wins (Fig. 4d/5d)", rear, 0.8, -1.2),
        preset("rear-center-cw", "rear start, base forced to turn clockwise (one curve of Fig. 5d)", rear, 0.8, -1.2, swivel="cw"),
        preset("rear-center-ccw", "rear start, base forced to turn counter-clockwise (the other curve of Fig. 5d)", rear, 0.8, -1.2, swivel="ccw"),
        preset("rear-center-any-branch", "rear start, every IK branch: a shoulder-back configuration catches earlier than Fig. 5d's",
               rear, 0.8, -1.2, branch="any"),
        preset("too-fast", "rear start, belt at 1.5 m/s: t_r > t_o everywhere, no solution (Fig. 5e)", rear, 1.5, -0.4),
    ]
    OUT.mkdir(exist_ok=True)
    for p in presets:
        (OUT / f"{p['name']}.json").write_text(json.dumps(p, indent=2) + "\n")
    (OUT / "index.json").write_text(json.dumps({"presets": [p["name"] for p in presets]}, indent=2) + "\n")
    print("wrote", len(presets), "presets to", OUT)


if __name__ == "__main__":
    main()
