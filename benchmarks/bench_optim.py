"""Median solve times of each formulation x back end on the presets, cold and warm (not a test).

Run:  python benchmarks/bench_optim.py [--repeat 5] [--random 20]

Prints one table of median NLP times (building + solving, warm-start search excluded) in ms, and
the success rate of each back end over the presets and seeded random variants (belt speed
0.3-1.2 m/s, detection position moved), counted against the search: a run "agrees" if it
succeeds with a catch time within 1e-3 s (endpoint) or 1 % (trajectory) of plan()'s.

A second table separates the solver's own work: the median time of the ``nlpsol`` call alone
(the solver object built once per NLP, outside the timing), which is where the back ends differ
most (building the CasADi derivative functions costs ~30 ms per trajectory NLP for every back
end). For sqp-osqp it times the first SQP run only (no phase 1 / restart).

Every back end in ``available_solvers()`` is measured (ipopt, sqp-osqp and, if the CasADi build
has the plugin, fatrop).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from intercept import Scenario, plan, preset_names
from intercept.optim import available_solvers, solve_rendezvous

FEASIBLE = [p for p in preset_names() if p != "too-fast"]


def random_scenarios(n: int, seed: int = 42) -> list[Scenario]:
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        d = Scenario.preset(FEASIBLE[i % len(FEASIBLE)]).to_dict()
        d["conveyor"]["speed"] = float(rng.uniform(0.3, 1.2))
        d["object"]["s_detect"] = float(d["object"]["s_detect"] + rng.uniform(-0.4, 0.2))
        d["name"] = f"random{i}"
        out.append(Scenario.from_dict(d))
    return out


def solver_call_times(sc: Scenario, formulation: str, solver: str, warm_start: str, N: int, repeat: int) -> list[float]:
    """Times [ms] of the bare ``nlpsol`` call, per swivel direction, the solver built once."""
    import casadi as ca

    from intercept.optim.backends import get_backend
    from intercept.optim.endpoint import build_endpoint
    from intercept.optim.problem import RendezvousProblem
    from intercept.optim.solve import _cold_guess, _directions, _search_guess  # same guesses as solve_rendezvous
    from intercept.optim.trajectory import build_trajectory

    backend = get_backend(solver)
    times = []
    for direction in _directions(sc):
        problem = RendezvousProblem.from_scenario(sc, direction)
        guess = _search_guess(sc, direction) if warm_start == "search" else None
        guess = guess or _cold_guess(sc, problem, direction) or (problem.T_bounds[0], problem.q0.copy())
        if formulation == "endpoint":
            nlp = build_endpoint(problem, *guess)
        else:
            nlp = build_trajectory(problem, *guess, N=N)
        f = ca.nlpsol("bench", backend.plugin, {"x": nlp.x, "f": nlp.f, "g": nlp.g}, backend.options(nlp))
        for _ in range(repeat):
            t0 = time.perf_counter()
            f(x0=nlp.x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
            times.append((time.perf_counter() - t0) * 1e3)
    return times


def main(argv=None) -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--random", type=int, default=20)
    ap.add_argument("--N", type=int, default=40)
    ap.add_argument("--quick", action="store_true", help="tiny size (the test suite's run): one preset, N=6, endpoint only")
    args = ap.parse_args(argv)
    solvers = available_solvers()
    global preset_names, FEASIBLE
    formulations = ("endpoint", "trajectory")
    if args.quick:
        args.repeat, args.random, args.N = 1, 1, 6
        FEASIBLE = ["front-center"]
        preset_names = lambda: ("front-center",)  # noqa: E731
        formulations = ("endpoint",)
    print(f"median time [ms] over presets x {args.repeat} repeats (trajectory N={args.N})")
    print(f"{'formulation':12s} {'solver':10s} {'warm':>10s} {'cold':>10s}")
    for formulation in formulations:
        for solver in solvers:
            row = []
            for ws in ("search", "cold"):
                times = []
                for name in preset_names():
                    sc = Scenario.preset(name)
                    for _ in range(args.repeat):
                        res = solve_rendezvous(sc, formulation=formulation, solver=solver, warm_start=ws, N=args.N)
                        times.append(res.solve_time_s * 1e3)
                row.append(statistics.median(times))
            print(f"{formulation:12s} {solver:10s} {row[0]:10.1f} {row[1]:10.1f}")

    print(f"\nmedian nlpsol call alone [ms] over presets x directions x {args.repeat} repeats (solver built once)")
    print(f"{'formulation':12s} {'solver':10s} {'warm':>10s} {'cold':>10s}")
    for formulation in formulations:
        for solver in solvers:
            row = []
            for ws in ("search", "cold"):
                times = []
                for name in preset_names():
                    times += solver_call_times(Scenario.preset(name), formulation, solver, ws, args.N, args.repeat)
                row.append(statistics.median(times))
            print(f"{formulation:12s} {solver:10s} {row[0]:10.1f} {row[1]:10.1f}")

    print(f"\nsuccess rate over {len(FEASIBLE)} feasible presets + {args.random} seeded random variants (+ too-fast -> infeasible)")
    scenarios = [Scenario.preset(p) for p in FEASIBLE] + random_scenarios(args.random)
    refs = [plan(sc) for sc in scenarios]
    for formulation in formulations:
        for solver in solvers:
            for ws in ("search", "cold"):
                ok = total = 0
                for sc, ref in zip(scenarios, refs):
                    res = solve_rendezvous(sc, formulation=formulation, solver=solver, warm_start=ws, N=args.N)
                    total += 1
                    if not ref.found:
                        ok += (not res.success)
                        continue
                    tol = 1e-3 if formulation == "endpoint" else 0.01 * ref.catch_time
                    ok += bool(res.success and res.catch_time - ref.catch_time < tol and res.catch_time > ref.catch_time - 1e-3)
                inf = solve_rendezvous(Scenario.preset("too-fast"), formulation=formulation, solver=solver, warm_start=ws, N=args.N)
                print(f"{formulation:12s} {solver:10s} {ws:6s} agree {ok}/{total}   too-fast: {inf.status.value}")


if __name__ == "__main__":
    main()
