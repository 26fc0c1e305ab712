"""Evaluations of t_r per plan, per search method, against scipy's root finders (not a test).

Run:  python benchmarks/bench_search.py [--variants 100] [--seed 8]

The benchmark set: the presets and seeded variants of them (belt speed 0.3-1.5 m/s, detection
point moved, start pose perturbed by up to 0.3 rad per joint, every swivel rule, both timing
laws; tol 1e-4 s). Per method (``newton``, ``improved`` = Algorithm 4.2, ``bisection`` =
Algorithm 4.1), for a plan on a loaded scenario (the arrival table built: the next object's plan)
and for the first plan (the table built by it):

* evaluations of t_r: ``bracket`` (the pieces' ends and the dip searches before a sign-change
  bracket), ``edges`` (exact piece ends located for the first time), ``search`` (inside the
  bracket), ``total`` = every scalar evaluation of the plan (mean and max), and the derivatives
  dt_r/ds beside them (``newton``: one Jacobian each, no IK);
* CPU time of ``plan()`` in units of one ``pinocchio.framesForwardKinematics`` call.

The table of the first plan is one vectorised call over its grid points, reported apart with
its cost in scalar-evaluation equivalents (time of the call / time of one scalar evaluation).

Reference peers: scipy's ``brentq`` and ``toms748`` on the same brackets (the crossings' brackets
taken from the table), stopped at the first point with ``|t_o - t_r| < tol`` like the searches,
the bracket's end values given (not counted), as for the searches.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import pinocchio as pin

from intercept import InterceptError, Scenario, plan, preset_names
from intercept.search.peers import peer_evaluations

METHODS = ("newton", "improved", "bisection")
TOL = 1e-4


def variants(count: int, seed: int) -> list[Scenario]:
    rng = np.random.default_rng(seed)
    names = [n for n in preset_names()]
    out = [Scenario.preset(n) for n in names] + [Scenario.preset(n).replace(timing="ruckig") for n in names]
    k = 0
    while len(out) < len(names) * 2 + count:
        base = Scenario.preset(names[k % len(names)])
        k += 1
        d = base.to_dict()
        d["name"] = f"{base.name}-v{k}"
        d["conveyor"]["speed"] = float(rng.uniform(0.3, 1.5))
        d["object"]["s_detect"] = float(d["object"]["s_detect"] + rng.uniform(-0.4, 0.2))
        d["q0"] = (np.asarray(d["q0"]) + rng.uniform(-0.3, 0.3, len(d["q0"]))).tolist()
        d["swivel"] = str(rng.choice(["any", "cw", "ccw"]))
        d["timing"] = str(rng.choice(["trapezoid", "ruckig"]))
        try:
            out.append(Scenario.from_dict(d))
        except InterceptError:  # a perturbed start outside the limits
            continue
    return out


def fk_unit(robot) -> float:
    model, data = robot.model, robot.model.createData()
    q = pin.neutral(model)
    t0 = time.process_time()
    for _ in range(5000):
        pin.framesForwardKinematics(model, data, q)
    return (time.process_time() - t0) / 5000


def measure(scenarios, first: bool) -> dict:
    rows = {m: [] for m in METHODS}
    for sc in scenarios:
        if not first:
            plan(sc)  # the table and the exact edges this object needs, as after earlier objects
        for m in METHODS:
            s = sc.replace() if not first else Scenario.from_dict(sc.to_dict())
            am = s.arrival_model
            t0 = time.process_time()
            sol = plan(s, method=m, tol=TOL)
            dt = time.process_time() - t0
            d = sol.details
            ph = d.get("iterate_phases", [])
            rows[m].append({
                "name": sc.name, "total": sol.evaluations - d.get("table_evaluations", 0),
                "table": d.get("table_evaluations", 0), "bracket": ph.count("bracket"), "search": ph.count("search"),
                "edges": d.get("edge_evaluations", 0), "derivatives": d.get("derivative_evaluations", 0),
                "time": dt, "found": sol.found, "T": sol.catch_time, "kind": d.get("kind"),
                "bracket_xy": d.get("bracket"), "curve_key": d.get("curve_key"), "scenario": s, "am": am,
                "crossing": d.get("crossing_evaluations", 0),
            })
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", type=int, default=100)
    ap.add_argument("--seed", type=int, default=8)
    ap.add_argument("--quick", action="store_true", help="tiny size (the test suite's run)")
    args = ap.parse_args(argv)
    if args.quick:
        args.variants = 2
    scs = variants(args.variants, args.seed)
    unit = fk_unit(scs[0].robot)
    print(f"{len(scs)} scenarios (presets, presets under Ruckig, {args.variants} seeded variants), tol {TOL:g} s; "
          f"FK unit {unit * 1e6:.2f} us")
    out = {}
    for label, first in (("next object (table built)", False), ("first plan (table built by it)", True)):
        rows = measure(scs, first)
        out[label] = rows
        print(f"\n{label}: evaluations of t_r per plan, mean / max")
        print(f"{'method':10s} {'bracket':>11s} {'edges':>11s} {'search':>11s} {'total':>11s} {'derivs':>8s} "
              f"{'plan() [FK units]':>18s}")
        for m in METHODS:
            r = rows[m]

            def mm(key):
                v = [x[key] for x in r]
                return f"{statistics.mean(v):5.2f}/{max(v):<4d}"

            tm = statistics.median(x["time"] for x in r) / unit
            print(f"{m:10s} {mm('bracket'):>11s} {mm('edges'):>11s} {mm('search'):>11s} {mm('total'):>11s} "
                  f"{statistics.mean(x['derivatives'] for x in r):8.2f} {tm:14.0f} (median)")
        r = rows["newton"]
        groups = {
            "swivel any": [x for x in r if x["scenario"].swivel == "any"],
            "forced swivel (cw/ccw)": [x for x in r if x["scenario"].swivel != "any"],
            "catch at a piece edge (waiting)": [x for x in r if x["kind"] == "waiting"],
            "catch at a crossing": [x for x in r if x["kind"] == "crossing"],
        }
        print("  newton by case: " + "; ".join(
            f"{k} {statistics.mean(x['total'] for x in v):.2f} ({len(v)})" for k, v in groups.items() if v))
        if first:
            tab = [x["table"] for x in rows["improved"]]
            print(f"table: {statistics.mean(tab):.1f} grid points per scenario in one vectorised call (not in the totals)")

    # the reference peers on the crossings' brackets (next-object plans)
    try:
        from scipy.optimize import brentq, toms748
    except ImportError:
        print("\n(scipy not installed: no reference peers; pip install '.[test]')")
        return out
    rows = out["next object (table built)"]
    per = {m: [] for m in METHODS + ("brentq", "toms748")}
    for i, base in enumerate(rows["improved"]):
        if base["kind"] != "crossing" or not base["found"] or base["bracket_xy"] is None:
            continue
        sc = base["scenario"]
        key = tuple(base["curve_key"])
        a, b = base["bracket_xy"]
        c1, c2 = sc.object_line

        def g(x, key=key, c1=c1, c2=c2, sc=sc):
            return c1 * x + c2 - sc.replace().arrival_model.arrival_on(x, key).time

        ga, gb = g(a), g(b)
        for m in METHODS:
            per[m].append(rows[m][i]["crossing"])
        per["brentq"].append(peer_evaluations(brentq, g, a, b, ga, gb, TOL, on_error=-1))
        per["toms748"].append(peer_evaluations(toms748, g, a, b, ga, gb, TOL, on_error=-1))
    n = len(per["brentq"])
    print(f"\nsearch phase on the same {n} crossing brackets (the winning piece's; next-object plans), evaluations mean / max:")
    for m, v in per.items():
        v = [x for x in v if x >= 0]
        if v:
            print(f"  {m:10s} {statistics.mean(v):5.2f} / {max(v)}")
    if per["brentq"]:
        ratio = statistics.mean(per["newton"]) / max(statistics.mean(x for x in per["brentq"] if x >= 0), 1e-9)
        print(f"  newton / brentq = {ratio:.2f}")
    return out


if __name__ == "__main__":
    main()
