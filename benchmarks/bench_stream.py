"""Throughput of a pick-and-place cell on a stream of objects, per policy (not a test).

Run: ``python benchmarks/bench_stream.py`` (the full study: both shipped robots, at rest and
velocity-matched with a 0.2 s hold, Poisson arrivals at 0.5x, 1x and 1.5x of the cell's
saturation rate, 10 seeds x 2,000 objects, the same arrivals for every policy). It takes long on
a shared 2-core machine: ``--quick`` (2 seeds x 300 objects), or ``--seeds N --count N``;
``--tiny`` is what the test suite runs so the script cannot rot.

The cells: ``ur5`` is the preset ``front-center`` (UR5, belt 0.8 m/s, window +-0.4 m), ``irb120``
the example ``examples/irb120-belt.json`` (IRB 120, window +-0.25 m); the place is each
scenario's start pose ``q0`` (above the belt), no release time. Objects are spread across the
belt (``--offset-spread``, default 0.3 m for the UR5, 0.2 m for the IRB 120: offsets uniform in
+-half of it) with grasp yaws uniform in +-0.3 rad, so each object is its own class.

Per cell:

* **saturation rate** mu [objects/s]: the picks per second of the ``cycle`` policy when objects
  never run out (Poisson arrivals at 4 objects per isolated cycle: the approach, hold, carry and
  release of a lone object), measured first;
* per rate factor (0.5, 1, 1.5) x seed: every policy on the same arrivals: picked fraction,
  picks/min; the gains of ``cycle`` and ``optimal`` (horizon 10) over ``fifo`` and ``spt`` (total
  picks over the seeds);
* decision time per policy: the median of the runs' p50 and the largest p99 [ms];
* **cost of a simulated object** (``cycle``, its run's CPU time per object, pick models built
  included: with the spread every object is its own class; the median over the runs) against
  ``plan()`` of a further object on the same scenario (the median of 20 timed after each
  ``cycle`` run, so under the same load as the runs; also 100 before them), and against one
  ``pinocchio.framesForwardKinematics`` call (the FK unit); and the same with every object on
  the belt line (one class, its model built once); and, for comparison, the first plan() of an
  object of a new class (the scenario on its grasp line: its arrival table built, the work a pick
  model repeats per class).

Every policy runs with its own pick models (none decides on IK another policy's run cached).

Han et al.'s aims (RA-L 2020, on a lookup-table robot): at 1.5x saturation ``optimal`` >= 10 %
more picks than ``spt`` and >= 30 % more than ``fifo``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import statistics
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from intercept import Scenario, plan
from intercept.models.cell import object_conveyor
from intercept.models.conveyor import ConveyedObject
from intercept.stream import ModelCache, periodic_arrivals, poisson_arrivals, simulate

ROOT = Path(__file__).resolve().parent.parent
POLICIES = ("fifo", "spt", "cycle", "optimal")
FACTORS = (0.5, 1.0, 1.5)
ROBOTS = {"ur5": (lambda: Scenario.preset("front-center"), 0.3),
          "irb120": (lambda: Scenario.from_file(ROOT / "examples" / "irb120-belt.json"), 0.2)}
RULES = {"at-rest": ("at-rest", 0.0), "matched": ("velocity-matched", 0.2)}


def fk_unit(robot, n: int = 2000) -> float:
    """One framesForwardKinematics call [s] (median of 5 batches)."""
    q = np.asarray(robot.q_lower + robot.q_upper, dtype=float) * 0.5
    model, data = robot.model, robot.model.createData()
    times = []
    for _ in range(5):
        t0 = time.process_time()
        for _ in range(n):
            pin.framesForwardKinematics(model, data, q)
        times.append((time.process_time() - t0) / n)
    return statistics.median(times)


def further_plan_time(sc: Scenario, n: int = 100, seed: int = 0) -> float:
    """Median CPU time [s] of plan() for a further object on the loaded scenario (``seed``: which
    objects; a repeated seed would time plans the arrival model has answered before)."""
    plan(sc)
    rng = np.random.default_rng(seed)
    times = []
    for _ in range(n):
        obj = ConveyedObject(float(sc.obj.s_detect + rng.uniform(-0.2, 0.2)), float(sc.obj.t_detect + rng.uniform(0, 0.3)))
        s2 = sc.replace(obj=obj)
        t0 = time.process_time()
        plan(s2)
        times.append(time.process_time() - t0)
    return statistics.median(times)


def new_class_plan_time(sc: Scenario, spread: float, yaw: float, n: int = 20, seed: int = 0) -> float:
    """Median CPU time [s] of plan() for an object of a new class (its own offset and yaw, drawn as
    the stream's): the scenario on the object's grasp line, its arrival table built (a first plan:
    the work a pick model repeats per class, for comparison)."""
    rng = np.random.default_rng(seed)
    times = []
    for _ in range(n):
        off, y = float(rng.uniform(-0.5, 0.5) * spread), float(rng.uniform(-0.5, 0.5) * yaw)
        s2 = sc.replace(conveyor=object_conveyor(sc.conveyor, off, y))
        t0 = time.process_time()
        plan(s2)
        times.append(time.process_time() - t0)
    return statistics.median(times)


def saturation(sc: Scenario, spread: float, yaw: float, count: int) -> tuple[float, float]:
    """(mu [objects/s], the isolated cycle time [s]): the ``cycle`` policy's pick rate when the
    belt is never empty."""
    iso = simulate(sc, periodic_arrivals(sc, pitch=10.0 * sc.conveyor.speed, count=5, seed=0), policy="cycle")
    # the motions of an isolated cycle, not the wait for the object to come into reach
    t_iso = statistics.median(r["approach_time"] + r["release_end"] - r["catch_time"] for r in iso.picks) if iso.picks else 1.0
    objs = poisson_arrivals(sc, rate=4.0 / t_iso, count=count, seed=10_000, offset_spread=spread, yaw_spread=yaw)
    run = simulate(sc, objs, policy="cycle", progress=False)
    picks = run.picks
    if len(picks) < 2:
        return 1.0 / t_iso, t_iso
    busy = picks[-1]["release_end"] - picks[0]["approach_start"]
    return (len(picks) - 1) / busy, t_iso


def bench_cell(robot: str, rule: str, seeds: int, count: int, spread: float | None, yaw: float, horizon: int,
               factors=FACTORS, log=print, detect: float | None = None, speed: float | None = None) -> dict:
    make, default_spread = ROBOTS[robot]
    catch, hold = RULES[rule]
    sc = make()
    if speed is not None:
        sc = sc.replace(conveyor=dataclasses.replace(sc.conveyor, speed=float(speed)))
    if detect is not None:
        sc = sc.replace(obj=ConveyedObject(float(detect), sc.obj.t_detect))
    if catch != "at-rest":
        sc = sc.replace(catch=catch, grasp_hold=hold)
    spread = default_spread if spread is None else spread
    unit = fk_unit(sc.robot)
    t_plan = further_plan_time(sc)
    mu, t_iso = saturation(sc, spread, yaw, max(60, count // 4))
    log(f"\n== {robot} {rule} ({sc.name}, belt {sc.conveyor.speed:g} m/s, window [{sc.conveyor.s_min:g}, "
        f"{sc.conveyor.s_max:g}] m, detection at {sc.obj.s_detect:g} m, offsets +-{spread / 2:g} m, yaws +-{yaw / 2:g} rad)")
    log(f"   isolated cycle's motions {t_iso:.3f} s; saturation rate mu = {mu:.3f} objects/s ({60 * mu:.1f} picks/min)")
    out = {"robot": robot, "rule": rule, "mu": mu, "t_iso": t_iso, "spread": spread, "fk_unit_s": unit,
           "plan_further_s": t_plan, "rates": {}}
    cost, plans = [], []
    for f in factors:
        rate = f * mu
        tot = {p: {"picked": 0, "objects": 0, "ppm": [], "p50": [], "p99": [], "max": []} for p in POLICIES}
        for seed in range(seeds):
            objs = poisson_arrivals(sc, rate=rate, count=count, seed=seed, offset_spread=spread, yaw_spread=yaw)
            for p in POLICIES:  # each with its own pick models: no policy decides on another's cached IK
                t0 = time.process_time()
                run = simulate(sc, objs, policy=p, horizon=horizon, cache=ModelCache(sc), progress=False)
                wall = time.process_time() - t0
                if p == "cycle":
                    cost.append((wall / count, run.summary["model_time_ms"] * 1e-3 / count))
                    plans.append(further_plan_time(sc, 20, seed=1 + len(plans)))  # new objects, the runs' load
                s = run.summary
                a = tot[p]
                a["picked"] += s["picked"]
                a["objects"] += s["objects"]
                a["ppm"].append(s["picks_per_min"])
                d = s["decision_time_ms"]
                if d["n"]:
                    a["p50"].append(d["p50"])
                    a["p99"].append(d["p99"])
                    a["max"].append(d["max"])
        row = {}
        log(f"   rate {f:g}x mu = {rate:.3f}/s, {seeds} seeds x {count} objects:")
        for p in POLICIES:
            a = tot[p]
            row[p] = {"picked_fraction": a["picked"] / a["objects"], "picks_per_min": statistics.mean(a["ppm"]),
                      "picked": a["picked"], "decision_p50_ms": statistics.median(a["p50"]) if a["p50"] else None,
                      "decision_p99_ms": max(a["p99"]) if a["p99"] else None,
                      "decision_max_ms": max(a["max"]) if a["max"] else None}
            r = row[p]
            log(f"     {p:8s} picked {100 * r['picked_fraction']:5.1f} %  {r['picks_per_min']:6.1f} picks/min  "
                f"decision p50 {r['decision_p50_ms']:.2f} ms, p99 {r['decision_p99_ms']:.2f} ms, max {r['decision_max_ms']:.1f} ms")
        for p in ("cycle", "optimal"):
            g = {b: 100.0 * (row[p]["picked"] / row[b]["picked"] - 1.0) for b in ("fifo", "spt") if row[b]["picked"]}
            row[p]["gain_over_fifo_pct"], row[p]["gain_over_spt_pct"] = g.get("fifo"), g.get("spt")
            log(f"     {p} gains: {g.get('fifo', float('nan')):+.1f} % over fifo, {g.get('spt', float('nan')):+.1f} % over spt")
        best_greedy = max(row[p]["picked"] for p in ("fifo", "spt", "cycle"))
        log(f"     optimal >= best greedy on the seeds' total: {row['optimal']['picked'] >= best_greedy}")
        out["rates"][f] = row
    c = statistics.median(x for x, _ in cost)
    b = statistics.median(y for _, y in cost)
    t_before, t_plan = t_plan, statistics.median(plans)  # the ratio: plans timed between the runs
    # the same stream on the belt line with one grasp yaw: one object class, its model built once
    objs = poisson_arrivals(sc, rate=mu, count=count, seed=0)
    t0 = time.process_time()
    simulate(sc, objs, policy="cycle", cache=ModelCache(sc), progress=False)
    c0 = (time.process_time() - t0) / count
    t_new = new_class_plan_time(sc, spread, yaw)
    out.update(object_cost_s=c, object_model_s=b, object_cost_one_class_s=c0, plan_further_runs_s=t_plan,
               plan_new_class_s=t_new)
    log(f"   a simulated object (cycle, median over the runs): {1e3 * c:.3f} ms = {c / unit:.0f} FK units = {c / t_plan:.1f}x "
        f"a further-object plan() ({1e3 * t_plan:.3f} ms, {t_plan / unit:.0f} FK units, the median of 20 after each "
        f"cycle run; {1e3 * t_before:.3f} ms before the runs), of which its pick model {1e3 * b:.3f} ms "
        f"(every object its own class); all on the belt line (one class): {1e3 * c0:.3f} ms = {c0 / t_plan:.1f}x; "
        f"for comparison a first plan() of a new class (its arrival table built): {1e3 * t_new:.3f} ms, the simulated "
        f"object {c / t_new:.1f}x that")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 seeds x 300 objects")
    ap.add_argument("--tiny", action="store_true", help="1 seed x 30 objects, one cell per robot (the test suite's)")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--count", type=int, default=2000)
    ap.add_argument("--robots", default="ur5,irb120")
    ap.add_argument("--rules", default="at-rest,matched")
    ap.add_argument("--offset-spread", type=float, default=None, help="offsets uniform in +-W/2 m (default per robot)")
    ap.add_argument("--yaw-spread", type=float, default=0.6)
    ap.add_argument("--horizon", type=int, default=10)
    ap.add_argument("--detect", type=float, default=None, metavar="S",
                    help="detection point [m] (default: the scenario's): further upstream, the policies see more objects")
    ap.add_argument("--speed", type=float, default=None, metavar="V",
                    help="belt speed [m/s] (default: the scenario's): slower, the window holds more cycles")
    ap.add_argument("--json", default=None, metavar="OUT.json", help="write the figures as JSON")
    args = ap.parse_args(argv)
    seeds, count = args.seeds, args.count
    rules = args.rules.split(",")
    factors = FACTORS
    if args.quick:
        seeds, count = 2, 300
    if args.tiny:
        seeds, count, rules, factors = 1, 30, ["at-rest"], (1.5,)
    print(f"bench_stream: {seeds} seeds x {count} objects per rate, horizon {args.horizon}, CPU times")
    results = [bench_cell(r, rule, seeds, count, args.offset_spread, args.yaw_spread, args.horizon, factors,
                          detect=args.detect, speed=args.speed)
               for r in args.robots.split(",") for rule in rules]
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float))
    return results


if __name__ == "__main__":
    main()
