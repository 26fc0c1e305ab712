"""When can the greedy ``cycle`` rule lose to an exact sequence? Counts the two-object pattern on
random objects of a cell (not a test).

Every cycle starts from the place at rest and an object's cycle end ``E_i(t)`` is non-decreasing
in the start time ``t``, so taking the object whose cycle ends first (B) loses a pick only where
it misses another (A) whose latest start ``L_A`` passes during B's cycle while A then B would
both fit: ``L_A < E_B(t) < E_A(t) <= L_B``. This script draws ``--count`` objects at rest on the
belt at ``t = 0`` (belt coordinates uniform in ``--span``, offsets and yaws uniform in the
spreads), builds their pick models from the place and counts the ordered pairs (both still
catchable at 0) that show the pattern, and how close the others come to it (the largest of the
three inequalities' violations, smallest over the pairs) [s].

``--batches N``: instead, N seeded one-shot batches of ``--batch-size`` objects (belt coordinates
uniform over the 0.6 m before the window, all detected at 0, the robot free at the place): in
how many the exact sequence (``best_sequence``) picks more than the greedy order, and the picks.

Run: ``python benchmarks/sequencing_pairs.py [--speed 0.3] [--count 200]`` or
``python benchmarks/sequencing_pairs.py --speed 0.2 --batches 100``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from intercept import Scenario
from intercept.models.conveyor import ConveyedObject
from intercept.search.sequence import best_sequence, greedy_sequence
from intercept.stream import ModelCache


def pairs(sc: Scenario, count: int, span: tuple, offset_spread: float, yaw_spread: float, seed: int = 1) -> dict:
    c1 = 1.0 / sc.conveyor.speed
    cache = ModelCache(sc, size=count + 1)
    rng = np.random.default_rng(seed)
    objs = [ConveyedObject(float(rng.uniform(*span)), 0.0, offset=float(rng.uniform(-0.5, 0.5) * offset_spread),
                           yaw=float(rng.uniform(-0.5, 0.5) * yaw_spread), id=i) for i in range(count)]
    models = [cache.get("place", o) for o in objs]
    c2 = [o.t_detect - o.s_detect * c1 for o in objs]
    L = [m.latest_start(c) for m, c in zip(models, c2)]
    E = [m.finish(c, 0.0) for m, c in zip(models, c2)]
    live = [i for i in range(count) if L[i] >= 0.0 and math.isfinite(E[i])]
    found, closest, n = 0, math.inf, 0
    for a in live:
        for b in live:
            if a == b:
                continue
            n += 1
            miss = max(E[b] - E[a], L[a] - E[b], E[a] - L[b])  # < 0 on every side: the pattern
            if miss < 0.0:
                found += 1
            else:
                closest = min(closest, miss)
    return {"pairs": n, "pattern": found, "closest_miss_s": closest}


def batches(sc: Scenario, n: int, size: int, offset_spread: float, yaw_spread: float) -> dict:
    c1 = 1.0 / sc.conveyor.speed
    cache = ModelCache(sc, size=size + 1)
    more = greedy_picks = exact_picks = 0
    for seed in range(n):
        rng = np.random.default_rng(seed)
        s0 = sc.conveyor.s_min
        objs = [ConveyedObject(float(x), 0.0, offset=float(w), yaw=float(y), id=i) for i, (x, w, y) in enumerate(zip(
            rng.uniform(s0 - 0.6, s0, size), rng.uniform(-0.5, 0.5, size) * offset_spread,
            rng.uniform(-0.5, 0.5, size) * yaw_spread))]
        models = [cache.get("place", o) for o in objs]
        c2 = [o.t_detect - o.s_detect * c1 for o in objs]
        fns = [(lambda t, m=m, c=c: m.finish(c, t)) for m, c in zip(models, c2)]
        g = greedy_sequence(fns, 0.0)
        b = best_sequence(fns, 0.0, [m.latest_start(c) for m, c in zip(models, c2)])
        more += b.count > g.count
        greedy_picks += g.count
        exact_picks += b.count
    return {"batches": n, "exact_more": more, "greedy_picks": greedy_picks, "exact_picks": exact_picks}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--speed", type=float, default=None, help="belt speed [m/s] (default: the preset's 0.8)")
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--span", default="-1.2,0.3", help="belt coordinates of the objects [m]: LO,HI")
    ap.add_argument("--offset-spread", type=float, default=0.5)
    ap.add_argument("--yaw-spread", type=float, default=math.pi)
    ap.add_argument("--batches", type=int, default=0, metavar="N", help="one-shot batches instead of pairs")
    ap.add_argument("--batch-size", type=int, default=7)
    args = ap.parse_args(argv)
    sc = Scenario.preset("front-center")
    if args.speed is not None:
        sc = sc.replace(conveyor=dataclasses.replace(sc.conveyor, speed=args.speed))
    if args.batches:
        r = batches(sc, args.batches, args.batch_size, args.offset_spread, args.yaw_spread)
        print(f"front-center, belt {sc.conveyor.speed:g} m/s, {r['batches']} batches of {args.batch_size} objects, offsets "
              f"+-{args.offset_spread / 2:g} m, yaws +-{args.yaw_spread / 2:.3g} rad: the exact sequence picks more in "
              f"{r['exact_more']}; picks greedy {r['greedy_picks']}, exact {r['exact_picks']} "
              f"({100 * (r['exact_picks'] / max(1, r['greedy_picks']) - 1):+.1f} %)")
        return r
    lo, hi = (float(x) for x in args.span.split(","))
    r = pairs(sc, args.count, (lo, hi), args.offset_spread, args.yaw_spread)
    print(f"front-center, belt {sc.conveyor.speed:g} m/s, {args.count} objects in [{lo:g}, {hi:g}] m, offsets "
          f"+-{args.offset_spread / 2:g} m, yaws +-{args.yaw_spread / 2:.3g} rad: {r['pattern']} of {r['pairs']} ordered "
          f"pairs show the pattern; the others miss it by {r['closest_miss_s']:.3f} s at least")
    return r


if __name__ == "__main__":
    main()
