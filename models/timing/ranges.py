"""Position ranges of Ruckig trajectories (where a joint overshoots on the way)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

def position_range(trajectory: Any) -> tuple[np.ndarray, np.ndarray]:
    """Each joint's lowest and highest position [rad] along a ``ruckig.Trajectory``, exactly,
    from its profiles (per segment the position is a cubic in time: its ends and the zeros of the
    velocity inside it). Ruckig's own ``position_extrema`` misses interior extrema in some
    profiles (pantor/ruckig#215, fixed only in Ruckig Pro)."""
    lows, highs = [], []
    for per_dof in zip(*trajectory.profiles):  # sections x DOFs -> per DOF, its sections
        lo = hi = None
        for prof in per_dof:
            for seg in (prof.brake, prof):
                ts, ps, vs, accs, js = list(seg.t), list(seg.p), list(seg.v), list(seg.a), list(seg.j)
                for k, T in enumerate(ts):
                    if not T > 0.0:
                        continue
                    p0, v0, a0, j0 = ps[k], vs[k], accs[k], js[k]
                    taus = [0.0, T]
                    if j0 != 0.0:
                        disc = a0 * a0 - 2.0 * j0 * v0
                        if disc >= 0.0:
                            r = math.sqrt(disc)
                            taus += [(-a0 + r) / j0, (-a0 - r) / j0]
                    elif a0 != 0.0:
                        taus.append(-v0 / a0)
                    for tau in taus:
                        if 0.0 <= tau <= T:
                            x = p0 + tau * (v0 + tau * (0.5 * a0 + tau * j0 / 6.0))
                            lo = x if lo is None or x < lo else lo
                            hi = x if hi is None or x > hi else hi
            if lo is None:  # a zero-length motion
                lo = hi = float(list(prof.p)[-1])
        lows.append(lo)
        highs.append(hi)
    return np.array(lows, dtype=float), np.array(highs, dtype=float)


def outside_range(trajectory: Any, lower: Any, upper: Any, tol: float = 1e-9):
    """The first joint a ``ruckig.Trajectory`` takes outside ``[lower, upper]`` (beyond ``tol``),
    as ``(joint index, lowest, highest position)`` (:func:`position_range`), or None."""
    pmin, pmax = position_range(trajectory)
    bad = np.nonzero((pmin < np.asarray(lower) - tol) | (pmax > np.asarray(upper) + tol))[0]
    if not bad.size:
        return None
    j = int(bad[0])
    return j, float(pmin[j]), float(pmax[j])

