"""Which items to take, in which order: the exact sequence over a few items with monotone finish
times (the ``optimal`` policy of a pick-and-place cell, on plain callables).

Item ``i`` started at time ``t`` finishes at ``finish[i](t)`` [s] (``inf``: it can no longer be
taken). Every ``finish[i]`` must be non-decreasing in ``t`` (starting later never ends sooner)
and satisfy ``finish[i](t) >= t``. Taken one after the other from ``start``, a sequence's
items finish at ``t_1 = finish[i_1](start)``, ``t_2 = finish[i_2](t_1)``, ... The best sequence
takes the most items and, among those, finishes first.

Because the finish times are monotone, the earliest finish of a *set* of items taken in the best
order obeys ``F(S) = min_{i in S} finish[i](F(S - {i}))`` (Held-Karp): whichever item comes
last, the others should end as early as possible before it. :func:`best_sequence` builds
``F`` over the sets layer by layer (sets of k items from sets of k - 1), keeps only sets that can
be finished, and prunes a set whose items plus those still takeable after it (by each item's
deadline, if given) cannot reach the size of the greedy sequence's, a lower bound on the answer.
Exact: the same count and finish as enumerating every ordered subset
(:func:`exhaustive_sequence`, for tests), at ``O(2^n n)`` evaluations at worst instead of
``O(e n!)``.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Callable, Sequence

__all__ = ["SequenceResult", "best_sequence", "greedy_sequence", "exhaustive_sequence", "MAX_ITEMS"]

#: Most items :func:`best_sequence` takes (2^20 sets at worst).
MAX_ITEMS = 20


@dataclass(frozen=True)
class SequenceResult:
    """A sequence of items.

    Attributes:
        order: item indices in the order they are taken.
        count: ``len(order)``.
        finish: when the last one finishes [s] (the start time if none is taken).
        evaluations: calls of the finish functions.
        sets: sets of items whose earliest finish was computed (the search's states).
    """

    order: tuple
    count: int
    finish: float
    evaluations: int
    sets: int = 0

    @property
    def first(self) -> int | None:
        """The item to take now (None if none can be taken)."""
        return self.order[0] if self.order else None


def _check(finish, start: float) -> int:
    n = len(finish)
    if n > MAX_ITEMS:
        raise ValueError(f"{n} items: at most {MAX_ITEMS} (2^n sets)")
    if not math.isfinite(start):
        raise ValueError(f"start = {start!r} must be a finite time in s")
    return n


def greedy_sequence(finish: Sequence[Callable[[float], float]], start: float,
                    first: Sequence[Callable[[float], float]] | None = None) -> SequenceResult:
    """Take, again and again, the item that finishes first (ties: the lower index); ``first``
    as for :func:`best_sequence`."""
    n = _check(finish, start)
    left = list(range(n))
    t, order, evals = float(start), [], 0
    while left:
        best, best_t = None, math.inf
        fns = first if (not order and first is not None) else finish
        for i in left:
            e = fns[i](t)
            evals += 1
            if e < best_t:
                best, best_t = i, e
        if best is None:
            break
        order.append(best)
        left.remove(best)
        t = best_t
    return SequenceResult(tuple(order), len(order), t, evals)


def best_sequence(finish: Sequence[Callable[[float], float]], start: float,
                  deadlines: Sequence[float] | None = None,
                  first: Sequence[Callable[[float], float]] | None = None) -> SequenceResult:
    """The sequence that takes the most items, then finishes first (exact, see the module).

    Args:
        finish: per item, its finish time [s] as a function of its start time [s]
            (non-decreasing, ``>= t``; ``inf`` where it can no longer be taken).
        start: when the first item can start [s].
        deadlines: per item, a time [s] after which it cannot start (``finish[i](t) = inf``
            for ``t > deadlines[i]``), used to prune; None: no pruning by deadline.
        first: per item, its finish function when it is taken first (a different start
            state, e.g. a robot's first move); None: ``finish``. (It need not respect
            ``deadlines``.)

    Ties (the same count and finish) go to the sequence found first: sets are extended in
    increasing item order, so lower indices first.
    """
    n = _check(finish, start)
    if deadlines is not None and len(deadlines) != n:
        raise ValueError(f"{len(deadlines)} deadlines for {n} items")
    dl = [math.inf] * n if deadlines is None else [float(d) for d in deadlines]
    greedy = greedy_sequence(finish, start, first)
    evals = greedy.evaluations
    target = greedy.count  # the answer takes at least this many
    layers: list[dict] = [{0: (float(start), -1, 0)}]
    sets = 1
    best_layer = 0
    while True:
        k = len(layers) - 1
        nxt: dict = {}
        fns = first if (k == 0 and first is not None) else finish
        for mask, (t, _, _) in layers[-1].items():
            free = [i for i in range(n) if not mask >> i & 1 and (dl[i] >= t or fns is not finish)]
            if k + len(free) < target:
                continue  # cannot reach the greedy count any more
            for i in free:
                e = fns[i](t)
                evals += 1
                if e == math.inf:
                    continue
                m2 = mask | (1 << i)
                old = nxt.get(m2)
                if old is None or e < old[0]:
                    nxt[m2] = (e, i, mask)
        if not nxt:
            break
        layers.append(nxt)
        sets += len(nxt)
        best_layer = len(layers) - 1
    if best_layer == 0:
        return SequenceResult((), 0, float(start), evals, sets)
    last = layers[best_layer]
    mask = min(last, key=lambda m: last[m][0])  # the first of the earliest (dicts keep insertion order)
    t_end = last[mask][0]
    order = []
    for layer in range(best_layer, 0, -1):
        _, i, parent = layers[layer][mask]
        order.append(i)
        mask = parent
    order.reverse()
    return SequenceResult(tuple(order), best_layer, t_end, evals, sets)


def exhaustive_sequence(finish: Sequence[Callable[[float], float]], start: float,
                        first: Sequence[Callable[[float], float]] | None = None) -> SequenceResult:
    """Every ordered subset of the items tried (a reference: ``O(e n!)`` sequences)."""
    n = _check(finish, start)
    best = ((), float(start))
    evals = 0
    for k in range(1, n + 1):
        for order in itertools.permutations(range(n), k):
            t = float(start)
            for j, i in enumerate(order):
                t = (first if j == 0 and first is not None else finish)[i](t)
                evals += 1
                if t == math.inf:
                    break
            if t == math.inf:
                continue
            if len(order) > len(best[0]) or t < best[1]:
                best = (order, t)
    return SequenceResult(tuple(best[0]), len(best[0]), best[1], evals)
