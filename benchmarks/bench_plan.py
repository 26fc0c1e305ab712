"""Speed of the paper's searches: median time of one plan() call and of one t_r evaluation.

Run: ``python benchmarks/bench_plan.py`` (not a test; figures depend on the machine).

* ``plan cold``: a scenario loaded from scratch, so the call includes building the IK
  continuation table for the start configuration (done once per robot, belt and q0).
* ``plan warm``: the same robot, belt and q0 (IK table reused) but an empty t_r cache: the cost of
  planning one more object in a running cell.
* ``t_r``: one evaluation at a new belt point (IK solve from the nearest table node + timing law).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from intercept import Scenario, plan, preset_names


def median_ms(fn, repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(ts)


def main() -> None:
    print(f"{'preset':16s} {'method':10s} {'evals':>5s} {'plan cold [ms]':>15s} {'plan warm [ms]':>15s}")
    all_warm = []
    for name in preset_names():
        base = Scenario.preset(name)
        for method in ("improved", "bisection"):
            n = plan(base.replace(), method=method).evaluations
            cold = median_ms(lambda: plan(Scenario.preset(name), method=method), 15)
            warm = median_ms(lambda: plan(base.replace(), method=method), 30)
            all_warm.append(warm)
            print(f"{name:16s} {method:10s} {n:5d} {cold:15.2f} {warm:15.2f}")
    for timing in ("trapezoid", "ruckig"):
        sc = Scenario.preset("front-center").replace(timing=timing)
        rng = np.random.default_rng(0)
        xs = iter(rng.uniform(-0.4, 0.4, 100000))
        t = median_ms(lambda: sc.robot_arrival_time(next(xs)), 2000)
        print(f"t_r evaluation ({timing}): median {1e3 * t:.1f} us")
    print(f"plan warm, median over presets and methods: {statistics.median(all_warm):.2f} ms")


if __name__ == "__main__":
    main()
