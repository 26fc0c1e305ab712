"""Seeded random scenarios checked against a dense scan of t_r and t_o (a release check, not a test).

Run: ``python tools/fuzz_dense.py SEED COUNT`` (e.g. ``python tools/fuzz_dense.py 0 500``). Each scenario (ur5 or
irb120, a belt anywhere around the robot, start poses at or near joint limits, every swivel and branch rule) is
planned and compared with a 4000-point scan of the window: the answer must not be later than the first admissible
scan point (beyond the spacing and tol), must lie in the window, be admissible, within the limits, and scalar and
vectorised t_r must agree. Failing scenarios are printed as JSON, ready for ``Scenario.from_dict``. Written for the
review of the closed-form IK change; 4,000 scenarios gave one late answer (see the README limits).
"""
import json, math, sys, traceback
import numpy as np
import intercept
from intercept import Scenario, plan
from intercept.models.random_scenarios import random_scenario

def gen(rng, k):
    return random_scenario(rng, k)

def check(d, N=4000, tol=1e-4, method="improved"):
    sc = Scenario.from_dict(d)
    sol = plan(sc, method=method, tol=tol)
    c = sc.conveyor
    lo = max(c.s_min, sc.object_position(sc.t_now)); hi = c.s_max
    issues = []
    if lo >= hi:
        if sol.found: issues.append("found but window empty")
        return issues, sol, None
    xs = np.linspace(lo, hi, N)
    tr = sc.robot_arrival_times(xs)
    to = np.array([sc.object_arrival_time(x) for x in xs])
    ok = tr <= to
    first = float(xs[np.argmax(ok)]) if ok.any() else None
    h = xs[1] - xs[0]
    if not sol.found:
        if first is not None:
            issues.append(f"no solution ({sol.message}) but dense admissible at {first} margin {np.max(to-tr)}")
    else:
        if not (c.s_min - 1e-12 <= sol.s <= c.s_max + 1e-12) or sol.s < lo - 1e-9:
            issues.append(f"catch {sol.s} outside window [{lo},{hi}]")
        if first is not None and sol.s > first + h + 1e-9 and sol.catch_time > sc.object_arrival_time(first) + tol:
            issues.append(f"late: planner s={sol.s} t={sol.catch_time} vs dense first {first} t_o={sc.object_arrival_time(first)}")
        if sol.robot_arrival > sol.object_arrival + tol:
            issues.append(f"inadmissible: t_r {sol.robot_arrival} > t_o {sol.object_arrival}")
        tr_s = sc.robot_arrival_time(sol.s)
        if sol.robot_arrival < tr_s - 1e-9:
            issues.append(f"robot_arrival {sol.robot_arrival} < t_r(s) {tr_s}")
        if not sc.robot.within_limits(sol.q, margin=-1e-9):
            issues.append("q outside limits")
        if first is None and sol.mode.value == "optimal":
            # plan found something the dense grid did not: fine if sub-grid
            pass
    # scalar vs vector
    pts = xs[:: max(1, N // 200)]
    sc2 = Scenario.from_dict(d)
    a = np.array([sc2.robot_arrival_time(float(x)) for x in pts])
    b = sc2.robot_arrival_times(pts)
    bad = ~((a == b) | (np.isinf(a) & np.isinf(b)))
    if bad.any():
        i = np.argmax(bad)
        issues.append(f"scalar/vector t_r differ at {pts[i]}: {a[i]} vs {b[i]} ({bad.sum()} pts)")
    return issues, sol, first

if __name__ == "__main__":
    seed0 = int(sys.argv[1]) if len(sys.argv) > 1 else 0
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 200
    rng = np.random.default_rng(seed0)
    fails = 0; found = 0; tot = 0
    for k in range(n):
        d = gen(rng, k)
        try:
            issues, sol, first = check(d)
        except intercept.InterceptError as e:
            if "cannot stop" in str(e): continue
            issues, sol = [f"InterceptError {type(e).__name__}: {e}"], None
        except Exception:
            issues, sol = ["TRACEBACK " + traceback.format_exc()], None
        tot += 1
        if sol is not None and sol.found: found += 1
        if issues:
            fails += 1
            print("FAIL", k, issues)
            print(json.dumps(d))
    print(f"seed {seed0}: {tot} scenarios, {found} found, {fails} failing")
