"""The simulation of a pick-and-place cell on a stream of objects: the decision loop.

Whenever the robot is free (at the start, and at the place after each release) it looks at the
objects detected so far that are neither picked nor lost. An object is **lost** when no
admissible catch remains for it (its hold inside the tracking window, under the catch rule)
from any start at or after now. Of the others the **policy** chooses the next one and its catch
point; the catch is checked by exact computation and executed (approach, catch, hold, carry,
release), and the robot is free again at the end of the release. With nothing to catch it waits
at the place for the next detection (from a first state that is not the place at rest it first
goes there: phase ``home``).

Policies (``rule`` = how the catch point of the chosen object is picked):

* ``fifo``: the most downstream object (industrial queue rules); its earliest catch.
* ``spt``: the object that can be caught first; its earliest catch.
* ``cycle``: the object whose whole cycle (catch, hold, carry, release) ends first, with the
  catch point chosen to end the cycle first (a later catch nearer the place can end sooner).
* ``optimal``: receding horizon: the sequence of the ``horizon`` most downstream objects that
  picks the most, then ends first (exact, :func:`intercept.search.sequence.best_sequence`),
  re-planned at every decision; its first object, at its cycle-optimal catch.

Each object class's pick model (:class:`~intercept.models.pick.PickModel`) is built when its
first object is detected, together with those of the next :data:`LOOKAHEAD` detections of the
object list (:meth:`ModelCache.prefetch`: their common work in one call per step, ~25 % less per
object): a model depends on its class and detection point alone, so this changes the cost, never
a decision (a controller on a real belt, seeing only what is detected, builds one at a time). A
class has one model at a time, shared by its live objects; rebuilt for an object detected
further upstream, it refuses again the catches the execution check refused before.
"""

from __future__ import annotations

import gc
import time
from collections import OrderedDict

import numpy as np

from intercept.exceptions import InvalidInput, UnknownName
from intercept.models.cell import object_conveyor
from intercept.models.conveyor import ConveyedObject
from intercept.models.pick import GRID_STEP, PickModel
from intercept.models.scenario import Scenario
from intercept.search.sequence import best_sequence

from .execute import check_pick
from .progress import progress_bar
from .result import StreamResult, summarise

__all__ = ["simulate", "POLICIES", "MAX_HORIZON", "ModelCache"]

POLICIES = ("fifo", "spt", "cycle", "optimal")
MAX_HORIZON = 16
_RULE = {"fifo": "earliest", "spt": "earliest", "cycle": "cycle", "optimal": "cycle"}
#: objects, in detection order, whose pick models are built together when one is first needed
#: (a model depends on its class alone: building ahead changes no decision, only the cost)
LOOKAHEAD = 16


class ModelCache:
    """The pick models of one cell (scenario) per start state and object class, least recently
    used dropped beyond ``size`` (each holds its arrival model's caches: many thousands alive
    make Python's garbage collection pause for tenths of a second); share one between runs on
    the same scenario (e.g. every policy on the same arrivals) so each class is built once while
    it is kept."""

    def __init__(self, scenario: Scenario, size: int = 256, step: float = GRID_STEP):
        self.scenario = scenario
        self.size, self.step = int(size), float(step)
        self._models: OrderedDict = OrderedDict()
        self.built = 0
        self.build_s = 0.0

    def start_scenario(self, start: str, obj: ConveyedObject) -> Scenario:
        base = self.scenario
        conv = object_conveyor(base.conveyor, obj.offset, obj.yaw)
        if start == "place":
            return base.replace(conveyor=conv, q0=base.place, v0=None, t_now=0.0, cell=None)
        return base.replace(conveyor=conv, t_now=0.0, cell=None)

    def _missing(self, start: str, obj: ConveyedObject) -> bool:
        m = self._models.get((start, obj.offset, obj.yaw))
        return m is None or (m.s_from is not None and m.s_from > obj.s_detect)

    def prefetch(self, start: str, objects) -> dict:
        """Build the models of the classes of ``objects`` not kept yet, together
        (:meth:`PickModel.many`: their common work in one call per step); each for the most
        upstream detection among them. Returns them by class key (at most :attr:`size`)."""
        want: dict = {}
        for o in objects:
            if self._missing(start, o):
                k = (start, o.offset, o.yaw)
                if k not in want or o.s_detect < want[k].s_detect:
                    want[k] = o
        keys = list(want)[:max(1, self.size)]  # no more than the cache keeps
        if not keys:
            return {}
        t0 = time.thread_time()
        objs = [want[k] for k in keys]
        release = self.scenario.cell.release_time if self.scenario.cell is not None else 0.0
        models = PickModel.many([self.start_scenario(start, o) for o in objs], self.scenario.place, release,
                                self.step, [o.s_detect for o in objs])
        self.build_s += time.thread_time() - t0
        self.built += len(models)
        for k, m in reversed(list(zip(keys, models))):  # the first (the object now detected) the most recent
            self._keep(k, m)
        return dict(zip(keys, models))

    def _keep(self, key, m: PickModel) -> None:
        """Keep ``m`` for its class ``key``, with the catches refused for the class's model it
        replaces (a rebuild for a detection further upstream) refused again."""
        old = self._models.get(key)
        if old is not None and old.dropped:
            m.drop_keys(old.dropped)
        self._models[key] = m
        self._models.move_to_end(key)
        while len(self._models) > self.size:
            self._models.popitem(last=False)

    def get(self, start: str, obj: ConveyedObject) -> PickModel:
        """The pick model of ``obj``'s class from ``start`` ("place" or "initial"), built for
        objects detected at or downstream of its detection point (a class's model built for a
        point further downstream is rebuilt for this one)."""
        key = (start, obj.offset, obj.yaw)
        if self._missing(start, obj):
            return self.prefetch(start, [obj])[key]
        self._models.move_to_end(key)
        return self._models[key]


