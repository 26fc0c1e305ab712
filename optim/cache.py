"""Built NLPs, kept and reused: one per (robot geometry, formulation, back end, N, belt-velocity rule).

Building an NLP (CasADi expressions, derivative functions, the solver object) costs 10-100x a
solve, and nothing built depends on the scenario's numbers: the start state, belt, object and
limits are parameters and bounds of each solve. So a built NLP serves every scenario of the same
robot, including robots loaded again from the same URDF (the key is the geometry, not the object).
The cache is bounded (least recently used dropped) and safe to use from threads.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any

from .casadi_backend import Built
from .kinematics import robot_key

__all__ = ["built_nlp", "clear", "MAX_BUILT"]

MAX_BUILT = 16  # built NLPs kept (a trajectory NLP with N = 40 holds ~1-2 MB)

_cache: OrderedDict = OrderedDict()
_lock = threading.Lock()
_building: dict = {}  # key -> lock held while that key is being built


def built_nlp(robot: Any, formulation: str, backend: Any, N: int, match_belt_velocity: bool) -> tuple[Built, bool]:
    """The built NLP for these choices, and whether it was built by this call."""
    from .endpoint import build_endpoint
    from .trajectory import build_trajectory

    key = (robot_key(robot), robot.analytic_ik is not None, formulation, backend.name,
           N if formulation == "trajectory" else 0, bool(match_belt_velocity))
    with _lock:
        hit = _cache.get(key)
        if hit is not None:
            _cache.move_to_end(key)
            return hit, False
        key_lock = _building.setdefault(key, threading.Lock())
    with key_lock:
        with _lock:
            hit = _cache.get(key)
        if hit is not None:
            return hit, False
        if formulation == "endpoint":
            nlp = build_endpoint(robot)
        else:
            nlp = build_trajectory(robot, N=N, match_belt_velocity=match_belt_velocity)
        built = backend.build(nlp)
        with _lock:
            _cache[key] = built
            while len(_cache) > MAX_BUILT:
                _cache.popitem(last=False)
            _building.pop(key, None)
    return built, True


def clear() -> None:
    """Forget every built NLP (the next solve of each kind builds again)."""
    with _lock:
        _cache.clear()
