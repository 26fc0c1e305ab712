"""Seed small, plausible defects into the model one at a time and see which tests catch them.

Run it on a separate worktree with its own environment, never on a shared checkout:

    git worktree add /tmp/wt22 HEAD
    python -m venv /tmp/venv22 && /tmp/venv22/bin/pip install -e "/tmp/wt22[test]"
    PYTHONPATH= /tmp/venv22/bin/python /tmp/wt22/tools/seed_defects.py --worktree /tmp/wt22 \\
        --python /tmp/venv22/bin/python [--only ID ...] [--tests tests/test_reference.py ...]

For each defect the script replaces one line of ``models/`` (the replacement must match exactly
once, else the defect is reported as stale), runs the tests given (by default the tests of the
independent reference, ``tests/test_reference.py``: none of them is a dense scan of the
library's own t_r), records which failed, and restores the file (``git checkout``). The table
it prints (defect, file, the tests that failed) is the note's table; a defect no test catches
is listed as MISSED.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Defect:
    id: str
    what: str
    path: str
    old: str
    new: str


DEFECTS = [
    Defect("ik-elbow-label", "IK branch: the elbow flag's sign flipped in the branch label (branch='start' keeps the "
           "other elbow)", "models/analytic_ik.py",
           "        if Ae * cos(q[2]) + Be * sin(q[2]) + Ce < 0:\n",
           "        if Ae * cos(q[2]) + Be * sin(q[2]) + Ce > 0:\n"),
    Defect("ik-drop-wrist", "IK branch: solutions with the wrist within 0.3 rad of straight dropped (vectorised path)",
           "models/analytic_ik.py",
           "        keep = ~ls\n",
           "        keep = ~ls & (np.abs(np.sin(np.concatenate([np.asarray(s.Q, dtype=float).reshape(-1, 6)[:, 4] "
           "for s in sols]))) > 0.3)\n"),
    Defect("rep-floor", "2*pi representative: floor instead of round (the representative below the start angle, not "
           "the nearest; scalar trapezoid path)", "models/candidates.py",
           "                    x = v + TWO_PI * round((q0[j] - v) / TWO_PI)\n",
           "                    x = v + TWO_PI * math.floor((q0[j] - v) / TWO_PI)\n"),
    Defect("limit-raw", "joint limits: the raw IK angle checked instead of its shifted representative (scalar "
           "trapezoid path)", "models/candidates.py",
           "                    if x < lo[j] - 1e-12 or x > hi[j] + 1e-12:\n",
           "                    if v < lo[j] - 1e-12 or v > hi[j] + 1e-12:\n"),
    Defect("turn-swap", "turning rule: cw and ccw swapped for a base about +z (scalar trapezoid path)",
           "models/candidates.py",
           "            ccw, cw = (ups, downs) if self._sign > 0 else (downs, ups)\n"
           "            for direction, (exists, base) in",
           "            ccw, cw = (ups, downs) if self._sign < 0 else (downs, ups)\n"
           "            for direction, (exists, base) in"),
    Defect("trap-switch", "trapezoid timing: the triangle/trapezoid switch at v^2 / (2a) instead of v^2 / a",
           "models/arrival.py",
           "        self._v2a = self._v ** 2 / self._a\n",
           "        self._v2a = self._v ** 2 / (2.0 * self._a)\n"),
    Defect("twist-order", "velocity-matched target state: the belt twist as [0; v] (angular first, Pinocchio's "
           "Motion order mistaken)", "models/hold.py",
           "    return np.concatenate([conveyor.direction * conveyor.speed, np.zeros(3)])\n",
           "    return np.concatenate([np.zeros(3), conveyor.direction * conveyor.speed])\n"),
    Defect("track-accel-sign", "velocity-matched target state: the tracking acceleration's sign (J qdd = +dJ/dt qd)",
           "models/hold.py",
           "    return _solve(J, -np.concatenate([a.linear, a.angular]))\n",
           "    return _solve(J, np.concatenate([a.linear, a.angular]))\n"),
    Defect("yaw-sign", "grasp pose: the grasp yaw turned the other way about the vertical", "models/conveyor.py",
           "        x_axis = c * direction + s * np.cross(np.array([0.0, 0.0, 1.0]), direction)\n",
           "        x_axis = c * direction - s * np.cross(np.array([0.0, 0.0, 1.0]), direction)\n"),
    Defect("height-sign", "grasp pose: the grasp height subtracted (the tool below the belt)", "models/conveyor.py",
           "        p[2] += self.grasp_height\n",
           "        p[2] -= self.grasp_height\n"),
    Defect("ruckig-v0", "Ruckig profile: the start velocity dropped (every motion from rest)",
           "models/timing/ruckig_.py",
           "        v0 = self._zeros if v_from is None else self._check_q(\"v_from\", v_from).tolist()\n"
           "        with self._lock:\n",
           "        v0 = self._zeros\n"
           "        with self._lock:\n"),
    Defect("carry-from-rest", "cell carry: the hold's end velocity ignored (the carry timed from rest)",
           "models/cell.py",
           "        return float(law.duration_to_state_within(q_from, place, zero, v_from, robot.q_lower, robot.q_upper))\n",
           "        return float(law.duration(q_from, place))\n"),
    Defect("state-closed-form", "closed-form state-to-state profile: the 1/2 of the peak velocity's square dropped "
           "(vectorised second-order time to a moving state)", "models/timing/state.py",
           "    h = np.sqrt(np.maximum(A * L + 0.5 * (u0 * u0 + uf * uf), 0.0))\n",
           "    h = np.sqrt(np.maximum(A * L + (u0 * u0 + uf * uf), 0.0))\n"),
]


def run(args) -> int:
    wt = Path(args.worktree).resolve()
    rows = []
    for d in DEFECTS:
        if args.only and d.id not in args.only:
            continue
        path = wt / d.path
        text = path.read_text()
        if text.count(d.old) != 1:
            rows.append((d, "STALE (the line to change is not there exactly once)", ""))
            continue
        path.write_text(text.replace(d.old, d.new))
        try:
            cmd = [args.python, "-m", "pytest", *args.tests, "-q", "-p", "no:cacheprovider", "-rf", "--tb=no",
                   "-x" if args.first else "-q"]
            out = subprocess.run(cmd, cwd=wt, capture_output=True, text=True, timeout=args.timeout,
                                 env={"PATH": "/usr/bin:/bin", "PYTHONPATH": "", "HOME": "/tmp"})
            failed = sorted(set(re.findall(r"^FAILED (\S+)", out.stdout, re.M)))
            errors = re.findall(r"^ERROR (\S+)", out.stdout, re.M)
            summary = out.stdout.strip().splitlines()[-1] if out.stdout.strip() else out.stderr[-300:]
            rows.append((d, "caught" if failed or errors else "MISSED", "; ".join(failed + errors) or summary))
        finally:
            subprocess.run(["git", "checkout", "--", d.path], cwd=wt, check=True)
        print(f"{d.id}: {rows[-1][1]}: {rows[-1][2]}", flush=True)
    print("\n| defect | file | seeded | caught by |\n|---|---|---|---|")
    for d, status, tests in rows:
        print(f"| {d.id} | {d.path} | {d.what} | {status}: {tests} |")
    return 0 if all(r[1] == "caught" for r in rows) else 1


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--worktree", required=True, help="a git worktree of the project (never the shared checkout)")
    p.add_argument("--python", default=sys.executable, help="a Python whose 'intercept' is the worktree's")
    p.add_argument("--only", nargs="*", help="defect ids to seed (default: all)")
    p.add_argument("--tests", nargs="*", default=["tests/test_reference.py"], help="test paths or node ids to run")
    p.add_argument("--first", action="store_true", help="stop each run at the first failure (faster)")
    p.add_argument("--timeout", type=float, default=1800.0, help="seconds per defect")
    return run(p.parse_args())


if __name__ == "__main__":
    sys.exit(main())
