"""Speed of the planner in units of one ``pinocchio.framesForwardKinematics`` call (not a test).

Run: ``python benchmarks/bench_plan.py [--repeat N]`` (``--quick`` runs a tiny size, as the test
suite does so this script cannot rot; no test asserts a time).

This machine is shared and noisy, so absolute times drift while ratios hold: every figure is a
median of CPU times (``time.process_time``) and is printed next to its ratio to the unit, one
``framesForwardKinematics`` call on the same robot measured in the same run. Per robot (the
shipped ur5 and irb120) and per scenario:

* ``load``: ``Scenario.from_file`` / ``Scenario.preset`` (URDF parse, closed-form IK built and
  checked against Pinocchio's FK);
* ``t_r``: one evaluation at a new belt point (every IK branch, targets, timing law), scalar;
* ``t_r vec``: per point of one ``robot_arrival_times`` call on 200 points;
* ``first plan``: the first ``plan()`` after loading (load excluded, no cache warm: includes
  building the arrival table);
* ``next object``: ``plan()`` on the loaded scenario with a new object
  (``scenario.replace(obj=...)``: the table and the arrival model with its t_r values are shared;
  the new object needs t_r at new points).

The targets of issue 7 are printed with each line: t_r <= 20 units, first plan <= 700 units,
next object <= 400 units, load <= 3 ms.

A second table sets the catch rules side by side (issue 19), each case under the at-rest rule,
the velocity-matched rule, and the velocity-matched rule with a 0.2 s hold, all in the same run:
the first plan after a load and a further object, as a ratio to the at-rest figure of the same
case (the ur5 presets and two irb120 scenarios; the worst case over them against the targets:
velocity-matched <= 3x / <= 2x, with the hold <= 5x / <= 3x). ``--rules-only`` prints just it.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from intercept import Scenario, plan
from intercept.models import ConveyedObject

ROOT = Path(__file__).resolve().parent.parent
CASES = [  # (label, loader)
    ("ur5 front-center", lambda: Scenario.preset("front-center")),
    ("ur5 rear-center-any-branch", lambda: Scenario.preset("rear-center-any-branch")),
    ("ur5 too-fast", lambda: Scenario.preset("too-fast")),
    ("irb120 irb120-belt", lambda: Scenario.from_file(ROOT / "examples" / "irb120-belt.json")),
]
TARGETS = {"t_r": 20, "first plan": 700, "next object": 400}
RULES = (("at-rest", 0.0), ("velocity-matched", 0.0), ("velocity-matched", 0.2))
RULE_TARGETS = {("velocity-matched", 0.0): (3.0, 2.0), ("velocity-matched", 0.2): (5.0, 3.0)}


def _irb120_rear():
    """irb120-belt with the tool behind the robot (the base turned by pi): two swivel curves."""
    sc = Scenario.from_file(ROOT / "examples" / "irb120-belt.json")
    q0 = np.array(sc.q0, dtype=float)
    q0[0] = np.pi * 0.9
    return sc.replace(q0=q0, name="irb120-belt-rear")


RULE_CASES = [(f"ur5 {name}", (lambda name=name: Scenario.preset(name))) for name in (
    "front-begin", "front-center", "front-end", "rear-center", "rear-center-cw", "rear-center-ccw",
    "rear-center-any-branch", "too-fast")] + [
    ("irb120 irb120-belt", lambda: Scenario.from_file(ROOT / "examples" / "irb120-belt.json")),
    ("irb120 irb120-belt-rear", _irb120_rear),
]


#: Further objects planned after each first plan in the catch-rule table (sub-millisecond each:
#: more of them steady the median on a shared machine).
FURTHER = 10


def measure_rules(label: str, load, repeat: int) -> dict:
    """First plan and further object (CPU medians [s]) of ``load()`` under every rule of
    :data:`RULES`; the objects of the further plans are the same for every rule."""
    out = {"label": label}
    for rule, hold in RULES:
        rng = np.random.default_rng(1)
        firsts, nexts, statuses = [], [], []
        for _ in range(repeat):
            fresh = load().replace(catch=rule, grasp_hold=hold)  # a new robot: nothing cached
            t0 = time.process_time()
            sol = plan(fresh)
            firsts.append(time.process_time() - t0)
            statuses.append(sol.status.value)
            for _ in range(FURTHER):
                obj = ConveyedObject(fresh.obj.s_detect + float(rng.uniform(-0.1, 0.1)), fresh.obj.t_detect + float(rng.uniform(0.0, 0.2)))
                nxt = fresh.replace(obj=obj)
                t0 = time.process_time()
                plan(nxt)
                nexts.append(time.process_time() - t0)
        out[(rule, hold)] = (statuses[0], statuses[0], statistics.median(firsts), statistics.median(nexts))
    return out


def print_rules(rows: list) -> dict:
    """The catch-rule table; returns the worst ratios per rule."""
    print(f"\n{'scenario':28s} {'at-rest first / next':>22s} {'matched first / next':>24s} {'matched+hold 0.2 s first / next':>34s}")
    worst: dict = {k: [0.0, 0.0] for k in RULE_TARGETS}
    for r in rows:
        _, _, f0, n0 = r[RULES[0]]
        cells = [f"{f0 * 1e3:8.2f} ms {n0 * 1e3:7.3f} ms"]
        for key in RULES[1:]:
            status, _, f, n = r[key]
            rf, rn = f / f0, n / n0
            worst[key][0], worst[key][1] = max(worst[key][0], rf), max(worst[key][1], rn)
            cells.append(f"{rf:6.1f}x {rn:5.1f}x ({status[:4]})")
        print(f"{r['label']:28s} {cells[0]:>22s} {cells[1]:>24s} {cells[2]:>34s}")
    for key, (tf, tn) in RULE_TARGETS.items():
        wf, wn = worst[key]
        print(f"worst {key[0]} hold {key[1]:g} s: first plan {wf:.1f}x (target <= {tf:g}x: {'ok' if wf <= tf else 'over'}), "
              f"further object {wn:.1f}x (target <= {tn:g}x: {'ok' if wn <= tn else 'over'})")
    print("ratios: CPU time to the at-rest figure of the same case, this run (medians); status of the first plan in ()")
    return worst


def cpu_median(fn, repeat: int) -> float:
    """Median CPU time of ``fn()`` in [s]."""
    ts = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        ts.append(time.process_time() - t0)
    return statistics.median(ts)


def fk_unit(robot, repeat: int) -> float:
    """CPU time [s] of one framesForwardKinematics call on ``robot`` (median of batches)."""
    model, data = robot.model, robot.model.createData()
    q = pin.neutral(model)
    batch = 2000

    def run():
        for _ in range(batch):
            pin.framesForwardKinematics(model, data, q)

    return cpu_median(run, max(3, repeat // 10)) / batch


def measure(label: str, load, repeat: int) -> dict:
    sc = load()
    unit = fk_unit(sc.robot, repeat)
    rng = np.random.default_rng(0)
    c = sc.conveyor
    xs = iter(rng.uniform(c.s_min, c.s_max, 10 * repeat + 10000))
    t_load = cpu_median(load, max(3, repeat // 4))
    t_r = cpu_median(lambda: sc.robot_arrival_time(next(xs)), 20 * repeat)
    pts = np.linspace(c.s_min, c.s_max, 200)
    t_vec = cpu_median(lambda: sc.replace().robot_arrival_times(pts), max(3, repeat // 4)) / pts.size

    firsts, nexts, evals = [], [], []
    for k in range(repeat):
        fresh = load()
        t0 = time.process_time()
        sol = plan(fresh)
        firsts.append(time.process_time() - t0)
        evals.append(sol.evaluations)
        obj = ConveyedObject(fresh.obj.s_detect + float(rng.uniform(-0.1, 0.1)), fresh.obj.t_detect)
        nxt = fresh.replace(obj=obj)
        t0 = time.process_time()
        sol2 = plan(nxt)
        nexts.append(time.process_time() - t0)
    return dict(label=label, unit=unit, load=t_load, t_r=t_r, t_vec=t_vec, first=statistics.median(firsts),
                next=statistics.median(nexts), evals=int(statistics.median(evals)),
                next_evals=sol2.evaluations, found=sol.found)


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=40, help="repetitions per figure (default 40)")
    ap.add_argument("--quick", action="store_true", help="tiny size (the test suite's run)")
    ap.add_argument("--rules-only", action="store_true", help="only the catch-rule table")
    args = ap.parse_args(argv)
    repeat = 3 if args.quick else max(3, args.repeat)
    rule_rows = [measure_rules(label, load, 1 if args.quick else max(3, repeat // 4))
                 for label, load in (RULE_CASES[:2] if args.quick else RULE_CASES)]
    if args.rules_only:
        print_rules(rule_rows)
        return rule_rows
    rows = [measure(label, load, repeat) for label, load in CASES]
    print(f"{'scenario':28s} {'FK unit':>8s} {'load':>9s} {'t_r':>14s} {'t_r vec/pt':>14s} "
          f"{'first plan':>18s} {'next object':>18s} {'evals':>10s}")
    for r in rows:
        u = r["unit"]

        def f(t, key=None):
            mark = "" if key is None else ("  ok" if t / u <= TARGETS[key] else " >tg")
            return f"{t / u:7.0f} u{mark}"

        print(f"{r['label']:28s} {u * 1e6:6.2f}us {r['load'] * 1e3:6.2f}ms{' ok' if r['load'] <= 3e-3 else ' >3'} "
              f"{f(r['t_r'], 't_r'):>14s} {f(r['t_vec']):>14s} {f(r['first'], 'first plan'):>18s} "
              f"{f(r['next'], 'next object'):>18s} {r['evals']:4d}/{r['next_evals']:<4d}")
    print("units: one pinocchio.framesForwardKinematics call on the same robot, this run (CPU time);"
          " evals: first plan / next object; 'ok' / '>tg': within / over the issue-7 target")
    print_rules(rule_rows)
    return rows


if __name__ == "__main__":
    main()