class _Live:
    """An object being tracked: its index, line offset ``c2`` [s] and pick models."""

    __slots__ = ("k", "obj", "c2", "place")

    def __init__(self, k, obj, c2, place):
        self.k, self.obj, self.c2, self.place = k, obj, c2, place


def _check_args(scenario, objects, policy, horizon):
    if not isinstance(scenario, Scenario):
        raise InvalidInput(f"simulate() needs a Scenario, got {type(scenario).__name__}")
    if not isinstance(policy, str) or policy not in POLICIES:
        raise UnknownName("policy", str(policy), POLICIES)
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or not 1 <= horizon <= MAX_HORIZON:
        raise InvalidInput(f"horizon = {horizon!r} must be an integer from 1 to {MAX_HORIZON}")
    try:
        objs = list(objects)
    except TypeError:
        raise InvalidInput(f"objects must be a list of ConveyedObject, got {type(objects).__name__}") from None
    for i, o in enumerate(objs):
        if not isinstance(o, ConveyedObject):
            raise InvalidInput(f"objects[{i}] must be a ConveyedObject, got {type(o).__name__}")
    ids = [o.id if o.id is not None else i for i, o in enumerate(objs)]
    if len(set(map(repr, ids))) != len(ids):
        seen: set = set()
        dup = next(x for x in ids if repr(x) in seen or seen.add(repr(x)))
        raise InvalidInput(f"object id {dup!r} appears more than once")
    return objs, ids


