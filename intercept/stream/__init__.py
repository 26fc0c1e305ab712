"""A pick-and-place cell on a stream of objects: which object next, how many are lost, picks per
minute.

::

    from intercept import Scenario
    from intercept.stream import simulate, poisson_arrivals

    sc = Scenario.preset("front-center")
    objects = poisson_arrivals(sc, rate=1.0, count=200, seed=1, offset_spread=0.2)
    run = simulate(sc, objects, policy="optimal", horizon=10)
    print(run.summary["picked_fraction"], run.summary["picks_per_min"])
    run.to_jsonl("records.jsonl")
    traj = run.trajectory(dt=0.004)

The cell is the scenario's ``cell`` (:class:`~intercept.models.cell.Cell`: the place
configuration and the release time); the catch rule, timing law, swivel and branch rules are
the scenario's. See :mod:`intercept.stream.engine` for the decision loop and the policies.
"""

from .result import RECORD_UNITS, StreamResult
from .engine import MAX_HORIZON, POLICIES, ModelCache, simulate
from .sources import ObjectFileError, periodic_arrivals, poisson_arrivals, read_objects, write_objects

__all__ = [
    "MAX_HORIZON",
    "ModelCache",
    "ObjectFileError",
    "POLICIES",
    "RECORD_UNITS",
    "StreamResult",
    "periodic_arrivals",
    "poisson_arrivals",
    "read_objects",
    "simulate",
    "write_objects",
]
