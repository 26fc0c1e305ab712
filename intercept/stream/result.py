"""The answer of a stream simulation: one record per object, a summary, and the whole run's
joint trajectory on demand."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["StreamResult", "summarise", "RECORD_UNITS"]

#: Units of a record's numbers.
RECORD_UNITS = {
    "s_detect": "m", "t_detect": "s", "offset": "m", "yaw": "rad", "s": "m", "catch_time": "s", "q": "rad",
    "approach_start": "s", "arrival": "s", "grasp_end": "s", "carry_end": "s", "release_end": "s",
    "approach_time": "s", "carry_time": "s", "lost_at": "s",
}


def _percentiles(ms: list) -> dict:
    if not ms:
        return {"p50": None, "p99": None, "max": None, "mean": None, "n": 0}
    a = np.asarray(ms, dtype=float)
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "max": float(a.max()),
            "mean": float(a.mean()), "n": int(a.size)}


def summarise(policy: str, horizon: int, records: list, decisions: list, busy: float, t0: float, t_end: float,
              build_s: float, built: int, rejected: int) -> dict:
    """The summary of a run: counts, throughput, utilisation, decision times (see
    :class:`StreamResult`)."""
    n = len(records)
    picked = sum(1 for r in records if r["status"] == "picked")
    span = max(t_end - t0, 1e-12)
    return {
        "policy": policy,
        "horizon": horizon if policy == "optimal" else None,
        "objects": n,
        "picked": picked,
        "lost": n - picked,
        "picked_fraction": picked / n if n else 0.0,
        "picks_per_min": 60.0 * picked / span if n else 0.0,
        "utilisation": busy / span if n else 0.0,
        "span_s": span,
        "decision_time_ms": _percentiles([1e3 * d for d in decisions]),
        "models_built": built,
        "model_time_ms": 1e3 * build_s,
        "rejected_by_check": rejected,
    }


def _jsonable(v: Any) -> Any:
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, (float, np.floating)):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


@dataclass(frozen=True, eq=False)
class StreamResult:
    """What a stream simulation did.

    Attributes:
        records: one dict per object, in the order given: ``id, s_detect, t_detect, offset,
            yaw, status`` ("picked" / "lost"); for a pick ``s`` [m] (catch point), ``catch_time``
            [s], ``q`` [rad] (the joint target), ``branch``, ``swivel``, ``approach_from``
            ("place", or "start": the scenario's first state), ``approach_start`` (when it leaves), ``arrival`` (it reaches the grasp:
            at rest it then waits; velocity-matched it is the catch), ``grasp_end`` (end of the
            hold), ``carry_end`` (at the place, at rest), ``release_end`` [s], and the minimum
            times ``approach_time``, ``carry_time`` [s]; for a loss ``lost_at`` [s] (when the
            robot, free, found no admissible catch left).
        summary: ``policy, horizon, objects, picked, lost, picked_fraction, picks_per_min,
            utilisation`` (busy time over the span from ``t_now`` to the last release or the
            last object's exit from the window, ``span_s``), ``decision_time_ms`` (``p50, p99,
            max, mean, n``: the CPU time of the computation at each decision, on the thread that
            made it (what a dedicated core would take, unaffected by other processes), the exact
            checks included, the pick models' building not: ``model_time_ms``, ``models_built``),
            ``rejected_by_check`` (grid catches the exact check refused). The garbage collector is
            paused during each decision (as a real-time controller would schedule it).
        scenario: the cell.
    """

    records: tuple
    summary: dict
    scenario: Any = field(repr=False)
    cycles: tuple = field(default=(), repr=False)
    home: tuple | None = field(default=None, repr=False)

    @property
    def picks(self) -> list:
        """The picked records in pick order."""
        return sorted((r for r in self.records if r["status"] == "picked"), key=lambda r: r["approach_start"])

    def to_jsonl(self, path) -> Path:
        """Write the records, one JSON object per line (non-finite numbers as null)."""
        path = Path(path)
        with path.open("w", encoding="utf-8") as f:
            for r in self.records:
                f.write(json.dumps(_jsonable(r), separators=(",", ":")) + "\n")
        return path

    def to_dict(self) -> dict:
        return {"summary": _jsonable(self.summary), "records": _jsonable(list(self.records)), "units": RECORD_UNITS}

    def trajectory(self, dt: float = 0.004):
        """The whole run as one sampled joint trajectory
        (:class:`~intercept.stream.trajectory.RunTrajectory`): every multiple of ``dt`` [s] from
        ``t_now`` to the last release, plus each phase's ends exactly."""
        from .trajectory import run_trajectory

        return run_trajectory(self, dt)
