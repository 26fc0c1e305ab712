"""Speed and agreement of the NLP back end (not a test).

Run:  python benchmarks/bench_optim.py [--repeat 20] [--random 400] [--seed 1]

1. Speed, in units of one ``pinocchio.framesForwardKinematics`` call on the same robot measured in
   the same run (CPU time, medians; this machine is shared and noisy, ratios hold): per robot,
   formulation and back end, the first ``plan(method="casadi")`` call (it builds the NLP) and
   then a whole ``plan(method="casadi")`` call with a new object (``scenario.replace(obj=...)``:
   the search's warm start and one NLP solve on the built problem), and the NLP's own share.
   Issue 9's targets: endpoint (fastest back end) <= 4,000 units, trajectory N = 40 (fastest
   back end) <= 25,000 units.
2. Agreement on seeded random scenarios (:func:`intercept.models.random_scenarios`: both shipped
   robots, belts all around them, start poses at joint limits, every swivel and branch rule):
   the endpoint NLP against the improved search, warm ("search") and cold starts, per back end;
   every disagreement is printed with its cause (:func:`intercept.verify.disagreement`).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from intercept import InterceptError, Scenario, plan
from intercept.models import ConveyedObject
from intercept.models.random_scenarios import random_scenarios
from intercept.optim import available_solvers
from intercept.verify import disagreement

ROOT = Path(__file__).resolve().parent.parent
CASES = [
    ("ur5 front-center", lambda: Scenario.preset("front-center")),
    ("ur5 rear-center-any-branch", lambda: Scenario.preset("rear-center-any-branch")),
    ("irb120 irb120-belt", lambda: Scenario.from_file(ROOT / "examples" / "irb120-belt.json")),
]
TARGETS = {"endpoint": 4000, "trajectory": 25000}


def fk_unit(robot) -> float:
    """CPU time [s] of one framesForwardKinematics call on ``robot`` (median of 5 batches), this
    thread's only: once the ipopt plugin is loaded, the OpenBLAS bundled with CasADi spins a
    worker thread for a while, whose CPU ``process_time`` would add to the unit (0.5-0.7 us
    instead of 0.35 here), flattering the row measured first."""
    model, data = robot.model, robot.model.createData()
    q = pin.neutral(model)
    ts = []
    for _ in range(5):
        t0 = time.thread_time()
        for _ in range(2000):
            pin.framesForwardKinematics(model, data, q)
        ts.append((time.thread_time() - t0) / 2000)
    return statistics.median(ts)


def speed(label, load, formulation, solver, N, repeat) -> dict:
    from intercept.optim import cache

    cache.clear()
    sc = load()
    unit = fk_unit(sc.robot)
    t0 = time.process_time()
    first = plan(sc, method="casadi", formulation=formulation, solver=solver, N=N)
    t_first = time.process_time() - t0
    rng = np.random.default_rng(0)
    whole, nlp_only = [], []
    found = 0
    for _ in range(repeat):
        obj = ConveyedObject(sc.obj.s_detect + float(rng.uniform(-0.05, 0.05)), sc.obj.t_detect)
        nxt = sc.replace(obj=obj)
        t0 = time.process_time()
        sol = plan(nxt, method="casadi", formulation=formulation, solver=solver, N=N)
        whole.append(time.process_time() - t0)
        nlp_only.append(sol.details.get("nlp_solve_time_s", 0.0))
        found += sol.found
    return {"label": label, "formulation": formulation, "solver": solver, "unit": unit, "first": t_first,
            "built": first.details.get("nlp_built"), "next": statistics.median(whole),
            "nlp": statistics.median(nlp_only), "found": found, "repeat": repeat}


def agreement(count: int, seed: int, solvers, quiet: bool = False) -> dict:
    """Endpoint NLP vs the improved search on ``count`` seeded random scenarios."""
    combos = [(s, ws) for s in solvers for ws in ("search", "cold")]
    stats = {c: {"agree": 0, "both_none": 0, "disagree": []} for c in combos}
    n = 0
    for d in random_scenarios(seed, count):
        try:
            sc = Scenario.from_dict(d)
            ref = plan(sc)
        except InterceptError:  # e.g. a start state that cannot stop within the limits
            continue
        n += 1
        for solver, ws in combos:
            sol = plan(sc.replace(), method="casadi", solver=solver, warm_start=ws)
            why = disagreement(ref, sol, name=f"{solver}/{ws}")
            st = stats[(solver, ws)]
            if why:
                st["disagree"].append((d["name"], why))
            elif ref.found:
                st["agree"] += 1
            else:
                st["both_none"] += 1
    return {"n": n, "stats": stats}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=20, help="new objects per speed figure")
    ap.add_argument("--random", type=int, default=400, help="seeded random scenarios for the agreement table")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--N", type=int, default=40, help="trajectory intervals")
    ap.add_argument("--quick", action="store_true", help="tiny size (the test suite's run)")
    args = ap.parse_args(argv)
    solvers = available_solvers()
    cases, formulations = CASES, ("endpoint", "trajectory")
    if args.quick:
        args.repeat, args.random, args.N = 2, 2, 6
        cases = CASES[:1]
    print("median time [FK units] of plan(method='casadi') with a new object, after a first call that builds "
          f"(trajectory N = {args.N}); CPU time")
    print(f"{'scenario':28s} {'formulation':11s} {'solver':9s} {'FK unit':>8s} {'first (build)':>14s} "
          f"{'new object':>12s} {'NLP share':>10s}  target")
    rows = []
    for label, load in cases:
        for formulation in formulations:
            for solver in solvers:
                r = speed(label, load, formulation, solver, args.N, args.repeat)
                rows.append(r)
                u = r["unit"]
                target = TARGETS[formulation] if (formulation == "endpoint" or args.N == 40) else None
                mark = "" if target is None else (f"<= {target} ok" if r["next"] / u <= target else f"> {target}")
                print(f"{label:28s} {formulation:11s} {solver:9s} {u * 1e6:6.2f}us {r['first'] / u:12.0f} u "
                      f"{r['next'] / u:10.0f} u {r['nlp'] / u:8.0f} u  {mark}  ({r['found']}/{r['repeat']} found)")
    print("units: one pinocchio.framesForwardKinematics call on the same robot, this run. 'NLP share': the solve "
          "on the built problem (wall clock), the rest is the search's warm start and the checks")

    res = agreement(args.random, args.seed, solvers)
    print(f"\nsuccess rate: endpoint NLP vs the improved search on {res['n']} seeded random scenarios "
          f"(seed {args.seed}; agree = catch times within 1e-3 s, or neither finds a catch)")
    print(f"{'solver':9s} {'start':7s} {'agree':>7s} {'both none':>10s} {'disagree':>9s} {'rate':>8s}")
    for (solver, ws), st in res["stats"].items():
        ok = st["agree"] + st["both_none"]
        rate = ok / res["n"] if res["n"] else float("nan")
        print(f"{solver:9s} {ws:7s} {st['agree']:7d} {st['both_none']:10d} {len(st['disagree']):9d} {100 * rate:7.2f}%")
    for (solver, ws), st in res["stats"].items():
        for name, why in st["disagree"]:
            print(f"  {name}: {why}")
    return rows


if __name__ == "__main__":
    main()