def simulate(scenario: Scenario, objects, policy: str = "cycle", horizon: int = 10, *,
             progress: bool | None = None, cache: ModelCache | None = None) -> StreamResult:
    """Run the cell of ``scenario`` on a stream of ``objects`` under ``policy``.

    Args:
        scenario: the cell (robot, belt, rules, ``cell``: place and release time; the first
            approach starts from its ``(q0, v0)`` at ``t_now``).
        objects: :class:`~intercept.models.conveyor.ConveyedObject` list (any order; ``id``
            None: its index).
        policy: "fifo", "spt", "cycle" or "optimal" (see the module).
        horizon: objects the ``optimal`` policy sequences at each decision (1 to 16).
        progress: a progress bar on stderr (default: on a terminal, for 200 objects or more).
        cache: pick models shared with other runs on the same scenario.

    Returns:
        A :class:`~intercept.stream.result.StreamResult`.

    Raises:
        InvalidInput: bad arguments; UnknownName: an unknown policy.
    """
    objs, ids = _check_args(scenario, objects, policy, horizon)
    if cache is None:
        cache = ModelCache(scenario)
    elif cache.scenario is not scenario:
        raise InvalidInput("cache belongs to another scenario")
    conv = scenario.conveyor
    c1 = 1.0 / conv.speed
    place = scenario.place
    law = scenario.arrival_model.timing
    at_place = scenario.v0 is None or not np.any(scenario.v0)
    at_place = at_place and np.array_equal(scenario.q0, place)
    start = "place" if at_place else "initial"
    order = sorted(range(len(objs)), key=lambda k: objs[k].t_detect)
    records: list = [None] * len(objs)
    cycles: list = []
    decisions: list = []
    busy = 0.0
    home = None
    t = float(scenario.t_now)
    build0, built0 = cache.build_s, cache.built
    live: list = []
    p = 0
    bar = progress_bar(len(objs), progress, "objects", minimum=200)
    rejected = 0
    try:
        while p < len(order) or live:
            while p < len(order) and objs[order[p]].t_detect <= t:
                k = order[p]
                o = objs[k]
                if cache._missing("place", o):  # its class and the next detections' built together
                    cache.prefetch("place", [objs[j] for j in order[p:p + min(LOOKAHEAD, cache.size)]])
                live.append(_Live(k, o, o.t_detect - o.s_detect * c1, None))
                p += 1
            for it in live:  # the class's current model (one per class: the catches refused are refused for all)
                it.place = cache.get("place", it.obj)
            gc_on = gc.isenabled()  # no collection inside a decision (a controller's real-time rule)
            gc.disable()
            try:
                t_dec = time.thread_time()
                models = [cache.get(start, it.obj) if start == "initial" else it.place for it in live]
                keep = []
                for it, m in zip(live, models):
                    if m.latest_start(it.c2) >= t:
                        keep.append((it, m))
                    else:
                        records[it.k] = _lost(it.obj, ids[it.k], t, scenario)
                        bar.step()
                live = [it for it, _ in keep]
                if keep:
                    it, m = _choose(policy, keep, t, horizon, start, cache)
                    rule = _RULE[policy]
                    row = m.best_row(it.c2, t, rule)
                    point = m.refine(row, it.c2, t, rule)
                    done = check_pick(m, point, it.c2, t, scenario, law)
                    if done is None and point.s != float(m.s[row]):
                        point = m.point(row)  # the refined catch failed its check: the node's
                        done = check_pick(m, point, it.c2, t, scenario, law)
                    decisions.append(time.thread_time() - t_dec)
            finally:
                if gc_on:
                    gc.enable()
            if not keep:
                if start == "initial":
                    home_d = float(law.duration(scenario.q0, place, scenario.v0))
                    home = (t, t + home_d)
                    busy += home_d
                    t, start = t + home_d, "place"
                    continue
                if p < len(order):
                    t = max(t, objs[order[p]].t_detect)
                continue
            if done is None:
                m.drop(row)  # the check refused the grid's catch: never offered again
                rejected += 1
                continue
            rec, cyc = _picked(it.obj, ids[it.k], point, done, t, scenario, m, start)
            records[it.k] = rec
            cycles.append(cyc)
            busy += rec["release_end"] - t
            live.remove(it)
            bar.step()
            t, start = rec["release_end"], "place"
    finally:
        bar.close()
    span_end = max([t] + [r.get("release_end", r["t_detect"]) for r in records] + [_leaves(o, conv) for o in objs])
    summary = summarise(policy, horizon, records, decisions, busy, float(scenario.t_now), span_end,
                        cache.build_s - build0, cache.built - built0, rejected)
    return StreamResult(tuple(records), summary, scenario, tuple(cycles), home)


def _leaves(o: ConveyedObject, conv) -> float:
    return o.t_detect + (conv.s_max - o.s_detect) / conv.speed


def _choose(policy, keep, t, horizon, start, cache):
    if policy == "fifo":
        return min(keep, key=lambda im: im[0].c2)  # most downstream: the smallest t_o offset
    if policy == "spt":
        return min(keep, key=lambda im: im[1].earliest(im[0].c2, t))
    if policy == "cycle":
        return min(keep, key=lambda im: im[1].finish(im[0].c2, t))
    cand = sorted(keep, key=lambda im: im[0].c2)[:horizon]
    fns = [(lambda tau, m=it.place, c2=it.c2: m.finish(c2, tau)) for it, _ in cand]
    deadlines = [it.place.latest_start(it.c2) for it, _ in cand]
    first = None
    if start == "initial":
        first = [(lambda tau, m=m, c2=it.c2: m.finish(c2, tau)) for it, m in cand]
    res = best_sequence(fns, t, deadlines, first)
    if res.first is None:
        return min(keep, key=lambda im: im[1].finish(im[0].c2, t))
    return cand[res.first]


def _lost(obj, oid, t, scenario) -> dict:
    return {"id": oid, "s_detect": obj.s_detect, "t_detect": obj.t_detect, "offset": obj.offset, "yaw": obj.yaw,
            "status": "lost", "lost_at": t}


def _picked(obj, oid, point, done, t, scenario, model, start) -> tuple[dict, dict]:
    rec = {"id": oid, "s_detect": obj.s_detect, "t_detect": obj.t_detect, "offset": obj.offset, "yaw": obj.yaw,
           "status": "picked", "approach_from": "place" if start == "place" else "start", "s": point.s, "catch_time": done["catch_time"], "q": point.q.tolist(),
           "branch": point.branch, "swivel": done["swivel"], "approach_start": t, "arrival": done["arrival"],
           "grasp_end": done["grasp_end"], "carry_end": done["carry_end"], "release_end": done["release_end"],
           "approach_time": done["approach_time"], "carry_time": done["carry_time"]}
    cyc = {"id": oid, "start_scenario": model.scenario, "t0": t, "q": point.q, "s": point.s, **done}
    return rec, cyc
