"""The ``optimal`` policy's sequence search (``intercept.search.sequence``) against an exhaustive
enumeration of pick orders written here: on random monotone finish functions, and on seeded
one-shot batches of up to 7 objects of a real cell (the pick models' cycle ends)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from intercept import Scenario
from intercept.models.conveyor import ConveyedObject
from intercept.search.sequence import best_sequence, greedy_sequence
from intercept.stream import ModelCache, simulate


def enumerate_orders(finish, start, first=None):
    """Every ordered subset: the most items, then the earliest finish (this test's reference)."""
    best_n, best_t = 0, float(start)
    for k in range(1, len(finish) + 1):
        for order in itertools.permutations(range(len(finish)), k):
            t = float(start)
            for j, i in enumerate(order):
                t = (first if j == 0 and first is not None else finish)[i](t)
                if t == math.inf:
                    break
            if t < math.inf and (k > best_n or t < best_t):
                best_n, best_t = k, t
    return best_n, best_t


def _step_functions(rng, n, steps=5):
    """Monotone finish functions like a pick model's: admissible from t <= g_k, ending at f_k."""
    out, deadlines = [], []
    for _ in range(n):
        g = rng.uniform(0.0, 3.0, steps)
        f = g + rng.uniform(0.2, 1.2, steps)
        pairs = list(zip(g.tolist(), f.tolist()))

        def fn(t, pairs=pairs):
            return min((max(fk, t) for gk, fk in pairs if gk >= t), default=math.inf)

        out.append(fn)
        deadlines.append(float(g.max()))
    return out, deadlines


def _replay(finish, order, start, first=None):
    t = start
    for j, i in enumerate(order):
        t = (first if j == 0 and first is not None else finish)[i](t)
    return t


def test_best_sequence_equals_the_enumeration_on_random_monotone_functions():
    rng = np.random.default_rng(11)
    for trial in range(150):
        n = int(rng.integers(0, 8))
        fns, dl = _step_functions(rng, n)
        first = None
        if trial % 3 == 0:
            first, _ = _step_functions(rng, n)
        res = best_sequence(fns, 0.0, dl if trial % 2 else None, first)
        count, t_end = enumerate_orders(fns, 0.0, first)
        assert res.count == count and res.finish == pytest.approx(t_end, abs=1e-12), trial
        assert len(set(res.order)) == res.count
        assert _replay(fns, res.order, 0.0, first) == pytest.approx(res.finish, abs=1e-12)
        g = greedy_sequence(fns, 0.0, first)
        assert (res.count, -res.finish) >= (g.count, -g.finish - 1e-12)


def test_best_sequence_evaluation_counts():
    """Regression guard on the work: ten items of which every set is feasible cost at most
    2^10 * 10 evaluations (the Held-Karp bound), a greedy run included; deadlines prune."""
    fns = [lambda t, i=i: t + 0.1 + 0.01 * i for i in range(10)]
    res = best_sequence(fns, 0.0)
    assert res.count == 10 and res.evaluations <= 1024 * 10 + 55
    rng = np.random.default_rng(5)
    fns, dl = _step_functions(rng, 10)
    with_dl, without = best_sequence(fns, 0.0, dl), best_sequence(fns, 0.0)
    assert (with_dl.count, with_dl.finish) == (without.count, without.finish)
    assert with_dl.evaluations < without.evaluations


def _batch(sc: Scenario, rng, n: int):
    """``n`` objects already detected at t = 0, spread along the belt before and in the window
    (0.5 s of belt travel per object: more than the robot can pick, so the order matters) and
    across it (offsets within +-0.12 m)."""
    c = sc.conveyor
    s = np.sort(rng.uniform(c.s_min - 0.5 * n * c.speed, c.s_min + 0.2 * (c.s_max - c.s_min), n))
    off = rng.uniform(-0.12, 0.12, n)
    return [ConveyedObject(float(x), 0.0, float(w), 0.0, i) for i, (x, w) in enumerate(zip(s, off))]


def _search_against_the_enumeration(sc, cache, objs, trial):
    """The pick models' cycle ends of ``objs`` (a decision's view from the place at t_now) and
    the search's best sequence over them, asserted equal to the enumeration: ``(fns, result)``."""
    c1 = 1.0 / sc.conveyor.speed
    models = [cache.get("place", o) for o in objs]
    c2s = [o.t_detect - o.s_detect * c1 for o in objs]
    fns = [(lambda t, m=m, c2=c2: m.finish(c2, t)) for m, c2 in zip(models, c2s)]
    res = best_sequence(fns, sc.t_now, [m.latest_start(c2) for m, c2 in zip(models, c2s)])
    count, t_end = enumerate_orders(fns, sc.t_now)
    assert (res.count, res.finish) == (count, pytest.approx(t_end, abs=1e-12)), trial
    return fns, res


@pytest.mark.parametrize("name", ["front-center", "irb120"])
def test_optimal_equals_the_enumeration_on_one_shot_batches(name):
    """Seeded one-shot batches of 2 to 7 objects, the robot at the place: the search's count
    and finish equal the enumeration's over the same cycle ends (the pick models' own, a
    decision's view), and the simulated optimal policy, re-planning after each refined pick,
    picks at least that many and at least as many as every greedy policy."""
    from pathlib import Path

    if name == "irb120":
        sc = Scenario.from_file(Path(__file__).resolve().parent.parent / "examples" / "irb120-belt.json")
    else:
        sc = Scenario.preset(name)
    rng = np.random.default_rng(2020)
    cache = ModelCache(sc)
    gains = 0
    for trial in range(10):
        n = 2 + trial % 6
        objs = _batch(sc, rng, n)
        count = _search_against_the_enumeration(sc, cache, objs, trial)[1].count
        runs = {p: simulate(sc, objs, policy=p, horizon=7, cache=cache) for p in ("fifo", "spt", "cycle", "optimal")}
        got = runs["optimal"].summary["picked"]
        assert got >= count
        assert got >= max(runs[p].summary["picked"] for p in ("fifo", "spt", "cycle"))
        gains += got > runs["fifo"].summary["picked"]
    assert gains >= 1  # the batches are not all trivial


def _greedy_count(finish, start):
    """Picks of the greedy order (this test's own): always the item that finishes first."""
    left, t, n = set(range(len(finish))), float(start), 0
    while left:
        t_next, i = min((finish[i](t), i) for i in left)
        if t_next == math.inf:
            break
        left.discard(i)
        t, n = t_next, n + 1
    return n


def test_on_a_slow_belt_with_varied_grasp_yaws_the_exact_sequence_picks_more_than_the_greedy():
    """Where sequencing pays: on a belt at 0.2 m/s the window (0.8 m) holds several cycles and
    grasp yaws within +-pi/2 make the cycles differ, so taking the object whose cycle ends first
    can lose one whose window closes during that cycle. On seeded one-shot batches of 7 objects
    the search equals the enumeration, never picks fewer than the greedy order and picks more in
    some; and where it does, the simulated optimal policy picks more than the cycle policy."""
    import dataclasses

    base = Scenario.preset("front-center")
    sc = base.replace(conveyor=dataclasses.replace(base.conveyor, speed=0.2))
    cache = ModelCache(sc)
    rng = np.random.default_rng(7)
    more = simulated_more = 0
    for trial in range(16):
        n = 7
        objs = [ConveyedObject(float(s), 0.0, float(w), float(y), i) for i, (s, w, y) in enumerate(zip(
            np.sort(rng.uniform(sc.conveyor.s_min - 0.6, sc.conveyor.s_min, n)),
            rng.uniform(-0.15, 0.15, n), rng.uniform(-0.5 * math.pi, 0.5 * math.pi, n)))]
        fns, res = _search_against_the_enumeration(sc, cache, objs, trial)
        greedy = _greedy_count(fns, sc.t_now)
        assert greedy == greedy_sequence(fns, sc.t_now).count
        assert res.count >= greedy
        if res.count > greedy:
            more += 1
            runs = {p: simulate(sc, objs, policy=p, horizon=7, cache=cache) for p in ("cycle", "optimal")}
            simulated_more += runs["optimal"].summary["picked"] > runs["cycle"].summary["picked"]
    assert more >= 4 and simulated_more >= 3, (more, simulated_more)  # 7 and 6 of the 16 when written
